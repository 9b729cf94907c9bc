// Shared pieces of the `lander` subcommands.
#pragma once
#include <CLI/CLI.hpp>
#include <array>
#include <cstdint>
#include <ostream>
#include <stdexcept>
#include <streambuf>
#include <string>
#include <string_view>
#include <vector>

#include "lander/learn/experiment.hpp"
#include "lander/learn/flight.hpp"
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

// learn::fly with its trace written to `trace_path` (none if empty): the file is opened first, and
// every write is checked, the final flush and close included (a full disk often shows only there),
// "--trace: cannot write 'PATH': REASON".
learn::FlightSummary fly_traced(const learn::Controller& controller, learn::FlightOptions options,
                                const std::string& trace_path);

// An output file written through a checked streambuf: unlike an ofstream it keeps the reason a
// write failed. `what` starts its error messages (e.g. "--trace").
class CheckedFile : std::streambuf {
 public:
  CheckedFile(std::string what, std::string path);  // creates or truncates; throws UsageError
  ~CheckedFile() override;
  CheckedFile(const CheckedFile&) = delete;
  CheckedFile& operator=(const CheckedFile&) = delete;
  std::ostream& stream() { return stream_; }
  // Throws std::runtime_error "WHAT: cannot write 'PATH': REASON" if a write has failed.
  void check() const;
  // Flushes, closes and checks.
  void finish();

 private:
  int overflow(int c) override;
  int sync() override;
  bool drain();
  std::string what_, path_;
  int fd_ = -1;
  int error_ = 0;
  std::array<char, 1 << 16> buffer_{};
  std::ostream stream_{this};
};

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
