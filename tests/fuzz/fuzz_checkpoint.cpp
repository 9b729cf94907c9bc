// Fuzz target: arbitrary bytes as a run's checkpoint (learn::read_checkpoint, what `lander train
// --resume` reads after a killed run). It must either throw std::runtime_error with a message or
// load exactly the file's random states and rows into the trainer; any other exception, a crash,
// undefined behaviour or an allocation the file's header asks for is a finding.
// The first input byte chooses whether the CRC is recomputed (odd) or left as it is, so that
// mutated headers reach the checks made after the CRC (trailing bytes, configuration, episode
// count) and not only the CRC mismatch.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "fuzz_support.hpp"

namespace {

using namespace lander;

// The checkpoint goes through a file: read_checkpoint streams it, as a resume does.
struct ScratchFile {
  std::filesystem::path path =
      std::filesystem::temp_directory_path() / ("lander-fuzz-checkpoint-" + std::to_string(::getpid()));
  ~ScratchFile() { std::remove(path.c_str()); }
};

void write_all(const std::filesystem::path& path, const std::vector<std::uint8_t>& bytes) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  FUZZ_CHECK(f != nullptr);
  FUZZ_CHECK(std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size());
  FUZZ_CHECK(std::fclose(f) == 0);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static learn::Trainer trainer(fuzz::small_run_options());
  static const ScratchFile scratch;
  if (size == 0) return 0;
  // A checkpoint of this run: the header, each worker's random state, the rows, the CRC.
  constexpr std::size_t kHeader = 48, kState = sizeof(fw::Rng::State), kRow = sizeof(learn::Weight) * learn::kParamCount;
  const std::size_t rows = trainer.table().size();
  const std::size_t rows_at = kHeader + static_cast<std::size_t>(trainer.options().workers) * kState;
  const std::size_t covered = rows_at + rows * kRow;
  std::vector<std::uint8_t> file(data + 1, data + size);
  if ((data[0] & 1) != 0 && file.size() >= 4) {
    // Where this run's CRC goes if the file is long enough (so that bytes after it are trailing
    // bytes), else in its last four bytes.
    const std::size_t at = file.size() >= covered + 4 ? covered : file.size() - 4;
    const std::uint32_t crc = fw::crc32_update(0, file.data(), at);
    std::memcpy(file.data() + at, &crc, 4);
  }
  write_all(scratch.path, file);
  learn::CheckpointInfo info{};
  try {
    info = learn::read_checkpoint(scratch.path, trainer);
  } catch (const std::runtime_error& e) {
    FUZZ_CHECK(e.what()[0] != '\0');
    return 0;
  }
  // Accepted: a header of this run, the whole file read, and the trainer holding what it says.
  const std::vector<fw::Rng::State> states = trainer.rng_states();
  FUZZ_CHECK(file.size() == covered + 4);
  FUZZ_CHECK(info.episodes <= trainer.options().episodes);
  for (std::size_t w = 0; w < states.size(); ++w) {
    FUZZ_CHECK(std::memcmp(file.data() + kHeader + w * kState, states[w].words, kState) == 0);
  }
  const std::uint8_t* row = file.data() + rows_at;
  for (std::size_t r = 0; r < rows; ++r, row += kRow) {
    FUZZ_CHECK(std::memcmp(row, trainer.table().data()[r].p, kRow) == 0);
  }
  return 0;
}
