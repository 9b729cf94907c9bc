// The policy blob and the frozen controller (SPEC 6): round trips, every error value, every byte
// change detected, greedy equivalence with the learner, i16 bounds, faults, the 2 Hz schedule.
#include <catch2/catch.hpp>
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <type_traits>
#include <vector>

#include "lander/fw/controller.hpp"
#include "lander/fw/crc32.hpp"
#include "blob_edit.hpp"
#include "lander/learn/blob_writer.hpp"
#include "lander/learn/flight.hpp"
#include "lander/learn/trainer.hpp"

using namespace lander;
using namespace lander::learn;
using fw::BlobError;

namespace {

// A small configuration (2^8 rows) so that blobs are a few KiB and byte-by-byte sweeps are quick.
fw::TileCoderConfig small_config() {
  fw::TileCoderConfig c = fw::kPaperConfig;
  c.hash_bits = 8;
  return c;
}
struct SmallConfig {
  static constexpr fw::TileCoderConfig value = [] {
    fw::TileCoderConfig c = fw::kPaperConfig;
    c.hash_bits = 8;
    return c;
  }();
};

// A table with varied, f32-representable weights (so an f32 blob holds them exactly).
ParameterTable random_table(const TileCoder& coder, std::uint64_t seed, bool f32_exact = true) {
  ParameterTable t(coder.layout().table_size, coder.weights().sum, AgentOptions{});
  fw::Rng rng(seed);
  for (std::uint32_t i = 0; i < t.size(); ++i) {
    for (int o = 0; o < kParamCount; ++o) {
      double v = rng.uniform(-0.2, 0.5);
      if (f32_exact) v = static_cast<double>(static_cast<float>(v));
      t.data()[i].p[o] = v;
    }
  }
  return t;
}

using test::check;
using test::poke;
using test::reseal;

fw::Observation random_state(fw::Rng& rng) {
  return {rng.uniform(-35, 35), rng.uniform(-1, 22), rng.uniform(-9, 9), rng.uniform(-9, 9), rng.uniform(-4, 4),
          rng.uniform(-2, 2)};
}

}  // namespace

TEST_CASE("blob round trip: f32 and i16") {
  const TileCoder coder(small_config());
  const ParameterTable table = random_table(coder, 1);
  for (bool sigma : {false, true}) {
    const auto blob = make_blob(small_config(), table, true, {Dtype::f32, sigma});
    fw::PolicyView v;
    REQUIRE(fw::read_blob(blob.data(), blob.size(), v) == BlobError::ok);
    CHECK(fw::same_config(v.config, small_config()));
    CHECK(v.fingerprint == fw::config_fingerprint(small_config()));
    CHECK(v.truncated());
    CHECK(v.has_sigma() == sigma);
    CHECK(v.thrust.a_max == thrust_bounds().a_max);
    CHECK(v.rcs.sigma_min == rcs_bounds().sigma_min);
    for (std::uint32_t i = 0; i < table.size(); ++i) {
      REQUIRE(v.tables[fw::kThrustMu].f32(i) == static_cast<float>(table.data()[i].p[kThrustMu]));
      REQUIRE(v.tables[fw::kRcsMu].f32(i) == static_cast<float>(table.data()[i].p[kRcsMu]));
      if (sigma) REQUIRE(v.tables[fw::kRcsS].f32(i) == static_cast<float>(table.data()[i].p[kRcsS]));
    }
  }
  const auto q = make_blob(small_config(), table, false, {Dtype::i16, false});
  fw::PolicyView v;
  REQUIRE(fw::read_blob(q.data(), q.size(), v) == BlobError::ok);
  CHECK(!v.truncated());
  const double scale = v.tables[fw::kThrustMu].scale;
  CHECK(scale == i16_scale(table.data(), table.size(), kThrustMu));
  for (std::uint32_t i = 0; i < table.size(); ++i) {
    REQUIRE(std::abs(v.tables[fw::kThrustMu].value(i) - table.data()[i].p[kThrustMu]) <= 0.5 * scale * (1 + 1e-12));
  }
}

TEST_CASE("every single-byte change anywhere in a blob is detected") {
  const TileCoder coder(small_config());
  const auto blob = make_blob(small_config(), random_table(coder, 2), true, {Dtype::f32, true});
  REQUIRE(blob.size() < 16384);
  std::vector<std::uint8_t> b = blob;
  for (std::size_t i = 0; i < b.size(); ++i) {
    for (std::uint8_t x : {std::uint8_t{0x01}, std::uint8_t{0x80}, std::uint8_t{0xFF}}) {
      b[i] ^= x;
      const BlobError e = check(b);
      INFO("byte " << i << " xor " << int(x));
      REQUIRE(e != BlobError::ok);
      b[i] ^= x;
    }
  }
  REQUIRE(check(b) == BlobError::ok);
}

TEST_CASE("each blob error value") {
  using namespace fw::blob_layout;
  const TileCoder coder(small_config());
  const ParameterTable table = random_table(coder, 3);
  const auto good = make_blob(small_config(), table, true, {Dtype::f32, false});
  REQUIRE(check(good) == BlobError::ok);
  auto b = good;

  CHECK(fw::read_blob(nullptr, 0, *std::make_unique<fw::PolicyView>()) == BlobError::truncated);
  CHECK(check(std::vector<std::uint8_t>(good.begin(), good.begin() + 100)) == BlobError::truncated);
  CHECK(check(std::vector<std::uint8_t>(good.begin(), good.end() - 1)) == BlobError::truncated);
  b = good;
  b.push_back(0);
  CHECK(check(b) == BlobError::bad_size);
  b = good;
  b[0] = 'X';
  CHECK(check(b) == BlobError::bad_magic);
  b = good;
  poke<std::uint16_t>(b, kVersion, 2);
  CHECK(check(b) == BlobError::unsupported_version);
  b = good;
  poke<std::uint32_t>(b, kByteOrder, 0x04030201u);
  CHECK(check(b) == BlobError::wrong_byte_order);
  b = good;
  b[b.size() / 2] ^= 1;
  CHECK(check(b) == BlobError::crc_mismatch);
  b = good;
  poke<double>(b, kLambda, 1.5);  // invalid configuration (and no longer its fingerprint)
  reseal(b);
  CHECK(check(b) == BlobError::bad_config);
  b = good;
  poke<std::uint64_t>(b, kFingerprint, 12345);
  reseal(b);
  CHECK(check(b) == BlobError::bad_config);
  b = good;
  poke<double>(b, kThrustBounds + 8, -1.0);  // a_max below a_min
  reseal(b);
  CHECK(check(b) == BlobError::bad_bounds);
  b = good;
  poke<double>(b, kRcsBounds + 16, std::numeric_limits<double>::quiet_NaN());
  reseal(b);
  CHECK(check(b) == BlobError::bad_bounds);
  b = good;
  b[fw::kBlobHeaderBytes + kEntryName] = 'X';  // unknown table name
  reseal(b);
  CHECK(check(b) == BlobError::bad_table);
  b = good;
  poke<std::uint32_t>(b, fw::kBlobHeaderBytes + kEntryType, 7);
  reseal(b);
  CHECK(check(b) == BlobError::bad_table);
  b = good;
  std::memcpy(b.data() + fw::kBlobHeaderBytes + fw::kBlobDirectoryEntryBytes, "thrust_mu\0\0\0\0\0\0\0", 16);  // repeat
  reseal(b);
  CHECK(check(b) == BlobError::bad_table);
  b = good;
  poke<std::uint32_t>(b, fw::kBlobHeaderBytes + kEntryOffset, 0xFFFFFFC0u);  // beyond the payload
  reseal(b);
  CHECK(check(b) == BlobError::bad_size);
  b = good;
  std::memcpy(b.data() + fw::kBlobHeaderBytes + fw::kBlobDirectoryEntryBytes, "thrust_s\0\0\0\0\0\0\0\0", 16);
  reseal(b);
  CHECK(check(b) == BlobError::missing_table);  // no rcs_mu, and one sigma table alone
  b = good;
  poke<double>(b, fw::kBlobHeaderBytes + kEntryScale, 2.0);  // f32 tables have scale 1
  reseal(b);
  CHECK(check(b) == BlobError::scale_out_of_range);
  auto q = make_blob(small_config(), table, true, {Dtype::i16, false});
  poke<double>(q, fw::kBlobHeaderBytes + kEntryScale, -1.0);
  reseal(q);
  CHECK(check(q) == BlobError::scale_out_of_range);
  poke<double>(q, fw::kBlobHeaderBytes + kEntryScale, std::numeric_limits<double>::infinity());
  reseal(q);
  CHECK(check(q) == BlobError::scale_out_of_range);
  b = good;
  const std::uint32_t first_table = [&] {
    std::uint32_t o;
    std::memcpy(&o, b.data() + fw::kBlobHeaderBytes + kEntryOffset, 4);
    return o;
  }();
  poke<float>(b, first_table + 4 * 17, std::numeric_limits<float>::infinity());
  reseal(b);
  CHECK(check(b) == BlobError::non_finite_weight);

  // A big-endian writer's blob: its version reads as 0x0100, yet the byte order is what is wrong.
  b = good;
  poke<std::uint16_t>(b, kVersion, 0x0100);
  poke<std::uint32_t>(b, kByteOrder, 0x04030201u);
  CHECK(check(b) == BlobError::wrong_byte_order);
  // The controller negates the RCS command for x < 0: an asymmetric range would be left.
  b = good;
  poke<double>(b, kRcsBounds, -0.1);
  reseal(b);
  CHECK(check(b) == BlobError::bad_bounds);
  // Bytes the format fixes at zero: a variable's padding, a directory entry's two reserved fields,
  // the gap between the directory and the payload.
  b = good;
  b[kVariableSpecs + 3 * kVariableBytes + 35] = 1;
  reseal(b);
  CHECK(check(b) == BlobError::bad_config);
  for (std::uint32_t at : {kEntryType + 4, kEntryBytes + 4, fw::kBlobDirectoryEntryBytes - 1}) {
    b = good;
    b[fw::kBlobHeaderBytes + fw::kBlobDirectoryEntryBytes + at] = 0x80;
    reseal(b);
    CHECK(check(b) == BlobError::bad_table);
  }
  const std::uint32_t payload = [&] {
    std::uint32_t o;
    std::memcpy(&o, good.data() + kPayloadOffset, 4);
    return o;
  }();
  const std::uint32_t count = [&] {
    std::uint32_t n;
    std::memcpy(&n, good.data() + kTableCount, 4);
    return n;
  }();
  REQUIRE(fw::kBlobHeaderBytes + count * fw::kBlobDirectoryEntryBytes < payload);
  b = good;
  b[payload - 1] = 1;
  reseal(b);
  CHECK(check(b) == BlobError::bad_size);
  // Two directory entries pointing at the same bytes.
  b = good;
  poke<std::uint32_t>(b, fw::kBlobHeaderBytes + fw::kBlobDirectoryEntryBytes + kEntryOffset, first_table);
  reseal(b);
  CHECK(check(b) == BlobError::bad_size);
  // A tile coder whose 4-D tilings have 2^64 tiles each (a wrapped count once let it through).
  b = good;
  REQUIRE(fw::validate(test::widen_to_overflowing_tiles(b, small_config())) == fw::ConfigError::ok);
  CHECK(check(b) == BlobError::bad_config);

  // Controller-level errors: another configuration, stochastic mode without sigma, not loaded.
  static fw::Controller<fw::PaperConfig>::Workspace ws;
  fw::Controller<fw::PaperConfig> paper(ws);
  CHECK(paper.load(good.data(), good.size()) == BlobError::config_mismatch);
  const fw::Command c = paper.step({1, 2, 3, 4, 5, 6});
  CHECK(c.status == fw::kControlNotLoaded);
  CHECK(std::isfinite(c.thrust));
  static fw::Controller<SmallConfig>::Workspace sws;
  fw::Controller<SmallConfig> small(sws);
  CHECK(small.load(good.data(), good.size(), fw::Controller<SmallConfig>::Mode::stochastic) == BlobError::missing_table);
  CHECK(small.load(good.data(), good.size()) == BlobError::ok);
  for (int e = 0; e <= static_cast<int>(BlobError::fused_multiply_add); ++e) {
    CHECK(std::strlen(fw::to_string(static_cast<BlobError>(e))) > 1);
    CHECK(std::string(fw::to_string(static_cast<BlobError>(e))) != "unknown error");
  }
  // This build rounds a * b + c twice (-ffp-contract=off); tests/unsafe_math checks the refusal.
  CHECK(fw::math::multiply_add_unfused());
}

TEST_CASE("the controller refuses weight tables of mixed element types, which the reader accepts") {
  using namespace fw::blob_layout;
  const TileCoder coder(small_config());
  const ParameterTable table = random_table(coder, 3);
  for (const bool with_sigma : {false, true}) {
    INFO("with_sigma " << with_sigma);
    const auto f32 = make_blob(small_config(), table, true, {Dtype::f32, with_sigma});
    const auto i16 = make_blob(small_config(), table, true, {Dtype::i16, with_sigma});
    static fw::Controller<SmallConfig>::Workspace ws;
    fw::Controller<SmallConfig> ctrl(ws);
    REQUIRE(ctrl.load(f32.data(), f32.size()) == BlobError::ok);
    // Table `id` of the f32 blob replaced by the i16 blob's (its directory entry's type, scale and
    // length, and its bytes in the f32 table's place, the rest of that place zero): a valid blob.
    const auto with_i16_table = [&](std::uint32_t id) {
      auto b = f32;
      const std::size_t e = fw::kBlobHeaderBytes + id * fw::kBlobDirectoryEntryBytes;
      std::uint32_t at = 0, from = 0, bytes = 0, old_bytes = 0;
      std::memcpy(&at, &f32[e + kEntryOffset], 4);
      std::memcpy(&old_bytes, &f32[e + kEntryBytes], 4);
      std::memcpy(&from, &i16[e + kEntryOffset], 4);
      std::memcpy(&bytes, &i16[e + kEntryBytes], 4);
      std::memcpy(&b[e + kEntryType], &i16[e + kEntryType], kEntryOffset - kEntryType);  // type, scale
      std::memcpy(&b[e + kEntryBytes], &bytes, 4);
      std::memcpy(&b[at], &i16[from], bytes);
      std::fill(b.begin() + at + bytes, b.begin() + at + old_bytes, std::uint8_t{0});
      reseal(b);
      return b;
    };
    // The last table cannot shrink (the payload ends with it), so the first one of each pair is the
    // i16 one.
    std::vector<std::uint32_t> ids{fw::kThrustMu};
    if (with_sigma) ids.push_back(fw::kThrustS);
    for (const std::uint32_t id : ids) {
      INFO("i16 table " << fw::kTableNames[id]);
      const auto b = with_i16_table(id);
      REQUIRE(check(b) == BlobError::ok);
      CHECK(ctrl.load(b.data(), b.size()) == BlobError::bad_table);
    }
  }
}

TEST_CASE("the controller's greedy action equals the learner's, bit for bit") {
  const TileCoder coder(small_config());
  const ParameterTable table = random_table(coder, 4);  // f32-representable weights
  const auto blob = make_blob(small_config(), table, true, {Dtype::f32, false});
  static fw::Controller<SmallConfig>::Workspace ws;
  fw::Controller<SmallConfig> ctrl(ws);
  REQUIRE(ctrl.load(blob.data(), blob.size()) == BlobError::ok);
  fw::Rng rng(5);
  int mirrored = 0, clipped = 0;
  for (int i = 0; i < 5000; ++i) {
    const fw::Observation o = random_state(rng);
    const sim::Action expected = greedy_action(coder, table.data(), o);
    const fw::Command got = ctrl.step(o);
    REQUIRE(got.status == fw::kControlOk);
    REQUIRE(got.thrust == expected.thrust);
    REQUIRE(got.rcs == expected.rcs);
    mirrored += o[fw::kX] < 0;
    clipped += expected.thrust == 0.0 || expected.thrust == thrust_bounds().a_max;
  }
  CHECK(mirrored > 1000);
  CHECK(clipped > 20);  // some actions clip to the bounds, where the clamp must match too
}

namespace {
struct Scales {
  double thrust, rcs;
};
// Flies the f32 and the i16 blob of `table` over `steps` random states and requires every i16
// command within its quantisation bound of the f32 one: |sum_j f_j (w_j - q_j s)| <= (s/2) sum_j
// f_j, plus f32 rounding of the reference weights. `each` gets the f32 command and the thrust
// error as a share of its bound. Returns the i16 tables' scales.
Scales fly_i16_beside_f32(const TileCoder& coder, const ParameterTable& table, int steps,
                          const std::function<void(const fw::Command&, double)>& each) {
  const auto f = make_blob(small_config(), table, true, {Dtype::f32, false});
  const auto q = make_blob(small_config(), table, true, {Dtype::i16, false});
  static fw::Controller<SmallConfig>::Workspace w1, w2;
  fw::Controller<SmallConfig> cf(w1), cq(w2);
  REQUIRE(cf.load(f.data(), f.size()) == BlobError::ok);
  REQUIRE(cq.load(q.data(), q.size()) == BlobError::ok);
  const Scales scale{cq.policy().tables[fw::kThrustMu].scale, cq.policy().tables[fw::kRcsMu].scale};
  const double bound_t = 0.5 * scale.thrust * coder.weights().sum * (1 + 1e-9) + 1e-6;
  const double bound_r = 0.5 * scale.rcs * coder.weights().sum * (1 + 1e-9) + 1e-6;
  fw::Rng rng(7);
  for (int i = 0; i < steps; ++i) {
    const fw::Observation o = random_state(rng);
    const fw::Command a = cf.step(o), b = cq.step(o);
    REQUIRE(std::abs(a.thrust - b.thrust) <= bound_t);
    REQUIRE(std::abs(a.rcs - b.rcs) <= bound_r);
    each(a, std::abs(a.thrust - b.thrust) / bound_t);
  }
  return scale;
}
}  // namespace

TEST_CASE("the i16 policy stays within its quantisation bound of the f32 one") {
  const TileCoder coder(small_config());
  double worst = 0;
  fly_i16_beside_f32(coder, random_table(coder, 6, false), 5000,
                     [&worst](const fw::Command&, double share) { worst = std::max(worst, share); });
  CHECK(worst > 0.0);
}

TEST_CASE("non-finite observations give a fault status and a finite, held command") {
  const TileCoder coder(small_config());
  const auto blob = make_blob(small_config(), random_table(coder, 8), true, {Dtype::f32, true});
  static fw::Controller<SmallConfig>::Workspace ws;
  fw::Controller<SmallConfig> ctrl(ws);
  REQUIRE(ctrl.load(blob.data(), blob.size()) == BlobError::ok);
  const fw::Command first = ctrl.step({NAN, 1, 1, 1, 1, 1});
  CHECK(first.status == fw::kControlNonFinite);
  CHECK(first.thrust == fw::kInitialFallback.thrust);
  CHECK(first.rcs == 0.0);
  const fw::Command good = ctrl.step({3, 4, 0.5, -1, 0.1, 0});
  CHECK(good.status == fw::kControlOk);
  for (double bad : {NAN, INFINITY, -INFINITY}) {
    for (int v = 0; v < 6; ++v) {
      fw::Observation o{3, 4, 0.5, -1, 0.1, 0};
      o[static_cast<std::size_t>(v)] = bad;
      const fw::Command c = ctrl.step(o);
      CHECK(c.status == fw::kControlNonFinite);
      CHECK(c.thrust == good.thrust);  // the last valid command is held
      CHECK(c.rcs == good.rcs);
    }
  }
  const fw::Command wrapped = ctrl.step({3, 4, 0.5, -1, 1e300, 0});
  CHECK(wrapped.status == fw::kControlOutOfRange);
  CHECK(std::isfinite(wrapped.thrust));
  // Stochastic mode: samples stay in range, and the seed fixes them.
  fw::Controller<SmallConfig> s1(ws), s2(ws);
  REQUIRE(s1.load(blob.data(), blob.size(), fw::Controller<SmallConfig>::Mode::stochastic, 99) == BlobError::ok);
  REQUIRE(s2.load(blob.data(), blob.size(), fw::Controller<SmallConfig>::Mode::stochastic, 99) == BlobError::ok);
  bool varied = false;
  double previous = -1;
  for (int i = 0; i < 500; ++i) {
    const fw::Observation o{3, 4, 0.5, -1, 0.1, 0};
    const fw::Command a = s1.step(o), b = s2.step(o);
    CHECK(a.thrust == b.thrust);
    CHECK(a.rcs == b.rcs);
    CHECK(a.thrust >= 0.0);
    CHECK(a.thrust <= thrust_bounds().a_max);
    CHECK(std::abs(a.rcs) <= rcs_bounds().a_max);
    varied = varied || (previous >= 0 && a.thrust != previous);
    previous = a.thrust;
  }
  CHECK(varied);
}

TEST_CASE("sigma bounds at the edge of double's range still give finite commands in stochastic mode") {
  // sigma = sigma_min + (sigma_max - sigma_min) * logistic(s): with sigma_max = DBL_MAX the difference
  // rounds up, and once logistic(s) rounds to 1 the sum is +inf unless clamped into the bounds; a
  // truncated draw then computes inf * 0. The blob is valid: the reader takes any finite
  // 0 < sigma_min < sigma_max.
  const TileCoder coder(small_config());
  ParameterTable table = random_table(coder, 8);
  for (std::uint32_t i = 0; i < table.size(); ++i) table.data()[i].p[kThrustS] = 100.0;  // s >> 37
  auto blob = make_blob(small_config(), table, true, {Dtype::f32, true});
  using namespace fw::blob_layout;
  poke<double>(blob, kThrustBounds + 16, 0x1.28626116af6fep+1021);  // sigma_min
  poke<double>(blob, kThrustBounds + 24, std::numeric_limits<double>::max());
  reseal(blob);
  REQUIRE(check(blob) == BlobError::ok);
  static fw::Controller<SmallConfig>::Workspace ws;
  fw::Controller<SmallConfig> ctrl(ws);
  REQUIRE(ctrl.load(blob.data(), blob.size(), fw::Controller<SmallConfig>::Mode::stochastic, 5) == BlobError::ok);
  fw::Rng rng(3);
  for (int i = 0; i < 200; ++i) {
    const fw::Command c = ctrl.step(random_state(rng));
    INFO("step " << i << ": thrust " << c.thrust << ", rcs " << c.rcs << ", status " << int(c.status));
    REQUIRE(std::isfinite(c.thrust));
    REQUIRE(std::isfinite(c.rcs));
    CHECK(c.thrust >= 0.0);
    CHECK(c.thrust <= thrust_bounds().a_max);
    // Only the observation's own faults: the policy's command itself is finite (sigma is clamped),
    // so the non-finite-command guard, which would hold the last command, is not what saved it.
    CHECK((c.status & fw::kControlNonFiniteCommand) == 0);
  }
}

TEST_CASE("a non-finite fallback given to the controller is replaced, loaded or not") {
  const TileCoder coder(small_config());
  const auto blob = make_blob(small_config(), random_table(coder, 8), true, {Dtype::f32, false});
  static fw::Controller<SmallConfig>::Workspace ws;
  fw::Controller<SmallConfig> ctrl(ws, fw::Command{NAN, INFINITY, fw::kControlOk});
  const fw::Command unloaded = ctrl.step({3, 4, 0.5, -1, 0.1, 0});
  CHECK(unloaded.status == fw::kControlNotLoaded);
  CHECK(unloaded.thrust == fw::kInitialFallback.thrust);
  CHECK(unloaded.rcs == fw::kInitialFallback.rcs);
  REQUIRE(ctrl.load(blob.data(), blob.size()) == BlobError::ok);
  const fw::Command fault = ctrl.step({NAN, 4, 0.5, -1, 0.1, 0});
  CHECK(fault.status == fw::kControlNonFinite);
  CHECK(fault.thrust == fw::kInitialFallback.thrust);
  CHECK(fault.rcs == fw::kInitialFallback.rcs);
}

TEST_CASE("a controller's workspace is sized by its type; controllers cannot be copied") {
  using Small = fw::Controller<SmallConfig>;
  static_assert(sizeof(Small::Workspace) == sizeof(std::uint32_t) * Small::kActive);
  static_assert(sizeof(fw::AdoptingController::Workspace) == sizeof(std::uint32_t) * fw::kMaxAdoptedActive);
  // A raw pointer, or another configuration's workspace, does not make a controller.
  static_assert(!std::is_constructible_v<Small, std::uint32_t*>);
  static_assert(!std::is_constructible_v<Small, fw::Controller<fw::PaperConfig>::Workspace&>);
  static_assert(!std::is_constructible_v<fw::AdoptingController, Small::Workspace&>);
  static_assert(std::is_constructible_v<Small, Small::Workspace&>);
  // A copy would share its original's workspace.
  static_assert(!std::is_copy_constructible_v<Small> && !std::is_copy_assignable_v<Small>);
  static_assert(!std::is_copy_constructible_v<fw::AdoptingController>);
  static Small::Workspace ws;
  Small ctrl(ws);
  CHECK(ctrl.step({3, 4, 0.5, -1, 0.1, 0}).status == fw::kControlNotLoaded);
}

TEST_CASE("uniform_open never returns 0 or 1, at the generator's two extreme outputs") {
  // next() = rotl(s1 * 5, 7) * 9: choose s1 so that it returns all ones, then zero.
  const auto inverse = [](std::uint64_t a) {  // of an odd number, mod 2^64 (Newton)
    std::uint64_t x = a;
    for (int i = 0; i < 6; ++i) x *= 2 - a * x;
    return x;
  };
  const std::uint64_t rotated = ~std::uint64_t{0} * inverse(9);
  const std::uint64_t s1 = ((rotated >> 7) | (rotated << 57)) * inverse(5);
  fw::Rng rng(1);
  rng.set_state({{1, s1, 0, 0}});
  const double top = rng.uniform_open();
  CHECK(top < 1.0);
  CHECK(top == 0x1.fffffffffffffp-1);
  rng.set_state({{1, 0, 0, 0}});
  const double bottom = rng.uniform_open();
  CHECK(bottom > 0.0);
  CHECK(bottom == 0x1.0p-54);
}

TEST_CASE("the schedule runs the controller on every 10th tick and holds its command") {
  struct Counting {
    int calls = 0;
    fw::Command step(const fw::Observation&) { return {static_cast<double>(++calls), 0.0, 0}; }
  } counting;
  fw::Schedule<Counting> schedule(counting);
  for (int tick = 0; tick < 95; ++tick) {
    CHECK(schedule.decision_due() == (tick % 10 == 0));
    const fw::Command c = schedule.tick({});
    CHECK(c.thrust == static_cast<double>(tick / 10 + 1));
  }
  CHECK(counting.calls == 10);
}

// Mutation testing (MUTATION-FW-REPORT.md) found reader rules that neither the tests above nor the
// corruption matrices reach: a matrix flips one bit of a good blob, and these need an edit no bit
// flip makes (a size, a bound or a scale exactly at its rule's edge, bytes where the writer puts none).

namespace {

// Inserts n zero bytes at `at` (inside the payload or just before the CRC): the total and payload
// sizes grow by n, every table at or beyond `at` moves up by n; the CRC is resealed.
std::vector<std::uint8_t> insert_zeros(std::vector<std::uint8_t> b, std::uint32_t at, std::uint32_t n) {
  using namespace fw::blob_layout;
  const auto u32 = [&b](std::size_t i) {
    std::uint32_t v;
    std::memcpy(&v, b.data() + i, 4);
    return v;
  };
  for (std::uint32_t i = 0; i < u32(kTableCount); ++i) {
    const std::size_t e = fw::kBlobHeaderBytes + i * fw::kBlobDirectoryEntryBytes + kEntryOffset;
    if (u32(e) >= at) poke<std::uint32_t>(b, e, u32(e) + n);
  }
  poke<std::uint32_t>(b, kTotalBytes, u32(kTotalBytes) + n);
  poke<std::uint32_t>(b, kPayloadBytes, u32(kPayloadBytes) + n);
  b.insert(b.begin() + at, n, std::uint8_t{0});
  reseal(b);
  return b;
}

// A valid blob of the small configuration (random table 3): what the edits below start from.
std::vector<std::uint8_t> small_blob(Dtype dtype = Dtype::f32, bool sigma = false) {
  const TileCoder coder(small_config());
  return make_blob(small_config(), random_table(coder, 3), true, {dtype, sigma});
}

std::uint32_t entry_u32(const std::vector<std::uint8_t>& b, std::uint32_t entry, std::uint32_t field) {
  std::uint32_t v;
  std::memcpy(&v, b.data() + fw::kBlobHeaderBytes + entry * fw::kBlobDirectoryEntryBytes + field, 4);
  return v;
}

}  // namespace

TEST_CASE("blob sizes at the header's edge: fewer than 384 bytes are truncated, a total below 388 bad_size") {
  using namespace fw::blob_layout;
  const auto good = small_blob();
  // 383 bytes that declare 383: short of the header, whatever the header says.
  std::vector<std::uint8_t> b(good.begin(), good.begin() + fw::kBlobHeaderBytes - 1);
  poke<std::uint32_t>(b, kTotalBytes, static_cast<std::uint32_t>(b.size()));
  CHECK(check(b) == BlobError::truncated);
  // 384 to 387 bytes declaring exactly their size, with a CRC that matches (inside the header):
  // no room for a header and a CRC, refused by size before anything behind the CRC is read.
  for (std::uint32_t n = fw::kBlobHeaderBytes; n < fw::kBlobHeaderBytes + 4; ++n) {
    INFO("size " << n);
    b.assign(good.begin(), good.begin() + n);
    poke<std::uint32_t>(b, kTotalBytes, n);
    reseal(b);
    CHECK(check(b) == BlobError::bad_size);
  }
}

TEST_CASE("bounds exactly at their rules' edges are refused") {
  using namespace fw::blob_layout;
  const auto good = small_blob();
  const auto with = [&good](std::uint32_t at, double v) {
    auto b = good;
    poke<double>(b, at, v);
    reseal(b);
    return check(b);
  };
  const double inf = std::numeric_limits<double>::infinity();
  CHECK(with(kThrustBounds + 8, thrust_bounds().a_min) == BlobError::bad_bounds);       // a_max = a_min
  CHECK(with(kThrustBounds + 16, 0.0) == BlobError::bad_bounds);                         // sigma_min = 0
  CHECK(with(kThrustBounds + 24, thrust_bounds().sigma_min) == BlobError::bad_bounds);  // sigma_max = sigma_min
  CHECK(with(kThrustBounds + 24, inf) == BlobError::bad_bounds);                         // sigma_max infinite
  CHECK(with(kThrustBounds, -inf) == BlobError::bad_bounds);                             // a_min infinite
  CHECK(with(kThrustBounds + 8, inf) == BlobError::bad_bounds);                          // a_max infinite
  // An infinite RCS range is symmetric, and still not finite.
  auto b = good;
  poke<double>(b, kRcsBounds, -inf);
  poke<double>(b, kRcsBounds + 8, inf);
  reseal(b);
  CHECK(check(b) == BlobError::bad_bounds);
}

TEST_CASE("a table count of 1, a missing sigma table and a non-finite last weight are refused") {
  using namespace fw::blob_layout;
  const TileCoder coder(small_config());
  const ParameterTable table = random_table(coder, 3);
  const auto good = make_blob(small_config(), table, true, {Dtype::f32, false});
  auto b = good;
  poke<std::uint32_t>(b, kTableCount, 1);
  reseal(b);
  CHECK(check(b) == BlobError::bad_table);  // the count itself, before the directory is read
  // Four tables, the last (rcs_s) removed cleanly: count 3, its entry and its bytes zero (where
  // zeros are allowed). Valid but for the lone thrust_s.
  const auto four = make_blob(small_config(), table, true, {Dtype::f32, true});
  REQUIRE(check(four) == BlobError::ok);
  b = four;
  REQUIRE(std::string(reinterpret_cast<const char*>(&b[fw::kBlobHeaderBytes + 3 * fw::kBlobDirectoryEntryBytes])) == "rcs_s");
  const std::uint32_t at = entry_u32(b, 3, kEntryOffset), bytes = entry_u32(b, 3, kEntryBytes);
  std::fill_n(b.begin() + at, bytes, std::uint8_t{0});
  std::fill_n(b.begin() + fw::kBlobHeaderBytes + 3 * fw::kBlobDirectoryEntryBytes, fw::kBlobDirectoryEntryBytes,
              std::uint8_t{0});
  poke<std::uint32_t>(b, kTableCount, 3);
  reseal(b);
  CHECK(check(b) == BlobError::missing_table);
  // Every weight is checked, the last one of each table too.
  for (std::uint32_t id : {0u, 1u}) {
    b = good;
    const std::uint32_t last = entry_u32(b, id, kEntryOffset) + entry_u32(b, id, kEntryBytes) - 4;
    poke<float>(b, last, std::numeric_limits<float>::infinity());
    reseal(b);
    CHECK(check(b) == BlobError::non_finite_weight);
  }
}

TEST_CASE("zero bytes between or after the tables are allowed; any other byte there, or after the payload, is not") {
  using namespace fw::blob_layout;
  const auto good = small_blob();
  const std::uint32_t second = entry_u32(good, 1, kEntryOffset);
  REQUIRE(second > entry_u32(good, 0, kEntryOffset));
  // 64 zero bytes between the two tables (the second one moved up), or after the last one.
  for (const std::uint32_t at : {second, static_cast<std::uint32_t>(good.size() - 4)}) {
    INFO("padding at " << at);
    auto b = insert_zeros(good, at, 64);
    REQUIRE(check(b) == BlobError::ok);
    b[at + 17] = 1;
    reseal(b);
    CHECK(check(b) == BlobError::bad_size);
  }
  // 64 zero bytes after the payload, before the CRC (the payload size left as it was): the payload
  // must end at the CRC.
  auto b = insert_zeros(good, static_cast<std::uint32_t>(good.size() - 4), 64);
  std::uint32_t payload_bytes;
  std::memcpy(&payload_bytes, b.data() + kPayloadBytes, 4);
  poke<std::uint32_t>(b, kPayloadBytes, payload_bytes - 64);
  reseal(b);
  CHECK(check(b) == BlobError::bad_size);
}

TEST_CASE("an i16 scale of exactly 1e6 is valid, a zero scale is not") {
  auto q = small_blob(Dtype::i16);
  poke<double>(q, fw::kBlobHeaderBytes + fw::blob_layout::kEntryScale, fw::kBlobMaxScale);
  reseal(q);
  CHECK(check(q) == BlobError::ok);
  poke<double>(q, fw::kBlobHeaderBytes + fw::blob_layout::kEntryScale, 0.0);
  reseal(q);
  CHECK(check(q) == BlobError::scale_out_of_range);
}

TEST_CASE("a blob that fails validation leaves nothing in the view, even what an earlier read put there") {
  const auto good = small_blob(Dtype::f32, true);
  auto bad = good;
  // The last check (a weight) fails, after everything else was filled in.
  poke<float>(bad, entry_u32(bad, 3, fw::blob_layout::kEntryOffset) + 40, std::numeric_limits<float>::quiet_NaN());
  reseal(bad);
  fw::PolicyView v;
  REQUIRE(fw::read_blob(good.data(), good.size(), v) == BlobError::ok);
  REQUIRE(fw::read_blob(bad.data(), bad.size(), v) == BlobError::non_finite_weight);
  CHECK(v.fingerprint == 0);
  CHECK(v.table_entries == 0);
  CHECK(v.flags == 0);
  for (std::uint32_t id = 0; id < fw::kBlobMaxTables; ++id) {
    CHECK(!v.present[id]);
    CHECK(v.tables[id].data == nullptr);
  }
}

TEST_CASE("entries per table must be the configuration's table size, even with table lengths to match") {
  // Half the rows, consistently: 128 entries a table, each table 512 bytes (the rest of its place
  // zero, which is allowed padding). The encoder's indices run to 255: reading them would leave
  // the tables.
  using namespace fw::blob_layout;
  const TileCoder coder(small_config());
  REQUIRE(coder.layout().table_size == 256);
  auto b = make_blob(small_config(), random_table(coder, 3), true, {Dtype::f32, false});
  poke<std::uint32_t>(b, kTableEntries, 128);
  for (std::uint32_t id : {0u, 1u}) {
    const std::uint32_t at = entry_u32(b, id, kEntryOffset);
    poke<std::uint32_t>(b, fw::kBlobHeaderBytes + id * fw::kBlobDirectoryEntryBytes + kEntryBytes, 512);
    std::fill_n(b.begin() + at + 512, 512, std::uint8_t{0});
  }
  reseal(b);
  CHECK(check(b) == BlobError::bad_table);
}

TEST_CASE("a null blob is truncated, whatever size comes with it") {
  fw::PolicyView v;
  CHECK(fw::read_blob(nullptr, 1u << 20, v) == BlobError::truncated);
}

TEST_CASE("a failed load leaves the controller unloaded, even one that was flying") {
  const TileCoder coder(small_config());
  const auto good = make_blob(small_config(), random_table(coder, 8), true, {Dtype::f32, false});
  auto corrupt = good;
  corrupt[corrupt.size() / 2] ^= 1;
  static fw::Controller<SmallConfig>::Workspace ws;
  fw::Controller<SmallConfig> ctrl(ws);
  const fw::Observation o{3, 4, 0.5, -1, 0.1, 0};
  for (int refusal = 0; refusal < 2; ++refusal) {
    INFO("refusal " << refusal);
    REQUIRE(ctrl.load(good.data(), good.size()) == BlobError::ok);
    REQUIRE(ctrl.step(o).status == fw::kControlOk);
    // A refused blob, or a mode the blob cannot fly: the old binding must not survive it.
    const BlobError e = refusal == 0 ? ctrl.load(corrupt.data(), corrupt.size())
                                     : ctrl.load(good.data(), good.size(), fw::Controller<SmallConfig>::Mode::stochastic);
    CHECK(e != BlobError::ok);
    CHECK(!ctrl.loaded());
    const fw::Command c = ctrl.step(o);
    CHECK(c.status == fw::kControlNotLoaded);
    CHECK(c.thrust == fw::kInitialFallback.thrust);
    CHECK(c.rcs == fw::kInitialFallback.rcs);
  }
}

TEST_CASE("a fallback with one non-finite component is replaced whole") {
  for (const fw::Command bad : {fw::Command{1.0, INFINITY, fw::kControlOk}, fw::Command{NAN, 0.1, fw::kControlOk}}) {
    static fw::Controller<SmallConfig>::Workspace ws;
    fw::Controller<SmallConfig> ctrl(ws, bad);
    const fw::Command c = ctrl.step({3, 4, 0.5, -1, 0.1, 0});
    CHECK(c.status == fw::kControlNotLoaded);
    CHECK(c.thrust == fw::kInitialFallback.thrust);
    CHECK(c.rcs == fw::kInitialFallback.rcs);
  }
}

TEST_CASE("a stochastic step is the policy's draw: sigma from s, mu clamped, the load's seed, truncated or not") {
  // The draw from its definition (SPEC 4), computed here from the learner's pieces: the outputs of
  // every table as a dense sum over the active features of the mirrored state, sigma = the
  // learner's sigma(s), mu clamped to 3 sigma beyond the bounds, one truncated-normal draw each
  // (thrust, then RCS) from the generator seeded as load() was, clipped, RCS un-mirrored. Within
  // 1e-9, not bit for bit: libm's exp and another summation order.
  const TileCoder coder(small_config());
  const std::vector<double> weight = coder.feature_weights();
  const ParameterTable random = random_table(coder, 21);
  ParameterTable extreme = random_table(coder, 22);  // mu = +-24, far beyond both ranges' 3 sigma
  for (std::uint32_t i = 0; i < extreme.size(); ++i) {
    extreme.data()[i].p[kThrustMu] = 1.0f;
    extreme.data()[i].p[kRcsMu] = -1.0f;
  }
  constexpr std::uint64_t kSeed = 4242;
  for (const ParameterTable* table : std::initializer_list<const ParameterTable*>{&random, &extreme}) {
    for (const bool truncated : {true, false}) {
      INFO((table == &random ? "random" : "extreme") << " weights, truncated " << truncated);
      const auto blob = make_blob(small_config(), *table, truncated, {Dtype::f32, true});
      static fw::Controller<SmallConfig>::Workspace ws;
      fw::Controller<SmallConfig> ctrl(ws);
      REQUIRE(ctrl.load(blob.data(), blob.size(), fw::Controller<SmallConfig>::Mode::stochastic, kSeed) == BlobError::ok);
      fw::Rng draws(kSeed), states(9);
      const auto draw = [&](const ActorBounds& b, double mu_linear, double s_linear) {
        const double sigma = b.sigma(s_linear);
        const double mu = std::clamp(mu_linear, b.a_min - 3.0 * sigma, b.a_max + 3.0 * sigma);
        const double a = fw::TruncatedNormal<fw::math::Portable>(mu, sigma, b.a_min, b.a_max, truncated)
                             .sample(draws.uniform_open());
        return std::clamp(a, b.a_min, b.a_max);
      };
      std::vector<std::uint32_t> idx(coder.active());
      for (int i = 0; i < 200; ++i) {
        const fw::Observation o = random_state(states);
        const double sign = o[fw::kX] < 0.0 ? -1.0 : 1.0;
        const fw::Observation m{sign * o[0], o[1], sign * o[2], o[3], sign * o[4], sign * o[5]};
        REQUIRE(coder.encode(m, idx.data()) == fw::kEncodeOk);
        double out[kParamCount] = {};
        for (std::uint32_t j = 0; j < coder.active(); ++j) {
          for (int p = 0; p < kParamCount; ++p) out[p] += weight[j] * static_cast<double>(table->data()[idx[j]].p[p]);
        }
        const double thrust = draw(thrust_bounds(), out[kThrustMu], out[kThrustS]);
        const double rcs = sign * draw(rcs_bounds(), out[kRcsMu], out[kRcsS]);
        const fw::Command c = ctrl.step(o);
        INFO("step " << i);
        REQUIRE(c.status == fw::kControlOk);
        REQUIRE_THAT(c.thrust, Catch::Matchers::WithinAbs(thrust, 1e-9));
        REQUIRE_THAT(c.rcs, Catch::Matchers::WithinAbs(rcs, 1e-9));
      }
    }
  }
}

TEST_CASE("an adopting controller flies a blob whose layout fills its workspace exactly") {
  // Every subset size of the paper's variables: prod(offsets + 1) = 10,125 = kMaxAdoptedActive.
  fw::TileCoderConfig c = small_config();
  c.subset_sizes = fw::subset_bits({0, 1, 2, 3, 4, 5, 6});
  const TileCoder coder(c);
  REQUIRE(coder.active() == fw::kMaxAdoptedActive);
  const ParameterTable table = random_table(coder, 5);
  const auto blob = make_blob(c, table, true, {Dtype::f32, false});
  static fw::AdoptingController::Workspace ws;
  fw::AdoptingController ctrl(ws);
  REQUIRE(ctrl.load(blob.data(), blob.size()) == BlobError::ok);
  fw::Rng rng(3);
  for (int i = 0; i < 50; ++i) {
    const fw::Observation o = random_state(rng);
    const sim::Action expected = greedy_action(coder, table.data(), o);
    const fw::Command got = ctrl.step(o);
    REQUIRE(got.status == fw::kControlOk);
    REQUIRE(got.thrust == expected.thrust);
    REQUIRE(got.rcs == expected.rcs);
  }
}

TEST_CASE("the schedule's reset makes the next tick a decision tick again") {
  struct Counting {
    int calls = 0;
    fw::Command step(const fw::Observation&) { return {static_cast<double>(++calls), 0.0, 0}; }
  } counting;
  fw::Schedule<Counting> schedule(counting);
  for (int tick = 0; tick < 3; ++tick) schedule.tick({});
  CHECK(!schedule.decision_due());
  schedule.reset();
  CHECK(schedule.ticks() == 0);
  CHECK(schedule.decision_due());
  CHECK(schedule.tick({}).thrust == 2.0);
  CHECK(counting.calls == 2);
}

TEST_CASE("each i16 table is read at its own scale") {
  // RCS weights in +-0.007, centred (so the RCS output stays inside its bounds, unclamped), thrust's
  // up to 0.5: the two tables' scales differ about seventyfold, so reading one table at the other's
  // scale leaves the quantisation bound (with near-equal scales, as above, it would not).
  const TileCoder coder(small_config());
  ParameterTable table = random_table(coder, 6, false);
  for (std::uint32_t i = 0; i < table.size(); ++i) table.data()[i].p[kRcsMu] = (table.data()[i].p[kRcsMu] - 0.15f) * 0.02f;
  int inside = 0;
  const Scales scale = fly_i16_beside_f32(coder, table, 500, [&inside](const fw::Command& a, double) {
    inside += std::abs(a.rcs) < rcs_bounds().a_max;
  });
  CHECK(scale.thrust > 20 * scale.rcs);
  CHECK(inside > 400);
}

TEST_CASE("i16 export: scale max |w| / 32767 even when the extreme is negative, 1 / 32767 for a zero table") {
  const TileCoder coder(small_config());
  ParameterTable table = random_table(coder, 12);
  for (std::uint32_t i = 0; i < table.size(); ++i) {
    table.data()[i].p[kThrustMu] = static_cast<float>(0.5 * table.data()[i].p[kThrustMu]);  // within +-0.25
    table.data()[i].p[kRcsMu] = 0.0f;
  }
  table.data()[7].p[kThrustMu] = -0.75f;  // the largest magnitude, negative
  const auto blob = make_blob(small_config(), table, true, {Dtype::i16, false});
  fw::PolicyView v;
  REQUIRE(fw::read_blob(blob.data(), blob.size(), v) == BlobError::ok);
  const fw::TableView& thrust = v.tables[fw::kThrustMu];
  CHECK(thrust.scale == 0.75 / 32767.0);
  CHECK(thrust.i16(7) == -32767);
  for (std::uint32_t i = 0; i < table.size(); ++i) {
    REQUIRE(thrust.i16(i) == std::round(static_cast<double>(table.data()[i].p[kThrustMu]) / thrust.scale));
  }
  CHECK(v.tables[fw::kRcsMu].scale == 1.0 / 32767.0);
  for (std::uint32_t i = 0; i < table.size(); ++i) REQUIRE(v.tables[fw::kRcsMu].i16(i) == 0);
}

TEST_CASE("a non-finite weight is refused as a diverged run, in f32 and in i16") {
  const TileCoder coder(small_config());
  for (float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
    for (Dtype dtype : {Dtype::f32, Dtype::i16}) {
      INFO(bad << (dtype == Dtype::f32 ? " f32" : " i16"));
      ParameterTable table = random_table(coder, 13);
      table.data()[100].p[kRcsMu] = bad;
      CHECK_THROWS_WITH(make_blob(small_config(), table, true, {dtype, false}), Catch::Contains("the run diverged"));
    }
  }
}

TEST_CASE("the C++ source holds the blob's bytes as little-endian words, its size and its fingerprint") {
  const TileCoder coder(small_config());
  const auto blob = make_blob(small_config(), random_table(coder, 14), true, {Dtype::i16, true});
  const std::string s = make_cpp_source(blob, small_config(), "p");
  char fp[32];
  std::snprintf(fp, sizeof fp, "0x%016llxULL", static_cast<unsigned long long>(fw::config_fingerprint(small_config())));
  CHECK(s.find(fp) != std::string::npos);
  CHECK(s.find("const ::std::size_t blob_size = " + std::to_string(blob.size()) + ";\n") != std::string::npos);
  const std::size_t open = s.find("words[] = {");
  REQUIRE(open != std::string::npos);
  const std::size_t close = s.find("};", open);
  REQUIRE(close != std::string::npos);
  std::vector<std::uint8_t> bytes;
  for (std::size_t at = s.find("0x", open); at < close; at = s.find("0x", at + 10)) {
    const std::uint32_t w = static_cast<std::uint32_t>(std::stoul(s.substr(at + 2, 8), nullptr, 16));
    for (int b = 0; b < 4; ++b) bytes.push_back(static_cast<std::uint8_t>(w >> (8 * b)));
  }
  REQUIRE(blob.size() % 4 == 0);
  CHECK(bytes == blob);
}
