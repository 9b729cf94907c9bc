#include "lander/learn/trainer.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cinttypes>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <exception>
#include <limits>
#include <mutex>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <thread>

#include "lander/fw/crc32.hpp"
#include "lander/learn/build_info.hpp"
#include "lander/learn/files.hpp"
#include "lander/learn/golden.hpp"
#include "lander/learn/json_line.hpp"
#include "lander/learn/stop_signals.hpp"

#ifndef LANDER_VERSION
#define LANDER_VERSION "0.1.0"
#endif

namespace lander::learn {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------
// Options

void validate(const TrainOptions& o) {
  auto fail = [](const std::string& m) { throw std::invalid_argument(m); };
  if (o.episodes < 1 || o.episodes > kMaxEpisodes) fail("--episodes must be in [1, 1e8]");
  if (o.workers < 1 || o.workers > kMaxWorkers) fail("--workers must be in [1, 64]");
  if (!(o.coder.lambda >= 0.0 && o.coder.lambda <= 1.0)) fail("--lambda must be in [0, 1]");
  if (!(o.agent.alpha_v > 0.0) || !std::isfinite(o.agent.alpha_v)) fail("--alpha-v must be a finite number > 0");
  if (!(o.agent.alpha_u > 0.0) || !std::isfinite(o.agent.alpha_u)) fail("--alpha-u must be a finite number > 0");
  if (!(o.coder.threshold > 0.0 && o.coder.threshold < 1.0)) fail("--threshold must be in (0, 1)");
  if (o.coder.hash_bits < 1 || o.coder.hash_bits > kMaxTrainHashBits) fail("--hash-bits must be in [1, 26] (2^26 rows of 32 bytes are 2 GiB)");
  if (!std::isfinite(o.coder.exponent)) fail("--exponent must be finite");
  if (o.checkpoint_every < 1) fail("--checkpoint-every must be at least 1");
  // No flag sets it, but a config.json does: a v0 beyond f32's range would start the run at inf.
  if (!(std::abs(o.agent.critic_v0) <= 1e6)) fail("critic_v0 must be a finite number in [-1e6, 1e6]");
  make_config(o.coder);  // subsets and the rest of the tile coder (throws with the reason)
}

namespace {
std::string canonical_text(const TrainOptions& o) {
  std::string s = "lander-train-v1";
  s += ";subsets=" + format_subsets(parse_subsets(o.coder.subsets));
  s += ";exponent=" + hex_double(o.coder.exponent);
  s += ";hash_bits=" + std::to_string(o.coder.hash_bits);
  s += ";lambda=" + hex_double(o.coder.lambda);
  s += ";gamma=" + hex_double(o.coder.gamma);
  s += ";threshold=" + hex_double(o.coder.threshold);
  s += ";alpha_v=" + hex_double(o.agent.alpha_v);
  s += ";alpha_u=" + hex_double(o.agent.alpha_u);
  s += ";critic_v0=" + hex_double(o.agent.critic_v0);
  s += std::string(";truncated=") + (o.agent.truncated ? "1" : "0");
  s += ";variant=" + std::string(sim::to_string(o.variant));
  // Only when not the default, so that the runs trained before `--math` existed keep their fingerprints.
  if (o.math != sim::MathLibrary::libm) s += ";math=" + std::string(sim::to_string(o.math));
  s += ";seed=" + std::to_string(o.seed);
  s += ";workers=" + std::to_string(o.workers);
  return s;
}
}  // namespace

std::uint64_t fingerprint(const TrainOptions& o) {
  Digest d;
  const std::string s = canonical_text(o);
  d.bytes(s.data(), s.size());
  return d.value();
}

namespace {
nlohmann::ordered_json build_json(const BuildId& b) {
  return {{"commit", b.commit}, {"compiler", b.compiler}, {"libm", b.libm}};
}
// "libm" was added later: a config.json without it is read as a build that did not record it.
BuildId build_from_json(const nlohmann::json& j) {
  return {j.at("commit").get<std::string>(), j.at("compiler").get<std::string>(),
          j.contains("libm") ? j.at("libm").get<std::string>() : std::string()};
}
}  // namespace

std::string config_json(const TrainOptions& o, const std::vector<BuildId>& earlier_builds) {
  const TileCoder coder(make_config(o.coder));
  nlohmann::ordered_json j;
  j["version"] = LANDER_VERSION;
  j["build"] = build_json(this_build());
  if (!earlier_builds.empty()) {
    j["earlier_builds"] = nlohmann::ordered_json::array();
    for (const BuildId& b : earlier_builds) j["earlier_builds"].push_back(build_json(b));
  }
  j["episodes"] = o.episodes;
  j["seed"] = o.seed;
  j["workers"] = o.workers;
  j["lambda"] = o.coder.lambda;
  j["alpha_v"] = o.agent.alpha_v;
  j["alpha_u"] = o.agent.alpha_u;
  j["truncation"] = o.agent.truncated;
  j["subsets"] = format_subsets(parse_subsets(o.coder.subsets));
  j["exponent"] = o.coder.exponent;
  j["hash_bits"] = o.coder.hash_bits;
  j["threshold"] = o.coder.threshold;
  j["gamma"] = o.coder.gamma;
  j["critic_v0"] = o.agent.critic_v0;
  j["variant"] = std::string(sim::to_string(o.variant));
  j["math"] = std::string(sim::to_string(o.math));
  j["checkpoint_every"] = o.checkpoint_every;
  j["reproducible"] = o.workers == 1;  // Hogwild workers interleave updates nondeterministically
  char fp[20];
  std::snprintf(fp, sizeof fp, "%016" PRIx64, fingerprint(o));
  j["fingerprint"] = fp;
  j["derived"] = {{"families", coder.layout().family_count},
                  {"active_features", coder.active()},
                  {"raw_features", coder.layout().raw_total},
                  {"table_size", coder.layout().table_size},
                  {"trace_capacity", coder.layout().trace_capacity},
                  {"weight_sum", coder.weights().sum}};
  return j.dump(2) + "\n";
}

namespace {
// What is wrong with one key of a config.json; options_from_config_json names the file.
struct BadConfigKey : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// nlohmann's get<int>() of a JSON float is an unchecked cast (undefined behaviour beyond int's range,
// found by tests/fuzz/fuzz_config), and of an integer a silent truncation: integer options must be
// JSON integers within their type's range.
template <class T>
T json_integer(const nlohmann::json& j, const char* key) {
  const nlohmann::json& v = j.at(key);
  bool fits = false;
  if (v.is_number_unsigned()) {
    fits = v.get<std::uint64_t>() <= static_cast<std::uint64_t>(std::numeric_limits<T>::max());
  } else if (v.is_number_integer()) {
    const std::int64_t i = v.get<std::int64_t>();
    fits = i >= 0 ? static_cast<std::uint64_t>(i) <= static_cast<std::uint64_t>(std::numeric_limits<T>::max())
                  : std::numeric_limits<T>::is_signed && i >= static_cast<std::int64_t>(std::numeric_limits<T>::min());
  }
  if (!fits) {
    throw BadConfigKey(std::string("'") + key + "' must be an integer in the range of its option");
  }
  return v.get<T>();
}
template <class T>
T json_integer(const nlohmann::json& j, const char* key, T fallback) {
  return j.contains(key) ? json_integer<T>(j, key) : fallback;
}
// A key of another JSON type is named, with the type it must have (nlohmann's own message says
// neither: "type must be number, but is string").
const nlohmann::json& json_typed(const nlohmann::json& j, const char* key, nlohmann::json::value_t type, const char* what) {
  const nlohmann::json& v = j.at(key);
  const bool number = type == nlohmann::json::value_t::number_float;
  if (number ? !v.is_number() : v.type() != type) {
    throw BadConfigKey(std::string("'") + key + "' must be " + what + ", not " + v.type_name());
  }
  return v;
}
double json_double(const nlohmann::json& j, const char* key) {
  return json_typed(j, key, nlohmann::json::value_t::number_float, "a number").get<double>();
}
double json_double(const nlohmann::json& j, const char* key, double fallback) {
  return j.contains(key) ? json_double(j, key) : fallback;
}
}  // namespace

TrainOptions options_from_config_json(const std::string& text, const std::string& file) {
  const auto not_a_configuration = [&file](const std::string& why) {
    return std::runtime_error(file + " is not a lander run configuration: " + why);
  };
  TrainOptions o;
  try {
    const auto j = nlohmann::json::parse(text);
    o.episodes = json_integer<std::uint64_t>(j, "episodes");
    o.seed = json_integer<std::uint64_t>(j, "seed");
    o.workers = json_integer<int>(j, "workers");
    o.coder.lambda = json_double(j, "lambda");
    o.agent.alpha_v = json_double(j, "alpha_v");
    o.agent.alpha_u = json_double(j, "alpha_u");
    o.agent.truncated = json_typed(j, "truncation", nlohmann::json::value_t::boolean, "true or false").get<bool>();
    o.coder.subsets = json_typed(j, "subsets", nlohmann::json::value_t::string, "a string").get<std::string>();
    o.coder.exponent = json_double(j, "exponent");
    o.coder.hash_bits = json_integer<int>(j, "hash_bits");
    o.coder.threshold = json_double(j, "threshold");
    o.coder.gamma = json_double(j, "gamma", 1.0);
    o.agent.critic_v0 = json_double(j, "critic_v0", 1.0);
    const std::string variant = json_typed(j, "variant", nlohmann::json::value_t::string, "a string").get<std::string>();
    const auto v = sim::parse_variant(variant);
    if (!v) throw BadConfigKey("'variant' is '" + printable(variant) + "', not original or strict");
    o.variant = *v;
    if (j.contains("math")) {  // absent: a run from before `--math`, which used libm
      const std::string math = json_typed(j, "math", nlohmann::json::value_t::string, "a string").get<std::string>();
      const auto m = sim::parse_math_library(math);
      if (!m) throw BadConfigKey("'math' is '" + printable(math) + "', not libm or portable");
      o.math = *m;
    }
    o.checkpoint_every = json_integer<std::uint64_t>(j, "checkpoint_every", 5000);
  } catch (const BadConfigKey& e) {
    throw not_a_configuration(e.what());
  } catch (const nlohmann::json::exception& e) {
    throw not_a_configuration(e.what());
  }
  try {
    validate(o);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(file + " holds invalid options: " + e.what());
  }
  return o;
}

std::string TrainSummary::json() const {
  JsonLine j;
  j.add("episodes", episodes)
      .add("cumulative_return", cumulative_return)
      .add("last2000_mean_return", last2000_mean_return)
      .add("last2000_landing_rate", last2000_landing_rate)
      .add("decisions", decisions)
      .add("seconds", seconds)
      .add("decisions_per_second", decisions_per_second);
  return j.str();
}

// ---------------------------------------------------------------------------------------------
// Trainer

struct Trainer::Worker {
  sim::Episode env;
  std::unique_ptr<Agent<PlainAccess>> plain;
  std::unique_ptr<Agent<SharedAccess>> shared;
  explicit Worker(sim::Variant v) : env(v, sim::Frame::agent) {}
  EpisodeRecord run() {
    try {
      return plain ? plain->run_episode(env) : shared->run_episode(env);
    } catch (const std::invalid_argument& e) {  // the simulator refuses a non-finite action
      throw std::runtime_error(std::string("learning diverged (") + e.what() +
                               "): the weights overflowed; smaller --alpha-v/--alpha-u or more --hash-bits");
    }
  }
  fw::Rng& rng() { return plain ? plain->rng() : shared->rng(); }
};

Trainer::Trainer(const TrainOptions& options)
    : math_(options.math),
      options_((validate(options), options)),
      coder_(make_config(options.coder)),
      table_(coder_.layout().table_size, coder_.weights().sum, options.agent),
      epochs_(options_.workers) {
  for (int w = 0; w < options_.workers; ++w) {
    auto worker = std::make_unique<Worker>(options_.variant);
    const std::uint64_t seed = fw::derive_seed(options_.seed, static_cast<std::uint64_t>(w));
    if (options_.workers == 1) {
      worker->plain = std::make_unique<Agent<PlainAccess>>(coder_, table_.data(), options_.agent, seed);
    } else {
      worker->shared = std::make_unique<Agent<SharedAccess>>(coder_, table_.data(), options_.agent, seed, w, &epochs_);
    }
    workers_.push_back(std::move(worker));
  }
  // Up to 2^20 records up front; beyond, the log grows as episodes finish, so a long run fails (if
  // at all) when memory runs out, with its checkpoints on disk, not before it starts.
  records_.reserve(std::min<std::uint64_t>(options_.episodes, 1u << 20));
}

Trainer::~Trainer() = default;

std::uint64_t Trainer::run_until(std::uint64_t target, const EpisodeCallback& on_episode, const std::atomic<bool>* stop) {
  const std::uint64_t before = records_.size();
  auto stopped = [stop] { return stop != nullptr && stop->load(std::memory_order_relaxed); };
  if (workers_.size() == 1) {
    while (records_.size() < target && !stopped()) {
      records_.push_back(workers_[0]->run());
      if (on_episode) on_episode(records_.size(), records_.back());
    }
    return records_.size() - before;
  }
  std::atomic<std::uint64_t> claimed{records_.size()};
  std::mutex log_mutex;
  std::atomic<bool> failed{false};
  std::exception_ptr failure;  // the first worker's error, rethrown here once all have stopped
  std::vector<std::thread> threads;
  for (auto& w : workers_) {
    threads.emplace_back([&, worker = w.get()] {
      try {
        while (!stopped() && !failed.load(std::memory_order_relaxed) &&
               claimed.fetch_add(1, std::memory_order_relaxed) < target) {
          const EpisodeRecord rec = worker->run();
          const std::lock_guard<std::mutex> lock(log_mutex);
          records_.push_back(rec);  // the i-th to finish is episode i
          if (on_episode) on_episode(records_.size(), rec);
        }
      } catch (...) {
        const std::lock_guard<std::mutex> lock(log_mutex);
        if (!failure) failure = std::current_exception();
        failed.store(true, std::memory_order_relaxed);
      }
    });
  }
  for (auto& t : threads) t.join();
  if (failure) std::rethrow_exception(failure);
  return records_.size() - before;
}

std::uint64_t Trainer::decisions() const {
  std::uint64_t n = 0;
  for (const EpisodeRecord& r : records_) n += static_cast<std::uint64_t>(r.decisions);
  return n;
}

std::uint64_t Trainer::rereads_skipped() const {
  std::uint64_t n = 0;
  for (const auto& w : workers_) n += w->shared ? w->shared->reread_skipped() : 0;
  return n;
}

std::vector<fw::Rng::State> Trainer::rng_states() const {
  std::vector<fw::Rng::State> out;
  for (const auto& w : workers_) out.push_back(w->rng().state());
  return out;
}

void Trainer::set_rng_states(const std::vector<fw::Rng::State>& states) {
  if (states.size() != workers_.size()) throw std::runtime_error("checkpoint has a different number of workers");
  for (std::size_t i = 0; i < states.size(); ++i) workers_[i]->rng().set_state(states[i]);
}

TrainSummary Trainer::summary(double seconds, std::uint64_t decisions_now) const {
  TrainSummary s;
  s.episodes = records_.size();
  for (const EpisodeRecord& r : records_) s.cumulative_return += r.ret;
  const std::size_t window = std::min<std::size_t>(kSummaryWindow, records_.size());
  double sum = 0.0;
  std::size_t landed = 0;
  for (std::size_t i = records_.size() - window; i < records_.size(); ++i) {
    sum += records_[i].ret;
    landed += records_[i].outcome == sim::Outcome::landed;
  }
  if (window > 0) {
    s.last2000_mean_return = sum / static_cast<double>(window);
    s.last2000_landing_rate = static_cast<double>(landed) / static_cast<double>(window);
  }
  s.decisions = decisions();
  s.seconds = seconds;
  s.decisions_per_second = seconds > 0 ? static_cast<double>(decisions_now) / seconds : 0.0;
  return s;
}

// ---------------------------------------------------------------------------------------------
// Episode log

std::string episode_row(std::uint64_t number, const EpisodeRecord& r) {
  char buf[256];
  std::snprintf(buf, sizeof buf, "%" PRIu64 ",%.17g,%s,%d,%.17g,%.17g,%.17g\n", number, r.ret,
                std::string(sim::to_string(r.outcome)).c_str(), r.decisions, r.final_x, r.peak_impact, r.fuel);
  return buf;
}

const char* parse_episode_row(std::string_view line, std::uint64_t& number, EpisodeRecord& r) {
  std::string_view field[7];
  std::size_t fields = 0, start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    if (fields == 7) return "more than 7 fields";
    field[fields++] = line.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start);
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  if (fields != 7) return "fewer than 7 fields";
  // from_chars, not sscanf: all of the field, no sign or space in front, and an overflow is an error.
  const auto whole = [](std::string_view f, auto& v) {
    const auto [end, ec] = std::from_chars(f.data(), f.data() + f.size(), v);
    return !f.empty() && ec == std::errc() && end == f.data() + f.size();
  };
  // A written row's numbers are finite: an infinite return would make the summary's sums null.
  const auto finite = [&whole](std::string_view f, double& v) { return whole(f, v) && std::isfinite(v); };
  if (!whole(field[0], number)) return "bad episode number";
  if (!finite(field[1], r.ret)) return "bad return";
  const std::string_view o = field[2];
  if (o == "landed") {
    r.outcome = sim::Outcome::landed;
  } else if (o == "crashed") {
    r.outcome = sim::Outcome::crashed;
  } else if (o == "timeout") {
    r.outcome = sim::Outcome::timeout;
  } else if (o == "flying") {
    r.outcome = sim::Outcome::flying;
  } else {
    return "bad outcome";
  }
  if (!whole(field[3], r.decisions) || r.decisions < 0) return "bad decisions";
  if (!finite(field[4], r.final_x)) return "bad final_x";
  if (!finite(field[5], r.peak_impact)) return "bad peak_impact";
  if (!finite(field[6], r.fuel)) return "bad fuel";
  return nullptr;
}

std::vector<EpisodeRecord> parse_episodes_csv(const std::string& text, std::uint64_t expected, const std::string& name) {
  const std::string_view header(kEpisodesHeader);
  if (text.compare(0, header.size(), header) != 0) throw std::runtime_error(name + ": line 1 is not the episode log's header");
  std::vector<EpisodeRecord> out;
  for (std::size_t pos = header.size(); pos < text.size();) {
    const std::size_t nl = std::min(text.find('\n', pos), text.size());
    const std::string_view line(text.data() + pos, nl - pos);
    pos = nl + 1;
    const std::uint64_t row = out.size() + 1;
    EpisodeRecord r;
    std::uint64_t number = 0;
    const char* bad = parse_episode_row(line, number, r);
    if (bad == nullptr && number != row) bad = "episode number out of order";
    // Every row is written with its line end, so a checkpoint's share of the log ends with one; a
    // row cut inside its last number would otherwise parse, and the resumed run's first row would
    // be appended to it.
    if (bad == nullptr && nl == text.size()) bad = "no line end (a row cut short)";
    if (bad != nullptr) {
      throw std::runtime_error(name + ": row " + std::to_string(row) + " (line " + std::to_string(row + 1) + "): " + bad);
    }
    out.push_back(r);
  }
  if (out.size() != expected) {
    throw std::runtime_error(name + " holds " + std::to_string(out.size()) + " episodes, the checkpoint " +
                             std::to_string(expected));
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Checkpoint

namespace {
constexpr char kCheckpointMagic[8] = {'L', 'L', 'C', 'K', 'P', 'T', '\r', '\n'};
// Version 2: rows of f32 parameters (version 1 held f64).
constexpr std::uint32_t kCheckpointVersion = 2;
// Rows are streamed through a buffer of this many: checkpoints hold only the five parameters.
constexpr std::size_t kChunkRows = 1 << 14;

struct CheckpointHeader {
  char magic[8];
  std::uint32_t version;
  std::uint32_t params_per_row;
  std::uint64_t fingerprint;
  std::uint64_t episodes;
  std::uint64_t csv_bytes;
  std::uint32_t workers;
  std::uint32_t rows;
};
static_assert(sizeof(CheckpointHeader) == 48);

class CrcWriter {
 public:
  explicit CrcWriter(AtomicFile& f) : f_(f) {}
  void write(const void* p, std::size_t n) {
    crc_ = fw::crc32_update(crc_, static_cast<const std::uint8_t*>(p), n);
    f_.write(p, n);
  }
  std::uint32_t crc() const { return crc_; }

 private:
  AtomicFile& f_;
  std::uint32_t crc_ = 0;
};
}  // namespace

void write_checkpoint(const fs::path& path, const Trainer& trainer, std::uint64_t csv_bytes) {
  AtomicFile file(path);
  CrcWriter out(file);
  CheckpointHeader h{};
  std::memcpy(h.magic, kCheckpointMagic, sizeof h.magic);
  h.version = kCheckpointVersion;
  h.params_per_row = kParamCount;
  h.fingerprint = fingerprint(trainer.options());
  h.episodes = trainer.episodes_done();
  h.csv_bytes = csv_bytes;
  h.workers = static_cast<std::uint32_t>(trainer.options().workers);
  h.rows = trainer.table().size();
  out.write(&h, sizeof h);
  for (const fw::Rng::State& s : trainer.rng_states()) out.write(s.words, sizeof s.words);
  // The five parameters of each row, not the learner's run counts that share it.
  std::vector<Weight> chunk(kChunkRows * kParamCount);
  const ParamRow* rows = trainer.table().data();
  for (std::size_t i = 0; i < h.rows; i += kChunkRows) {
    const std::size_t n = std::min<std::size_t>(kChunkRows, h.rows - i);
    for (std::size_t r = 0; r < n; ++r) std::memcpy(&chunk[r * kParamCount], rows[i + r].p, sizeof rows->p);
    out.write(chunk.data(), n * sizeof rows->p);
  }
  const std::uint32_t crc = out.crc();
  file.write(&crc, sizeof crc);
  file.commit();
}

CheckpointInfo read_checkpoint(const fs::path& path, Trainer& trainer) {
  InputFile in(path, kCheckpointInput);
  std::uint32_t crc = 0;
  auto read = [&](void* p, std::size_t n) {
    if (in.read(p, n) != n) throw std::runtime_error("corrupt checkpoint '" + path.string() + "': truncated");
    crc = fw::crc32_update(crc, static_cast<const std::uint8_t*>(p), n);
  };
  CheckpointHeader h{};
  read(&h, sizeof h);
  const std::string where = "checkpoint '" + path.string() + "'";
  if (std::memcmp(h.magic, kCheckpointMagic, sizeof h.magic) != 0) throw std::runtime_error(where + " is not a lander checkpoint");
  if (h.version != kCheckpointVersion) {
    throw std::runtime_error(where + ": unsupported version " + std::to_string(h.version) +
                             (h.version == 1 ? " (f64 rows, from an older build)" : " (a newer build's, or a corrupt header)"));
  }
  // The header's fields are only trusted once the CRC over the whole file has been checked: a bit
  // flipped in the fingerprint or the episode count is corruption, not another configuration or an
  // --episodes below the run's. Only sizes that do not fit this run are judged before (the rows
  // could not be read), by the fingerprint: another configuration's table, or a corrupt header.
  const bool same_configuration = h.fingerprint == fingerprint(trainer.options());
  const std::string foreign = where + " is from another configuration (options differ from this run's)";
  if (h.params_per_row != kParamCount || h.rows != trainer.table().size() ||
      h.workers != static_cast<std::uint32_t>(trainer.options().workers)) {
    if (!same_configuration) throw std::runtime_error(foreign);
    throw std::runtime_error("corrupt " + where + ": header does not match the run");
  }
  std::vector<fw::Rng::State> states(h.workers);
  for (auto& s : states) read(s.words, sizeof s.words);
  {
    std::vector<Weight> chunk(kChunkRows * kParamCount);
    ParamRow* rows = trainer.table().data();
    for (std::size_t i = 0; i < h.rows; i += kChunkRows) {
      const std::size_t n = std::min<std::size_t>(kChunkRows, h.rows - i);
      read(chunk.data(), n * sizeof rows->p);
      for (std::size_t r = 0; r < n; ++r) std::memcpy(rows[i + r].p, &chunk[r * kParamCount], sizeof rows->p);
    }
  }
  const std::uint32_t computed = crc;
  std::uint32_t stored = 0;
  if (in.read(&stored, sizeof stored) != sizeof stored) throw std::runtime_error("corrupt " + where + ": truncated");
  if (stored != computed) throw std::runtime_error("corrupt " + where + ": CRC mismatch");
  char extra = 0;
  if (in.read(&extra, 1) != 0) throw std::runtime_error("corrupt " + where + ": trailing bytes");
  if (!same_configuration) throw std::runtime_error(foreign);
  if (h.episodes > trainer.options().episodes) {
    throw std::runtime_error(where + " already holds " + std::to_string(h.episodes) + " episodes, more than the " +
                             std::to_string(trainer.options().episodes) + " asked for");
  }
  trainer.set_rng_states(states);
  return {h.episodes, h.csv_bytes};
}

// ---------------------------------------------------------------------------------------------
// The run directory

namespace {

class EpisodeLog {
 public:
  // A log with other hard links (a run taken by `lander sweep --reuse`, or copied with cp -l) is
  // another run's log too: it is never truncated or appended in place, but replaced by a file of
  // this run's own, so that the other run keeps its episodes.
  // `kept`: the log's first bytes, which the checkpoint covers (a resume read them already).
  EpisodeLog(const fs::path& path, std::string_view kept, bool fresh) : path_(path) {
    struct stat st {};
    const bool shared = ::stat(path.c_str(), &st) == 0 && st.st_nlink > 1;
    if (fresh) {
      if (shared && ::unlink(path.c_str()) != 0) throw_io_error("cannot replace", path);
      file_ = std::fopen(path.c_str(), "wb");
      if (!file_) throw_io_error("cannot create", path);
      write(kEpisodesHeader);
    } else {
      if (shared) write_file_atomically(path, kept);
      if (::truncate(path.c_str(), static_cast<off_t>(kept.size())) != 0) throw_io_error("cannot truncate", path);
      file_ = std::fopen(path.c_str(), "ab");
      if (!file_) throw_io_error("cannot open", path);
    }
  }
  ~EpisodeLog() {
    if (file_) std::fclose(file_);
  }
  void write(const std::string& text) {
    if (std::fwrite(text.data(), 1, text.size(), file_) != text.size()) throw_io_error("cannot write", path_);
  }
  // Makes everything written so far durable; returns the file's size.
  std::uint64_t sync() {
    if (std::fflush(file_) != 0 || ::fsync(::fileno(file_)) != 0) throw_io_error("cannot write", path_);
    const long size = std::ftell(file_);
    if (size < 0) throw_io_error("cannot tell the size of", path_);
    return static_cast<std::uint64_t>(size);
  }

 private:
  fs::path path_;
  std::FILE* file_ = nullptr;
};

class Progress {
 public:
  Progress(std::uint64_t target, std::uint64_t start, bool quiet)
      : target_(target), start_(start), quiet_(quiet), tty_(::isatty(2) == 1), t0_(Clock::now()), last_(t0_) {}

  void episode(std::uint64_t number, const EpisodeRecord& r) {
    window_.push_back(r);
    if (window_.size() > kWindow) window_.erase(window_.begin());
    if (quiet_) return;
    const auto now = Clock::now();
    const double since = std::chrono::duration<double>(now - last_).count();
    if (number != target_ && since < (tty_ ? 0.25 : 10.0)) return;
    last_ = now;
    double sum = 0;
    std::size_t landed = 0;
    for (const EpisodeRecord& e : window_) {
      sum += e.ret;
      landed += e.outcome == sim::Outcome::landed;
    }
    const double elapsed = std::chrono::duration<double>(now - t0_).count();
    const double rate = elapsed > 0 ? static_cast<double>(number - start_) / elapsed : 0.0;
    const double eta = rate > 0 ? static_cast<double>(target_ - number) / rate : 0.0;
    const int width = 24;
    const int filled = static_cast<int>(static_cast<double>(width) * static_cast<double>(number) / static_cast<double>(target_));
    std::string bar(static_cast<std::size_t>(filled), '#');
    bar.resize(static_cast<std::size_t>(width), '.');
    std::fprintf(stderr, "%s[%s] %" PRIu64 "/%" PRIu64 " episodes  %.0f ep/s  ETA %.0fs  mean return %.3f  landing %.1f%%%s",
                 tty_ ? "\r" : "", bar.c_str(), number, target_, rate, eta,
                 window_.empty() ? 0.0 : sum / static_cast<double>(window_.size()),
                 window_.empty() ? 0.0 : 100.0 * static_cast<double>(landed) / static_cast<double>(window_.size()),
                 tty_ ? "   " : "\n");
    if (tty_ && number == target_) std::fputc('\n', stderr);
    std::fflush(stderr);
  }

 private:
  using Clock = std::chrono::steady_clock;
  static constexpr std::size_t kWindow = 1000;  // rolling window of the bar's mean return and landing rate
  std::uint64_t target_, start_;
  bool quiet_, tty_;
  Clock::time_point t0_, last_;
  std::vector<EpisodeRecord> window_;
};

const char* const kRunFiles[] = {"episodes.csv", "config.json", "checkpoint", "summary.json"};
// What AtomicFile leaves of them when the process is killed between creating and renaming one.
const char* const kTemporaryFiles[] = {"checkpoint.tmp", "summary.json.tmp", "config.json.tmp"};

// Empty, or holding nothing but lander's own temporary files (a run killed in its first
// milliseconds leaves config.json.tmp): a fresh run may start there.
bool holds_no_run(const fs::path& dir) {
  for (const fs::directory_entry& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    const bool temporary = std::any_of(std::begin(kTemporaryFiles), std::end(kTemporaryFiles),
                                       [&name](const char* t) { return name == t; });
    if (!temporary || !e.is_regular_file() || e.is_symlink()) return false;
  }
  return true;
}

}  // namespace

TrainOptions load_run_options(const fs::path& dir) {
  // No config.json is no run, not a read error: a run killed in its first milliseconds leaves at
  // most config.json.tmp.
  std::error_code ec;
  const fs::file_status config = fs::symlink_status(dir / "config.json", ec);
  // A directory that cannot be searched (permissions) is not one without a run.
  if (ec && ec != std::errc::no_such_file_or_directory) {
    throw std::runtime_error("cannot read '" + printable_path(dir / "config.json") + "': " + ec.message());
  }
  if (!fs::exists(config)) {
    throw std::runtime_error("'" + printable_path(dir) + "' holds no run (no config.json)");
  }
  return options_from_config_json(read_text_file(dir / "config.json", kConfigInput), printable_path(dir / "config.json"));
}

std::vector<BuildId> run_builds(const fs::path& dir) {
  if (!fs::exists(dir / "config.json")) return {};
  try {
    const auto j = nlohmann::json::parse(read_text_file(dir / "config.json", kConfigInput));
    std::vector<BuildId> builds;
    if (j.contains("earlier_builds")) {
      for (const auto& b : j.at("earlier_builds")) builds.push_back(build_from_json(b));
    }
    builds.push_back(build_from_json(j.at("build")));
    return builds;
  } catch (const std::exception&) {
    return {BuildId{}};
  }
}

std::string run_build(const fs::path& dir, std::string (BuildId::*describe)() const) {
  std::string phrase;
  for (const BuildId& b : run_builds(dir)) phrase += (phrase.empty() ? "" : ", then ") + (b.*describe)();
  return phrase.empty() ? (BuildId{}.*describe)() : phrase;
}

sim::MathLibrary run_math_library(const fs::path& dir) {
  try {
    const auto j = nlohmann::json::parse(read_text_file(dir / "config.json", kConfigInput));
    if (j.contains("math")) return sim::parse_math_library(j.at("math").get<std::string>()).value_or(sim::MathLibrary::libm);
  } catch (const std::exception&) {
    // An unreadable configuration is reported where the run's options are read.
  }
  return sim::MathLibrary::libm;
}

RunResult train_to_directory(const TrainOptions& options, const fs::path& dir, RunMode mode, bool quiet) {
  validate(options);
  // SIGINT/SIGTERM from here on: finish the episodes in flight, checkpoint, exit. The scope begins
  // before the run directory is read or written; before it a signal ends the process, or waits for
  // the scope (StopSignals::install_early). A file-size limit must give EFBIG from write(), not
  // kill the process.
  const StopSignals signals(/*ignore_file_size_signal=*/true);
  const auto t0 = std::chrono::steady_clock::now();
  const bool exists = fs::exists(dir);
  if (exists && !fs::is_directory(dir)) throw std::runtime_error("'" + printable_path(dir) + "' exists and is not a directory");
  const fs::path checkpoint = dir / "checkpoint";
  if (mode == RunMode::resume && !fs::exists(dir / "config.json")) {
    throw std::runtime_error("'" + printable_path(dir) + "' holds no run to resume (no config.json)");
  }
  const std::string not_empty = "run directory '" + dir.string() +
                                "' is not empty: use --resume to continue it or --force to overwrite it";
  if (mode == RunMode::fresh && exists && !holds_no_run(dir)) throw std::runtime_error(not_empty);
  fs::create_directories(dir);
  // Two trainers in one directory would interleave their rows and checkpoints. The directory itself
  // is locked (no lock file), and everything below is decided under the lock.
  const ExclusiveLock lock(dir, "run directory '" + dir.string() + "' is in use by another `lander train`");
  if (mode == RunMode::fresh && !holds_no_run(dir)) throw std::runtime_error(not_empty);
  if (mode != RunMode::resume) {
    for (const char* f : kTemporaryFiles) fs::remove(dir / f);
  }
  if (mode == RunMode::force) {
    for (const char* f : kRunFiles) fs::remove(dir / f);
  }
  const bool resume = mode == RunMode::resume && fs::exists(checkpoint);
  if (mode == RunMode::resume && !resume) {
    // A finished run always has its checkpoint: without it there is nothing to continue from, and
    // starting again would replace the run's results.
    if (fs::exists(dir / "summary.json")) {
      throw std::runtime_error("'" + printable_path(dir) +
                               "' holds a finished run but no checkpoint: it cannot be resumed (--force runs it again)");
    }
    if (!quiet) std::fprintf(stderr, "lander: %s has no checkpoint yet: starting the run from the beginning\n", dir.c_str());
  }

  // Everything a resume needs is read and checked before anything in the directory changes: a
  // corrupt or foreign checkpoint, or an --episodes below what it holds, leaves the run as it was.
  Trainer trainer(options);
  std::uint64_t csv_bytes = 0;
  std::string csv;  // on a resume, the log's rows the checkpoint covers
  if (resume) {
    const CheckpointInfo info = read_checkpoint(checkpoint, trainer);
    csv_bytes = info.csv_bytes;
    // Only the rows the checkpoint covers are read: those written after it are dropped, and the
    // resumed run writes them again.
    const fs::path csv_path = dir / "episodes.csv";
    InputFile log_in(csv_path, kEpisodeLogInput);
    const auto shorter = [&](std::uint64_t size) {
      return std::runtime_error(csv_path.string() + ": " + std::to_string(size) + " bytes, fewer than the " +
                                std::to_string(csv_bytes) + " its checkpoint covers");
    };
    if (log_in.size() < csv_bytes) throw shorter(log_in.size());
    csv.assign(csv_bytes, '\0');
    const std::size_t got = log_in.read(csv.data(), csv.size());
    if (got < csv.size()) throw shorter(got);
    trainer.restore_records(parse_episodes_csv(csv, info.episodes, csv_path.string()));
    // A finished run resumed to the episodes it has: nothing to do, and nothing is rewritten (its
    // summary keeps the time of the invocation that trained it).
    const fs::path summary_path = dir / "summary.json";
    if (trainer.episodes_done() == options.episodes && fs::exists(summary_path)) {
      RunResult result;
      result.summary = trainer.summary(0.0, 0);
      try {
        const auto saved = nlohmann::json::parse(read_text_file(summary_path, kSummaryInput));
        result.summary.seconds = saved.at("seconds").get<double>();
        result.summary.decisions_per_second = saved.at("decisions_per_second").get<double>();
      } catch (const std::exception&) {
        // An unreadable summary says only how long the training took: the zeros stand.
      }
      if (!quiet) std::fprintf(stderr, "lander: %s is finished (%llu episodes): nothing to do\n", dir.c_str(),
                               static_cast<unsigned long long>(options.episodes));
      return result;
    }
  }
  // A run continued by another build is a run of both: config.json keeps the earlier ones.
  std::vector<BuildId> earlier_builds;
  if (resume) earlier_builds = run_builds(dir);
  const BuildId now = this_build();
  if (!earlier_builds.empty() && earlier_builds.back() == now) {
    earlier_builds.pop_back();  // the build written as "build" below
  } else if (!earlier_builds.empty()) {
    const BuildId& last = earlier_builds.back();
    if (last.commit == now.commit && last.compiler == now.compiler && !last.libm.empty()) {
      // The same binary on another machine: its libm returns other bits (another CPU dispatch).
      std::fprintf(stderr,
                   "lander: warning: %s was trained so far with the math library %s; this machine's computes other "
                   "bits (%s), so the run will not end as an uninterrupted one would\n",
                   dir.c_str(), last.libm.c_str(), now.libm.c_str());
    } else {
      std::fprintf(stderr, "lander: warning: %s was trained so far by %s; this build (%s) continues it\n", dir.c_str(),
                   last.description().c_str(), now.description().c_str());
    }
  }
  if (mode == RunMode::resume) fs::remove(dir / "summary.json");  // no longer finished
  write_file_atomically(dir / "config.json", config_json(options, earlier_builds));
  EpisodeLog log(dir / "episodes.csv", csv, !resume);
  const std::uint64_t decisions_before = trainer.decisions();
  Progress progress(options.episodes, trainer.episodes_done(), quiet);
  RunResult result;
  while (trainer.episodes_done() < options.episodes) {
    const std::uint64_t every = options.checkpoint_every;
    const std::uint64_t next = std::min(options.episodes, (trainer.episodes_done() / every + 1) * every);
    trainer.run_until(
        next,
        [&](std::uint64_t n, const EpisodeRecord& r) {
          log.write(episode_row(n, r));
          progress.episode(n, r);
        },
        &StopSignals::flag());
    write_checkpoint(checkpoint, trainer, log.sync());
    if (signals.requested()) {
      result.interrupted = true;
      break;
    }
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  result.summary = trainer.summary(seconds, trainer.decisions() - decisions_before);
  if (!result.interrupted) write_file_atomically(dir / "summary.json", result.summary.json() + "\n");
  return result;
}

}  // namespace lander::learn
