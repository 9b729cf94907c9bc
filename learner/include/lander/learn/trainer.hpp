// Training: K workers run episodes against one shared parameter table (SPEC 4). One worker is
// deterministic (same seed, same build -> bit-identical episode log); several share the table without
// locks (Hogwild) and are not bit-reproducible. A run directory holds episodes.csv, config.json, an
// atomically replaced checkpoint and, once finished, summary.json.
#pragma once
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "lander/learn/actor_critic.hpp"
#include "lander/learn/build_info.hpp"
#include "lander/learn/files.hpp"
#include "lander/sim/host_math.hpp"

namespace lander::learn {

struct TrainOptions {
  std::uint64_t episodes = 20000;
  std::uint64_t seed = 1;
  int workers = 1;
  CoderOptions coder;
  AgentOptions agent;
  sim::Variant variant = sim::Variant::original;
  sim::MathLibrary math = sim::MathLibrary::libm;  // the process uses it while a Trainer of it lives
  std::uint64_t checkpoint_every = 5000;
};

inline constexpr int kMaxWorkers = 64;
// The bounds validate() enforces, which `lander train`'s options state too.
// A run keeps every episode's record in memory (40 bytes: 4 GB at the limit) and in episodes.csv
// (about 100 bytes each); 10^8 episodes take about a day here.
inline constexpr std::uint64_t kMaxEpisodes = 100'000'000;
inline constexpr int kMaxTrainHashBits = 26;  // 2^26 rows of 32 bytes are 2 GiB
inline constexpr std::uint64_t kSummaryWindow = 2000;

// A run directory's files as inputs: lander wrote them, so they are regular files (a FIFO there
// would hang a resume); config.json is well under a KiB, the others are bounded by what they hold.
inline constexpr InputKind kConfigInput{"a run's config.json", 1 << 20, true};
inline constexpr InputKind kSummaryInput{"a run's summary.json", 1 << 20, true};
inline constexpr InputKind kCheckpointInput{"a run's checkpoint", ~std::uint64_t{0}, true};
inline constexpr InputKind kEpisodeLogInput{"a run's episodes.csv", ~std::uint64_t{0}, true};

// Throws std::invalid_argument naming the offending option.
void validate(const TrainOptions& options);
// Digest of every option that changes what is learned (not episodes or checkpoint_every).
std::uint64_t fingerprint(const TrainOptions& options);
// `earlier_builds`: the builds that trained the run before this one, oldest first (a resume by
// another build), written as "earlier_builds".
std::string config_json(const TrainOptions& options, const std::vector<BuildId>& earlier_builds = {});
// Throws std::runtime_error "FILE is not a lander run configuration: ..." or "FILE holds invalid
// options: ...".
TrainOptions options_from_config_json(const std::string& json, const std::string& file = "config.json");

struct TrainSummary {
  std::uint64_t episodes = 0;
  double cumulative_return = 0.0;
  double last2000_mean_return = 0.0;
  double last2000_landing_rate = 0.0;
  std::uint64_t decisions = 0;
  double seconds = 0.0;               // wall time of this invocation
  double decisions_per_second = 0.0;  // decisions made in this invocation / seconds
  std::string json() const;
};

class Trainer {
 public:
  explicit Trainer(const TrainOptions& options);
  ~Trainer();
  Trainer(const Trainer&) = delete;
  Trainer& operator=(const Trainer&) = delete;

  // Called once per finished episode, in order of completion, never concurrently.
  using EpisodeCallback = std::function<void(std::uint64_t number, const EpisodeRecord& record)>;
  // Runs until `target` episodes have finished in all. If *stop becomes true no new episode starts
  // (those in flight finish and are recorded). Returns the number of episodes finished now.
  std::uint64_t run_until(std::uint64_t target, const EpisodeCallback& on_episode = {},
                          const std::atomic<bool>* stop = nullptr);

  const TrainOptions& options() const { return options_; }
  const TileCoder& coder() const { return coder_; }
  ParameterTable& table() { return table_; }
  const ParameterTable& table() const { return table_; }
  const std::vector<EpisodeRecord>& records() const { return records_; }
  void restore_records(std::vector<EpisodeRecord> records) { records_ = std::move(records); }
  std::uint64_t episodes_done() const { return records_.size(); }
  std::uint64_t decisions() const;  // over all recorded episodes
  std::vector<fw::Rng::State> rng_states() const;
  void set_rng_states(const std::vector<fw::Rng::State>& states);
  TrainSummary summary(double seconds, std::uint64_t decisions_now) const;
  // Hogwild workers: the decisions whose re-read of s was skipped, no other worker having written
  // since s was read (0 for one worker, which never re-reads).
  std::uint64_t rereads_skipped() const;

 private:
  struct Worker;
  // First, so that everything after it is computed with the run's math library (one at a time per
  // process: two Trainers of different libraries must not live at once).
  sim::ScopedMathLibrary math_;
  TrainOptions options_;
  TileCoder coder_;
  ParameterTable table_;
  WriteEpochs epochs_;  // the workers' (used by Hogwild workers only)
  std::vector<std::unique_ptr<Worker>> workers_;
  std::vector<EpisodeRecord> records_;
};

// Episode log: one CSV row per episode (17 significant digits, so a resumed run reads back the
// exact returns).
inline constexpr const char* kEpisodesHeader = "episode,return,outcome,decisions,final_x,peak_impact,fuel\n";
std::string episode_row(std::uint64_t number, const EpisodeRecord& r);
// One row as episode_row() writes it: seven fields, finite numbers, a known outcome. Returns nullptr,
// or what is wrong ("bad return").
const char* parse_episode_row(std::string_view line, std::uint64_t& number, EpisodeRecord& r);
// The rows of a log that must hold `expected` episodes. Throws std::runtime_error naming `name` and
// what is wrong: "NAME: row N (line N+1): bad return".
std::vector<EpisodeRecord> parse_episodes_csv(const std::string& text, std::uint64_t expected,
                                              const std::string& name = "episodes.csv");

// Checkpoint: the parameter table, every worker's random state, the episode count and how much of
// episodes.csv belongs to it, behind a CRC-32. Written atomically; read back streaming (the table is
// never held twice in memory).
void write_checkpoint(const std::filesystem::path& path, const Trainer& trainer, std::uint64_t csv_bytes);
// Loads into `trainer` (built with the run's options). Throws std::runtime_error for a corrupt file
// or one from another configuration.
struct CheckpointInfo {
  std::uint64_t episodes;
  std::uint64_t csv_bytes;  // how much of episodes.csv the checkpoint covers
};
CheckpointInfo read_checkpoint(const std::filesystem::path& path, Trainer& trainer);

enum class RunMode { fresh, resume, force };
struct RunResult {
  TrainSummary summary;
  bool interrupted = false;  // stopped by SIGINT/SIGTERM after a checkpoint
};
// The whole `lander train` job in one directory. Progress goes to stderr unless quiet.
RunResult train_to_directory(const TrainOptions& options, const std::filesystem::path& dir, RunMode mode,
                             bool quiet);
// The options a run directory was started with (its config.json).
TrainOptions load_run_options(const std::filesystem::path& dir);
// The builds that trained the run in DIR, oldest first, from its config.json ("earlier_builds", then
// "build"); one unrecorded build (BuildId{}) for a run trained before lander recorded its builds, or
// whose config.json cannot be read. Empty without config.json.
std::vector<BuildId> run_builds(const std::filesystem::path& dir);
// run_builds() in one phrase of their descriptions: "A", or "A, then B" for a run that B resumed;
// each build as `describe` gives it (the report compares code builds by BuildId::code).
std::string run_build(const std::filesystem::path& dir,
                      std::string (BuildId::*describe)() const = &BuildId::description);
// The math library the run in DIR trains with (config.json's "math"; libm when absent or unreadable).
sim::MathLibrary run_math_library(const std::filesystem::path& dir);

}  // namespace lander::learn
