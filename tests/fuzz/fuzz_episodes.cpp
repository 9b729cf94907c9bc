// Fuzz target: arbitrary text as a run's episodes.csv (learn::parse_episodes_csv, what `lander train
// --resume` reads up to its checkpoint; `lander report` reads the same rows). It must either throw
// std::runtime_error naming the file, or return exactly the expected number of records, each with
// finite numbers and a known outcome, which episode_row() writes back to text that reads back to
// the same bits. Any other exception, a crash or undefined behaviour is a finding.
// The first input byte is the episode count the checkpoint would claim (0-15), the rest the text.
#include <cmath>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "fuzz_support.hpp"

namespace {

using lander::learn::EpisodeRecord;

bool same_bits(const EpisodeRecord& a, const EpisodeRecord& b) {
  const auto same = [](double x, double y) { return std::memcmp(&x, &y, sizeof x) == 0; };
  return same(a.ret, b.ret) && a.outcome == b.outcome && a.decisions == b.decisions && same(a.final_x, b.final_x) &&
         same(a.peak_impact, b.peak_impact) && same(a.fuel, b.fuel);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace lander::learn;
  if (size == 0) return 0;
  const std::uint64_t expected = data[0] % 16;
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  std::vector<EpisodeRecord> records;
  try {
    records = parse_episodes_csv(text, expected, "RUN/episodes.csv");
  } catch (const std::runtime_error& e) {
    FUZZ_CHECK(std::strncmp(e.what(), "RUN/episodes.csv", 16) == 0);
    return 0;
  }
  FUZZ_CHECK(records.size() == expected);
  std::string again = kEpisodesHeader;
  for (std::size_t i = 0; i < records.size(); ++i) {
    const EpisodeRecord& r = records[i];
    FUZZ_CHECK(std::isfinite(r.ret) && std::isfinite(r.final_x) && std::isfinite(r.peak_impact) && std::isfinite(r.fuel));
    FUZZ_CHECK(r.decisions >= 0);
    again += episode_row(i + 1, r);
  }
  const std::vector<EpisodeRecord> back = parse_episodes_csv(again, expected, "RUN/episodes.csv");
  for (std::size_t i = 0; i < records.size(); ++i) FUZZ_CHECK(same_bits(back[i], records[i]));
  return 0;
}
