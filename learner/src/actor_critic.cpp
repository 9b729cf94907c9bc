#include "lander/learn/actor_critic.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <type_traits>
#include <new>

#include <sys/mman.h>

namespace lander::learn {

namespace {
// Adds a five-parameter step to a row, written out for the same reason as Agent::values().
template <class Access>
inline void add_row(ParamRow& row, const double* step) {
  Access::add(row.p[0], step[0]);
  Access::add(row.p[1], step[1]);
  Access::add(row.p[2], step[2]);
  Access::add(row.p[3], step[3]);
  Access::add(row.p[4], step[4]);
}
}  // namespace

double ActorBounds::s0() const { return std::log((sigma0 - sigma_min) / (sigma_max - sigma0)); }

double ActorBounds::sigma(double s) const { return sigma_min + (sigma_max - sigma_min) / (1.0 + std::exp(-s)); }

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
  const std::size_t bytes = (static_cast<std::size_t>(size) * sizeof(ParamRow) + kHugePage - 1) / kHugePage * kHugePage;
  void* p = std::aligned_alloc(kHugePage, bytes);
  if (p == nullptr) throw std::bad_alloc();
#ifdef MADV_HUGEPAGE
  madvise(p, bytes, MADV_HUGEPAGE);
#endif
  return static_cast<ParamRow*>(p);
}
}  // namespace

void ParameterTable::Free::operator()(ParamRow* p) const { std::free(p); }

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
  const fw::TruncatedNormal<LibmMath> tn(st.mu, st.sigma, b.a_min, b.a_max, truncated);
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
      decay_power_(static_cast<std::size_t>(layout.trace_capacity)) {
  const double decay = layout.config.gamma * layout.config.lambda;
  double p = 1.0;
  for (double& d : decay_power_) {
    d = p;
    p *= decay;
  }
}

void TraceQueue::push(const std::uint32_t* indices, const std::array<double, 4>& actor_scales) {
  const std::uint32_t slot = ring_.next_slot();
  std::memcpy(indices_.data() + static_cast<std::size_t>(slot) * active_, indices, active_ * sizeof(std::uint32_t));
  scales_[slot] = actor_scales;
  ring_.commit_push();
}

// The coefficient of entry k, per parameter: ((g * (gamma lambda)^k) * scale_k), the critic's scale 1.
void TraceQueue::coefficients(double g_critic, double g_thrust, double g_rcs, double (*c)[kParamCount]) const {
  for (std::uint32_t k = 0; k < ring_.size(); ++k) {
    const std::array<double, 4>& s = scales_[ring_.slot(k)];
    const double d = decay_power_[k];
    const double gv = g_critic * d, gt = g_thrust * d, gr = g_rcs * d;
    c[k][0] = gv;
    c[k][1] = gt * s[0];
    c[k][2] = gt * s[1];
    c[k][3] = gr * s[2];
    c[k][4] = gr * s[3];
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
          add_row<Access>(table[row], acc);
          row = h;
          for (int o = 0; o < kParamCount; ++o) acc[o] = cf[k][o];
        } else {
          for (int o = 0; o < kParamCount; ++o) acc[o] += cf[k][o];
        }
      }
      add_row<Access>(table[row], acc);
    }
  }
}

template void TraceQueue::apply<PlainAccess>(ParamRow*, double, double, double) const;
template void TraceQueue::apply<SharedAccess>(ParamRow*, double, double, double) const;
template void TraceQueue::apply_reference<PlainAccess>(ParamRow*, double, double, double) const;

template <class Access>
Agent<Access>::Agent(const TileCoder& coder, ParamRow* table, const AgentOptions& options, std::uint64_t seed)
    : coder_(coder),
      table_(table),
      options_(options),
      thrust_(thrust_bounds()),
      rcs_(rcs_bounds()),
      rng_(seed),
      queue_(coder.layout(), coder.weights()),
      current_(coder.active()),
      next_(coder.active()) {}

template <class Access>
std::array<double, kParamCount> Agent<Access>::values(const std::uint32_t* indices) const {
  return fw::linear_outputs<kParamCount>(coder_.layout(), coder_.weights(), indices, [this](std::uint32_t h) {
    // Written out, not looped: with atomic loads gcc keeps a loop's array in memory and reads it
    // back with wider loads than it stored, which stalls store forwarding (2.5x slower).
    const ParamRow& row = table_[h];
    return std::array<double, kParamCount>{Access::load(row.p[0]), Access::load(row.p[1]), Access::load(row.p[2]),
                                           Access::load(row.p[3]), Access::load(row.p[4])};
  });
}

template <class Access>
void Agent<Access>::prefetch(const std::uint32_t* indices) const {
  for (std::uint32_t j = 0; j < coder_.active(); ++j) __builtin_prefetch(table_ + indices[j]);
}

template <class Access>
typename Agent<Access>::Draw Agent<Access>::draw(const std::uint32_t* indices) {
  const auto v = values(indices);
  Draw d;
  d.values = v;
  d.thrust = actor_state(thrust_, v[kThrustMu], v[kThrustS]);
  d.rcs = actor_state(rcs_, v[kRcsMu], v[kRcsS]);
  // One uniform per action dimension, thrust first: the random stream does not depend on the values.
  const double u_thrust = rng_.uniform_open();
  const double u_rcs = rng_.uniform_open();
  d.a_thrust = fw::TruncatedNormal<LibmMath>(d.thrust.mu, d.thrust.sigma, thrust_.a_min, thrust_.a_max,
                                             options_.truncated).sample(u_thrust);
  d.a_rcs = fw::TruncatedNormal<LibmMath>(d.rcs.mu, d.rcs.sigma, rcs_.a_min, rcs_.a_max, options_.truncated)
                .sample(u_rcs);
  return d;
}

template <class Access>
EpisodeRecord Agent<Access>::run_episode(sim::Episode& env) {
  EpisodeRecord rec;
  queue_.clear();
  coder_.encode(env.reset(rng_.next()), current_.data());
  Draw act = draw(current_.data());  // the first decision only stores features and samples
  const double gamma = coder_.layout().config.gamma;
  while (true) {
    const sim::StepResult r = env.step(sim::Action{act.a_thrust, act.a_rcs});
    ++rec.decisions;
    rec.ret += r.reward;
    rec.peak_impact = std::max(rec.peak_impact, r.info.impact);
    rec.final_x = r.info.x;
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
    const auto here = std::is_same_v<Access, PlainAccess> ? act.values : values(current_.data());

    // Actors at the state where the action was taken (their step needs delta, their features not).
    const ActorState st_t = actor_state(thrust_, here[kThrustMu], here[kThrustS]);
    const ActorState st_r = actor_state(rcs_, here[kRcsMu], here[kRcsS]);
    const ActorGradient gt = actor_gradient(thrust_, st_t, act.a_thrust, options_.truncated);
    const ActorGradient gr = actor_gradient(rcs_, st_r, act.a_rcs, options_.truncated);
    queue_.push(current_.data(), {gt.dlog_dmu, gt.dlog_ds, gr.dlog_dmu, gr.dlog_ds});

    // Critic: TD error with the weights before this update; V(terminal) = 0.
    const double v_next = terminal ? 0.0 : values(next_.data())[kCritic];
    const double delta = r.reward + gamma * v_next - here[kCritic];
    queue_.template apply<Access>(table_, options_.alpha_v * delta, options_.alpha_u * gt.variance * delta,
                                  options_.alpha_u * gr.variance * delta);
    ++decisions_;

    std::swap(current_, next_);
    act = draw(current_.data());  // at a terminal state the action is drawn and discarded
    if (terminal) break;
  }
  rec.outcome = env.outcome();
  rec.fuel = env.fuel();
  return rec;
}

template class Agent<PlainAccess>;
template class Agent<SharedAccess>;

sim::Action greedy_action(const TileCoder& coder, const ParamRow* table, const sim::Observation& world) {
  const bool mirrored = world[fw::kX] < 0.0;
  sim::Observation obs = world;
  if (mirrored) {
    for (int v : {fw::kX, fw::kVx, fw::kTheta, fw::kOmega}) obs[static_cast<std::size_t>(v)] = -obs[static_cast<std::size_t>(v)];
  }
  std::vector<std::uint32_t> idx(coder.active());
  coder.encode(obs, idx.data());
  const auto mu = fw::linear_outputs<2>(coder.layout(), coder.weights(), idx.data(), [table](std::uint32_t h) {
    return std::array<double, 2>{table[h].p[kThrustMu], table[h].p[kRcsMu]};
  });
  const ActorBounds t = thrust_bounds(), r = rcs_bounds();
  const double thrust = std::clamp(mu[0], t.a_min, t.a_max);
  const double rcs = std::clamp(mu[1], r.a_min, r.a_max);
  return {thrust, mirrored ? -rcs : rcs};
}

}  // namespace lander::learn
