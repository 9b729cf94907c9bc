// `lander bench KIND`: fixed, seeded workloads timed on this machine; one JSON line each. Medians
// of several repeats (these machines are shared and noisy).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <cstdio>
#include <cstring>
#include <memory>
#include <numeric>
#include <thread>
#include <vector>

#include "cli.hpp"
#include "lander/fw/controller.hpp"
#include "lander/learn/blob_writer.hpp"
#include "lander/learn/json_line.hpp"
#include "lander/learn/trainer.hpp"

#if defined(__x86_64__)
#include <immintrin.h>
#endif
#if defined(__linux__)
#include <sched.h>
#endif

namespace lander::cli {

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Sim steps per second with the body in the air (hovering) and resting on the ground (every step
// runs both impulse passes).
void bench_sim(int repeat) {
  const int steps = 2'000'000;
  std::vector<double> air, ground;
  for (int r = 0; r < repeat; ++r) {
    sim::Lander l;
    l.initialise(sim::Pose{0.0, 1e6, 0, 0, 0.1, 0});
    auto t0 = Clock::now();
    for (int i = 0; i < steps; ++i) l.step(sim::constants::kGravity / std::cos(0.1), 0.0);
    air.push_back(steps / seconds_since(t0));
    sim::Lander g;
    g.initialise(sim::Pose{0.0, 0.0, 0, 0, 0, 0});
    t0 = Clock::now();
    for (int i = 0; i < steps; ++i) g.step(0.0, 0.0);
    ground.push_back(steps / seconds_since(t0));
    if (!g.feet_in_contact() || l.feet_in_contact()) throw std::runtime_error("bench sim: the workload left its regime");
  }
  learn::JsonLine j;
  j.add("bench", "sim").add("steps", steps).add("repeat", repeat)
      .add("airborne_steps_per_second", median(air)).add("contact_steps_per_second", median(ground));
  std::printf("%s\n", j.str().c_str());
}

// One timed round of the learner on a fixed, seeded workload (paper settings): `episodes` episodes
// from a fresh table, or from `learned`'s table when given. independent: instead of `workers`
// Hogwild workers on one table, as many one-worker trainers on tables of their own (seeds seed,
// seed + 1, ...), the episodes split between them, each in its own thread: what the machine gives
// this code when nothing is shared, the ceiling of the Hogwild ratio. Its decisions per second are
// the sum of the trainers' own rates.
struct LearnerRound {
  double decisions_per_second;
  double seconds;  // until the last trainer is done
  std::uint64_t decisions;
  std::uint64_t rereads_skipped;  // Hogwild workers' (Trainer::rereads_skipped)
};
LearnerRound time_learner_round(std::uint64_t episodes, int workers, std::uint64_t seed, bool independent,
                                const learn::Trainer* learned) {
  const int trainers = independent ? workers : 1;
  std::vector<std::unique_ptr<learn::Trainer>> ts;
  std::vector<std::uint64_t> share;
  for (int k = 0; k < trainers; ++k) {
    learn::TrainOptions o;
    o.math = sim::math_library_in_use();  // --math
    // Equal shares, the first `episodes % trainers` one larger: they add up to `episodes`.
    share.push_back(episodes / static_cast<std::uint64_t>(trainers) +
                    (static_cast<std::uint64_t>(k) < episodes % static_cast<std::uint64_t>(trainers) ? 1 : 0));
    o.episodes = std::max<std::uint64_t>(share.back(), 1);
    o.workers = independent ? 1 : workers;
    o.seed = seed + static_cast<std::uint64_t>(k);
    ts.push_back(std::make_unique<learn::Trainer>(o));  // allocation and initialisation are not timed
    if (learned != nullptr) {  // rows whole: between episodes their run counts are empty
      std::memcpy(ts.back()->table().data(), learned->table().data(), sizeof(learn::ParamRow) * ts.back()->table().size());
    }
  }
  // Each trainer's own rate, summed: Hogwild workers take episodes as they come free, so a
  // trainer on a core the host slows does not hold the others up either.
  std::vector<double> rate(ts.size());
  const auto t0 = Clock::now();
  const auto train = [&](std::size_t k) {
    const auto start = Clock::now();
    ts[k]->run_until(share[k]);
    const double s = seconds_since(start);
    rate[k] = ts[k]->decisions() == 0 ? 0.0 : static_cast<double>(ts[k]->decisions()) / s;  // no share: no rate
  };
  if (ts.size() == 1) {
    train(0);
  } else {
    std::vector<std::thread> threads;
    for (std::size_t k = 0; k < ts.size(); ++k) threads.emplace_back(train, k);
    for (auto& t : threads) t.join();
  }
  LearnerRound round{std::accumulate(rate.begin(), rate.end(), 0.0), seconds_since(t0), 0, 0};
  for (const auto& t : ts) {
    round.decisions += t->decisions();
    round.rereads_skipped += t->rereads_skipped();
  }
  return round;
}

// The CPUs this process may run on.
int usable_cpus() {
  int cpus = static_cast<int>(std::thread::hardware_concurrency());
#if defined(__linux__)
  cpu_set_t allowed;
  if (sched_getaffinity(0, sizeof allowed, &allowed) == 0) cpus = CPU_COUNT(&allowed);
#endif
  return cpus;
}

// Nanoseconds per round trip of one cache line between two threads, each writing it in turn: what
// a row costs when two Hogwild workers both write it (docs/training.md, "Speed"). Unpinned, like
// the workers. A thread that has spun for a while yields, so that a busy machine makes the figure
// slow, not the command hang.
double line_round_trip_ns(std::uint64_t round_trips) {
  struct alignas(64) Line {
    std::atomic<std::uint64_t> turn{0};
  };
  auto wait_for = [](const Line& line, std::uint64_t value) {
    for (std::uint32_t spins = 1; line.turn.load(std::memory_order_acquire) != value; ++spins) {
#if defined(__x86_64__)
      _mm_pause();
#endif
      if (spins % 4096 == 0) std::this_thread::yield();  // far beyond a round trip
    }
  };
  constexpr std::uint64_t kWarmUp = 1000;  // the other thread has started and both lines are hot
  Line line;
  const std::uint64_t total = kWarmUp + round_trips;
  std::thread other([&line, &wait_for, total] {
    for (std::uint64_t i = 0; i < total; ++i) {
      wait_for(line, 2 * i + 1);
      line.turn.store(2 * i + 2, std::memory_order_release);
    }
  });
  Clock::time_point t0;
  for (std::uint64_t i = 0; i < total; ++i) {
    if (i == kWarmUp) t0 = Clock::now();
    line.turn.store(2 * i + 1, std::memory_order_release);
    wait_for(line, 2 * i + 2);
  }
  const double ns = seconds_since(t0) * 1e9 / static_cast<double>(round_trips);
  other.join();
  return ns;
}

// Decisions per second of the learner: the median of `repeat` rounds (see time_learner_round).
// pretrain > 0: from the table one worker has learned in `pretrain` episodes (untimed): late
// training, where a 20,000-episode run spends most of its decisions, differs from the first
// episodes (short crashes, fast-moving states).
// simd: "auto" (what the CPU has), "baseline" or "avx2" (the learner's hot loops; the same results).
// scaling: each round is preceded by a round of one worker on the same workload, and the line adds
// each round's ratio and their median. The machine's speed drifts by a third from one minute to the
// next here, so a ratio is only meaningful between runs this close together. With two CPUs or more,
// a cache line's round trip between two threads is measured before each pair of rounds: the ratio
// follows it (docs/training.md, "Speed"). K Hogwild workers: the line adds the share of their
// decisions that skipped the re-read of s (median over the rounds).
constexpr std::uint64_t kScalingRoundTrips = 100000;  // 6-80 ms here

void bench_learner(int repeat, std::uint64_t episodes, int workers, std::uint64_t seed, std::uint64_t pretrain,
                   const std::string& simd, bool independent, bool scaling) {
  if (simd != "auto") {
    const learn::Simd wanted = simd == "avx2" ? learn::Simd::avx2 : learn::Simd::baseline;
    learn::set_simd(wanted);
    if (learn::simd() != wanted) throw UsageError("--simd avx2: this CPU has no AVX2");
  }
  std::unique_ptr<learn::Trainer> learned;
  if (pretrain > 0) {
    learn::TrainOptions o;
    o.math = sim::math_library_in_use();  // --math
    o.episodes = pretrain;
    o.seed = seed;
    learned = std::make_unique<learn::Trainer>(o);
    learned->run_until(pretrain);
  }
  std::vector<double> dps, secs, one_worker, ratios, round_trips, skipped_share;
  const bool measure_round_trips = scaling && usable_cpus() >= 2;
  std::uint64_t decisions = 0;
  for (int r = 0; r < repeat; ++r) {
    if (measure_round_trips) round_trips.push_back(line_round_trip_ns(kScalingRoundTrips));
    if (scaling) one_worker.push_back(time_learner_round(episodes, 1, seed, false, learned.get()).decisions_per_second);
    const LearnerRound round = time_learner_round(episodes, workers, seed, independent, learned.get());
    dps.push_back(round.decisions_per_second);  // one trainer: its decisions / its time
    secs.push_back(round.seconds);
    decisions = round.decisions;
    if (round.decisions > 0) skipped_share.push_back(static_cast<double>(round.rereads_skipped) / static_cast<double>(round.decisions));
    if (scaling) ratios.push_back(round.decisions_per_second / one_worker.back());
  }
  learn::JsonLine j;
  j.add("bench", "learner").add("episodes", episodes).add("pretrain", pretrain).add("workers", workers)
      .add("independent", independent).add("scaling", scaling)
      .add("simd", learn::simd() == learn::Simd::avx2 ? "avx2" : "baseline")
      .add("seed", seed).add("repeat", repeat).add("decisions", decisions).add("median_seconds", median(secs))
      .add("decisions_per_second", median(dps))
      .add("min_decisions_per_second", *std::min_element(dps.begin(), dps.end()))
      .add("max_decisions_per_second", *std::max_element(dps.begin(), dps.end()));
  if (workers > 1 && !independent && !skipped_share.empty()) j.add("reread_skipped_share", median(skipped_share));
  if (scaling) {
    j.add("one_worker_decisions_per_second", median(one_worker)).add("ratios", ratios).add("median_ratio", median(ratios));
    if (measure_round_trips) j.add("round_trips_ns", round_trips).add("median_round_trip_ns", median(round_trips));
  }
  std::printf("%s\n", j.str().c_str());
}

// Latency of one controller step (paper configuration) over `steps` varied observations: warm,
// and with every cache line the previous step touched (its table entries, the index workspace)
// flushed first, so each step starts cold. Nanoseconds from steady_clock around each step; the
// clock's own cost (an empty interval) is reported too. Stochastic: the seeded sampling mode (the
// sigma tables are read and flushed too).
void bench_controller(std::uint64_t steps, const std::string& policy_path, const std::string& dtype, bool stochastic) {
  std::vector<std::uint8_t> blob;
  if (policy_path.empty()) {
    learn::TileCoder coder(fw::kPaperConfig);
    learn::ParameterTable table(coder.layout().table_size, coder.weights().sum, {});
    fw::Rng rng(17);  // varied weights, so that outputs vary and clamp both ways
    for (std::uint32_t i = 0; i < table.size(); ++i)
      for (int o = 0; o < learn::kParamCount; ++o) table.data()[i].p[o] = rng.uniform(-0.3, 0.6);
    blob = learn::make_blob(fw::kPaperConfig, table, true, {dtype == "i16" ? learn::Dtype::i16 : learn::Dtype::f32, stochastic});
  } else {
    blob = read_policy_file(policy_path, "--policy");
  }
  static fw::Controller<fw::PaperConfig>::Workspace ws;
  fw::Controller<fw::PaperConfig> ctrl(ws);
  using Mode = fw::Controller<fw::PaperConfig>::Mode;
  const fw::BlobError e = ctrl.load(blob.data(), blob.size(), stochastic ? Mode::stochastic : Mode::greedy, 1);
  if (e == fw::BlobError::missing_table) throw std::runtime_error("--stochastic: the policy has no sigma tables: export it with --with-sigma");
  if (e != fw::BlobError::ok) {
    const std::string what = policy_path.empty() ? std::string("the benchmark's policy") : "'" + learn::printable_path(policy_path) + "'";
    throw std::runtime_error("--policy: " + what + " is not a valid paper-configuration policy: " + fw::to_string(e));
  }
  const fw::PolicyView& view = ctrl.policy();

  // Observations from the whole envelope, with clipped, mirrored, wrapped and non-finite ones mixed in.
  fw::Rng rng(5);
  std::vector<fw::Observation> obs(1 << 16);
  for (std::size_t i = 0; i < obs.size(); ++i) {
    obs[i] = {rng.uniform(-40, 40), rng.uniform(-2, 25), rng.uniform(-10, 10), rng.uniform(-10, 10), rng.uniform(-20, 20),
              rng.uniform(-2, 2)};
    if (i % 97 == 0) obs[i][i % 6] = i % 2 ? std::numeric_limits<double>::quiet_NaN() : std::numeric_limits<double>::infinity();
  }
  auto flush_previous = [&] {
#if defined(__x86_64__)
    for (std::uint32_t j = 0; j < fw::kPaperLayout.active; ++j) {
      const std::uint32_t h = ws.indices[j];
      for (int t = 0; t < (stochastic ? 4 : 2); ++t) {
        const fw::TableView& tv = view.tables[t];
        _mm_clflush(tv.data + (tv.type == fw::TableType::f32 ? 4u : 2u) * h);
      }
    }
    for (std::size_t b = 0; b < sizeof ws.indices; b += 64) _mm_clflush(reinterpret_cast<const char*>(ws.indices) + b);
    _mm_mfence();
#endif
  };
  auto run = [&](bool flushed) {
    std::vector<double> ns(steps);
    double sink = 0.0;
    for (std::uint64_t i = 0; i < steps; ++i) {
      if (flushed) flush_previous();
      const fw::Observation& o = obs[i & (obs.size() - 1)];
      const auto t0 = Clock::now();
      const fw::Command c = ctrl.step(o);
      const auto t1 = Clock::now();
      sink += c.thrust;
      ns[i] = std::chrono::duration<double, std::nano>(t1 - t0).count();
    }
    if (!std::isfinite(sink)) throw std::runtime_error("bench controller: a non-finite command");
    std::sort(ns.begin(), ns.end());
    auto q = [&](double p) { return ns[static_cast<std::size_t>(p * static_cast<double>(ns.size() - 1))]; };
    learn::JsonLine j;
    j.add("min_ns", ns.front()).add("median_ns", q(0.5)).add("p99_ns", q(0.99)).add("p999_ns", q(0.999)).add("max_ns", ns.back());
    return j.str();
  };
  std::vector<double> empty(100000);
  for (double& v : empty) {
    const auto t0 = Clock::now();
    const auto t1 = Clock::now();
    v = std::chrono::duration<double, std::nano>(t1 - t0).count();
  }
  std::sort(empty.begin(), empty.end());
  const std::string warm = run(false);
  const std::string flushed = run(true);
  learn::JsonLine j;
  j.add("bench", "controller").add("steps", steps).add("dtype", view.tables[0].type == fw::TableType::f32 ? "f32" : "i16")
      .add("mode", stochastic ? "stochastic" : "greedy")
      .add_raw("warm", warm).add_raw("flushed", flushed).add("clock_overhead_median_ns", empty[empty.size() / 2]);
#if !defined(__x86_64__)
  j.add("flushed_is_warm", true);  // no portable cache flush here
#endif
  std::printf("%s\n", j.str().c_str());
}

void bench_cores(int repeat, std::uint64_t round_trips) {
  const int cpus = usable_cpus();
  if (cpus < 2) {
    throw std::runtime_error("bench cores: needs two CPUs, this process may run on " + std::to_string(cpus));
  }
  std::vector<double> ns;
  for (int r = 0; r < repeat; ++r) ns.push_back(line_round_trip_ns(round_trips));
  learn::JsonLine j;
  j.add("bench", "cores").add("cpus", cpus).add("round_trips", round_trips).add("repeat", repeat)
      .add("median_round_trip_ns", median(ns)).add("min_round_trip_ns", *std::min_element(ns.begin(), ns.end()))
      .add("max_round_trip_ns", *std::max_element(ns.begin(), ns.end()));
  std::printf("%s\n", j.str().c_str());
}

}  // namespace

void register_bench(CLI::App& app) {
  struct Args {
    std::string kind;
    int repeat = 3;
    std::uint64_t episodes = 3000;
    int workers = 1;
    std::uint64_t seed = 1;
    std::uint64_t pretrain = 0;
    std::uint64_t steps = 1000000;
    std::string policy, dtype = "f32", simd = "auto";
    bool independent = false, scaling = false, stochastic = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("bench", "Time a fixed workload: sim, learner, controller, cores");
  cmd->add_option("kind", a->kind, "sim, learner, controller or cores (a cache line's round trip between two threads)")
      ->required()->check(CLI::IsMember({"sim", "learner", "controller", "cores"}));
  add_integer_option(*cmd, "--steps", a->steps, "controller: steps per mode; cores: round trips", 100, 100000000)->capture_default_str();
  cmd->add_option("--policy", a->policy, "controller: a paper-configuration blob (default: random weights)")->check(given_value());
  cmd->add_option("--dtype", a->dtype, "controller: f32 or i16 for the default policy")->check(CLI::IsMember({"f32", "i16"}))->capture_default_str();
  cmd->add_flag("--stochastic", a->stochastic, "controller: the seeded sampling mode (the policy needs sigma tables)");
  add_integer_option(*cmd, "--repeat", a->repeat, "sim, learner, cores: repeats (the median is reported)", 1, 1000)->capture_default_str();
  add_integer_option(*cmd, "--episodes", a->episodes, "learner: episodes of the workload", 1, 1000000)->capture_default_str();
  add_integer_option(*cmd, "--workers", a->workers, "learner: workers", 1, 64)->capture_default_str();
  add_integer_option(*cmd, "--seed", a->seed, "learner: seed")->capture_default_str();
  add_integer_option(*cmd, "--pretrain", a->pretrain, "learner: start from the table one worker learns in this many episodes (untimed)",
                     0, 1000000)->capture_default_str();
  cmd->add_option("--simd", a->simd, "learner: the hot loops' instructions, auto (what the CPU has), baseline or avx2")
      ->check(CLI::IsMember({"auto", "baseline", "avx2"}))->capture_default_str();
  add_math_option(*cmd);
  cmd->add_flag("--independent", a->independent,
                "learner: the workers as one-worker trainers on tables of their own, the episodes split (the machine's scaling)");
  cmd->add_flag("--scaling", a->scaling,
                "learner: before each round of --workers K (2 or more), a round of one worker: adds each round's ratio and their median");
  cmd->callback([a, cmd] {
    // An option of another kind would be ignored without a word (`bench sim --steps 1000` timed its
    // fixed 2,000,000 steps): refuse it.
    struct Scope {
      const char* option;
      std::vector<std::string> kinds;
    };
    const Scope scopes[] = {{"--steps", {"controller", "cores"}},  {"--policy", {"controller"}},
                            {"--dtype", {"controller"}},           {"--stochastic", {"controller"}},
                            {"--repeat", {"sim", "learner", "cores"}}, {"--episodes", {"learner"}},
                            {"--workers", {"learner"}},       {"--seed", {"learner"}},        {"--pretrain", {"learner"}},
                            {"--simd", {"learner"}},          {"--independent", {"learner"}},
                            {"--scaling", {"learner"}}};
    for (const Scope& s : scopes) {
      if (cmd->count(s.option) == 0 || std::find(s.kinds.begin(), s.kinds.end(), a->kind) != s.kinds.end()) continue;
      std::string kinds;
      for (std::size_t i = 0; i < s.kinds.size(); ++i)
        kinds += (i == 0 ? "" : i + 1 == s.kinds.size() ? " and " : ", ") + ("`bench " + s.kinds[i] + "`");
      throw UsageError(std::string(s.option) + " applies to " + kinds + ", not to `bench " + a->kind + "`");
    }
    // A given policy has its own weight type: --dtype would be ignored.
    if (cmd->count("--dtype") && !a->policy.empty()) throw UsageError("--dtype: chooses the default policy's type; --policy has its own");
    if (a->kind == "sim") bench_sim(a->repeat);
    if (a->scaling && a->workers < 2) throw UsageError("--scaling: compares --workers K, 2 or more, with one worker");
    if (a->kind == "learner") {
      bench_learner(a->repeat, a->episodes, a->workers, a->seed, a->pretrain, a->simd, a->independent, a->scaling);
    }
    if (a->kind == "controller") bench_controller(a->steps, a->policy, a->dtype, a->stochastic);
    if (a->kind == "cores") bench_cores(a->repeat, a->steps);
  });
}

}  // namespace lander::cli
