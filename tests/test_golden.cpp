// Golden vectors: recompute each file of tests/golden/ and compare bit for bit. The same files are
// checked by the gcc, clang and sanitizer builds, so passing everywhere means identical everywhere.
// Regenerate with `lander golden KIND > tests/golden/KIND.txt` (see tests/golden/README.md).
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>
#include <vector>

#include "lander/fw/arith_check.hpp"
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

namespace {
__extension__ typedef unsigned __int128 U128;
namespace ac = lander::fw::arith_check;
std::vector<std::pair<double, double>> multiplied, divided;  // every operand pair, in call order

// A finite nonzero normal double as m * 2^e with m a 53-bit integer.
std::uint64_t significand_of(double d, int& e) {
  std::uint64_t b;
  std::memcpy(&b, &d, sizeof b);
  e = static_cast<int>((b >> 52) & 0x7FF) - 1075;
  return (b & 0x000FFFFFFFFFFFFFULL) | (1ULL << 52);
}
int bit_length(U128 x) {
  int n = 0;
  for (; x != 0; x >>= 1) ++n;
  return n;
}
bool normal(double d) { return std::isnormal(d); }
// The product of two normal doubles rounded from its exact integer value, ties to even or away from
// zero, and where its rounded-off bits stood against half an ulp (-1 below, 0 a tie, 1 above).
// Only for products that stay normal.
double rounded_product(double x, double y, bool ties_to_even, int* against_half = nullptr) {
  int ex = 0, ey = 0;
  const U128 p = static_cast<U128>(significand_of(x, ex)) * significand_of(y, ey);
  const int dropped = bit_length(p) - 53;
  const U128 rest = p & ((static_cast<U128>(1) << dropped) - 1), half = static_cast<U128>(1) << (dropped - 1);
  if (against_half) *against_half = rest < half ? -1 : (rest == half ? 0 : 1);
  auto kept = static_cast<std::uint64_t>(p >> dropped);
  if (rest > half || (rest == half && (!ties_to_even || (kept & 1)))) ++kept;
  return std::copysign(std::ldexp(static_cast<double>(kept), ex + ey + dropped), x * y);
}
}  // namespace

TEST_CASE("the arithmetic check's rounding groups reach ties, exact quotients and their neighbours") {
  // Random operands almost never give an exact tie or an exact quotient; mul_round and div_exact
  // are built to. Checked with exact integer products, and the host's results against them.
  multiplied.clear();
  divided.clear();
  ac::Ops ops = ac::kPlatformOps;
  ops.mul = [](double a, double b) {
    multiplied.emplace_back(a, b);
    return a * b;
  };
  ops.div = [](double a, double b) {
    divided.emplace_back(a, b);
    return a / b;
  };
  std::uint64_t digests[ac::kGroups];
  ac::digests(ops, digests);
  char name[16];
  constexpr int kMulRound = 2 * ac::kShifts + 9;  // then div_exact, then the elementary functions
  REQUIRE(std::string(ac::group_name(kMulRound, name)) == "mul_round");
  REQUIRE(std::string(ac::group_name(kMulRound + 1, name)) == "div_exact");
  REQUIRE(std::string(ac::group_name(ac::kGroups - 1, name)) == "normal_cdf");

  // mul, mul_tiny, then mul_round's two products a case.
  REQUIRE(multiplied.size() == 4 * ac::kCasesPerGroup);
  int ties = 0, below = 0, above = 0;
  for (std::size_t i = 2 * ac::kCasesPerGroup; i < multiplied.size(); ++i) {
    const auto [x, y] = multiplied[i];
    int against_half = 0;
    CHECK(x * y == rounded_product(x, y, true, &against_half));  // the host rounds to nearest even
    ties += against_half == 0;
    below += against_half < 0;
    above += against_half > 0;
  }
  INFO("ties " << ties << " below " << below << " above " << above);
  CHECK(ties > ac::kCasesPerGroup / 2);  // about a third of the 512 products
  CHECK(below > ac::kCasesPerGroup / 4);
  CHECK(above > ac::kCasesPerGroup / 4);

  // A platform that rounds ties away from zero passes the random products and fails mul_round.
  ac::Ops away = ac::kPlatformOps;
  away.mul = [](double a, double b) {
    const double p = a * b;
    return normal(a) && normal(b) && normal(p) ? rounded_product(a, b, false) : p;
  };
  std::uint64_t away_digests[ac::kGroups];
  ac::digests(away, away_digests);
  for (int g = 0; g < ac::kGroups; ++g) {
    INFO("group " << ac::group_name(g, name));
    CHECK((away_digests[g] != digests[g]) == (g == kMulRound));
  }

  // div, div_tiny, then div_exact's three quotients a case (two when a = 1).
  REQUIRE(divided.size() > 2 * ac::kCasesPerGroup + 2 * ac::kCasesPerGroup);
  int exact = 0, inexact = 0;
  for (std::size_t i = 2 * ac::kCasesPerGroup; i < divided.size(); ++i) {
    const auto [a, b] = divided[i];
    const double q = a / b;
    (std::fma(q, b, -a) == 0.0 ? exact : inexact) += 1;
  }
  INFO("exact quotients " << exact << ", inexact " << inexact);
  CHECK(exact >= ac::kCasesPerGroup);
  CHECK(inexact > ac::kCasesPerGroup);
}

TEST_CASE("controller-in-the-loop golden commands are reproduced bit for bit") {
  std::ifstream in(std::string(LANDER_GOLDEN_DIR) + "/policy_h15.llpb", std::ios::binary);
  REQUIRE(in);
  const std::vector<std::uint8_t> blob(std::istreambuf_iterator<char>(in), {});
  compare_with_golden(lander::learn::golden_controller(blob), "controller.txt");
}
