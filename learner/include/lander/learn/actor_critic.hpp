// The learner of SPEC 4: a TD(lambda) critic and two AC-S actors (thrust, RCS) with truncated-normal
// policies, sharing one tile coder and one bounded trace queue. The five per-feature parameters live
// together (one row per hashed feature). Access policies choose plain memory (one worker) or
// untorn accesses (Hogwild workers sharing the table without locks and without data-race UB).
#pragma once
#include <array>
#include <atomic>
#if defined(__x86_64__)
#include <immintrin.h>
#endif
#include <cstddef>
#include <cstdint>
#include <memory>
#include <type_traits>
#include <utility>
#include <vector>

#include "lander/fw/ring_buffer.hpp"
#include "lander/fw/rng.hpp"
#include "lander/fw/samplers.hpp"
#include "lander/learn/coder.hpp"
#include "lander/learn/math_policy.hpp"
#include "lander/sim/episode.hpp"

namespace lander::learn {

// The instruction set of the learner's hottest loops (the table reads, the deferred writes,
// DeferredTrace::enter): the baseline x86-64 build, or AVX2 versions of the same loops where the CPU
// has it. Both compute the same bits: the same operations in the same order, in f64 or integers,
// and no FMA (AVX2 does not enable it; the build has -ffp-contract=off). The test "the AVX2 loops
// learn bit for bit what the baseline loops learn" holds them to it. avx2 is the default where the
// CPU supports it; set_simd applies to agents constructed afterwards (baseline on other targets).
enum class Simd { baseline, avx2 };
Simd simd();
void set_simd(Simd simd);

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

// f32 parameters: a 32-byte row (five weights and the run counts below) is one cache line's half,
// where a 48-byte f64 row straddles two lines every other time; the learner is bound by those cold
// lines (about 1,400 a decision). Values, steps and the deferred coefficients are summed in f64; a
// row is rounded once per write, when a queued state leaves (docs/training.md measures both).
using Weight = float;
// How many runs (a position on this row over consecutive states) a deferred-write window holds on
// a row, and at which position: DeferredTrace's bookkeeping, not a parameter. This is the form of
// an array of their own; in a row the two fields are split so that two workers' counts fit.
struct RunOwner {
  static constexpr std::uint16_t kNone = 0xffff, kShared = 0xfffe;  // positions are below both
  std::uint16_t position = kNone;  // kNone, kShared or the one position whose runs are on this row
  std::uint16_t unused = 0;
  std::uint32_t runs = 0;
};
// The first two workers on a table keep their run counts in the row, on the cache lines its values
// are read from and its deferred writes go to (in an array of their own they cost a miss per
// changed position); further Hogwild workers keep an array each. A worker's slot is its own: no
// other thread touches it. Checkpoints and blobs hold only p.
inline constexpr int kRowRunSlots = 2;
struct alignas(32) ParamRow {
  Weight p[kParamCount];
  std::uint16_t run_position[kRowRunSlots] = {RunOwner::kNone, RunOwner::kNone};
  std::uint32_t runs[kRowRunSlots] = {0, 0};
};
static_assert(sizeof(ParamRow) == 32, "two rows per cache line");

// Memory for arrays read and written at scattered places: 2 MiB aligned, on transparent huge pages
// where the kernel allows (with 4 KiB pages nearly every access would miss the TLB).
void* allocate_huge(std::size_t bytes);
struct HugeFree {
  void operator()(void* p) const;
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
  std::unique_ptr<ParamRow, HugeFree> rows_;
  std::uint32_t size_;
};

// Plain loads and stores: one worker owns the table. load_row/add_row: a row's five weights.
struct PlainAccess {
  static void add(Weight& x, double d) { x = static_cast<Weight>(x + d); }
  static std::array<double, kParamCount> load_row(const ParamRow& row) {
    return {row.p[0], row.p[1], row.p[2], row.p[3], row.p[4]};
  }
  static void add_row(ParamRow& row, const double* step) {  // gcc vectorises these itself
    add(row.p[0], step[0]);
    add(row.p[1], step[1]);
    add(row.p[2], step[2]);
    add(row.p[3], step[3]);
    add(row.p[4], step[4]);
  }
};
// Hogwild access: every weight is read and written whole, never torn, and no access is a C++ data
// race (not a read-modify-write: Hogwild tolerates a lost update, as the paper's shared-memory
// training did). Two implementations of the same accesses:
// - x86-64: a row's first four weights as one aligned 16-byte SSE load or store and p[4] as a
//   4-byte one, the instructions gcc emits for the plain rows. They are written as asm, which the
//   compiler neither splits, merges nor drops, and which is no C++ access; the hardware reads and
//   writes each aligned 4-byte element of them in one piece (x86-64's single-copy atomicity), as a
//   relaxed atomic would. A C++ atomic cannot say this: std::atomic_ref of 16 bytes takes a lock,
//   and gcc moves 4- and 8-byte atomics through general registers (one Hogwild decision took 1.32x
//   the instructions of a one-worker decision that way; 1.16x this way).
// - elsewhere, and under ThreadSanitizer (so that it checks the same pattern of accesses): relaxed
//   std::atomic_ref loads of each weight and 8-byte atomic stores of the pairs (p[0..1], p[2..3]).
//   Every access is atomic, but 4-byte loads of bytes that 8-byte stores write are mixed-size
//   atomics: GCC, Clang and TSan treat them as atomic; the C++ standard does not define them.
// The run counts beside p[4] are never in a wide access.
#if defined(__x86_64__) && defined(__SSE2__) && !defined(__SANITIZE_THREAD__)
#if defined(__has_feature)
#if !__has_feature(thread_sanitizer)
#define LANDER_HOGWILD_SSE 1
#endif
#else
#define LANDER_HOGWILD_SSE 1
#endif
#endif
struct SharedAccess {
  static void add(Weight& x, double d) {
    std::atomic_ref<Weight> r(x);
    r.store(static_cast<Weight>(r.load(std::memory_order_relaxed) + d), std::memory_order_relaxed);
  }
#if LANDER_HOGWILD_SSE
  static std::array<double, kParamCount> load_row(const ParamRow& row) {
    const __m128 four = load4(row.p);
    const __m128d lo = _mm_cvtps_pd(four);
    const __m128d hi = _mm_cvtps_pd(_mm_movehl_ps(four, four));
    return {lo[0], lo[1], hi[0], hi[1], load1(row.p[4])};
  }
  static void add_row(ParamRow& row, const double* step) {
    const __m128 four = load4(row.p);
    const __m128d lo = _mm_add_pd(_mm_cvtps_pd(four), _mm_loadu_pd(step));
    const __m128d hi = _mm_add_pd(_mm_cvtps_pd(_mm_movehl_ps(four, four)), _mm_loadu_pd(step + 2));
    store4(row.p, _mm_movelh_ps(_mm_cvtpd_ps(lo), _mm_cvtpd_ps(hi)));  // the casts' roundings
    store1(row.p[4], static_cast<Weight>(load1(row.p[4]) + step[4]));
  }

 private:
  using Four = Weight[4];
  static_assert(std::is_same_v<Weight, float>, "the SSE accesses move f32 weights");
  static_assert(alignof(ParamRow) % 16 == 0 && offsetof(ParamRow, p) % 16 == 0, "p[0..3] is 16-byte aligned");
  static __m128 load4(const Weight* at) {
    __m128 v;
    asm volatile("movaps %1, %0" : "=x"(v) : "m"(*reinterpret_cast<const Four*>(at)));
    return v;
  }
  static void store4(Weight* at, __m128 v) {
    asm volatile("movaps %1, %0" : "=m"(*reinterpret_cast<Four*>(at)) : "x"(v));
  }
  static Weight load1(const Weight& x) {
    Weight v;
    asm volatile("movss %1, %0" : "=x"(v) : "m"(x));
    return v;
  }
  static void store1(Weight& x, Weight v) { asm volatile("movss %1, %0" : "=m"(x) : "x"(v)); }
#else
  // Written out, not looped: with atomic loads gcc keeps a loop's array in memory and reads it back
  // with wider loads than it stored, which stalls store forwarding (2.5x slower).
  static std::array<double, kParamCount> load_row(const ParamRow& row) {
    return {load(row.p[0]), load(row.p[1]), load(row.p[2]), load(row.p[3]), load(row.p[4])};
  }
  static void add_row(ParamRow& row, const double* step) {
    add_pair(&row.p[0], step);
    add_pair(&row.p[2], step + 2);
    add(row.p[4], step[4]);
  }

 private:
  static double load(const Weight& x) {
    return std::atomic_ref<Weight>(const_cast<Weight&>(x)).load(std::memory_order_relaxed);
  }
  // Two adjacent weights as one 8-byte vector: converted to f64, stepped and rounded back two at a
  // time (the same roundings as one by one).
  using Pair = Weight __attribute__((vector_size(2 * sizeof(Weight)), may_alias));
  static_assert(alignof(ParamRow) % sizeof(Pair) == 0 && offsetof(ParamRow, p) % sizeof(Pair) == 0,
                "a row's first four weights form two aligned pairs");
  static void add_pair(Weight* at, const double* step) {
    Pair* pair = reinterpret_cast<Pair*>(at);
    Pair w;
    __atomic_load(pair, &w, __ATOMIC_RELAXED);
    w[0] = static_cast<Weight>(w[0] + step[0]);
    w[1] = static_cast<Weight>(w[1] + step[1]);
    __atomic_store(pair, &w, __ATOMIC_RELAXED);
  }
#endif
};

// SharedAccess for the AVX2 loops (see Simd): the same moves, VEX-encoded, four weights converted
// at once (the same roundings).
#if LANDER_HOGWILD_SSE
struct SharedAccessVex {
  [[gnu::target("avx2")]] static std::array<double, kParamCount> load_row(const ParamRow& row) {
    const __m256d four = load4(row.p);
    return {four[0], four[1], four[2], four[3], load1(row.p[4])};
  }
  [[gnu::target("avx2")]] static void add_row(ParamRow& row, const double* step) {
    const __m256d four = _mm256_add_pd(load4(row.p), _mm256_loadu_pd(step));
    store4(row.p, _mm256_cvtpd_ps(four));
    store1(row.p[4], static_cast<Weight>(load1(row.p[4]) + step[4]));
  }

 private:
  using Four = Weight[4];
  // The loads convert as they read (one instruction instead of a move and a conversion): the same
  // 16- and 4-byte reads, so each weight is still read in one piece.
  [[gnu::target("avx2")]] static __m256d load4(const Weight* at) {
    __m256d v;
    asm volatile("vcvtps2pd %1, %0" : "=x"(v) : "m"(*reinterpret_cast<const Four*>(at)));
    return v;
  }
  [[gnu::target("avx2")]] static void store4(Weight* at, __m128 v) {
    asm volatile("vmovaps %1, %0" : "=m"(*reinterpret_cast<Four*>(at)) : "x"(v));
  }
  [[gnu::target("avx2")]] static double load1(const Weight& x) {
    // vcvtss2sd merges into the upper half of its second operand: a zero register, which no
    // earlier instruction writes, so the conversion waits on nothing but the load.
    double v;
    asm volatile("vcvtss2sd %1, %2, %0" : "=x"(v) : "m"(x), "x"(_mm_setzero_pd()));
    return v;
  }
  [[gnu::target("avx2")]] static void store1(Weight& x, Weight v) {
    asm volatile("vmovss %1, %0" : "=m"(x) : "x"(v));
  }
};
#else
using SharedAccessVex = SharedAccess;
#endif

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

// The same queue with deferred writes (DESIGN "Speed"): an entry's coefficients are summed while
// it is queued and written to the table once, when it leaves; until then every value read adds the
// pending part, sum_k c_k (phi_k . phi). The overlaps phi_k . phi are exact: by position (the same
// tiling on the same row, compared directly) plus, for the few rows that two positions share inside
// the window, from a sorted list of those (row, position) pairs. Per-row counts of the runs the
// window holds on each row (RunOwner) tell the list when a sharing starts and when it ends.
// With Hogwild workers, a worker's updates reach the table (and the others) when they leave its
// queue, L decisions late. Storage is allocated once; a decision touches no heap.
class DeferredTrace {
 public:
  // shared: Hogwild workers share the table (its rows are then fetched for writing with PREFETCHW).
  DeferredTrace(const TileCoder& coder, bool shared);
  // Worth using when the table dwarfs the window (shared rows stay rare and their list short).
  static bool suitable(const fw::Layout& layout);
  // Where the per-row run counts live: in the table's rows (slot 0 or 1 of kRowRunSlots) or, for
  // any other slot, in an array of this agent's (8 bytes a row, allocated here). Called before the
  // first episode.
  void place_run_counts(ParamRow* table, int slot);

  void clear();
  // Where the next state's features are encoded; then enter() adds it to the window, computes its
  // overlaps with every queued entry and prefetches the table rows it has newly moved to.
  std::uint32_t* incoming() { return state(entered_); }
  void enter(const ParamRow* table);
  const std::uint32_t* newest() const { return state(entered_ - 1); }
  // Before encoding a new state, when the queue is full(): the oldest entry leaves, its
  // coefficients final since the last update, and is written to the table.
  bool full() const { return queued_ >= capacity_; }
  template <class Access>
  void evict_oldest(ParamRow* table);
  // The newest entered state joins the queue (coefficients zero) with its four actor scales.
  void push(const std::array<double, 4>& actor_scales);
  // sum over queued k of c_k (phi_k . phi_newest), phi_newest the last entered state.
  std::array<double, kParamCount> pending() const;
  // c_k += g (gamma lambda)^age scale_k for every queued entry: TraceQueue::apply's coefficients.
  void update(double g_critic, double g_thrust, double g_rcs);
  // Writes every queued entry and empties the window (episode end).
  template <class Access>
  void flush(ParamRow* table);

  // Test oracle: the largest |overlap - phi_k . phi_newest| over queued k, the dot products computed
  // by sorting both vectors' rows.
  double overlap_error() const;
  // Whether this trace's loops, and its agent's table reads, run the AVX2 versions (see Simd).
  bool avx2() const { return avx2_; }

 private:
  static constexpr std::uint16_t kNone = RunOwner::kNone, kShared = RunOwner::kShared;
  static constexpr std::uint32_t kOwnerAhead = 8;  // an array's run counts of changed rows are cold
  std::uint32_t* state(std::uint32_t seq) { return states_.data() + static_cast<std::size_t>(seq % slots_) * active_; }
  const std::uint32_t* state(std::uint32_t seq) const {
    return states_.data() + static_cast<std::size_t>(seq % slots_) * active_;
  }
  // Lists in changed_ the positions where x's row differs from other's (all of them if null).
  std::uint32_t changed_positions(const std::uint32_t* x, const std::uint32_t* other);
  // Fetches the rows x[changed_[0..n)], which are about to be written, for writing.
  void prefetch_changed_for_write(const ParamRow* table, const std::uint32_t* x, std::uint32_t n) const;
  void add_run(std::uint32_t row, std::uint32_t position);
  void remove_run(std::uint32_t row, std::uint32_t position);
  // Writes queued state seq; reset_run_ends: and resets the run counts of the runs ending there.
  template <class Access>
  void write(ParamRow* table, std::uint32_t seq, bool reset_run_ends) const;
  template <class Access>
  void write_one(ParamRow* table, std::uint32_t seq, bool reset_run_ends) const;
  void enter_rows(const ParamRow* table);
  void enter_rows_avx2(const ParamRow* table);  // enter_rows compiled for AVX2
  void write_avx2(ParamRow* table, std::uint32_t seq, bool shared, bool reset_run_ends) const;  // write_one, AVX2

  const fw::Layout* layout_;
  const fw::FamilyWeights* weights_;
  std::uint32_t active_;
  std::uint32_t capacity_;  // L
  std::uint32_t slots_;     // L + 1: the queue and the incoming state
  bool avx2_;               // simd() when constructed
  bool prefetchw_;          // shared and the CPU has PREFETCHW (see prefetch_changed_for_write)
  std::vector<double> position_weight_;
  std::vector<double> decay_power_;
  std::vector<std::uint32_t> states_;                         // slots x active
  std::vector<std::array<double, 4>> scales_;                 // per slot
  std::vector<std::array<double, kParamCount>> coefficient_;  // per slot
  std::vector<double> overlap_;                               // per slot: phi_slot . phi_newest
  std::uint16_t& run_position(std::uint32_t row) {
    return *reinterpret_cast<std::uint16_t*>(position_base_ + static_cast<std::size_t>(row) * run_stride_);
  }
  std::uint32_t& run_count(std::uint32_t row) {
    return *reinterpret_cast<std::uint32_t*>(count_base_ + static_cast<std::size_t>(row) * run_stride_);
  }
  // Empties a row's run counts. The bases are copied into the closure: stores through the member
  // pointers could alias this trace's members, which would then be reloaded after every store.
  auto count_reset() const {
    return [positions = position_base_, counts = count_base_, stride = run_stride_](std::uint32_t row) {
      const std::size_t at = static_cast<std::size_t>(row) * stride;
      *reinterpret_cast<std::uint16_t*>(positions + at) = RunOwner::kNone;
      *reinterpret_cast<std::uint32_t*>(counts + at) = 0;
    };
  }
  // In a row the counts ride on the line fetched for the row's values; an array needs its own fetch.
  bool counts_in_rows() const { return run_stride_ == sizeof(ParamRow); }
  std::unique_ptr<RunOwner, HugeFree> own_counts_;  // when not in the table
  unsigned char* position_base_ = nullptr;
  unsigned char* count_base_ = nullptr;
  std::size_t run_stride_ = 0;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> shared_;  // (row, position), sorted
  std::vector<std::uint32_t> changed_;
  std::uint32_t first_ = 0;    // oldest state in the window
  std::uint32_t entered_ = 0;  // states entered this episode
  std::uint32_t queued_ = 0;   // queued states: first_ .. first_ + queued_ - 1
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

// The write epochs of Hogwild workers sharing one table, one cache line each: a worker's epoch is
// odd while it writes rows. A worker that saw every other epoch even before a read, and the same
// epochs later, knows that no other worker has written since (as a seqlock's reader does); it can
// then use the values it read instead of reading the table again.
class WriteEpochs {
 public:
  explicit WriteEpochs(int workers);
  int workers() const { return workers_; }
  void begin_write(int worker) {
    std::atomic<std::uint64_t>& e = epochs_[static_cast<std::size_t>(worker)].value;
    e.store(e.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
    std::atomic_thread_fence(std::memory_order_release);  // the odd epoch is seen before the rows
  }
  void end_write(int worker) {
    std::atomic<std::uint64_t>& e = epochs_[static_cast<std::size_t>(worker)].value;
    e.store(e.load(std::memory_order_relaxed) + 1, std::memory_order_release);
  }
  // The other workers' epochs into seen (workers() entries); false if one of them is writing.
  bool snapshot(int self, std::uint64_t* seen) const;
  // Whether the other workers' epochs are still those of snapshot().
  bool unchanged(int self, const std::uint64_t* seen) const;

 private:
  struct alignas(64) Epoch {
    std::atomic<std::uint64_t> value{0};
  };
  int workers_;
  std::unique_ptr<Epoch[]> epochs_;
};

template <class Access>
class Agent {
 public:
  // worker: this agent's number among those sharing the table (where its run counts go).
  // epochs: the sharing workers' write epochs (Hogwild agents): with them, a decision skips SPEC 4's
  // re-read of s when no other worker has written since s was read.
  Agent(const TileCoder& coder, ParamRow* table, const AgentOptions& options, std::uint64_t seed, int worker = 0,
        WriteEpochs* epochs = nullptr);
  // Runs one episode in env (agent frame), learning on every decision.
  EpisodeRecord run_episode(sim::Episode& env);
  fw::Rng& rng() { return rng_; }
  std::uint64_t decisions() const { return decisions_; }
  // Decisions whose re-read of s was skipped (no other worker had written since s was read).
  std::uint64_t reread_skipped() const { return reread_skipped_; }

  // All five linear outputs at one encoded state, as the table holds them.
  std::array<double, kParamCount> values(const std::uint32_t* indices) const;

  // Deferred writes (the default where DeferredTrace::suitable()) or the plain queue update; the
  // two learn the same to round-off. check_overlaps makes every decision compare the deferred
  // overlaps with sorted dot products (tests only: slow).
  enum class Scheme { deferred, queue };
  void set_scheme(Scheme scheme);
  Scheme scheme() const { return scheme_; }
  void check_overlaps(bool on) { check_overlaps_ = on; }
  double max_overlap_error() const { return max_overlap_error_; }

 private:
  struct Draw {
    std::array<double, kParamCount> values;  // the five outputs at the state, when drawn
    ActorState thrust, rcs;
    double a_thrust, a_rcs;
  };
  // The two actors' gradients for the action taken where the five outputs were `here`.
  struct ActorSteps {
    ActorGradient thrust, rcs;
    std::array<double, 4> scales() const { return {thrust.dlog_dmu, thrust.dlog_ds, rcs.dlog_dmu, rcs.dlog_ds}; }
    // The critic's and the actors' steps for a TD error delta: alpha_v delta, alpha_u Var delta.
    std::array<double, 3> sizes(double delta, const AgentOptions& o) const {
      return {o.alpha_v * delta, o.alpha_u * thrust.variance * delta, o.alpha_u * rcs.variance * delta};
    }
  };
  ActorSteps actor_steps(const std::array<double, kParamCount>& here, const Draw& act) const;
  Draw draw(const std::uint32_t* indices) { return draw_at(values(indices)); }
  Draw draw_at(const std::array<double, kParamCount>& values);
  void prefetch(const std::uint32_t* indices) const;
  EpisodeRecord run_queue(sim::Episode& env);
  EpisodeRecord run_deferred(sim::Episode& env);
  // Before a read of s that a draw will use: the other workers' write epochs.
  void note_epochs() {
    if (epochs_ != nullptr) seen_quiet_ = epochs_->snapshot(worker_, seen_epochs_.data());
  }
  // Whether s must be read again: another worker may have written since note_epochs() (always so
  // without epochs). A re-read it spares is counted (reread_skipped()).
  bool must_reread() {
    if (epochs_ == nullptr || !seen_quiet_ || !epochs_->unchanged(worker_, seen_epochs_.data())) return true;
    ++reread_skipped_;
    return false;
  }
  void begin_write() {
    if (epochs_ != nullptr) epochs_->begin_write(worker_);
  }
  void end_write() {
    if (epochs_ != nullptr) epochs_->end_write(worker_);
  }

  const TileCoder& coder_;
  ParamRow* table_;
  AgentOptions options_;
  ActorBounds thrust_, rcs_;
  fw::Rng rng_;
  TraceQueue queue_;
  DeferredTrace deferred_;
  Scheme scheme_;
  int worker_;
  bool check_overlaps_ = false;
  double max_overlap_error_ = 0.0;
  std::vector<std::uint32_t> current_, next_;
  std::uint64_t decisions_ = 0;
  WriteEpochs* epochs_;
  std::vector<std::uint64_t> seen_epochs_;  // the other workers' epochs before the last read of s
  bool seen_quiet_ = false;                 // and none of them was writing then
  std::uint64_t reread_skipped_ = 0;
};

extern template class Agent<PlainAccess>;
extern template class Agent<SharedAccess>;

// The two mu outputs at a world observation as the greedy policy reads them: the observation
// mirrored to x >= 0 when x < 0 (SPEC 2; sign is then -1, the factor that un-mirrors RCS), encoded
// into `indices` (coder.active() entries), the outputs summed in the project's one order
// (fw::linear_outputs). Not clamped.
struct MuOutputs {
  double thrust, rcs, sign;
};
MuOutputs mu_outputs(const TileCoder& coder, const ParamRow* table, const sim::Observation& world, std::uint32_t* indices);

// The learned policy's greedy action at a world observation: mu_outputs, clamp(mu) to the action
// bounds, un-mirror RCS. The frozen controller must reproduce this bit for bit.
sim::Action greedy_action(const TileCoder& coder, const ParamRow* table, const sim::Observation& world);

}  // namespace lander::learn
