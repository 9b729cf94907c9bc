// Fuzz target: arbitrary text as a run's config.json (learn::options_from_config_json, what
// `lander train --resume` reads). It must either throw std::runtime_error with a message or return
// options that pass validation; any other exception, a crash or undefined behaviour is a finding.
// Accepted options must survive the round trip through config_json() unchanged.
#include <cstdint>
#include <stdexcept>
#include <string>

#include "fuzz_support.hpp"
#include "lander/learn/trainer.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace lander::learn;
  const std::string text(reinterpret_cast<const char*>(data), size);
  TrainOptions o;
  try {
    o = options_from_config_json(text);
  } catch (const std::runtime_error& e) {
    FUZZ_CHECK(e.what()[0] != '\0');
    return 0;
  }
  validate(o);  // throws (and so fails the run) if the reader let invalid options through
  const TrainOptions back = options_from_config_json(config_json(o));
  FUZZ_CHECK(fingerprint(back) == fingerprint(o));
  FUZZ_CHECK(back.episodes == o.episodes && back.checkpoint_every == o.checkpoint_every);
  return 0;
}
