// Shared pieces of the `lander` subcommands.
#pragma once
#include <CLI/CLI.hpp>
#include <array>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "lander/learn/experiment.hpp"
#include "lander/sim/episode.hpp"

namespace lander::cli {

// A bad argument or input file: printed as one line, exit status 2.
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// "a,b,c" -> exactly `count` finite numbers, or a UsageError naming the option.
std::vector<double> parse_numbers(std::string_view option, const std::string& text, std::size_t count);
sim::Variant parse_variant_option(const std::string& text);
// Adds --variant original|strict to a subcommand.
void add_variant_option(CLI::App& cmd, std::string& target);

// A file's bytes, or a UsageError "[WHAT: ]PATH: is a directory" / "...: cannot read: REASON".
std::vector<std::uint8_t> read_input_file(const std::string& path, const std::string& what = "");

// Each registers one subcommand (its options and its callback) on the top-level app.
void register_drop(CLI::App& app);
void register_sim(CLI::App& app);
void register_tiles(CLI::App& app);
void register_golden(CLI::App& app);
void register_baseline(CLI::App& app);
void register_train(CLI::App& app);
void register_bench(CLI::App& app);
void register_export(CLI::App& app);
void register_inspect(CLI::App& app);
void register_fly(CLI::App& app);
void register_replay(CLI::App& app);
void register_sweep(CLI::App& app);
void register_report(CLI::App& app);
void register_record(CLI::App& app);

}  // namespace lander::cli
