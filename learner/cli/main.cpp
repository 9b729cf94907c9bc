// `lander`: one executable, one subcommand per job (see `lander --help`).
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <limits>
#include <new>
#include <sstream>
#include <string_view>
#include <vector>

#include "cli.hpp"
#include "lander/fw/blob.hpp"
#include "lander/learn/build_info.hpp"
#include "lander/learn/files.hpp"
#include "lander/learn/stop_signals.hpp"

namespace lander::cli {

std::vector<double> parse_numbers(std::string_view option, const std::string& text, std::size_t count) {
  std::vector<double> out;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = text.find(',', start);
    const std::string item = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    // strtod, not stod: stod refuses a subnormal such as 1e-320 (ERANGE), which is finite.
    char* end = nullptr;
    const double v = item.empty() ? 0.0 : std::strtod(item.c_str(), &end);
    if (item.empty() || end != item.c_str() + item.size() || !std::isfinite(v)) {
      throw UsageError(std::string(option) + ": '" + learn::printable(item) + "' is not a finite number");
    }
    out.push_back(v);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (out.size() != count) {
    throw UsageError(std::string(option) + ": expected " + std::to_string(count) + " comma-separated numbers, got " +
                     std::to_string(out.size()));
  }
  return out;
}

sim::Variant parse_variant_option(const std::string& text) {
  const auto v = sim::parse_variant(text);
  if (!v) throw UsageError("--variant: '" + text + "' is not one of original, strict");
  return *v;
}

void add_variant_option(CLI::App& cmd, std::string& target) {
  cmd.add_option("--variant", target, "Episode semantics: original (the paper's figures) or strict")
      ->check(CLI::IsMember({"original", "strict"}))
      ->default_val("original");
}

void add_math_option(CLI::App& cmd, std::string* target) {
  cmd.add_option_function<std::string>(
         "--math",
         [target](const std::string& name) {
           sim::use_math_library(*sim::parse_math_library(name));
           if (target != nullptr) *target = name;
         },
         "Elementary functions: libm (the default: fast, but its bits depend on the CPU) or portable (lander's own: "
         "the same bits on every machine)")
      ->check(CLI::IsMember({"libm", "portable"}));
}

namespace {

// A finite number, all of the text, by the conversion CLI11 then makes (strtold): `range` is what
// the refusal says it must be in (empty: any finite number).
CLI::Validator finite_number_in(double lo, double hi, const std::string& range) {
  const std::string wanted = range.empty() ? "" : " in " + range;
  return CLI::Validator(
      [lo, hi, range, wanted](std::string& text) -> std::string {
        char* end = nullptr;
        const long double v = text.empty() ? 0.0L : std::strtold(text.c_str(), &end);
        if (text.empty() || end != text.c_str() + text.size() || !std::isfinite(v)) {
          return "'" + learn::printable(text) + "' is not a finite number" + wanted;
        }
        if (v < lo || v > hi) return learn::printable(text) + " is outside " + range;
        return std::string();
      },
      range.empty() ? "" : "in " + range);
}

}  // namespace

CLI::Validator finite_in(double lo, double hi) {
  std::ostringstream r;
  r << "[" << lo << ", " << hi << "]";
  return finite_number_in(lo, hi, r.str());
}

CLI::Validator finite_number() {
  return finite_number_in(-std::numeric_limits<double>::max(), std::numeric_limits<double>::max(), "");
}

void add_coder_options(CLI::App& cmd, learn::CoderOptions& coder, int max_hash_bits) {
  cmd.add_option("--subsets", coder.subsets, "Tile-coder subset sizes, e.g. 1,2,6 (0 adds a bias tiling)")
      ->check(given_value())
      ->capture_default_str();
  cmd.add_option("--exponent", coder.exponent, "Tiling weight exponent p: tilings weighted n^-p (0 = unweighted)")
      ->check(finite_in(-8.0, 8.0))
      ->capture_default_str();
  add_integer_option(cmd, "--hash-bits", coder.hash_bits, "Hashed table of 2^B rows", 1, max_hash_bits)->capture_default_str();
  cmd.add_option("--lambda", coder.lambda, "Trace decay lambda in [0, 1]")->check(finite_in(0.0, 1.0))->capture_default_str();
  cmd.add_option("--threshold", coder.threshold, "Trace cut-off threshold in (0, 1)")->check(finite_number())->capture_default_str();
}

CLI::Validator given_value() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        if (text.empty()) return "an empty value";
        if (text.rfind("--", 0) == 0) return "'" + learn::printable(text) + "' is an option, not a value";
        return std::string();
      },
      "");
}

std::vector<std::uint8_t> read_input_file(const std::string& path, const learn::InputKind& kind, const std::string& what) {
  try {
    return learn::read_binary_file(path, kind);
  } catch (const std::runtime_error& e) {
    throw UsageError((what.empty() ? "" : what + ": ") + e.what());
  }
}

std::vector<std::uint8_t> read_policy_file(const std::string& path, const std::string& what, std::uint64_t* length) {
  try {
    learn::InputFile in(path, kPolicyInput);
    std::vector<std::uint8_t> bytes;
    in.append(bytes, fw::kBlobHeaderBytes + 1);
    // fw::read_blob judges bytes without the magic by their first 384, and a blob whose length is
    // not the size it declares by its header alone (truncated, bad_size): one byte past the
    // declared end tells it all that the whole file would.
    if (bytes.size() > fw::kBlobHeaderBytes && std::memcmp(bytes.data(), fw::kBlobMagic, sizeof fw::kBlobMagic) == 0) {
      std::uint32_t total = 0;
      std::memcpy(&total, bytes.data() + fw::blob_layout::kTotalBytes, sizeof total);
      in.append(bytes, std::max<std::uint64_t>(total, fw::kBlobHeaderBytes) + 1);
    }
    if (length != nullptr) *length = in.regular() ? in.size() : bytes.size();
    return bytes;
  } catch (const std::runtime_error& e) {
    throw UsageError((what.empty() ? "" : what + ": ") + e.what());
  }
}

namespace {

// Where a path leads: through its links, dangling ones included, as an output would follow them;
// absolute and normalised (weakly_canonical leaves a relative path whose first part does not exist
// as it is, so "x" and "./x" would differ).
std::filesystem::path resolved(const std::string& p) {
  namespace fs = std::filesystem;
  learn::OutputTarget target;
  const fs::path through = learn::output_target(p, target) == 0 ? target.path : fs::path(p);
  std::error_code ec;
  fs::path out = fs::weakly_canonical(fs::absolute(through, ec), ec);
  return ec ? fs::absolute(through).lexically_normal() : out;
}

}  // namespace

bool same_file(const std::string& a, const std::string& b) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::exists(a, ec) && fs::exists(b, ec)) return fs::equivalent(a, b, ec);
  return resolved(a) == resolved(b);
}

void refuse_output_over(const std::string& option, const std::string& output, const std::vector<std::string>& inputs) {
  // The output is written as PATH.tmp first: an input of that name would be overwritten, then renamed away.
  learn::OutputTarget target;
  const bool staged = learn::output_target(output, target) == 0 && !target.temporary.empty();
  for (const std::string& input : inputs) {
    if (staged && same_file(target.temporary.string(), input)) {
      throw UsageError(option + ": '" + learn::printable_path(output) + "' is written as '" +
                       learn::printable_path(target.temporary) + "' first, which is the input '" +
                       learn::printable_path(input) + "': writing it would destroy it");
    }
    if (same_file(output, input)) {
      throw UsageError(option + ": '" + learn::printable_path(output) + "' is the input '" + learn::printable_path(input) +
                       "': writing it would destroy it");
    }
  }
}

CheckedFile::CheckedFile(std::string what, std::string path) : what_(std::move(what)), path_(std::move(path)) {
  const auto refuse = [this](int error) {
    throw UsageError(what_ + ": cannot write '" + learn::printable_path(path_) + "': " + learn::output_error_text(error));
  };
  // "-" is standard output, as it is standard input for `sim --commands`.
  if (const int error = learn::output_target(path_ == "-" ? "/dev/stdout" : path_, target_); error != 0) refuse(error);
  fd_ = target_.open();
  if (fd_ < 0) refuse(errno);
  setp(buffer_.data(), buffer_.data() + buffer_.size());
}

CheckedFile::~CheckedFile() {
  if (fd_ >= 0) ::close(fd_);
  if (!target_.temporary.empty()) ::unlink(target_.temporary.c_str());  // finish() renamed it, or the output is abandoned
}

bool CheckedFile::drain() {
  if (error_ != 0) return false;
  error_ = learn::write_all(fd_, pbase(), static_cast<std::size_t>(pptr() - pbase()));
  if (error_ != 0) return false;
  setp(buffer_.data(), buffer_.data() + buffer_.size());
  return true;
}

int CheckedFile::overflow(int c) {
  if (!drain()) return traits_type::eof();
  if (traits_type::eq_int_type(c, traits_type::eof())) return traits_type::not_eof(c);
  *pptr() = traits_type::to_char_type(c);
  pbump(1);
  return c;
}

int CheckedFile::sync() { return drain() ? 0 : -1; }

void CheckedFile::check() const {
  if (error_ != 0) throw std::runtime_error(what_ + ": cannot write '" + path_ + "': " + std::strerror(error_));
}

void CheckedFile::finish() {
  stream_.flush();
  check();
  std::string failure;  // the message names the output, as every other of its errors does
  error_ = target_.commit(fd_, failure);
  fd_ = -1;
  check();
  target_.temporary.clear();  // renamed into place: the destructor must leave it
}

learn::FlightSummary fly_traced(const learn::Controller& controller, learn::FlightOptions options,
                                const std::string& trace_path) {
  if (trace_path.empty()) return learn::fly(controller, options);
  CheckedFile trace("--trace", trace_path);
  options.trace = &trace.stream();
  learn::FlightSummary s;
  try {
    s = learn::fly(controller, options);
  } catch (const std::exception&) {
    trace.check();  // the file's own reason rather than fly's "writing the trace failed"
    throw;
  }
  trace.finish();
  return s;
}

}  // namespace lander::cli

int main(int argc, char** argv) {
  using namespace lander::cli;
  // First: a Ctrl-C or SIGTERM in the milliseconds before `train` reaches its loop must not be lost.
  lander::learn::StopSignals::install_early();
  CLI::App app{"lander: learn to land the Apollo lunar module, and fly the learned policy as firmware"};
  app.require_subcommand(1, 1);
  // A callback: the description's math-library digest (about 50,000 libm calls) is computed only
  // when --version asks for it, not at every start.
  app.set_version_flag("--version", [] { return std::string(LANDER_VERSION) + " (" + lander::learn::build_description() + ")"; });
  register_drop(app);
  register_sim(app);
  register_tiles(app);
  register_golden(app);
  register_baseline(app);
  register_train(app);
  register_bench(app);
  register_export(app);
  register_inspect(app);
  register_fly(app);
  register_replay(app);
  register_sweep(app);
  register_report(app);
  register_record(app);
  register_rescue(app);
  register_imitate(app);
  // `lander help [COMMAND]` is `lander [COMMAND] --help`.
  std::vector<char*> args(argv, argv + argc);
  static char help_flag[] = "--help";
  if (args.size() > 1 && std::string_view(args[1]) == "help") {
    if (args.size() > 3 || (args.size() == 3 && args[2][0] == '-')) {
      std::fprintf(stderr, "lander: error: usage: lander help [COMMAND]\n");
      return 2;
    }
    args.erase(args.begin() + 1);
    if (args.size() == 2 && std::string_view(args[1]) == "help") args.pop_back();  // `lander help help`
    args.push_back(help_flag);
  }
  argc = static_cast<int>(args.size());
  argv = args.data();
  // CLI11 reports a mistyped command as "A subcommand is required": name it and list the real ones.
  if (argc > 1 && argv[1][0] != '-') {
    std::string commands;
    bool known = false;
    for (const CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) {
      known = known || sub->get_name() == argv[1];
      commands += (commands.empty() ? "" : ", ") + sub->get_name();
    }
    if (!known) {
      std::fprintf(stderr, "lander: error: unknown command '%s' (commands: %s)\n", argv[1], commands.c_str());
      return 2;
    }
  }
  // Output redirected to a full disk must not end in success (`lander golden ... > file`), the help
  // pages' included.
  const auto output_written = [] {
    const bool flushed = std::fflush(stdout) == 0;
    const int error = errno;
    if (flushed && !std::ferror(stdout)) return 0;
    std::fprintf(stderr, "lander: error: cannot write the output%s%s\n", flushed ? "" : ": ", flushed ? "" : std::strerror(error));
    return 1;
  };
  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {  // --help or --version: app.exit prints the one it is
    const int status = app.exit(e);
    return status != 0 ? status : output_written();
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "lander: error: %s (see lander --help)\n", e.what());
    return 2;
  } catch (const UsageError& e) {
    std::fprintf(stderr, "lander: error: %s\n", e.what());
    return 2;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "lander: error: out of memory\n");
    return 1;
  } catch (const std::filesystem::filesystem_error& e) {
    // In lander's own form: "cannot remove 'PATH': Permission denied", not libstdc++'s
    // "filesystem error: cannot remove: Permission denied [PATH]".
    std::string what = e.what();
    const std::string prefix = "filesystem error: ", reason = ": " + e.code().message();
    if (what.rfind(prefix, 0) == 0) what.erase(0, prefix.size());
    if (const std::size_t at = what.find(reason); at != std::string::npos) what.erase(at);
    std::string paths;
    for (const std::filesystem::path* p : {&e.path1(), &e.path2()}) {
      if (!p->empty()) paths += (paths.empty() ? " '" : " to '") + lander::learn::printable_path(*p) + "'";
    }
    std::fprintf(stderr, "lander: error: %s%s: %s\n", what.c_str(), paths.c_str(), e.code().message().c_str());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lander: error: %s\n", e.what());
    return 1;
  }
  return output_written();
}
