#include "lander/learn/experiment.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>

#include "lander/learn/coder.hpp"

namespace lander::learn {

namespace {

using nlohmann::json;

[[noreturn]] void fail(const std::string& message) { throw std::invalid_argument(message); }

const char* type_name(const json& v) { return v.type_name(); }

}  // namespace

bool valid_experiment_name(std::string_view s) {
  if (s.empty() || s.size() > 64 || !std::isalnum(static_cast<unsigned char>(s[0]))) return false;
  return std::all_of(s.begin(), s.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-';
  });
}

namespace {

// Legends and titles go into gnuplot scripts and one-line messages: no control characters.
void check_text(const std::string& where, const std::string& s, std::size_t max) {
  if (s.size() > max) fail(where + ": longer than " + std::to_string(max) + " bytes");
  for (char c : s) {
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) fail(where + ": control characters are not allowed");
  }
}

std::string get_string(const json& v, const std::string& where) {
  if (!v.is_string()) fail(where + ": expected a string, got " + type_name(v));
  return v.get<std::string>();
}

bool get_bool(const json& v, const std::string& where) {
  if (!v.is_boolean()) fail(where + ": expected true or false, got " + type_name(v));
  return v.get<bool>();
}

std::uint64_t get_uint(const json& v, const std::string& where, std::uint64_t lo, std::uint64_t hi) {
  std::uint64_t x = 0;
  if (v.is_number_unsigned()) {
    x = v.get<std::uint64_t>();
  } else if (v.is_number_integer()) {
    fail(where + ": must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " +
         std::to_string(v.get<std::int64_t>()));
  } else {
    fail(where + ": expected an integer" +
         (v.is_number_float() ? std::string(" written without a fraction or exponent") : std::string(", got ") + type_name(v)));
  }
  if (x < lo || x > hi) {
    fail(where + ": must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + std::to_string(x));
  }
  return x;
}

double get_double(const json& v, const std::string& where) {
  if (!v.is_number()) fail(where + ": expected a number, got " + type_name(v));
  const double x = v.get<double>();
  if (!std::isfinite(x)) fail(where + ": must be finite");
  return x;
}

void check_keys(const json& object, const std::string& where, std::initializer_list<const char*> allowed) {
  if (!object.is_object()) fail(where + ": expected an object, got " + type_name(object));
  for (const auto& item : object.items()) {
    const bool known = std::any_of(allowed.begin(), allowed.end(), [&](const char* k) { return item.key() == k; });
    if (!known) {
      std::string list;
      for (const char* k : allowed) list += std::string(list.empty() ? "" : ", ") + k;
      fail(where + ": unknown key '" + printable(item.key()) + "' (allowed: " + list + ")");
    }
  }
}

// The `lander train` options a file may set, under the names config.json uses.
void apply_options(const json& o, const std::string& where, TrainOptions& t) {
  check_keys(o, where, {"lambda", "alpha_v", "alpha_u", "truncation", "subsets", "exponent", "hash_bits", "threshold",
                        "variant", "math", "checkpoint_every"});
  auto at = [&](const char* k) { return where + "." + k; };
  if (o.contains("lambda")) {
    t.coder.lambda = get_double(o.at("lambda"), at("lambda"));
    if (!(t.coder.lambda >= 0.0 && t.coder.lambda <= 1.0)) fail(at("lambda") + ": must be in [0, 1]");
  }
  if (o.contains("alpha_v")) {
    t.agent.alpha_v = get_double(o.at("alpha_v"), at("alpha_v"));
    if (!(t.agent.alpha_v > 0.0)) fail(at("alpha_v") + ": must be > 0");
  }
  if (o.contains("alpha_u")) {
    t.agent.alpha_u = get_double(o.at("alpha_u"), at("alpha_u"));
    if (!(t.agent.alpha_u > 0.0)) fail(at("alpha_u") + ": must be > 0");
  }
  if (o.contains("truncation")) t.agent.truncated = get_bool(o.at("truncation"), at("truncation"));
  if (o.contains("subsets")) {
    const std::string s = get_string(o.at("subsets"), at("subsets"));
    try {
      t.coder.subsets = format_subsets(parse_subsets(s));  // canonical, so equal sets compare equal
    } catch (const std::invalid_argument& e) {
      fail(at("subsets") + ": " + e.what());
    }
  }
  if (o.contains("exponent")) t.coder.exponent = get_double(o.at("exponent"), at("exponent"));
  if (o.contains("hash_bits")) t.coder.hash_bits = static_cast<int>(get_uint(o.at("hash_bits"), at("hash_bits"), 1, 26));
  if (o.contains("threshold")) {
    t.coder.threshold = get_double(o.at("threshold"), at("threshold"));
    if (!(t.coder.threshold > 0.0 && t.coder.threshold < 1.0)) fail(at("threshold") + ": must be in (0, 1)");
  }
  if (o.contains("variant")) {
    const std::string s = get_string(o.at("variant"), at("variant"));
    const auto v = sim::parse_variant(s);
    if (!v) fail(at("variant") + ": '" + printable(s) + "' is not one of original, strict");
    t.variant = *v;
  }
  if (o.contains("math")) {
    const std::string s = get_string(o.at("math"), at("math"));
    const auto m = sim::parse_math_library(s);
    if (!m) fail(at("math") + ": '" + printable(s) + "' is not one of libm, portable");
    t.math = *m;
  }
  if (o.contains("checkpoint_every")) {
    t.checkpoint_every = get_uint(o.at("checkpoint_every"), at("checkpoint_every"), 1, 1'000'000'000ULL);
  }
}

void check_unique(std::vector<std::uint64_t> seeds, const std::string& where) {
  std::sort(seeds.begin(), seeds.end());
  const auto dup = std::adjacent_find(seeds.begin(), seeds.end());
  if (dup != seeds.end()) fail(where + ": seed " + std::to_string(*dup) + " given twice");
}

std::vector<std::uint64_t> get_seeds(const json& v, const std::string& where) {
  std::vector<std::uint64_t> seeds;
  if (v.is_string()) {
    try {
      seeds = parse_seed_list(v.get<std::string>());
    } catch (const std::invalid_argument& e) {
      fail(where + ": " + e.what());
    }
    return seeds;
  }
  if (!v.is_array()) fail(where + ": expected an array of seeds or a string like \"1-30\", got " + type_name(v));
  if (v.empty()) fail(where + ": no seeds");
  if (v.size() > kMaxSeeds) fail(where + ": more than " + std::to_string(kMaxSeeds) + " seeds");
  for (std::size_t i = 0; i < v.size(); ++i) {
    seeds.push_back(get_uint(v[i], where + "[" + std::to_string(i) + "]", 0, UINT64_MAX));
  }
  check_unique(seeds, where);
  return seeds;
}

// A number as `lander train` reads it back exactly: CLI11 parses through strtold and rounds to
// double, so the shortest round-trip text is checked against that path (hex is exact as a fallback).
std::string cli_number(double v) {
  auto reads_back = [v](const char* s) {
    char* end = nullptr;
    const double back = static_cast<double>(std::strtold(s, &end));
    return *end == '\0' && std::memcmp(&back, &v, sizeof v) == 0;
  };
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf - 1, v);
  *r.ptr = '\0';
  if (reads_back(buf)) return buf;
  for (int precision = 17; precision <= 21; ++precision) {
    std::snprintf(buf, sizeof buf, "%.*g", precision, v);
    if (reads_back(buf)) return buf;
  }
  std::snprintf(buf, sizeof buf, "%a", v);
  return buf;
}

// JSON of the options a variant sets (all of them once resolved).
nlohmann::ordered_json options_json(const TrainOptions& t) {
  nlohmann::ordered_json o;
  o["lambda"] = t.coder.lambda;
  o["alpha_v"] = t.agent.alpha_v;
  o["alpha_u"] = t.agent.alpha_u;
  o["truncation"] = t.agent.truncated;
  o["subsets"] = t.coder.subsets;
  o["exponent"] = t.coder.exponent;
  o["hash_bits"] = t.coder.hash_bits;
  o["threshold"] = t.coder.threshold;
  o["variant"] = std::string(sim::to_string(t.variant));
  if (t.math != sim::MathLibrary::libm) o["math"] = std::string(sim::to_string(t.math));  // as before --math
  o["checkpoint_every"] = t.checkpoint_every;
  return o;
}

std::uint64_t learning_fingerprint(TrainOptions t) {
  t.seed = 0;
  return fingerprint(t);
}

}  // namespace

std::vector<std::uint64_t> parse_seed_list(std::string_view text) {
  if (text.empty()) fail("empty seed list (expected e.g. 1-30 or 1,2,5)");
  std::vector<std::uint64_t> seeds;
  auto number = [&](std::string_view s) {
    std::uint64_t x = 0;
    const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), x);
    if (s.empty() || ec != std::errc() || ptr != s.data() + s.size()) {
      fail("seed list: '" + printable(s) + "' is not a non-negative 64-bit integer");
    }
    return x;
  };
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = text.find(',', start);
    std::string_view item = text.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start);
    while (!item.empty() && item.front() == ' ') item.remove_prefix(1);
    while (!item.empty() && item.back() == ' ') item.remove_suffix(1);
    const std::size_t dash = item.find('-');
    const std::uint64_t a = number(item.substr(0, dash));
    const std::uint64_t b = dash == std::string_view::npos ? a : number(item.substr(dash + 1));
    if (b < a) fail("seed list: range '" + printable(item) + "' runs backwards");
    // Counted before expanding, so "0-18446744073709551615" is refused at once.
    if (b - a >= kMaxSeeds - seeds.size()) fail("seed list: more than " + std::to_string(kMaxSeeds) + " seeds");
    for (std::uint64_t s = a;; ++s) {
      seeds.push_back(s);
      if (s == b) break;
    }
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  check_unique(seeds, "seed list");
  return seeds;
}

Experiment parse_experiment(std::string_view text) {
  if (text.size() > kMaxExperimentBytes) fail("experiment file larger than " + std::to_string(kMaxExperimentBytes) + " bytes");
  json root;
  try {
    // The callback refuses duplicate keys (nlohmann keeps the last one silently) and deep nesting.
    std::vector<std::set<std::string>> open_objects;
    std::string duplicate;
    const json::parser_callback_t check = [&](int depth, json::parse_event_t event, json& parsed) {
      if (depth > 16) throw std::invalid_argument("experiment file: nested deeper than 16 levels");
      switch (event) {
        case json::parse_event_t::object_start: open_objects.emplace_back(); break;
        case json::parse_event_t::object_end:
          if (!open_objects.empty()) open_objects.pop_back();
          break;
        case json::parse_event_t::key:
          if (!open_objects.empty() && !open_objects.back().insert(parsed.get<std::string>()).second) {
            throw std::invalid_argument("experiment file: key '" + printable(parsed.get<std::string>()) + "' given twice");
          }
          break;
        default: break;
      }
      return true;
    };
    root = json::parse(text.begin(), text.end(), check);
  } catch (const json::exception& e) {
    fail("experiment file is not valid JSON: " + printable(e.what(), 200));
  }

  Experiment ex;
  check_keys(root, "experiment", {"name", "title", "description", "episodes", "seeds", "options", "variants"});
  if (!root.contains("name")) fail("experiment: missing \"name\"");
  ex.name = get_string(root.at("name"), "name");
  if (!valid_experiment_name(ex.name)) fail("name: '" + printable(ex.name) + "' must be 1-64 of A-Z a-z 0-9 . _ - starting with a letter or digit");
  if (root.contains("title")) ex.title = get_string(root.at("title"), "title");
  check_text("title", ex.title, 200);
  if (root.contains("description")) ex.description = get_string(root.at("description"), "description");
  if (ex.description.size() > 10000) fail("description: longer than 10000 bytes");
  if (root.contains("episodes")) ex.episodes = get_uint(root.at("episodes"), "episodes", 1, kMaxEpisodes);
  std::vector<std::uint64_t> default_seeds;
  if (root.contains("seeds")) default_seeds = get_seeds(root.at("seeds"), "seeds");
  TrainOptions base;
  base.episodes = ex.episodes;
  base.workers = 1;
  if (root.contains("options")) apply_options(root.at("options"), "options", base);

  if (!root.contains("variants")) fail("experiment: missing \"variants\"");
  const json& vs = root.at("variants");
  if (!vs.is_array()) fail(std::string("variants: expected an array, got ") + type_name(vs));
  if (vs.empty()) fail("variants: none given");
  if (vs.size() > kMaxVariants) fail("variants: more than " + std::to_string(kMaxVariants));
  for (std::size_t i = 0; i < vs.size(); ++i) {
    std::string where = "variants[" + std::to_string(i) + "]";
    const json& v = vs[i];
    check_keys(v, where, {"name", "label", "seeds", "options"});
    if (!v.contains("name")) fail(where + ": missing \"name\"");
    ExperimentVariant var;
    var.name = get_string(v.at("name"), where + ".name");
    if (!valid_experiment_name(var.name)) {
      fail(where + ".name: '" + printable(var.name) + "' must be 1-64 of A-Z a-z 0-9 . _ - starting with a letter or digit");
    }
    for (const ExperimentVariant& other : ex.variants) {
      if (other.name == var.name) fail(where + ": variant name '" + var.name + "' used twice");
    }
    where = "variant '" + var.name + "'";
    var.label = v.contains("label") ? get_string(v.at("label"), where + ".label") : var.name;
    check_text(where + ".label", var.label, 200);
    if (var.label.empty()) fail(where + ".label: empty");
    var.options = base;
    if (v.contains("options")) apply_options(v.at("options"), where + ".options", var.options);
    try {
      validate(var.options);  // the trainer's own rules, as `lander train` would apply them
    } catch (const std::invalid_argument& e) {
      fail(where + ": " + e.what());
    }
    if (v.contains("seeds")) {
      var.seeds = get_seeds(v.at("seeds"), where + ".seeds");
    } else if (!default_seeds.empty()) {
      var.seeds = default_seeds;
    } else {
      fail(where + ": no seeds (give \"seeds\" for the experiment or the variant)");
    }
    ex.variants.push_back(std::move(var));
  }
  return ex;
}

std::string experiment_json(const Experiment& ex) {
  nlohmann::ordered_json j;
  j["name"] = ex.name;
  if (!ex.title.empty()) j["title"] = ex.title;
  if (!ex.description.empty()) j["description"] = ex.description;
  j["episodes"] = ex.episodes;
  j["variants"] = nlohmann::ordered_json::array();
  for (const ExperimentVariant& v : ex.variants) {
    nlohmann::ordered_json jv;
    jv["name"] = v.name;
    jv["label"] = v.label;
    jv["seeds"] = v.seeds;
    jv["options"] = options_json(v.options);
    j["variants"].push_back(std::move(jv));
  }
  return j.dump(2) + "\n";
}

void override_episodes(Experiment& ex, std::uint64_t episodes) {
  if (episodes < 1 || episodes > kMaxEpisodes) fail("--episodes must be in [1, 1e8]");
  ex.episodes = episodes;
  for (ExperimentVariant& v : ex.variants) v.options.episodes = episodes;
}

void override_seeds(Experiment& ex, const std::vector<std::uint64_t>& seeds) {
  if (seeds.empty()) fail("--seeds: no seeds");
  check_unique(seeds, "--seeds");
  for (ExperimentVariant& v : ex.variants) v.seeds = seeds;
}

void override_math(Experiment& ex, sim::MathLibrary math) {
  for (ExperimentVariant& v : ex.variants) v.options.math = math;
}

std::string incompatibility(const Experiment& existing, const Experiment& wanted) {
  // Another experiment's runs would be mixed into this one's report (it reads every runs/*/seed-*).
  if (existing.name != wanted.name) {
    return "it is experiment '" + existing.name + "', this is '" + wanted.name + "'";
  }
  if (existing.episodes != wanted.episodes) {
    return "its runs have " + std::to_string(existing.episodes) + " episodes, this experiment asks for " +
           std::to_string(wanted.episodes);
  }
  for (const ExperimentVariant& w : wanted.variants) {
    for (const ExperimentVariant& e : existing.variants) {
      if (e.name == w.name && learning_fingerprint(e.options) != learning_fingerprint(w.options)) {
        return "variant '" + w.name + "' has other learning options there";
      }
    }
  }
  return "";
}

Experiment merged_experiment(const Experiment& existing, const Experiment& wanted) {
  Experiment merged = wanted;
  const auto add_seeds = [](ExperimentVariant& into, const std::vector<std::uint64_t>& seeds) {
    for (std::uint64_t seed : seeds) {
      if (std::find(into.seeds.begin(), into.seeds.end(), seed) == into.seeds.end()) into.seeds.push_back(seed);
    }
    if (into.seeds.size() > kMaxSeeds) {
      fail("variant '" + into.name + "': more than " + std::to_string(kMaxSeeds) + " seeds in this directory");
    }
  };
  for (ExperimentVariant& v : merged.variants) {
    for (const ExperimentVariant& e : existing.variants) {
      if (e.name != v.name) continue;
      const std::vector<std::uint64_t> asked = v.seeds;
      v.seeds = e.seeds;
      add_seeds(v, asked);
    }
  }
  for (const ExperimentVariant& e : existing.variants) {
    const auto same = [&e](const ExperimentVariant& v) { return v.name == e.name; };
    if (std::none_of(merged.variants.begin(), merged.variants.end(), same)) merged.variants.push_back(e);
  }
  return merged;
}

std::vector<SweepRun> sweep_runs(const Experiment& ex) {
  std::vector<SweepRun> runs;
  std::size_t most = 0;
  for (const ExperimentVariant& v : ex.variants) most = std::max(most, v.seeds.size());
  for (std::size_t i = 0; i < most; ++i) {
    for (std::size_t vi = 0; vi < ex.variants.size(); ++vi) {
      const ExperimentVariant& v = ex.variants[vi];
      if (i >= v.seeds.size()) continue;
      SweepRun r;
      r.variant = vi;
      r.seed = v.seeds[i];
      r.relative = std::filesystem::path("runs") / v.name / ("seed-" + std::to_string(r.seed));
      r.options = v.options;
      r.options.seed = r.seed;
      r.options.episodes = ex.episodes;
      r.options.workers = 1;
      runs.push_back(std::move(r));
    }
  }
  return runs;
}

std::vector<std::string> train_command(const std::string& lander, const TrainOptions& o, const std::filesystem::path& out) {
  // --name=value throughout, so that a negative number is never taken for a flag.
  std::vector<std::string> argv = {lander, "train"};
  auto opt = [&](const char* name, const std::string& value) { argv.push_back(std::string(name) + "=" + value); };
  opt("--episodes", std::to_string(o.episodes));
  opt("--seed", std::to_string(o.seed));
  opt("--workers", std::to_string(o.workers));
  opt("--lambda", cli_number(o.coder.lambda));
  opt("--alpha-v", cli_number(o.agent.alpha_v));
  opt("--alpha-u", cli_number(o.agent.alpha_u));
  if (!o.agent.truncated) argv.emplace_back("--no-truncation");
  opt("--subsets", format_subsets(parse_subsets(o.coder.subsets)));
  opt("--exponent", cli_number(o.coder.exponent));
  opt("--hash-bits", std::to_string(o.coder.hash_bits));
  opt("--threshold", cli_number(o.coder.threshold));
  opt("--variant", std::string(sim::to_string(o.variant)));
  if (o.math != sim::MathLibrary::libm) opt("--math", std::string(sim::to_string(o.math)));
  opt("--checkpoint-every", std::to_string(o.checkpoint_every));
  opt("--out", out.string());
  return argv;
}

std::string shell_quote(std::string_view w) {
  const bool plain = !w.empty() && std::all_of(w.begin(), w.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || std::strchr("_./=,:+-@%", c) != nullptr;
  });
  if (plain) return std::string(w);
  std::string out = "'";
  for (char c : w) {
    if (c == '\'') {
      out += "'\\''";
    } else {
      out += c;
    }
  }
  return out + "'";
}

std::string shell_command(const std::vector<std::string>& argv) {
  std::string out;
  for (const std::string& w : argv) out += (out.empty() ? "" : " ") + shell_quote(w);
  return out;
}

}  // namespace lander::learn
