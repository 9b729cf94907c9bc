// `lander bench KIND`: fixed, seeded workloads timed on this machine; one JSON line each. Medians
// of several repeats (these machines are shared and noisy).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

#include "cli.hpp"
#include "lander/learn/json_line.hpp"
#include "lander/learn/trainer.hpp"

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

// Decisions per second of the learner on a fixed, seeded workload (paper settings by default).
void bench_learner(int repeat, std::uint64_t episodes, int workers, std::uint64_t seed) {
  std::vector<double> dps, secs;
  std::uint64_t decisions = 0;
  for (int r = 0; r < repeat; ++r) {
    learn::TrainOptions o;
    o.episodes = episodes;
    o.workers = workers;
    o.seed = seed;
    learn::Trainer t(o);  // the table's allocation and initialisation are not timed
    const auto t0 = Clock::now();
    t.run_until(episodes);
    const double s = seconds_since(t0);
    decisions = t.decisions();
    secs.push_back(s);
    dps.push_back(static_cast<double>(decisions) / s);
  }
  learn::JsonLine j;
  j.add("bench", "learner").add("episodes", episodes).add("workers", workers).add("seed", seed)
      .add("repeat", repeat).add("decisions", decisions).add("median_seconds", median(secs))
      .add("decisions_per_second", median(dps))
      .add("min_decisions_per_second", *std::min_element(dps.begin(), dps.end()))
      .add("max_decisions_per_second", *std::max_element(dps.begin(), dps.end()));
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
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("bench", "Time a fixed workload: sim, learner");
  cmd->add_option("kind", a->kind, "sim or learner")->required()->check(CLI::IsMember({"sim", "learner"}));
  cmd->add_option("--repeat", a->repeat, "Repeats (the median is reported)")->check(CLI::Range(1, 1000))->capture_default_str();
  cmd->add_option("--episodes", a->episodes, "learner: episodes of the workload")->check(CLI::Range(1, 1000000))->capture_default_str();
  cmd->add_option("--workers", a->workers, "learner: workers")->check(CLI::Range(1, 64))->capture_default_str();
  cmd->add_option("--seed", a->seed, "learner: seed")->capture_default_str();
  cmd->callback([a] {
    if (a->kind == "sim") bench_sim(a->repeat);
    if (a->kind == "learner") bench_learner(a->repeat, a->episodes, a->workers, a->seed);
  });
}

}  // namespace lander::cli
