// Google Benchmark micro-benchmarks of the hot paths: encoding, the sim step, the learner's linear
// outputs and trace update, the controller step. Run: build/release/tests/bench/lander_benchmarks
// (--benchmark_repetitions=5 --benchmark_report_aggregates_only=true for medians).
#include <benchmark/benchmark.h>

#include <vector>

#include "lander/fw/controller.hpp"
#include "lander/learn/blob_writer.hpp"
#include "lander/learn/trainer.hpp"

using namespace lander;

namespace {

std::vector<fw::Observation> states(int n) {
  fw::Rng rng(42);
  std::vector<fw::Observation> out;
  for (int i = 0; i < n; ++i) {
    out.push_back({rng.uniform(-35, 35), rng.uniform(-1, 22), rng.uniform(-9, 9), rng.uniform(-9, 9), rng.uniform(-4, 4),
                   rng.uniform(-2, 2)});
  }
  return out;
}

void BM_Encode(benchmark::State& st) {
  const auto obs = states(1024);
  std::vector<std::uint32_t> idx(fw::kPaperLayout.active);
  std::size_t i = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(fw::encode(fw::kPaperLayout, obs[i++ & 1023], idx.data()));
    benchmark::ClobberMemory();
  }
  st.SetItemsProcessed(st.iterations());
}
BENCHMARK(BM_Encode);

void BM_VariableTiles(benchmark::State& st) {  // the floor/divide/modulo part alone
  const auto obs = states(1024);
  fw::VariableTiles t;
  std::size_t i = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(fw::variable_tiles(fw::kPaperLayout, obs[i++ & 1023], t));
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_VariableTiles);

void BM_SimStepAirborne(benchmark::State& st) {
  sim::Lander l;
  l.initialise({0, 1e7, 0, 0, 0.1, 0});
  for (auto _ : st) l.step(sim::constants::kGravity / 0.995, 0.0);
  benchmark::DoNotOptimize(l.position());
}
BENCHMARK(BM_SimStepAirborne);

void BM_SimStepContact(benchmark::State& st) {
  sim::Lander l;
  l.initialise({0, 0, 0, 0, 0, 0});
  for (auto _ : st) l.step(0.0, 0.0);
  benchmark::DoNotOptimize(l.position());
}
BENCHMARK(BM_SimStepContact);

// The five linear outputs at one state, for one worker (plain loads) and for Hogwild workers
// (relaxed atomics): the two access paths' instruction cost, the rows in cache.
template <class Access>
void BM_LearnerValues(benchmark::State& st) {
  const learn::TileCoder coder(fw::kPaperConfig);
  learn::ParameterTable table(coder.layout().table_size, coder.weights().sum, {});
  learn::Agent<Access> agent(coder, table.data(), {}, 1);
  const auto obs = states(64);
  std::vector<std::vector<std::uint32_t>> idx(64, std::vector<std::uint32_t>(coder.active()));
  for (int i = 0; i < 64; ++i) coder.encode(obs[static_cast<std::size_t>(i)], idx[static_cast<std::size_t>(i)].data());
  std::size_t i = 0;
  for (auto _ : st) benchmark::DoNotOptimize(agent.values(idx[i++ & 63].data()));
}
BENCHMARK_TEMPLATE(BM_LearnerValues, learn::PlainAccess);
BENCHMARK_TEMPLATE(BM_LearnerValues, learn::SharedAccess);

// One full-queue update (L = 11 entries of 2,300), plain and relaxed-atomic row writes.
template <class Access>
void BM_TraceApply(benchmark::State& st) {
  const learn::TileCoder coder(fw::kPaperConfig);
  learn::ParameterTable table(coder.layout().table_size, coder.weights().sum, {});
  learn::TraceQueue queue(coder.layout(), coder.weights());
  std::vector<std::uint32_t> idx(coder.active());
  // A slowly moving state, as in flight: consecutive entries share most tiles.
  for (int k = 0; k < 11; ++k) {
    coder.encode({10.0 + 0.3 * k, 12.0 - 0.4 * k, 1.0, -1.0 - 0.1 * k, 0.1 + 0.02 * k, 0.01}, idx.data());
    queue.push(idx.data(), {0.1, 0.2, 0.3, 0.4});
  }
  for (auto _ : st) queue.apply<Access>(table.data(), 1e-3, 1e-4, 1e-5);
  st.SetItemsProcessed(st.iterations() * 11 * coder.active());
}
BENCHMARK_TEMPLATE(BM_TraceApply, learn::PlainAccess);
BENCHMARK_TEMPLATE(BM_TraceApply, learn::SharedAccess);

void BM_ControllerStep(benchmark::State& st) {
  const learn::TileCoder coder(fw::kPaperConfig);
  learn::ParameterTable table(coder.layout().table_size, coder.weights().sum, {});
  static const std::vector<std::uint8_t> blob = learn::make_blob(fw::kPaperConfig, table, true, {});
  static fw::Controller<fw::PaperConfig>::Workspace ws;
  fw::Controller<fw::PaperConfig> ctrl(ws);
  if (ctrl.load(blob.data(), blob.size()) != fw::BlobError::ok) st.SkipWithError("blob");
  const auto obs = states(1024);
  std::size_t i = 0;
  for (auto _ : st) benchmark::DoNotOptimize(ctrl.step(obs[i++ & 1023]));
}
BENCHMARK(BM_ControllerStep);

}  // namespace

BENCHMARK_MAIN();
