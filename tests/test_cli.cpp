// The `lander` command as its users call it: train → export → inspect → fly on a tiny run, the
// committed policy flown and inspected, the JSON keys the issues spell out, and bad input (a corrupt
// blob, a blob without σ tables asked to sample, out-of-range options, an existing run directory):
// a one-line error and a non-zero exit, nothing written.
#include <catch2/catch.hpp>
#include <fcntl.h>
#include <sched.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "blob_edit.hpp"
#include "command_runner.hpp"
#include "lander/fw/controller.hpp"
#include "lander/learn/build_info.hpp"
#include "lander/learn/experiment.hpp"
#include "lander/learn/files.hpp"
#include "lander/learn/json_line.hpp"
#include "lander/learn/trainer.hpp"

using namespace lander;
using test::Ran;
namespace fs = std::filesystem;

namespace {

const fs::path kGolden = fs::path(LANDER_TESTS_DIR) / "golden";

// Runs in `dir`, so that relative paths (and anything a bug would create) stay in it.
Ran run_lander(const std::string& args, const test::TempDir& dir) {
  return test::sh("cd " + learn::shell_quote(dir.path.string()) + " && " + learn::shell_quote(LANDER_EXE) + " " + args, dir.path);
}

std::string q(const fs::path& p) { return learn::shell_quote(p.string()); }

// The last stdout line as JSON (every command ends with one).
nlohmann::json last_json(const Ran& r) {
  std::string out = r.out;
  while (!out.empty() && out.back() == '\n') out.pop_back();
  return nlohmann::json::parse(out.substr(out.rfind('\n') == std::string::npos ? 0 : out.rfind('\n') + 1));
}

// Every stdout line as JSON, for commands that print one line per item and then a summary.
std::vector<nlohmann::json> json_lines(const Ran& r) {
  std::vector<nlohmann::json> lines;
  std::istringstream in(r.out);
  for (std::string line; std::getline(in, line);) lines.push_back(nlohmann::json::parse(line));
  return lines;
}

std::set<std::string> keys(const nlohmann::json& j) {
  std::set<std::string> k;
  for (const auto& item : j.items()) k.insert(item.key());
  return k;
}

// A clear error: non-zero exit, one line on stderr naming the problem, nothing on stdout.
void require_one_line_error(const Ran& r, const std::string& fragment) {
  INFO("stderr: " << r.err);
  REQUIRE(r.status != 0);
  REQUIRE(r.out.empty());
  REQUIRE(r.err.find(fragment) != std::string::npos);
  REQUIRE(r.err.find('\n') == r.err.size() - 1);
}

// Runs lander with `args` under a file-size limit of `limit` bytes (RLIMIT_FSIZE, SIGXFSZ ignored:
// a write past it fails with EFBIG, as on a full disk), as test_crash_safety.cpp does.
Ran run_lander_limited(const std::vector<std::string>& args, const test::TempDir& dir, rlim_t limit) {
  std::vector<std::string> full = {LANDER_EXE};
  full.insert(full.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : full) argv.push_back(a.data());
  argv.push_back(nullptr);
  const std::string out = (dir.path / "limited.out").string(), err = (dir.path / "limited.err").string();
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    const int fo = ::open(out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int fe = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const rlimit rl{limit, limit};
    if (fo < 0 || fe < 0 || ::chdir(dir.path.c_str()) != 0 || ::setrlimit(RLIMIT_FSIZE, &rl) != 0) ::_exit(126);
    ::signal(SIGXFSZ, SIG_IGN);
    ::dup2(fo, 1);
    ::dup2(fe, 2);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  int raw = 0;
  REQUIRE(::waitpid(pid, &raw, 0) == pid);
  Ran r;
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : 128 + WTERMSIG(raw);
  r.out = learn::read_text_file(out);
  r.err = learn::read_text_file(err);
  return r;
}

// An executable shell script `name` in `dir` (a stand-in for gnuplot).
void write_script(const fs::path& path, const std::string& body) {
  std::ofstream(path) << "#!/bin/sh\n" << body;
  fs::permissions(path, fs::perms::owner_all);
}

}  // namespace

TEST_CASE("lander fly and baseline: the same summary keys, deterministic for a seed") {
  const test::TempDir dir("cli-fly");
  const std::string policy = q(kGolden / "policy_h15.llpb");
  const Ran a = run_lander("fly " + policy + " --episodes 20 --seed 3", dir);
  INFO(a.err);
  REQUIRE(a.status == 0);
  const nlohmann::json j = last_json(a);
  const std::set<std::string> expected = {"episodes",   "landing_rate", "crash_rate", "timeout_rate",
                                          "mean_abs_x", "mean_impact",  "mean_fuel",  "mean_return",
                                          "timeout_on_ground_rate"};
  CHECK(keys(j) == expected);
  CHECK(j["episodes"] == 20);
  CHECK(j["landing_rate"].get<double>() + j["crash_rate"].get<double>() + j["timeout_rate"].get<double>() ==
        Approx(1.0));
  CHECK(run_lander("fly " + policy + " --episodes 20 --seed 3", dir).out == a.out);
  CHECK(run_lander("fly " + policy + " --episodes 20 --seed 4", dir).out != a.out);

  const Ran b = run_lander("baseline --episodes 5", dir);
  REQUIRE(b.status == 0);
  CHECK(keys(last_json(b)) == expected);

  // --trace writes one row per decision.
  const fs::path trace = dir.path / "trace.csv";
  REQUIRE(run_lander("fly " + policy + " --episodes 2 --trace " + q(trace), dir).status == 0);
  CHECK(fs::file_size(trace) > 100);
}

TEST_CASE("lander rescue: a line per failed episode, then the summary with the landing-rate bound") {
  const test::TempDir dir("cli-rescue");
  // The default 200 episodes of seed 1 hold one of the baseline's unsavable crashes (episode 84).
  const Ran r = run_lander("rescue --samples 200 --grid-depth 1", dir);
  INFO(r.err);
  REQUIRE(r.status == 0);
  const std::vector<nlohmann::json> lines = json_lines(r);
  REQUIRE(lines.size() == 2);
  const std::set<std::string> failure = {"episode", "outcome", "x", "y", "theta", "rescued", "sequences", "rescue_return"};
  CHECK(keys(lines[0]) == failure);
  CHECK(lines[0]["episode"] == 84);
  CHECK(lines[0]["outcome"] == "crashed");
  CHECK(lines[0]["rescued"] == false);
  CHECK(lines[0]["sequences"] == 25 + 200);
  CHECK(lines[0]["rescue_return"].is_null());
  const nlohmann::json& s = lines[1];
  const std::set<std::string> summary = {"episodes", "controller", "landing_rate", "failures", "rescued",
                                         "unsaved", "sequences", "landing_rate_bound"};
  CHECK(keys(s) == summary);
  CHECK(s["controller"] == "baseline");
  CHECK(s["failures"] == 1);
  CHECK(s["unsaved"] == 1);
  CHECK(s["landing_rate"].get<double>() == 199.0 / 200.0);
  CHECK(s["landing_rate_bound"].get<double>() == 199.0 / 200.0);

  // A policy blob instead of the baseline: the small committed policy fails the same episode only.
  const Ran p = run_lander("rescue --policy " + q(kGolden / "policy_h15.llpb") + " --samples 50 --grid-depth 1", dir);
  INFO(p.err);
  REQUIRE(p.status == 0);
  const nlohmann::json ps = last_json(p);
  CHECK(ps["controller"] == (kGolden / "policy_h15.llpb").string());
  CHECK(ps["failures"] == 1);
  CHECK(ps["unsaved"] == 1);
  CHECK(json_lines(p).front()["episode"] == 84);

  require_one_line_error(run_lander("rescue --grid-levels 1", dir), "--grid-levels");
  require_one_line_error(run_lander("rescue --policy " + q(dir.path / "missing.llpb"), dir), "missing.llpb");
}

TEST_CASE("lander imitate writes a valid blob that fly flies, with a line per round") {
  const test::TempDir dir("cli-imitate");
  const std::string blob = q(dir.path / "im.llpb");
  const Ran r = run_lander("imitate --out " + blob + " --rounds 2 --episodes 20 --dtype i16", dir);
  INFO(r.err);
  REQUIRE(r.status == 0);
  const std::vector<nlohmann::json> lines = json_lines(r);
  REQUIRE(lines.size() == 3);
  const std::set<std::string> round = {"round", "beta", "landing_rate", "mean_return", "rms_thrust", "rms_rcs"};
  CHECK(keys(lines[0]) == round);
  CHECK(lines[1]["beta"] == 0.5);
  CHECK(keys(lines[2]) == std::set<std::string>{"rounds", "episodes", "alpha", "dtype", "out"});
  const Ran inspect = run_lander("inspect " + blob, dir);
  REQUIRE(inspect.status == 0);
  CHECK(last_json(inspect)["valid"] == true);
  const Ran fly = run_lander("fly " + blob + " --episodes 5", dir);
  REQUIRE(fly.status == 0);
  CHECK(last_json(fly)["episodes"] == 5);
  // The same options, the same blob.
  REQUIRE(run_lander("imitate --out " + q(dir.path / "again.llpb") + " --rounds 2 --episodes 20 --dtype i16", dir).status == 0);
  CHECK(learn::read_text_file(dir.path / "again.llpb") == learn::read_text_file(dir.path / "im.llpb"));

  require_one_line_error(run_lander("imitate --out " + blob + " --alpha 0", dir), "--alpha");
  require_one_line_error(run_lander("imitate --out " + blob + " --rounds 0", dir), "--rounds");
  require_one_line_error(run_lander("imitate", dir), "--out");
  // An output that cannot be written is refused before the rounds, which can take hours.
  require_one_line_error(run_lander("imitate --out " + q(dir.path / "no" / "such" / "dir.llpb"), dir), "No such file or directory");
}

TEST_CASE("train, export (f32, i16 with sigma, C++), inspect and fly a tiny run") {
  const test::TempDir dir("cli-pipeline");
  const fs::path run = dir.path / "run";
  const Ran t = run_lander("train --episodes 30 --hash-bits 12 --seed 2 --quiet --out " + q(run), dir);
  INFO(t.err);
  REQUIRE(t.status == 0);
  CHECK(last_json(t)["episodes"] == 30);

  const fs::path f32 = dir.path / "p.llpb", i16 = dir.path / "q.llpb", cpp = dir.path / "q.cpp";
  const Ran e1 = run_lander("export " + q(run) + " --out " + q(f32), dir);
  REQUIRE(e1.status == 0);
  CHECK(last_json(e1)["dtype"] == "f32");
  CHECK(last_json(e1)["trained_by"] == learn::build_description());  // the provenance the blob itself does not carry
  const Ran e2 = run_lander("export " + q(run) + " --out " + q(i16) + " --dtype i16 --with-sigma --cpp " + q(cpp), dir);
  REQUIRE(e2.status == 0);
  CHECK(last_json(e2)["with_sigma"] == true);
  CHECK(last_json(e2)["fingerprint"] == last_json(e1)["fingerprint"]);
  const std::string source = learn::read_text_file(cpp);
  CHECK(source.find("struct Config") != std::string::npos);
  CHECK(source.find("alignas") != std::string::npos);

  const Ran i = run_lander("inspect " + q(i16), dir);
  REQUIRE(i.status == 0);
  const nlohmann::json h = last_json(i);
  CHECK(h["valid"] == true);
  CHECK(h["hash_bits"] == 12);
  CHECK(h["active_features"] == 2300);
  CHECK(h["stochastic_mode"] == true);
  CHECK(last_json(run_lander("inspect " + q(f32), dir))["stochastic_mode"] == false);

  // The stochastic mode samples with its own seeded generator: reproducible for a seed.
  const Ran s1 = run_lander("fly " + q(i16) + " --stochastic --episodes 4 --seed 9", dir);
  REQUIRE(s1.status == 0);
  CHECK(run_lander("fly " + q(i16) + " --stochastic --episodes 4 --seed 9", dir).out == s1.out);
  require_one_line_error(run_lander("fly " + q(f32) + " --stochastic --episodes 4", dir), "export it with --with-sigma");

  // record --stochastic: the stream says its mode (header word 3) and the draws follow the seed.
  const fs::path g = dir.path / "g.stream", r1 = dir.path / "r1.stream", r2 = dir.path / "r2.stream",
                 r3 = dir.path / "r3.stream";
  const Ran rg = run_lander("record " + q(i16) + " --episodes 3 --seed 9 --out " + q(g), dir);
  REQUIRE(rg.status == 0);
  CHECK(last_json(rg)["mode"] == "greedy");
  const Ran rs = run_lander("record " + q(i16) + " --stochastic --episodes 3 --seed 9 --out " + q(r1), dir);
  REQUIRE(rs.status == 0);
  CHECK(last_json(rs)["mode"] == "stochastic");
  REQUIRE(run_lander("record " + q(i16) + " --stochastic --episodes 3 --seed 9 --out " + q(r2), dir).status == 0);
  REQUIRE(run_lander("record " + q(i16) + " --stochastic --episodes 3 --seed 10 --out " + q(r3), dir).status == 0);
  const std::string greedy = learn::read_text_file(g), sampled = learn::read_text_file(r1);
  REQUIRE(greedy.size() > 16);
  REQUIRE(sampled.size() > 16);
  CHECK(greedy.substr(12, 4) == std::string("\0\0\0\0", 4));
  CHECK(sampled.substr(12, 4) == std::string("\1\0\0\0", 4));
  CHECK(learn::read_text_file(r2) == sampled);
  CHECK(learn::read_text_file(r3) != sampled);
  require_one_line_error(run_lander("record " + q(f32) + " --stochastic --out " + q(dir.path / "x.stream"), dir),
                         "export it with --with-sigma");
  CHECK_FALSE(fs::exists(dir.path / "x.stream"));
}

TEST_CASE("a corrupt or missing blob: inspect says why and exits 1, fly refuses it") {
  const test::TempDir dir("cli-corrupt");
  std::string bytes = learn::read_text_file(kGolden / "policy_h15.llpb");
  const fs::path flipped = dir.path / "flipped.llpb", cut = dir.path / "cut.llpb";
  {
    std::string b = bytes;
    b[b.size() / 2] = static_cast<char>(b[b.size() / 2] ^ 0x10);
    std::ofstream(flipped, std::ios::binary) << b;
    std::ofstream(cut, std::ios::binary) << bytes.substr(0, 100);
  }
  const Ran a = run_lander("inspect " + q(flipped), dir);
  CHECK(a.status == 1);
  CHECK(last_json(a)["valid"] == false);
  CHECK(last_json(a)["error"].get<std::string>().find("CRC") != std::string::npos);
  const Ran b = run_lander("inspect " + q(cut), dir);
  CHECK(b.status == 1);
  CHECK(last_json(b)["error"].get<std::string>().find("truncated") != std::string::npos);

  require_one_line_error(run_lander("fly " + q(flipped), dir), "is not a valid policy: CRC");
  require_one_line_error(run_lander("fly " + q(dir.path / "absent.llpb"), dir), "cannot read");
}

TEST_CASE("bad arguments: one line, a non-zero exit, and an existing run left alone") {
  const test::TempDir dir("cli-args");
  const fs::path run = dir.path / "run";
  require_one_line_error(run_lander("train --lambda 2 --out " + q(run), dir), "--lambda");
  CHECK(!fs::exists(run));
  require_one_line_error(run_lander("train --alpha-v 0 --out " + q(run), dir), "--alpha-v");
  require_one_line_error(run_lander("train --subsets 1,7 --out " + q(run), dir), "subset");
  require_one_line_error(run_lander("fly " + q(kGolden / "policy_h15.llpb") + " --episodes 0", dir), "--episodes");
  require_one_line_error(run_lander("drop", dir), "--speed");
  require_one_line_error(run_lander("trian --episodes 5", dir), "unknown command 'trian' (commands: drop, sim,");
  require_one_line_error(run_lander("", dir), "A subcommand is required");

  REQUIRE(run_lander("train --episodes 5 --hash-bits 10 --quiet --out " + q(run), dir).status == 0);
  const std::string log = learn::read_text_file(run / "episodes.csv");
  require_one_line_error(run_lander("train --episodes 5 --hash-bits 10 --quiet --out " + q(run), dir), "--force");
  CHECK(learn::read_text_file(run / "episodes.csv") == log);
}

TEST_CASE("lander help and lander help COMMAND print the --help pages") {
  const test::TempDir dir("cli-help");
  const Ran all = run_lander("help", dir);
  CHECK(all.status == 0);
  CHECK(all.out == run_lander("--help", dir).out);
  CHECK(all.out.find("train") != std::string::npos);
  CHECK(run_lander("help help", dir).out == all.out);
  const Ran train = run_lander("help train", dir);
  CHECK(train.status == 0);
  CHECK(train.out == run_lander("train --help", dir).out);
  CHECK(train.out.find("--episodes") != std::string::npos);
  require_one_line_error(run_lander("help trian", dir), "unknown command 'trian' (commands: drop, sim,");
  require_one_line_error(run_lander("help train fly", dir), "usage: lander help [COMMAND]");
  require_one_line_error(run_lander("help --episodes", dir), "usage: lander help [COMMAND]");
}

TEST_CASE("drop and tiles print the JSON keys of their issue") {
  const test::TempDir dir("cli-json");
  const Ran d = run_lander("drop --speed 2", dir);
  REQUIRE(d.status == 0);
  CHECK(keys(last_json(d)) == std::set<std::string>{"peak_impact", "crashed", "landed", "settle_steps", "rest_height"});
  const Ran t = run_lander("tiles", dir);
  REQUIRE(t.status == 0);
  const nlohmann::json j = last_json(t);
  CHECK(j["families"] == 22);
  CHECK(j["active"] == 2300);
  CHECK(j["total"] == 162580216);
  CHECK(j["hashed_size"] == 1048576);
  CHECK(j["trace_capacity"] == 11);
  const Ran e = run_lander("tiles --encode 10,20,0,-2,0.1,0", dir);
  REQUIRE(e.status == 0);
  CHECK(last_json(e)["indices"].size() == 2300);
  CHECK(last_json(e)["weights"].size() == 2300);
  CHECK(last_json(e)["status"] == 0);
  // theta beyond 2^30 tile widths encodes as 0: the status says so (it was left out).
  const Ran far = run_lander("tiles --encode 10,20,0,-2,1e300,0", dir);
  REQUIRE(far.status == 0);
  CHECK(last_json(far)["status"] == 2);
}

TEST_CASE("bench controller: warm and flushed latencies, greedy or stochastic, one JSON line") {
  const test::TempDir dir("cli-bench-controller");
  for (const char* mode : {"greedy", "stochastic"}) {
    const Ran r = run_lander(std::string("bench controller --steps 200 --dtype i16") +
                                 (std::string(mode) == "stochastic" ? " --stochastic" : ""), dir);
    INFO(r.err);
    REQUIRE(r.status == 0);
    const nlohmann::json j = last_json(r);
    CHECK(j["mode"] == mode);
    CHECK(j["dtype"] == "i16");
    for (const char* run : {"warm", "flushed"}) {
      CHECK(j[run]["min_ns"].get<double>() <= j[run]["median_ns"].get<double>());
      CHECK(j[run]["median_ns"].get<double>() <= j[run]["p99_ns"].get<double>());
      CHECK(j[run]["p999_ns"].get<double>() <= j[run]["max_ns"].get<double>());
    }
  }
  // A paper-configuration policy without sigma tables cannot be sampled.
  const fs::path run = dir.path / "run", blob = dir.path / "p.llpb";
  REQUIRE(run_lander("train --episodes 1 --quiet --out " + q(run), dir).status == 0);
  REQUIRE(run_lander("export " + q(run) + " --dtype i16 --out " + q(blob), dir).status == 0);
  require_one_line_error(run_lander("bench controller --steps 100 --stochastic --policy " + q(blob), dir),
                         "export it with --with-sigma");
}

TEST_CASE("bench learner times a fresh table or one pretrained by one worker, the same decisions every time") {
  const test::TempDir dir("cli-bench");
  const auto decisions = [&dir](const std::string& extra) {
    const Ran r = run_lander("bench learner --episodes 20 --repeat 1 --seed 3" + extra, dir);
    REQUIRE(r.status == 0);
    const nlohmann::json j = last_json(r);
    CHECK(j["pretrain"] == (extra.empty() ? 0 : 300));
    return j["decisions"].get<std::uint64_t>();
  };
  const std::uint64_t fresh = decisions("");
  const std::uint64_t late = decisions(" --pretrain 300");
  CHECK(late == decisions(" --pretrain 300"));
  CHECK(late != fresh);  // the same 20 initial states flown by a table that has learned
  // The baseline loops make the same decisions, and the line says which loops ran.
  const Ran base = run_lander("bench learner --episodes 20 --repeat 1 --seed 3 --pretrain 300 --simd baseline", dir);
  REQUIRE(base.status == 0);
  CHECK(last_json(base)["simd"] == "baseline");
  CHECK(last_json(base)["decisions"] == late);
  require_one_line_error(run_lander("bench learner --pretrain -1", dir), "--pretrain");
  require_one_line_error(run_lander("bench learner --simd sse9", dir), "--simd");
}

TEST_CASE("bench learner --independent runs one-worker trainers side by side, each its share of the episodes") {
  const test::TempDir dir("cli-bench-independent");
  const auto run = [&dir](const std::string& args) {
    const Ran r = run_lander("bench learner --repeat 1 " + args, dir);  // fresh tables: the same for every seed
    REQUIRE(r.status == 0);
    return last_json(r);
  };
  const nlohmann::json both = run("--episodes 21 --seed 3 --workers 2 --independent");
  CHECK(both["independent"] == true);
  CHECK(both["workers"] == 2);
  // Trainer k has seed 3 + k and a share of the 21 episodes (11, then 10), flown as one worker flies them.
  const nlohmann::json first = run("--episodes 11 --seed 3");
  const nlohmann::json second = run("--episodes 10 --seed 4");
  CHECK(first["independent"] == false);
  CHECK(both["decisions"].get<std::uint64_t>() ==
        first["decisions"].get<std::uint64_t>() + second["decisions"].get<std::uint64_t>());
  CHECK(run("--episodes 11 --seed 3 --independent")["decisions"] == first["decisions"]);
  // Only Hogwild workers re-read s, so only they report the share of re-reads they skipped.
  CHECK(!both.contains("reread_skipped_share"));
  CHECK(!first.contains("reread_skipped_share"));
  const nlohmann::json hogwild = run("--episodes 40 --seed 3 --workers 2");
  REQUIRE(hogwild.contains("reread_skipped_share"));
  CHECK(hogwild["reread_skipped_share"].get<double>() >= 0.0);
  CHECK(hogwild["reread_skipped_share"].get<double>() <= 1.0);
}

TEST_CASE("bench learner --scaling puts a round of one worker before each round of K, and reports their ratios") {
  const test::TempDir dir("cli-bench-scaling");
  const Ran r = run_lander("bench learner --episodes 20 --repeat 3 --seed 3 --workers 2 --scaling", dir);
  INFO(r.err);
  REQUIRE(r.status == 0);
  const nlohmann::json j = last_json(r);
  CHECK(j["scaling"] == true);
  CHECK(j["workers"] == 2);
  CHECK(j["one_worker_decisions_per_second"].get<double>() > 0);
  // Three positive values, and the median key is the middle one.
  const auto check_three_and_median = [&j](const char* list, const char* median_key) {
    REQUIRE(j[list].size() == 3);
    std::vector<double> v;
    for (const auto& x : j[list]) v.push_back(x.get<double>());
    for (double x : v) CHECK(x > 0);
    std::sort(v.begin(), v.end());
    CHECK(j[median_key].get<double>() == v[1]);
  };
  check_three_and_median("ratios", "median_ratio");
  // The cache line's round trip before each pair of rounds, where there are two CPUs to measure it.
  cpu_set_t allowed;
  REQUIRE(sched_getaffinity(0, sizeof allowed, &allowed) == 0);
  if (CPU_COUNT(&allowed) >= 2) {
    check_three_and_median("round_trips_ns", "median_round_trip_ns");
  } else {
    CHECK(!j.contains("round_trips_ns"));
  }
  // Without it, the line says so and has none of the comparison's keys; one worker has nothing to
  // compare with.
  const Ran plain = run_lander("bench learner --episodes 20 --repeat 1 --seed 3 --workers 2", dir);
  REQUIRE(plain.status == 0);
  CHECK(last_json(plain)["scaling"] == false);
  for (const char* key : {"ratios", "median_ratio", "one_worker_decisions_per_second", "round_trips_ns"}) CHECK(!last_json(plain).contains(key));
  require_one_line_error(run_lander("bench learner --episodes 20 --scaling", dir),
                         "--scaling: compares --workers K, 2 or more, with one worker");
  require_one_line_error(run_lander("bench sim --scaling", dir), "--scaling applies to `bench learner`, not to `bench sim`");
}

TEST_CASE("bench cores times a cache line's round trip between two threads, and needs two CPUs") {
  const test::TempDir dir("cli-bench-cores");
  const Ran r = run_lander("bench cores --steps 2000 --repeat 3", dir);
  INFO(r.err);
  REQUIRE(r.status == 0);
  const nlohmann::json j = last_json(r);
  CHECK(keys(j) == std::set<std::string>{"bench", "cpus", "round_trips", "repeat", "median_round_trip_ns",
                                         "min_round_trip_ns", "max_round_trip_ns"});
  CHECK(j["bench"] == "cores");
  CHECK(j["round_trips"] == 2000);
  CHECK(j["repeat"] == 3);
  CHECK(j["cpus"].get<int>() >= 2);
  CHECK(j["min_round_trip_ns"].get<double>() > 0);
  CHECK(j["min_round_trip_ns"].get<double>() <= j["median_round_trip_ns"].get<double>());
  CHECK(j["median_round_trip_ns"].get<double>() <= j["max_round_trip_ns"].get<double>());
  // Confined to one CPU, the two threads could only take turns on it: refused, not timed.
  if (test::sh("command -v taskset", dir.path).status != 0) {
    WARN("no taskset (util-linux): the one-CPU refusal is not checked");
    return;
  }
  require_one_line_error(test::sh("cd " + q(dir.path) + " && taskset -c 0 " + learn::shell_quote(LANDER_EXE) + " bench cores", dir.path),
                         "bench cores: needs two CPUs, this process may run on 1");
}

TEST_CASE("bench refuses an option of another kind instead of ignoring it") {
  const test::TempDir dir("cli-bench-scope");
  // `bench sim --steps 1000` used to time its fixed 2,000,000 steps and print "steps":2000000.
  require_one_line_error(run_lander("bench sim --steps 1000", dir),
                         "--steps applies to `bench controller` and `bench cores`, not to `bench sim`");
  require_one_line_error(run_lander("bench controller --repeat 2", dir),
                         "--repeat applies to `bench sim`, `bench learner` and `bench cores`, not to `bench controller`");
  require_one_line_error(run_lander("bench sim --episodes 5", dir), "--episodes applies to `bench learner`, not to `bench sim`");
  require_one_line_error(run_lander("bench controller --seed 2", dir), "--seed applies to `bench learner`");
  require_one_line_error(run_lander("bench sim --independent", dir), "--independent applies to `bench learner`");
  require_one_line_error(run_lander("bench learner --steps 100", dir), "--steps applies to `bench controller`");
  require_one_line_error(run_lander("bench learner --dtype i16", dir), "--dtype applies to `bench controller`");
  require_one_line_error(run_lander("bench sim --stochastic", dir), "--stochastic applies to `bench controller`");
  CHECK(run_lander("bench learner --policy p.llpb", dir).status == 2);
  // A given policy has its own weight type: --dtype was ignored and the line said f32.
  require_one_line_error(run_lander("bench controller --steps 200 --dtype i16 --policy " + q(kGolden / "policy_h15.llpb"), dir),
                         "--dtype: chooses the default policy's type; --policy has its own");
  // The options of the kind still work.
  const Ran c = run_lander("bench controller --steps 200 --dtype i16", dir);
  REQUIRE(c.status == 0);
  CHECK(last_json(c)["steps"] == 200);
  CHECK(last_json(c)["dtype"] == "i16");
}

TEST_CASE("replay: --out quoted for gnuplot, gnuplot's messages on stderr, a missing gnuplot named") {
  const test::TempDir dir("cli-replay");
  const std::string policy = q(kGolden / "policy_h15.llpb");
  const fs::path fake = dir.path / "fake", none = dir.path / "none";
  fs::create_directories(fake);
  fs::create_directories(none);
  // A gnuplot that keeps its script, draws a minimal whole picture (a PNG's signature and IEND
  // chunk, or an empty SVG) into every `set output` file, talks on stdout, and exits with $FAKE_STATUS.
  write_script(fake / "gnuplot", "cp \"$1\" " + q(dir.path / "seen.gp") + "\n" +
                                     R"SH(sed -n 's/^set output "\(.*\)"$/\1/p' "$1" | while IFS= read -r f; do
  case "$f" in *.png.tmp) printf '\211PNG\r\n\032\n\000\000\000\000IEND\256B`\202' ;; *) printf '<svg>\n</svg>\n' ;; esac > "$f"
done
echo 'fake gnuplot: line 2: bad'
exit ${FAKE_STATUS:-0}
)SH");
  const std::string in_dir = "cd " + q(dir.path) + " && ";
  const std::string with_fake = in_dir + "PATH=" + q(fake) + ":/usr/bin:/bin ";
  const std::string evil = "x.png'; system('touch PWNED'); print '.png";
  const Ran ok = test::sh(with_fake + learn::shell_quote(LANDER_EXE) + " replay " + policy + " --out " + learn::shell_quote(evil), dir.path);
  INFO(ok.err);
  REQUIRE(ok.status == 0);
  // In gnuplot's double quotes the single quotes are plain characters: the whole name stays one
  // string (gnuplot draws into a temporary beside it, renamed over it when complete).
  CHECK(learn::read_text_file(dir.path / "seen.gp").find("set output \"" + (dir.path / evil).string() + ".tmp\"\n") !=
        std::string::npos);
  CHECK(fs::exists(dir.path / evil));
  CHECK(ok.out.find("fake gnuplot") == std::string::npos);  // stdout is the JSON line only
  CHECK(last_json(ok)["out"] == evil);
  CHECK(ok.err.find("fake gnuplot: line 2: bad") != std::string::npos);
  // The end of a line ends any gnuplot string: no quoting holds a newline, so it is refused.
  const std::string newline = "x\nsystem(\"touch PWNED\")\nprint \".png";
  require_one_line_error(run_lander("replay " + policy + " --out " + learn::shell_quote(newline), dir),
                         "--out: 'x?system(\"touch PWNED\")?print \".png' has a control character");
  CHECK(!fs::exists(dir.path / "PWNED"));

  // gnuplot refusing the script: its own message, then lander's one line; no installation advice.
  const Ran bad = test::sh(in_dir + "FAKE_STATUS=1 PATH=" + q(fake) + ":/usr/bin:/bin " + learn::shell_quote(LANDER_EXE) + " replay " + policy + " --out a.png",
                           dir.path);
  CHECK(bad.status == 1);
  CHECK(bad.out.empty());
  CHECK(bad.err == "fake gnuplot: line 2: bad\nlander: error: gnuplot failed on 'a.png' (exit status 1)\n");
  require_one_line_error(test::sh(in_dir + "PATH=" + q(none) + " " + learn::shell_quote(LANDER_EXE) + " replay " + policy + " --out a.png",
                                  dir.path),
                         "cannot run 'gnuplot' (is gnuplot-nox installed?)");

  // The real gnuplot, when there is one, runs nothing from the name either.
  if (test::sh("command -v gnuplot", dir.path).status == 0) {
    const Ran real = run_lander("replay " + policy + " --out " + learn::shell_quote(evil), dir);
    INFO(real.err);
    CHECK(real.status == 0);
    CHECK(fs::exists(dir.path / evil));
    CHECK(!fs::exists(dir.path / "PWNED"));
  }

  // lander report runs gnuplot the same way: its chatter stays off stdout.
  const fs::path sweep = dir.path / "sweep", run = sweep / "runs" / "a" / "seed-1";
  fs::create_directories(run);
  std::string csv = learn::kEpisodesHeader;
  for (std::uint64_t e = 1; e <= 20; ++e) csv += learn::episode_row(e, learn::EpisodeRecord{});
  learn::write_file_atomically(run / "episodes.csv", csv);
  learn::write_file_atomically(run / "summary.json", "{\"episodes\":20}\n");
  const Ran rep = test::sh(with_fake + learn::shell_quote(LANDER_EXE) + " report " + q(sweep) + " --window 5 --late 5", dir.path);
  INFO(rep.err);
  REQUIRE(rep.status == 0);
  CHECK(rep.out.find("fake gnuplot") == std::string::npos);
  CHECK(rep.out.find('\n') == rep.out.size() - 1);
  const fs::path figure = sweep / "report" / "cumulative.png";
  CHECK(fs::exists(figure));
  // Without gnuplot the earlier report stays as it was, its tables beside its figures: the figures
  // are drawn before the tables are replaced.
  const std::string table = learn::read_text_file(sweep / "report" / "table.md");
  learn::write_file_atomically(sweep / "report" / "table.md", "earlier\n");
  require_one_line_error(test::sh(in_dir + "PATH=" + q(none) + " " + learn::shell_quote(LANDER_EXE) + " report " + q(sweep), dir.path),
                         "cannot run 'gnuplot' (is gnuplot installed? --no-figures skips the figures)");
  CHECK(fs::exists(figure));
  CHECK(learn::read_text_file(sweep / "report" / "table.md") == "earlier\n");
  // So with --no-figures, which says so.
  REQUIRE(test::sh(with_fake + learn::shell_quote(LANDER_EXE) + " report " + q(sweep) + " --window 5 --late 5", dir.path).status == 0);
  REQUIRE(fs::exists(figure));
  const Ran plain = test::sh(in_dir + learn::shell_quote(LANDER_EXE) + " report " + q(sweep) + " --window 5 --late 5 --no-figures", dir.path);
  CHECK(plain.status == 0);
  CHECK(plain.err ==
        "lander report: removed the earlier report's figures, which --no-figures does not draw again: cumulative.png, "
        "cumulative.svg, cumulative.gp, landing.png, landing.svg, landing.gp, returns.png, returns.svg, returns.gp\n");
  CHECK(!fs::exists(figure));
  CHECK(learn::read_text_file(sweep / "report" / "table.md") == table);
}

TEST_CASE("outputs follow symbolic links, and a FIFO or device is written in place, never replaced") {
  // Each output is written to a temporary and renamed over the file. Renamed over a link, a FIFO
  // or a device (/dev/null as root) it would replace them with a regular file.
  const test::TempDir dir("cli-output-kinds");
  const std::string policy = q(kGolden / "policy_h15.llpb");
  const std::string blob = learn::read_text_file(kGolden / "policy_h15.llpb");
  // Relative and absolute links, a chain of two, and a dangling one whose target is created.
  fs::create_directories(dir.path / "sub");
  fs::create_symlink("sub/blob.llpb", dir.path / "relative");
  fs::create_symlink(dir.path / "sub" / "abs.llpb", dir.path / "absolute");
  fs::create_symlink("relative", dir.path / "chain");
  fs::create_symlink("sub/new.llpb", dir.path / "dangling");
  for (const char* link : {"relative", "absolute", "chain", "dangling"}) {
    INFO(link);
    learn::write_file_atomically(dir.path / "sub" / "blob.llpb", "old");
    learn::write_file_atomically(dir.path / "sub" / "abs.llpb", "old");
    learn::write_file_atomically(dir.path / link, blob);
    CHECK(fs::is_symlink(dir.path / link));
    CHECK(learn::read_text_file(dir.path / link) == blob);
    CHECK(!fs::exists(dir.path / (std::string(link) + ".tmp")));
  }
  CHECK(learn::read_text_file(dir.path / "sub" / "new.llpb") == blob);
  // `export` and `fly --trace` through links.
  REQUIRE(run_lander("train --episodes 20 --hash-bits 10 --out run --quiet", dir).status == 0);
  fs::create_symlink("sub/exported.llpb", dir.path / "export-link");
  REQUIRE(run_lander("export run --out export-link", dir).status == 0);
  CHECK(fs::is_symlink(dir.path / "export-link"));
  CHECK(run_lander("inspect sub/exported.llpb", dir).status == 0);
  fs::create_symlink("sub/trace.csv", dir.path / "trace-link");
  REQUIRE(run_lander("fly " + policy + " --episodes 2 --trace trace-link", dir).status == 0);
  CHECK(fs::is_symlink(dir.path / "trace-link"));
  CHECK(learn::read_text_file(dir.path / "sub" / "trace.csv").rfind("episode,decision,", 0) == 0);
  // A FIFO gets the bytes written into it, and stays a FIFO. Its read end is opened first, without
  // blocking, so that the write's open does not wait and a FIFO replaced by a file reads as empty.
  const fs::path fifo = dir.path / "fifo";
  REQUIRE(::mkfifo(fifo.c_str(), 0644) == 0);
  const int read_end = ::open(fifo.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  REQUIRE(read_end >= 0);
  learn::write_file_atomically(fifo, "through the pipe");
  char received[64] = {};
  const ssize_t got = ::read(read_end, received, sizeof received - 1);
  ::close(read_end);
  CHECK(got == 16);
  CHECK(std::string(received) == "through the pipe");
  struct stat st {};
  REQUIRE(::stat(fifo.c_str(), &st) == 0);
  CHECK(S_ISFIFO(st.st_mode));
  CHECK(!fs::exists(dir.path / "fifo.tmp"));
  // A device (a null device of the test's own, so that a regression replaces only that): the
  // bytes go to it, and it stays a device.
  const fs::path null = dir.path / "null";
  if (::mknod(null.c_str(), S_IFCHR | 0666, makedev(1, 3)) != 0) {
    WARN("cannot make a device node here (" << std::strerror(errno) << "): the device case is not checked");
    return;
  }
  learn::write_file_atomically(null, "nothing");
  REQUIRE(::stat(null.c_str(), &st) == 0);
  CHECK(S_ISCHR(st.st_mode));
  REQUIRE(run_lander("export run --out null", dir).status == 0);
  REQUIRE(run_lander("fly " + policy + " --episodes 1 --trace null", dir).status == 0);
  REQUIRE(::stat(null.c_str(), &st) == 0);
  CHECK(S_ISCHR(st.st_mode));
  CHECK(!fs::exists(dir.path / "null.tmp"));
}

TEST_CASE("outputs: standard streams by name, FIFOs without a reader, link loops, an input named OUT.tmp") {
  const test::TempDir dir("cli-output-edges");
  const std::string policy = q(kGolden / "policy_h15.llpb");
  const std::string lander = learn::shell_quote(LANDER_EXE);
  const std::string in_dir = "cd " + q(dir.path) + " && ";
  // --trace /dev/stdout with stdout appended to a file: the trace and then the JSON line follow
  // what the file held. (It used to be renamed over: the earlier lines and the JSON line were lost.)
  learn::write_file_atomically(dir.path / "log.txt", "an earlier line\n");
  REQUIRE(test::sh(in_dir + lander + " baseline --episodes 1 --trace /dev/stdout >> log.txt", dir.path).status == 0);
  const std::string log = learn::read_text_file(dir.path / "log.txt");
  CHECK(log.rfind("an earlier line\nepisode,decision,", 0) == 0);
  CHECK(log.find("{\"episodes\":1,") != std::string::npos);
  // ... and into a pipe (it used to fail: the link's target is no path).
  const Ran piped = test::sh(in_dir + lander + " fly " + policy + " --episodes 1 --trace /dev/stdout | cat", dir.path);
  INFO(piped.err);
  REQUIRE(piped.status == 0);
  CHECK(piped.out.rfind("episode,decision,", 0) == 0);
  CHECK(piped.out.find("\"landing_rate\"") != std::string::npos);
  // "-" is standard output too (it used to write a file named "-").
  const Ran dash = test::sh(in_dir + lander + " fly " + policy + " --episodes 1 --trace - | cat", dir.path);
  CHECK(dash.out == piped.out);
  CHECK(!fs::exists(dir.path / "-"));
  // A FIFO that nothing reads: refused after 2 s, not a hang; the flight never starts.
  REQUIRE(::mkfifo((dir.path / "fifo").c_str(), 0600) == 0);
  require_one_line_error(run_lander("fly " + policy + " --episodes 1 --trace fifo", dir),
                         "--trace: cannot write 'fifo': no process read from this FIFO within 2 s");
  // A loop of links: "too many levels", not a regular file in place of the link.
  fs::create_symlink("loop2", dir.path / "loop1");
  fs::create_symlink("loop1", dir.path / "loop2");
  require_one_line_error(run_lander("fly " + policy + " --episodes 1 --trace loop1", dir),
                         "--trace: cannot write 'loop1': Too many levels of symbolic links");
  CHECK(fs::is_symlink(dir.path / "loop1"));
  // An input named like the output's temporary would be overwritten and then renamed away.
  fs::copy_file(kGolden / "policy_h15.llpb", dir.path / "pol.tmp");
  require_one_line_error(run_lander("fly pol.tmp --episodes 1 --trace pol", dir),
                         "--trace: 'pol' is written as 'pol.tmp' first, which is the input 'pol.tmp'");
  require_one_line_error(run_lander("export pol.tmp --out pol", dir), "--out: 'pol' is written as 'pol.tmp' first");
  CHECK(learn::read_text_file(dir.path / "pol.tmp") == learn::read_text_file(kGolden / "policy_h15.llpb"));
  // --cpp and --out naming one file in two spellings, before either exists.
  REQUIRE(run_lander("train --episodes 5 --hash-bits 10 --out run --quiet", dir).status == 0);
  require_one_line_error(run_lander("export run --out x.llpb --cpp ./x.llpb", dir), "--cpp: './x.llpb' is also --out");
  fs::create_symlink("y.llpb", dir.path / "y-link");
  require_one_line_error(run_lander("export run --out y.llpb --cpp y-link", dir), "--cpp: 'y-link' is also --out");
  CHECK(!fs::exists(dir.path / "x.llpb"));
  CHECK(!fs::exists(dir.path / "y.llpb"));
  // export's two outputs: both are written whole before either replaces its file.
  learn::write_file_atomically(dir.path / "kept.llpb", "the earlier blob");
  require_one_line_error(run_lander("export run --out kept.llpb --cpp /dev/full", dir),
                         "--cpp: cannot write '/dev/full': No space left on device");
  CHECK(learn::read_text_file(dir.path / "kept.llpb") == "the earlier blob");
  CHECK(!fs::exists(dir.path / "kept.llpb.tmp"));
}

TEST_CASE("a valid blob too large for the host tools' controller says so, not 'another configuration'") {
  const test::TempDir dir("cli-blob-capacity");
  std::vector<std::uint8_t> b;
  {
    const std::string text = learn::read_text_file(kGolden / "policy_h15.llpb");
    b.assign(text.begin(), text.end());
  }
  fw::PolicyView view;
  REQUIRE(fw::read_blob(b.data(), b.size(), view) == fw::BlobError::ok);
  // 8 offsets on every variable and every subset size: far more active features than the
  // adopting controller's workspace (fw::kMaxAdoptedActive), and still a valid configuration.
  fw::TileCoderConfig c = view.config;
  using namespace fw::blob_layout;
  for (int v = 0; v < fw::kVariables; ++v) {
    c.variables[static_cast<std::size_t>(v)].offsets = 8;
    test::poke<std::int32_t>(b, kVariableSpecs + static_cast<std::uint32_t>(v) * kVariableBytes + 28, 8);
  }
  c.subset_sizes = fw::subset_bits({0, 1, 2, 3, 4, 5, 6});
  b[kSubsets] = c.subset_sizes;
  test::poke<std::uint64_t>(b, kFingerprint, fw::config_fingerprint(c));
  test::reseal(b);
  REQUIRE(test::check(b) == fw::BlobError::ok);
  REQUIRE(fw::make_layout(c).active > fw::kMaxAdoptedActive);
  learn::write_file_atomically(dir.path / "wide.llpb", std::string(b.begin(), b.end()));
  require_one_line_error(run_lander("fly wide.llpb --episodes 1", dir),
                         "'wide.llpb' is a valid policy, but its configuration has " +
                             std::to_string(fw::make_layout(c).active) + " active features, more than the " +
                             std::to_string(fw::kMaxAdoptedActive) + " the host tools' controller holds");
}

TEST_CASE("filesystem errors read as lander's own, and an unreadable run is not 'no run'") {
  const test::TempDir dir("cli-filesystem-errors");
  REQUIRE(run_lander("train --episodes 5 --hash-bits 10 --out run --quiet", dir).status == 0);
  // libstdc++'s "filesystem error: cannot create directories: Not a directory [run/episodes.csv]".
  require_one_line_error(run_lander("report run --out run/episodes.csv --no-figures", dir),
                         "lander: error: cannot create directories 'run/episodes.csv': Not a directory");
  // A run directory that cannot be searched: the permission is the reason (it said "holds no run").
  const bool root = ::geteuid() == 0;
  if (root && test::sh("command -v setpriv", dir.path).status != 0) {
    WARN("no setpriv to drop root's privileges: the unreadable-directory case is not checked");
    return;
  }
  fs::permissions(dir.path / "run", fs::perms::none);
  const std::string as_user = root ? "setpriv --reuid=65534 --regid=65534 --clear-groups " : "";
  const Ran r = test::sh("cd " + q(dir.path) + " && " + as_user + learn::shell_quote(LANDER_EXE) + " train --out run --resume",
                         dir.path);
  fs::permissions(dir.path / "run", fs::perms::owner_all);
  require_one_line_error(r, "--resume: cannot read 'run/config.json': Permission denied");
}

TEST_CASE("a path with control characters is quoted on one line in an error") {
  const test::TempDir dir("cli-path-controls");
  // $'...' is bash; the test's shell may be dash, so the names come from printf.
  for (const std::string& command : {std::string("inspect \"$(printf 'a\\nb.llpb')\""),
                                     std::string("export \"$(printf 'no\\033[2Jpe')\" --out x.llpb"),
                                     std::string("train --resume --out \"$(printf 't\\nx')\""),
                                     std::string("report \"$(printf 'x\\ny')\"")}) {
    INFO(command);
    const Ran r = run_lander(command, dir);
    require_one_line_error(r, "?");
    CHECK(r.err.find('\033') == std::string::npos);
  }
}

TEST_CASE("pictures to a device or a FIFO are drawn privately, checked, then written, so a failed write is seen") {
  const test::TempDir dir("cli-picture-in-place");
  const std::string policy = q(kGolden / "policy_h15.llpb");
  const fs::path fake = dir.path / "fake";
  fs::create_directories(fake);
  // A gnuplot that draws a minimal whole PNG into every `set output` file.
  write_script(fake / "gnuplot", R"SH(sed -n 's/^set output "\(.*\)"$/\1/p' "$1" | while IFS= read -r f; do
  printf '\211PNG\r\n\032\n\000\000\000\000IEND\256B`\202' > "$f"
done
)SH");
  const std::string with_fake = "cd " + q(dir.path) + " && PATH=" + q(fake) + ":/usr/bin:/bin " + learn::shell_quote(LANDER_EXE);
  // /dev/full through a link: the write fails, and says so (it used to exit 0 with nothing written).
  fs::create_symlink("/dev/full", dir.path / "full.png");
  require_one_line_error(test::sh(with_fake + " replay " + policy + " --out full.png", dir.path),
                         "--out: cannot write 'full.png': No space left on device");
  // A FIFO with a reader gets the whole picture (gnuplot's own open and close used to end the
  // reader first, and then wait for ever).
  REQUIRE(::mkfifo((dir.path / "pipe.png").c_str(), 0600) == 0);
  const Ran r = test::sh("cd " + q(dir.path) + "; (PATH=" + q(fake) + ":/usr/bin:/bin " + learn::shell_quote(LANDER_EXE) +
                             " replay " + policy + " --out pipe.png) & cat pipe.png > got.png; wait $!",
                         dir.path);
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK(fs::file_size(dir.path / "got.png") == 20);
  // No private drawing is left behind.
  const Ran left = test::sh("ls " + q(fs::temp_directory_path()) + " | grep -c '^lander-picture-' || true", dir.path);
  CHECK(left.out == "0\n");
}

TEST_CASE("train: an empty value is not 0, and resuming a finished run to its own length changes nothing") {
  const test::TempDir dir("cli-train-edges");
  for (const char* option : {"--lambda", "--alpha-v", "--alpha-u", "--exponent", "--threshold"}) {
    require_one_line_error(run_lander(std::string("train --episodes 5 --out e --quiet ") + option + " ''", dir),
                           std::string(option) + ": '' is not a finite number");
  }
  require_one_line_error(run_lander("tiles --lambda ''", dir), "--lambda: '' is not a finite number");
  CHECK(!fs::exists(dir.path / "e"));
  REQUIRE(run_lander("train --episodes 30 --hash-bits 10 --out run --quiet", dir).status == 0);
  const std::string summary = learn::read_text_file(dir.path / "run" / "summary.json");
  const std::string config = learn::read_text_file(dir.path / "run" / "config.json");
  const Ran again = run_lander("train --episodes 30 --hash-bits 10 --out run --resume", dir);
  REQUIRE(again.status == 0);
  CHECK(again.err.find("is finished (30 episodes): nothing to do") != std::string::npos);
  CHECK(again.out == summary);  // the same summary, its timing included (it used to say 0 decisions/s)
  CHECK(learn::read_text_file(dir.path / "run" / "summary.json") == summary);
  CHECK(learn::read_text_file(dir.path / "run" / "config.json") == config);
  // A config.json key of the wrong type: the file, the key and the type are named.
  auto edited = nlohmann::json::parse(config);
  edited["lambda"] = "0.75";
  learn::write_file_atomically(dir.path / "run" / "config.json", edited.dump());
  require_one_line_error(run_lander("train --episodes 40 --out run --resume", dir),
                         "--resume: run/config.json is not a lander run configuration: 'lambda' must be a number, not string");
}

TEST_CASE("a trace whose writes fail (a full disk) is an error naming the file, the final flush included") {
  const test::TempDir dir("cli-trace-full");
  const std::string policy = (kGolden / "policy_h15.llpb").string();
  const std::vector<std::vector<std::string>> commands = {{"baseline", "--episodes", "20"},
                                                          {"fly", policy, "--episodes", "3"}};
  for (std::vector<std::string> args : commands) {
    args.insert(args.end(), {"--trace", "t.csv"});
    const Ran full = run_lander_limited(args, dir, RLIM_INFINITY);
    REQUIRE(full.status == 0);
    const std::string complete = learn::read_text_file(dir.path / "t.csv");
    const auto size = static_cast<rlim_t>(complete.size());
    // One byte short: every write succeeds but the last one, which empties the stream's buffer at the end.
    for (const rlim_t limit : {size - 1, rlim_t{4096}}) {
      INFO(args[0] << " with a limit of " << limit << " bytes");
      const Ran r = run_lander_limited(args, dir, limit);
      require_one_line_error(r, "lander: error: --trace: cannot write 't.csv': File too large");
      CHECK(r.status == 1);
      // The failed run loses nothing: the previous trace is as it was, and no partial file is left.
      CHECK(learn::read_text_file(dir.path / "t.csv") == complete);
      CHECK(!fs::exists(dir.path / "t.csv.tmp"));
    }
  }
}

TEST_CASE("a trace goes to a device in place, and a directory is refused") {
  const test::TempDir dir("cli-trace-places");
  REQUIRE(run_lander("baseline --episodes 2 --trace /dev/null", dir).status == 0);
  fs::create_directories(dir.path / "d");
  require_one_line_error(run_lander("baseline --episodes 2 --trace d", dir),
                         "lander: error: --trace: cannot write 'd': Is a directory");
  CHECK(!fs::exists(dir.path / "d.tmp"));
  // A trace that fails because the policy is refused leaves no file either.
  require_one_line_error(run_lander("fly missing.llpb --trace t.csv", dir), "missing.llpb");
  CHECK(!fs::exists(dir.path / "t.csv"));
  CHECK(!fs::exists(dir.path / "t.csv.tmp"));
}

TEST_CASE("integer options take base-10 digits in their range only") {
  const test::TempDir dir("cli-integers");
  const std::string policy = q(kGolden / "policy_h15.llpb"), out = q(dir.path / "out");
  // Every integer option of every subcommand, with whatever else the subcommand requires.
  const std::vector<std::pair<std::string, std::vector<std::string>>> options = {
      {"train --out " + out, {"--episodes", "--seed", "--workers", "--hash-bits", "--checkpoint-every"}},
      {"tiles", {"--hash-bits"}},
      {"baseline", {"--episodes", "--seed"}},
      {"fly " + policy, {"--episodes", "--seed"}},
      {"record " + policy + " --out " + out, {"--episodes", "--seed"}},
      {"replay " + policy + " --out " + q(dir.path / "r.png"), {"--seed"}},
      {"bench learner", {"--steps", "--repeat", "--episodes", "--workers", "--seed", "--pretrain"}},
      {"sweep " + q(fs::path(LANDER_TESTS_DIR) / "sweep" / "tiny.json") + " --out " + out, {"--jobs", "--episodes"}},
      {"report " + out, {"--window", "--late"}}};
  // strtoull in base 0 read these as 2^64 - 1, octal 8, 16, 1, saturated, 0 (and 1000 for 1e3 nowhere).
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"-1", "is outside ["},         {"010", "is not a base-10 integer in ["}, {"0x10", "is not a base-10 integer in ["},
      {"+1", "is not a base-10 integer in ["}, {"99999999999999999999", "is outside ["},
      {"abc", "is not a base-10 integer in ["}, {"1e3", "is not a base-10 integer in ["}, {"' 7'", "is not a base-10 integer in ["}};
  for (const auto& [command, names] : options) {
    for (const std::string& name : names) {
      for (const auto& [value, message] : bad) {
        INFO(command << " " << name << "=" << value);
        const Ran r = run_lander(command + " " + name + "=" + value, dir);
        require_one_line_error(r, name + ": ");
        require_one_line_error(r, message);
      }
    }
  }
  CHECK(!fs::exists(dir.path / "out"));
  // The messages name the range, and the whole range is there: the largest seed flies.
  require_one_line_error(run_lander("fly " + policy + " --episodes abc", dir),
                         "--episodes: 'abc' is not a base-10 integer in [1, 100000000]");
  require_one_line_error(run_lander("baseline --episodes=010", dir), "--episodes: '010' is not a base-10 integer in [1, 100000000]");
  require_one_line_error(run_lander("fly " + policy + " --seed -1", dir), "--seed: -1 is outside [0, 18446744073709551615]");
  require_one_line_error(run_lander("train --checkpoint-every=-1 --out " + out, dir), "--checkpoint-every: -1 is outside [1, ");
  const Ran top = run_lander("fly " + policy + " --episodes 1 --seed 18446744073709551615", dir);
  CHECK(top.status == 0);
  CHECK(run_lander("baseline --episodes 1 --seed 0", dir).status == 0);
}

TEST_CASE("floating-point options with a range refuse NaN and infinities") {
  const test::TempDir dir("cli-finite");
  for (const std::string option : {"--speed", "--theta", "--omega"}) {
    for (const std::string value : {"nan", "NaN", "-nan", "inf", "-inf", "infinity"}) {
      INFO(option << " " << value);
      const std::string speed = option == "--speed" ? "" : "--speed 1 ";
      require_one_line_error(run_lander("drop " + speed + option + "=" + value, dir), option + ": '" + value + "' is not a finite number in [");
    }
  }
  require_one_line_error(run_lander("drop --speed 2000", dir), "--speed: 2000 is outside [0, 1000]");
  CHECK(run_lander("drop --speed 1000 --theta -1000 --omega 1e3", dir).status == 0);
}

TEST_CASE("sim --commands needs a regular file with a command row; its errors stay printable") {
  const test::TempDir dir("cli-sim-commands");
  const std::string sim = "sim --state 0,10,0,0,0,0 --commands ";
  const fs::path empty = dir.path / "empty.csv", header = dir.path / "header.csv", binary = dir.path / "binary.csv",
                 one = dir.path / "one.csv";
  std::ofstream(empty).flush();
  std::ofstream(header) << "thrust,rcs\n# nothing yet\n";
  std::ofstream(binary, std::ios::binary) << std::string("\x01\x02\x1b[31m\xff\xfe\xc2\x85\xc3\xa9,1\n", 15);
  std::ofstream(one) << "thrust,rcs\n1.6,0\n";
  require_one_line_error(run_lander(sim + q(dir.path), dir), "--commands: " + dir.path.string() + ": is a directory");
  require_one_line_error(run_lander(sim + q(empty), dir), "--commands: " + empty.string() + ": no thrust,rcs rows");
  require_one_line_error(run_lander(sim + q(header), dir), "no thrust,rcs rows");
  require_one_line_error(run_lander(sim + "/dev/null", dir), "--commands: /dev/null: not a regular file or a pipe");
  require_one_line_error(run_lander(sim + q(dir.path / "absent.csv"), dir), "absent.csv: cannot read: No such file or directory");
  // Control characters and stray bytes become '?'; well-formed UTF-8 (é) stays.
  require_one_line_error(run_lander(sim + q(binary), dir), ":1: --commands: '???[31m????é' is not a finite number");
  const Ran r = run_lander(sim + q(one), dir);
  CHECK(r.status == 0);
  CHECK(last_json(r)["t"] == 0.5);
  // The same rows from a pipe, as standard input (-) and as a named pipe, fly the same.
  const Ran piped = test::sh("cat " + q(one) + " | " + learn::shell_quote(LANDER_EXE) + " " + sim + "-", dir.path);
  CHECK(piped.status == 0);
  CHECK(piped.out == r.out);
  const fs::path fifo = dir.path / "rows.fifo";
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  const Ran named = test::sh("cat " + q(one) + " > " + q(fifo) + " & " + learn::shell_quote(LANDER_EXE) + " " + sim + q(fifo), dir.path);
  CHECK(named.status == 0);
  CHECK(named.out == r.out);
}

TEST_CASE("sim refuses an initial state beyond its bounds, which would overflow, and takes subnormal numbers") {
  const test::TempDir dir("cli-sim-state");
  const fs::path rows = dir.path / "rows.csv";
  std::ofstream(rows) << "1.6,0\n1.6,0\n";
  const std::string commands = " --commands " + q(rows);
  // Finite, but the contact impulses of such a speed or spin overflowed to infinity (printed as null).
  require_one_line_error(run_lander("sim --state=0,10,0,-1e200,0,0" + commands, dir),
                         "--state: VY = -1e+200 is outside [-1000, 1000] m/s");
  require_one_line_error(run_lander("sim --state=0,10,0,0,1.7e308,1.7e308" + commands, dir),
                         "--state: THETA = 1.7e+308 is outside [-1000, 1000] rad");
  require_one_line_error(run_lander("sim --state=1.7e308,10,0,0,0,0" + commands, dir),
                         "--state: X = 1.7e+308 is outside [-10000, 10000] m");
  // The bounds themselves, in every corner, fly finite numbers.
  for (const std::string state : {"1e4,1e4,1e3,-1e3,1e3,1e3", "-1e4,-1e4,-1e3,1e3,-1e3,-1e3", "0,0.1,0,-1e3,1e3,1e3"}) {
    INFO(state);
    const Ran r = run_lander("sim --state=" + state + commands, dir);
    REQUIRE(r.status == 0);
    CHECK(r.out.find("null") == std::string::npos);
  }
  // 1e-320 is finite (subnormal): it was refused as "not a finite number".
  const Ran tiny = run_lander("sim --state=0,1e-320,0,0,0,0" + commands, dir);
  CHECK(tiny.status == 0);
  CHECK(tiny.err.empty());
}

TEST_CASE("no output replaces the command's own input: the run's files, the policy, the other output") {
  const test::TempDir dir("cli-output-over-input");
  const fs::path run = dir.path / "run", blob = dir.path / "p.llpb", link = dir.path / "link.json";
  REQUIRE(run_lander("train --episodes 30 --seed 2 --quiet --out " + q(run), dir).status == 0);
  REQUIRE(run_lander("export " + q(run) + " --out " + q(blob), dir).status == 0);
  fs::create_symlink(run / "config.json", link);
  const auto files = [&] {
    std::string all;
    for (const fs::path& f : {run / "checkpoint", run / "config.json", run / "episodes.csv", run / "summary.json", blob}) {
      all += learn::read_text_file(f);
    }
    return all;
  };
  const std::string before = files();
  for (const char* f : {"checkpoint", "config.json", "episodes.csv", "summary.json"}) {
    require_one_line_error(run_lander("export " + q(run) + " --out " + q(run / f), dir),
                           "--out: '" + (run / f).string() + "' is the input '" + (run / f).string() + "': writing it would destroy it");
  }
  require_one_line_error(run_lander("export " + q(run) + " --out " + q(link), dir),
                         "--out: '" + link.string() + "' is the input '" + (run / "config.json").string() + "'");
  require_one_line_error(run_lander("export " + q(run) + " --cpp " + q(run / "checkpoint"), dir), "--cpp: '");
  require_one_line_error(run_lander("export " + q(blob) + " --out " + q(blob), dir), "is the input");
  const fs::path both = dir.path / "both";
  require_one_line_error(run_lander("export " + q(run) + " --out " + q(both) + " --cpp " + q(both), dir),
                         "--cpp: '" + both.string() + "' is also --out: the C++ source would replace the blob");
  CHECK(!fs::exists(both));
  require_one_line_error(run_lander("fly " + q(blob) + " --episodes 2 --trace " + q(blob), dir), "--trace: '");
  require_one_line_error(run_lander("record " + q(blob) + " --episodes 2 --out " + q(dir.path / "." / "p.llpb"), dir),
                         "--out: '");
  const fs::path png = dir.path / "p.png";
  fs::copy_file(blob, png);
  require_one_line_error(run_lander("replay " + q(png) + " --out " + q(png), dir), "--out: '");
  CHECK(files() == before);
  // --namespace names the C++ source's namespace: without --cpp it would be silently unused.
  require_one_line_error(run_lander("export " + q(run) + " --out " + q(dir.path / "n.llpb") + " --namespace x", dir),
                         "--namespace: names the namespace of --cpp, which is not given");
  CHECK(!fs::exists(dir.path / "n.llpb"));
}

TEST_CASE("export refuses to write a blob the firmware would refuse: i16 weights past their scale") {
  // Step sizes of 2 diverge within a few hundred episodes; the checkpoint holds the huge weights.
  const test::TempDir dir("cli-export-invalid");
  const fs::path run = dir.path / "run", i16 = dir.path / "i16.llpb", f32 = dir.path / "f32.llpb";
  const Ran diverged = run_lander("train --alpha-v 2 --alpha-u 2 --episodes 3000 --checkpoint-every 100 --quiet --out " + q(run), dir);
  REQUIRE(diverged.status == 1);
  REQUIRE(fs::exists(run / "checkpoint"));
  const Ran r = run_lander("export " + q(run) + " --dtype i16 --out " + q(i16), dir);
  CHECK(r.status == 1);
  CHECK(r.err.find("export: the i16 blob of '" + run.string() +
                   "' would not be valid (table scale out of range): its weights are too large for i16; try --dtype f32") !=
        std::string::npos);
  CHECK(!fs::exists(i16));
  // The f32 blob holds the same weights exactly, and is valid.
  REQUIRE(run_lander("export " + q(run) + " --out " + q(f32), dir).status == 0);
  CHECK(run_lander("inspect " + q(f32), dir).status == 0);
}

TEST_CASE("golden controller fails on a policy it cannot load, and on output it cannot write") {
  const test::TempDir dir("cli-golden");
  const fs::path empty = dir.path / "empty.llpb";
  std::ofstream(empty).flush();
  const Ran r = run_lander("golden controller --policy " + q(empty), dir);
  require_one_line_error(r, "lander: error: '" + empty.string() + "' is not a valid policy: truncated");
  CHECK(r.status == 1);
  // A redirect to a full disk is not a success either.
  const Ran full = run_lander("golden tiles >/dev/full", dir);
  require_one_line_error(full, "lander: error: cannot write the output");
  CHECK(full.status == 1);
  // Nor are the help pages and the version (they exited 0).
  const Ran version = run_lander("--version", dir);
  CHECK(version.status == 0);
  CHECK(version.out == std::string(LANDER_TEST_VERSION) + " (" + learn::build_description() + ")\n");
  for (const std::string args : {"--help", "help train", "train --help", "--version"}) {
    INFO(args);
    const Ran r = run_lander(args + " >/dev/full", dir);
    require_one_line_error(r, "lander: error: cannot write the output");
    CHECK(r.status == 1);
  }
}

TEST_CASE("export --cpp --namespace takes C++ namespace names only, and writes nothing otherwise") {
  const test::TempDir dir("cli-namespace");
  const std::string policy = q(kGolden / "policy_h15.llpb");
  const fs::path blob = dir.path / "p.llpb", cpp = dir.path / "p.cpp";
  const std::string files = " --out " + q(blob) + " --cpp " + q(cpp) + " --namespace ";
  for (const std::string ns : {"a b", "1x", "int", "a::", "::a", "a:::b", "ok::class", "x-y", "a;b", "std", "std::p", "_A",
                               "a::_Policy", "a__b", "__p", "main", "NULL", "a::EOF", "errno", "stdin", "p::assert"}) {
    INFO(ns);
    require_one_line_error(run_lander("export " + policy + files + learn::shell_quote(ns), dir),
                           "--namespace: '" + ns + "' is not a C++ namespace name");
    CHECK(!fs::exists(blob));
    CHECK(!fs::exists(cpp));
  }
  require_one_line_error(run_lander("export " + policy + files + "''", dir), "--namespace: an empty value");
  // Nested std and lander are fine: the source names ::std and ::lander (it did not, and its
  // std::size_t then meant flight::_policy2::std::size_t). It compiles, with the C headers in front.
  const Ran r = run_lander("export " + policy + files + "flight::_policy2::std::lander::main", dir);
  REQUIRE(r.status == 0);
  CHECK(learn::read_text_file(cpp).find("namespace flight::_policy2::std::lander::main {") != std::string::npos);
  const fs::path unit = dir.path / "unit.cpp";
  learn::write_file_atomically(unit, std::string("#include <cassert>\n#include <cerrno>\n#include <cstdio>\n#include ") +
                                         "\"" + cpp.string() + "\"\n" +
                                         "int main() { return flight::_policy2::std::lander::main::blob_size > 0 ? 0 : 1; }\n");
  const Ran compiled = test::sh(learn::shell_quote(LANDER_CXX) + " -std=c++20 -fsyntax-only -I" +
                                    q(fs::path(LANDER_TESTS_DIR).parent_path() / "firmware" / "include") + " " + q(unit),
                                dir.path);
  INFO(compiled.err);
  CHECK(compiled.status == 0);
}

TEST_CASE("a directory or an unreadable file where a blob belongs: the path and the reason") {
  const test::TempDir dir("cli-blob-path");
  const std::string d = dir.path.string();
  require_one_line_error(run_lander("inspect " + q(dir.path), dir), "lander: error: " + d + ": is a directory");
  require_one_line_error(run_lander("fly " + q(dir.path), dir), "lander: error: " + d + ": is a directory");
  require_one_line_error(run_lander("golden controller --policy " + q(dir.path), dir), "--policy: " + d + ": is a directory");
  require_one_line_error(run_lander("bench controller --policy " + q(dir.path), dir), "--policy: " + d + ": is a directory");
  require_one_line_error(run_lander("inspect " + q(dir.path / "absent.llpb"), dir),
                         (dir.path / "absent.llpb").string() + ": cannot read: No such file or directory");
}

TEST_CASE("string options refuse an empty value and the next option taken as one") {
  const test::TempDir dir("cli-strings");
  const std::string policy = q(kGolden / "policy_h15.llpb");
  // `--out= --quiet` used to train into a directory named --quiet.
  require_one_line_error(run_lander("train --episodes 1 --out= --quiet", dir), "--out: '--quiet' is an option, not a value");
  CHECK(!fs::exists(dir.path / "--quiet"));
  require_one_line_error(run_lander("train --subsets= --quiet --out run", dir), "--subsets: '--quiet' is an option, not a value");
  require_one_line_error(run_lander("train --subsets '' --out run", dir), "--subsets: an empty value");
  require_one_line_error(run_lander("fly " + policy + " --trace ''", dir), "--trace: an empty value");
  require_one_line_error(run_lander("baseline --trace= --episodes 1", dir), "--trace: '--episodes' is an option, not a value");
  require_one_line_error(run_lander("golden controller --policy ''", dir), "--policy: an empty value");
  require_one_line_error(run_lander("bench controller --policy=", dir), "--policy");
  require_one_line_error(run_lander("record " + policy + " --out ''", dir), "--out: an empty value");
  require_one_line_error(run_lander("replay " + policy + " --out ''", dir), "--out: an empty value");
  CHECK(!fs::exists(dir.path / "run"));
}

TEST_CASE("an output named /dev/stderr goes to standard error, and an atomic write to a directory is refused") {
  const test::TempDir dir("cli-stderr-output");
  const Ran r = run_lander("baseline --episodes 1 --trace /dev/stderr", dir);
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK(r.err.rfind("episode,decision,", 0) == 0);
  CHECK(r.out.rfind("{\"episodes\":1,", 0) == 0);
  CHECK(r.out.find("episode,decision,") == std::string::npos);
  // write_file_atomically never puts its temporary beside a directory to rename it over.
  fs::create_directories(dir.path / "d");
  CHECK_THROWS_WITH(learn::write_file_atomically(dir.path / "d", "x"),
                    "cannot write '" + (dir.path / "d").string() + "': Is a directory");
  CHECK(!fs::exists(dir.path / "d.tmp"));
  CHECK(fs::is_empty(dir.path / "d"));
}

TEST_CASE("JsonLine: 17 digits, -0 as 0, non-finite numbers as null, quotes, backslashes and control characters escaped") {
  learn::JsonLine j;
  j.add("a", 0.1)
      .add("z", -0.0)
      .add("n", std::nan(""))
      .add("i", -std::numeric_limits<double>::infinity())
      .add("q", std::string_view("say \"hi\"\t\\ \x01\x1f\n"))
      .add("t", true)
      .add("f", false)
      .add("u", std::uint64_t{18446744073709551615u})
      .add("v", std::vector<double>{-0.0, 1.5});
  const std::string line = j.str();
  CHECK(line == "{\"a\":0.10000000000000001,\"z\":0,\"n\":null,\"i\":null,"
                "\"q\":\"say \\\"hi\\\"\\t\\\\ \\u0001\\u001f\\n\",\"t\":true,\"f\":false,"
                "\"u\":18446744073709551615,\"v\":[0,1.5]}");
  const auto back = nlohmann::json::parse(line);
  CHECK(back["a"].get<double>() == 0.1);
  CHECK(back["q"] == "say \"hi\"\t\\ \x01\x1f\n");
  CHECK(back["t"] == true);
  CHECK(back["f"] == false);
  CHECK(learn::JsonLine().str() == "{}");
}

TEST_CASE("printable: cut at max bytes with \"...\" after, control characters, DEL and stray bytes as '?', UTF-8 kept") {
  CHECK(learn::printable(std::string(300, 'a'), 200) == std::string(200, 'a') + "...");
  CHECK(learn::printable("abc", 3) == "abc");
  CHECK(learn::printable("abcd", 3) == "abc...");
  CHECK(learn::printable("a\tb\x7f" "c\n", 200) == "a?b?c?");
  CHECK(learn::printable("\xc3\xa9t\xc3\xa9 \xe2\x82\xac", 200) == "\xc3\xa9t\xc3\xa9 \xe2\x82\xac");  // été €
  CHECK(learn::printable("\xff\xc3x", 200) == "?" "?x");
  CHECK(learn::printable("\xc2\x85", 200) == "??");  // a C1 control
}
