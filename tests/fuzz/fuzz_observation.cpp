// Fuzz target: the controller's observation path. The bytes are a sequence of observations, six
// doubles each (any bit pattern: NaN payloads, infinities, denormals, negative zero, huge values),
// flown by firmware controllers of the seed blobs' configuration (f32 greedy, i16 greedy, f32
// stochastic). Every command must be finite and inside the blob's action bounds, the status
// non-zero exactly when an input is non-finite or out of range, a faulty input answered with the
// last valid command, every table index in range; and the f32 greedy command must equal the
// learner's greedy action bit for bit.
#include <cstdint>
#include <cstring>
#include <vector>

#include "fuzz_support.hpp"
#include "lander/learn/blob_writer.hpp"

namespace {

using namespace lander;
using Ctrl = fw::Controller<fuzz::SmallConfig>;

struct Fixture {
  learn::TileCoder coder{fuzz::SmallConfig::value};
  learn::ParameterTable table{coder.layout().table_size, coder.weights().sum, learn::AgentOptions{}};
  std::vector<std::uint8_t> f32_blob, i16_blob;
  Ctrl::Workspace ws_f32, ws_i16, ws_sampled;
  Ctrl f32{ws_f32}, i16{ws_i16}, sampled{ws_sampled};

  Fixture() {
    // Weights spread so that mu lands inside the bounds and clamps on both sides; f32-exact so the
    // f32 blob holds the learner's table exactly.
    fw::Rng rng(20240601);
    for (std::uint32_t i = 0; i < table.size(); ++i) {
      learn::ParamRow& r = table.data()[i];
      r.p[learn::kCritic] = 0.0;
      r.p[learn::kThrustMu] = static_cast<float>(rng.uniform(-1.5, 1.8));
      r.p[learn::kRcsMu] = static_cast<float>(rng.uniform(-0.05, 0.05));
      r.p[learn::kThrustS] = static_cast<float>(rng.uniform(-0.3, 0.3));
      r.p[learn::kRcsS] = static_cast<float>(rng.uniform(-0.3, 0.3));
    }
    f32_blob = learn::make_blob(fuzz::SmallConfig::value, table, true, {learn::Dtype::f32, true});
    i16_blob = learn::make_blob(fuzz::SmallConfig::value, table, true, {learn::Dtype::i16, false});
    FUZZ_CHECK(f32.load(f32_blob.data(), f32_blob.size()) == fw::BlobError::ok);
    FUZZ_CHECK(i16.load(i16_blob.data(), i16_blob.size()) == fw::BlobError::ok);
    FUZZ_CHECK(sampled.load(f32_blob.data(), f32_blob.size(), Ctrl::Mode::stochastic, 1) == fw::BlobError::ok);
  }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static Fixture fx;
  constexpr std::size_t kObsBytes = sizeof(fw::Observation);
  static_assert(kObsBytes == 48);
  std::vector<fw::Observation> obs;
  for (std::size_t at = 0; at < size && obs.size() < 8; at += kObsBytes) {
    fw::Observation o{};
    std::memcpy(o.data(), data + at, size - at < kObsBytes ? size - at : kObsBytes);  // short tail: zero-padded
    obs.push_back(o);
  }
  // Fresh controllers: no command held from an earlier input, so each run depends on its bytes only.
  FUZZ_CHECK(fx.f32.load(fx.f32_blob.data(), fx.f32_blob.size()) == fw::BlobError::ok);
  FUZZ_CHECK(fx.i16.load(fx.i16_blob.data(), fx.i16_blob.size()) == fw::BlobError::ok);
  FUZZ_CHECK(fx.sampled.load(fx.f32_blob.data(), fx.f32_blob.size(), Ctrl::Mode::stochastic, size) ==
             fw::BlobError::ok);
  fuzz::fly_and_check(fx.i16, obs);
  fuzz::check_indices(fx.ws_i16.indices, Ctrl::kLayout);
  fuzz::fly_and_check(fx.sampled, obs);
  fuzz::check_indices(fx.ws_sampled.indices, Ctrl::kLayout);
  FUZZ_CHECK(fx.f32.load(fx.f32_blob.data(), fx.f32_blob.size()) == fw::BlobError::ok);
  for (const fw::Observation& o : obs) {
    const fw::Command c = fx.f32.step(o);
    fuzz::check_indices(fx.ws_f32.indices, Ctrl::kLayout);
    if (c.status != fw::kControlOk) continue;
    const sim::Action a = learn::greedy_action(fx.coder, fx.table.data(), o);
    FUZZ_CHECK(c.thrust == a.thrust && c.rcs == a.rcs);
  }
  fx.f32.load(fx.f32_blob.data(), fx.f32_blob.size());
  fuzz::fly_and_check(fx.f32, obs);
  return 0;
}
