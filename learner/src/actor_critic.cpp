#include "lander/learn/actor_critic.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <type_traits>
#include <new>

#include <sys/mman.h>
#if defined(__x86_64__)
#include <cpuid.h>
#endif

namespace lander::learn {

// AVX2 versions of the hot loops (see Simd): the same source compiled for AVX2, with every call in
// it inlined so that the loops themselves are.
#if defined(__x86_64__)
#define LANDER_AVX2 [[gnu::target("avx2"), gnu::flatten]]
#else
#define LANDER_AVX2 [[gnu::flatten]]
#endif

namespace {
Simd detected_simd() {
#if defined(__x86_64__)
  __builtin_cpu_init();  // may run before libgcc's own initialiser
  return __builtin_cpu_supports("avx2") ? Simd::avx2 : Simd::baseline;
#else
  return Simd::baseline;
#endif
}
std::atomic<Simd> chosen_simd{detected_simd()};

bool cpu_has_prefetchw() {
#if defined(__x86_64__)
  unsigned a = 0, b = 0, c = 0, d = 0;
  return __get_cpuid(0x80000001u, &a, &b, &c, &d) != 0 && (c & bit_PRFCHW) != 0;
#else
  return false;
#endif
}
}  // namespace

Simd simd() { return chosen_simd.load(std::memory_order_relaxed); }
void set_simd(Simd s) { chosen_simd.store(s == Simd::avx2 ? detected_simd() : Simd::baseline, std::memory_order_relaxed); }

namespace {
// (gamma lambda)^k for k below the trace capacity: the decay of the k-th newest entry.
std::vector<double> decay_powers(const fw::Layout& layout) {
  std::vector<double> out(static_cast<std::size_t>(layout.trace_capacity));
  const double decay = layout.config.gamma * layout.config.lambda;
  double p = 1.0;
  for (double& d : out) {
    d = p;
    p *= decay;
  }
  return out;
}

// One entry's five coefficients for one update: the steps g times its decay d and its actor scales.
std::array<double, kParamCount> entry_step(double g_critic, double g_thrust, double g_rcs, double d,
                                           const std::array<double, 4>& s) {
  const double gt = g_thrust * d, gr = g_rcs * d;
  return {g_critic * d, gt * s[0], gt * s[1], gr * s[2], gr * s[3]};
}

// What episodes.csv keeps of one decision.
void record_step(EpisodeRecord& rec, const sim::StepResult& r) {
  ++rec.decisions;
  rec.ret += r.reward;
  rec.peak_impact = std::max(rec.peak_impact, r.info.impact);
  rec.final_x = r.info.x;
}

void add_to(std::array<double, kParamCount>& v, const std::array<double, kParamCount>& d) {
  for (std::size_t o = 0; o < kParamCount; ++o) v[o] += d[o];
}

}  // namespace

double ActorBounds::s0() const { return sim::host_math::log((sigma0 - sigma_min) / (sigma_max - sigma0)); }

double ActorBounds::sigma(double s) const { return sigma_min + (sigma_max - sigma_min) / (1.0 + sim::host_math::exp(-s)); }

ActorBounds thrust_bounds() {
  const double t = sim::constants::kThrustMax;
  return {0.0, t, t / 64, t / 2, 0.5, t / 10};
}

ActorBounds rcs_bounds() {
  const double r = sim::constants::kRcsMax;
  return {-r, r, r / 32, r, 0.0, r / 6};
}

std::array<double, kParamCount> ParameterTable::initial_row(double weight_sum, const AgentOptions& options) {
  const ActorBounds t = thrust_bounds(), r = rcs_bounds();
  return {options.critic_v0 / weight_sum, t.mu0 / weight_sum, t.s0() / weight_sum, r.mu0 / weight_sum,
          r.s0() / weight_sum};
}

namespace {
// The table is read and written at ~2,300 scattered rows per decision: with 4 KiB pages nearly
// every access misses the TLB. Ask for transparent huge pages (2 MiB), where the kernel allows.
constexpr std::size_t kHugePage = std::size_t{2} << 20;
ParamRow* allocate_rows(std::uint32_t size) {
  return static_cast<ParamRow*>(allocate_huge(static_cast<std::size_t>(size) * sizeof(ParamRow)));
}
}  // namespace

void* allocate_huge(std::size_t bytes) {
  bytes = (bytes + kHugePage - 1) / kHugePage * kHugePage;
  void* p = std::aligned_alloc(kHugePage, bytes);
  if (p == nullptr) throw std::bad_alloc();
#ifdef MADV_HUGEPAGE
  madvise(p, bytes, MADV_HUGEPAGE);
#endif
  return p;
}

void HugeFree::operator()(void* p) const { std::free(p); }

ParameterTable::ParameterTable(std::uint32_t size, double weight_sum, const AgentOptions& options)
    : rows_(allocate_rows(size)), size_(size) {
  const auto init = initial_row(weight_sum, options);
  for (std::uint32_t i = 0; i < size; ++i) {
    ParamRow& row = rows_.get()[i];
    row = ParamRow{};
    for (int o = 0; o < kParamCount; ++o) row.p[o] = static_cast<Weight>(init[static_cast<std::size_t>(o)]);
  }
}

ActorState actor_state(const ActorBounds& b, double mu_linear, double s_linear) {
  const double sigma = b.sigma(s_linear);
  const double mu = std::clamp(mu_linear, b.a_min - 3.0 * sigma, b.a_max + 3.0 * sigma);
  return {mu, sigma};
}

ActorGradient actor_gradient(const ActorBounds& b, const ActorState& st, double action, bool truncated) {
  const fw::TruncatedNormal<HostMath> tn(st.mu, st.sigma, b.a_min, b.a_max, truncated);
  const double span = b.sigma_max - b.sigma_min;
  const double above_min = st.sigma - b.sigma_min;
  return {tn.variance(), tn.dlog_dmu(action), tn.dlog_dsigma(action) * above_min * (1.0 - above_min / span)};
}

TraceQueue::TraceQueue(const fw::Layout& layout, const fw::FamilyWeights& weights)
    : layout_(&layout),
      weights_(&weights),
      active_(layout.active),
      ring_(static_cast<std::uint32_t>(layout.trace_capacity)),
      indices_(static_cast<std::size_t>(layout.trace_capacity) * layout.active),
      scales_(static_cast<std::size_t>(layout.trace_capacity)),
      decay_power_(decay_powers(layout)) {}

void TraceQueue::push(const std::uint32_t* indices, const std::array<double, 4>& actor_scales) {
  const std::uint32_t slot = ring_.next_slot();
  std::memcpy(indices_.data() + static_cast<std::size_t>(slot) * active_, indices, active_ * sizeof(std::uint32_t));
  scales_[slot] = actor_scales;
  ring_.commit_push();
}

// The coefficient of entry k, per parameter: ((g * (gamma lambda)^k) * scale_k), the critic's scale 1.
void TraceQueue::coefficients(double g_critic, double g_thrust, double g_rcs, double (*c)[kParamCount]) const {
  for (std::uint32_t k = 0; k < ring_.size(); ++k) {
    const auto e = entry_step(g_critic, g_thrust, g_rcs, decay_power_[k], scales_[ring_.slot(k)]);
    for (std::size_t o = 0; o < kParamCount; ++o) c[k][o] = e[o];
  }
}

template <class Access>
void TraceQueue::apply_reference(ParamRow* table, double g_critic, double g_thrust, double g_rcs) const {
  const fw::Layout& L = *layout_;
  std::vector<std::array<double, kParamCount>> c(ring_.size());
  coefficients(g_critic, g_thrust, g_rcs, reinterpret_cast<double (*)[kParamCount]>(c.data()));
  for (std::uint32_t k = 0; k < ring_.size(); ++k) {
    const std::uint32_t* idx = indices_.data() + static_cast<std::size_t>(ring_.slot(k)) * active_;
    for (std::int32_t fi = 0; fi < L.family_count; ++fi) {
      const fw::FamilyLayout& f = L.families[static_cast<std::size_t>(fi)];
      const double w = weights_->weight[static_cast<std::size_t>(fi)];
      for (std::uint32_t t = 0; t < f.tilings; ++t) {
        ParamRow& row = table[idx[f.first_feature + t]];
        for (int o = 0; o < kParamCount; ++o) Access::add(row.p[o], c[k][static_cast<std::size_t>(o)] * w);
      }
    }
  }
}

template <class Access>
void TraceQueue::apply(ParamRow* table, double g_critic, double g_thrust, double g_rcs) const {
  // Tiling by tiling over the queue's entries, newest first: consecutive states mostly share a tile
  // (always in the coarse families), so the coefficients of a run of entries on the same row are
  // summed in registers and the row is written once. About half the row writes of the plain order,
  // and far fewer writes to rows that Hogwild workers share.
  const fw::Layout& L = *layout_;
  const std::uint32_t n = ring_.size();
  if (n == 0) return;  // the loops below start from the newest entry
  double c[fw::kMaxTraceCapacity][kParamCount];
  coefficients(g_critic, g_thrust, g_rcs, c);
  const std::uint32_t* entry[fw::kMaxTraceCapacity];
  for (std::uint32_t k = 0; k < n; ++k) entry[k] = indices_.data() + static_cast<std::size_t>(ring_.slot(k)) * active_;
  double cf[fw::kMaxTraceCapacity][kParamCount];
  for (std::int32_t fi = 0; fi < L.family_count; ++fi) {
    const fw::FamilyLayout& f = L.families[static_cast<std::size_t>(fi)];
    const double w = weights_->weight[static_cast<std::size_t>(fi)];
    for (std::uint32_t k = 0; k < n; ++k)
      for (int o = 0; o < kParamCount; ++o) cf[k][o] = c[k][o] * w;
    for (std::uint32_t t = f.first_feature; t < f.first_feature + f.tilings; ++t) {
      std::uint32_t row = entry[0][t];
      double acc[kParamCount];
      for (int o = 0; o < kParamCount; ++o) acc[o] = cf[0][o];
      for (std::uint32_t k = 1; k < n; ++k) {
        const std::uint32_t h = entry[k][t];
        if (h != row) {
          Access::add_row(table[row], acc);
          row = h;
          for (int o = 0; o < kParamCount; ++o) acc[o] = cf[k][o];
        } else {
          for (int o = 0; o < kParamCount; ++o) acc[o] += cf[k][o];
        }
      }
      Access::add_row(table[row], acc);
    }
  }
}

template void TraceQueue::apply<PlainAccess>(ParamRow*, double, double, double) const;
template void TraceQueue::apply<SharedAccess>(ParamRow*, double, double, double) const;
template void TraceQueue::apply_reference<PlainAccess>(ParamRow*, double, double, double) const;

DeferredTrace::DeferredTrace(const TileCoder& coder, bool shared)
    : layout_(&coder.layout()),
      weights_(&coder.weights()),
      active_(coder.active()),
      capacity_(static_cast<std::uint32_t>(coder.layout().trace_capacity)),
      slots_(capacity_ + 1),
      avx2_(simd() == Simd::avx2),
      prefetchw_(shared && cpu_has_prefetchw()),
      position_weight_(coder.feature_weights()),
      decay_power_(decay_powers(coder.layout())),
      states_(static_cast<std::size_t>(slots_) * active_),
      scales_(slots_),
      coefficient_(slots_),
      overlap_(slots_),
      changed_(active_ + 8) {}  // list_changes_avx2 stores eight at a time

bool DeferredTrace::suitable(const fw::Layout& layout) {
  const std::uint64_t window = (static_cast<std::uint64_t>(layout.trace_capacity) + 1) * layout.active;
  return static_cast<std::uint64_t>(layout.table_size) >= 4 * window && layout.active < RunOwner::kShared;
}

void DeferredTrace::place_run_counts(ParamRow* table, int slot) {
  if (position_base_ != nullptr) return;
  if (slot >= 0 && slot < kRowRunSlots) {
    position_base_ = reinterpret_cast<unsigned char*>(&table[0].run_position[slot]);
    count_base_ = reinterpret_cast<unsigned char*>(&table[0].runs[slot]);
    run_stride_ = sizeof(ParamRow);
  } else {
    // Scattered like the table's rows: on huge pages for the same reason.
    own_counts_.reset(static_cast<RunOwner*>(allocate_huge(sizeof(RunOwner) * layout_->table_size)));
    std::fill(own_counts_.get(), own_counts_.get() + layout_->table_size, RunOwner{});
    position_base_ = reinterpret_cast<unsigned char*>(&own_counts_.get()->position);
    count_base_ = reinterpret_cast<unsigned char*>(&own_counts_.get()->runs);
    run_stride_ = sizeof(RunOwner);
  }
  // Every (row, position) pair in the list has a run in the window, and the window holds at most
  // one run per position and state: the list never outgrows this.
  shared_.reserve(static_cast<std::size_t>(slots_) * active_);
}

void DeferredTrace::clear() {
  // Every run's row appears at the run's last state: resetting those rows empties the counts.
  const auto reset = count_reset();
  for (std::uint32_t seq = first_; seq < entered_; ++seq) {
    const std::uint32_t* x = state(seq);
    if (seq + 1 == entered_) {
      for (std::uint32_t j = 0; j < active_; ++j) reset(x[j]);
    } else {
      const std::uint32_t* after = state(seq + 1);
      for (std::uint32_t j = 0; j < active_; ++j)
        if (x[j] != after[j]) reset(x[j]);
    }
  }
  shared_.clear();
  first_ = entered_ = queued_ = 0;
}

void DeferredTrace::add_run(std::uint32_t row, std::uint32_t position) {
  std::uint16_t& owner = run_position(row);
  if (run_count(row)++ == 0) {
    owner = static_cast<std::uint16_t>(position);
    return;
  }
  if (owner == position) return;
  const auto insert = [this, row](std::uint32_t pos) {
    const std::pair<std::uint32_t, std::uint32_t> key{row, pos};
    const auto at = std::lower_bound(shared_.begin(), shared_.end(), key);
    if (at == shared_.end() || *at != key) shared_.insert(at, key);
  };
  if (owner != kShared) {
    insert(owner);
    owner = kShared;
  }
  insert(position);
}

void DeferredTrace::remove_run(std::uint32_t row, std::uint32_t position) {
  std::uint16_t& owner = run_position(row);
  const bool shared = owner == kShared;
  if (--run_count(row) == 0) {
    owner = kNone;
    if (shared) {
      const auto lo = std::lower_bound(shared_.begin(), shared_.end(), std::pair<std::uint32_t, std::uint32_t>{row, 0});
      auto hi = lo;
      while (hi != shared_.end() && hi->first == row) ++hi;
      shared_.erase(lo, hi);
    }
    return;
  }
  if (!shared) return;
  // The pair stays while the position has another run on the row in the window.
  for (std::uint32_t seq = first_; seq < entered_; ++seq)
    if (state(seq)[position] == row) return;
  const auto at = std::lower_bound(shared_.begin(), shared_.end(), std::pair<std::uint32_t, std::uint32_t>{row, position});
  shared_.erase(at);
}

namespace {
std::uint32_t list_changes(const std::uint32_t* x, const std::uint32_t* other, std::uint32_t from, std::uint32_t to,
                           std::uint32_t* out, std::uint32_t n) {
  for (std::uint32_t j = from; j < to; ++j) {  // branch-free: about 40 % change, unpredictably
    out[n] = j;
    n += x[j] != other[j] ? 1u : 0u;
  }
  return n;
}
#if defined(__x86_64__)
// For each 8-bit mask, the lanes of its set bits, in order (the left-packing permutation).
struct PackTable {
  std::uint8_t lanes[256][8];
  constexpr PackTable() : lanes{} {
    for (int m = 0; m < 256; ++m) {
      int k = 0;
      for (int b = 0; b < 8; ++b)
        if (m & (1 << b)) lanes[m][k++] = static_cast<std::uint8_t>(b);
    }
  }
};
constexpr PackTable kPackTable;
// list_changes eight positions at a time: compare, take the mask of the differing lanes, and
// store their positions packed to the left (out has room for 8 more than the positions).
[[gnu::target("avx2")]] std::uint32_t list_changes_avx2(const std::uint32_t* x, const std::uint32_t* other,
                                                        std::uint32_t active, std::uint32_t* out) {
  std::uint32_t n = 0, j = 0;
  __m256i positions = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256i eight = _mm256_set1_epi32(8);
  for (; j + 8 <= active; j += 8) {
    const __m256i a = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(x + j));
    const __m256i b = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(other + j));
    const unsigned same = static_cast<unsigned>(_mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(a, b))));
    const unsigned changed = ~same & 0xffu;
    std::uint64_t lanes;
    std::memcpy(&lanes, kPackTable.lanes[changed], sizeof lanes);
    const __m256i pack = _mm256_cvtepu8_epi32(_mm_cvtsi64_si128(static_cast<long long>(lanes)));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + n), _mm256_permutevar8x32_epi32(positions, pack));
    n += static_cast<std::uint32_t>(__builtin_popcount(changed));
    positions = _mm256_add_epi32(positions, eight);
  }
  return list_changes(x, other, j, active, out, n);
}
#endif
}  // namespace

std::uint32_t DeferredTrace::changed_positions(const std::uint32_t* x, const std::uint32_t* other) {
  if (other == nullptr) {
    for (std::uint32_t j = 0; j < active_; ++j) changed_[j] = j;
    return active_;
  }
#if defined(__x86_64__)
  if (avx2_) return list_changes_avx2(x, other, active_, changed_.data());
#endif
  return list_changes(x, other, 0, active_, changed_.data(), 0);
}

// A line that is read and then written while another core may hold a copy (Hogwild workers share
// rows) costs two coherence requests after a read prefetch: the line, then its ownership. x86-64's
// PREFETCHW asks for ownership at once: two Hogwild workers made 1.14x (median) the decisions per
// second of read prefetches (docs/learner-speed.md). One worker keeps the compiler's write prefetch,
// which on x86-64 without -mprfchw is a read prefetch.
void DeferredTrace::prefetch_changed_for_write(const ParamRow* table, const std::uint32_t* x, std::uint32_t n) const {
#if defined(__x86_64__)
  if (prefetchw_) {
    for (std::uint32_t i = 0; i < n; ++i) asm("prefetchw %0" : : "m"(*reinterpret_cast<const char*>(table + x[changed_[i]])));
    return;
  }
#endif
  for (std::uint32_t i = 0; i < n; ++i) __builtin_prefetch(table + x[changed_[i]], 1);
}

void DeferredTrace::enter(const ParamRow* table) {
  if (avx2_) {
    enter_rows_avx2(table);
  } else {
    enter_rows(table);
  }
}

LANDER_AVX2 void DeferredTrace::enter_rows_avx2(const ParamRow* table) { enter_rows(table); }

void DeferredTrace::enter_rows(const ParamRow* table) {
  const std::uint32_t seq = entered_;
  const std::uint32_t* x = state(seq);
  // Runs start where the row differs from the previous state (everywhere in the first).
  const std::uint32_t n = changed_positions(x, seq == first_ ? nullptr : state(seq - 1));
  // Only those rows are cold: the others were read for the previous state. Their misses overlap
  // the bookkeeping below, which writes their run counts.
  prefetch_changed_for_write(table, x, n);
  const bool counts_apart = !counts_in_rows();
  for (std::uint32_t i = 0; i < n; ++i) {
    if (counts_apart && i + kOwnerAhead < n) __builtin_prefetch(&run_count(x[changed_[i + kOwnerAhead]]), 1);
    add_run(x[changed_[i]], changed_[i]);
  }
  ++entered_;
  // phi_k . phi by position: per family, the number of tilings on the same row times w_f^2.
  const fw::Layout& L = *layout_;
  for (std::uint32_t k = first_; k < seq; ++k) {
    const std::uint32_t* y = state(k);
    double dot = 0.0;
    for (std::int32_t fi = 0; fi < L.family_count; ++fi) {
      const fw::FamilyLayout& f = L.families[static_cast<std::size_t>(fi)];
      std::uint32_t same = 0;
      for (std::uint32_t t = f.first_feature; t < f.first_feature + f.tilings; ++t) same += x[t] == y[t] ? 1u : 0u;
      const double w = weights_->weight[static_cast<std::size_t>(fi)];
      dot += w * w * static_cast<double>(same);
    }
    overlap_[k % slots_] = dot;
  }
  // Rows that several positions share: every pairing of a position of phi with another of phi_k.
  for (std::size_t i = 0; i < shared_.size();) {
    const std::uint32_t row = shared_[i].first;
    std::size_t end = i;
    double here = 0.0;
    for (; end < shared_.size() && shared_[end].first == row; ++end)
      if (x[shared_[end].second] == row) here += position_weight_[shared_[end].second];
    if (here != 0.0) {
      for (std::uint32_t k = first_; k < seq; ++k) {
        const std::uint32_t* y = state(k);
        double there = 0.0, same = 0.0;
        for (std::size_t e = i; e < end; ++e) {
          const std::uint32_t pos = shared_[e].second;
          if (y[pos] != row) continue;
          const double w = position_weight_[pos];
          there += w;
          if (x[pos] == row) same += w * w;  // counted by position above
        }
        overlap_[k % slots_] += here * there - same;
      }
    }
    i = end;
  }
}

namespace {
// One queued state's coefficients, c_o w_f for parameter o of every row of family f; then
// row_done(t) for position t, while its row's line is at hand.
template <class Access, class RowDone>
void write_state(const fw::Layout& L, const fw::FamilyWeights& weights, const std::uint32_t* idx,
                 const std::array<double, kParamCount>& c, ParamRow* table, RowDone row_done) {
  for (std::int32_t fi = 0; fi < L.family_count; ++fi) {
    const fw::FamilyLayout& f = L.families[static_cast<std::size_t>(fi)];
    const double w = weights.weight[static_cast<std::size_t>(fi)];
    const double cw[kParamCount] = {c[0] * w, c[1] * w, c[2] * w, c[3] * w, c[4] * w};
    const std::uint32_t end = f.first_feature + f.tilings;  // else reloaded after every atomic store
    for (std::uint32_t t = f.first_feature; t < end; ++t) {
      Access::add_row(table[idx[t]], cw);
      row_done(t);
    }
  }
}
}  // namespace

template <class Access>
void DeferredTrace::write(ParamRow* table, std::uint32_t seq, bool reset_run_ends) const {
  if (avx2_) return write_avx2(table, seq, std::is_same_v<Access, SharedAccess>, reset_run_ends);
  write_one<Access>(table, seq, reset_run_ends);
}

template <class Access>
void DeferredTrace::write_one(ParamRow* table, std::uint32_t seq, bool reset_run_ends) const {
  const std::uint32_t* idx = state(seq);
  const std::array<double, kParamCount>& c = coefficient_[seq % slots_];
  if (!reset_run_ends) return write_state<Access>(*layout_, *weights_, idx, c, table, [](std::uint32_t) {});
  // A run ends where the next state's row differs (every run at the last state).
  const std::uint32_t* after = seq + 1 < entered_ ? state(seq + 1) : nullptr;
  write_state<Access>(*layout_, *weights_, idx, c, table, [after, idx, reset = count_reset()](std::uint32_t t) {
    if (after == nullptr || after[t] != idx[t]) reset(idx[t]);
  });
}

LANDER_AVX2 void DeferredTrace::write_avx2(ParamRow* table, std::uint32_t seq, bool shared, bool reset_run_ends) const {
  if (shared) {
    write_one<SharedAccessVex>(table, seq, reset_run_ends);
  } else {
    write_one<PlainAccess>(table, seq, reset_run_ends);
  }
}

template <class Access>
void DeferredTrace::evict_oldest(ParamRow* table) {
  const std::uint32_t* old = state(first_);
  // The runs that end at the oldest state (its row differs in the next one, if any) are the cold
  // rows and counts: fetch them all first; the write finds the other rows in cache.
  const std::uint32_t n = changed_positions(old, first_ + 1 < entered_ ? state(first_ + 1) : nullptr);
  prefetch_changed_for_write(table, old, n);
  if (!counts_in_rows()) {
    for (std::uint32_t i = 0; i < n; ++i) __builtin_prefetch(&run_count(old[changed_[i]]), 1);
  }
  write<Access>(table, first_, false);
  --queued_;
  ++first_;  // remove_run() looks for the position's other runs in what remains
  for (std::uint32_t i = 0; i < n; ++i) remove_run(old[changed_[i]], changed_[i]);
}

void DeferredTrace::push(const std::array<double, 4>& actor_scales) {
  const std::uint32_t slot = (first_ + queued_) % slots_;
  scales_[slot] = actor_scales;
  coefficient_[slot] = {};
  ++queued_;
}

std::array<double, kParamCount> DeferredTrace::pending() const {
  std::array<double, kParamCount> out{};
  for (std::uint32_t k = 0; k < queued_; ++k) {
    const std::uint32_t slot = (first_ + k) % slots_;
    const double o = overlap_[slot];
    for (std::size_t p = 0; p < kParamCount; ++p) out[p] += coefficient_[slot][p] * o;
  }
  return out;
}

void DeferredTrace::update(double g_critic, double g_thrust, double g_rcs) {
  // The products of TraceQueue::coefficients(), summed per entry instead of into the table.
  for (std::uint32_t age = 0; age < queued_; ++age) {
    const std::uint32_t slot = (first_ + queued_ - 1 - age) % slots_;
    add_to(coefficient_[slot], entry_step(g_critic, g_thrust, g_rcs, decay_power_[age], scales_[slot]));
  }
}

template <class Access>
void DeferredTrace::flush(ParamRow* table) {
  // The window's run counts are reset as its states are written (each run at its last state, its
  // row's line then in cache), instead of by clear()'s second pass over those rows; nothing reads
  // them in between. A state entered but not queued has no coefficients: clear() resets its runs.
  for (std::uint32_t k = 0; k < queued_; ++k) write<Access>(table, first_ + k, true);
  first_ += queued_;
  queued_ = 0;
  clear();
}

double DeferredTrace::overlap_error() const {
  const auto rows = [this](const std::uint32_t* x) {
    std::vector<std::pair<std::uint32_t, double>> v(active_);
    for (std::uint32_t j = 0; j < active_; ++j) v[j] = {x[j], position_weight_[j]};
    std::sort(v.begin(), v.end());
    return v;
  };
  const auto x = rows(newest());
  double worst = 0.0;
  for (std::uint32_t k = 0; k < queued_; ++k) {
    const auto y = rows(state(first_ + k));
    double dot = 0.0;
    for (std::size_t i = 0, j = 0; i < x.size() && j < y.size();) {
      if (x[i].first < y[j].first) {
        ++i;
      } else if (y[j].first < x[i].first) {
        ++j;
      } else {
        const std::uint32_t row = x[i].first;
        double a = 0.0, b = 0.0;
        for (; i < x.size() && x[i].first == row; ++i) a += x[i].second;
        for (; j < y.size() && y[j].first == row; ++j) b += y[j].second;
        dot += a * b;
      }
    }
    worst = std::max(worst, std::abs(dot - overlap_[(first_ + k) % slots_]));
  }
  return worst;
}

template void DeferredTrace::evict_oldest<PlainAccess>(ParamRow*);
template void DeferredTrace::evict_oldest<SharedAccess>(ParamRow*);
template void DeferredTrace::flush<PlainAccess>(ParamRow*);
template void DeferredTrace::flush<SharedAccess>(ParamRow*);

WriteEpochs::WriteEpochs(int workers) : workers_(workers), epochs_(std::make_unique<Epoch[]>(static_cast<std::size_t>(workers))) {}

bool WriteEpochs::snapshot(int self, std::uint64_t* seen) const {
  bool quiet = true;
  for (int w = 0; w < workers_; ++w) {
    if (w == self) continue;
    seen[w] = epochs_[static_cast<std::size_t>(w)].value.load(std::memory_order_acquire);
    quiet = quiet && (seen[w] & 1u) == 0;
  }
  return quiet;
}

bool WriteEpochs::unchanged(int self, const std::uint64_t* seen) const {
  std::atomic_thread_fence(std::memory_order_acquire);  // the reads of the rows come before these
  for (int w = 0; w < workers_; ++w) {
    if (w != self && epochs_[static_cast<std::size_t>(w)].value.load(std::memory_order_relaxed) != seen[w]) return false;
  }
  return true;
}

template <class Access>
Agent<Access>::Agent(const TileCoder& coder, ParamRow* table, const AgentOptions& options, std::uint64_t seed,
                     int worker, WriteEpochs* epochs)
    : coder_(coder),
      table_(table),
      options_(options),
      thrust_(thrust_bounds()),
      rcs_(rcs_bounds()),
      rng_(seed),
      queue_(coder.layout(), coder.weights()),
      deferred_(coder, std::is_same_v<Access, SharedAccess>),
      scheme_(Scheme::queue),
      worker_(worker),
      current_(coder.active()),
      next_(coder.active()),
      epochs_(epochs),
      seen_epochs_(epochs != nullptr ? static_cast<std::size_t>(epochs->workers()) : 0) {
  set_scheme(DeferredTrace::suitable(coder.layout()) ? Scheme::deferred : Scheme::queue);
}

template <class Access>
void Agent<Access>::set_scheme(Scheme scheme) {
  if (scheme == Scheme::deferred) deferred_.place_run_counts(table_, worker_);
  scheme_ = scheme;
}

namespace {
template <class Access>
std::array<double, kParamCount> row_values(const fw::Layout& layout, const fw::FamilyWeights& weights,
                                           const std::uint32_t* indices, const ParamRow* table) {
  // The table captured by value: through a reference gcc reloads it after every atomic load.
  return fw::linear_outputs<kParamCount>(layout, weights, indices, [table](std::uint32_t h) {
    return Access::load_row(table[h]);
  });
}
LANDER_AVX2 std::array<double, kParamCount> row_values_avx2(const fw::Layout& layout, const fw::FamilyWeights& weights,
                                                            const std::uint32_t* indices, const ParamRow* table,
                                                            bool shared) {
  if (shared) return row_values<SharedAccessVex>(layout, weights, indices, table);
  return row_values<PlainAccess>(layout, weights, indices, table);
}
}  // namespace

template <class Access>
std::array<double, kParamCount> Agent<Access>::values(const std::uint32_t* indices) const {
  if (deferred_.avx2()) {  // one choice for the agent's reads and its trace's writes
    return row_values_avx2(coder_.layout(), coder_.weights(), indices, table_, std::is_same_v<Access, SharedAccess>);
  }
  return row_values<Access>(coder_.layout(), coder_.weights(), indices, table_);
}

template <class Access>
void Agent<Access>::prefetch(const std::uint32_t* indices) const {
  for (std::uint32_t j = 0; j < coder_.active(); ++j) __builtin_prefetch(table_ + indices[j]);
}

template <class Access>
typename Agent<Access>::Draw Agent<Access>::draw_at(const std::array<double, kParamCount>& v) {
  Draw d;
  d.values = v;
  d.thrust = actor_state(thrust_, v[kThrustMu], v[kThrustS]);
  d.rcs = actor_state(rcs_, v[kRcsMu], v[kRcsS]);
  // One uniform per action dimension, thrust first: the random stream does not depend on the values.
  const double u_thrust = rng_.uniform_open();
  const double u_rcs = rng_.uniform_open();
  d.a_thrust = fw::TruncatedNormal<HostMath>(d.thrust.mu, d.thrust.sigma, thrust_.a_min, thrust_.a_max,
                                             options_.truncated).sample(u_thrust);
  d.a_rcs = fw::TruncatedNormal<HostMath>(d.rcs.mu, d.rcs.sigma, rcs_.a_min, rcs_.a_max, options_.truncated)
                .sample(u_rcs);
  return d;
}

template <class Access>
typename Agent<Access>::ActorSteps Agent<Access>::actor_steps(const std::array<double, kParamCount>& here,
                                                              const Draw& act) const {
  // Actors at the state where the action was taken (their step needs delta, their features not).
  const ActorState st_t = actor_state(thrust_, here[kThrustMu], here[kThrustS]);
  const ActorState st_r = actor_state(rcs_, here[kRcsMu], here[kRcsS]);
  return {actor_gradient(thrust_, st_t, act.a_thrust, options_.truncated),
          actor_gradient(rcs_, st_r, act.a_rcs, options_.truncated)};
}

template <class Access>
EpisodeRecord Agent<Access>::run_episode(sim::Episode& env) {
  return scheme_ == Scheme::deferred ? run_deferred(env) : run_queue(env);
}

template <class Access>
EpisodeRecord Agent<Access>::run_deferred(sim::Episode& env) {
  // run_queue() with the table writes deferred: every value is the table's plus the pending part.
  EpisodeRecord rec;
  deferred_.clear();
  coder_.encode(env.reset(rng_.next()), deferred_.incoming());
  deferred_.enter(table_);
  note_epochs();
  Draw act = draw(deferred_.newest());  // nothing is pending: the table holds the weights
  const double gamma = coder_.layout().config.gamma;
  while (true) {
    const sim::StepResult r = env.step(sim::Action{act.a_thrust, act.a_rcs});
    record_step(rec, r);
    const bool terminal = r.done();  // the timeout included: V(next) is not needed
    auto here = act.values;  // one worker: nothing changed the weights since the draw
    if constexpr (!std::is_same_v<Access, PlainAccess>) {
      // Other workers may have written since the draw read s: V(s) is read again so that delta
      // compares V(s) and V(s') of the same table (with the drawn values two-worker learning was
      // measurably worse), unless their write epochs say that none of them did. Before this
      // worker's own eviction, which would leave the others more time to write.
      if (must_reread()) {
        here = values(deferred_.newest());
        add_to(here, deferred_.pending());
      }
    }
    if (deferred_.full()) {
      begin_write();
      deferred_.template evict_oldest<Access>(table_);
      end_write();
    }
    std::uint32_t* next = nullptr;
    if (!terminal) {
      next = deferred_.incoming();
      coder_.encode(r.observation, next);
      deferred_.enter(table_);
      if (check_overlaps_) max_overlap_error_ = std::max(max_overlap_error_, deferred_.overlap_error());
    }

    const ActorSteps steps = actor_steps(here, act);
    deferred_.push(steps.scales());

    // The table is not written before the next draw: one read serves V(next) and the draw.
    std::array<double, kParamCount> next_values{};
    double v_next = 0.0;
    if (!terminal) {
      note_epochs();  // next_values are the draw's at s'
      next_values = values(next);
      v_next = next_values[kCritic] + deferred_.pending()[kCritic];
    }
    const double delta = r.reward + gamma * v_next - here[kCritic];
    const auto g = steps.sizes(delta, options_);
    deferred_.update(g[0], g[1], g[2]);
    ++decisions_;
    if (terminal) {
      begin_write();
      deferred_.template flush<Access>(table_);
      end_write();
      // run_queue() draws at the terminal state and discards the action: the same two uniforms.
      rng_.uniform_open();
      rng_.uniform_open();
      break;
    }
    add_to(next_values, deferred_.pending());
    act = draw_at(next_values);
  }
  rec.outcome = env.outcome();
  rec.fuel = env.fuel();
  return rec;
}

template <class Access>
EpisodeRecord Agent<Access>::run_queue(sim::Episode& env) {
  EpisodeRecord rec;
  queue_.clear();
  coder_.encode(env.reset(rng_.next()), current_.data());
  note_epochs();
  Draw act = draw(current_.data());  // the first decision only stores features and samples
  const double gamma = coder_.layout().config.gamma;
  while (true) {
    const sim::StepResult r = env.step(sim::Action{act.a_thrust, act.a_rcs});
    record_step(rec, r);
    const bool terminal = r.done();
    // The timeout update is on the same state; otherwise encode the next observation.
    if (r.truncated) {
      next_ = current_;
    } else {
      coder_.encode(r.observation, next_.data());
      prefetch(next_.data());  // its rows are mostly cold; the misses overlap the actor work below
    }

    // One worker wrote nothing since the draw read the current state, so its values are exact;
    // shared workers may have, so they re-read (SPEC 4: the actors use the current weights).
    const auto here = std::is_same_v<Access, PlainAccess> || !must_reread() ? act.values : values(current_.data());

    const ActorSteps steps = actor_steps(here, act);
    queue_.push(current_.data(), steps.scales());

    // Critic: TD error with the weights before this update; V(terminal) = 0.
    const double v_next = terminal ? 0.0 : values(next_.data())[kCritic];
    const double delta = r.reward + gamma * v_next - here[kCritic];
    const auto g = steps.sizes(delta, options_);
    begin_write();
    queue_.template apply<Access>(table_, g[0], g[1], g[2]);
    end_write();
    ++decisions_;

    std::swap(current_, next_);
    note_epochs();
    act = draw(current_.data());  // at a terminal state the action is drawn and discarded
    if (terminal) break;
  }
  rec.outcome = env.outcome();
  rec.fuel = env.fuel();
  return rec;
}

template class Agent<PlainAccess>;
template class Agent<SharedAccess>;

MuOutputs mu_outputs(const TileCoder& coder, const ParamRow* table, const sim::Observation& world, std::uint32_t* indices) {
  const bool mirrored = world[fw::kX] < 0.0;
  sim::Observation obs = world;
  if (mirrored) {
    for (int v : {fw::kX, fw::kVx, fw::kTheta, fw::kOmega}) obs[static_cast<std::size_t>(v)] = -obs[static_cast<std::size_t>(v)];
  }
  coder.encode(obs, indices);
  const auto mu = fw::linear_outputs<2>(coder.layout(), coder.weights(), indices, [table](std::uint32_t h) {
    return std::array<double, 2>{table[h].p[kThrustMu], table[h].p[kRcsMu]};
  });
  return {mu[0], mu[1], mirrored ? -1.0 : 1.0};
}

sim::Action greedy_action(const TileCoder& coder, const ParamRow* table, const sim::Observation& world) {
  std::vector<std::uint32_t> idx(coder.active());
  const MuOutputs mu = mu_outputs(coder, table, world, idx.data());
  const ActorBounds t = thrust_bounds(), r = rcs_bounds();
  const double thrust = std::clamp(mu.thrust, t.a_min, t.a_max);
  const double rcs = std::clamp(mu.rcs, r.a_min, r.a_max);
  return {thrust, mu.sign < 0.0 ? -rcs : rcs};
}

}  // namespace lander::learn
