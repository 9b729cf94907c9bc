#include "lander/learn/golden.hpp"

#include <algorithm>
#include <cinttypes>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <stdexcept>
#include <vector>

#include "lander/fw/arith_check.hpp"
#include "lander/fw/rng.hpp"
#include "lander/learn/coder.hpp"
#include "lander/sim/episode.hpp"

namespace lander::learn {

void Digest::bytes(const void* data, std::size_t n) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < n; ++i) fnv_.byte(p[i]);
}

std::string Digest::hex() const {
  char buf[20];
  std::snprintf(buf, sizeof buf, "%016" PRIx64, fnv_.h);
  return buf;
}

std::string hex_double(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%a", v);
  return buf;
}

double parse_hex_double(std::string_view text) {
  const std::string s(text);
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (end == s.c_str() || *end != '\0') throw std::invalid_argument("not a number: " + s);
  return v;
}

std::vector<fw::Observation> golden_tile_states() {
  std::vector<fw::Observation> out;
  fw::Rng rng(20121);
  for (int i = 0; i < 200; ++i) {  // ordinary states, many beyond the clamp ranges
    out.push_back({rng.uniform(-5.0, 40.0), rng.uniform(-2.0, 25.0), rng.uniform(-10.0, 10.0),
                   rng.uniform(-10.0, 10.0), rng.uniform(-10.0, 10.0), rng.uniform(-2.5, 2.5)});
  }
  const double pi = fw::math::kPi;
  for (double x : {0.0, -0.0, 2.5, 5.0, 7.5, 29.999999995, 30.0 - 1e-8, 30.0, 1e9})
    out.push_back({x, 10.0, 0.5, -0.5, 0.1, 0.0});
  for (double y : {0.0, 5.0, 19.99999999, 20.0, -3.0})
    out.push_back({12.0, y, 0.5, -0.5, 0.1, 0.0});
  for (double v : {-8.0, -8.0 + 1e-8, -0.0, 0.0, 0.5, 1.0, 2.0, 8.0 - 1e-8, 8.0, 1e6})
    out.push_back({12.0, 10.0, v, -v, 0.1, 0.0});
  for (int k = -24; k <= 24; ++k) out.push_back({12.0, 10.0, 0.5, -0.5, k * pi / 8, 0.0});
  for (double t : {2 * pi, -2 * pi, 1e6, -1e6, 1e9, 0x1.0p31 * pi, -0.0})
    out.push_back({12.0, 10.0, 0.5, -0.5, t, 0.0});
  for (double w : {-pi / 2, pi / 2, pi / 6, -pi / 6, 1e3, -1e3})
    out.push_back({12.0, 10.0, 0.5, -0.5, 0.1, w});
  const double bad[] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                        -std::numeric_limits<double>::infinity(), 1e300, -1e300,
                        std::numeric_limits<double>::denorm_min()};
  for (double b : bad) {
    for (int v = 0; v < fw::kVariables; ++v) {
      fw::Observation o{12.0, 10.0, 0.5, -0.5, 0.1, 0.05};
      o[static_cast<std::size_t>(v)] = b;
      out.push_back(o);
    }
  }
  return out;
}

std::string golden_tiles() {
  const TileCoder coder(fw::kPaperConfig);
  std::vector<std::uint32_t> idx(coder.active());
  std::string text = "# lander golden tiles: x y vx vy theta omega (hex) | status | FNV-1a of the hashed indices\n";
  for (const fw::Observation& o : golden_tile_states()) {
    const std::uint8_t status = coder.encode(o, idx.data());
    Digest d;
    for (std::uint32_t i : idx) d.u32(i);
    for (double v : o) text += hex_double(v) + " ";
    text += "| " + std::to_string(status) + " | " + d.hex() + "\n";
  }
  text += "weights";
  for (std::int32_t f = 0; f < coder.layout().family_count; ++f) text += " " + hex_double(coder.weights().weight[static_cast<std::size_t>(f)]);
  text += "\nweight_sum " + hex_double(coder.weights().sum) + "\n";
  return text;
}

std::string golden_sim() {
  using namespace sim;
  std::string text = "# lander golden sim: seed decisions outcome | FNV-1a of every decision's observation and reward\n";
  for (std::uint64_t seed = 1; seed <= 24; ++seed) {
    Episode ep(seed % 2 ? Variant::original : Variant::strict);
    Observation o = ep.reset(seed);
    Digest d;
    for (double v : o) d.f64(v);
    StepResult r;
    do {
      // A fixed descent-rate and attitude law: crude, so the set holds landings, crashes and misses.
      const double target_vy = -(0.08 * o[fw::kY] + 0.4) - (seed % 3 == 0 ? 2.6 : 0.0);
      const double thrust = std::clamp(constants::kGravity + 1.5 * (target_vy - o[fw::kVy]), 0.0, constants::kThrustMax);
      const double rcs = std::clamp(-0.35 * (o[fw::kTheta] - 0.04 * o[fw::kVx]) - 1.1 * o[fw::kOmega], -constants::kRcsMax,
                                    constants::kRcsMax);
      r = ep.step(Action{thrust, rcs});
      o = r.observation;
      for (double v : o) d.f64(v);
      d.f64(r.reward);
    } while (!r.done());
    text += std::to_string(seed) + " " + std::to_string(ep.decisions()) + " " + std::string(to_string(ep.outcome())) +
            " | " + d.hex() + "\n";
  }
  return text;
}

std::string golden_arith() {
  namespace ac = fw::arith_check;
  std::uint64_t d[ac::kGroups];
  ac::digests(ac::kPlatformOps, d);
  std::string out = "# fw::arith_check: group, FNV-1a 64 digest of its " + std::to_string(ac::kCasesPerGroup) +
                    " cases (IEEE 754 double, round to nearest even)\n";
  for (int g = 0; g < ac::kGroups; ++g) {
    char name[16], line[48];
    std::snprintf(line, sizeof line, "%s %016" PRIx64 "\n", ac::group_name(g, name), d[g]);
    out += line;
  }
  return out;
}

}  // namespace lander::learn
