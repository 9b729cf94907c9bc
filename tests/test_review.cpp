// Review probes: checkpoint corruption in the header is reported as corruption.
#include <catch2/catch.hpp>
#include <cstring>
#include <filesystem>
#include <unistd.h>

#include "lander/learn/files.hpp"
#include "lander/learn/trainer.hpp"

using namespace lander;
using namespace lander::learn;

namespace {
std::filesystem::path temp_dir(const std::string& name) {
  auto p = std::filesystem::temp_directory_path() / ("lander-review-" + name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p;
}
}  // namespace

TEST_CASE("review: a bit flipped in a checkpoint's header is reported as corruption") {
  TrainOptions o;
  o.episodes = 20;
  o.seed = 7;
  o.coder.hash_bits = 10;
  Trainer t(o);
  t.run_until(5);
  const auto dir = temp_dir("hdr");
  write_checkpoint(dir / "checkpoint", t, 0);
  const std::string good = read_text_file(dir / "checkpoint");
  // Header: magic 0..7, version 8..11, params 12..15, fingerprint 16..23, episodes 24..31,
  // csv_bytes 32..39, workers 40..43, rows 44..47.
  struct Flip {
    std::size_t byte;
    unsigned char mask;
  };
  const Flip flips[] = {{8, 0x04}, {16, 0x01}, {28, 0x01}, {12, 0x01}, {44, 0x01}};
  for (const Flip& f : flips) {
    std::string bad = good;
    bad[f.byte] = static_cast<char>(bad[f.byte] ^ f.mask);
    write_file_atomically(dir / "checkpoint", bad);
    Trainer u(o);
    INFO("byte " << f.byte);
    CHECK_THROWS_WITH(read_checkpoint(dir / "checkpoint", u), Catch::Contains("corrupt"));
  }
  // A checkpoint of another configuration is still named as such.
  TrainOptions other = o;
  other.coder.lambda = 0.5;
  write_file_atomically(dir / "checkpoint", good);
  Trainer v(other);
  CHECK_THROWS_WITH(read_checkpoint(dir / "checkpoint", v), Catch::Contains("another configuration"));
  TrainOptions bigger = o;
  bigger.coder.hash_bits = 11;
  Trainer w(bigger);
  CHECK_THROWS_WITH(read_checkpoint(dir / "checkpoint", w), Catch::Contains("another configuration"));
  // And one that holds more episodes than asked for, as such.
  TrainOptions fewer = o;
  fewer.episodes = 3;
  Trainer x(fewer);
  CHECK_THROWS_WITH(read_checkpoint(dir / "checkpoint", x), Catch::Contains("already holds 5"));
  std::filesystem::remove_all(dir);
}

#include "lander/sim/episode.hpp"

TEST_CASE("review: the RCS sign fixed at a decision is held even when x changes sign during the interval") {
  using namespace lander::sim;
  // Starts just left of x = 0 moving right: x crosses 0 within the first interval.
  const Pose p{-0.2, 15.0, 1.0, 0.0, 0.05, 0.01};
  Episode agent(Variant::original, Frame::agent), world(Variant::original, Frame::world);
  const Observation seen = agent.reset(p);
  world.reset(p);
  CHECK(seen[0] > 0.0);  // mirrored
  bool crossed = false;
  for (int d = 0; d < 3; ++d) {
    const double sign = world.lander().position().x() < 0.0 ? -1.0 : 1.0;
    agent.hold(Action{2.0, 0.1});
    world.hold(Action{2.0, sign * 0.1});
    for (int t = 0; t < kStepsPerDecision; ++t) {
      agent.tick();
      world.tick();
      crossed = crossed || (d == 0 && agent.lander().position().x() > 0.0 && t < kStepsPerDecision - 1);
      REQUIRE(agent.lander().applied_rcs() == world.lander().applied_rcs());
      REQUIRE(agent.lander().pose().theta == world.lander().pose().theta);
    }
  }
  CHECK(crossed);
}
