// Shared pieces of the `lander` subcommands.
#pragma once
#include <CLI/CLI.hpp>
#include <algorithm>
#include <array>
#include <charconv>
#include <cstdint>
#include <limits>
#include <ostream>
#include <stdexcept>
#include <streambuf>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "lander/learn/coder.hpp"
#include "lander/learn/experiment.hpp"
#include "lander/learn/files.hpp"
#include "lander/learn/flight.hpp"
#include "lander/sim/episode.hpp"
#include "lander/sim/host_math.hpp"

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
// Adds --math libm|portable to a subcommand that simulates: given, it sets the process's library
// (sim::use_math_library) as it is parsed, and stores the name in *target if not null.
void add_math_option(CLI::App& cmd, std::string* target = nullptr);

// An integer option's check: base-10 digits only, in [lo, hi]. CLI11 2.1 itself converts with
// strtoull/strtoll in base 0, which takes "-1" for an unsigned as 2^64 - 1, "010" as octal 8, "0x10"
// as 16 and saturates out-of-range values; a value that passes this check converts exactly.
template <class T>
CLI::Validator integer_in(T lo, T hi) {
  static_assert(std::is_integral_v<T>);
  const std::string range = "[" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  return CLI::Validator(
      [lo, hi, range](std::string& text) -> std::string {
        // -?[1-9][0-9]* or 0: no '+', no leading zeros, no 0x, no spaces.
        const std::size_t d = !text.empty() && text[0] == '-' ? 1 : 0;
        const bool decimal = text.size() > d && std::all_of(text.begin() + static_cast<std::ptrdiff_t>(d), text.end(),
                                                            [](char c) { return c >= '0' && c <= '9'; }) &&
                             (text[d] != '0' || (text.size() == 1 && d == 0));
        if (!decimal) return "'" + learn::printable(text) + "' is not a base-10 integer in " + range;
        T v{};
        const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
        if (ec != std::errc() || end != text.data() + text.size() || v < lo || v > hi) {
          return learn::printable(text) + " is outside " + range;  // also a '-' for an unsigned option
        }
        return std::string();
      },
      "in " + range);
}

// Adds an integer option checked by integer_in (the whole range of its type by default).
template <class T>
CLI::Option* add_integer_option(CLI::App& cmd, const std::string& name, T& target, const std::string& help,
                                std::type_identity_t<T> lo = std::numeric_limits<T>::min(),
                                std::type_identity_t<T> hi = std::numeric_limits<T>::max()) {
  return cmd.add_option(name, target, help)->check(integer_in<T>(lo, hi));
}

// A floating-point option's check: a finite number in [lo, hi] (CLI::Range lets NaN through: every
// comparison with it is false).
CLI::Validator finite_in(double lo, double hi);
// Any finite number (an empty value is not 0): for options whose range the command checks itself.
CLI::Validator finite_number();
// The tile coder's options, as `train` and `tiles` take them: --subsets, --exponent, --hash-bits
// (1 to max_hash_bits), --lambda, --threshold.
void add_coder_options(CLI::App& cmd, learn::CoderOptions& coder, int max_hash_bits);

// A string option's check: not empty, and not the next option taken as the value
// (`--subsets= --quiet` made "--quiet" the subset list).
CLI::Validator given_value();

// A file's bytes, or a UsageError "[WHAT: ]PATH: REASON" with learn::InputFile's reasons ("is a
// directory", "cannot read: ...", "more than N bytes, the limit for KIND", ...).
std::vector<std::uint8_t> read_input_file(const std::string& path, const learn::InputKind& kind, const std::string& what = "");

// A policy blob's total size is a u32 of its header, so no valid blob is larger; four f32 tables of
// 2^30 entries (hash bits 30) would need 16 GiB, so the field, not the tables, is the bound.
inline constexpr learn::InputKind kPolicyInput{"a policy blob", 0xFFFFFFFFu};
// --commands: one row per decision, of the 1,201 an episode can take; comments and blank lines
// make a file larger, never by this much.
inline constexpr learn::InputKind kCommandsInput{"a --commands file", 64u << 20};
// A policy blob's bytes as read_input_file() gives them, but read only to one byte past the size
// its header declares (past 385 bytes when it is not a blob): more cannot change what fw::read_blob
// says of them, and /dev/zero or a sparse file is not read whole. `length`: the file's length (of a
// pipe, the bytes read).
std::vector<std::uint8_t> read_policy_file(const std::string& path, const std::string& what = "",
                                           std::uint64_t* length = nullptr);

// Whether two paths name the same file, directly or through links; paths that do not exist yet are
// compared by where their names lead.
bool same_file(const std::string& a, const std::string& b);
// Throws UsageError "OPTION: 'OUTPUT' is the input 'INPUT': writing it would destroy it" when the
// output is the same file as one of the command's inputs.
void refuse_output_over(const std::string& option, const std::string& output, const std::vector<std::string>& inputs);

// learn::fly with its trace written to `trace_path` (none if empty): the file is opened first, and
// every write is checked, the final flush and close included (a full disk often shows only there),
// "--trace: cannot write 'PATH': REASON".
learn::FlightSummary fly_traced(const learn::Controller& controller, learn::FlightOptions options,
                                const std::string& trace_path);

// An output file written through a checked streambuf: unlike an ofstream it keeps the reason a
// write failed. `what` starts its error messages (e.g. "--trace"). A regular file is written as
// PATH.tmp and renamed over PATH by finish(), so a run that fails (a full disk, a bad policy, an
// exception) leaves the previous PATH as it was and no partial file; a device or FIFO (/dev/stdout,
// a named pipe) is written in place.
class CheckedFile : std::streambuf {
 public:
  CheckedFile(std::string what, std::string path);  // throws UsageError if it cannot be created
  ~CheckedFile() override;  // without finish(): removes PATH.tmp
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
  learn::OutputTarget target_;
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
void register_rescue(CLI::App& app);
void register_imitate(CLI::App& app);

}  // namespace lander::cli
