// No heap use where the firmware rules forbid it: a counting global allocator around a sim step,
// an episode decision and an encoding. (In sanitizer builds only operator new is counted: the
// sanitizers own malloc.)
#include <catch2/catch.hpp>
#include <atomic>
#include <cstdlib>
#include <new>
#include <vector>

#include "lander/fw/controller.hpp"
#include "lander/fw/tile_coder.hpp"
#include "lander/learn/actor_critic.hpp"
#include "lander/learn/blob_writer.hpp"
#include <cmath>
#include "lander/sim/episode.hpp"

// This file replaces the global allocator: new/delete pair with malloc/free by design.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif

namespace {
std::atomic<long> g_allocations{0};
std::atomic<bool> g_counting{false};
void note() {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
}
struct Counting {
  Counting() {
    g_allocations = 0;
    g_counting = true;
  }
  ~Counting() { g_counting = false; }
  long count() const { return g_allocations.load(); }
};
}  // namespace

void* operator new(std::size_t n) {
  note();
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void* operator new(std::size_t n, std::align_val_t a) {
  note();
  if (void* p = std::aligned_alloc(static_cast<std::size_t>(a), (n + static_cast<std::size_t>(a) - 1) & ~(static_cast<std::size_t>(a) - 1))) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n, std::align_val_t a) { return operator new(n, a); }
// The nothrow forms too (Catch2 uses them): every form must pair with the delete below.
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  note();
  return std::malloc(n ? n : 1);
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept { return operator new(n, std::nothrow); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

#ifndef LANDER_NO_MALLOC_HOOK
extern "C" void* __libc_malloc(std::size_t);
extern "C" void* malloc(std::size_t n) {
  note();
  return __libc_malloc(n);
}
#endif

TEST_CASE("the counting allocator sees allocations") {
  Counting c;
  std::vector<int>* v = new std::vector<int>(100);
  delete v;
  CHECK(c.count() >= 2);
}

TEST_CASE("a sim step and an episode decision touch no heap") {
  lander::sim::Episode ep;
  ep.reset(3);
  ep.step({2.0, 0.0});  // warm up statics (collider table)
  Counting c;
  for (int i = 0; i < 50 && !ep.done(); ++i) ep.step({1.5, 0.01});
  lander::sim::Lander l;
  l.initialise({0, 0, 0.5, -1.0, 0.2, 0.1});
  for (int i = 0; i < 100; ++i) l.step(0.0, 0.0);
  CHECK(c.count() == 0);
}

TEST_CASE("learning episodes touch no heap after start-up, with either trace scheme") {
  using Agent = lander::learn::Agent<lander::learn::PlainAccess>;
  const lander::learn::TileCoder coder(lander::fw::kPaperConfig);
  const lander::learn::AgentOptions options;
  lander::learn::ParameterTable table(coder.layout().table_size, coder.weights().sum, options);
  for (const Agent::Scheme scheme : {Agent::Scheme::deferred, Agent::Scheme::queue}) {
    Agent agent(coder, table.data(), options, 5);
    agent.set_scheme(scheme);
    lander::sim::Episode env;
    agent.run_episode(env);  // warm up statics
    Counting c;
    for (int i = 0; i < 300; ++i) agent.run_episode(env);
    CHECK(c.count() == 0);
    CHECK(agent.decisions() > 1000);
  }
}

TEST_CASE("encoding an observation touches no heap") {
  static constexpr lander::fw::Layout layout = lander::fw::kPaperLayout;
  static std::uint32_t indices[layout.active];
  Counting c;
  const lander::fw::FamilyWeights w = lander::fw::family_weights(layout);
  for (int i = 0; i < 100; ++i) {
    lander::fw::encode(layout, {1.0 * i, 5.0, 0.1, -0.2, 0.01 * i, 0.0}, indices);
  }
  CHECK(c.count() == 0);
  CHECK(w.sum > 24.0);
}

TEST_CASE("the controller touches no heap from the first step on") {
  // Blob and controller are built before counting (loading may not allocate either: it only reads).
  lander::learn::TileCoder coder(lander::fw::kPaperConfig);
  lander::learn::ParameterTable table(coder.layout().table_size, coder.weights().sum, {});
  const std::vector<std::uint8_t> blob = lander::learn::make_blob(lander::fw::kPaperConfig, table, true, {});
  static lander::fw::Controller<lander::fw::PaperConfig>::Workspace ws;
  lander::fw::Controller<lander::fw::PaperConfig> ctrl(ws);
  // No assertion inside the counted region: some Catch reporters (junit) allocate for every one.
  Counting c;
  const lander::fw::BlobError loaded = ctrl.load(blob.data(), blob.size());
  lander::fw::Schedule<lander::fw::Controller<lander::fw::PaperConfig>> schedule(ctrl);
  double sum = 0;
  for (int tick = 0; tick < 2000; ++tick) {
    const lander::fw::Command cmd = schedule.tick({0.1 * tick - 50, 10, 0.5, -1, 0.01 * tick, 0.2});
    sum += cmd.thrust;
  }
  const long allocations = c.count();
  REQUIRE(loaded == lander::fw::BlobError::ok);
  CHECK(allocations == 0);
  CHECK(std::isfinite(sum));
}
