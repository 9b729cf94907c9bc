// Compiles every firmware header under the target's rules (-fno-exceptions -fno-rtti).
#include "lander/fw/math.hpp"
#include "lander/fw/ring_buffer.hpp"
#include "lander/fw/rng.hpp"
#include "lander/fw/samplers.hpp"
#include "lander/fw/tile_coder.hpp"
#include "lander/fw/tile_config.hpp"

