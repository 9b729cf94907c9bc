#include "lander/learn/coder.hpp"

#include <charconv>

namespace lander::learn {

std::uint8_t parse_subsets(std::string_view list) {
  std::uint8_t bits = 0;
  std::size_t start = 0;
  if (list.empty()) throw std::invalid_argument("--subsets: empty list (expected sizes 0..6, e.g. 1,2,6)");
  while (start <= list.size()) {
    const std::size_t comma = list.find(',', start);
    const std::string_view item = list.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start);
    int size = -1;
    const auto [ptr, ec] = std::from_chars(item.data(), item.data() + item.size(), size);
    if (ec != std::errc() || ptr != item.data() + item.size() || size < 0 || size > fw::kVariables) {
      throw std::invalid_argument("--subsets: '" + std::string(item) + "' is not a subset size 0..6");
    }
    if (bits & (1u << size)) throw std::invalid_argument("--subsets: size " + std::to_string(size) + " given twice");
    bits = static_cast<std::uint8_t>(bits | (1u << size));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return bits;
}

std::string format_subsets(std::uint8_t bits) {
  std::string out;
  for (int s = 0; s <= fw::kVariables; ++s) {
    if ((bits & (1u << s)) == 0) continue;
    if (!out.empty()) out += ',';
    out += std::to_string(s);
  }
  return out;
}

fw::TileCoderConfig make_config(const CoderOptions& o) {
  fw::TileCoderConfig c = fw::kPaperConfig;
  c.subset_sizes = parse_subsets(o.subsets);
  c.exponent = o.exponent;
  c.hash_bits = o.hash_bits;
  c.lambda = o.lambda;
  c.gamma = o.gamma;
  c.threshold = o.threshold;
  const fw::ConfigError e = fw::validate(c);
  if (e != fw::ConfigError::ok) throw std::invalid_argument(fw::to_string(e));
  return c;
}

TileCoder::TileCoder(const fw::TileCoderConfig& config) : layout_(fw::make_layout(config)) {
  if (!layout_.ok()) throw std::invalid_argument(fw::to_string(layout_.error));
  weights_ = fw::family_weights(layout_);
}

std::vector<double> TileCoder::feature_weights() const {
  std::vector<double> out;
  out.reserve(layout_.active);
  for (std::int32_t f : feature_families()) out.push_back(weights_.weight[static_cast<std::size_t>(f)]);
  return out;
}

std::vector<std::int32_t> TileCoder::feature_families() const {
  std::vector<std::int32_t> out;
  out.reserve(layout_.active);
  for (std::int32_t fi = 0; fi < layout_.family_count; ++fi) {
    out.insert(out.end(), layout_.families[static_cast<std::size_t>(fi)].tilings, fi);
  }
  return out;
}

}  // namespace lander::learn
