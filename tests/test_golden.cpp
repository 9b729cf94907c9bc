// Golden vectors: recompute each file of tests/golden/ and compare bit for bit. The same files are
// checked by the gcc, clang and sanitizer builds, so passing everywhere means identical everywhere.
// Regenerate with `lander golden KIND > tests/golden/KIND.txt` (see tests/golden/README.md).
#include <catch2/catch.hpp>
#include <fstream>
#include <sstream>
#include <vector>

#include "lander/learn/golden.hpp"
#include "lander/learn/golden_controller.hpp"

namespace {
std::vector<std::string> lines_of(std::istream& in) {
  std::vector<std::string> out;
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

void compare_with_golden(const std::string& fresh, const char* name) {
  std::ifstream in(std::string(LANDER_GOLDEN_DIR) + "/" + name);
  REQUIRE(in);
  std::istringstream fresh_in(fresh);
  const auto expected = lines_of(in);
  const auto actual = lines_of(fresh_in);
  REQUIRE(actual.size() == expected.size());
  for (std::size_t i = 0; i < expected.size(); ++i) {
    INFO(name << " line " << i + 1);
    REQUIRE(actual[i] == expected[i]);
  }
}
}  // namespace

TEST_CASE("tile coder golden vectors are reproduced bit for bit") {
  compare_with_golden(lander::learn::golden_tiles(), "tiles.txt");
}

TEST_CASE("simulator golden trajectories are reproduced bit for bit") {
  compare_with_golden(lander::learn::golden_sim(), "sim.txt");
}

TEST_CASE("double arithmetic golden digests are reproduced bit for bit (the Cortex-M images check theirs)") {
  compare_with_golden(lander::learn::golden_arith(), "arith.txt");
}

TEST_CASE("controller-in-the-loop golden commands are reproduced bit for bit") {
  std::ifstream in(std::string(LANDER_GOLDEN_DIR) + "/policy_h15.llpb", std::ios::binary);
  REQUIRE(in);
  const std::vector<std::uint8_t> blob(std::istreambuf_iterator<char>(in), {});
  compare_with_golden(lander::learn::golden_controller(blob), "controller.txt");
}
