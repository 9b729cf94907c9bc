// Fuzz target: arbitrary text as an experiment file (learn::parse_experiment, what `lander sweep`
// reads). It must either throw std::invalid_argument or return an experiment within its documented
// bounds whose every variant holds valid options; the resolved JSON must read back to the same
// experiment. Any other exception, a crash, undefined behaviour or a hang (-timeout) is a finding.
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>

#include "fuzz_support.hpp"
#include "lander/learn/experiment.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace lander::learn;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  Experiment ex;
  try {
    ex = parse_experiment(text);
  } catch (const std::invalid_argument& e) {
    FUZZ_CHECK(e.what()[0] != '\0');
    return 0;
  }
  FUZZ_CHECK(!ex.variants.empty() && ex.variants.size() <= kMaxVariants);
  for (const ExperimentVariant& v : ex.variants) {
    FUZZ_CHECK(!v.name.empty() && !v.seeds.empty() && v.seeds.size() <= kMaxSeeds);
    validate(v.options);  // throws (and so fails the run) if the reader let invalid options through
  }
  const std::string resolved = experiment_json(ex);
  FUZZ_CHECK(experiment_json(parse_experiment(resolved)) == resolved);
  return 0;
}
