// The controller for this firmware's own configuration type, with the policy lander_embed_policy
// generated (CONSUMER_POLICY_SOURCE) compiled into this translation unit.
#include "controller.hpp"

namespace consumer {

// The configuration this firmware is built for: the paper's tile coder with a 2^15-entry table.
struct H15Config {
  static constexpr lander::fw::TileCoderConfig value = [] {
    lander::fw::TileCoderConfig c = lander::fw::kPaperConfig;
    c.hash_bits = 15;
    return c;
  }();
};

}  // namespace consumer

// A policy exported for any other configuration stops the build here (a static_assert).
#define LANDER_CONTROLLER_CONFIG ::consumer::H15Config
#include CONSUMER_POLICY_SOURCE

namespace consumer {
namespace {

using Controller = lander::fw::Controller<H15Config>;
Controller::Workspace g_workspace;
Controller g_controller(g_workspace);

}  // namespace

bool controller_start() {
  return g_controller.load(consumer_policy::blob, consumer_policy::blob_size) == lander::fw::BlobError::ok;
}

// `tick` is unused on purpose: -Wextra warns about it, and this project's flags, not lander's
// -Werror, decide whether that stops its build.
lander::fw::Command controller_step(const lander::fw::Observation& obs, unsigned tick) {
  return g_controller.step(obs);
}

}  // namespace consumer
