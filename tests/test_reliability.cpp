// Hostile input (docs/reliability.md): the controller's property test over 10^6 random and
// adversarial observations, the blob corruption matrices (every header and directory bit, every
// payload byte, each with the exact error value), and regression tests for what the fuzzers found.
#include <catch2/catch.hpp>
#include <fcntl.h>
#include <sys/ioctl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <bit>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <sstream>
#include <thread>
#include <tuple>
#include <vector>

#include "lander/fw/controller.hpp"
#include "lander/fw/crc32.hpp"
#include "blob_edit.hpp"
#include "lander/learn/blob_writer.hpp"
#include "lander/learn/files.hpp"
#include "lander/learn/trainer.hpp"

using namespace lander;
using namespace lander::learn;
using fw::BlobError;
using namespace fw::blob_layout;
namespace fs = std::filesystem;

namespace {

// Under ASan+UBSan the property test flies a quarter of the stream (about 12 s instead of 50 s);
// the full 10^6 run natively in the release and clang builds.
#if defined(__SANITIZE_ADDRESS__)
constexpr bool kSanitized = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr bool kSanitized = true;
#else
constexpr bool kSanitized = false;
#endif
#else
constexpr bool kSanitized = false;
#endif

// The paper's tile coder with a 2^8-row table: the same 2,300-feature encoder, blobs of a few KiB.
struct SmallConfig {
  static constexpr fw::TileCoderConfig value = [] {
    fw::TileCoderConfig c = fw::kPaperConfig;
    c.hash_bits = 8;
    return c;
  }();
};
// The 1-subsets only: 156 raw features, an unhashed table, so an index is in range only because
// the encoder reduced every tile index mod T (no mask hides a stray one).
struct SinglesConfig {
  static constexpr fw::TileCoderConfig value = [] {
    fw::TileCoderConfig c = fw::kPaperConfig;
    c.hash_bits = 8;
    c.subset_sizes = fw::subset_bits({1});
    return c;
  }();
};
static_assert(!fw::make_layout(SinglesConfig::value).hashed);

// Weights spread so that mu lands inside the bounds and beyond them on both sides; f32-exact.
ParameterTable spread_table(const fw::TileCoderConfig& c, std::uint64_t seed) {
  const TileCoder coder(c);
  ParameterTable t(coder.layout().table_size, coder.weights().sum, AgentOptions{});
  fw::Rng rng(seed);
  for (std::uint32_t i = 0; i < t.size(); ++i) {
    ParamRow& r = t.data()[i];
    r.p[kCritic] = 0.0;
    r.p[kThrustMu] = static_cast<float>(rng.uniform(-1.5, 1.8));
    r.p[kRcsMu] = static_cast<float>(rng.uniform(-0.05, 0.05));
    r.p[kThrustS] = static_cast<float>(rng.uniform(-0.3, 0.3));
    r.p[kRcsS] = static_cast<float>(rng.uniform(-0.3, 0.3));
  }
  return t;
}

using test::check;
using test::poke;
using test::reseal;

template <class T>
T peek(const std::vector<std::uint8_t>& b, std::size_t at) {
  T v;
  std::memcpy(&v, b.data() + at, sizeof v);
  return v;
}

// ---------------------------------------------------------------------------------------------
// Adversarial observations

// Values that break naive encoders: NaNs (quiet, negative, signalling payloads), infinities, the
// extremes and denormals of double, negative zero.
std::vector<double> special_values() {
  const double inf = std::numeric_limits<double>::infinity();
  const double dmax = std::numeric_limits<double>::max();
  const double dmin = std::numeric_limits<double>::min();
  const double tiny = std::numeric_limits<double>::denorm_min();
  return {std::numeric_limits<double>::quiet_NaN(), -std::numeric_limits<double>::quiet_NaN(),
          std::bit_cast<double>(0x7FF0000000000001ULL), std::bit_cast<double>(0xFFF8DEADBEEF0001ULL),
          inf, -inf, dmax, -dmax, 1e300, -1e300, 1e30, -1e30, 1e9, -1e9, dmin, -dmin, dmin / 2, -dmin / 2,
          tiny, -tiny, 0.0, -0.0};
}

// Every tile and offset boundary of variable v (k w / n for every k that matters, and the doubles
// on either side), the clamp bounds and their neighbours, and for a wrapping variable every wrap
// point over a few turns and the edges of the encoder's 2^30-turn range.
std::vector<double> boundary_values(const fw::VariableSpec& s) {
  std::vector<double> out;
  auto add = [&out](double x) {
    out.push_back(x);
    out.push_back(std::nextafter(x, -INFINITY));
    out.push_back(std::nextafter(x, INFINITY));
  };
  const int span = s.wraps ? 3 * s.tiles * s.offsets : (s.tiles + 1) * s.offsets;
  for (int k = -span; k <= span; ++k) add(k * s.width / s.offsets);
  if (s.wraps) {
    for (int turn = -4; turn <= 4; ++turn) add(turn * s.tiles * s.width);
    add(fw::kMaxWrapTurns * s.width);
    add(-fw::kMaxWrapTurns * s.width);
  } else {
    add(s.lo);
    add(s.hi);
  }
  return out;
}

struct ObservationSource {
  fw::Rng rng;
  std::vector<double> special;
  std::array<std::vector<double>, fw::kVariables> boundary;
  ObservationSource(std::uint64_t seed, const fw::TileCoderConfig& c) : rng(seed), special(special_values()) {
    for (int v = 0; v < fw::kVariables; ++v) {
      boundary[static_cast<std::size_t>(v)] = boundary_values(c.variables[static_cast<std::size_t>(v)]);
    }
  }
  double pick(const std::vector<double>& from) {
    return from[static_cast<std::size_t>(rng.next() % from.size())];
  }
  // Each component independently: an ordinary value (60 %), a boundary value (25 %) or a special
  // one (15 %), so most observations carry at least one hostile component.
  fw::Observation next() {
    static constexpr double kRange[fw::kVariables] = {40, 25, 10, 10, 8, 2};
    fw::Observation o;
    for (int v = 0; v < fw::kVariables; ++v) {
      const std::uint64_t r = rng.next() % 100;
      const auto i = static_cast<std::size_t>(v);
      o[i] = r < 60 ? rng.uniform(-kRange[i], kRange[i]) : r < 85 ? pick(boundary[i]) : pick(special);
    }
    return o;
  }
};

std::uint8_t expected_status(const fw::TileCoderConfig& c, const fw::Observation& o) {
  std::uint8_t s = fw::kControlOk;
  for (int v = 0; v < fw::kVariables; ++v) {
    const double x = o[static_cast<std::size_t>(v)];
    const fw::VariableSpec& spec = c.variables[static_cast<std::size_t>(v)];
    if (!std::isfinite(x)) {
      s |= fw::kControlNonFinite;
    } else if (spec.wraps && !(std::abs(x / spec.width) <= fw::kMaxWrapTurns)) {
      s |= fw::kControlOutOfRange;
    }
  }
  return s;
}

// Flies a controller over a stream of observations and counts every broken promise; the first one
// is kept for the report (Catch assertions in a 10^6 loop would cost more than the controller).
template <class Ctrl>
struct PropertyRun {
  PropertyRun(Ctrl& c, const std::uint32_t* i) : ctrl(c), indices(i) {}
  Ctrl& ctrl;
  const std::uint32_t* indices;
  std::uint64_t steps = 0, faults = 0, non_finite = 0, out_of_range = 0, mirrored = 0, clamped = 0, failures = 0;
  std::string first_failure;
  bool any_valid = false;
  fw::Command last{};

  void fail(const fw::Observation& o, const fw::Command& c, const char* what) {
    if (failures++ == 0) {
      std::ostringstream m;
      m.precision(17);
      m << what << " at step " << steps << ": observation (";
      for (double x : o) m << x << " ";
      m << ") -> thrust " << c.thrust << " rcs " << c.rcs << " status " << int(c.status);
      first_failure = m.str();
    }
  }

  void step(const fw::Observation& o) {
    const fw::PolicyView& p = ctrl.policy();
    const fw::Layout& layout = ctrl.layout();
    const fw::Command c = ctrl.step(o);
    ++steps;
    const std::uint8_t want = expected_status(layout.config, o);
    if (!std::isfinite(c.thrust) || !std::isfinite(c.rcs)) fail(o, c, "non-finite command");
    if (!(c.thrust >= p.thrust.a_min && c.thrust <= p.thrust.a_max)) fail(o, c, "thrust out of bounds");
    if (!(c.rcs >= p.rcs.a_min && c.rcs <= p.rcs.a_max)) fail(o, c, "rcs out of bounds");
    if (c.status != want) fail(o, c, "wrong status");
    for (std::uint32_t i = 0; i < layout.active; ++i) {
      if (indices[i] >= layout.table_size) {
        fail(o, c, "table index out of range");
        break;
      }
    }
    if (c.status != fw::kControlOk) {
      ++faults;
      non_finite += (c.status & fw::kControlNonFinite) != 0;
      out_of_range += (c.status & fw::kControlOutOfRange) != 0;
      const fw::Command held = any_valid ? last : fw::kInitialFallback;
      if (c.thrust != held.thrust || c.rcs != held.rcs) fail(o, c, "a fault did not hold the last valid command");
    } else {
      any_valid = true;
      last = c;
      mirrored += o[fw::kX] < 0.0;
      clamped += c.thrust == p.thrust.a_min || c.thrust == p.thrust.a_max;
    }
  }
};

template <class Config>
struct Flyer {
  typename fw::Controller<Config>::Workspace ws;
  fw::Controller<Config> ctrl{ws};
  std::vector<std::uint8_t> blob;
  Flyer(const ParameterTable& table, Dtype dtype, bool sigma, typename fw::Controller<Config>::Mode mode) {
    blob = make_blob(Config::value, table, true, {dtype, sigma});
    REQUIRE(ctrl.load(blob.data(), blob.size(), mode, 42) == BlobError::ok);
  }
  PropertyRun<fw::Controller<Config>> run() { return PropertyRun<fw::Controller<Config>>(ctrl, ws.indices); }
};

template <class Run>
void report(const char* name, const Run& r) {
  INFO(name << ": " << r.first_failure);
  CHECK(r.failures == 0);
  std::printf("property %s: %llu steps, %llu faults (%llu non-finite, %llu out of range), %llu mirrored, "
              "%llu thrust at a bound\n",
              name, static_cast<unsigned long long>(r.steps), static_cast<unsigned long long>(r.faults),
              static_cast<unsigned long long>(r.non_finite), static_cast<unsigned long long>(r.out_of_range),
              static_cast<unsigned long long>(r.mirrored), static_cast<unsigned long long>(r.clamped));
}

}  // namespace

// ---------------------------------------------------------------------------------------------

TEST_CASE("controller property: 10^6 random and adversarial observations", "[reliability][heavy]") {
  // (2.5 x 10^5 under ASan+UBSan: see kSanitized)
  using Small = fw::Controller<SmallConfig>;
  const ParameterTable table = spread_table(SmallConfig::value, 11);
  const ParameterTable singles_table = spread_table(SinglesConfig::value, 12);
  Flyer<SmallConfig> greedy(table, Dtype::f32, false, Small::Mode::greedy);
  Flyer<SmallConfig> quantised(table, Dtype::i16, false, Small::Mode::greedy);
  Flyer<SmallConfig> sampled(table, Dtype::f32, true, Small::Mode::stochastic);
  Flyer<SinglesConfig> singles(singles_table, Dtype::f32, false, fw::Controller<SinglesConfig>::Mode::greedy);
  auto g = greedy.run();
  auto q = quantised.run();
  auto s = sampled.run();
  auto u = singles.run();
  const TileCoder coder(SmallConfig::value);
  ObservationSource source(2024, SmallConfig::value);
  constexpr int kSteps = kSanitized ? 250'000 : 1'000'000;
  std::uint64_t compared = 0, differed = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < kSteps; ++i) {
    const fw::Observation o = source.next();
    g.step(o);
    u.step(o);
    // The other modes and the learner's greedy action on a sample of the same stream.
    if (i % 10 == 0) {
      q.step(o);
      s.step(o);
    }
    if (i % 64 == 0 && expected_status(SmallConfig::value, o) == fw::kControlOk) {
      const sim::Action a = greedy_action(coder, table.data(), o);
      ++compared;
      differed += a.thrust != g.last.thrust || a.rcs != g.last.rcs;
    }
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("property: %d observations in %.2f s\n", kSteps, seconds);
  report("f32 greedy", g);
  report("1-subsets unhashed", u);
  report("i16 greedy", q);
  report("f32 stochastic", s);
  CHECK(differed == 0);
  CHECK(compared > 2000);
  // The stream really is hostile: many faults of both kinds, and many valid commands on both
  // sides of x = 0 and at the thrust bounds.
  const std::uint64_t n = kSteps;
  CHECK(g.non_finite > n / 10);
  CHECK(g.out_of_range > n / 100);
  CHECK(g.steps - g.faults > n / 2);
  CHECK(g.mirrored > n / 10);
  CHECK(g.clamped > n / 100);
}

TEST_CASE("a loaded controller's fallback lies inside its blob's bounds", "[reliability]") {
  // Found by fuzz_blob: the fallback (1.622, 0) was returned as is, outside bounds that exclude it.
  const ParameterTable table = spread_table(SmallConfig::value, 13);
  auto b = make_blob(SmallConfig::value, table, true, {Dtype::f32, false});
  poke<double>(b, kThrustBounds, 2.0);  // thrust a_min above 1.622 (RCS ranges are symmetric: 0 is in)
  reseal(b);
  static fw::Controller<SmallConfig>::Workspace ws;
  fw::Controller<SmallConfig> ctrl(ws);
  REQUIRE(ctrl.load(b.data(), b.size()) == BlobError::ok);
  const fw::Command c = ctrl.step({NAN, 1, 1, 1, 1, 1});
  CHECK(c.status == fw::kControlNonFinite);
  CHECK(c.thrust == 2.0);
  CHECK(c.rcs == 0.0);
  // The paper's bounds contain the fallback: unchanged there.
  const auto good = make_blob(SmallConfig::value, table, true, {Dtype::f32, false});
  REQUIRE(ctrl.load(good.data(), good.size()) == BlobError::ok);
  const fw::Command d = ctrl.step({1, 1, INFINITY, 1, 1, 1});
  CHECK(d.thrust == fw::kInitialFallback.thrust);
  CHECK(d.rcs == fw::kInitialFallback.rcs);
}

TEST_CASE("a clamp range wider than 2^30 tiles is an invalid configuration", "[reliability]") {
  // Found by fuzz_blob: a denormal tile width made floor(c / width) infinite, and its conversion
  // to int32 undefined behaviour inside the encoder.
  fw::TileCoderConfig c = fw::kPaperConfig;
  c.variables[fw::kVy].width = 5.3e-315;
  CHECK(fw::validate(c) == fw::ConfigError::bad_range);
  const double edge = c.variables[fw::kVy].hi / fw::kMaxClampTurns;  // exactly 2^30 tiles to either bound
  c.variables[fw::kVy].width = edge;
  CHECK(fw::validate(c) == fw::ConfigError::ok);
  c.variables[fw::kVy].width = std::nextafter(edge, 0.0);
  CHECK(fw::validate(c) == fw::ConfigError::bad_range);
  // A wrapping variable has no clamp range: any finite width is fine (beyond 2^30 turns its inputs
  // are reported out of range instead).
  c = fw::kPaperConfig;
  c.variables[fw::kTheta].width = 1e-300;
  CHECK(fw::validate(c) == fw::ConfigError::ok);
  // And such a blob is refused with bad_config even with its CRC and fingerprint made consistent.
  fw::TileCoderConfig small = SmallConfig::value;
  auto b = make_blob(small, spread_table(small, 14), true, {Dtype::f32, false});
  poke<double>(b, kVariableSpecs + fw::kVy * kVariableBytes, 5.3e-315);
  small.variables[fw::kVy].width = 5.3e-315;
  poke<std::uint64_t>(b, kFingerprint, fw::config_fingerprint(small));
  reseal(b);
  CHECK(check(b) == BlobError::bad_config);
}

TEST_CASE("config.json integers must be JSON integers in range", "[reliability]") {
  // Found by fuzz_config: a float such as 1.8e20 read with get<int>() is undefined behaviour.
  TrainOptions o;
  o.coder.hash_bits = 12;
  const std::string good = config_json(o);
  CHECK(options_from_config_json(good).coder.hash_bits == 12);
  auto with = [&good](const std::string& key, const std::string& value) {
    const std::size_t at = good.find("\"" + key + "\"");
    REQUIRE(at != std::string::npos);
    const std::size_t colon = good.find(':', at), end = good.find_first_of(",\n}", colon);
    return good.substr(0, colon + 1) + " " + value + good.substr(end);
  };
  for (const auto& [key, value] : std::vector<std::pair<std::string, std::string>>{
           {"workers", "1.8446744073709552e20"}, {"workers", "2.5"}, {"workers", "4294967297"},
           {"hash_bits", "-1e300"}, {"episodes", "-1"}, {"episodes", "1e3"}, {"seed", "true"},
           {"checkpoint_every", "0.5"}}) {
    INFO(key << " = " << value);
    CHECK_THROWS_AS(options_from_config_json(with(key, value)), std::runtime_error);
  }
  CHECK(options_from_config_json(with("workers", "2")).workers == 2);
  CHECK(options_from_config_json(with("seed", "18446744073709551615")).seed == 18446744073709551615ULL);
  // critic_v0 has no flag, but a hand-edited config.json sets it: 1e300 overflowed the f32 table.
  CHECK_THROWS_WITH(options_from_config_json(with("critic_v0", "1e300")), Catch::Contains("critic_v0"));
  CHECK(options_from_config_json(with("critic_v0", "-3.5")).agent.critic_v0 == -3.5);
}

TEST_CASE("episodes.csv rows: non-finite or malformed values are refused, naming the row", "[reliability]") {
  // A resumed run read `1e300000000000000000` as infinity and wrote "cumulative_return":null.
  const std::string header = kEpisodesHeader;
  const std::string row1 = "1,-1.5365719657225081,crashed,11,-9.9377060706117195,1.6521151284305806,3.5325891866226922\n";
  const std::string row2 = "2,-2.8802253121431654,landed,7,-22.436582430673326,1.5007477078104972,1.7226020687248149\n";
  const std::vector<EpisodeRecord> rows = parse_episodes_csv(header + row1 + row2, 2, "RUN/episodes.csv");
  REQUIRE(rows.size() == 2);
  CHECK(rows[1].ret == -2.8802253121431654);
  CHECK(rows[1].outcome == sim::Outcome::landed);
  CHECK(rows[1].decisions == 7);
  CHECK(rows[1].fuel == 1.7226020687248149);
  const auto second_row_as = [&](const std::string& from, const std::string& to) {
    std::string r = row2;
    const std::size_t at = r.find(from);
    REQUIRE(at != std::string::npos);
    return header + row1 + r.replace(at, from.size(), to);
  };
  for (const auto& [from, to, why] : std::vector<std::tuple<std::string, std::string, std::string>>{
           {"-2.8802253121431654", "1e300000000000000000", "bad return"},  // overflows to infinity
           {"-2.8802253121431654", "inf", "bad return"},
           {"-2.8802253121431654", "nan", "bad return"},
           {"-2.8802253121431654", " -2.88", "bad return"},
           {"-22.436582430673326", "-1e999", "bad final_x"},
           {"1.5007477078104972", "infinity", "bad peak_impact"},
           {"1.7226020687248149", "1.7x", "bad fuel"},
           {"landed", "landex", "bad outcome"},  // sscanf's %[a-z] took it, as "flying"
           {",7,", ",-7,", "bad decisions"},
           {"2,", "+2,", "bad episode number"},
           {"2,", "3,", "episode number out of order"},
           {"1.7226020687248149", "1.7226020687248149,0", "more than 7 fields"},  // sscanf ignored the rest
           {",7,", ",", "fewer than 7 fields"}}) {
    INFO(from << " -> " << to);
    CHECK_THROWS_WITH(parse_episodes_csv(second_row_as(from, to), 2, "RUN/episodes.csv"),
                      "RUN/episodes.csv: row 2 (line 3): " + why);
  }
  CHECK_THROWS_WITH(parse_episodes_csv("episode,retuRN,outcome,decisions,final_x,peak_impact,fuel\n" + row1, 1, "RUN/episodes.csv"),
                    "RUN/episodes.csv: line 1 is not the episode log's header");
  CHECK_THROWS_WITH(parse_episodes_csv(header + row1, 2, "RUN/episodes.csv"), "RUN/episodes.csv holds 1 episodes, the checkpoint 2");
  // A row cut inside its last number still has seven valid fields: its missing line end refuses it.
  CHECK_THROWS_WITH(parse_episodes_csv(header + row1 + row2.substr(0, row2.size() - 5), 2, "RUN/episodes.csv"),
                    "RUN/episodes.csv: row 2 (line 3): no line end (a row cut short)");
  CHECK(parse_episodes_csv(header, 0, "RUN/episodes.csv").empty());
}

TEST_CASE("file inputs: a size limit from st_size or while reading, no open that waits for a FIFO's writer", "[reliability]") {
  const fs::path dir = fs::temp_directory_path() / ("lander-inputs-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  constexpr InputKind kSmall{"a small input", 1000};
  constexpr InputKind kRegular{"a run's file", 1000, true};
  // A regular file: refused from its size, before it is read.
  const fs::path big = dir / "big";
  write_file_atomically(big, std::string(1001, 'x'));
  CHECK_THROWS_WITH(read_text_file(big, kSmall), big.string() + ": more than 1000 bytes, the limit for a small input");
  write_file_atomically(big, std::string(1000, 'x'));
  CHECK(read_text_file(big, kSmall).size() == 1000);
  CHECK(read_text_file(big, kRegular).size() == 1000);
  // Anything else: while reading (it read /dev/zero until std::bad_alloc).
  CHECK_THROWS_WITH(read_text_file("/dev/zero", kSmall), "/dev/zero: more than 1000 bytes, the limit for a small input");
  CHECK_THROWS_WITH(read_text_file("/dev/zero", kRegular), "/dev/zero: a run's file must be a regular file");
  // A FIFO that no process writes to: refused after a short wait, never a hang.
  const fs::path fifo = dir / "fifo";
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  const auto t0 = std::chrono::steady_clock::now();
  CHECK_THROWS_WITH(read_text_file(fifo, kRegular), fifo.string() + ": a run's file must be a regular file");
  CHECK_THROWS_WITH(read_text_file(fifo, kSmall), fifo.string() + ": no process wrote to this FIFO within 2 s");
  CHECK(std::chrono::steady_clock::now() - t0 < std::chrono::seconds(10));
  // A FIFO with a writer has no size to check first: the limit holds to the byte while reading.
  // The test is the writer: it holds the FIFO open read-write and fills it before the reader
  // opens, so the reader never waits on a thread's scheduling (a writer thread not run within the
  // reader's 2 s failed the case and then blocked in its open for ever). The input ends when the
  // reader has drained the FIFO and the last writer closes it.
  for (const std::size_t bytes : {std::size_t{1000}, std::size_t{1001}}) {
    INFO(bytes << " bytes through the FIFO");
    const int held = ::open(fifo.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
    REQUIRE(held >= 0);
    const std::string data(bytes, 'y');
    REQUIRE(::write(held, data.data(), data.size()) == static_cast<ssize_t>(bytes));
    std::thread closer([held] {
      const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
      int unread = 1;
      while (::ioctl(held, FIONREAD, &unread) == 0 && unread > 0 && std::chrono::steady_clock::now() < deadline) {
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
      ::close(held);
    });
    if (bytes == 1000) {
      CHECK(read_text_file(fifo, kSmall) == data);
    } else {
      CHECK_THROWS_WITH(read_text_file(fifo, kSmall), fifo.string() + ": more than 1000 bytes, the limit for a small input");
    }
    closer.join();
  }
  fs::remove_all(dir);
}

// ---------------------------------------------------------------------------------------------
// Blob corruption matrices

namespace {

// The error a blob reader must report for one flipped bit when the CRC is NOT recomputed: the
// fields read before the CRC give their own errors, everything else is a CRC mismatch.
BlobError raw_flip_error(std::size_t at, int bit, const std::vector<std::uint8_t>& good) {
  if (at < kVersion) return BlobError::bad_magic;
  if (at < kHeaderBytes) return BlobError::unsupported_version;
  if (at < kByteOrder) return BlobError::bad_size;  // header length no longer 384
  if (at < kTotalBytes) return BlobError::bad_size;  // one flip never yields the byte-swapped mark
  if (at < kFingerprint) {
    const std::uint32_t total = peek<std::uint32_t>(good, kTotalBytes) ^ (1u << (8 * (at - kTotalBytes) + bit));
    return total > good.size() ? BlobError::truncated : BlobError::bad_size;
  }
  return BlobError::crc_mismatch;
}

bool bounds_ok(const std::vector<std::uint8_t>& b, std::size_t at) {
  const double a_min = peek<double>(b, at), a_max = peek<double>(b, at + 8);
  const double s_min = peek<double>(b, at + 16), s_max = peek<double>(b, at + 24);
  return std::isfinite(a_min) && std::isfinite(a_max) && std::isfinite(s_min) && std::isfinite(s_max) &&
         a_min < a_max && 0.0 < s_min && s_min < s_max;
}

// The error for one flipped bit at `at` after the CRC was recomputed (so only the semantic checks
// stand between the flip and an accepted blob); `b` is the flipped, resealed blob. Documented in
// docs/reliability.md: which flips only the CRC can catch.
BlobError resealed_flip_error(std::size_t at, const std::vector<std::uint8_t>& good, const std::vector<std::uint8_t>& b,
                              int bit) {
  const std::uint32_t count = peek<std::uint32_t>(good, kTableCount);
  const std::uint32_t payload = peek<std::uint32_t>(good, kPayloadOffset);
  const std::uint32_t payload_bytes = peek<std::uint32_t>(good, kPayloadBytes);
  const std::size_t directory_end = fw::kBlobHeaderBytes + count * fw::kBlobDirectoryEntryBytes;
  if (at < kFingerprint) return raw_flip_error(at, bit, good);
  if (at < kPayloadOffset) return BlobError::bad_config;  // fingerprint no longer the configuration's
  if (at < kVariableSpecs) return BlobError::bad_size;    // payload offset or length inconsistent
  if (at <= kSubsets) return BlobError::bad_config;  // the variables (bytes 33-39 of each must be zero), subsets
  if (at == kFlags) return bit == 0 ? BlobError::ok : BlobError::bad_config;  // bit 0: the truncation flag
  if (at < kThrustBounds) return BlobError::bad_config;  // reserved zeros, hash bits, exponent, lambda, ...
  if (at < kRcsBounds) return bounds_ok(b, kThrustBounds) ? BlobError::ok : BlobError::bad_bounds;
  if (at < kTableCount) {  // and symmetric: the controller mirrors the RCS command
    return bounds_ok(b, kRcsBounds) && peek<double>(b, kRcsBounds) == -peek<double>(b, kRcsBounds + 8)
               ? BlobError::ok
               : BlobError::bad_bounds;
  }
  if (at < kTableEntries) {
    const std::uint32_t n = peek<std::uint32_t>(b, kTableCount);
    if (n < 2 || n > fw::kBlobMaxTables) return BlobError::bad_table;
    REQUIRE(fw::kBlobHeaderBytes + n * fw::kBlobDirectoryEntryBytes > payload);  // the only other case here
    return BlobError::bad_size;
  }
  if (at < fw::kBlobHeaderBytes) return BlobError::bad_table;  // table length
  if (at < directory_end) {
    const std::size_t entry = fw::kBlobHeaderBytes + (at - fw::kBlobHeaderBytes) / fw::kBlobDirectoryEntryBytes * fw::kBlobDirectoryEntryBytes;
    const std::size_t in_entry = at - entry;
    const auto type = static_cast<fw::TableType>(peek<std::uint32_t>(good, entry + kEntryType));
    if (in_entry < kEntryType + 4) return BlobError::bad_table;  // name or type
    if (in_entry < kEntryScale) return BlobError::bad_table;     // must be zero
    if (in_entry < kEntryOffset) {
      const double scale = peek<double>(b, entry + kEntryScale);
      if (type == fw::TableType::f32) return BlobError::scale_out_of_range;  // must be exactly 1
      return std::isfinite(scale) && scale > 0.0 && scale <= fw::kBlobMaxScale ? BlobError::ok
                                                                                : BlobError::scale_out_of_range;
    }
    if (in_entry < kEntryBytes) {
      const std::uint64_t offset = peek<std::uint32_t>(b, entry + kEntryOffset);
      const std::uint64_t bytes = peek<std::uint32_t>(b, entry + kEntryBytes);
      if (offset % fw::kBlobPayloadAlign != 0) return BlobError::bad_table;
      if (offset < payload || offset + bytes > std::uint64_t{payload} + payload_bytes) return BlobError::bad_size;
      // Moved to another aligned place inside the payload: the tables fill it end to end, so the
      // moved one overlaps another.
      return BlobError::bad_size;
    }
    if (in_entry < kEntryBytes + 4) return BlobError::bad_table;  // table length
    return BlobError::bad_table;                                  // must be zero
  }
  if (at < payload) return BlobError::bad_size;  // the zeros before the payload
  return BlobError::ok;                          // weights: the caller checks finiteness
}

struct MatrixCount {
  std::size_t flips = 0;
  std::map<BlobError, std::size_t> by_error;
};

void print_counts(const char* name, const MatrixCount& m) {
  std::printf("corruption matrix %s: %zu flips:", name, m.flips);
  for (const auto& [e, n] : m.by_error) std::printf(" %s %zu;", fw::to_string(e), n);
  std::printf("\n");
}

void run_matrices(const std::vector<std::uint8_t>& good, const char* name) {
  REQUIRE(check(good) == BlobError::ok);
  const std::uint32_t payload = peek<std::uint32_t>(good, kPayloadOffset);
  const std::size_t crc_at = good.size() - 4;
  // resealed_flip_error assumes the tables fill the payload end to end.
  std::uint64_t table_bytes = 0;
  for (std::uint32_t i = 0; i < peek<std::uint32_t>(good, kTableCount); ++i) {
    table_bytes += peek<std::uint32_t>(good, fw::kBlobHeaderBytes + i * fw::kBlobDirectoryEntryBytes + kEntryBytes);
  }
  REQUIRE(table_bytes == peek<std::uint32_t>(good, kPayloadBytes));
  MatrixCount raw, resealed;
  std::vector<std::uint8_t> b = good;
  // Every bit of the header, the directory and the padding up to the payload; every bit of the CRC.
  auto header_bit = [&](std::size_t at, int bit) {
    b[at] ^= static_cast<std::uint8_t>(1u << bit);
    const BlobError want = raw_flip_error(at, bit, good);
    const BlobError got = check(b);
    if (got != want) FAIL_CHECK(name << ": raw flip of byte " << at << " bit " << bit << ": " << fw::to_string(got)
                                     << ", expected " << fw::to_string(want));
    ++raw.flips;
    ++raw.by_error[got];
    if (at < crc_at) {
      reseal(b);
      const BlobError want2 = resealed_flip_error(at, good, b, bit);
      const BlobError got2 = check(b);
      if (got2 != want2) {
        FAIL_CHECK(name << ": resealed flip of byte " << at << " bit " << bit << ": " << fw::to_string(got2)
                        << ", expected " << fw::to_string(want2));
      }
      ++resealed.flips;
      ++resealed.by_error[got2];
    }
    b = good;
  };
  for (std::size_t at = 0; at < payload; ++at) {
    for (int bit = 0; bit < 8; ++bit) header_bit(at, bit);
  }
  for (std::size_t at = crc_at; at < good.size(); ++at) {
    for (int bit = 0; bit < 8; ++bit) header_bit(at, bit);
  }
  // Every payload byte inverted: a CRC mismatch as written; resealed, the weights' own check.
  fw::PolicyView view;
  REQUIRE(fw::read_blob(good.data(), good.size(), view) == BlobError::ok);
  const bool f32 = view.tables[fw::kThrustMu].type == fw::TableType::f32;
  for (std::size_t at = payload; at < crc_at; ++at) {
    b[at] ^= 0xFF;
    const BlobError got = check(b);
    if (got != BlobError::crc_mismatch) FAIL_CHECK(name << ": payload byte " << at << ": " << fw::to_string(got));
    ++raw.flips;
    ++raw.by_error[got];
    reseal(b);
    const std::size_t word = at - (at - payload) % 4;
    const BlobError want = f32 && !std::isfinite(peek<float>(b, word)) ? BlobError::non_finite_weight : BlobError::ok;
    const BlobError got2 = check(b);
    if (got2 != want) FAIL_CHECK(name << ": resealed payload byte " << at << ": " << fw::to_string(got2));
    ++resealed.flips;
    ++resealed.by_error[got2];
    b = good;
  }
  print_counts((std::string(name) + ", as written").c_str(), raw);
  print_counts((std::string(name) + ", CRC recomputed").c_str(), resealed);
  CHECK(raw.by_error.count(BlobError::ok) == 0);  // with its CRC, no single flip goes unnoticed
  CHECK(raw.by_error[BlobError::crc_mismatch] > 0);
}

}  // namespace

TEST_CASE("blob corruption matrix: every header bit and payload byte, the exact error", "[reliability]") {
  const ParameterTable table = spread_table(SmallConfig::value, 15);
  // Four f32 tables (truncated policy), and two i16 tables (untruncated): both directory shapes,
  // both table types.
  run_matrices(make_blob(SmallConfig::value, table, true, {Dtype::f32, true}), "f32+sigma");
  run_matrices(make_blob(SmallConfig::value, table, false, {Dtype::i16, false}), "i16");
}
