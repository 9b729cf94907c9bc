// Must fail to compile: the embedded policy (hash bits 15) is checked against the controller's
// configuration (LANDER_CONTROLLER_CONFIG = the paper's, hash bits 20) by a static_assert in the
// generated source. The ctest test target_config_mismatch builds it and expects that error.
#include "lander/fw/controller.hpp"
#include LANDER_POLICY_SOURCE
