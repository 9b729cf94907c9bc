// Experiments, sweeps and reports (SPEC 5): the experiment parser, the statistics, the report on
// synthetic runs with known means and variances, and one tiny sweep run three ways (locally, through
// GNU parallel, through a private single-node Slurm) with identical runs and reports.
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "lander/learn/build_info.hpp"
#include "lander/learn/experiment.hpp"
#include "lander/learn/files.hpp"
#include "lander/learn/report.hpp"
#include "lander/learn/stats.hpp"
#include "lander/learn/sweep.hpp"
#include "lander/learn/trainer.hpp"
#include "command_runner.hpp"

using namespace lander;
using namespace lander::learn;
namespace fs = std::filesystem;

namespace {

const std::string kLander = LANDER_EXE;
const fs::path kTests = LANDER_TESTS_DIR;
const fs::path kExperiments = fs::path(LANDER_SOURCE_DIR) / "learner" / "experiments";

using test::Ran;
using test::sh;

// Scratch directories named lander-test-sweep-NAME-PID.
struct TempDir : test::TempDir {
  explicit TempDir(const std::string& name) : test::TempDir("sweep-" + name) {}
};

std::string lander_cmd(const std::string& args) { return shell_quote(kLander) + " " + args; }

std::string file(const fs::path& p) { return read_text_file(p); }

Experiment tiny() { return parse_experiment(file(kTests / "sweep" / "tiny.json")); }

// `lander sweep tests/sweep/tiny.json --out OUT`, to which a case appends its options.
std::string sweep_tiny(const fs::path& out) {
  return lander_cmd("sweep " + shell_quote((kTests / "sweep" / "tiny.json").string()) + " --out " + shell_quote(out.string()));
}

// Everything a run leaves that must not depend on the engine: summary.json minus its timings.
std::string summary_without_timings(const fs::path& run) {
  auto j = nlohmann::json::parse(file(run / "summary.json"));
  j.erase("seconds");
  j.erase("decisions_per_second");
  return j.dump();
}

void require_same_runs(const fs::path& a, const fs::path& b) {
  for (const SweepRun& r : sweep_runs(tiny())) {
    INFO("run " << r.relative.string());
    for (const char* f : {"episodes.csv", "config.json", "checkpoint"}) {
      INFO(f);
      REQUIRE(file(a / r.relative / f) == file(b / r.relative / f));
    }
    REQUIRE(summary_without_timings(a / r.relative) == summary_without_timings(b / r.relative));
  }
}

const char* const kReportFiles[] = {"curves.csv", "landing.csv", "returns.csv", "report.json",
                                    "table.md",   "cumulative.gp", "landing.gp", "returns.gp"};

void require_same_reports(const fs::path& a, const fs::path& b) {
  for (const char* f : kReportFiles) {
    INFO(f);
    REQUIRE(file(a / f) == file(b / f));
  }
}

// The reference: the tiny sweep run by `lander sweep` itself, and its report.
void local_sweep(const fs::path& dir, const fs::path& scratch) {
  const Ran r = sh(sweep_tiny(dir) + " --jobs 2 --quiet", scratch);
  INFO(r.err);
  REQUIRE(r.status == 0);
  const auto j = nlohmann::json::parse(r.out);
  REQUIRE(j["runs"] == 4);
  REQUIRE(j["failed"] == 0);
}

void report(const fs::path& dir, const fs::path& out, const fs::path& scratch) {
  const Ran r = sh(lander_cmd("report " + shell_quote(dir.string()) + " --out " + shell_quote(out.string()) + " --window 50 --late 100"),
                   scratch);
  INFO(r.err);
  REQUIRE(r.status == 0);
}

// A finished run of a sweep: RUN/episodes.csv with these returns (every 4th episode landed) and summary.json.
void write_finished_run(const fs::path& run, const std::vector<double>& returns) {
  fs::create_directories(run);
  std::string csv = kEpisodesHeader;
  for (std::size_t e = 0; e < returns.size(); ++e) {
    EpisodeRecord r;
    r.ret = returns[e];
    r.outcome = e % 4 == 3 ? sim::Outcome::landed : sim::Outcome::crashed;
    r.decisions = 10;
    csv += episode_row(e + 1, r);
  }
  write_file_atomically(run / "episodes.csv", csv);
  write_file_atomically(run / "summary.json", "{\"episodes\":" + std::to_string(returns.size()) + "}\n");
}

// Every file of a directory and its bytes.
std::map<std::string, std::string> files_of(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& entry : fs::directory_iterator(dir)) out[entry.path().filename().string()] = file(entry.path());
  return out;
}

// Numerical integral of the t density from 0 to t (Simpson), an independent check of the cdf.
double t_cdf_by_quadrature(double t, double dof) {
  const double c = std::exp(std::lgamma((dof + 1) / 2) - std::lgamma(dof / 2)) / std::sqrt(dof * std::numbers::pi);
  auto pdf = [&](double x) { return c * std::pow(1 + x * x / dof, -(dof + 1) / 2); };
  const int n = 200000;
  const double h = t / n;
  double s = pdf(0) + pdf(t);
  for (int i = 1; i < n; ++i) s += (i % 2 ? 4 : 2) * pdf(i * h);
  return 0.5 + s * h / 3;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// The experiment model

TEST_CASE("the shipped experiments are the paper's (SPEC 5)") {
  auto load = [](const char* name) { return parse_experiment(file(kExperiments / name)); };
  const Experiment fig2 = load("fig2-truncation.json");
  const Experiment fig3 = load("fig3-weighting.json");
  const Experiment fig4 = load("fig4-lambda.json");
  for (const Experiment* ex : {&fig2, &fig3, &fig4}) {
    REQUIRE(ex->episodes == 20000);
    for (const ExperimentVariant& v : ex->variants) {
      INFO(ex->name << " " << v.name);
      CHECK(v.options.agent.alpha_v == 0.1);
      CHECK(v.options.agent.alpha_u == 0.1);
      CHECK(v.options.variant == sim::Variant::original);
      CHECK(v.options.workers == 1);
      CHECK(v.options.coder.hash_bits == 20);
      if (ex != &fig4) {
        CHECK(v.options.coder.lambda == 0.75);
        CHECK(v.seeds.size() == 30);
      }
    }
  }
  REQUIRE(fig2.variants.size() == 2);
  CHECK(fig2.variants[0].options.agent.truncated);
  CHECK_FALSE(fig2.variants[1].options.agent.truncated);
  REQUIRE(fig3.variants.size() == 3);
  CHECK(fig3.variants[0].options.coder.subsets == "1,2,6");
  CHECK(fig3.variants[0].options.coder.exponent == 0.5);
  CHECK(fig3.variants[1].options.coder.subsets == "1,2,6");
  CHECK(fig3.variants[1].options.coder.exponent == 0.0);
  CHECK(fig3.variants[2].options.coder.subsets == "6");
  REQUIRE(fig4.variants.size() == 4);
  const double lambdas[] = {0.0, 0.5, 0.75, 0.9};
  for (int i = 0; i < 4; ++i) {
    CHECK(fig4.variants[i].options.coder.lambda == lambdas[i]);
    CHECK(fig4.variants[i].seeds.size() == (i == 0 ? 30u : 57u));
    CHECK(fig4.variants[i].options.agent.truncated);
  }
}

TEST_CASE("an experiment resolves, writes and reads back") {
  Experiment ex = parse_experiment(R"({"name":"x","episodes":300,"seeds":"3-4,9",
    "options":{"lambda":0.5,"hash_bits":12},
    "variants":[{"name":"a"},{"name":"b","label":"B!","seeds":[7],"options":{"lambda":0.9,"truncation":false,
      "subsets":"6,1","exponent":0,"variant":"strict","alpha_v":0.2,"alpha_u":0.05,"threshold":0.01,"checkpoint_every":50}}]})");
  REQUIRE(ex.variants.size() == 2);
  const ExperimentVariant& a = ex.variants[0];
  const ExperimentVariant& b = ex.variants[1];
  CHECK(a.label == "a");
  CHECK(a.seeds == std::vector<std::uint64_t>{3, 4, 9});
  CHECK(a.options.coder.lambda == 0.5);
  CHECK(a.options.coder.hash_bits == 12);
  CHECK(a.options.episodes == 300);
  CHECK(b.label == "B!");
  CHECK(b.seeds == std::vector<std::uint64_t>{7});
  CHECK(b.options.coder.lambda == 0.9);
  CHECK(b.options.coder.subsets == "1,6");  // canonical
  CHECK_FALSE(b.options.agent.truncated);
  CHECK(b.options.variant == sim::Variant::strict);
  CHECK(b.options.coder.hash_bits == 12);  // from the experiment's options

  const Experiment back = parse_experiment(experiment_json(ex));
  CHECK(experiment_json(back) == experiment_json(ex));
  CHECK(incompatibility(ex, back).empty());

  const std::vector<SweepRun> runs = sweep_runs(ex);
  REQUIRE(runs.size() == 4);  // seed-major: a3, b7, a4, a9
  CHECK(runs[0].relative == fs::path("runs/a/seed-3"));
  CHECK(runs[1].relative == fs::path("runs/b/seed-7"));
  CHECK(runs[2].relative == fs::path("runs/a/seed-4"));
  CHECK(runs[3].relative == fs::path("runs/a/seed-9"));
  CHECK(runs[1].options.seed == 7);

  override_episodes(ex, 50);
  override_seeds(ex, parse_seed_list("1-3"));
  CHECK(ex.variants[1].seeds == std::vector<std::uint64_t>{1, 2, 3});
  CHECK(sweep_runs(ex)[0].options.episodes == 50);
  CHECK_FALSE(incompatibility(back, ex).empty());  // other episodes
  Experiment more_seeds = back;
  override_seeds(more_seeds, parse_seed_list("1-20"));
  CHECK(incompatibility(back, more_seeds).empty());  // seeds may grow
  // A later sweep's seeds join the earlier ones, whichever is wider; variants it lacks stay.
  Experiment narrower = back;
  narrower.variants.pop_back();
  override_seeds(narrower, parse_seed_list("9,2"));
  const Experiment held = merged_experiment(back, narrower);
  REQUIRE(held.variants.size() == 2);
  CHECK(held.variants[0].seeds == std::vector<std::uint64_t>{3, 4, 9, 2});
  CHECK(held.variants[1].name == "b");
  CHECK(held.variants[1].seeds == std::vector<std::uint64_t>{7});
  CHECK(experiment_json(merged_experiment(held, back)) == experiment_json(held));
  Experiment many = back;
  override_seeds(many, parse_seed_list("11-10010"));  // 10,000 of them, plus 3, 4 and 9
  CHECK_THROWS_WITH(merged_experiment(back, many), "variant 'a': more than 10000 seeds in this directory");
  Experiment other = back;
  other.variants[0].options.coder.lambda = 0.25;
  CHECK(incompatibility(back, other).find("variant 'a'") != std::string::npos);
  Experiment renamed = back;
  renamed.name = "y";
  CHECK(incompatibility(back, renamed) == "it is experiment 'x', this is 'y'");  // another experiment
}

TEST_CASE("seed lists") {
  CHECK(parse_seed_list("1-3") == std::vector<std::uint64_t>{1, 2, 3});
  CHECK(parse_seed_list("5") == std::vector<std::uint64_t>{5});
  CHECK(parse_seed_list("1-2, 7 ,10-11") == std::vector<std::uint64_t>{1, 2, 7, 10, 11});
  CHECK(parse_seed_list("18446744073709551615") == std::vector<std::uint64_t>{UINT64_MAX});
  for (const char* bad : {"", ",", "1,", "a", "-1", "3-1", "1-2-3", "1,1", "1-3,2", "0-18446744073709551615",
                          "18446744073709551616", "1-10001", "1.5"}) {
    INFO(bad);
    CHECK_THROWS_AS(parse_seed_list(bad), std::invalid_argument);
  }
}

TEST_CASE("parse_experiment rejects malformed experiments with a clear message") {
  const std::string ok_variants = R"("variants":[{"name":"a"}])";
  struct Bad {
    std::string text, message;
  };
  const Bad bad[] = {
      {"", "not valid JSON"},
      {"{", "not valid JSON"},
      {"[]", "expected an object"},
      {R"({"name":"x","seeds":"1",)" + ok_variants + R"(,"extra":1})", "unknown key 'extra'"},
      {R"({"name":"x","name":"y","seeds":"1",)" + ok_variants + "}", "given twice"},
      {R"({"seeds":"1",)" + ok_variants + "}", "missing \"name\""},
      {R"({"name":"x","seeds":"1"})", "missing \"variants\""},
      {R"({"name":"x","seeds":"1","variants":[]})", "none given"},
      {R"({"name":"x","seeds":"1","variants":{}})", "expected an array"},
      {R"({"name":"a/b","seeds":"1",)" + ok_variants + "}", "name"},
      {R"({"name":"x","seeds":"1","variants":[{"name":".."}]})", "must be 1-64"},
      {R"({"name":"x","seeds":"1","variants":[{"name":"a"},{"name":"a"}]})", "used twice"},
      {R"({"name":"x",)" + ok_variants + "}", "no seeds"},
      {R"({"name":"x","seeds":[],)" + ok_variants + "}", "no seeds"},
      {R"({"name":"x","seeds":"",)" + ok_variants + "}", "empty seed list"},
      {R"({"name":"x","seeds":[1,1],)" + ok_variants + "}", "given twice"},
      {R"({"name":"x","seeds":[-1],)" + ok_variants + "}", "must be in"},
      {R"({"name":"x","seeds":[1.5],)" + ok_variants + "}", "expected an integer"},
      {R"({"name":"x","seeds":"1","episodes":0,)" + ok_variants + "}", "episodes: must be in"},
      {R"({"name":"x","seeds":"1","episodes":"5",)" + ok_variants + "}", "expected an integer"},
      {R"({"name":"x","seeds":"1","episodes":2e4,)" + ok_variants + "}", "expected an integer"},
      {R"({"name":"x","seeds":"1","options":{"lambda":2},)" + ok_variants + "}", "lambda: must be in [0, 1]"},
      {R"({"name":"x","seeds":"1","options":{"lambda":"0.5"},)" + ok_variants + "}", "expected a number"},
      {R"({"name":"x","seeds":"1","options":{"alpha_v":0},)" + ok_variants + "}", "alpha_v: must be > 0"},
      {R"({"name":"x","seeds":"1","options":{"truncation":1},)" + ok_variants + "}", "expected true or false"},
      {R"({"name":"x","seeds":"1","options":{"subsets":"1,7"},)" + ok_variants + "}", "subsets"},
      {R"({"name":"x","seeds":"1","options":{"hash_bits":40},)" + ok_variants + "}", "hash_bits: must be in"},
      {R"({"name":"x","seeds":"1","options":{"threshold":1},)" + ok_variants + "}", "threshold"},
      {R"({"name":"x","seeds":"1","options":{"variant":"lax"},)" + ok_variants + "}", "not one of original, strict"},
      {R"({"name":"x","seeds":"1","options":{"math":"fast"},)" + ok_variants + "}", "math: 'fast' is not one of libm, portable"},
      {R"({"name":"x","seeds":"1","options":{"workers":2},)" + ok_variants + "}", "unknown key 'workers'"},
      {R"({"name":"x","seeds":"1","options":{"seed":2},)" + ok_variants + "}", "unknown key 'seed'"},
      {R"({"name":"x","seeds":"1","variants":[{"name":"a","options":{"lambda":-0.1}}]})", "variant 'a'"},
      {R"({"name":"x","seeds":"1","variants":[{"name":"a","label":"a\nb"}]})", "control characters"},
      {R"({"name":"x","seeds":"1","variants":[{"name":"a","colour":"red"}]})", "unknown key 'colour'"},
      {R"({"name":"x","seeds":"1","variants":[{"name":"a","options":{"lambda":1e999}}]})", "overflow"},
      {std::string(20, '[') + std::string(20, ']'), "nested deeper"},
      {"{\"name\":\"\xff\"}", "not valid JSON"},
  };
  for (const Bad& b : bad) {
    INFO(b.text);
    try {
      parse_experiment(b.text);
      FAIL("accepted");
    } catch (const std::invalid_argument& e) {
      const std::string m = e.what();
      INFO(m);
      CHECK(m.find(b.message) != std::string::npos);
      CHECK(m.find('\n') == std::string::npos);  // one line
    }
  }
  CHECK_THROWS_AS(parse_experiment(std::string(kMaxExperimentBytes + 1, ' ')), std::invalid_argument);
}

TEST_CASE("parse_experiment never fails other than by std::invalid_argument on arbitrary bytes") {
  const std::string valid = file(kExperiments / "fig4-lambda.json");
  std::mt19937_64 rng(7);
  auto byte = [&] { return static_cast<char>(rng() & 0xff); };
  const char* tokens[] = {"{", "}", "[", "]", ",", ":", "\"", "0", "-1", "1e400", "null", "true", "\"seeds\"",
                          "\"options\"", "\"lambda\"", "\\u0000", "\xc3", "18446744073709551616"};
  int accepted = 0;
  for (int i = 0; i < 3000; ++i) {
    std::string s = valid;
    const int edits = 1 + static_cast<int>(rng() % 8);
    for (int e = 0; e < edits && !s.empty(); ++e) {
      const std::size_t at = rng() % s.size();
      switch (rng() % 4) {
        case 0: s[at] = byte(); break;
        case 1: s.erase(at, 1 + rng() % 20); break;
        case 2: s.insert(at, tokens[rng() % std::size(tokens)]); break;
        default: s.insert(at, s.substr(rng() % s.size(), rng() % 40)); break;
      }
    }
    if (i % 10 == 0) {  // and pure noise
      s.resize(rng() % 200);
      for (char& c : s) c = byte();
    }
    try {
      const Experiment ex = parse_experiment(s);
      ++accepted;
      parse_experiment(experiment_json(ex));  // whatever it accepts it can write back
    } catch (const std::invalid_argument&) {
    }
  }
  CHECK(accepted >= 0);
}

TEST_CASE("train_command spells out every option, numbers exactly as lander train reads them") {
  TrainOptions o;
  o.seed = 42;
  o.episodes = 123;
  o.coder.lambda = 0.1 + 0.2;  // 0.30000000000000004
  o.coder.exponent = -0.5;
  o.agent.alpha_v = 1.0 / 3.0;
  o.agent.truncated = false;
  o.coder.hash_bits = 12;
  const std::vector<std::string> argv = train_command("/x/lander", o, "/d/run dir");
  const std::string line = shell_command(argv);
  CHECK(line.find("/x/lander train --episodes=123 --seed=42 --workers=1 ") == 0);
  CHECK(line.find("--exponent=-0.5") != std::string::npos);
  CHECK(line.find("--no-truncation") != std::string::npos);
  CHECK(line.find("'--out=/d/run dir'") != std::string::npos);
  for (const std::string& arg : argv) {
    for (const char* key : {"--lambda=", "--alpha-v=", "--exponent="}) {
      if (arg.rfind(key, 0) != 0) continue;
      const double back = static_cast<double>(std::strtold(arg.c_str() + std::strlen(key), nullptr));
      const double want = std::string(key) == "--lambda=" ? o.coder.lambda : std::string(key) == "--alpha-v=" ? o.agent.alpha_v : o.coder.exponent;
      CHECK(back == want);
    }
  }
  CHECK(line.find("--math") == std::string::npos);  // libm, the default: the command lines of before
  o.math = lander::sim::MathLibrary::portable;
  CHECK(shell_command(train_command("/x/lander", o, "/d/run dir")).find(" --math=portable ") != std::string::npos);
  CHECK(shell_quote("it's") == "'it'\\''s'");
  CHECK(shell_quote("") == "''");
}

// ---------------------------------------------------------------------------------------------
// Statistics

TEST_CASE("mean and standard error use ddof 0 (SPEC 5)") {
  const std::vector<double> x = {1, 2, 3, 4};
  const MeanSe m = mean_se(x);
  CHECK(m.n == 4);
  CHECK(m.mean == 2.5);
  CHECK(m.sd == Approx(std::sqrt(1.25)).epsilon(1e-15));
  CHECK(m.se == Approx(std::sqrt(1.25) / 2).epsilon(1e-15));
  CHECK(sample_variance(x) == Approx(5.0 / 3.0).epsilon(1e-15));
  const std::vector<double> big = {1e12 + 1, 1e12 + 2, 1e12 + 3};  // no cancellation
  CHECK(mean_se(big).sd == Approx(std::sqrt(2.0 / 3.0)).epsilon(1e-6));
  CHECK(std::isnan(mean_se(std::vector<double>{}).mean));
  CHECK(mean_se(std::vector<double>{5}).se == 0.0);
}

TEST_CASE("the Student t distribution matches closed forms, tables and quadrature") {
  for (double t : {-30.0, -3.0, -0.5, 0.0, 0.7, 2.0, 12.0}) {
    INFO(t);
    CHECK(student_t_cdf(t, 1) == Approx(0.5 + std::atan(t) / std::numbers::pi).margin(1e-13));                   // Cauchy
    CHECK(student_t_cdf(t, 2) == Approx(0.5 + t / (2 * std::sqrt(2 + t * t))).margin(1e-13));        // closed form
    CHECK(student_t_cdf(t, 3) == Approx(0.5 + (t / (std::sqrt(3.0) * (1 + t * t / 3)) + std::atan(t / std::sqrt(3.0))) / std::numbers::pi)
                                     .margin(1e-13));
    CHECK(student_t_cdf(t, 1e7) == Approx(0.5 * std::erfc(-t / std::sqrt(2.0))).margin(1e-6));  // the normal limit
  }
  // Two-sided critical values of the classic tables.
  CHECK(student_t_two_sided_p(12.706204736174707, 1) == Approx(0.05).epsilon(1e-9));
  CHECK(student_t_two_sided_p(2.2281388519649385, 10) == Approx(0.05).epsilon(1e-9));
  CHECK(student_t_two_sided_p(4.032142983557536, 5) == Approx(0.01).epsilon(1e-9));
  CHECK(student_t_two_sided_p(2.0422724563012373, 30) == Approx(0.05).epsilon(1e-9));
  // Fractional degrees of freedom (what Welch's test produces) against numerical integration.
  for (double dof : {1.3, 4.7, 24.98, 57.5, 300.25}) {
    for (double t : {0.3, 1.1, 2.46, 5.0}) {
      INFO(dof << " " << t);
      CHECK(student_t_cdf(t, dof) == Approx(t_cdf_by_quadrature(t, dof)).margin(1e-10));
    }
  }
  CHECK(student_t_two_sided_p(40.0, 50) < 1e-30);
  CHECK(student_t_two_sided_p(40.0, 50) > 0.0);
  CHECK(std::isnan(student_t_cdf(1.0, 0.0)));
  CHECK(regularized_incomplete_beta(2, 3, 0.4) == Approx(0.5248).margin(1e-12));  // polynomial: 1 - (1-x)^4 - 4x(1-x)^3
  CHECK(std::isnan(regularized_incomplete_beta(-1, 1, 0.5)));
}

TEST_CASE("Welch's t-test reproduces a published example") {
  // Welch's t-test, Wikipedia, example 1: t = -2.46, dof = 25.0, p = 0.021.
  const std::vector<double> a = {27.5, 21.0, 19.0, 23.6, 17.0, 17.9, 16.9, 20.1, 21.9, 22.6, 23.1, 19.6, 19.0, 21.7, 21.4};
  const std::vector<double> b = {27.1, 22.0, 20.8, 23.4, 23.4, 23.5, 25.8, 22.0, 24.8, 20.2, 21.9, 22.1, 22.9, 20.5, 24.4};
  const Welch w = welch_t_test(a, b);
  CHECK(w.t == Approx(-2.46).margin(0.005));
  CHECK(w.dof == Approx(24.98).margin(0.01));
  CHECK(w.p == Approx(0.021).margin(0.0005));
  CHECK(w.p == Approx(2 * t_cdf_by_quadrature(w.t, w.dof)).margin(1e-10));
  const Welch reversed = welch_t_test(b, a);
  CHECK(reversed.t == -w.t);
  CHECK(reversed.p == w.p);
  // Degenerate samples.
  CHECK(std::isnan(welch_t_test(std::vector<double>{1}, b).t));
  const Welch same = welch_t_test(std::vector<double>{2, 2}, std::vector<double>{2, 2, 2});
  CHECK(same.t == 0.0);
  CHECK(same.p == 1.0);
  const Welch apart = welch_t_test(std::vector<double>{2, 2}, std::vector<double>{3, 3});
  CHECK(std::isinf(apart.t));
  CHECK(apart.p == 0.0);
  // Finite values whose variance overflows: no test, where t came out 0 (no difference at all).
  const Welch huge = welch_t_test(std::vector<double>{-1e155, 1e155}, std::vector<double>{0, 1});
  CHECK(std::isnan(huge.t));
  CHECK(std::isnan(huge.p));
  // Spreads of 1e-100: the variances' squares (1e-400) underflow, and the degrees of freedom once
  // came out 0/0. The test is scale-free: it must equal the one on the same values times 1e100.
  const Welch tiny = welch_t_test(std::vector<double>{0, 1e-100, 2e-100}, std::vector<double>{1e-100, 2e-100, 3e-100});
  const Welch unit = welch_t_test(std::vector<double>{0, 1, 2}, std::vector<double>{1, 2, 3});
  CHECK(unit.dof == Approx(4.0).epsilon(1e-12));
  CHECK(tiny.dof == Approx(unit.dof).epsilon(1e-12));
  CHECK(tiny.t == Approx(unit.t).epsilon(1e-12));
  CHECK(tiny.p == Approx(unit.p).epsilon(1e-12));
}

TEST_CASE("Student t and Welch at infinity: p = 0 for an infinite t, whose sign is the difference's") {
  for (double dof : {1.0, 4.5, 300.0}) {
    INFO(dof);
    CHECK(student_t_two_sided_p(INFINITY, dof) == 0.0);
    CHECK(student_t_two_sided_p(-INFINITY, dof) == 0.0);
    CHECK(student_t_cdf(INFINITY, dof) == 1.0);
    CHECK(student_t_cdf(-INFINITY, dof) == 0.0);
    CHECK(student_t_cdf(0.0, dof) == 0.5);
    CHECK(std::isnan(student_t_two_sided_p(NAN, dof)));
  }
  const Welch below = welch_t_test(std::vector<double>{2, 2}, std::vector<double>{3, 3, 3});
  CHECK(below.difference == -1.0);
  CHECK(below.t == -INFINITY);
  CHECK(below.p == 0.0);
  CHECK(std::isnan(below.dof));
  const Welch above = welch_t_test(std::vector<double>{3, 3, 3}, std::vector<double>{2, 2});
  CHECK(above.t == INFINITY);
  CHECK(above.p == 0.0);
}

TEST_CASE("the rolling windows of landing.csv and returns.csv: the W episodes ending at each, from episode W on") {
  // Two runs of 12 episodes, windows of 4: returns e * (r + 1) (exact in binary), run 0 landing
  // episodes 1, 4, 7, 10 and run 1 episodes 1, 2, 5, 6, 9, 10: episode 1 lands, so the window that
  // ends at episode 5 must drop it.
  const std::uint64_t E = 12, W = 4;
  Report rep;
  rep.title = "windows";
  rep.episodes = E;
  ReportVariant v;
  v.name = v.label = "a";
  v.seeds = {1, 2};
  v.logs = {"r1", "r2"};
  for (int r = 0; r < 2; ++r) {
    std::vector<double> ret;
    std::vector<std::uint8_t> landed;
    for (std::uint64_t e = 1; e <= E; ++e) {
      ret.push_back(static_cast<double>(e * (r + 1)));
      landed.push_back(r == 0 ? (e - 1) % 3 == 0 : (e - 1) % 4 < 2);
    }
    v.returns.push_back(ret);
    v.landed.push_back(landed);
  }
  rep.variants.push_back(v);
  TempDir tmp("windows");
  ReportOptions opt;
  opt.window = W;
  opt.late = W;
  opt.figures = false;
  write_report(rep, tmp.path, opt);
  const auto rows = [&](const char* name) {
    std::vector<std::vector<double>> out;
    std::istringstream in(file(tmp.path / name));
    std::string line;
    std::getline(in, line);
    while (std::getline(in, line)) {
      std::vector<double> fields;
      std::istringstream f(line.substr(2));  // after "a,"
      std::string x;
      while (std::getline(f, x, ',')) fields.push_back(std::stod(x));
      out.push_back(fields);
    }
    return out;
  };
  const auto landing = rows("landing.csv"), returns = rows("returns.csv");
  REQUIRE(landing.size() == E - W + 1);
  REQUIRE(returns.size() == E - W + 1);
  for (std::uint64_t e = W; e <= E; ++e) {
    INFO("episode " << e);
    std::vector<double> rate, mean;
    for (int r = 0; r < 2; ++r) {
      double landed = 0, sum = 0;
      for (std::uint64_t k = e - W; k < e; ++k) {
        landed += v.landed[r][k];
        sum += v.returns[r][k];
      }
      rate.push_back(landed / W);
      mean.push_back(sum / W);
    }
    const auto& l = landing[e - W];
    const auto& m = returns[e - W];
    CHECK(l[0] == e);
    CHECK(m[0] == e);
    CHECK(l[2] == Approx(mean_se(rate).mean).epsilon(1e-15));
    CHECK(l[3] == Approx(mean_se(rate).se).epsilon(1e-12).margin(1e-15));
    CHECK(m[2] == Approx(mean_se(mean).mean).epsilon(1e-15));
    CHECK(m[3] == Approx(mean_se(mean).se).epsilon(1e-12));
  }
}

// ---------------------------------------------------------------------------------------------
// The report on synthetic runs

TEST_CASE("the report's statistics on synthetic runs with known means and variances") {
  TempDir tmp("synthetic");
  const fs::path dir = tmp.path / "sweep";
  const std::uint64_t E = 300;
  // Run i of a variant returns c[i] every episode (quarters: every sum is exact), so the cumulative
  // return at episode e is e * c[i]: mean e * mean(c), SE e * sd0(c) / sqrt(n).
  const std::vector<double> ca = {-1.0, 0.0, 1.0, 2.0};
  const std::vector<double> cb = {1.0, 1.0, 2.0, 2.25, 4.0};
  auto write_run = [&](const std::string& variant, std::uint64_t seed, double c, int land_mode, bool finished) {
    const fs::path run = dir / "runs" / variant / ("seed-" + std::to_string(seed));
    fs::create_directories(run);
    std::string csv = kEpisodesHeader;
    for (std::uint64_t e = 1; e <= E; ++e) {
      EpisodeRecord r;
      r.ret = c;
      // a: every 4th episode lands (rate 1/4 in every window of 100); b: always or never.
      const bool landed = land_mode == 0 ? e % 4 == 0 : land_mode == 1;
      r.outcome = landed ? sim::Outcome::landed : sim::Outcome::crashed;
      r.decisions = 10;
      csv += episode_row(e, r);
    }
    write_file_atomically(run / "episodes.csv", csv);
    if (finished) write_file_atomically(run / "summary.json", "{\"episodes\":" + std::to_string(E) + "}\n");
  };
  for (std::size_t i = 0; i < ca.size(); ++i) write_run("a", 10 + i, ca[i], 0, true);
  for (std::size_t i = 0; i < cb.size(); ++i) write_run("b", i + 1, cb[i], i < 2 ? 1 : 2, true);
  write_run("b", 99, 1000.0, 1, false);  // unfinished: left out
  fs::create_directories(dir / "runs" / "empty");  // a variant without runs: left out

  ReportOptions opt;
  opt.window = 100;
  opt.late = 100;
  const Report rep = build_report(dir, opt);
  REQUIRE(rep.variants.size() == 2);
  CHECK(rep.unfinished == 1);
  CHECK(rep.episodes == E);
  CHECK(rep.variants[0].seeds == std::vector<std::uint64_t>{10, 11, 12, 13});

  const fs::path out = tmp.path / "report";
  const Ran r = sh(lander_cmd("report " + shell_quote(dir.string()) + " --out " + shell_quote(out.string()) +
                          " --window 100 --late 100"),
                   tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  const auto j = nlohmann::json::parse(file(out / "report.json"));
  const MeanSe ma = mean_se(ca), mb = mean_se(cb);
  const auto& va = j["variants"][0];
  const auto& vb = j["variants"][1];
  REQUIRE(va["name"] == "a");
  REQUIRE(vb["n"] == 5);
  CHECK(va["final_cumulative_return"]["mean"].get<double>() == Approx(E * ma.mean).epsilon(1e-14));
  CHECK(va["final_cumulative_return"]["se"].get<double>() == Approx(E * ma.sd / 2).epsilon(1e-12));
  CHECK(vb["final_cumulative_return"]["mean"].get<double>() == Approx(E * mb.mean).epsilon(1e-14));
  CHECK(vb["final_cumulative_return"]["se"].get<double>() == Approx(E * mb.sd / std::sqrt(5.0)).epsilon(1e-12));
  CHECK(vb["final_cumulative_return"]["sd"].get<double>() == Approx(E * 1.1).epsilon(1e-12));
  CHECK(va["late_mean_return"]["mean"].get<double>() == Approx(0.5).epsilon(1e-14));
  CHECK(va["late_landing_rate"]["mean"].get<double>() == 0.25);
  CHECK(va["late_landing_rate"]["se"].get<double>() == 0.0);
  CHECK(vb["late_landing_rate"]["mean"].get<double>() == Approx(0.4).epsilon(1e-15));
  CHECK(vb["late_landing_rate"]["se"].get<double>() == Approx(std::sqrt(0.24 / 5)).epsilon(1e-12));

  // Welch on the final cumulative returns, from the textbook formula.
  const double qa = E * E * sample_variance(ca) / 4, qb = E * E * sample_variance(cb) / 5;
  const double t = E * (ma.mean - mb.mean) / std::sqrt(qa + qb);
  const double dof = (qa + qb) * (qa + qb) / (qa * qa / 3 + qb * qb / 4);
  const auto& test = j["tests"][0];
  REQUIRE(test["statistic"] == "final_cumulative_return");
  CHECK(test["a"] == "a");
  CHECK(test["t"].get<double>() == Approx(t).epsilon(1e-12));
  CHECK(test["dof"].get<double>() == Approx(dof).epsilon(1e-12));
  CHECK(test["p"].get<double>() == Approx(2 * t_cdf_by_quadrature(t, dof)).margin(1e-9));

  // The per-episode curve: episode 150 of variant a.
  std::istringstream curves(file(out / "curves.csv"));
  std::string line;
  std::getline(curves, line);
  REQUIRE(line == "variant,episode,n,mean,se,lower,upper");
  bool seen = false;
  while (std::getline(curves, line)) {
    if (line.rfind("a,150,", 0) != 0) continue;
    seen = true;
    double mean = 0, se = 0, lo = 0, hi = 0;
    unsigned n = 0;
    REQUIRE(std::sscanf(line.c_str(), "a,150,%u,%lf,%lf,%lf,%lf", &n, &mean, &se, &lo, &hi) == 5);
    CHECK(n == 4);
    CHECK(mean == Approx(75.0).epsilon(1e-14));
    CHECK(se == Approx(150 * std::sqrt(1.25) / 2).epsilon(1e-12));
    CHECK(lo == Approx(mean - 2 * se).epsilon(1e-14));
    CHECK(hi == Approx(mean + 2 * se).epsilon(1e-14));
  }
  CHECK(seen);
  // Landing rate: full windows only, episodes 100..300.
  const std::string landing = file(out / "landing.csv");
  CHECK(landing.find("a,99,") == std::string::npos);
  CHECK(landing.find("a,100,4,0.25,0\n") != std::string::npos);
  CHECK(landing.find("a,300,4,0.25,0\n") != std::string::npos);
  for (const char* f : {"cumulative.png", "cumulative.svg", "landing.png", "landing.svg", "returns.png", "table.md"}) {
    INFO(f);
    CHECK(fs::file_size(out / f) > 100);
  }
  CHECK(file(out / "table.md").find("| a | 4 | 150.0 |") != std::string::npos);
}

TEST_CASE("lander report refuses a directory without finished runs, in one line") {
  TempDir tmp("report-errors");
  fs::create_directories(tmp.path / "s" / "runs" / "a" / "seed-1");
  Ran r = sh(lander_cmd("report " + shell_quote((tmp.path / "s").string())), tmp.path);
  CHECK(r.status == 2);
  CHECK(r.err.find("no finished runs") != std::string::npos);
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  r = sh(lander_cmd("report " + shell_quote((tmp.path / "missing").string())), tmp.path);
  CHECK(r.status == 2);
  r = sh(lander_cmd("report --help"), tmp.path);
  CHECK(r.status == 0);
  CHECK(r.out.find("--window") != std::string::npos);
}

TEST_CASE("lander report refuses statistics that overflow, before it changes any file") {
  TempDir tmp("report-overflow");
  const fs::path dir = tmp.path / "sweep", out = dir / "report";
  std::vector<double> returns(300, -1.0);
  write_finished_run(dir / "runs" / "a" / "seed-1", returns);
  Ran r = sh(lander_cmd("report " + shell_quote(dir.string()) + " --no-figures --window 50 --late 100"), tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  const std::map<std::string, std::string> good = files_of(out);
  REQUIRE(good.size() == 5);

  // Finite returns near DBL_MAX: the cumulative return of the run overflows at episode 200.
  returns[198] = returns[199] = 1.7e308;
  write_finished_run(dir / "runs" / "a" / "seed-1", returns);
  const std::string huge = "report " + shell_quote(dir.string()) + " --window 50 --late 100";
  r = sh(lander_cmd(huge), tmp.path);
  CHECK(r.status == 1);
  CHECK(r.err == "lander: error: " + (dir / "runs" / "a" / "seed-1" / "episodes.csv").string() +
                     ": episode 200: the cumulative return overflows\n");
  CHECK(files_of(out) == good);  // the earlier report, whole and consistent
  r = sh(lander_cmd(huge + " --out " + shell_quote((tmp.path / "fresh").string())), tmp.path);
  CHECK(r.status == 1);
  CHECK_FALSE(fs::exists(tmp.path / "fresh"));

  // Two runs, one return of 1e200: every sum is finite, the standard deviation over runs is not.
  returns.assign(300, -1.0);
  write_finished_run(dir / "runs" / "a" / "seed-1", returns);
  returns[149] = 1e200;
  write_finished_run(dir / "runs" / "a" / "seed-2", returns);
  r = sh(lander_cmd(huge), tmp.path);
  CHECK(r.status == 1);
  CHECK(r.err == "lander: error: variant 'a': the standard deviation over runs of the cumulative return at episode 150 overflows\n");
  CHECK(files_of(out) == good);
}

TEST_CASE("lander report of run directories: one run, several side by side, one still training") {
  TempDir tmp("report-runs");
  const fs::path a = tmp.path / "a", b = tmp.path / "b,2";  // a comma: no valid variant name
  for (const auto& [dir, args] : {std::pair{a, std::string("--episodes 150 --seed 3")}, {b, std::string("--episodes 100 --seed 4")}}) {
    const Ran t = sh(lander_cmd("train --hash-bits 12 --quiet " + args + " --out " + shell_quote(dir.string())), tmp.path);
    REQUIRE(t.status == 0);
  }
  const auto summary = [](const fs::path& dir) { return nlohmann::json::parse(read_text_file(dir / "summary.json")); };
  const double a_total = summary(a)["cumulative_return"];
  const double b_total = summary(b)["cumulative_return"];

  // One run: its own curves in DIR/report, whose cumulative return is the run's.
  Ran r = sh(lander_cmd("report " + shell_quote(a.string()) + " --no-figures"), tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK(r.err.empty());
  auto j = nlohmann::json::parse(read_text_file(a / "report" / "report.json"));
  CHECK(j["title"] == "a");
  CHECK(j["episodes"] == 150);
  REQUIRE(j["variants"].size() == 1);
  CHECK(j["variants"][0]["name"] == "a");
  CHECK(j["variants"][0]["seeds"] == std::vector<int>{3});
  CHECK(j["variants"][0]["final_cumulative_return"]["mean"].get<double>() == Approx(a_total).epsilon(1e-12));
  // Its figures too, where gnuplot is installed: a run no longer than the window is one point per
  // curve, with a y range of none, which gnuplot used to widen with four warnings on stderr.
  if (sh("command -v gnuplot", tmp.path).status == 0) {
    const Ran drawn = sh(lander_cmd("report " + shell_quote(a.string()) + " --out " + shell_quote((tmp.path / "drawn").string())),
                         tmp.path);
    CHECK(drawn.status == 0);
    CHECK(drawn.err.empty());
  }

  // Two runs side by side: over the episodes both have, each named after its directory or run-<i>.
  const fs::path both = tmp.path / "both";
  const std::string two = "report " + shell_quote(a.string()) + " " + shell_quote(b.string());
  r = sh(lander_cmd(two + " --no-figures --out " + shell_quote(both.string())), tmp.path);
  REQUIRE(r.status == 0);
  CHECK(r.err.find("runs have 100 to 150 episodes") != std::string::npos);
  j = nlohmann::json::parse(read_text_file(both / "report.json"));
  CHECK(j["episodes"] == 100);
  REQUIRE(j["variants"].size() == 2);
  CHECK(j["variants"][1]["name"] == "run-2");
  CHECK(j["variants"][1]["label"] == "b,2");
  CHECK(j["variants"][1]["final_cumulative_return"]["mean"].get<double>() == Approx(b_total).epsilon(1e-12));
  CHECK(read_text_file(both / "curves.csv").find("\nrun-2,100,1,") != std::string::npos);
  // One run a side: the difference of the means, but no test, and no spread ("—", not "± 0.0").
  REQUIRE(j["tests"].size() == 3);
  CHECK(j["tests"][0]["difference"].is_number());
  CHECK(j["tests"][0]["t"].is_null());
  const std::string table = read_text_file(both / "table.md");
  CHECK(table.find(" | — | ") != std::string::npos);
  CHECK(table.find("± 0.0") == std::string::npos);

  // Runs whose directories share a name are told apart by their parents: x/s1 and y/s1.
  for (const char* parent : {"x", "y"}) {
    fs::create_directories(tmp.path / parent);
    fs::copy(a, tmp.path / parent / "s1", fs::copy_options::recursive);
  }
  r = sh(lander_cmd("report " + shell_quote((tmp.path / "x" / "s1").string()) + " " +
                    shell_quote((tmp.path / "y" / "s1").string() + "/") + " --no-figures --out " +
                    shell_quote((tmp.path / "xy").string())),
         tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  j = nlohmann::json::parse(read_text_file(tmp.path / "xy" / "report.json"));
  REQUIRE(j["variants"].size() == 2);
  CHECK(j["variants"][0]["label"] == "x/s1");
  CHECK(j["variants"][1]["label"] == "y/s1");
  CHECK(j["variants"][0]["name"] == "x-s1");
  CHECK(j["variants"][1]["name"] == "y-s1");

  // A run still training (no summary.json yet, a row cut short) is read as far as it got.
  fs::remove(b / "summary.json");
  { std::ofstream(b / "episodes.csv", std::ios::app) << "101,-0.5,cra"; }
  r = sh(lander_cmd("report " + shell_quote(b.string()) + " --no-figures"), tmp.path);
  REQUIRE(r.status == 0);
  CHECK(r.err.find("is unfinished (no summary.json): its 100 episodes so far") != std::string::npos);

  // Refused in one line: several directories without --out, a sweep among them, a directory of neither kind.
  fs::create_directories(tmp.path / "sweep" / "runs");
  fs::create_directories(tmp.path / "empty");
  const std::pair<std::string, std::string> refused[] = {
      {two, "--out: needed with several run directories"},
      {two + " " + shell_quote((tmp.path / "sweep").string()) + " --out x", "report takes one sweep directory, or one or more run directories"},
      {"report " + shell_quote((tmp.path / "empty").string()), "is neither a sweep directory (runs/) nor a run directory (episodes.csv)"}};
  for (const auto& [args, message] : refused) {
    INFO(args);
    r = sh(lander_cmd(args), tmp.path);
    CHECK(r.status == 2);
    CHECK(r.err.find(message) != std::string::npos);
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  }
}

// ---------------------------------------------------------------------------------------------
// Sweeps

TEST_CASE("lander sweep: bad arguments fail in one line") {
  TempDir tmp("sweep-errors");
  write_file_atomically(tmp.path / "bad.json", R"({"name":"x","seeds":"1","variants":[{"name":"a","options":{"lambda":3}}]})");
  const std::string tiny_json = shell_quote((kTests / "sweep" / "tiny.json").string());
  const std::string out = " --out " + shell_quote((tmp.path / "out").string());
  const std::string cases[] = {
      "sweep " + shell_quote((tmp.path / "bad.json").string()) + out,
      "sweep " + shell_quote((tmp.path / "missing.json").string()) + out,
      "sweep " + tiny_json,  // no --out
      "sweep " + tiny_json + out + " --seeds 3-1",
      "sweep " + tiny_json + out + " --episodes 0",
      "sweep " + tiny_json + out + " --jobs 0",
      "sweep " + tiny_json + out + " --emit pbs",
  };
  for (const std::string& c : cases) {
    INFO(c);
    const Ran r = sh(lander_cmd(c), tmp.path);
    INFO(r.err);
    CHECK(r.status == 2);
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
    CHECK(r.err.rfind("lander: error: ", 0) == 0);
  }
  CHECK_FALSE(fs::exists(tmp.path / "out"));
  // A bad --seeds is the option's fault, not the experiment file's.
  const std::pair<std::string, std::string> seeds[] = {
      {"3-1", "--seeds: seed list: range '3-1' runs backwards"},
      {"1,1", "--seeds: seed list: seed 1 given twice"},
      {"x", "--seeds: seed list: 'x' is not a non-negative 64-bit integer"}};
  for (const auto& [list, message] : seeds) {
    INFO(list);
    const Ran r = sh(lander_cmd("sweep " + tiny_json + out + " --seeds " + shell_quote(list)), tmp.path);
    CHECK(r.status == 2);
    CHECK(r.err == "lander: error: " + message + "\n");
  }
  const Ran help = sh(lander_cmd("sweep --help"), tmp.path);
  CHECK(help.status == 0);
  CHECK(help.out.find("--emit") != std::string::npos);
}

TEST_CASE("sweep --emit slurm refuses a directory #SBATCH lines cannot carry before it creates anything") {
  TempDir tmp("slurm-path");
  for (const char* name : {"s'q", "s q", "s%q", "s\\q"}) {
    INFO(name);
    const fs::path dir = tmp.path / name;
    const Ran r = sh(sweep_tiny(dir) + " --emit slurm", tmp.path);
    CHECK(r.status == 2);
    CHECK(r.err == "lander: error: --emit slurm: the sweep directory '" + dir.string() +
                       "' holds white space, quotes, backslashes or %, which #SBATCH lines cannot carry\n");
    CHECK_FALSE(fs::exists(dir));
  }
  // An existing directory is left as it was.
  const fs::path empty = tmp.path / "s q";
  fs::create_directories(empty);
  const Ran r = sh(sweep_tiny(empty) + " --emit slurm", tmp.path);
  CHECK(r.status == 2);
  CHECK(fs::is_empty(empty));
}

// `lander train` of `options` with `episodes` episodes into `run`, with `flag` (--quiet, --resume, --force).
Ran train_run(TrainOptions options, std::uint64_t episodes, const fs::path& run, const char* flag, const fs::path& scratch) {
  options.episodes = episodes;
  std::vector<std::string> argv = train_command(kLander, options, run);
  argv.emplace_back(flag);
  return sh(shell_command(argv), scratch);
}

// Makes `run` what an interruption leaves of a run of `options`: a checkpoint at 100 of its
// episodes, no summary, and the config.json of the whole run.
void leave_interrupted_run(const fs::path& run, const TrainOptions& options, const fs::path& scratch) {
  fs::remove_all(run);
  REQUIRE(train_run(options, 100, run, "--quiet", scratch).status == 0);
  fs::remove(run / "summary.json");
  write_file_atomically(run / "config.json", config_json(options));
}

// The run's config.json as another build would have written it: the same options, its "build"
// replaced (or removed, as a build before builds were recorded wrote it).
void set_run_build(const fs::path& run, const std::string& commit) {
  auto j = nlohmann::ordered_json::parse(read_text_file(run / "config.json"));
  if (commit.empty()) {
    j.erase("build");
  } else {
    j["build"] = {{"commit", commit}, {"compiler", build_compiler()}};
  }
  write_file_atomically(run / "config.json", j.dump(2) + "\n");
}

TEST_CASE("a sweep and its report say when finished runs were trained by another build") {
  TempDir tmp("builds");
  const fs::path dir = tmp.path / "sweep";
  local_sweep(dir, tmp.path);
  const std::vector<SweepRun> runs = sweep_runs(tiny());
  const std::string own = build_description();
  CHECK(own == std::string(build_commit()) + ", " + build_compiler() + ", " + math_library());
  CHECK(run_build(dir / runs[0].relative) == own);
  const std::string again = sweep_tiny(dir);
  Ran r = sh(again, tmp.path);
  REQUIRE(r.status == 0);
  CHECK(nlohmann::json::parse(r.out)["other_build"] == 0);
  CHECK(r.err.find("another build") == std::string::npos);

  set_run_build(dir / runs[1].relative, "0123456789ab");
  set_run_build(dir / runs[2].relative, "");
  CHECK(run_build(dir / runs[1].relative) == std::string("0123456789ab, ") + build_compiler());
  CHECK(run_build(dir / runs[2].relative) == "an unrecorded build");
  r = sh(again, tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  const auto j = nlohmann::json::parse(r.out);
  CHECK(j["skipped"] == 4);  // still the runs it asks for: the build is not one of their options
  CHECK(j["other_build"] == 2);
  CHECK(r.err.find("lander sweep: 2 runs here were trained, in whole or in part, by another build than this one (" + own +
                   "):\n  1 by 0123456789ab, " + build_compiler() + "\n  1 by an unrecorded build\n") != std::string::npos);

  const fs::path out = tmp.path / "report";
  r = sh(lander_cmd("report " + shell_quote(dir.string()) + " --out " + shell_quote(out.string()) + " --no-figures"),
         tmp.path);
  REQUIRE(r.status == 0);
  const auto rep = nlohmann::json::parse(read_text_file(out / "report.json"));
  CHECK(rep["builds"] == nlohmann::json{{own, 2}, {std::string("0123456789ab, ") + build_compiler(), 1}, {"an unrecorded build", 1}});
  const std::string warning = "the runs were trained by 3 different builds, whose curves need not agree: ";
  REQUIRE(rep["warnings"].size() == 1);
  CHECK(rep["warnings"][0].get<std::string>().rfind(warning, 0) == 0);
  CHECK(r.err.find("lander report: warning: " + warning) != std::string::npos);

  // One build, whichever it is, is no warning.
  for (const SweepRun& run : runs) set_run_build(dir / run.relative, "0123456789ab");
  r = sh(lander_cmd("report " + shell_quote(dir.string()) + " --out " + shell_quote(out.string()) + " --no-figures"),
         tmp.path);
  REQUIRE(r.status == 0);
  const auto one = nlohmann::json::parse(read_text_file(out / "report.json"));
  CHECK(one["builds"] == nlohmann::json{{std::string("0123456789ab, ") + build_compiler(), 4}});
  CHECK(one["warnings"].empty());
}

TEST_CASE("a report leaves out runs its experiment did not make, and refuses a run given twice") {
  TempDir tmp("report-foreign");
  const fs::path dir = tmp.path / "sweep";
  local_sweep(dir, tmp.path);
  const std::vector<SweepRun> runs = sweep_runs(tiny());
  const auto report = [&](const std::string& what) {
    const Ran r = sh(lander_cmd("report " + what + " --no-figures"), tmp.path);
    INFO(r.err);
    REQUIRE(r.status == 0);
    return std::pair{nlohmann::json::parse(read_text_file(dir / "report" / "report.json")), r.err};
  };
  const auto [clean, clean_err] = report(shell_quote(dir.string()));
  CHECK(clean["warnings"].empty());
  // Copied in: a run of one variant as another seed of the same variant (its config.json says
  // another seed), a run of another variant, and a variant the experiment does not have.
  const fs::path v0 = (dir / runs[0].relative).parent_path();
  const auto other = std::find_if(runs.begin(), runs.end(), [&](const SweepRun& r) { return (dir / r.relative).parent_path() != v0; });
  REQUIRE(other != runs.end());
  fs::copy(dir / runs[0].relative, v0 / "seed-77", fs::copy_options::recursive);
  fs::copy(dir / other->relative, v0 / "seed-78", fs::copy_options::recursive);
  fs::create_directories(dir / "runs" / "stray");
  fs::copy(dir / runs[0].relative, dir / "runs" / "stray" / "seed-1", fs::copy_options::recursive);
  const auto [mixed, mixed_err] = report(shell_quote(dir.string()));
  const std::string name = v0.filename().string();
  const std::vector<std::string> expected = {
      "runs/stray is no variant of experiment.json: reported as it is",
      "runs/" + name + "/seed-77 was not trained with variant '" + name + "' of experiment.json (its config.json differs): left out",
      "runs/" + name + "/seed-78 was not trained with variant '" + name + "' of experiment.json (its config.json differs): left out"};
  CHECK(mixed["warnings"] == nlohmann::json(expected));
  for (const std::string& w : expected) CHECK(mixed_err.find("lander report: warning: " + w) != std::string::npos);
  // The experiment's variants are as before: the same seeds and the same statistics.
  for (std::size_t i = 0; i < clean["variants"].size(); ++i) CHECK(mixed["variants"][i] == clean["variants"][i]);
  CHECK(mixed["variants"].size() == clean["variants"].size() + 1);
  fs::remove_all(v0 / "seed-77");
  fs::remove_all(v0 / "seed-78");
  fs::remove_all(dir / "runs" / "stray");

  // A finished run whose log lost rows, whole or in part, would cut every run to its length: it is
  // named and left out, and the others keep their episodes. So are a seed-0S copy and a run whose
  // config.json cannot be read.
  const fs::path first = dir / runs[0].relative;
  const std::string first_name = "runs/" + name + "/" + first.filename().string();
  const std::string log = read_text_file(first / "episodes.csv");
  const std::string summary_episodes = std::to_string(clean["episodes"].get<std::uint64_t>());
  const nlohmann::json& all = clean;  // a structured binding, which clang 14's lambdas cannot capture
  const auto left_out = [&all](const nlohmann::json& j) {
    CHECK(j["episodes"] == all["episodes"]);
    CHECK(j["variants"][0]["n"].get<int>() == all["variants"][0]["n"].get<int>() - 1);
  };
  std::size_t eleventh = 0;
  for (int i = 0; i < 11; ++i) eleventh = log.find('\n', eleventh) + 1;
  write_file_atomically(first / "episodes.csv", log.substr(0, eleventh));
  auto [cut, cut_err] = report(shell_quote(dir.string()));
  const std::string fix = ": left out (remove its directory, and the sweep trains it again)";
  CHECK(cut["warnings"] == nlohmann::json({first_name + ": its episodes.csv holds 10 episodes, its summary.json " +
                                           summary_episodes + fix}));
  left_out(cut);
  write_file_atomically(first / "episodes.csv", log.substr(0, log.size() - 5));
  std::tie(cut, cut_err) = report(shell_quote(dir.string()));
  CHECK(cut["warnings"] == nlohmann::json({first_name + ": its episodes.csv ends in a partial row, though the run is finished" + fix}));
  left_out(cut);
  // Given as a run directory, the damaged run is refused.
  const Ran alone = sh(lander_cmd("report " + shell_quote(first.string()) + " --no-figures"), tmp.path);
  CHECK(alone.status == 1);
  CHECK(alone.err.find("its episodes.csv ends in a partial row, though the run is finished") != std::string::npos);
  write_file_atomically(first / "episodes.csv", log);
  const std::string zero_name = "seed-0" + first.filename().string().substr(5);
  fs::copy(first, v0 / zero_name, fs::copy_options::recursive);
  const auto [zero, zero_err] = report(shell_quote(dir.string()));
  CHECK(zero["warnings"] == nlohmann::json({"runs/" + name + "/" + zero_name +
                                            " is no run's name (seed-S, S in decimal without leading zeros): left out"}));
  CHECK(zero["variants"] == clean["variants"]);
  fs::remove_all(v0 / zero_name);
  const std::string config = read_text_file(first / "config.json");
  write_file_atomically(first / "config.json", "{");
  const auto [unreadable, unreadable_err] = report(shell_quote(dir.string()));
  REQUIRE(unreadable["warnings"].size() == 1);
  CHECK(unreadable["warnings"][0].get<std::string>().rfind(first_name + ": its config.json cannot be read (", 0) == 0);
  left_out(unreadable);
  write_file_atomically(first / "config.json", config);

  // Runs experiment.json declares that have not started are counted, a variant without any named.
  fs::remove_all(dir / other->relative);
  const Ran part = sh(lander_cmd("report " + shell_quote(dir.string()) + " --no-figures"), tmp.path);
  REQUIRE(part.status == 0);
  const auto partial = nlohmann::json::parse(read_text_file(dir / "report" / "report.json"));
  CHECK(partial["declared_runs_not_started"] == 1);
  CHECK(nlohmann::json::parse(part.out)["not_started"] == 1);
  CHECK(partial["warnings"] == nlohmann::json({"1 runs that experiment.json declares have not started"}));
  fs::remove_all((dir / other->relative).parent_path());
  const auto [gone, gone_err] = report(shell_quote(dir.string()));
  const std::string other_name = (dir / other->relative).parent_path().filename().string();
  CHECK(gone["declared_runs_not_started"] == runs.size() / 2);
  CHECK(gone["warnings"][0] == "variant '" + other_name + "' of experiment.json has no runs yet: left out");
  // An experiment.json that cannot be read is refused, as the sweep refuses it.
  write_file_atomically(dir / "experiment.json", "garbage");
  const Ran bad = sh(lander_cmd("report " + shell_quote(dir.string()) + " --no-figures"), tmp.path);
  CHECK(bad.status != 0);
  CHECK(bad.err.find("experiment.json: ") != std::string::npos);

  // Run directories: the same run twice (by two spellings) compares it with itself, so it is refused.
  const std::string run = shell_quote((dir / runs[0].relative).string());
  const std::string again = shell_quote((dir / runs[0].relative / ".").string());
  const Ran twice = sh(lander_cmd("report " + run + " " + again + " --out " + shell_quote((tmp.path / "twice").string()) +
                                  " --no-figures"),
                       tmp.path);
  CHECK(twice.status != 0);
  CHECK(twice.err.find("are the same run: give each run once") != std::string::npos);
}

TEST_CASE("a run resumed by another build keeps the earlier build in its config.json, and a sweep counts it") {
  TempDir tmp("resume-build");
  const Experiment ex = tiny();
  const std::vector<SweepRun> runs = sweep_runs(ex);
  const fs::path dir = tmp.path / "sweep", run = dir / runs[0].relative;
  local_sweep(dir, tmp.path);
  // Run 0 as build 0123456789ab left it, stopped at 100 of its 200 episodes.
  leave_interrupted_run(run, runs[0].options, tmp.path);
  set_run_build(run, "0123456789ab");
  const BuildId other_build{"0123456789ab", build_compiler(), ""};
  const std::string other = other_build.description(), own = build_description();
  CHECK(run_builds(run) == std::vector<BuildId>{other_build});

  // The sweep continues it with this build, says so, and counts it.
  const std::string again = sweep_tiny(dir);
  Ran r = sh(again, tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  auto j = nlohmann::json::parse(r.out);
  CHECK(j["resumed"] == 1);
  CHECK(j["other_build"] == 1);
  CHECK(r.err.find("\n  1 by " + other + "\n") != std::string::npos);
  const fs::path log = dir / "logs" / ex.variants[runs[0].variant].name / ("seed-" + std::to_string(runs[0].seed) + ".log");
  CHECK(read_text_file(log).find("lander: warning: " + run.string() + " was trained so far by " + other + "; this build (" +
                                 own + ") continues it\n") != std::string::npos);
  // Finished now, it is a run of both builds.
  CHECK(run_builds(run) == std::vector<BuildId>{other_build, this_build()});
  CHECK(run_build(run) == other + ", then " + own);
  CHECK(nlohmann::json::parse(read_text_file(run / "config.json"))["earlier_builds"] ==
        nlohmann::json::array({{{"commit", "0123456789ab"}, {"compiler", build_compiler()}, {"libm", ""}}}));
  r = sh(again, tmp.path);
  REQUIRE(r.status == 0);
  j = nlohmann::json::parse(r.out);
  CHECK(j["skipped"] == 4);
  CHECK(j["other_build"] == 1);
  CHECK(r.err.find("\n  1 by " + other + ", then " + own + "\n") != std::string::npos);

  // Resumed once more by this build: no warning, and the history stays as it was.
  r = train_run(runs[0].options, 250, run, "--resume", tmp.path);
  REQUIRE(r.status == 0);
  CHECK(r.err.find("warning") == std::string::npos);
  CHECK(run_builds(run) == std::vector<BuildId>{other_build, this_build()});
  // A fresh start (--force) is this build's alone.
  REQUIRE(train_run(runs[0].options, runs[0].options.episodes, run, "--force", tmp.path).status == 0);
  CHECK(run_builds(run) == std::vector<BuildId>{this_build()});
}

TEST_CASE("a run resumed where the math library computes other bits says so, and records both") {
  TempDir tmp("resume-libm");
  const Experiment ex = tiny();
  const std::vector<SweepRun> runs = sweep_runs(ex);
  const fs::path run = tmp.path / "run";
  leave_interrupted_run(run, runs[0].options, tmp.path);
  // The same binary on a machine whose libm dispatch differs, as config.json would record it.
  auto j = nlohmann::ordered_json::parse(read_text_file(run / "config.json"));
  REQUIRE(j["build"]["libm"] == math_library());
  j["build"]["libm"] = "glibc 2.36 #0000000000000000";
  write_file_atomically(run / "config.json", j.dump(2) + "\n");
  const Ran r = train_run(runs[0].options, 150, run, "--resume", tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK(r.err.find("lander: warning: " + run.string() + " was trained so far with the math library glibc 2.36 "
                   "#0000000000000000; this machine's computes other bits (" + math_library() + ")") != std::string::npos);
  const BuildId before{this_build().commit, this_build().compiler, "glibc 2.36 #0000000000000000"};
  CHECK(run_builds(run) == std::vector<BuildId>{before, this_build()});
}

TEST_CASE("the math library's digest tells glibc's FMA variants from its SSE2 ones") {
#if defined(__x86_64__) && defined(__GLIBC__)
  if (!__builtin_cpu_supports("fma") || !__builtin_cpu_supports("avx2")) {
    WARN("this CPU has no FMA/AVX2: glibc uses its SSE2 variants whatever the tunable says");
    return;
  }
  // Masking FMA and AVX2 from glibc's dispatch, as on an older CPU, must change the digest that
  // `lander --version` (and every run's config.json) shows.
  TempDir tmp("libm-digest");
  const Ran plain = sh(shell_quote(kLander) + " --version", tmp.path);
  const Ran masked = sh("GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2_Usable,-FMA_Usable,-AVX2,-FMA " + shell_quote(kLander) + " --version", tmp.path);
  REQUIRE(plain.status == 0);
  REQUIRE(masked.status == 0);
  CHECK(plain.out.find(math_library()) != std::string::npos);
  CHECK(masked.out != plain.out);
#endif
}

TEST_CASE("train --math portable: the same bits whatever glibc dispatches to, and a resume keeps the run's library") {
  TempDir tmp("portable-math");
  const std::string mask = "GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2_Usable,-FMA_Usable,-AVX2,-FMA ";
  const auto run = [&](const std::string& math, bool masked) {
    return tmp.path / (math + (masked ? "-masked" : "-plain"));
  };
  for (const std::string math : {"libm", "portable"}) {
    for (const bool masked : {false, true}) {
      const Ran r = sh((masked ? mask : "") + lander_cmd("train --episodes 300 --seed 3 --quiet --math " + math +
                                                          " --out " + shell_quote(run(math, masked).string())),
                       tmp.path);
      INFO(r.err);
      REQUIRE(r.status == 0);
    }
  }
  CHECK(file(run("portable", false) / "episodes.csv") == file(run("portable", true) / "episodes.csv"));
  CHECK(file(run("portable", false) / "checkpoint") == file(run("portable", true) / "checkpoint"));
#if defined(__x86_64__) && defined(__GLIBC__)
  if (__builtin_cpu_supports("fma") && __builtin_cpu_supports("avx2")) {
    // What the portable library is for: libm's FMA and SSE2 variants part at episode 172 of seed 3.
    CHECK(file(run("libm", false) / "episodes.csv") != file(run("libm", true) / "episodes.csv"));
  }
#endif
  for (const bool masked : {false, true}) {
    const auto config = nlohmann::json::parse(file(run("portable", masked) / "config.json"));
    CHECK(config["math"] == "portable");
    CHECK(config["build"]["libm"].get<std::string>().rfind("portable #", 0) == 0);
  }
  CHECK(nlohmann::json::parse(file(run("portable", false) / "config.json"))["build"] ==
        nlohmann::json::parse(file(run("portable", true) / "config.json"))["build"]);
  CHECK(nlohmann::json::parse(file(run("libm", false) / "config.json"))["math"] == "libm");
  // The commands that only fly take it too (the simulator's sin, cos and log10).
  const Ran plain = sh(lander_cmd("baseline --episodes 100 --math portable"), tmp.path);
  const Ran masked = sh(mask + lander_cmd("baseline --episodes 100 --math portable"), tmp.path);
  REQUIRE(plain.status == 0);
  CHECK(plain.out == masked.out);

  // A resume keeps the run's library: another one given is refused; none given is the run's.
  const std::string resume = "train --episodes 400 --resume --quiet --out " + shell_quote(run("portable", false).string());
  Ran r = sh(lander_cmd(resume + " --math libm"), tmp.path);
  CHECK(r.status == 2);
  CHECK(r.err.find("--math libm differs from the run's portable") != std::string::npos);
  r = sh(lander_cmd(resume), tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK(r.err.find("warning") == std::string::npos);
  r = sh(lander_cmd("train --episodes 400 --seed 3 --quiet --math portable --out " +
                    shell_quote((tmp.path / "straight").string())),
         tmp.path);
  REQUIRE(r.status == 0);
  CHECK(file(run("portable", false) / "episodes.csv") == file(tmp.path / "straight" / "episodes.csv"));
  r = sh(lander_cmd("train --episodes 10 --math fast --out " + shell_quote((tmp.path / "x").string())), tmp.path);
  CHECK(r.status == 2);
  CHECK(r.err.find("--math") != std::string::npos);
}

TEST_CASE("sweep --math portable trains every run with it, and is another experiment's runs than libm's") {
  TempDir tmp("sweep-math");
  const fs::path dir = tmp.path / "sweep";
  const std::string sweep = sweep_tiny(dir) + " --episodes 20 --jobs 2 --quiet";
  Ran r = sh(sweep + " --math portable", tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK(nlohmann::json::parse(r.out)["failed"] == 0);
  const std::vector<SweepRun> runs = sweep_runs(parse_experiment(file(dir / "experiment.json")));
  REQUIRE(runs.size() == 4);
  for (const SweepRun& run : runs) {
    CHECK(run.options.math == lander::sim::MathLibrary::portable);
    CHECK(nlohmann::json::parse(file(dir / run.relative / "config.json"))["math"] == "portable");
  }
  CHECK(file(dir / "commands.txt").find(" --math=portable ") != std::string::npos);
  // Again: its own runs, of this build (which records "portable #..." for them), not another's.
  r = sh(sweep + " --math portable", tmp.path);
  REQUIRE(r.status == 0);
  CHECK(nlohmann::json::parse(r.out)["skipped"] == 4);
  CHECK(nlohmann::json::parse(r.out)["other_build"] == 0);
  CHECK(r.err.find("another build") == std::string::npos);
  r = sh(sweep, tmp.path);  // libm, the file's default: other learning options
  CHECK(r.status == 1);
  CHECK(r.err.find("has other learning options there") != std::string::npos);
  r = sh(sweep + " --math fast", tmp.path);
  CHECK(r.status == 2);
  CHECK(r.err.find("--math") != std::string::npos);

  // Variants that differ in their library alone: one build, no warning from the sweep or the report.
  const fs::path mixed_file = tmp.path / "mixed.json", mixed = tmp.path / "mixed";
  std::ofstream(mixed_file) << R"({"name":"mixed","episodes":20,"seeds":"1","options":{"hash_bits":12},)"
                               R"("variants":[{"name":"l"},{"name":"p","options":{"math":"portable"}}]})";
  r = sh(lander_cmd("sweep " + shell_quote(mixed_file.string()) + " --out " + shell_quote(mixed.string()) + " --quiet"),
         tmp.path);
  REQUIRE(r.status == 0);
  r = sh(lander_cmd("sweep " + shell_quote(mixed_file.string()) + " --out " + shell_quote(mixed.string()) + " --quiet"),
         tmp.path);
  REQUIRE(r.status == 0);
  CHECK(nlohmann::json::parse(r.out)["other_build"] == 0);
  r = sh(lander_cmd("report " + shell_quote(mixed.string()) + " --no-figures --window 5 --late 10"), tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK(nlohmann::json::parse(r.out)["warnings"] == 0);
  CHECK(nlohmann::json::parse(file(mixed / "report" / "report.json"))["builds"].size() == 2);
}

TEST_CASE("a sweep is resumable: finished runs are skipped, half-written ones redone") {
  TempDir tmp("resume");
  const fs::path ref = tmp.path / "ref", dir = tmp.path / "sweep";
  local_sweep(ref, tmp.path);
  local_sweep(dir, tmp.path);
  require_same_runs(ref, dir);

  // Run again: nothing to do.
  const std::string again = sweep_tiny(dir) + " --quiet";
  Ran r = sh(again, tmp.path);
  REQUIRE(r.status == 0);
  CHECK(nlohmann::json::parse(r.out)["skipped"] == 4);

  const std::vector<SweepRun> runs = sweep_runs(tiny());
  // Run 0 as an interruption leaves it: a checkpoint at 100 of its 200 episodes, a row cut short
  // after it, no summary.
  const fs::path r0 = dir / runs[0].relative;
  leave_interrupted_run(r0, runs[0].options, tmp.path);
  { std::ofstream(r0 / "episodes.csv", std::ios::app) << "101,-0.5,cra"; }
  // Run 1 as a crash before its first checkpoint leaves it: config.json and part of a log.
  const fs::path r1 = dir / runs[1].relative;
  fs::remove(r1 / "summary.json");
  fs::remove(r1 / "checkpoint");
  fs::resize_file(r1 / "episodes.csv", 1000);

  r = sh(again, tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  const auto j = nlohmann::json::parse(r.out);
  CHECK(j["skipped"] == 2);
  CHECK(j["resumed"] == 1);
  CHECK(j["started"] == 1);
  require_same_runs(ref, dir);

  // The same directory with other episodes is another sweep: refused, in one line.
  r = sh(again + " --episodes 300", tmp.path);
  CHECK(r.status != 0);
  CHECK(r.err.find("holds another sweep") != std::string::npos);
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  // More seeds are the same sweep, grown.
  r = sh(again + " --seeds 1-3", tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK(nlohmann::json::parse(r.out)["started"] == 2);
  // A narrower sweep afterwards (one seed again) keeps describing all of them.
  r = sh(again + " --seeds 2", tmp.path);
  REQUIRE(r.status == 0);
  CHECK(nlohmann::json::parse(r.out)["skipped"] == 2);
  const Experiment held = parse_experiment(read_text_file(dir / "experiment.json"));
  for (const ExperimentVariant& v : held.variants) CHECK(v.seeds == std::vector<std::uint64_t>{1, 2, 3});
  const std::string commands = read_text_file(dir / "commands.txt");
  CHECK(std::count(commands.begin(), commands.end(), '\n') - std::count(commands.begin(), commands.end(), '#') == 6);
}

TEST_CASE("sweep --reuse takes another sweep's finished runs of the same options and seed, whole, as it would make them") {
  TempDir tmp("reuse");
  const fs::path ref = tmp.path / "ref";
  local_sweep(ref, tmp.path);
  // Another experiment: "plain" is tiny's "truncated" under another name, "lam" is not in tiny.
  const fs::path other = tmp.path / "other.json";
  write_file_atomically(other, R"({"name": "other", "title": "other", "episodes": 200, "seeds": "1-3",
    "options": {"hash_bits": 12, "checkpoint_every": 100},
    "variants": [{"name": "plain"}, {"name": "lam", "options": {"lambda": 0.5}}]})");
  // ref's truncated seed 2 as a run that stopped at its checkpoint: not finished, so not taken.
  const std::vector<SweepRun> tiny_runs = sweep_runs(tiny());
  fs::remove(ref / tiny_runs[2].relative / "summary.json");
  REQUIRE(tiny_runs[2].relative == fs::path("runs") / "truncated" / "seed-2");
  const std::string sweep_other = lander_cmd("sweep " + shell_quote(other.string()) + " --jobs 2 --quiet --out ");

  const fs::path dir = tmp.path / "sweep";
  Ran r = sh(sweep_other + shell_quote(dir.string()) + " --reuse " + shell_quote(ref.string()), tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  auto j = nlohmann::json::parse(r.out);
  CHECK(j["reused"] == 1);
  CHECK(j["started"] == 5);
  CHECK(j["skipped"] == 0);
  const fs::path taken = dir / "runs" / "plain" / "seed-1";
  for (const char* f : {"episodes.csv", "config.json", "checkpoint", "summary.json"}) {
    INFO(f);
    CHECK(fs::equivalent(taken / f, ref / "runs" / "truncated" / "seed-1" / f));  // hard-linked
  }
  CHECK(file(dir / "logs" / "plain" / "seed-1.log") == "lander sweep: reused " + (ref / "runs" / "truncated" / "seed-1").string() + "\n");
  for (const auto& entry : fs::directory_iterator(dir / "runs" / "plain")) CHECK(entry.path().filename().string().rfind("seed-", 0) == 0);

  // The same sweep made from scratch: every run the same bytes, the reused one included.
  const fs::path fresh = tmp.path / "fresh";
  r = sh(sweep_other + shell_quote(fresh.string()), tmp.path);
  REQUIRE(r.status == 0);
  for (const SweepRun& run : sweep_runs(parse_experiment(file(other)))) {
    INFO(run.relative.string());
    for (const char* f : {"episodes.csv", "config.json", "checkpoint"}) CHECK(file(dir / run.relative / f) == file(fresh / run.relative / f));
    CHECK(summary_without_timings(dir / run.relative) == summary_without_timings(fresh / run.relative));
  }

  // Emitted for an engine: what can be reused is taken first, and the engine's jobs then skip it.
  const fs::path emitted = tmp.path / "emitted";
  r = sh(sweep_other + shell_quote(emitted.string()) + " --emit parallel --reuse " + shell_quote(ref.string()) +
             " --reuse " + shell_quote(fresh.string()),
         tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  j = nlohmann::json::parse(r.out);
  CHECK(j["reused"] == 6);
  CHECK(fs::equivalent(emitted / "runs" / "plain" / "seed-1" / "checkpoint", ref / "runs" / "truncated" / "seed-1" / "checkpoint"));
  CHECK(fs::equivalent(emitted / "runs" / "plain" / "seed-2" / "checkpoint", fresh / "runs" / "plain" / "seed-2" / "checkpoint"));

  // Across file systems the files are copied instead.
  struct stat a {}, b {};
  if (::stat("/dev/shm", &b) == 0 && ::access("/dev/shm", W_OK) == 0 && ::stat(tmp.path.c_str(), &a) == 0 &&
      a.st_dev != b.st_dev) {
    const fs::path shm = fs::path("/dev/shm") / ("lander-test-reuse-" + std::to_string(::getpid()));
    fs::remove_all(shm);
    fs::copy(dir, shm, fs::copy_options::recursive);
    const fs::path copied = tmp.path / "copied";
    r = sh(sweep_other + shell_quote(copied.string()) + " --reuse " + shell_quote(shm.string()), tmp.path);
    INFO(r.err);
    CHECK(r.status == 0);
    CHECK(nlohmann::json::parse(r.out)["reused"] == 6);
    CHECK(file(copied / "runs" / "lam" / "seed-3" / "checkpoint") == file(dir / "runs" / "lam" / "seed-3" / "checkpoint"));
    fs::remove_all(shm);
  } else {
    WARN("/dev/shm is not another, writable file system here: the copy across file systems is not tested");
  }

  // Refusals, in one line, before the sweep directory is created.
  for (const auto& [reuse, why] : std::vector<std::pair<std::string, std::string>>{
           {(tmp.path / "nothing").string(), "' is not a sweep directory (no runs/)"},
           {(tmp.path / "refused").string(), "' is the sweep directory itself"}}) {
    INFO(reuse);
    r = sh(sweep_other + shell_quote((tmp.path / "refused").string()) + " --reuse " + shell_quote(reuse), tmp.path);
    CHECK(r.status == 2);
    CHECK(r.err == "lander: error: --reuse: '" + reuse + why + "\n");
    CHECK_FALSE(fs::exists(tmp.path / "refused"));
  }
}

TEST_CASE("a sweep directory holding another experiment is refused, even with other variant names") {
  TempDir tmp("other-experiment");
  const fs::path dir = tmp.path / "sweep";
  Ran r = sh(sweep_tiny(dir) + " --emit parallel", tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  const std::string saved = file(dir / "experiment.json"), commands = file(dir / "commands.txt");
  // The same episodes and options, no variant name in common: `lander report DIR` would mix both.
  write_file_atomically(tmp.path / "other.json", R"({"name":"other","episodes":200,"seeds":"1",
    "options":{"hash_bits":12,"checkpoint_every":100},"variants":[{"name":"weighted"},{"name":"unweighted","options":{"exponent":0}}]})");
  const std::string other = lander_cmd("sweep " + shell_quote((tmp.path / "other.json").string()) + " --out " +
                                       shell_quote(dir.string()) + " --quiet");
  for (const std::string& extra : {std::string(" --emit parallel"), std::string(" --emit slurm"), std::string()}) {
    INFO("sweep other.json" << extra);
    r = sh(other + extra, tmp.path);
    CHECK(r.status == 1);
    CHECK(r.err.find("holds another sweep (it is experiment 'tiny', this is 'other')") != std::string::npos);
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  }
  CHECK(file(dir / "experiment.json") == saved);
  CHECK(file(dir / "commands.txt") == commands);
  CHECK_FALSE(fs::exists(dir / "runs" / "weighted"));
  CHECK_FALSE(fs::exists(dir / "logs" / "weighted"));
  CHECK_FALSE(fs::exists(dir / "sweep.sbatch"));
}

TEST_CASE("a sweep's trainers hold its sweep.lock: one left running by a killed sweep keeps the directory busy") {
  TempDir tmp("held");
  const fs::path dir = tmp.path / "sweep", marker = tmp.path / "held.txt", fake = tmp.path / "fake-lander";
  fs::create_directories(dir);
  // A stand-in trainer that notes whether one of its descriptors is the sweep's lock.
  write_file_atomically(fake, "#!/bin/sh\nfor f in /proc/$$/fd/*; do\n  [ \"$(readlink \"$f\")\" = " +
                                  shell_quote((dir / "sweep.lock").string()) + " ] && echo held >> " +
                                  shell_quote(marker.string()) + "\ndone\nexit 1\n");
  fs::permissions(fake, fs::perms::owner_all);
  const Ran r = sh(sweep_tiny(dir) + " --quiet --jobs 2 --lander " + shell_quote(fake.string()), tmp.path);
  CHECK(r.status == 1);  // the stand-in fails every run
  CHECK(file(marker) == "held\nheld\nheld\nheld\n");
}

TEST_CASE("a sweep refused because another runs in its directory leaves that sweep's files alone") {
  TempDir tmp("busy");
  const fs::path dir = tmp.path / "sweep";
  const std::string base = sweep_tiny(dir) + " --quiet";
  Ran r = sh(base + " --emit parallel", tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  const std::string saved = file(dir / "experiment.json"), commands = file(dir / "commands.txt"), jobs = file(dir / "jobs.txt");
  {
    // What a running `lander sweep` holds (run_sweep).
    const ExclusiveLock running(dir / "sweep.lock", "held by the test");
    for (const std::string& extra : {std::string(" --seeds 1-5"), std::string(" --seeds 1-5 --emit parallel"),
                                     std::string(" --seeds 1-5 --emit slurm")}) {
      INFO("sweep tiny.json" << extra);
      r = sh(base + extra, tmp.path);
      CHECK(r.status == 1);
      CHECK(r.err.find("another `lander sweep`, or a `lander train` it started, is running in") != std::string::npos);
      CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
      // The running sweep's resolved experiment and commands are still its own (they said seeds 1-5).
      CHECK(file(dir / "experiment.json") == saved);
      CHECK(file(dir / "commands.txt") == commands);
      CHECK(file(dir / "jobs.txt") == jobs);
      CHECK_FALSE(fs::exists(dir / "sweep.sbatch"));
      CHECK_FALSE(fs::exists(dir / "runs" / "truncated"));
    }
  }
  r = sh(base + " --seeds 1-5 --emit parallel", tmp.path);  // free again
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK(file(dir / "commands.txt") != commands);
}

TEST_CASE("emitted engine files run the same command lines as the local sweep") {
  TempDir tmp("emit");
  const fs::path dir = tmp.path / "sweep";
  const std::string base = sweep_tiny(dir);
  Ran r = sh(base + " --emit slurm --jobs 3", tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  r = sh(base + " --emit parallel", tmp.path);
  REQUIRE(r.status == 0);
  CHECK_FALSE(fs::exists(dir / "runs" / "truncated" / "seed-1"));  // emitting runs nothing
  const std::string sbatch = file(dir / "sweep.sbatch"), jobs = file(dir / "jobs.txt");
  CHECK(sbatch.find("#SBATCH --array=0-3%3\n") != std::string::npos);
  std::istringstream commands(file(dir / "commands.txt"));
  std::string line;
  int n = 0;
  while (std::getline(commands, line)) {
    if (line.empty() || line[0] == '#') continue;
    ++n;
    INFO(line);
    CHECK(line.rfind(shell_quote(kLander) + " train ", 0) == 0);
    CHECK(sbatch.find(line) != std::string::npos);
    CHECK(jobs.find(line + " \"$m\"") != std::string::npos);
  }
  CHECK(n == 4);
  CHECK(std::count(jobs.begin(), jobs.end(), '\n') == 4);
}

TEST_CASE("a tiny sweep through GNU parallel gives the local sweep's runs and report") {
  TempDir tmp("parallel");
  if (sh("command -v parallel", tmp.path).status != 0) {
    std::cout << "lander-test-skip: GNU parallel is not installed (Debian package: parallel)" << std::endl;
    WARN("GNU parallel is not installed: skipped");
    return;
  }
  const fs::path local = tmp.path / "local", par = tmp.path / "parallel";
  local_sweep(local, tmp.path);
  Ran r = sh(sweep_tiny(par) + " --emit parallel", tmp.path);
  REQUIRE(r.status == 0);
  r = sh("parallel --will-cite -j 2 < " + shell_quote((par / "jobs.txt").string()), tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  require_same_runs(local, par);
  report(local, tmp.path / "report-local", tmp.path);
  report(par, tmp.path / "report-parallel", tmp.path);
  require_same_reports(tmp.path / "report-local", tmp.path / "report-parallel");
  // A second pass finds everything finished and changes nothing.
  const std::string before = file(par / "runs" / "truncated" / "seed-1" / "summary.json");
  r = sh("parallel --will-cite -j 2 < " + shell_quote((par / "jobs.txt").string()), tmp.path);
  REQUIRE(r.status == 0);
  CHECK(file(par / "runs" / "truncated" / "seed-1" / "summary.json") == before);
}

TEST_CASE("a tiny sweep on a private single-node Slurm gives the local sweep's runs and report") {
  TempDir tmp("slurm");
  const fs::path local = tmp.path / "local", slurm = tmp.path / "slurm";
  Ran r = sh(sweep_tiny(slurm) + " --emit slurm", tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  // The helper starts munged, slurmctld and slurmd in its own directory and stops them by pid.
  r = sh(shell_quote((kTests / "sweep" / "slurm_single_node.sh").string()) + " " +
             shell_quote((tmp.path / "cluster").string()) + " timeout 300 sbatch --wait --quiet " +
             shell_quote((slurm / "sweep.sbatch").string()),
         tmp.path);
  if (r.status == 77) {
    std::cout << r.out << std::flush;  // the "lander-test-skip:" line marks the test skipped in ctest
    WARN(r.out);
    return;
  }
  INFO(r.out);
  INFO(r.err);
  REQUIRE(r.status == 0);
  local_sweep(local, tmp.path);
  require_same_runs(local, slurm);
  report(local, tmp.path / "report-local", tmp.path);
  report(slurm, tmp.path / "report-slurm", tmp.path);
  require_same_reports(tmp.path / "report-local", tmp.path / "report-slurm");
}

// ---------------------------------------------------------------------------------------------
// Figures: the pictures of `lander report` and `lander replay`, drawn by gnuplot

namespace {

const std::string kPolicy = (kTests / "golden" / "policy_h15.llpb").string();

// Names and titles that gnuplot's single-quoted strings could not hold: quotes at the start, in the
// middle and at the end, doubled quotes, backslashes, double quotes, a backquote, non-ASCII.
const std::vector<std::string> kAwkward = {"'a", "a'b", "b'", "''", "a''''b", "back\\slash\\", "\\\\server", "\"dq\" x\"",
                                           "`echo hi`", "\\\"", "ünï €", "@x $v0 %s", "|cat", "'quoted' title"};

bool have_gnuplot(const fs::path& scratch) {
  if (sh("command -v gnuplot", scratch).status == 0) return true;
  std::cout << "lander-test-skip: gnuplot is not installed (Debian package: gnuplot-nox)" << std::endl;
  WARN("gnuplot is not installed: skipped");
  return false;
}

// The text gnuplot's SVG terminal writes for a title or legend.
std::string svg_text(const std::string& text) {
  std::string out;
  for (char c : text) out += c == '&' ? "&amp;" : c == '<' ? "&lt;" : std::string(1, c);
  return "<text>" + out + "</text>";
}

}  // namespace

TEST_CASE("gnuplot reads every string lander quotes back exactly") {
  TempDir tmp("gnuplot-quote");
  if (!have_gnuplot(tmp.path)) return;
  std::string script, want;
  for (const std::string& s : kAwkward) {
    script += "print " + gnuplot_quote(s) + "\n";
    want += s + "\n";
  }
  write_file_atomically(tmp.path / "quote.gp", script);
  const Ran r = sh("gnuplot " + shell_quote((tmp.path / "quote.gp").string()), tmp.path);  // print goes to stderr
  CHECK(r.status == 0);
  CHECK(r.err == want);
  CHECK_THROWS_WITH(gnuplot_quote("a\nb"), "'a?b' has a control character, which no gnuplot string can hold");
}

TEST_CASE("replay and report draw paths, titles and labels with quotes, backslashes and non-ASCII") {
  TempDir tmp("figure-names");
  if (!have_gnuplot(tmp.path)) return;
  const std::vector<std::string> names = {"'a", "b'", "a''''b", "back\\slash \"dq\" ü`x`"};
  for (const std::string& name : names) {
    INFO(name);
    const fs::path png = tmp.path / (name + ".png");
    const Ran r = sh(lander_cmd("replay " + shell_quote(kPolicy) + " --out " + shell_quote(png.string())), tmp.path);
    INFO(r.err);
    CHECK(r.status == 0);
    CHECK(fs::exists(png));
  }

  // A run directory named 'R and its like: the report's title and legend.
  const fs::path run = tmp.path / "run";
  Ran r = sh(lander_cmd("train --hash-bits 12 --episodes 30 --quiet --out " + shell_quote(run.string())), tmp.path);
  REQUIRE(r.status == 0);
  for (const std::string& name : names) {
    INFO(name);
    fs::copy(run, tmp.path / name, fs::copy_options::recursive);
    const fs::path out = tmp.path / ("report of " + name);
    r = sh(lander_cmd("report " + shell_quote((tmp.path / name).string()) + " --window 5 --late 5 --out " +
                      shell_quote(out.string())),
           tmp.path);
    INFO(r.err);
    CHECK(r.status == 0);
    const std::string svg = file(out / "cumulative.svg");
    CHECK(svg.find(svg_text(name)) != std::string::npos);
    CHECK(svg.find(svg_text(name + " (n = 1)")) != std::string::npos);
  }

  // An experiment's title and labels, which `lander sweep` accepts as they are.
  const fs::path sweep = tmp.path / "sweep";
  const std::string title = "'quoted' title \\ \"dq\" ünï €'", label = "'a' b\\ \"c\"'";
  const Experiment ex = parse_experiment(R"({"name":"q","seeds":"1","episodes":30,"title":)" + nlohmann::json(title).dump() +
                                         R"(,"variants":[{"name":"a","label":)" + nlohmann::json(label).dump() + "}]}");
  write_file_atomically(tmp.path / "q.json", experiment_json(ex));
  r = sh(lander_cmd("sweep " + shell_quote((tmp.path / "q.json").string()) + " --out " + shell_quote(sweep.string()) +
                    " --emit parallel"),
         tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  write_finished_run(sweep / "runs" / "a" / "seed-1", std::vector<double>(30, -1.0));
  r = sh(lander_cmd("report " + shell_quote(sweep.string()) + " --window 5 --late 5"), tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  for (const char* figure : {"cumulative.svg", "landing.svg", "returns.svg"}) {
    INFO(figure);
    const std::string svg = file(sweep / "report" / figure);
    CHECK(svg.find(svg_text(title)) != std::string::npos);
    CHECK(svg.find(svg_text(label + " (n = 1)")) != std::string::npos);
  }
}

using test::names_in;

TEST_CASE("a picture gnuplot cuts short is refused: the old picture kept, no temporary left") {
  TempDir tmp("cut-short");
  // A gnuplot that writes the start of a PNG to every output of its script and exits 0, as the real
  // one does on a full disk.
  const fs::path fake = tmp.path / "fake";
  fs::create_directories(fake);
  write_file_atomically(fake / "gnuplot", "#!/bin/sh\nsed -n 's/^set output \"\\(.*\\)\"$/\\1/p' \"$1\" | "
                                          "while IFS= read -r f; do printf '\\211PNG\\r\\n\\032\\ncut short' > \"$f\"; done\n");
  fs::permissions(fake / "gnuplot", fs::perms::owner_all);
  const std::string with_fake = "PATH=" + shell_quote(fake.string()) + ":/usr/bin:/bin ";

  const fs::path pictures = tmp.path / "pictures";
  fs::create_directories(pictures);
  for (const char* name : {"a.png", "a.svg"}) {
    INFO(name);
    const fs::path out = pictures / name;
    write_file_atomically(out, "OLD\n");
    const Ran r = sh(with_fake + lander_cmd("replay " + shell_quote(kPolicy) + " --out " + shell_quote(out.string())), tmp.path);
    CHECK(r.status == 1);
    CHECK(r.out.empty());
    CHECK(r.err == "lander: error: --out: gnuplot wrote an incomplete picture for '" + out.string() + "' (17 bytes, " +
                       (out.extension() == ".png" ? "no IEND chunk" : "no </svg>") + " at its end; is the disk full?)\n");
    CHECK(file(out) == "OLD\n");
  }
  CHECK(names_in(pictures) == std::vector<std::string>{"a.png", "a.svg"});
  // A directory that is not there is named with its reason (gnuplot said "cannot open file").
  const fs::path missing = tmp.path / "missing" / "a.png";
  const Ran r = sh(lander_cmd("replay " + shell_quote(kPolicy) + " --out " + shell_quote(missing.string())), tmp.path);
  CHECK(r.status == 1);
  CHECK(r.err == "lander: error: --out: cannot write '" + missing.string() + "': No such file or directory\n");

  // The report's figures the same way.
  const fs::path sweep = tmp.path / "sweep", report = sweep / "report";
  write_finished_run(sweep / "runs" / "a" / "seed-1", std::vector<double>(30, -1.0));
  fs::create_directories(report);
  for (const char* name : {"cumulative.png", "cumulative.svg"}) write_file_atomically(report / name, "OLD\n");
  const Ran rep = sh(with_fake + lander_cmd("report " + shell_quote(sweep.string()) + " --window 5 --late 5"), tmp.path);
  CHECK(rep.status == 1);
  CHECK(rep.err == "lander: error: gnuplot wrote an incomplete picture for '" + (report / "cumulative.png").string() +
                       "' (17 bytes, no IEND chunk at its end; is the disk full?)\n");
  CHECK(file(report / "cumulative.png") == "OLD\n");
  CHECK(file(report / "cumulative.svg") == "OLD\n");
  for (const std::string& name : names_in(report)) CHECK(name.find(".tmp") == std::string::npos);
}

TEST_CASE("a picture that cannot be renamed into place names that step, and leaves no temporary") {
  TempDir tmp("rename-fails");
  // A gnuplot that writes a whole SVG to each output (PATH.tmp) and then puts a non-empty directory
  // where the picture is to go, so that the rename into place fails.
  const fs::path fake = tmp.path / "fake";
  fs::create_directories(fake);
  write_file_atomically(fake / "gnuplot", "#!/bin/sh\nsed -n 's/^set output \"\\(.*\\)\"$/\\1/p' \"$1\" | "
                                          "while IFS= read -r f; do printf '<svg>\\n</svg>\\n' > \"$f\"; "
                                          "mkdir \"${f%.tmp}\" && touch \"${f%.tmp}/x\"; done\n");
  fs::permissions(fake / "gnuplot", fs::perms::owner_all);
  const fs::path pictures = tmp.path / "pictures", out = pictures / "a.svg";
  fs::create_directories(pictures);
  const Ran r = sh("PATH=" + shell_quote(fake.string()) + ":/usr/bin:/bin " +
                       lander_cmd("replay " + shell_quote(kPolicy) + " --out " + shell_quote(out.string())),
                   tmp.path);
  CHECK(r.status == 1);
  CHECK(r.out.empty());
  CHECK(r.err == "lander: error: --out: cannot rename into place '" + out.string() + "': Is a directory\n");
  CHECK(names_in(pictures) == std::vector<std::string>{"a.svg"});
  CHECK(fs::is_directory(out));
}

TEST_CASE("a full tmpfs: replay and report keep the old pictures and leave no temporary (root only)", "[full-disk]") {
  TempDir tmp("full-tmpfs");
  if (!have_gnuplot(tmp.path)) return;
  const fs::path mnt = tmp.path / "mnt";
  fs::create_directories(mnt);
  const test::MountedTmpfs tmpfs(mnt, "2m");
  if (!tmpfs.mounted) {
    std::cout << "lander-test-skip: mounting a tmpfs needs root (the cut-short gnuplot test covers the same path)" << std::endl;
    WARN("skipped: mounting a tmpfs needs root");
    return;
  }
  // Everything but 16 KiB taken: room for the report's small tables and scripts, not for a picture.
  const auto fill = [&mnt] {
    struct statvfs st {};
    REQUIRE(::statvfs(mnt.c_str(), &st) == 0);
    const std::uint64_t free = std::uint64_t{st.f_bavail} * st.f_frsize;
    REQUIRE(free > 16384);
    std::ofstream(mnt / "fill", std::ios::binary | std::ios::app) << std::string(free - 16384, 'x');
  };

  const fs::path png = mnt / "a.png";
  Ran r = sh(lander_cmd("replay " + shell_quote(kPolicy) + " --out " + shell_quote(png.string())), tmp.path);
  REQUIRE(r.status == 0);
  const fs::path sweep = tmp.path / "sweep", report = mnt / "report";
  write_finished_run(sweep / "runs" / "a" / "seed-1", std::vector<double>(30, -1.0));
  const std::string report_cmd =
      lander_cmd("report " + shell_quote(sweep.string()) + " --window 5 --late 5 --out " + shell_quote(report.string()));
  r = sh(report_cmd, tmp.path);
  REQUIRE(r.status == 0);
  const std::string old_png = file(png), old_figure = file(report / "cumulative.png");
  fill();

  r = sh(lander_cmd("replay " + shell_quote(kPolicy) + " --seed 2 --out " + shell_quote(png.string())), tmp.path);
  CHECK(r.status == 1);
  CHECK(r.out.empty());
  CHECK(r.err.rfind("lander: error: --out: gnuplot wrote an incomplete picture for '" + png.string() + "' (", 0) == 0);
  CHECK(file(png) == old_png);
  r = sh(report_cmd, tmp.path);
  CHECK(r.status == 1);
  CHECK(r.err.find("lander: error: gnuplot wrote an incomplete picture for '" + (report / "cumulative.png").string() + "' (") !=
        std::string::npos);
  CHECK(file(report / "cumulative.png") == old_figure);
  CHECK(names_in(mnt) == std::vector<std::string>{"a.png", "fill", "report"});
  for (const std::string& name : names_in(report)) CHECK(name.find(".tmp") == std::string::npos);
}

TEST_CASE("a sweep refuses a run of its options trained for another episode count, and --reuse takes none") {
  TempDir tmp("episodes");
  const fs::path ref = tmp.path / "ref", dir = tmp.path / "sweep";
  local_sweep(ref, tmp.path);  // 200 episodes a run
  const std::string base = sweep_tiny(dir) + " --quiet --episodes 100";
  // The same options and seeds, but 200 episodes where this sweep asks for 100: nothing to reuse.
  Ran r = sh(base + " --reuse " + shell_quote(ref.string()), tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  auto j = nlohmann::json::parse(r.out);
  CHECK(j["reused"] == 0);
  CHECK(j["started"] == 4);
  // A 200-episode run put in place of one of its runs is not one of this sweep's runs.
  const SweepRun first = sweep_runs(tiny())[0];
  fs::remove_all(dir / first.relative);
  fs::copy(ref / first.relative, dir / first.relative, fs::copy_options::recursive);
  r = sh(base, tmp.path);
  CHECK(r.status == 1);
  CHECK(r.err.find("is not the run this sweep asks for (it has 200 episodes, the sweep 100)") != std::string::npos);
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
}

TEST_CASE("sweep --reuse takes no run the sweep directory has, and clears what an interrupted reuse left") {
  TempDir tmp("reuse-kept");
  const fs::path ref = tmp.path / "ref", dir = tmp.path / "sweep";
  local_sweep(ref, tmp.path);
  const std::string base = sweep_tiny(dir) + " --quiet";
  REQUIRE(sh(base + " --emit parallel", tmp.path).status == 0);  // the directory, no run yet
  // An interrupted reuse leaves its hidden temporary beside the run, with a file in it.
  const fs::path stale = dir / "runs" / "truncated" / ".seed-1.reuse";
  fs::create_directories(stale);
  write_file_atomically(stale / "episodes.csv", "stale\n");
  Ran r = sh(base + " --reuse " + shell_quote(ref.string()), tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  auto j = nlohmann::json::parse(r.out);
  CHECK(j["reused"] == 4);
  CHECK(j["started"] == 0);
  CHECK_FALSE(fs::exists(stale));
  const std::vector<SweepRun> runs = sweep_runs(tiny());
  for (const SweepRun& run : runs) CHECK(fs::equivalent(dir / run.relative / "episodes.csv", ref / run.relative / "episodes.csv"));
  // Every run is here now: a sweep with --reuse again takes none of them, and redoes nothing.
  r = sh(base + " --reuse " + shell_quote(ref.string()), tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  j = nlohmann::json::parse(r.out);
  CHECK(j["reused"] == 0);
  CHECK(j["skipped"] == 4);
  // A run of its own that stopped at a checkpoint is continued, not replaced by the source's.
  const fs::path own = dir / runs[0].relative;
  leave_interrupted_run(own, runs[0].options, tmp.path);
  r = sh(base + " --reuse " + shell_quote(ref.string()), tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  j = nlohmann::json::parse(r.out);
  CHECK(j["reused"] == 0);
  CHECK(j["resumed"] == 1);
  CHECK_FALSE(fs::equivalent(own / "episodes.csv", ref / runs[0].relative / "episodes.csv"));
}

TEST_CASE("a trainer that exits 0 without making its run counts as failed") {
  TempDir tmp("no-run");
  const fs::path dir = tmp.path / "sweep", fake = tmp.path / "fake-lander";
  write_file_atomically(fake, "#!/bin/sh\nexit 0\n");
  fs::permissions(fake, fs::perms::owner_all);
  const Ran r = sh(sweep_tiny(dir) + " --jobs 2 --lander " + shell_quote(fake.string()), tmp.path);
  INFO(r.err);
  CHECK(r.status == 1);
  const auto j = nlohmann::json::parse(r.out);
  CHECK(j["started"] == 4);
  CHECK(j["failed"] == 4);
  CHECK(r.err.find(": FAILED: ") != std::string::npos);
  CHECK(r.err.find("lander: error: 4 of 4 runs failed") != std::string::npos);
}

TEST_CASE("a sweep refuses a directory that holds files but no sweep, and leaves it as it was") {
  TempDir tmp("not-a-sweep");
  const fs::path dir = tmp.path / "notes";
  fs::create_directories(dir);
  write_file_atomically(dir / "todo.txt", "mine\n");
  for (const std::string& extra : {std::string(), std::string(" --emit parallel")}) {
    INFO("sweep tiny.json" << extra);
    const Ran r = sh(sweep_tiny(dir) + " --quiet" + extra, tmp.path);
    CHECK(r.status == 1);
    CHECK(r.err == "lander: error: '" + dir.string() + "' is not empty and holds no sweep (no experiment.json)\n");
    CHECK(names_in(dir) == std::vector<std::string>{"todo.txt"});
    CHECK(file(dir / "todo.txt") == "mine\n");
  }
}

TEST_CASE("lander report refuses an episode log whose rows skip or repeat an episode, naming the line") {
  TempDir tmp("report-order");
  const fs::path run = tmp.path / "sweep" / "runs" / "a" / "seed-1";
  write_finished_run(run, std::vector<double>(10, -1.0));
  const std::string log = file(run / "episodes.csv");
  const std::string::size_type third = [&log] {  // the start of the third row (line 4)
    std::string::size_type at = 0;
    for (int i = 0; i < 3; ++i) at = log.find('\n', at) + 1;
    return at;
  }();
  const std::string::size_type fourth = log.find('\n', third) + 1;
  const std::string row3 = log.substr(third, fourth - third);
  for (const std::string& bad : {log.substr(0, third) + log.substr(fourth),           // 1, 2, 4, ...
                                 log.substr(0, fourth) + row3 + log.substr(fourth)}) {  // 1, 2, 3, 3, ...
    write_file_atomically(run / "episodes.csv", bad);
    const Ran r = sh(lander_cmd("report " + shell_quote((tmp.path / "sweep").string()) + " --no-figures"), tmp.path);
    INFO(r.err);
    CHECK(r.status == 1);
    CHECK(r.err == "lander: error: " + (run / "episodes.csv").string() + ": line " + (bad.size() < log.size() ? "4" : "5") +
                       ": episodes out of order\n");
  }
}

TEST_CASE("a finished run whose log holds more episodes than its summary.json is left out of the report") {
  TempDir tmp("report-longer");
  const fs::path dir = tmp.path / "sweep";
  write_finished_run(dir / "runs" / "a" / "seed-1", std::vector<double>(10, -1.0));
  write_finished_run(dir / "runs" / "a" / "seed-2", std::vector<double>(10, -2.0));
  // seed-2's log goes on past the 10 episodes its summary.json says it finished.
  EpisodeRecord extra;
  extra.ret = 5.0;
  extra.outcome = sim::Outcome::landed;
  extra.decisions = 10;
  write_file_atomically(dir / "runs" / "a" / "seed-2" / "episodes.csv",
                        file(dir / "runs" / "a" / "seed-2" / "episodes.csv") + episode_row(11, extra));
  ReportOptions opt;
  opt.window = 5;
  opt.late = 5;
  const Report rep = build_report(dir, opt);
  REQUIRE(rep.variants.size() == 1);
  CHECK(rep.variants[0].seeds == std::vector<std::uint64_t>{1});
  CHECK(rep.episodes == 10);
  CHECK(rep.warnings == std::vector<std::string>{"runs/a/seed-2: its episodes.csv holds 11 episodes, its summary.json 10: left out "
                                                 "(remove its directory, and the sweep trains it again)"});
}

TEST_CASE("report.json writes an infinite t as \"inf\" or \"-inf\" by the difference's sign, and table.md gives 2 SE") {
  TempDir tmp("report-inf");
  const fs::path dir = tmp.path / "sweep", out = tmp.path / "report";
  // a, b and c: two runs alike (no spread), so Welch's t is infinite; d: runs of -1 and -3 a episode.
  const std::pair<const char*, std::pair<double, double>> variants[] = {
      {"a", {-1.0, -1.0}}, {"b", {-2.0, -2.0}}, {"c", {0.0, 0.0}}, {"d", {-1.0, -3.0}}};
  for (const auto& [name, returns] : variants) {
    write_finished_run(dir / "runs" / name / "seed-1", std::vector<double>(10, returns.first));
    write_finished_run(dir / "runs" / name / "seed-2", std::vector<double>(10, returns.second));
  }
  const Ran r = sh(lander_cmd("report " + shell_quote(dir.string()) + " --out " + shell_quote(out.string()) +
                              " --no-figures --window 5 --late 5"),
                   tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  const auto j = nlohmann::json::parse(file(out / "report.json"));
  const auto& tests = j["tests"];
  REQUIRE(tests.size() == 18);  // 3 statistics x 6 pairs
  CHECK(tests[0]["statistic"] == "final_cumulative_return");
  CHECK(tests[0]["a"] == "a");
  CHECK(tests[0]["b"] == "b");
  CHECK(tests[0]["difference"].get<double>() == 10.0);
  CHECK(tests[0]["t"] == "inf");
  CHECK(tests[0]["p"].get<double>() == 0.0);
  CHECK(tests[1]["b"] == "c");
  CHECK(tests[1]["difference"].get<double>() == -10.0);
  CHECK(tests[1]["t"] == "-inf");
  CHECK(tests[1]["p"].get<double>() == 0.0);
  // d: final cumulative returns -10 and -30, mean -20, SE 10 / sqrt(2): the table's "± 2 SE" is 14.1.
  const auto& d = j["variants"][3];
  REQUIRE(d["name"] == "d");
  CHECK(d["final_cumulative_return"]["mean"].get<double>() == -20.0);
  CHECK(d["final_cumulative_return"]["se"].get<double>() == Approx(10.0 / std::sqrt(2.0)).epsilon(1e-15));
  const std::string table = file(out / "table.md");
  CHECK(table.find("\n| d | 2 | -20.0 | 14.1 | ") != std::string::npos);
  CHECK(table.find("| final_cumulative_return | a | b | 10.0 | inf | ") != std::string::npos);
  CHECK(table.find("| final_cumulative_return | a | c | -10.0 | -inf | ") != std::string::npos);
}

TEST_CASE("build_report and build_run_report refuse a window or late of 0") {
  TempDir tmp("report-options");
  const fs::path dir = tmp.path / "sweep", run = dir / "runs" / "a" / "seed-1";
  write_finished_run(run, std::vector<double>(10, -1.0));
  for (const auto& [window, late] : {std::pair<std::uint64_t, std::uint64_t>{0, 5}, {5, 0}}) {
    INFO("window " << window << ", late " << late);
    ReportOptions opt;
    opt.window = window;
    opt.late = late;
    CHECK_THROWS_WITH(build_report(dir, opt), "--window and --late must be at least 1");
    CHECK_THROWS_WITH(build_run_report({run}, opt), "--window and --late must be at least 1");
  }
}

TEST_CASE("runs of different lengths: the final cumulative return is each run's over the episodes all have") {
  TempDir tmp("report-lengths");
  const fs::path dir = tmp.path / "sweep", out = tmp.path / "report";
  write_finished_run(dir / "runs" / "a" / "seed-1", std::vector<double>(10, -1.0));
  write_finished_run(dir / "runs" / "a" / "seed-2", std::vector<double>(20, -2.0));
  const Ran r = sh(lander_cmd("report " + shell_quote(dir.string()) + " --out " + shell_quote(out.string()) +
                              " --no-figures --window 5 --late 5"),
                   tmp.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK(r.err.find("runs have 10 to 20 episodes: the report uses the first 10 of each") != std::string::npos);
  const auto j = nlohmann::json::parse(file(out / "report.json"));
  CHECK(j["episodes"] == 10);
  const auto& c = j["variants"][0]["final_cumulative_return"];
  CHECK(c["mean"].get<double>() == -15.0);  // -10 and -20, not -10 and -40
  CHECK(c["min"].get<double>() == -20.0);
  CHECK(c["max"].get<double>() == -10.0);
  CHECK(j["variants"][0]["late_mean_return"]["mean"].get<double>() == -1.5);
  // The curve's last point is the same mean.
  CHECK(file(out / "curves.csv").find("\na,10,2,-15,") != std::string::npos);
}

TEST_CASE("experiment bounds at their edges: lambda 1, an empty label, --episodes past 1e8, --seeds twice") {
  const auto with_options = [](const std::string& options) {
    return parse_experiment(R"({"name":"x","seeds":"1","variants":[{"name":"a","options":)" + options + "}]}");
  };
  CHECK(with_options(R"({"lambda":1})").variants[0].options.coder.lambda == 1.0);
  CHECK(with_options(R"({"lambda":0})").variants[0].options.coder.lambda == 0.0);
  CHECK_THROWS_WITH(with_options(R"({"lambda":1.0000000000000002})"), "variant 'a'.options.lambda: must be in [0, 1]");
  CHECK(with_options(R"({"hash_bits":26})").variants[0].options.coder.hash_bits == 26);
  CHECK_THROWS_WITH(with_options(R"({"hash_bits":27})"), "variant 'a'.options.hash_bits: must be in [1, 26], got 27");
  CHECK_THROWS_WITH(parse_experiment(R"({"name":"x","seeds":"1","variants":[{"name":"a","label":""}]})"),
                    "variant 'a'.label: empty");
  Experiment ex = parse_experiment(R"({"name":"x","seeds":"1","variants":[{"name":"a"}]})");
  override_episodes(ex, kMaxEpisodes);
  CHECK(ex.episodes == kMaxEpisodes);
  CHECK_THROWS_WITH(override_episodes(ex, kMaxEpisodes + 1), "--episodes must be in [1, 1e8]");
  CHECK_THROWS_WITH(override_episodes(ex, 0), "--episodes must be in [1, 1e8]");
  CHECK(ex.episodes == kMaxEpisodes);
  CHECK_THROWS_WITH(override_seeds(ex, {3, 1, 3}), "--seeds: seed 3 given twice");
  CHECK_THROWS_WITH(override_seeds(ex, {}), "--seeds: no seeds");
  CHECK(ex.variants[0].seeds == std::vector<std::uint64_t>{1});
}
