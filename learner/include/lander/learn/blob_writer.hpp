// Writes policy blobs (docs/policy-blob.md) from a trained parameter table, and the C++ source that
// embeds one in firmware.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "lander/fw/blob.hpp"
#include "lander/learn/actor_critic.hpp"

namespace lander::learn {

enum class Dtype { f32, i16 };

struct ExportOptions {
  Dtype dtype = Dtype::f32;
  bool with_sigma = false;  // also the s tables, for the controller's stochastic mode
};

// The blob's bytes. The table must be the one `config` describes.
std::vector<std::uint8_t> make_blob(const fw::TileCoderConfig& config, const ParameterTable& table, bool truncated,
                                    const ExportOptions& options);

// The scale an i16 table of these weights gets: max |w| / 32767 (never 0).
double i16_scale(const ParamRow* rows, std::uint32_t count, int param);

// A C++ source holding the blob as an aligned const array, and its configuration as a constant
// expression, in namespace `ns`:
//   struct Config { static constexpr lander::fw::TileCoderConfig value; };
//   extern const unsigned char* const blob; extern const std::size_t blob_size;
// and a check that fails to compile when built for a controller of another configuration
// (define LANDER_CONTROLLER_CONFIG to that configuration's type). Throws std::invalid_argument unless
// `ns` is identifier(::identifier)* with no C++ keyword among them.
std::string make_cpp_source(const std::vector<std::uint8_t>& blob, const fw::TileCoderConfig& config,
                            const std::string& ns);

}  // namespace lander::learn
