#include "lander/learn/report.hpp"

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "lander/learn/experiment.hpp"
#include "lander/learn/files.hpp"
#include "lander/learn/json_line.hpp"
#include "lander/learn/stats.hpp"
#include "lander/learn/trainer.hpp"

namespace lander::learn {

namespace fs = std::filesystem;

namespace {

struct RunLog {
  std::vector<double> returns;
  std::vector<std::uint8_t> landed;
  bool partial_row = false;  // the text ends in a row without its newline
};

// Streams the two columns the report needs out of an episode log (the trainer's format).
RunLog read_episodes(const fs::path& path) {
  const std::string text = read_text_file(path, kEpisodeLogInput);
  const std::string_view header(kEpisodesHeader);
  if (text.compare(0, header.size(), header) != 0) throw std::runtime_error(path.string() + ": not an episode log (bad header)");
  RunLog log;
  std::size_t pos = header.size();
  std::uint64_t line = 1;
  while (pos < text.size()) {
    ++line;
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) {  // a row cut short by a crash is not an episode
      log.partial_row = true;
      break;
    }
    const std::string_view row(text.data() + pos, end - pos);
    pos = end + 1;
    auto bad = [&](const char* what) {
      return std::runtime_error(path.string() + ": line " + std::to_string(line) + ": " + what);
    };
    std::uint64_t number = 0;
    EpisodeRecord r;
    if (const char* why = parse_episode_row(row, number, r)) throw bad(why);
    if (number != log.returns.size() + 1) throw bad("episodes out of order");
    log.returns.push_back(r.ret);
    log.landed.push_back(r.outcome == sim::Outcome::landed);
  }
  return log;
}

// "seed-S", S in decimal as the sweep writes it: "seed-02" is not seed 2's run.
bool parse_seed_dir(const std::string& name, std::uint64_t& seed) {
  if (name.rfind("seed-", 0) != 0 || name.size() == 5) return false;
  if (name[5] == '0' && name.size() > 6) return false;
  const char* b = name.data() + 5;
  const char* e = name.data() + name.size();
  const auto r = std::from_chars(b, e, seed);
  return r.ec == std::errc() && r.ptr == e;
}

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}
std::string num(double v) { return JsonLine::number(v); }  // 17 digits, exact

struct Stat {
  const char* key;
  const char* what;  // in messages
  std::vector<double> (*values)(const ReportVariant&, std::uint64_t episodes, std::uint64_t late);
};

std::vector<double> final_cumulative(const ReportVariant& v, std::uint64_t episodes, std::uint64_t) {
  std::vector<double> out;
  for (const auto& r : v.returns) {
    double sum = 0.0;  // in episode order, as the trainer's summary.json sums
    for (std::uint64_t i = 0; i < episodes; ++i) sum += r[i];
    out.push_back(sum);
  }
  return out;
}
std::vector<double> late_return(const ReportVariant& v, std::uint64_t episodes, std::uint64_t late) {
  std::vector<double> out;
  for (const auto& r : v.returns) {
    double sum = 0.0;
    for (std::uint64_t i = episodes - late; i < episodes; ++i) sum += r[i];
    out.push_back(sum / static_cast<double>(late));
  }
  return out;
}
std::vector<double> late_landing(const ReportVariant& v, std::uint64_t episodes, std::uint64_t late) {
  std::vector<double> out;
  for (const auto& r : v.landed) {
    std::uint64_t n = 0;
    for (std::uint64_t i = episodes - late; i < episodes; ++i) n += r[i];
    out.push_back(static_cast<double>(n) / static_cast<double>(late));
  }
  return out;
}
constexpr Stat kStats[] = {{"final_cumulative_return", "the final cumulative return", final_cumulative},
                           {"late_mean_return", "the late mean return", late_return},
                           {"late_landing_rate", "the late landing rate", late_landing}};

std::uint64_t effective(std::uint64_t want, std::uint64_t episodes) { return std::min(want, episodes); }

// Per episode index: mean and SE over runs of f(run, episode).
template <class F>
void per_episode(const ReportVariant& v, std::uint64_t from, std::uint64_t to, F f,
                 const std::function<void(std::uint64_t, const MeanSe&)>& emit) {
  std::vector<double> x(v.returns.size());
  for (std::uint64_t e = from; e < to; ++e) {
    for (std::size_t r = 0; r < x.size(); ++r) x[r] = f(r, e);
    emit(e, mean_se(x));
  }
}

// A statistic over runs that is not finite is refused: JSON would hold null for it and the CSV
// files "null", and the tables would disagree with them. `episode` 0: a statistic of whole runs.
void require_finite(const MeanSe& m, const ReportVariant& v, const char* what, std::uint64_t episode = 0) {
  const char* part = !std::isfinite(m.mean) ? "the mean over runs"
                     : !std::isfinite(m.sd) ? "the standard deviation over runs"
                     : !std::isfinite(m.mean - 2 * m.se) || !std::isfinite(m.mean + 2 * m.se) ? "mean ± 2 SE over runs"
                                                                                             : nullptr;
  if (part == nullptr) return;
  throw std::runtime_error("variant '" + v.name + "': " + part + " of " + what +
                           (episode ? " at episode " + std::to_string(episode) : std::string()) + " overflows");
}

// Prefix sums per run: cumulative return and landings up to and including each episode.
struct Prefix {
  std::vector<std::vector<double>> ret;
  std::vector<std::vector<std::uint32_t>> land;
};
// The name of run r of v in messages: its episode log.
std::string run_name(const ReportVariant& v, std::size_t r) {
  return r < v.logs.size() ? v.logs[r].string() : "variant '" + v.name + "' seed " + std::to_string(v.seeds[r]);
}

Prefix prefix(const ReportVariant& v, std::uint64_t episodes) {
  Prefix p;
  for (std::size_t r = 0; r < v.returns.size(); ++r) {
    std::vector<double> c(episodes);
    std::vector<std::uint32_t> l(episodes);
    double sum = 0.0;
    std::uint32_t n = 0;
    for (std::uint64_t i = 0; i < episodes; ++i) {
      sum += v.returns[r][i];
      // Every return is finite (read_episodes), but two near DBL_MAX sum to infinity.
      if (!std::isfinite(sum)) {
        throw std::runtime_error(run_name(v, r) + ": episode " + std::to_string(i + 1) + ": the cumulative return overflows");
      }
      n += v.landed[r][i];
      c[i] = sum;
      l[i] = n;
    }
    p.ret.push_back(std::move(c));
    p.land.push_back(std::move(l));
  }
  return p;
}

// ---- figures

const char* const kColours[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f"};

struct Series {
  std::string label, colour;
  std::vector<std::array<double, 4>> points;  // x, y, lower, upper
};

// `png` and `svg`: the quoted names of the files it draws.
std::string gnuplot_script(const std::string& name, const std::string& title, const std::string& ylabel,
                           const std::string& key, const std::vector<Series>& series, const std::string& png,
                           const std::string& svg) {
  std::string s = "# " + name + ": written by `lander report`; `gnuplot " + name + ".gp` redraws " + name +
                  ".png and " + name + ".svg.\nset encoding utf8\n";
  for (std::size_t i = 0; i < series.size(); ++i) {
    s += "$v" + std::to_string(i) + " << EOD\n";
    for (const auto& p : series[i].points) {
      char buf[128];
      std::snprintf(buf, sizeof buf, "%.9g %.9g %.9g %.9g\n", p[0], p[1], p[2], p[3]);
      s += buf;
    }
    s += "EOD\n";
  }
  s += "set title " + gnuplot_quote(title) + " noenhanced\nset xlabel 'episode'\nset ylabel " + gnuplot_quote(ylabel) +
       "\nset key " + key + " noenhanced\nset grid\nset format x '%.0f'\nset style fill transparent solid 0.22 noborder\n";
  if (!series.empty() && series[0].points.size() == 1) {  // one full window only: give the axis a width
    const double x = series[0].points[0][0];
    s += "set xrange [" + std::to_string(x - 1) + ":" + std::to_string(x + 1) + "]\nset xtics 1\n";
    // And the y axis a height where the points span none (a single run's one point: its band has
    // no width), which gnuplot would widen itself, with a warning on stderr.
    double lo = series[0].points[0][2], hi = series[0].points[0][3];
    for (const Series& sr : series) {
      if (sr.points.empty()) continue;
      lo = std::min({lo, sr.points[0][1], sr.points[0][2]});
      hi = std::max({hi, sr.points[0][1], sr.points[0][3]});
    }
    if (hi - lo < 1e-9 * std::max(1.0, std::abs(hi))) {
      const double pad = std::max(0.05 * std::abs(hi), 0.01);
      char buf[96];
      std::snprintf(buf, sizeof buf, "set yrange [%.9g:%.9g]\n", lo - pad, hi + pad);
      s += buf;
    }
  }
  const std::string style =
      !series.empty() && series[0].points.size() == 1 ? "with points pt 7 ps 1.5" : "with lines lw 2";
  std::string plot = "plot ";
  for (std::size_t i = 0; i < series.size(); ++i) {
    const std::string v = "$v" + std::to_string(i);
    const std::string c = gnuplot_quote(series[i].colour);
    if (i) plot += ", \\\n     ";
    plot += v + " using 1:3:4 with filledcurves lc rgb " + c + " notitle, \\\n     " + v +
            " using 1:2 " + style + " lc rgb " + c + " title " + gnuplot_quote(series[i].label);
  }
  s += "set terminal pngcairo size 960,600 noenhanced font ',11'\nset output " + png + "\n" + plot + "\n";
  s += "set terminal svg size 960,600 noenhanced font ',11'\nset output " + svg + "\nreplot\nunset output\n";
  return s;
}

// Every `stride`-th point and the last: a figure needs no more than about 1,000 points a curve.
template <class F>
std::vector<std::array<double, 4>> thin(std::uint64_t from, std::uint64_t to, F point) {
  std::vector<std::array<double, 4>> out;
  const std::uint64_t stride = std::max<std::uint64_t>(1, (to - from + 999) / 1000);
  for (std::uint64_t e = from; e < to; e += stride) out.push_back(point(e));
  if (out.empty() || out.back()[0] != static_cast<double>(to)) out.push_back(point(to - 1));
  return out;
}

std::string neither(const fs::path& dir) {
  return "'" + printable_path(dir) + "' is neither a sweep directory (runs/) nor a run directory (episodes.csv)";
}

void check_options(const ReportOptions& options) {
  if (options.window < 1 || options.late < 1) throw std::invalid_argument("--window and --late must be at least 1");
}

// The lengths of the runs used, and the shortest one, which the report's length is.
struct RunLengths {
  std::uint64_t shortest = UINT64_MAX, longest = 0;
  fs::path shortest_run;
  void add(const fs::path& run, std::uint64_t episodes) {
    if (episodes < shortest) {
      shortest = episodes;
      shortest_run = run;
    }
    longest = std::max(longest, episodes);
  }
};

// Empty when a finished run's log is whole: every row complete, and as many episodes as its
// summary.json says it finished (the trainer writes the log, then the summary). Otherwise the
// defect, which would cut every run of the report to this one's length.
std::string finished_log_defect(const fs::path& run, const RunLog& log) {
  std::uint64_t finished = 0;
  try {
    finished = nlohmann::json::parse(read_text_file(run / "summary.json", kSummaryInput)).at("episodes").get<std::uint64_t>();
  } catch (const std::exception& e) {
    return std::string("its summary.json cannot be read (") + e.what() + ")";
  }
  if (log.partial_row) return "its episodes.csv ends in a partial row, though the run is finished";
  if (log.returns.size() != finished) {
    return "its episodes.csv holds " + std::to_string(log.returns.size()) + " episodes, its summary.json " +
           std::to_string(finished);
  }
  return "";
}

// One finished (or, for run directories, still running) run's log joins its variant. A finished
// run whose log is not whole does not: the defect is returned (empty when the run joined).
std::string append_run(Report& rep, ReportVariant& v, std::uint64_t seed, const fs::path& run, RunLengths& lengths) {
  RunLog log = read_episodes(run / "episodes.csv");
  if (log.returns.empty()) throw std::runtime_error((run / "episodes.csv").string() + ": no episodes");
  if (fs::exists(run / "summary.json")) {
    if (std::string defect = finished_log_defect(run, log); !defect.empty()) return defect;
  }
  lengths.add(run, log.returns.size());
  v.seeds.push_back(seed);
  v.logs.push_back(run / "episodes.csv");
  v.returns.push_back(std::move(log.returns));
  v.landed.push_back(std::move(log.landed));
  const std::string build = run_build(run);
  ++rep.builds[build];
  rep.code_builds.insert(run_build(run, &BuildId::code));
  rep.library_builds[std::string(sim::to_string(run_math_library(run)))].insert(build);
  return "";
}

// Runs of different builds need not compute the same thing (a learner change): say so.
void warn_of_builds(Report& rep) {
  const bool libraries_differ = std::any_of(rep.library_builds.begin(), rep.library_builds.end(),
                                            [](const auto& library) { return library.second.size() > 1; });
  if (rep.code_builds.size() < 2 && !libraries_differ) return;
  std::string list;
  for (const auto& [build, count] : rep.builds) list += (list.empty() ? "" : "; ") + std::to_string(count) + " by " + build;
  rep.warnings.push_back("the runs were trained by " + std::to_string(rep.builds.size()) +
                         " different builds, whose curves need not agree: " + list);
}

// Runs of different lengths are compared over the episodes they all have.
void use_common_length(Report& rep, const RunLengths& lengths) {
  if (lengths.shortest != lengths.longest) {
    rep.warnings.push_back("runs have " + std::to_string(lengths.shortest) + " to " + std::to_string(lengths.longest) +
                           " episodes: the report uses the first " + std::to_string(lengths.shortest) +
                           " of each (the shortest: " + printable_path(lengths.shortest_run) + ")");
  }
  rep.episodes = lengths.shortest;
}

}  // namespace

Report build_report(const fs::path& dir, const ReportOptions& options) {
  check_options(options);
  Report rep;
  rep.title = dir.filename().string();
  if (rep.title.empty()) rep.title = fs::absolute(dir).parent_path().filename().string();
  std::vector<std::pair<std::string, std::string>> order;  // name, label from experiment.json
  std::map<std::string, ExperimentVariant> declared;        // name: the options and seeds of its runs
  const fs::path ex_file = dir / "experiment.json";
  if (fs::exists(ex_file)) {
    // Refused, not ignored, as `lander sweep` refuses it: without it, runs of another variant or
    // seed that it would leave out would be averaged in.
    Experiment ex;
    try {
      ex = parse_experiment(read_text_file(ex_file, kSweepExperimentInput));
    } catch (const std::exception& e) {
      throw std::runtime_error(printable_path(ex_file) + ": " + e.what());
    }
    rep.title = ex.title.empty() ? ex.name : ex.title;
    for (const ExperimentVariant& v : ex.variants) {
      order.emplace_back(v.name, v.label);
      declared[v.name] = v;
    }
  }
  const fs::path runs = dir / "runs";
  if (!fs::is_directory(runs)) throw std::invalid_argument(neither(dir));
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(runs)) {
    if (entry.is_directory()) names.push_back(entry.path().filename().string());
  }
  std::sort(names.begin(), names.end());
  // The experiment's order first, then any other variant found on disk.
  std::vector<std::pair<std::string, std::string>> variants;
  for (const auto& [n, l] : order) {
    if (std::find(names.begin(), names.end(), n) != names.end()) {
      variants.emplace_back(n, l);
    } else {
      rep.not_started += declared[n].seeds.size();
      rep.warnings.push_back("variant '" + printable(n) + "' of experiment.json has no runs yet: left out");
    }
  }
  for (const std::string& n : names) {
    if (std::none_of(variants.begin(), variants.end(), [&](const auto& v) { return v.first == n; })) {
      variants.emplace_back(n, n);
      if (!declared.empty()) {
        rep.warnings.push_back("runs/" + printable(n) + " is no variant of experiment.json: reported as it is");
      }
    }
  }
  RunLengths lengths;
  for (const auto& [name, label] : variants) {
    ReportVariant v;
    v.name = name;
    v.label = label;
    const std::string where = "runs/" + printable(name) + "/";
    std::vector<std::uint64_t> seeds;
    for (const auto& entry : fs::directory_iterator(runs / name)) {
      std::uint64_t seed = 0;
      const std::string file = entry.path().filename().string();
      if (entry.is_directory() && parse_seed_dir(file, seed)) {
        seeds.push_back(seed);
      } else if (entry.is_directory() && file.rfind("seed-", 0) == 0) {
        rep.warnings.push_back(where + printable(file) + " is no run's name (seed-S, S in decimal without leading zeros): left out");
      }
    }
    std::sort(seeds.begin(), seeds.end());
    if (const auto it = declared.find(name); it != declared.end()) {
      for (std::uint64_t s : it->second.seeds) rep.not_started += !std::binary_search(seeds.begin(), seeds.end(), s);
    }
    for (std::uint64_t seed : seeds) {
      const fs::path run = runs / name / ("seed-" + std::to_string(seed));
      if (!fs::exists(run / "summary.json")) {
        ++rep.unfinished;
        continue;
      }
      // A run the experiment's variant did not make (copied in, or left from an older
      // experiment.json) would be averaged into the variant's curve: it is left out.
      // (A run without config.json, such as a log written by other tools, cannot be told; it stays.)
      if (const auto it = declared.find(name); it != declared.end() && fs::exists(run / "config.json")) {
        TrainOptions wanted = it->second.options, saved;
        std::string unreadable;
        try {
          saved = load_run_options(run);
          wanted.seed = saved.seed;
        } catch (const std::exception& e) {
          unreadable = e.what();
        }
        if (!unreadable.empty()) {
          rep.warnings.push_back(where + "seed-" + std::to_string(seed) + ": its config.json cannot be read (" +
                                 unreadable + "): left out");
          continue;
        }
        if (saved.seed != seed || fingerprint(saved) != fingerprint(wanted)) {
          rep.warnings.push_back(where + "seed-" + std::to_string(seed) + " was not trained with variant '" +
                                 printable(name) + "' of experiment.json (its config.json differs): left out");
          continue;
        }
      }
      if (const std::string defect = append_run(rep, v, seed, run, lengths); !defect.empty()) {
        rep.warnings.push_back(where + "seed-" + std::to_string(seed) + ": " + defect +
                               ": left out (remove its directory, and the sweep trains it again)");
      }
    }
    if (v.seeds.empty()) {
      rep.warnings.push_back("variant '" + name + "' has no finished run: left out");
      continue;
    }
    rep.variants.push_back(std::move(v));
  }
  if (rep.variants.empty()) {
    throw std::invalid_argument("no finished runs under '" + runs.string() +
                                "' (a run is finished when its directory holds summary.json)");
  }
  if (rep.unfinished > 0) {
    rep.warnings.push_back(std::to_string(rep.unfinished) + " unfinished runs (no summary.json) left out");
  }
  if (rep.not_started > 0) {
    rep.warnings.push_back(std::to_string(rep.not_started) + " runs that experiment.json declares have not started");
  }
  warn_of_builds(rep);
  use_common_length(rep, lengths);
  return rep;
}

bool is_run_directory(const fs::path& dir) { return fs::is_regular_file(dir / "episodes.csv"); }

namespace {
// Each run's label: the fewest trailing components of its path that tell it from the other runs
// ("a/s1" and "b/s1", where the last component alone would be "s1" twice); the whole path if none do.
std::vector<std::string> run_labels(const std::vector<fs::path>& dirs) {
  std::vector<std::vector<std::string>> parts;  // components, last first
  for (const fs::path& dir : dirs) {
    std::vector<std::string> p;
    for (const fs::path& c : fs::absolute(dir).lexically_normal())
      if (!c.empty() && c != "/") p.insert(p.begin(), c.string());  // "runs/a/" ends in an empty one
    parts.push_back(std::move(p));
  }
  const auto suffix = [](const std::vector<std::string>& p, std::size_t k) {
    std::string out;
    for (std::size_t i = std::min(k, p.size()); i-- > 0;) out += out.empty() ? p[i] : "/" + p[i];
    return out;
  };
  std::vector<std::string> labels;
  for (std::size_t i = 0; i < dirs.size(); ++i) {
    std::size_t k = 1;
    const auto clashes = [&](std::size_t depth) {
      for (std::size_t j = 0; j < dirs.size(); ++j)
        if (j != i && suffix(parts[j], depth) == suffix(parts[i], depth)) return true;
      return false;
    };
    while (k < parts[i].size() && clashes(k)) ++k;
    labels.push_back(parts[i].empty() ? dirs[i].string() : suffix(parts[i], k));
  }
  return labels;
}
}  // namespace

Report build_run_report(const std::vector<fs::path>& dirs, const ReportOptions& options) {
  check_options(options);
  if (dirs.empty()) throw std::invalid_argument("no run directory given");
  const std::vector<std::string> labels = run_labels(dirs);
  Report rep;
  rep.title = dirs.size() == 1 ? labels[0] : std::to_string(dirs.size()) + " runs";
  RunLengths lengths;
  for (std::size_t i = 0; i < dirs.size(); ++i) {
    const fs::path& dir = dirs[i];
    if (!is_run_directory(dir)) throw std::invalid_argument(neither(dir));
    for (std::size_t k = 0; k < i; ++k) {
      std::error_code ec;
      if (fs::equivalent(dirs[k], dir, ec)) {
        throw std::invalid_argument("'" + printable_path(dirs[k]) + "' and '" + printable_path(dir) +
                                    "' are the same run: give each run once");
      }
    }
    ReportVariant v;
    v.label = labels[i];
    v.name = v.label;
    std::replace(v.name.begin(), v.name.end(), '/', '-');  // a file and column name: "a-s1"
    const auto taken = [&rep](const std::string& n) {
      return std::any_of(rep.variants.begin(), rep.variants.end(), [&n](const ReportVariant& o) { return o.name == n; });
    };
    if (!valid_experiment_name(v.name) || taken(v.name)) v.name = "run-" + std::to_string(i + 1);
    std::uint64_t seed = 0;
    try {
      seed = load_run_options(dir).seed;
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error((dir / "config.json").string() + ": " + e.what());
    }
    if (const std::string defect = append_run(rep, v, seed, dir, lengths); !defect.empty()) {
      throw std::runtime_error("run '" + printable_path(dir) + "': " + defect);
    }
    if (!fs::exists(dir / "summary.json")) {
      rep.warnings.push_back("run '" + dir.string() + "' is unfinished (no summary.json): its " +
                             std::to_string(v.returns.back().size()) + " episodes so far");
    }
    rep.variants.push_back(std::move(v));
  }
  warn_of_builds(rep);
  use_common_length(rep, lengths);
  return rep;
}

std::string report_json(const Report& rep, const ReportOptions& options) {
  const std::uint64_t late = effective(options.late, rep.episodes);
  nlohmann::ordered_json j;
  j["title"] = rep.title;
  j["episodes"] = rep.episodes;
  j["window"] = effective(options.window, rep.episodes);
  j["late"] = late;
  j["se"] = "standard deviation over runs (ddof 0) / sqrt(n)";
  j["welch"] = "two-sided Welch t-test, ddof 1 variances, Welch-Satterthwaite dof";
  j["unfinished_runs_left_out"] = rep.unfinished;
  j["declared_runs_not_started"] = rep.not_started;
  std::map<std::string, std::vector<std::vector<double>>> values;  // stat -> [variant] -> runs
  nlohmann::ordered_json vars = nlohmann::ordered_json::array();
  for (const ReportVariant& v : rep.variants) {
    nlohmann::ordered_json jv;
    jv["name"] = v.name;
    jv["label"] = v.label;
    jv["n"] = v.seeds.size();
    jv["seeds"] = v.seeds;
    for (const Stat& s : kStats) {
      const std::vector<double> x = s.values(v, rep.episodes, late);
      for (std::size_t r = 0; r < x.size(); ++r) {
        if (!std::isfinite(x[r])) throw std::runtime_error(run_name(v, r) + ": " + s.what + " overflows");
      }
      const MeanSe m = mean_se(x);
      require_finite(m, v, s.what);
      nlohmann::ordered_json js;
      js["mean"] = m.mean;
      js["se"] = m.se;
      js["sd"] = m.sd;
      js["n"] = m.n;
      js["min"] = *std::min_element(x.begin(), x.end());
      js["max"] = *std::max_element(x.begin(), x.end());
      jv[s.key] = js;
      values[s.key].push_back(x);
    }
    vars.push_back(jv);
  }
  j["variants"] = vars;
  nlohmann::ordered_json tests = nlohmann::ordered_json::array();
  for (const Stat& s : kStats) {
    for (std::size_t a = 0; a < rep.variants.size(); ++a) {
      for (std::size_t b = a + 1; b < rep.variants.size(); ++b) {
        const Welch w = welch_t_test(values[s.key][a], values[s.key][b]);
        nlohmann::ordered_json jt;
        jt["statistic"] = s.key;
        jt["a"] = rep.variants[a].name;
        jt["b"] = rep.variants[b].name;
        auto finite = [](double x) { return std::isfinite(x) ? nlohmann::ordered_json(x) : nlohmann::ordered_json(); };
        jt["difference"] = finite(w.difference);
        jt["t"] = std::isnan(w.t) ? nlohmann::ordered_json() : std::isinf(w.t) ? nlohmann::ordered_json(w.t > 0 ? "inf" : "-inf")
                                                                            : nlohmann::ordered_json(w.t);
        jt["dof"] = finite(w.dof);
        jt["p"] = finite(w.p);
        tests.push_back(jt);
      }
    }
  }
  j["tests"] = tests;
  j["builds"] = rep.builds;
  j["warnings"] = rep.warnings;
  return j.dump(2) + "\n";
}

namespace {
// table.md: the numbers of report.json for people.
std::string table_md(const Report& rep, const std::string& json_text, std::uint64_t late) {
  const auto j = nlohmann::json::parse(json_text);
  std::string md = "### " + rep.title + "\n\n";
  md += "After " + std::to_string(rep.episodes) + " episodes; mean ± SE over n runs (SE: ddof 0); late = the last " +
        std::to_string(late) + " episodes.\n\n";
  md += "| variant | n | final cumulative return | ± 2 SE | mean return, late | landing rate, late |\n";
  md += "|---|---:|---:|---:|---:|---:|\n";
  for (const auto& v : j["variants"]) {
    const auto& c = v["final_cumulative_return"];
    const auto& r = v["late_mean_return"];
    const auto& l = v["late_landing_rate"];
    // One run has no spread to give: "—", where 0 would read as certainty.
    const bool one = v["n"].get<std::size_t>() < 2;
    const auto se = [one](const char* f, double x) { return one ? std::string("—") : fmt(f, x); };
    md += "| " + v["label"].get<std::string>() + " | " + std::to_string(v["n"].get<std::size_t>()) + " | " +
          fmt("%.1f", c["mean"].get<double>()) + " | " + se("%.1f", 2 * c["se"].get<double>()) + " | " +
          fmt("%.4f", r["mean"].get<double>()) + " ± " + se("%.4f", r["se"].get<double>()) + " | " +
          fmt("%.2f", 100 * l["mean"].get<double>()) + " ± " + se("%.2f", 100 * l["se"].get<double>()) + " % |\n";
  }
  if (rep.variants.size() > 1) {
    md += "\nWelch's t-test (two-sided):\n\n| statistic | a | b | a − b | t | dof | p |\n|---|---|---|---:|---:|---:|---:|\n";
    for (const auto& t : j["tests"]) {
      auto cell = [](const nlohmann::json& x, const char* f) {
        return x.is_number() ? fmt(f, x.get<double>()) : x.is_string() ? x.get<std::string>() : std::string("—");
      };
      const bool returns_stat = t["statistic"] != "final_cumulative_return";
      md += "| " + t["statistic"].get<std::string>() + " | " + t["a"].get<std::string>() + " | " +
            t["b"].get<std::string>() + " | " + cell(t["difference"], returns_stat ? "%.4f" : "%.1f") + " | " +
            cell(t["t"], "%.2f") + " | " + cell(t["dof"], "%.1f") + " | " + cell(t["p"], "%.2g") + " |\n";
    }
  }
  for (const std::string& w : rep.warnings) md += "\nWarning: " + w + "\n";
  return md;
}
}  // namespace

std::vector<fs::path> write_report(const Report& rep, const fs::path& out, const ReportOptions& options) {
  // Everything is computed before the first file is written: a statistic that overflows stops the
  // report with an earlier one in `out` whole, rather than half rewritten with nulls.
  const std::uint64_t E = rep.episodes;
  const std::uint64_t W = effective(options.window, E);
  const std::uint64_t late = effective(options.late, E);
  std::string curves = "variant,episode,n,mean,se,lower,upper\n";
  std::string landing = "variant,episode,n,rate,se\n";
  std::string returns = "variant,episode,n,mean,se\n";
  std::vector<Series> cum_series, land_series, ret_series;
  for (std::size_t vi = 0; vi < rep.variants.size(); ++vi) {
    const ReportVariant& v = rep.variants[vi];
    const Prefix p = prefix(v, E);
    const std::string n = std::to_string(v.seeds.size());
    std::vector<MeanSe> cum(E), land(E), ret(E);
    auto window_land = [&](std::size_t r, std::uint64_t e) {
      const std::uint32_t before = e >= W ? p.land[r][e - W] : 0;
      return static_cast<double>(p.land[r][e] - before) / static_cast<double>(W);
    };
    auto window_ret = [&](std::size_t r, std::uint64_t e) {
      return (p.ret[r][e] - (e >= W ? p.ret[r][e - W] : 0.0)) / static_cast<double>(W);
    };
    per_episode(v, 0, E, [&](std::size_t r, std::uint64_t e) { return p.ret[r][e]; },
                [&](std::uint64_t e, const MeanSe& m) {
                  require_finite(m, v, "the cumulative return", e + 1);
                  cum[e] = m;
                  curves += v.name + "," + std::to_string(e + 1) + "," + n + "," + num(m.mean) + "," + num(m.se) + "," +
                            num(m.mean - 2 * m.se) + "," + num(m.mean + 2 * m.se) + "\n";
                });
    // Full windows only: the first W - 1 episodes have none.
    per_episode(v, W - 1, E, window_land, [&](std::uint64_t e, const MeanSe& m) {
      land[e] = m;
      landing += v.name + "," + std::to_string(e + 1) + "," + n + "," + num(m.mean) + "," + num(m.se) + "\n";
    });
    per_episode(v, W - 1, E, window_ret, [&](std::uint64_t e, const MeanSe& m) {
      require_finite(m, v, "the mean return over the window", e + 1);
      ret[e] = m;
      returns += v.name + "," + std::to_string(e + 1) + "," + n + "," + num(m.mean) + "," + num(m.se) + "\n";
    });
    const std::string label = v.label + " (n = " + n + ")";
    const std::string colour = kColours[vi % std::size(kColours)];
    auto band = [](const std::vector<MeanSe>& m, double scale) {
      return [&m, scale](std::uint64_t e) {
        return std::array<double, 4>{static_cast<double>(e + 1), scale * m[e].mean, scale * (m[e].mean - 2 * m[e].se),
                                     scale * (m[e].mean + 2 * m[e].se)};
      };
    };
    cum_series.push_back({label, colour, thin(0, E, band(cum, 1.0))});
    land_series.push_back({label, colour, thin(W - 1, E, band(land, 100.0))});
    ret_series.push_back({label, colour, thin(W - 1, E, band(ret, 1.0))});
  }
  const std::string json_text = report_json(rep, options);
  const std::string md = table_md(rep, json_text, late);
  // Legends below the plot: the curves cross every corner of it at some point.
  const std::string figs[3][3] = {{"cumulative", "cumulative return", "outside below"},
                                  {"landing", "landing rate (%), last " + std::to_string(W) + " episodes", "outside below"},
                                  {"returns", "mean return, last " + std::to_string(W) + " episodes", "outside below"}};
  const std::vector<Series>* series[3] = {&cum_series, &land_series, &ret_series};
  // The .gp files draw into NAME.png and NAME.svg beside them; lander runs the same scripts with
  // temporary files instead (draw_pictures), whose names are checked here, before any file is written.
  const auto script = [&](int i, const std::string& png, const std::string& svg) {
    return gnuplot_script(figs[i][0], rep.title, figs[i][1], figs[i][2], *series[i], png, svg);
  };
  std::string scripts[3];
  if (options.figures) gnuplot_quote(fs::absolute(out).string());  // throws for a control character
  for (int i = 0; options.figures && i < 3; ++i) {
    scripts[i] = script(i, gnuplot_quote(figs[i][0] + ".png"), gnuplot_quote(figs[i][0] + ".svg"));
  }

  fs::create_directories(out);
  // The figures first, each picture renamed into place whole, then the tables: gnuplot missing or
  // failing (a full disk) leaves the earlier report's tables beside its figures, not new tables
  // beside old figures. With --no-figures the earlier figures would be stale: they are removed.
  std::vector<fs::path> removed;
  for (int i = 0; i < 3; ++i) {
    const fs::path gp = out / (figs[i][0] + ".gp");
    const std::vector<fs::path> pictures = {out / (figs[i][0] + ".png"), out / (figs[i][0] + ".svg")};
    if (!options.figures) {
      for (const fs::path& old : {pictures[0], pictures[1], gp}) {
        std::error_code ec;
        if (!fs::is_regular_file(fs::symlink_status(old, ec))) continue;
        if (fs::remove(old, ec)) removed.push_back(old);
        if (ec) throw std::runtime_error("cannot remove the earlier figure '" + printable_path(old) + "': " + ec.message());
      }
      continue;
    }
    const GnuplotRun run{options.gnuplot, "is gnuplot installed? --no-figures skips the figures", gp.string(), ""};
    draw_pictures(run, pictures, [&](const std::vector<std::string>& outputs) { return script(i, outputs[0], outputs[1]); });
    write_file_atomically(gp, scripts[i]);
  }
  write_file_atomically(out / "curves.csv", curves);
  write_file_atomically(out / "landing.csv", landing);
  write_file_atomically(out / "returns.csv", returns);
  write_file_atomically(out / "report.json", json_text);
  write_file_atomically(out / "table.md", md);
  return removed;
}

// A double-quoted gnuplot string, in which \\ and \" stand for \ and ", and a backquote, which would
// run a shell command there, is written as the octal escape \140. Single quotes cannot hold every
// text: gnuplot 5.4 reads '''a' as '' followed by a', and 'a''''b' as 'a''' followed by b'. The end
// of the line ends any string and lets the rest run as commands, so control characters are refused.
std::string gnuplot_quote(std::string_view text) {
  std::string out = "\"";
  for (char c : text) {
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {
      throw std::invalid_argument("'" + printable(text) + "' has a control character, which no gnuplot string can hold");
    }
    if (c == '\\' || c == '"') out += '\\';
    if (c == '`') out += "\\140";
    else out += c;
  }
  return out + "\"";
}

namespace {

// `GNUPLOT SCRIPT`, gnuplot's output going to stderr.
void run_gnuplot(const GnuplotRun& run, const std::string& script) {
  pid_t pid = -1;
  {
    // Registered before a signal can come: lander ended by one ends gnuplot first, which would
    // otherwise go on drawing into the files the handler removes.
    const SignalsHeld held;
    pid = ::fork();
    if (pid < 0) throw std::runtime_error(std::string("cannot start gnuplot: ") + std::strerror(errno));
    if (pid == 0) {
      held.restore_in_child();
      // gnuplot's messages are for the user, and stdout is for lander's JSON line.
      if (::dup2(2, 1) < 0) ::_exit(126);
      ::execlp(run.gnuplot.c_str(), run.gnuplot.c_str(), script.c_str(), static_cast<char*>(nullptr));
      ::_exit(127);
    }
    kill_child_on_signal(pid);
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) {
      kill_child_on_signal(0);
      throw std::runtime_error(std::string("waiting for gnuplot: ") + std::strerror(errno));
    }
  }
  kill_child_on_signal(0);
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return;
  // Only 127 (the exec above failed) means gnuplot is missing; any other failure is gnuplot refusing
  // the script, and its own messages on stderr say why.
  if (WIFEXITED(status) && WEXITSTATUS(status) == 127) {
    throw std::runtime_error("cannot run '" + run.gnuplot + "' (" + run.hint + ")");
  }
  const std::string how = WIFEXITED(status) ? "exit status " + std::to_string(WEXITSTATUS(status))
                                            : "signal " + std::to_string(WTERMSIG(status));
  throw std::runtime_error("gnuplot failed on " + run.what + " (" + how + ")");
}

// Empty if the picture is whole, else what is wrong with it. A PNG's chunks (length, type, data,
// CRC) must run exactly to the end of the file, the last one IEND; an SVG must end with </svg>.
std::string picture_defect(const std::vector<std::uint8_t>& b, bool png) {
  if (!png) {
    std::size_t end = b.size();
    while (end > 0 && (b[end - 1] == ' ' || b[end - 1] == '\t' || b[end - 1] == '\r' || b[end - 1] == '\n')) --end;
    const std::string_view close = "</svg>";
    const bool whole = end >= close.size() && std::equal(close.begin(), close.end(), b.begin() + static_cast<std::ptrdiff_t>(end - close.size()));
    return whole ? "" : "no </svg> at its end";
  }
  const std::uint8_t signature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (b.size() < 8 || !std::equal(signature, signature + 8, b.begin())) return "no PNG signature";
  std::size_t at = 8;
  while (b.size() - at >= 12) {
    const std::size_t length = std::size_t{b[at]} << 24 | std::size_t{b[at + 1]} << 16 | std::size_t{b[at + 2]} << 8 | b[at + 3];
    if (length > b.size() - at - 12) break;
    const bool iend = std::memcmp(b.data() + at + 4, "IEND", 4) == 0;
    at += 12 + length;
    if (iend) return at == b.size() ? "" : "bytes after its IEND chunk";
  }
  return "no IEND chunk at its end";
}

}  // namespace

void draw_pictures(const GnuplotRun& run, const std::vector<fs::path>& pictures,
                   const std::function<std::string(const std::vector<std::string>& outputs)>& script) {
  const std::string prefix = run.option.empty() ? "" : run.option + ": ";
  const auto cannot_write = [&prefix](const fs::path& picture, int error) {
    return std::runtime_error(prefix + "cannot write '" + printable_path(picture) + "': " + output_error_text(error));
  };
  // Whatever fails, no temporary stays (a picture renamed into place is no longer one).
  // (A picture's own PATH.tmp is removed on a signal by its OutputTarget; the private files, which
  // no OutputTarget has, are registered here.)
  struct Temporaries {
    std::vector<fs::path> files;
    std::vector<RemovedOnSignal> on_signal;
    void add_private(const fs::path& f) {
      files.push_back(f);
      on_signal.emplace_back(f);
    }
    ~Temporaries() {
      for (const fs::path& f : files)
        if (!f.empty()) ::unlink(f.c_str());
    }
  } temporaries;
  std::vector<OutputTarget> targets;
  std::vector<std::string> outputs;
  for (const fs::path& picture : pictures) {
    targets.emplace_back();
    if (const int error = output_target(picture, targets.back()); error != 0) throw cannot_write(picture, error);
    OutputTarget& target = targets.back();
    fs::path drawn;
    if (!target.temporary.empty()) {
      drawn = target.temporary;
      temporaries.files.push_back(drawn);
      // Created here, so that a missing directory or a read-only one is named with its reason, not
      // left to gnuplot's "cannot open file".
      const int fd = target.open();
      if (fd < 0) throw cannot_write(picture, errno);
      ::close(fd);
    } else {
      // A device, a FIFO or a standard stream: gnuplot draws into a private file, which is checked
      // and then copied in, so that a failed write is seen (gnuplot's own would not be) and gnuplot
      // never opens a FIFO (its open and close would end a reader before the picture).
      const std::string extension = picture.extension().string();
      std::string path = (fs::absolute(fs::temp_directory_path()) / ("lander-picture-XXXXXX" + extension)).string();
      const SignalsHeld held;  // created and registered before a signal can end the process
      const int fd = ::mkstemps(path.data(), static_cast<int>(extension.size()));
      if (fd < 0) throw_io_error("cannot create", path);
      ::close(fd);
      drawn = path;
      temporaries.add_private(drawn);
    }
    // Absolute: a name starting with '|' would be a pipe to gnuplot.
    outputs.push_back(gnuplot_quote(fs::absolute(drawn).string()));
  }
  std::string path = (fs::absolute(fs::temp_directory_path()) / "lander-gnuplot-XXXXXX.gp").string();
  int fd = -1;
  {
    const SignalsHeld held;  // created and registered before a signal can end the process
    fd = ::mkstemps(path.data(), 3);
    if (fd < 0) throw_io_error("cannot create", path);
    temporaries.add_private(path);
  }
  const std::string text = script(outputs);
  int error = write_all(fd, text.data(), text.size());
  if (::close(fd) != 0 && error == 0) error = errno;
  if (error != 0) {
    errno = error;
    throw_io_error("cannot write", path);
  }
  run_gnuplot(run, path);
  std::vector<std::vector<std::uint8_t>> drawings;
  for (std::size_t i = 0; i < pictures.size(); ++i) {
    drawings.push_back(read_binary_file(temporaries.files[i]));
    const std::vector<std::uint8_t>& bytes = drawings.back();
    const std::string defect = picture_defect(bytes, pictures[i].extension() == ".png");
    if (!defect.empty()) {
      throw std::runtime_error(prefix + "gnuplot wrote an incomplete picture for '" + printable_path(pictures[i]) +
                               "' (" + std::to_string(bytes.size()) + " bytes, " + defect + "; is the disk full?)");
    }
  }
  for (std::size_t i = 0; i < pictures.size(); ++i) {
    OutputTarget& target = targets[i];
    const bool staged = !target.temporary.empty();
    const int picture_fd = staged ? ::open(target.temporary.c_str(), O_RDONLY | O_CLOEXEC) : target.open();
    if (picture_fd < 0) throw cannot_write(pictures[i], errno);
    if (!staged) {
      if (const int write_error = write_all(picture_fd, drawings[i].data(), drawings[i].size()); write_error != 0) {
        ::close(picture_fd);
        throw cannot_write(pictures[i], write_error);
      }
    }
    std::string failure;
    const int commit_error = target.commit(picture_fd, failure);
    if (commit_error != 0) throw std::runtime_error(prefix + failure + ": " + std::strerror(commit_error));
    if (staged) temporaries.files[i].clear();
  }
}

std::string report_summary_json(const Report& rep, const fs::path& out) {
  std::size_t runs = 0;
  for (const ReportVariant& v : rep.variants) runs += v.seeds.size();
  JsonLine j;
  j.add("report", out.string())
      .add("title", rep.title)
      .add("variants", static_cast<std::uint64_t>(rep.variants.size()))
      .add("runs", static_cast<std::uint64_t>(runs))
      .add("episodes", rep.episodes)
      .add("unfinished", static_cast<std::uint64_t>(rep.unfinished))
      .add("not_started", static_cast<std::uint64_t>(rep.not_started))
      .add("warnings", static_cast<std::uint64_t>(rep.warnings.size()));
  return j.str();
}

}  // namespace lander::learn
