// `lander`: one executable, one subcommand per job (see `lander --help`).
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <exception>
#include <string_view>
#include <vector>

#include "cli.hpp"
#include "lander/learn/files.hpp"

namespace lander::cli {

std::vector<double> parse_numbers(std::string_view option, const std::string& text, std::size_t count) {
  std::vector<double> out;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = text.find(',', start);
    const std::string item = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    std::size_t used = 0;
    double v = 0.0;
    try {
      v = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (item.empty() || used != item.size() || !std::isfinite(v)) {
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

std::vector<std::uint8_t> read_input_file(const std::string& path, const std::string& what) {
  try {
    return learn::read_binary_file(path);
  } catch (const std::runtime_error& e) {
    throw UsageError((what.empty() ? "" : what + ": ") + e.what());
  }
}

}  // namespace lander::cli

int main(int argc, char** argv) {
  using namespace lander::cli;
  CLI::App app{"lander: learn to land the Apollo lunar module, and fly the learned policy as firmware"};
  app.require_subcommand(1, 1);
  app.set_version_flag("--version", std::string(LANDER_VERSION));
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
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "lander: error: %s (see lander --help)\n", e.what());
    return 2;
  } catch (const UsageError& e) {
    std::fprintf(stderr, "lander: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lander: error: %s\n", e.what());
    return 1;
  }
  // Output redirected to a full disk must not end in success (`lander golden ... > file`).
  const bool flushed = std::fflush(stdout) == 0;
  const int error = errno;
  if (!flushed || std::ferror(stdout)) {
    std::fprintf(stderr, "lander: error: cannot write the output%s%s\n", flushed ? "" : ": ", flushed ? "" : std::strerror(error));
    return 1;
  }
  return 0;
}
