// `lander tiles`: the tile coder's counts, and optionally one observation's features.
#include <cstdio>

#include "cli.hpp"
#include "lander/learn/coder.hpp"
#include "lander/learn/json_line.hpp"

namespace lander::cli {

void register_tiles(CLI::App& app) {
  struct Args {
    learn::CoderOptions coder;
    std::string encode;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("tiles", "Tile coder counts (SPEC 3); with --encode, one observation's features");
  add_coder_options(*cmd, args->coder, fw::kMaxHashBits);
  cmd->add_option("--encode", args->encode, "Agent observation X,Y,VX,VY,THETA,OMEGA (already mirrored)")->check(given_value());
  cmd->callback([args] {
    fw::TileCoderConfig config;
    try {
      config = learn::make_config(args->coder);
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
    const learn::TileCoder coder(config);
    const fw::Layout& L = coder.layout();
    learn::JsonLine j;
    j.add("families", L.family_count)
        .add("active", L.active)
        .add("total", L.raw_total)
        .add("hashed_size", L.table_size)
        .add("weight_sum", coder.weights().sum)
        .add("trace_capacity", L.trace_capacity);
    if (!args->encode.empty()) {
      const std::vector<double> v = parse_numbers("--encode", args->encode, 6);
      fw::Observation obs;
      for (std::size_t i = 0; i < 6; ++i) obs[i] = v[i];
      std::vector<std::uint32_t> indices(L.active);
      const std::uint8_t status = coder.encode(obs, indices.data());
      j.add("indices", indices).add("weights", coder.feature_weights());
      // The encoder's status bits (1: a non-finite value, encoded as 0 or its clamp bound; 2: theta
      // beyond 2^30 tile widths, encoded as 0): the features of such a state are not its own.
      j.add("status", static_cast<std::uint64_t>(status));
    }
    std::printf("%s\n", j.str().c_str());
  });
}

}  // namespace lander::cli
