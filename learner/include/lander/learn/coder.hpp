// The tile coder as the host tools use it: built from run-time options (the flags of `lander tiles`
// and `lander train`), validated with a clear error, around the firmware's one implementation.
#pragma once
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "lander/fw/tile_coder.hpp"

namespace lander::learn {

struct CoderOptions {
  std::string subsets = "1,2,6";
  double exponent = 0.5;
  int hash_bits = 20;
  double lambda = 0.75;
  double gamma = 1.0;
  double threshold = 0.05;
};

// "1,2,6" -> bit set of subset sizes. Throws std::invalid_argument on an unknown or repeated size.
std::uint8_t parse_subsets(std::string_view list);
std::string format_subsets(std::uint8_t bits);

// Throws std::invalid_argument with the first problem found.
fw::TileCoderConfig make_config(const CoderOptions& options);

class TileCoder {
 public:
  explicit TileCoder(const fw::TileCoderConfig& config);  // throws std::invalid_argument if invalid
  const fw::Layout& layout() const { return layout_; }
  const fw::FamilyWeights& weights() const { return weights_; }
  std::uint32_t active() const { return layout_.active; }
  // Encodes into indices (size >= active()); returns the EncodeStatus bits.
  std::uint8_t encode(const fw::Observation& obs, std::uint32_t* indices) const {
    return fw::encode(layout_, obs, indices);
  }
  // Weight of every active feature, in feature order.
  std::vector<double> feature_weights() const;
  // Family index of every active feature.
  std::vector<std::int32_t> feature_families() const;

 private:
  fw::Layout layout_;
  fw::FamilyWeights weights_;
};

}  // namespace lander::learn
