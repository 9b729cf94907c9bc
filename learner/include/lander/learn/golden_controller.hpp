// The golden controller-in-the-loop workload, header-only so that a test can compile the firmware
// controller under its own flags (-O0 and -O2 must agree bit for bit). `lander golden controller`
// prints it for tests/golden/policy_h15.llpb.
#pragma once
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "lander/fw/controller.hpp"
#include "lander/learn/flight.hpp"
#include "lander/learn/golden.hpp"

namespace lander::learn {

// One line per episode: seed, decisions, outcome, and a digest of every command's bits. Throws
// std::invalid_argument "not a valid policy: REASON" for a blob the controller refuses (a text in
// place of the golden lines would be written into the golden file as if it were one).
inline std::string golden_controller(const std::vector<std::uint8_t>& blob) {
  const auto workspace = std::make_unique<fw::AdoptingController::Workspace>();
  fw::AdoptingController ctrl(*workspace);
  const fw::BlobError e = ctrl.load(blob.data(), blob.size());
  if (e != fw::BlobError::ok) throw std::invalid_argument(std::string("not a valid policy: ") + fw::to_string(e));
  std::string text = "# lander golden controller: episode decisions outcome | FNV-1a of every command's bits\n";
  for (std::uint64_t e = 0; e < 16; ++e) {
    Digest d;
    const FlightRecord r = fly_episode(
        [&](const sim::Observation& o) {
          const fw::Command c = ctrl.step(o);
          d.f64(c.thrust);
          d.f64(c.rcs);
          d.bytes(&c.status, 1);
          return sim::Action{c.thrust, c.rcs};
        },
        e % 2 ? sim::Variant::strict : sim::Variant::original, fw::derive_seed(1, e), static_cast<int>(e));
    text += std::to_string(e) + " " + std::to_string(r.decisions) + " " + std::string(sim::to_string(r.outcome)) + " | " +
            d.hex() + "\n";
  }
  return text;
}

}  // namespace lander::learn
