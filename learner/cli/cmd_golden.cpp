// `lander golden KIND`: regenerates a golden file of tests/golden/ (see tests/golden/README.md).
#include <cstdio>

#include "cli.hpp"
#include "lander/learn/golden.hpp"
#include "lander/learn/golden_controller.hpp"

namespace lander::cli {

void register_golden(CLI::App& app) {
  auto kind = std::make_shared<std::string>();
  auto policy = std::make_shared<std::string>("tests/golden/policy_h15.llpb");
  CLI::App* cmd = app.add_subcommand("golden", "Print the fresh contents of a golden file (tiles, sim, controller, arith)");
  cmd->add_option("kind", *kind, "Which golden file: tiles, sim, controller or arith")
      ->required()->check(CLI::IsMember({"tiles", "sim", "controller", "arith"}));
  cmd->add_option("--policy", *policy, "controller: the policy blob flown")->check(given_value())->capture_default_str();
  cmd->callback([kind, policy, cmd] {
    if (cmd->count("--policy") && *kind != "controller") throw UsageError("--policy: only the controller golden file flies a policy");
    std::string text;
    if (*kind == "tiles") text = learn::golden_tiles();
    if (*kind == "sim") text = learn::golden_sim();
    if (*kind == "arith") text = learn::golden_arith();
    if (*kind == "controller") {
      try {
        text = learn::golden_controller(read_policy_file(*policy, "--policy"));
      } catch (const std::invalid_argument& e) {
        throw std::runtime_error("'" + learn::printable_path(*policy) + "' is " + e.what());
      }
    }
    std::fputs(text.c_str(), stdout);
  });
}

}  // namespace lander::cli
