// Compiles every firmware header under the target's rules (-fno-exceptions -fno-rtti).
#include "lander/fw/arith_check.hpp"
#include "lander/fw/blob.hpp"
#include "lander/fw/controller.hpp"
#include "lander/fw/crc32.hpp"
#include "lander/fw/fnv.hpp"
#include "lander/fw/math.hpp"
#include "lander/fw/ring_buffer.hpp"
#include "lander/fw/rng.hpp"
#include "lander/fw/samplers.hpp"
#include "lander/fw/soft_double.hpp"
#include "lander/fw/soft_double_abi.hpp"
#include "lander/fw/tile_coder.hpp"
#include "lander/fw/tile_config.hpp"


// Instantiate the paper's controller here too, under the target's rules.
template class lander::fw::BasicController<lander::fw::StaticLayout<lander::fw::PaperConfig>>;
template class lander::fw::BasicController<lander::fw::AdoptedLayout>;
