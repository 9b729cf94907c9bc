// Writes the fuzz targets' seed corpus (tests/fuzz/corpus/): small valid policy blobs made with
// learn::make_blob and one edited so that its tile count overflows (refused, with a valid CRC and
// fingerprint), observation sequences, run configurations made with config_json, episode logs
// written by episode_row and a checkpoint written by write_checkpoint.
//   make_fuzz_corpus DIR          writes DIR/blob, DIR/observation, DIR/config, DIR/episodes,
//                                 DIR/checkpoint
//   make_fuzz_corpus --check DIR  exits 1 unless DIR's blobs and observations are exactly what
//                                 would be written (configurations carry the version: not compared)
// Everything is a function of fixed seeds, so the committed files are reproducible.
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <utility>
#include <vector>

#include "../blob_edit.hpp"
#include "fuzz_support.hpp"
#include "lander/learn/blob_writer.hpp"
#include "lander/learn/trainer.hpp"

namespace {

using namespace lander;
namespace fs = std::filesystem;
using Bytes = std::vector<std::uint8_t>;

learn::ParameterTable random_table(const learn::TileCoder& coder, std::uint64_t seed) {
  learn::ParameterTable t(coder.layout().table_size, coder.weights().sum, learn::AgentOptions{});
  fw::Rng rng(seed);
  for (std::uint32_t i = 0; i < t.size(); ++i) {
    for (int o = 0; o < learn::kParamCount; ++o) t.data()[i].p[o] = static_cast<float>(rng.uniform(-0.2, 0.5));
  }
  return t;
}

Bytes blob(const fw::TileCoderConfig& c, std::uint64_t seed, bool truncated, learn::Dtype dtype, bool sigma) {
  const learn::TileCoder coder(c);
  return learn::make_blob(c, random_table(coder, seed), truncated, {dtype, sigma});
}

// Thrust sigma bounds at the edge of double's range, with s far past the logistic's saturation: the
// unclamped sigma formula gives +inf there (sigma_max - sigma_min rounds up), and a truncated draw
// inf * 0. Valid: the reader takes any finite 0 < sigma_min < sigma_max.
Bytes edge_sigma_blob(const fw::TileCoderConfig& c, std::uint64_t seed) {
  const learn::TileCoder coder(c);
  learn::ParameterTable table = random_table(coder, seed);
  for (std::uint32_t i = 0; i < table.size(); ++i) table.data()[i].p[learn::kThrustS] = 100.0f;
  Bytes b = learn::make_blob(c, table, true, {learn::Dtype::f32, true});
  test::poke<double>(b, fw::blob_layout::kThrustBounds + 16, 0x1.28626116af6fep+1021);
  test::poke<double>(b, fw::blob_layout::kThrustBounds + 24, __DBL_MAX__);
  test::reseal(b);
  return b;
}

Bytes observations(std::initializer_list<fw::Observation> list) {
  Bytes out;
  for (const fw::Observation& o : list) {
    const auto* p = reinterpret_cast<const std::uint8_t*>(o.data());
    out.insert(out.end(), p, p + sizeof o);
  }
  return out;
}

Bytes text(const std::string& s) { return Bytes(s.begin(), s.end()); }

Bytes read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return Bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// fuzz_episodes' input: the episode count a checkpoint would claim, then the log.
Bytes episode_log(const std::vector<learn::EpisodeRecord>& records) {
  std::string s(1, static_cast<char>(records.size()));
  s += learn::kEpisodesHeader;
  for (std::size_t i = 0; i < records.size(); ++i) s += learn::episode_row(i + 1, records[i]);
  return text(s);
}

// A checkpoint of fuzz::small_run_options() holding a random table, its first random states and
// 120 episodes. Made without training, so that it changes only with the checkpoint format.
Bytes checkpoint() {
  learn::Trainer trainer(fuzz::small_run_options());
  const learn::ParameterTable table = random_table(trainer.coder(), 8);
  for (std::uint32_t i = 0; i < table.size(); ++i) {
    std::memcpy(trainer.table().data()[i].p, table.data()[i].p, sizeof table.data()[i].p);
  }
  trainer.restore_records(std::vector<learn::EpisodeRecord>(120));
  const fs::path path = fs::temp_directory_path() / ("lander-corpus-checkpoint-" + std::to_string(::getpid()));
  learn::write_checkpoint(path, trainer, 9876);
  const Bytes file = read_file(path);
  fs::remove(path);
  return file;
}

// fuzz_checkpoint's input: a mode byte (odd: the target recomputes the CRC), then the checkpoint.
Bytes with_mode(std::uint8_t mode, const Bytes& file) {
  Bytes out(file.size() + 1, mode);
  std::copy(file.begin(), file.end(), out.begin() + 1);
  return out;
}

// A configuration without its "build" object, which names the commit that wrote it: the committed
// seeds stay the same from one commit to the next (the reader ignores the object).
Bytes config_seed(const learn::TrainOptions& o) {
  std::string s = learn::config_json(o);
  const std::size_t start = s.find("  \"build\": {"), end = s.find("},\n", start);
  if (start != std::string::npos && end != std::string::npos) s.erase(start, end + 3 - start);
  return text(s);
}

std::vector<std::pair<std::string, Bytes>> corpus() {
  fw::TileCoderConfig small = fw::kPaperConfig;
  small.hash_bits = 8;
  fw::TileCoderConfig singles = small;  // 1-subsets only: 156 raw features, an unhashed table
  singles.subset_sizes = fw::subset_bits({1});
  fw::TileCoderConfig joint = small;  // the 6-D family and a bias tiling, unweighted
  joint.subset_sizes = fw::subset_bits({0, 6});
  joint.exponent = 0.0;
  joint.hash_bits = 7;

  Bytes wide = blob(small, 6, true, learn::Dtype::f32, false);  // refused: its tile count overflows
  test::widen_to_overflowing_tiles(wide, small);
  const double inf = __builtin_inf(), nan = __builtin_nan("");
  std::vector<std::pair<std::string, Bytes>> out = {
      {"blob/small_f32_sigma.llpb", blob(small, 1, true, learn::Dtype::f32, true)},
      {"blob/small_f32.llpb", blob(small, 2, true, learn::Dtype::f32, false)},
      {"blob/small_i16_sigma_untruncated.llpb", blob(small, 3, false, learn::Dtype::i16, true)},
      {"blob/singles_i16.llpb", blob(singles, 4, true, learn::Dtype::i16, false)},
      {"blob/joint_f32_sigma.llpb", blob(joint, 5, true, learn::Dtype::f32, true)},
      {"blob/overflowing_tiles_f32.llpb", wide},
      {"blob/edge_sigma_f32.llpb", edge_sigma_blob(small, 7)},
      {"observation/nominal", observations({{3, 4, 0.5, -1, 0.1, 0}, {-12, 9, 2, -3, -0.4, 0.2}})},
      {"observation/faults", observations({{nan, 1, 0, 0, 0, 0}, {5, 5, 0, 0, inf, 0}, {5, 5, 0, -inf, 0, 0}})},
      {"observation/limits",
       observations({{-0.0, 0.0, -0.0, 0.0, -0.0, 0.0},
                     {30 - 1e-8, 20 - 1e-8, 8 - 1e-8, -(8 - 1e-8), 6.283185307179586, 1.5707963167948966},
                     {1e300, -1e300, 4.9e-324, -2.2e-308, 1.6e9, -1e300}})},
  };
  learn::TrainOptions o;
  o.episodes = 2000;
  o.seed = 3;
  o.coder.hash_bits = 14;
  o.checkpoint_every = 100;
  out.emplace_back("config/default.json", config_seed(o));
  o.variant = sim::Variant::strict;
  o.agent.truncated = false;
  o.coder.subsets = "6";
  o.coder.lambda = 0.0;
  o.workers = 2;
  o.math = sim::MathLibrary::portable;
  out.emplace_back("config/strict_6d.json", config_seed(o));
  // Only the keys the reader requires (gamma, critic_v0 and checkpoint_every have defaults).
  out.emplace_back("config/minimal.json",
                   text(R"({"episodes":10,"seed":1,"workers":1,"lambda":0.5,"alpha_v":0.1,"alpha_u":0.1,)"
                        R"("truncation":true,"subsets":"1,2","exponent":0,"hash_bits":10,"threshold":0.05,)"
                        R"("variant":"original"})"));
  using sim::Outcome;
  out.emplace_back("episodes/empty", episode_log({}));
  out.emplace_back("episodes/three", episode_log({{-12.5, Outcome::crashed, 31, 4.25, 310.0, 20.5},
                                                  {0.81349, Outcome::landed, 27, -0.0625, 71.0, 33.0},
                                                  {-1.0e-300, Outcome::timeout, 200, 1.0e6, 0.0, 0.0}}));
  const Bytes small_checkpoint = checkpoint();
  out.emplace_back("checkpoint/small", with_mode(0, small_checkpoint));
  out.emplace_back("checkpoint/small_resealed", with_mode(1, small_checkpoint));
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  const bool check = argc == 3 && std::strcmp(argv[1], "--check") == 0;
  if (!(argc == 2 || check)) {
    std::fprintf(stderr, "usage: %s [--check] DIR\n", argv[0]);
    return 2;
  }
  const fs::path dir = argv[argc - 1];
  int bad = 0;
  for (const auto& [name, bytes] : corpus()) {
    const fs::path p = dir / name;
    if (check) {
      if (name.starts_with("config/")) continue;
      if (!fs::exists(p) || read_file(p) != bytes) {
        std::fprintf(stderr, "%s differs from what make_fuzz_corpus writes: regenerate the corpus\n", p.c_str());
        ++bad;
      }
      continue;
    }
    fs::create_directories(p.parent_path());
    std::ofstream out(p, std::ios::binary);
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    if (!out) {
      std::fprintf(stderr, "cannot write %s\n", p.c_str());
      return 1;
    }
    std::printf("%s (%zu bytes)\n", p.c_str(), bytes.size());
  }
  return bad == 0 ? 0 : 1;
}
