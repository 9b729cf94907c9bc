// `lander report`: the paper-style results of a sweep directory (SPEC 5). Reads every finished run
// (summary.json present) under DIR/runs/<variant>/seed-<S>/episodes.csv (or the episodes.csv of one
// or more run directories, build_run_report) and writes
//   curves.csv    variant,episode,n,mean,se,lower,upper   mean cumulative return, lower/upper = mean -+ 2 SE
//   landing.csv   variant,episode,n,rate,se               landing rate over the `window` episodes ending here
//   returns.csv   variant,episode,n,mean,se               mean return over the same rolling window
//   report.json   per variant: final cumulative return, late mean return and landing rate (mean, SE,
//                 SD, min, max, n); pairwise Welch t-tests (t, dof, p) of all three
//   table.md      the same as Markdown tables
//   cumulative|landing|returns .gp/.png/.svg   the figures (gnuplot; each .gp is self-contained)
// SE = standard deviation over runs with ddof = 0, divided by sqrt(n), per episode index. The output
// depends only on the runs' episode logs, not on which engine ran them or where.
#pragma once
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <set>
#include <string>
#include <string_view>
#include <vector>

namespace lander::learn {

struct ReportOptions {
  std::uint64_t window = 200;  // rolling window of the landing-rate and return curves
  std::uint64_t late = 2000;   // the final episodes whose mean return and landing rate are compared
  bool figures = true;
  std::string gnuplot = "gnuplot";
};

struct ReportVariant {
  std::string name, label;
  std::vector<std::uint64_t> seeds;               // runs used, ascending
  std::vector<std::filesystem::path> logs;        // each run's episodes.csv, for messages
  std::vector<std::vector<double>> returns;       // [run][episode], the first `episodes` of each run
  std::vector<std::vector<std::uint8_t>> landed;  // [run][episode]
};

struct Report {
  std::string title;
  std::uint64_t episodes = 0;  // common to every run used
  std::vector<ReportVariant> variants;
  std::size_t unfinished = 0;  // run directories without summary.json, left out
  std::size_t not_started = 0;  // runs experiment.json declares that have no directory yet
  // How many of the runs used each build history trained (run_build(): one build, or "A, then B"
  // for a run B resumed); more than one entry is a warning.
  std::map<std::string, std::size_t> builds;
  // What the warning compares: the runs' histories of commits and compilers, and the whole
  // histories of each math library's runs (a libm and a portable run of one binary differ only in
  // the "libm" their builds record, which is the runs' option, not another build).
  std::set<std::string> code_builds;
  std::map<std::string, std::set<std::string>> library_builds;
  std::vector<std::string> warnings;
};

// Throws std::invalid_argument when DIR holds no finished run, std::runtime_error for a file that
// cannot be read or is malformed.
Report build_report(const std::filesystem::path& sweep_dir, const ReportOptions& options);
// Whether DIR is a run directory of `lander train --out DIR` (it holds episodes.csv) rather than a sweep.
bool is_run_directory(const std::filesystem::path& dir);
// The report of run directories: each run is a variant of its own (n = 1), named and labelled after
// its directory (run-<i> when that name is not a valid variant name or repeats), its seed from
// config.json. A run still training (no summary.json) is reported with the episodes it has logged,
// with a warning. Throws std::invalid_argument for a directory without episodes.csv,
// std::runtime_error for a file that cannot be read or is malformed.
Report build_run_report(const std::vector<std::filesystem::path>& run_dirs, const ReportOptions& options);
// Creates `out` and writes every file listed above (figures only if options.figures). Every number
// is computed first: a statistic that is not finite (returns so large that a sum or a variance
// overflows) throws std::runtime_error naming it, or the run and episode, before any file is
// written, so an earlier report in `out` stays whole. Also throws std::runtime_error, e.g. when
// gnuplot fails: the figures are drawn before the tables are written, so that a failure leaves the
// earlier report's tables. With options.figures off, an earlier report's figures in `out` are
// removed (they would not match the new tables); returns those removed.
std::vector<std::filesystem::path> write_report(const Report& report, const std::filesystem::path& out,
                                                const ReportOptions& options);
// report.json's text. Throws std::runtime_error for a statistic that is not finite.
std::string report_json(const Report& report, const ReportOptions& options);
// One line for stdout: where the report is and what it covers.
std::string report_summary_json(const Report& report, const std::filesystem::path& out);

// `text` as a gnuplot string that gnuplot reads back exactly, whatever it holds (so that no path or
// title can end the string early and run gnuplot commands such as system()). Throws
// std::invalid_argument for a control character.
std::string gnuplot_quote(std::string_view text);

// How draw_pictures() runs gnuplot and names what failed.
struct GnuplotRun {
  std::string gnuplot = "gnuplot";
  std::string hint;    // "cannot run 'GNUPLOT' (HINT)" when it could not be started
  std::string what;    // "gnuplot failed on WHAT (exit status N)" when it refused the script
  std::string option;  // starts the messages about the pictures ("--out"), or empty
};
// Draws pictures with gnuplot without ever leaving a partial one. `script` gets, for each picture,
// the file gnuplot is to write it to as a quoted gnuplot string (a temporary next to it, PATH.tmp,
// created empty first), and returns the script, which gnuplot runs from a temporary file, its
// output going to stderr. gnuplot exits 0 when a full disk cuts a picture short, so each picture
// must then be whole (a PNG's chunks run to the end of the file and end with IEND; an SVG ends with
// </svg>); it is synced and renamed over PATH. Throws std::runtime_error: "[OPTION: ]cannot write
// 'PATH': REASON", "[OPTION: ]gnuplot wrote an incomplete picture for 'PATH' (...)", the step of
// OutputTarget::commit() that failed ("[OPTION: ]cannot rename into place 'PATH': REASON", ...), or
// the messages of GnuplotRun. On failure no temporary is left, and each picture is either the new one,
// whole, or as it was. A PATH that is a device or a FIFO (output_target()) is drawn in place.
void draw_pictures(const GnuplotRun& run, const std::vector<std::filesystem::path>& pictures,
                   const std::function<std::string(const std::vector<std::string>& outputs)>& script);

}  // namespace lander::learn
