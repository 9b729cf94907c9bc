// `lander drop` and `lander sim`: the simulator on its own, for reference checks and debugging.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <stdexcept>

#include "cli.hpp"
#include "lander/learn/json_line.hpp"
#include "lander/sim/drop.hpp"

namespace lander::cli {

using learn::JsonLine;
namespace fs = std::filesystem;

void register_drop(CLI::App& app) {
  struct Args {
    double speed = 0.0, theta = 0.0, omega = 0.0;
    std::string variant = "original";
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("drop", "SPEC 1.4 drop test: feet on the ground, falling at --speed, no thrust, 2 s");
  cmd->add_option("--speed", args->speed, "Downward speed at the impact, m/s")->required()->check(finite_in(0.0, 1000.0));
  cmd->add_option("--theta", args->theta, "Attitude, rad")->check(finite_in(-1e3, 1e3));
  cmd->add_option("--omega", args->omega, "Angular velocity, rad/s")->check(finite_in(-1e3, 1e3));
  add_variant_option(*cmd, args->variant);
  add_math_option(*cmd);
  cmd->callback([args] {
    const sim::DropResult r = sim::drop_test(args->speed, args->theta, args->omega, parse_variant_option(args->variant));
    JsonLine j;
    j.add("peak_impact", r.peak_impact).add("crashed", r.crashed).add("landed", r.landed);
    if (r.settle_steps >= 0) {
      j.add("settle_steps", r.settle_steps);
    } else {
      j.add_raw("settle_steps", "null");
    }
    j.add("rest_height", r.rest_height);
    std::printf("%s\n", j.str().c_str());
  });
}

void register_sim(CLI::App& app) {
  struct Args {
    std::string state, commands, variant = "original";
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand(
      "sim", "Scripted flight: one JSON line per decision of the thrust,rcs rows of a CSV file (world frame)");
  cmd->add_option("--state", args->state, "Initial pose X,Y,VX,VY,THETA,OMEGA (use --state=-1,... for a negative x)")
      ->required()->check(given_value());
  cmd->add_option("--commands", args->commands,
                  "CSV file of thrust,rcs rows, one per decision (a pipe works too; - reads standard input)")
      ->required()->check(given_value());
  add_variant_option(*cmd, args->variant);
  add_math_option(*cmd);
  cmd->callback([args] {
    const std::vector<double> s = parse_numbers("--state", args->state, 6);
    // Finite is not enough: a speed of 1e200 m/s overflows the contact impulses to infinity. These
    // bounds are far beyond any flight (the episode ends 100 m from the pad) and keep every
    // quantity of the step finite.
    struct Bound {
      const char* name;
      double limit;
      const char* unit;
    };
    constexpr Bound kStateBounds[6] = {{"X", 1e4, "m"},     {"Y", 1e4, "m"},       {"VX", 1e3, "m/s"},
                                       {"VY", 1e3, "m/s"},  {"THETA", 1e3, "rad"}, {"OMEGA", 1e3, "rad/s"}};
    for (std::size_t i = 0; i < 6; ++i) {
      if (std::abs(s[i]) > kStateBounds[i].limit) {
        std::ostringstream m;
        m << "--state: " << kStateBounds[i].name << " = " << s[i] << " is outside [-" << kStateBounds[i].limit << ", "
          << kStateBounds[i].limit << "] " << kStateBounds[i].unit;
        throw UsageError(m.str());
      }
    }
    // A regular file or a pipe (a shell's `<(...)`, or - for standard input): a device would read
    // as no rows (/dev/null) or never end (/dev/zero).
    const std::string path = args->commands == "-" ? "/dev/stdin" : args->commands;
    std::error_code ec;
    const fs::file_status st = fs::status(path, ec);
    if (fs::exists(st) && !fs::is_regular_file(st) && !fs::is_directory(st) && !fs::is_fifo(st)) {
      throw UsageError("--commands: " + args->commands + ": not a regular file or a pipe");
    }
    const std::vector<std::uint8_t> bytes = read_input_file(path, kCommandsInput, "--commands");
    std::istringstream in(std::string(bytes.begin(), bytes.end()));
    std::vector<sim::Action> rows;
    std::string line;
    int line_no = 0;
    while (std::getline(in, line)) {
      ++line_no;
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (line.empty() || line[0] == '#') continue;
      if (line_no == 1 && line.find_first_of("0123456789") == std::string::npos) continue;  // header
      std::vector<double> v;
      try {
        v = parse_numbers("--commands", line, 2);
      } catch (const UsageError& e) {
        throw UsageError(args->commands + ":" + std::to_string(line_no) + ": " + e.what());
      }
      rows.push_back({v[0], v[1]});
    }
    // No rows would print nothing and succeed, like a run that was never made.
    if (rows.empty()) throw UsageError("--commands: " + args->commands + ": no thrust,rcs rows");
    sim::Episode ep(parse_variant_option(args->variant), sim::Frame::world);
    ep.reset(sim::Pose{s[0], s[1], s[2], s[3], s[4], s[5]});
    for (const sim::Action& a : rows) {
      const sim::StepResult r = ep.step(a);
      const sim::Pose& p = r.info.pose;
      // The bounds above keep it finite; should a flight still leave the finite range, say so
      // rather than print nulls.
      for (const double v : {p.x, p.y, p.vx, p.vy, p.theta, p.omega, r.info.impact, r.reward}) {
        if (!std::isfinite(v)) {
          throw std::runtime_error("sim: the state is no longer finite at decision " + std::to_string(ep.decisions()));
        }
      }
      JsonLine j;
      j.add("t", ep.decisions() * sim::kDecisionSeconds)
          .add("x", p.x).add("y", p.y).add("vx", p.vx).add("vy", p.vy).add("theta", p.theta).add("omega", p.omega)
          .add("impact", r.info.impact).add("landed", r.info.landed).add("crashed", r.info.crashed)
          .add("reward", r.reward);
      if (r.truncated) j.add("timeout", true);
      std::printf("%s\n", j.str().c_str());
      if (r.done()) break;
    }
  });
}

}  // namespace lander::cli
