// Fuzz target: arbitrary bytes as a policy blob. read_blob must return an error value, or a view
// that lies inside the bytes (ASan sees any read outside them: libFuzzer's buffer is exactly `size`
// bytes); a blob it accepts must fly: an adopting controller (any configuration) and, for the seed
// blobs' configuration, the firmware controller load it and every command keeps its promises.
#include <cstdint>
#include <cstring>
#include <vector>

#include "../blob_edit.hpp"
#include "fuzz_support.hpp"

namespace {

using namespace lander;
using namespace lander::fw::blob_layout;

template <class T>
T load(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

// The fingerprint of the configuration the header describes, as the writer would have stored it.
std::uint64_t header_fingerprint(const std::uint8_t* data) {
  fw::TileCoderConfig c{};
  for (int v = 0; v < fw::kVariables; ++v) {
    const std::uint8_t* p = data + kVariableSpecs + static_cast<std::uint32_t>(v) * kVariableBytes;
    fw::VariableSpec& s = c.variables[static_cast<std::size_t>(v)];
    s.width = load<double>(p);
    s.lo = load<double>(p + 8);
    s.hi = load<double>(p + 16);
    s.tiles = load<std::int32_t>(p + 24);
    s.offsets = load<std::int32_t>(p + 28);
    s.wraps = p[32] != 0;
  }
  c.subset_sizes = data[kSubsets];
  c.hash_bits = load<std::int32_t>(data + kHashBits);
  c.exponent = load<double>(data + kExponent);
  c.lambda = load<double>(data + kLambda);
  c.gamma = load<double>(data + kGamma);
  c.threshold = load<double>(data + kThreshold);
  return fw::config_fingerprint(c);
}

// A validated view must point into the blob, with every table whole.
void check_view(const fw::PolicyView& v, const std::uint8_t* data, std::size_t size) {
  FUZZ_CHECK(v.present[fw::kThrustMu] && v.present[fw::kRcsMu]);
  FUZZ_CHECK(v.present[fw::kThrustS] == v.present[fw::kRcsS]);
  FUZZ_CHECK(v.rcs.a_min == -v.rcs.a_max);
  const auto bytes = [](const fw::TableView& t) { return (t.type == fw::TableType::f32 ? 4u : 2u) * std::size_t{t.entries}; };
  for (std::uint32_t id = 0; id < fw::kBlobMaxTables; ++id) {
    if (!v.present[id]) continue;
    const fw::TableView& t = v.tables[id];
    FUZZ_CHECK(t.data >= data + fw::kBlobHeaderBytes);
    FUZZ_CHECK(static_cast<std::size_t>(t.data - data) + bytes(t) <= size - 4);
    FUZZ_CHECK(t.entries == v.table_entries);
    for (std::uint32_t other = 0; other < id; ++other) {  // no two tables share a byte
      if (!v.present[other]) continue;
      const fw::TableView& u = v.tables[other];
      FUZZ_CHECK(t.data + bytes(t) <= u.data || u.data + bytes(u) <= t.data);
    }
  }
}

fw::AdoptingController::Workspace g_workspace;  // the adopting controller's

template <class Ctrl>
void fly(Ctrl& ctrl, const std::uint8_t* data, std::size_t size, const std::uint32_t* indices, bool sampled) {
  const auto& probes = fuzz::probe_observations();
  FUZZ_CHECK(ctrl.load(data, size) == fw::BlobError::ok);
  fuzz::fly_and_check(ctrl, probes);
  fuzz::check_indices(indices, ctrl.layout());
  if (sampled && ctrl.load(data, size, Ctrl::Mode::stochastic, size) == fw::BlobError::ok) {
    fuzz::fly_and_check(ctrl, probes);
    fuzz::check_indices(indices, ctrl.layout());
  }
}

void try_blob(const std::uint8_t* data, std::size_t size) {
  fw::PolicyView view;
  const fw::BlobError e = fw::read_blob(data, size, view);
  FUZZ_CHECK(e <= fw::BlobError::scale_out_of_range);  // not_loaded is the controller's alone
  if (e != fw::BlobError::ok) return;
  check_view(view, data, size);
  fw::AdoptingController adopting(g_workspace);
  const fw::BlobError adopted = adopting.load(data, size);
  // The adopting controller flies every configuration it has room for; mu tables of two types
  // are refused, as is more than kMaxAdoptedActive features.
  if (adopted != fw::BlobError::ok) {
    FUZZ_CHECK(adopted == fw::BlobError::config_mismatch || adopted == fw::BlobError::bad_table);
    return;
  }
  fly(adopting, data, size, g_workspace.indices, true);
  // The firmware controller of the seeds' configuration (its compile-time layout).
  if (fw::same_config(view.config, fuzz::SmallConfig::value)) {
    static fw::Controller<fuzz::SmallConfig>::Workspace ws;
    fw::Controller<fuzz::SmallConfig> small(ws);
    fly(small, data, size, ws.indices, false);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  // As given: the fuzzer has to get past the CRC on its own.
  try_blob(data, size);
  if (size < fw::kBlobHeaderBytes + 4) return 0;
  // Resealed copies let mutations reach the checks behind the CRC and the fingerprint: first the
  // CRC trailer recomputed, then the fingerprint as well. Each copy is exactly `size` bytes.
  std::vector<std::uint8_t> b(data, data + size);
  test::reseal(b);
  try_blob(b.data(), b.size());
  const std::uint64_t fp = header_fingerprint(b.data());
  std::memcpy(b.data() + kFingerprint, &fp, sizeof fp);
  test::reseal(b);
  try_blob(b.data(), b.size());
  return 0;
}
