// `lander golden KIND`: regenerates a golden file of tests/golden/ (see tests/golden/README.md).
#include <cstdio>

#include "cli.hpp"
#include "lander/learn/golden.hpp"

namespace lander::cli {

void register_golden(CLI::App& app) {
  auto kind = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand("golden", "Print the fresh contents of a golden file (tiles, sim)");
  cmd->add_option("kind", *kind, "Which golden file: tiles or sim")->required()->check(CLI::IsMember({"tiles", "sim"}));
  cmd->callback([kind] {
    const std::string text = *kind == "tiles" ? learn::golden_tiles() : learn::golden_sim();
    std::fputs(text.c_str(), stdout);
  });
}

}  // namespace lander::cli
