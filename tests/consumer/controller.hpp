// The firmware project's controller module: the lander controller behind the project's own API.
#pragma once
#include "lander/fw/controller.hpp"

namespace consumer {

// Loads the embedded policy; false if the controller refused it.
bool controller_start();
// One 2 Hz decision. `tick` is part of the project's API but unused here.
lander::fw::Command controller_step(const lander::fw::Observation& obs, unsigned tick);

}  // namespace consumer
