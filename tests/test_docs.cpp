// The user docs (README.md and docs/*.md) as a reader follows them: every relative link reaches a
// file, every #anchor a heading of that file, every repository path quoted in backticks exists,
// and every page of docs/ can be reached from the README.
#include <catch2/catch.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

const fs::path kSource = LANDER_SOURCE_DIR;

struct Page {
  std::vector<std::string> lines;  // outside fenced code blocks; a fenced line is kept empty
  std::set<std::string> anchors;
};

std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// Decodes one UTF-8 code point at text[i], advancing i (a malformed byte reads as itself).
char32_t next_code_point(const std::string& text, std::size_t& i) {
  const auto byte = [&](std::size_t k) { return static_cast<unsigned char>(text[k]); };
  const unsigned char b = byte(i);
  const int extra = b >= 0xF0 ? 3 : b >= 0xE0 ? 2 : b >= 0xC0 ? 1 : 0;
  if (extra == 0 || i + static_cast<std::size_t>(extra) >= text.size()) {
    ++i;
    return b;
  }
  char32_t c = b & (0x3F >> extra);
  for (int k = 1; k <= extra; ++k) c = (c << 6) | (byte(i + static_cast<std::size_t>(k)) & 0x3F);
  i += static_cast<std::size_t>(extra) + 1;
  return c;
}

void append_utf8(std::string& out, char32_t c) {
  if (c < 0x80) {
    out += static_cast<char>(c);
  } else if (c < 0x800) {
    out += static_cast<char>(0xC0 | (c >> 6));
    out += static_cast<char>(0x80 | (c & 0x3F));
  } else {
    out += static_cast<char>(0xE0 | (c >> 12));
    out += static_cast<char>(0x80 | ((c >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (c & 0x3F));
  }
}

// GitHub's anchor for a heading: the rendered text lower-cased, letters, digits, '-' and '_' kept,
// spaces made '-', everything else (punctuation, symbols such as ≥ or ±) dropped. Of non-ASCII
// letters the docs use Latin-1 and Greek ones (λ, σ, μ); both are covered here.
std::string github_anchor(std::string heading) {
  // Rendering drops the markup: backticks and emphasis asterisks; a link keeps its text.
  heading = std::regex_replace(heading, std::regex(R"(\[([^\]]*)\]\([^)]*\))"), "$1");
  std::string out;
  for (std::size_t i = 0; i < heading.size();) {
    char32_t c = next_code_point(heading, i);
    if (c >= 'A' && c <= 'Z') c += 'a' - 'A';
    if (c >= 0x391 && c <= 0x3A9 && c != 0x3A2) c += 0x20;  // Greek capitals
    const bool ascii_kept = (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '-' || c == '_';
    const bool letter = (c >= 0xC0 && c <= 0x24F && c != 0xD7 && c != 0xF7) || (c >= 0x3B1 && c <= 0x3C9) || c == 0xB5;
    if (c == ' ') {
      out += '-';
    } else if (ascii_kept || letter) {
      append_utf8(out, c);
    }
  }
  return out;
}

Page read_page(const fs::path& path) {
  Page page;
  std::istringstream in(read_text(path));
  std::map<std::string, int> seen;
  bool fenced = false;
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("```", 0) == 0) {
      fenced = !fenced;
      page.lines.emplace_back();
      continue;
    }
    page.lines.push_back(fenced ? std::string() : line);
    if (fenced) continue;
    std::smatch m;
    if (std::regex_match(line, m, std::regex(R"(#{1,6}\s+(.*?)\s*)"))) {
      const std::string anchor = github_anchor(m[1]);
      const int n = seen[anchor]++;  // a repeated heading gets -1, -2, ...
      page.anchors.insert(n == 0 ? anchor : anchor + "-" + std::to_string(n));
    }
  }
  return page;
}

std::string without_code_spans(const std::string& line) {
  return std::regex_replace(line, std::regex("`[^`]*`"), "``");
}

std::vector<fs::path> user_docs() {
  std::vector<fs::path> docs{kSource / "README.md"};
  for (const auto& e : fs::directory_iterator(kSource / "docs")) {
    if (e.path().extension() == ".md") docs.push_back(e.path());
  }
  std::sort(docs.begin(), docs.end());
  return docs;
}

std::string where(const fs::path& doc, std::size_t line) {
  return fs::relative(doc, kSource).string() + ":" + std::to_string(line + 1);
}

struct Link {
  std::string file;  // empty: the page itself
  std::string anchor;
  std::size_t line;
};

// The page's relative links, [text](target) and ![alt](target); web links are not followed.
std::vector<Link> relative_links(const Page& page) {
  std::vector<Link> links;
  const std::regex link(R"(\]\(([^)\s]*)\))");
  for (std::size_t i = 0; i < page.lines.size(); ++i) {
    const std::string text = without_code_spans(page.lines[i]);
    for (auto it = std::sregex_iterator(text.begin(), text.end(), link); it != std::sregex_iterator(); ++it) {
      const std::string target = (*it)[1];
      if (target.find("://") != std::string::npos || target.rfind("mailto:", 0) == 0) continue;
      const std::size_t hash = target.find('#');
      links.push_back({target.substr(0, hash), hash == std::string::npos ? "" : target.substr(hash + 1), i});
    }
  }
  return links;
}

}  // namespace

TEST_CASE("docs: GitHub anchors of the docs' kinds of heading") {
  CHECK(github_anchor("All 57 paper-setting policies, flown") == "all-57-paper-setting-policies-flown");
  CHECK(github_anchor("Training (`lander train`)") == "training-lander-train");
  CHECK(github_anchor("What the greedy timeouts are (stop 30)") == "what-the-greedy-timeouts-are-stop-30");
  CHECK(github_anchor("Fig. 4: λ ∈ {0, 0.5} — n ≥ 30") == "fig-4-λ--0-05--n--30");
  CHECK(github_anchor("The `lander_fw` library and [its blob](policy-blob.md)") == "the-lander_fw-library-and-its-blob");
}

TEST_CASE("docs: every relative link reaches a file, and every anchor a heading") {
  std::map<fs::path, Page> pages;
  for (const fs::path& doc : user_docs()) pages[doc] = read_page(doc);
  int checked = 0;
  for (const auto& [doc, page] : pages) {
    for (const Link& link : relative_links(page)) {
      const fs::path target = link.file.empty() ? doc : fs::weakly_canonical(doc.parent_path() / link.file);
      INFO(where(doc, link.line) << ": (" << link.file << (link.anchor.empty() ? "" : "#" + link.anchor) << ")");
      CHECK(fs::exists(target));
      if (link.anchor.empty() || target.extension() != ".md" || !fs::exists(target)) continue;
      const auto it = pages.find(target);
      const Page other = it != pages.end() ? it->second : read_page(target);
      CHECK(other.anchors.count(link.anchor) == 1);
      ++checked;
    }
  }
  CHECK(checked > 0);  // the docs do link to anchors; a parser that finds none is broken
}

TEST_CASE("docs: every repository path in backticks exists") {
  // `learner/src/flight.cpp`, `tests/golden/`: a path under one of the top-level directories. A
  // glob must match something; a placeholder such as <board> is not a path.
  const std::regex quoted(R"(`((?:firmware|host_sim|learner|tests|toolchains|cmake|docs|\.ci)/[^`\s]*)`)");
  int checked = 0;
  for (const fs::path& doc : user_docs()) {
    const Page page = read_page(doc);
    for (std::size_t i = 0; i < page.lines.size(); ++i) {
      const std::string& line = page.lines[i];
      for (auto it = std::sregex_iterator(line.begin(), line.end(), quoted); it != std::sregex_iterator(); ++it) {
        std::string path = (*it)[1];
        if (path.find('<') != std::string::npos) continue;
        INFO(where(doc, i) << ": `" << path << "`");
        const std::size_t star = path.find('*');
        if (star == std::string::npos) {
          CHECK(fs::exists(kSource / path));
        } else {
          // One '*' in the last component: some file in that directory matches prefix*suffix.
          const fs::path p(path);
          const std::string name = p.filename().string();
          const std::size_t s = name.find('*');
          const std::string prefix = name.substr(0, s), suffix = name.substr(s + 1);
          bool found = false;
          for (const auto& e : fs::directory_iterator(kSource / p.parent_path())) {
            const std::string n = e.path().filename().string();
            found = found || (n.size() >= prefix.size() + suffix.size() && n.rfind(prefix, 0) == 0 &&
                              n.compare(n.size() - suffix.size(), suffix.size(), suffix) == 0);
          }
          CHECK(found);
        }
        ++checked;
      }
    }
  }
  CHECK(checked > 0);
}

TEST_CASE("docs: every page of docs/ can be reached from the README") {
  std::set<fs::path> reached;
  std::vector<fs::path> todo{fs::weakly_canonical(kSource / "README.md")};
  while (!todo.empty()) {
    const fs::path doc = todo.back();
    todo.pop_back();
    if (!reached.insert(doc).second || !fs::exists(doc)) continue;
    for (const Link& link : relative_links(read_page(doc))) {
      const fs::path target = fs::weakly_canonical(doc.parent_path() / link.file);
      if (!link.file.empty() && target.extension() == ".md") todo.push_back(target);
    }
  }
  for (const fs::path& doc : user_docs()) {
    INFO(fs::relative(doc, kSource).string() << " is linked from no page the README leads to");
    CHECK(reached.count(fs::weakly_canonical(doc)) == 1);
  }
}
