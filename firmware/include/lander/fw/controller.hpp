// The frozen controller (SPEC 6): a validated policy blob plus the tile coder, for one compile-time
// configuration. step() mirrors, encodes, reads the two mu tables and returns (thrust, rcs): greedy
// (the truncated normal's mode, clamp(mu)) or, optionally, sampled with the project's generator.
// No heap, no exceptions, no virtual calls, bounded loops, the same work for every input.
#pragma once
#include <cstdint>
#include <type_traits>

#include "lander/fw/blob.hpp"
#include "lander/fw/rng.hpp"
#include "lander/fw/samplers.hpp"
#include "lander/fw/tile_coder.hpp"

namespace lander::fw {

// The paper's configuration as a controller configuration type (Config::value).
struct PaperConfig {
  static constexpr TileCoderConfig value = kPaperConfig;
};

// Status bits of a command: the encoder's (non-finite / out-of-range input), not-loaded, and a
// policy whose command came out non-finite for a valid input (only arithmetic at the edge of
// double's range, in a blob with extreme bounds, could do that; it is held like a bad input).
enum ControlStatus : std::uint8_t {
  kControlOk = 0,
  kControlNonFinite = kEncodeNonFinite,
  kControlOutOfRange = kEncodeOutOfRange,
  kControlNotLoaded = 4,
  kControlNonFiniteCommand = 8,
};

struct Command {
  double thrust = 0.0;
  double rcs = 0.0;
  std::uint8_t status = kControlOk;  // non-zero: the command is the fallback, not the policy's
};

// Before any valid command, a fault yields this: zero torque, and lunar gravity's worth of thrust
// (a level lander hovers). Afterwards a fault holds the last valid command (zero-order hold, as if
// the faulty sample had not arrived). Both are finite and inside the action bounds (a loaded
// controller clamps the fallback into its blob's bounds).
inline constexpr Command kInitialFallback{1.622, 0.0, kControlOk};

// Where a controller's tile-coder layout comes from. Static: a compile-time configuration type
// (Config::value), the firmware case: capacities are constants and a blob for any other
// configuration is refused. Adopted: the loaded blob's own configuration (host tools flying
// policies of any configuration; the caller's index buffer must hold kMaxAdoptedActive entries).
template <class Config>
struct StaticLayout {
  static constexpr Layout kLayout = make_layout(Config::value);
  static_assert(kLayout.ok(), "the controller's tile-coder configuration is invalid");
  static constexpr std::uint64_t kFingerprint = config_fingerprint(Config::value);
  static constexpr std::uint32_t kCapacity = kLayout.active;
  static constexpr const Layout& layout() { return kLayout; }
  static constexpr bool adopt(const PolicyView& view) {
    return view.fingerprint == kFingerprint && same_config(view.config, Config::value);
  }
};

// Every subset of the six variables with 32 offsets each is far beyond any real configuration;
// the adopted layout's capacity is what the paper's variables allow with every subset size.
inline constexpr std::uint32_t kMaxAdoptedActive = 3 * 3 * 5 * 5 * 9 * 5;

class AdoptedLayout {
 public:
  static constexpr std::uint32_t kCapacity = kMaxAdoptedActive;
  const Layout& layout() const { return layout_; }
  bool adopt(const PolicyView& view) {
    layout_ = make_layout(view.config);
    return layout_.ok() && layout_.active <= kCapacity;
  }

 private:
  Layout layout_{};
};

template <class LayoutSource>
class BasicController {
 public:
  static constexpr std::uint32_t kCapacity = LayoutSource::kCapacity;
  enum class Mode : std::uint8_t { greedy, stochastic };

  // The memory the controller works in, given by the caller (static storage on a target). Its type
  // carries the capacity, so a buffer too short for the layout does not compile.
  struct Workspace {
    std::uint32_t indices[kCapacity];
  };

  // A non-finite fallback is replaced by kInitialFallback: no path may return a non-finite command.
  explicit BasicController(Workspace& workspace, Command fallback = kInitialFallback)
      : indices_(workspace.indices), fallback_(finite_or_initial(fallback)), last_(fallback_) {}
  // A copy would share the workspace and the blob binding with its original: not allowed.
  BasicController(const BasicController&) = delete;
  BasicController& operator=(const BasicController&) = delete;

  // Validates the blob and binds to it (the bytes must outlive the controller). Stochastic mode needs
  // the sigma tables. On error the controller stays unloaded and step() returns the fallback.
  BlobError load(const std::uint8_t* blob, std::size_t size, Mode mode = Mode::greedy, std::uint64_t seed = 0) {
    loaded_ = false;
    // Fused multiply-adds would give other commands than the learner's, silently: refuse to fly.
    if (!math::multiply_add_unfused()) return BlobError::fused_multiply_add;
    PolicyView view;
    const BlobError e = read_blob(blob, size, view);
    if (e != BlobError::ok) return e;
    if (!source_.adopt(view)) return BlobError::config_mismatch;
    const TableType type = view.tables[kThrustMu].type;
    if (view.tables[kRcsMu].type != type) return BlobError::bad_table;
    if (view.has_sigma() && (view.tables[kThrustS].type != type || view.tables[kRcsS].type != type)) {
      return BlobError::bad_table;
    }
    if (mode == Mode::stochastic && !view.has_sigma()) return BlobError::missing_table;
    view_ = view;
    weights_ = family_weights(source_.layout());
    mode_ = mode;
    rng_.reseed(seed);
    // Clamped into this blob's bounds: 1.622 and 0 lie inside the paper's, not necessarily another's.
    last_ = Command{clamp(fallback_.thrust, view_.thrust.a_min, view_.thrust.a_max),
                    clamp(fallback_.rcs, view_.rcs.a_min, view_.rcs.a_max), kControlOk};
    loaded_ = true;
    return BlobError::ok;
  }

  bool loaded() const { return loaded_; }
  const PolicyView& policy() const { return view_; }
  const Layout& layout() const { return source_.layout(); }
  Mode mode() const { return mode_; }

  // One control decision from the world-frame observation (x, y, vx, vy, theta, omega).
  Command step(const Observation& world) {
    if (!loaded_) return {fallback_.thrust, fallback_.rcs, kControlNotLoaded};
    // Mirror to x >= 0 (SPEC 2): negate x, vx, theta, omega; the RCS command is negated back.
    const bool mirrored = world[kX] < 0.0;
    const double sign = math::select(mirrored, -1.0, 1.0);
    const Observation obs{sign * world[kX], world[kY], sign * world[kVx], world[kVy], sign * world[kTheta],
                          sign * world[kOmega]};
    const std::uint8_t status = encode(source_.layout(), obs, indices_);
    const auto mu = outputs(kThrustMu, kRcsMu);
    double thrust = clamp(mu[0], view_.thrust.a_min, view_.thrust.a_max);
    double rcs = clamp(mu[1], view_.rcs.a_min, view_.rcs.a_max);
    if (mode_ == Mode::stochastic) {
      const auto s = outputs(kThrustS, kRcsS);
      thrust = sample(view_.thrust, mu[0], s[0]);
      rcs = sample(view_.rcs, mu[1], s[1]);
    }
    // A fault holds the last command: a bad input, or (defence in depth) a non-finite result, which
    // must never reach the actuators or last_. Doubles chosen by math::select, not ?:, which
    // compiles to a branch where double comparisons are library calls (Cortex-M4F).
    const bool thrust_finite = math::is_finite(thrust), rcs_finite = math::is_finite(rcs);
    const auto fault = static_cast<std::uint8_t>(status | !(thrust_finite & rcs_finite) * kControlNonFiniteCommand);
    const bool ok = fault == kControlOk;
    const Command out{math::select(ok, thrust, last_.thrust), math::select(ok, sign * rcs, last_.rcs),
                      fault};  // kControlOk is kEncodeOk
    last_ = Command{out.thrust, out.rcs, kControlOk};
    return out;
  }

 private:
  // The two linear outputs of a pair of tables at the last encoded state (the indices step() just wrote;
  // the sigma tables only when the blob has them), in the project's one
  // summation order (fw::linear_outputs), so that an f32 blob reproduces the learner bit for bit.
  std::array<double, 2> outputs(TableId a, TableId b) const {
    const Layout& L = source_.layout();
    const TableView& ta = view_.tables[a];
    const TableView& tb = view_.tables[b];
    if (ta.type == TableType::f32) {
      return linear_outputs<2>(L, weights_, indices_, [&ta, &tb](std::uint32_t h) {
        return std::array<double, 2>{static_cast<double>(ta.f32(h)), static_cast<double>(tb.f32(h))};
      });
    }
    // i16: exact integer sums per family (64-bit: no family overflows), then weight and scale.
    double total[2] = {0.0, 0.0};
    for (std::int32_t fi = 0; fi < L.family_count; ++fi) {
      const FamilyLayout& f = L.families[static_cast<std::size_t>(fi)];
      const std::uint32_t* idx = indices_ + f.first_feature;
      Accumulator acc[2] = {0, 0};
#pragma GCC unroll 4
      for (std::uint32_t t = 0; t < f.tilings; ++t) {
        acc[0] += ta.i16(idx[t]);
        acc[1] += tb.i16(idx[t]);
      }
      const double w = weights_.weight[static_cast<std::size_t>(fi)];
      total[0] += w * static_cast<double>(acc[0]);
      total[1] += w * static_cast<double>(acc[1]);
    }
    return {total[0] * ta.scale, total[1] * tb.scale};
  }

  // 32-bit sums suffice when no family can exceed 2^31 / 32768 tilings (the paper's largest has 2,048).
  static constexpr bool kNarrow = requires { LayoutSource::kLayout; };
  static constexpr bool narrow_enough() {
    if constexpr (kNarrow) return max_family_tilings(LayoutSource::kLayout) * 32768ULL < (1ULL << 31);
    return false;
  }
  using Accumulator = std::conditional_t<narrow_enough(), std::int32_t, std::int64_t>;

  static double clamp(double v, double lo, double hi) { return math::select(v < lo, lo, math::select(v > hi, hi, v)); }
  static constexpr Command finite_or_initial(Command c) {
    return math::is_finite(c.thrust) && math::is_finite(c.rcs) ? Command{c.thrust, c.rcs, kControlOk} : kInitialFallback;
  }

  // A draw from the policy: sigma from its logistic, mu clamped to 3 sigma beyond the bounds. Not
  // inlined: the sampler's registers would otherwise cost the greedy path spills (M7: +74 a step).
  [[gnu::noinline]] double sample(const ActionBounds& b, double mu_linear, double s_linear) {
    // Clamped into [sigma_min, sigma_max]: the rounded formula can land one ulp above sigma_max, and
    // with sigma_max near DBL_MAX on infinity (the draw would then be inf * 0).
    const double sigma = clamp(b.sigma_min + (b.sigma_max - b.sigma_min) / (1.0 + math::exp(-s_linear)),
                               b.sigma_min, b.sigma_max);
    const double mu = clamp(mu_linear, b.a_min - 3.0 * sigma, b.a_max + 3.0 * sigma);
    const double a =
        TruncatedNormal<math::Portable>(mu, sigma, b.a_min, b.a_max, view_.truncated()).sample(rng_.uniform_open());
    return clamp(a, b.a_min, b.a_max);  // untruncated policies are clipped, as the simulator does
  }

  LayoutSource source_{};
  std::uint32_t* indices_;
  PolicyView view_{};
  FamilyWeights weights_{};
  Mode mode_ = Mode::greedy;
  Rng rng_{0};
  Command fallback_;
  Command last_;
  bool loaded_ = false;
};

// The firmware controller for one compile-time configuration, with its own fixed workspace type.
template <class Config>
class Controller : public BasicController<StaticLayout<Config>> {
 public:
  using Base = BasicController<StaticLayout<Config>>;
  static constexpr const Layout& kLayout = StaticLayout<Config>::kLayout;
  static constexpr std::uint64_t kFingerprint = StaticLayout<Config>::kFingerprint;
  static constexpr std::uint32_t kActive = kLayout.active;
  using Workspace = typename Base::Workspace;  // kActive indices
  using Base::Base;
};

// Host tools: flies a blob of any configuration (its Workspace holds kMaxAdoptedActive indices,
// 40,500 bytes).
using AdoptingController = BasicController<AdoptedLayout>;

// The 2 Hz / 20 Hz schedule: called on every 20 Hz tick, it runs the controller on every Divider-th
// tick (the first included) and holds that command in between. No clock: the tick count is the time.
template <class Ctrl, std::uint32_t Divider = 10>
class Schedule {
  static_assert(Divider >= 1, "the controller runs on every Divider-th tick");

 public:
  explicit Schedule(Ctrl& controller) : controller_(controller) {}
  // obs is read only on decision ticks.
  Command tick(const Observation& obs) {
    if (ticks_ % Divider == 0) held_ = controller_.step(obs);
    ++ticks_;
    return held_;
  }
  bool decision_due() const { return ticks_ % Divider == 0; }
  std::uint64_t ticks() const { return ticks_; }
  void reset() { ticks_ = 0; }

 private:
  Ctrl& controller_;
  Command held_{};
  std::uint64_t ticks_ = 0;
};

}  // namespace lander::fw
