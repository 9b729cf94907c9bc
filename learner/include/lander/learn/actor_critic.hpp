// The learner of SPEC 4: a TD(lambda) critic and two AC-S actors (thrust, RCS) with truncated-normal
// policies, sharing one tile coder and one bounded trace queue. The five per-feature parameters live
// together (one row per hashed feature). Access policies choose plain memory (one worker) or relaxed
// atomics (Hogwild workers sharing the table without locks and without data-race UB).
#pragma once
#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <vector>

#include "lander/fw/ring_buffer.hpp"
#include "lander/fw/rng.hpp"
#include "lander/fw/samplers.hpp"
#include "lander/learn/coder.hpp"
#include "lander/learn/libm_math.hpp"
#include "lander/sim/episode.hpp"

namespace lander::learn {

enum Param : int { kCritic = 0, kThrustMu = 1, kThrustS = 2, kRcsMu = 3, kRcsS = 4, kParamCount = 5 };

// One actor's action range, sigma range and initial values (SPEC 4).
struct ActorBounds {
  double a_min, a_max, sigma_min, sigma_max, mu0, sigma0;
  // s0 with sigma(s0) = sigma0.
  double s0() const;
  // sigma = sigma_min + (sigma_max - sigma_min) logistic(s).
  double sigma(double s) const;
};
ActorBounds thrust_bounds();
ActorBounds rcs_bounds();

struct AgentOptions {
  double alpha_v = 0.1;
  double alpha_u = 0.1;
  bool truncated = true;  // false: plain normal, the environment clips
  double critic_v0 = 1.0;
};

// Doubles: measured on the late-training workload, f32 rows (32 bytes, one cache line) were only
// 5 % faster, which does not pay for the rounding of every update (docs/training.md).
using Weight = double;
struct ParamRow {
  Weight p[kParamCount];
};

// The hashed parameter table: every entry set so that each linear output starts at its v0.
class ParameterTable {
 public:
  ParameterTable(std::uint32_t size, double weight_sum, const AgentOptions& options);
  ParamRow* data() { return rows_.get(); }
  const ParamRow* data() const { return rows_.get(); }
  std::uint32_t size() const { return size_; }
  static std::array<double, kParamCount> initial_row(double weight_sum, const AgentOptions& options);

 private:
  struct Free {
    void operator()(ParamRow* p) const;
  };
  std::unique_ptr<ParamRow, Free> rows_;
  std::uint32_t size_;
};

// Plain loads and stores: one worker owns the table.
struct PlainAccess {
  static double load(const Weight& x) { return x; }
  static void add(Weight& x, double d) { x = static_cast<Weight>(x + d); }
};
// Relaxed atomic loads and stores (not a read-modify-write: Hogwild tolerates a lost update, as the
// paper's shared-memory training did); well-defined under concurrent access.
struct SharedAccess {
  static double load(const Weight& x) {
    return std::atomic_ref<Weight>(const_cast<Weight&>(x)).load(std::memory_order_relaxed);
  }
  static void add(Weight& x, double d) {
    std::atomic_ref<Weight> r(x);
    r.store(static_cast<Weight>(r.load(std::memory_order_relaxed) + d), std::memory_order_relaxed);
  }
};

// mu (clamped to [a_min - 3 sigma, a_max + 3 sigma]) and sigma of one actor at one state.
struct ActorState {
  double mu;
  double sigma;
};
ActorState actor_state(const ActorBounds& b, double mu_linear, double s_linear);

// What the actor update needs of one action: the variance-scaled step and the two compatible
// features' scales (SPEC 4). The mu clamp is not differentiated.
struct ActorGradient {
  double variance;
  double dlog_dmu;
  double dlog_ds;
};
ActorGradient actor_gradient(const ActorBounds& b, const ActorState& st, double action, bool truncated);

// The eligibility trace as a bounded queue of feature vectors, newest first, shared by the five
// functions (all push the same state's features at the same time); per entry the four actor scales
// (the critic's is 1). Storage is allocated once; pushing and applying touch no heap.
class TraceQueue {
 public:
  TraceQueue(const fw::Layout& layout, const fw::FamilyWeights& weights);
  void clear() { ring_.clear(); }
  std::uint32_t size() const { return ring_.size(); }
  std::uint32_t capacity() const { return ring_.capacity(); }
  void push(const std::uint32_t* indices, const std::array<double, 4>& actor_scales);
  // Adds g_o (gamma lambda)^k scale_k f_j to parameter o of row h_j, for every entry k and feature j;
  // g = (critic, thrust, thrust, rcs, rcs) steps.
  template <class Access>
  void apply(ParamRow* table, double g_critic, double g_thrust, double g_rcs) const;
  // The plain order (entry by entry, feature by feature): the oracle apply() matches to round-off.
  template <class Access>
  void apply_reference(ParamRow* table, double g_critic, double g_thrust, double g_rcs) const;

 private:
  void coefficients(double g_critic, double g_thrust, double g_rcs, double (*c)[kParamCount]) const;
  const fw::Layout* layout_;
  const fw::FamilyWeights* weights_;
  std::uint32_t active_;
  fw::RingIndex ring_;
  std::vector<std::uint32_t> indices_;            // capacity x active
  std::vector<std::array<double, 4>> scales_;     // capacity
  std::vector<double> decay_power_;               // (gamma lambda)^k
};

// One finished episode, as logged in episodes.csv.
struct EpisodeRecord {
  double ret = 0.0;
  sim::Outcome outcome = sim::Outcome::flying;
  std::int32_t decisions = 0;  // agent steps, the timeout update included
  double final_x = 0.0;
  double peak_impact = 0.0;
  double fuel = 0.0;
};

template <class Access>
class Agent {
 public:
  Agent(const TileCoder& coder, ParamRow* table, const AgentOptions& options, std::uint64_t seed);
  // Runs one episode in env (agent frame), learning on every decision.
  EpisodeRecord run_episode(sim::Episode& env);
  fw::Rng& rng() { return rng_; }
  std::uint64_t decisions() const { return decisions_; }

  // All five linear outputs at one encoded state.
  std::array<double, kParamCount> values(const std::uint32_t* indices) const;

 private:
  struct Draw {
    std::array<double, kParamCount> values;  // the five outputs at the state, when drawn
    ActorState thrust, rcs;
    double a_thrust, a_rcs;
  };
  Draw draw(const std::uint32_t* indices);
  void prefetch(const std::uint32_t* indices) const;

  const TileCoder& coder_;
  ParamRow* table_;
  AgentOptions options_;
  ActorBounds thrust_, rcs_;
  fw::Rng rng_;
  TraceQueue queue_;
  std::vector<std::uint32_t> current_, next_;
  std::uint64_t decisions_ = 0;
};

extern template class Agent<PlainAccess>;
extern template class Agent<SharedAccess>;

// The learned policy's greedy action at a world observation: mirror, encode, clamp(mu) to the
// action bounds, un-mirror RCS. The frozen controller must reproduce this bit for bit.
sim::Action greedy_action(const TileCoder& coder, const ParamRow* table, const sim::Observation& world);

}  // namespace lander::learn
