// `lander export`, `inspect`, `fly` and `replay`: the frozen policy as a blob, and the firmware
// controller flying it in the loop (see docs/policy-blob.md and docs/controller.md).
#include <cinttypes>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <memory>
#include <sstream>

#include "cli.hpp"
#include "lander/fw/controller.hpp"
#include "lander/fw/record_stream.hpp"
#include "lander/learn/blob_writer.hpp"
#include "lander/learn/files.hpp"
#include "lander/learn/flight.hpp"
#include "lander/learn/imitate.hpp"
#include "lander/learn/json_line.hpp"
#include "lander/learn/report.hpp"
#include "lander/learn/rescue.hpp"
#include "lander/learn/trainer.hpp"
#include "lander/sim/baseline.hpp"

namespace lander::cli {

namespace fs = std::filesystem;

namespace {

std::string hex64(std::uint64_t v) {
  char buf[20];
  std::snprintf(buf, sizeof buf, "%016" PRIx64, v);
  return buf;
}

// A blob file loaded into a controller that adopts the blob's own configuration.
struct LoadedPolicy {
  std::vector<std::uint8_t> bytes;
  std::unique_ptr<fw::AdoptingController::Workspace> workspace = std::make_unique<fw::AdoptingController::Workspace>();
  fw::AdoptingController controller{*workspace};

  explicit LoadedPolicy(const std::string& path, bool stochastic = false, std::uint64_t seed = 0)
      : bytes(read_policy_file(path)) {
    const fw::BlobError e = controller.load(
        bytes.data(), bytes.size(), stochastic ? fw::AdoptingController::Mode::stochastic : fw::AdoptingController::Mode::greedy,
        seed);
    if (e == fw::BlobError::ok) return;
    if (e == fw::BlobError::fused_multiply_add) throw std::runtime_error(std::string("this lander cannot fly a policy: ") + fw::to_string(e));
    // A valid greedy-only blob asked to sample: say what to do rather than name the missing table.
    fw::PolicyView view;
    if (stochastic && fw::read_blob(bytes.data(), bytes.size(), view) == fw::BlobError::ok && !view.has_sigma()) {
      throw std::runtime_error("'" + learn::printable_path(path) + "' has no sigma tables for the stochastic mode: export it with --with-sigma");
    }
    // The adopting controller's one refusal of a valid blob: more active features than its
    // workspace holds. "Another tile-coder configuration" would not say that.
    if (e == fw::BlobError::config_mismatch && fw::read_blob(bytes.data(), bytes.size(), view) == fw::BlobError::ok) {
      const fw::Layout layout = fw::make_layout(view.config);
      if (layout.ok() && layout.active > fw::kMaxAdoptedActive) {
        throw std::runtime_error("'" + learn::printable_path(path) + "' is a valid policy, but its configuration has " +
                                 std::to_string(layout.active) + " active features, more than the " +
                                 std::to_string(fw::kMaxAdoptedActive) + " the host tools' controller holds");
      }
    }
    throw std::runtime_error("'" + learn::printable_path(path) + "' is not a valid policy: " + fw::to_string(e));
  }
  learn::Controller as_flight_controller() {
    return [this](const sim::Observation& obs) {
      const fw::Command c = controller.step(obs);
      return sim::Action{c.thrust, c.rcs};
    };
  }
};

void print_summary(const learn::FlightSummary& s) { std::printf("%s\n", learn::summary_json(s).c_str()); }

}  // namespace

void register_export(CLI::App& app) {
  struct Args {
    std::string run, out, dtype = "f32", cpp, ns = "lander_policy";
    bool with_sigma = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("export", "Export a trained run's policy as a blob (and optionally C++)");
  cmd->add_option("run", a->run, "Run directory of `lander train` (or a .llpb blob, to write its C++ with --cpp)")
      ->required()->check(given_value());
  cmd->add_option("--out", a->out, "Blob file to write (.llpb)")->check(given_value());
  cmd->add_option("--dtype", a->dtype, "Weight type: f32 or i16 (per-table scale)")
      ->check(CLI::IsMember({"f32", "i16"}))->capture_default_str();
  cmd->add_flag("--with-sigma", a->with_sigma, "Include the sigma tables (the controller's stochastic mode)");
  cmd->add_option("--cpp", a->cpp, "Also write a C++ source embedding the blob and its configuration")->check(given_value());
  cmd->add_option("--namespace", a->ns, "Namespace of the generated C++")->check(given_value())->capture_default_str();
  cmd->callback([a, cmd] {
    if (a->out.empty() && a->cpp.empty()) throw UsageError("export: give --out, --cpp or both");
    if (cmd->count("--namespace") && a->cpp.empty()) throw UsageError("--namespace: names the namespace of --cpp, which is not given");
    // Neither output may replace what it is made from: the run's files, the source blob, each other.
    std::vector<std::string> inputs{a->run};
    for (const char* f : {"checkpoint", "config.json", "episodes.csv", "summary.json"}) inputs.push_back((fs::path(a->run) / f).string());
    if (!a->out.empty()) refuse_output_over("--out", a->out, inputs);
    if (!a->cpp.empty()) refuse_output_over("--cpp", a->cpp, inputs);
    if (!a->out.empty() && !a->cpp.empty() && same_file(a->out, a->cpp)) {
      throw UsageError("--cpp: '" + learn::printable(a->cpp) + "' is also --out: the C++ source would replace the blob");
    }
    std::vector<std::uint8_t> blob;
    fw::TileCoderConfig config;
    learn::JsonLine j;
    if (fs::is_regular_file(a->run)) {
      // An existing blob: validated, then written again (--out) and/or as C++ (--cpp) unchanged.
      if (cmd->count("--dtype") || a->with_sigma) throw UsageError("export: --dtype and --with-sigma need a run directory");
      blob = read_policy_file(a->run);
      fw::PolicyView v;
      const fw::BlobError e = fw::read_blob(blob.data(), blob.size(), v);
      if (e != fw::BlobError::ok) throw std::runtime_error("'" + learn::printable_path(a->run) + "' is not a valid policy: " + fw::to_string(e));
      config = v.config;
      j.add("source", a->run);
    } else {
      learn::TrainOptions options;
      try {
        options = learn::load_run_options(a->run);
      } catch (const std::exception& e) {
        throw UsageError(std::string("export: ") + e.what());
      }
      if (!fs::exists(fs::path(a->run) / "checkpoint")) throw UsageError("export: '" + a->run + "' has no checkpoint yet");
      if (!fs::exists(fs::path(a->run) / "summary.json")) {
        std::fprintf(stderr, "lander: export: the run in '%s' is not finished; exporting its last checkpoint\n", a->run.c_str());
      }
      learn::Trainer trainer(options);
      const learn::CheckpointInfo info = learn::read_checkpoint(fs::path(a->run) / "checkpoint", trainer);
      config = learn::make_config(options.coder);
      learn::ExportOptions eo;
      eo.dtype = a->dtype == "i16" ? learn::Dtype::i16 : learn::Dtype::f32;
      eo.with_sigma = a->with_sigma;
      blob = learn::make_blob(config, trainer.table(), options.agent.truncated, eo);
      // What the firmware would refuse is not written: weights past i16's scale range, or non-finite
      // weights of a run that diverged.
      fw::PolicyView check;
      const fw::BlobError e = fw::read_blob(blob.data(), blob.size(), check);
      if (e != fw::BlobError::ok) {
        throw std::runtime_error("export: the " + a->dtype + " blob of '" + a->run + "' would not be valid (" + fw::to_string(e) +
                                 (a->dtype == "i16" ? "): its weights are too large for i16; try --dtype f32" : ")"));
      }
      j.add("episodes", info.episodes).add("dtype", a->dtype).add("with_sigma", a->with_sigma);
      j.add("trained_by", learn::run_build(a->run));
    }
    // The C++ first: a bad --namespace is refused before either file is written.
    std::string source;
    if (!a->cpp.empty()) {
      try {
        source = learn::make_cpp_source(blob, config, a->ns);
      } catch (const std::invalid_argument& e) {
        throw UsageError(std::string("--namespace: ") + e.what());
      }
    }
    // Both outputs are written whole before either replaces its file: a full disk under the
    // second leaves the first as it was too. Each error names its option.
    struct Output {
      const char* option;
      const std::string& path;
      std::string_view bytes;
      std::unique_ptr<learn::AtomicFile> file;
    };
    std::vector<Output> outputs;
    if (!a->out.empty()) outputs.push_back({"--out", a->out, {reinterpret_cast<const char*>(blob.data()), blob.size()}, {}});
    if (!a->cpp.empty()) outputs.push_back({"--cpp", a->cpp, source, {}});
    const auto each = [&outputs](const auto& step) {
      for (Output& o : outputs) {
        try {
          step(o);
        } catch (const std::runtime_error& e) {
          throw std::runtime_error(std::string(o.option) + ": " + e.what());
        }
      }
    };
    each([](Output& o) {
      o.file = std::make_unique<learn::AtomicFile>(o.path);
      o.file->write(o.bytes);
    });
    each([](Output& o) { o.file->commit(); });
    if (!a->out.empty()) j.add("out", a->out);
    if (!a->cpp.empty()) j.add("cpp", a->cpp);
    j.add("bytes", static_cast<std::uint64_t>(blob.size())).add("fingerprint", hex64(fw::config_fingerprint(config)));
    std::printf("%s\n", j.str().c_str());
  });
}

// `lander imitate`: the baseline's commands fitted into the paper's tile coder (DAgger), written as
// a policy blob that `lander fly` flies greedy like an exported run.
void register_imitate(CLI::App& app) {
  struct Args {
    std::string out, dtype = "f32", variant = "original";
    learn::ImitateOptions options;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand(
      "imitate", "Fit the baseline controller's commands into the paper's tile coder (DAgger) and write the policy blob");
  cmd->add_option("--out", a->out, "Blob file to write (.llpb)")->required()->check(given_value());
  add_integer_option(*cmd, "--rounds", a->options.rounds, "DAgger rounds (round r flies the baseline's command with probability 2^-r)",
                     1, learn::kMaxImitateRounds)->capture_default_str();
  add_integer_option(*cmd, "--episodes", a->options.episodes, "Episodes per round", 1, learn::kMaxImitateEpisodes)
      ->capture_default_str();
  cmd->add_option("--alpha", a->options.alpha, "LMS step size in (0, 1]")->check(finite_in(1e-12, 1.0))->capture_default_str();
  add_integer_option(*cmd, "--seed", a->options.seed, "Seed of the rounds' initial states and mixing draws")->capture_default_str();
  cmd->add_option("--dtype", a->dtype, "Weight type: f32 or i16 (per-table scale)")
      ->check(CLI::IsMember({"f32", "i16"}))->capture_default_str();
  add_variant_option(*cmd, a->variant);
  add_math_option(*cmd);
  cmd->callback([a] {
    a->options.variant = parse_variant_option(a->variant);
    learn::validate(a->options);
    // Opened first: an output that cannot be written fails now, not after the rounds.
    learn::AtomicFile file(a->out);
    const learn::ParameterTable table = learn::imitate_baseline(a->options, [](const learn::ImitateRound& r) {
      learn::JsonLine j;
      j.add("round", r.round).add("beta", r.beta).add("landing_rate", r.flown.landing_rate).add("mean_return", r.flown.mean_return);
      j.add("rms_thrust", r.rms_thrust).add("rms_rcs", r.rms_rcs);
      std::printf("%s\n", j.str().c_str());
      std::fflush(stdout);
    });
    learn::ExportOptions eo;
    eo.dtype = a->dtype == "i16" ? learn::Dtype::i16 : learn::Dtype::f32;
    const std::vector<std::uint8_t> blob = learn::make_blob(learn::make_config(a->options.coder), table, true, eo);
    fw::PolicyView check;
    const fw::BlobError e = fw::read_blob(blob.data(), blob.size(), check);
    if (e != fw::BlobError::ok) throw std::runtime_error("imitate: the " + a->dtype + " blob would not be valid (" + fw::to_string(e) + ")");
    file.write({reinterpret_cast<const char*>(blob.data()), blob.size()});
    file.commit();
    learn::JsonLine j;
    j.add("rounds", a->options.rounds).add("episodes", a->options.episodes).add("alpha", a->options.alpha);
    j.add("dtype", a->dtype).add("out", a->out);
    std::printf("%s\n", j.str().c_str());
  });
}

void register_inspect(CLI::App& app) {
  auto path = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand("inspect", "Print a policy blob's header as JSON and whether it is valid");
  cmd->add_option("policy", *path, "Blob file (.llpb)")->required()->check(given_value());
  cmd->callback([path] {
    std::uint64_t length = 0;
    const std::vector<std::uint8_t> bytes = read_policy_file(*path, "", &length);
    fw::PolicyView v;
    const fw::BlobError e = fw::read_blob(bytes.data(), bytes.size(), v);
    learn::JsonLine j;
    j.add("policy", *path).add("valid", e == fw::BlobError::ok).add("bytes", length);
    if (e != fw::BlobError::ok) {
      j.add("error", fw::to_string(e));
      std::printf("%s\n", j.str().c_str());
      std::exit(1);
    }
    const fw::Layout L = fw::make_layout(v.config);
    j.add("version", static_cast<int>(fw::kBlobVersion)).add("fingerprint", hex64(v.fingerprint))
        .add("subsets", learn::format_subsets(v.config.subset_sizes)).add("exponent", v.config.exponent)
        .add("hash_bits", v.config.hash_bits).add("lambda", v.config.lambda).add("gamma", v.config.gamma)
        .add("threshold", v.config.threshold).add("families", L.family_count).add("active_features", L.active)
        .add("table_entries", v.table_entries).add("truncated", v.truncated()).add("stochastic_mode", v.has_sigma());
    std::string variables = "[";
    for (int i = 0; i < fw::kVariables; ++i) {
      const fw::VariableSpec& s = v.config.variables[static_cast<std::size_t>(i)];
      learn::JsonLine vj;
      vj.add("name", fw::kVariableNames[i]).add("width", s.width).add("tiles", s.tiles).add("offsets", s.offsets)
          .add("lo", s.lo).add("hi", s.hi).add("wraps", s.wraps);
      variables += (i ? "," : "") + vj.str();
    }
    j.add_raw("variables", variables + "]");
    auto bounds = [](const fw::ActionBounds& b) {
      learn::JsonLine bj;
      bj.add("min", b.a_min).add("max", b.a_max).add("sigma_min", b.sigma_min).add("sigma_max", b.sigma_max);
      return bj.str();
    };
    j.add_raw("thrust", bounds(v.thrust)).add_raw("rcs", bounds(v.rcs));
    std::string tables = "[";
    bool first = true;
    for (std::uint32_t t = 0; t < fw::kBlobMaxTables; ++t) {
      if (!v.present[t]) continue;
      learn::JsonLine tj;
      tj.add("name", fw::kTableNames[t]).add("dtype", v.tables[t].type == fw::TableType::f32 ? "f32" : "i16")
          .add("scale", v.tables[t].scale);
      tables += (first ? "" : ",") + tj.str();
      first = false;
    }
    j.add_raw("tables", tables + "]");
    std::printf("%s\n", j.str().c_str());
  });
}

void register_fly(CLI::App& app) {
  struct Args {
    std::string policy, trace, variant = "original";
    int episodes = 200;
    std::uint64_t seed = 1;
    bool stochastic = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("fly", "Fly a policy blob in the loop: the firmware controller at 2 Hz in the 20 Hz simulator");
  cmd->add_option("policy", a->policy, "Blob file (.llpb)")->required()->check(given_value());
  add_integer_option(*cmd, "--episodes", a->episodes, "Episodes", 1, 100000000)->capture_default_str();
  add_integer_option(*cmd, "--seed", a->seed, "Seed of the initial states")->capture_default_str();
  cmd->add_option("--trace", a->trace, "Write every decision to this CSV file")->check(given_value());
  cmd->add_flag("--stochastic", a->stochastic,
                "Sample the policy (the controller's seeded stochastic mode; needs a blob exported --with-sigma)");
  add_variant_option(*cmd, a->variant);
  add_math_option(*cmd);
  cmd->callback([a] {
    if (!a->trace.empty()) refuse_output_over("--trace", a->trace, {a->policy});
    LoadedPolicy policy(a->policy, a->stochastic, a->seed);
    learn::FlightOptions fo;
    fo.episodes = a->episodes;
    fo.seed = a->seed;
    fo.variant = parse_variant_option(a->variant);
    print_summary(fly_traced(policy.as_flight_controller(), fo, a->trace));
  });
}

// `lander rescue`: which of a controller's failed episodes could any controller have landed? Each
// failure is searched (lander/learn/rescue.hpp); one JSON line per failure, then a summary whose
// landing_rate_bound is the landing rate no policy exceeds on these initial states if the search
// missed nothing.
void register_rescue(CLI::App& app) {
  struct Args {
    std::string policy, variant = "original";
    int episodes = 200;
    std::uint64_t seed = 1;
    learn::RescueOptions search;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand(
      "rescue", "Search the episodes a controller fails for any commands that land them: an upper bound on the landing rate");
  cmd->add_option("--policy", a->policy, "Blob file (.llpb) flown greedy; the baseline controller if not given")->check(given_value());
  add_integer_option(*cmd, "--episodes", a->episodes, "Episodes", 1, 100000000)->capture_default_str();
  add_integer_option(*cmd, "--seed", a->seed, "Seed of the initial states")->capture_default_str();
  add_variant_option(*cmd, a->variant);
  add_math_option(*cmd);
  add_integer_option(*cmd, "--grid-depth", a->search.grid_depth, "Decisions searched exhaustively over the grid", 0,
                     learn::kMaxRescueGridDepth)->capture_default_str();
  add_integer_option(*cmd, "--grid-levels", a->search.grid_levels, "Values of each control on the grid", 2,
                     learn::kMaxRescueGridLevels)->capture_default_str();
  add_integer_option(*cmd, "--samples", a->search.samples, "Random command sequences", std::uint64_t{0},
                     learn::kMaxRescueSamples)->capture_default_str();
  add_integer_option(*cmd, "--horizon", a->search.horizon, "Decisions of each random sequence before the baseline takes over", 1,
                     learn::kMaxRescueHorizon)->capture_default_str();
  add_integer_option(*cmd, "--search-seed", a->search.seed, "Seed of the random sequences")->capture_default_str();
  cmd->callback([a] {
    a->search.variant = parse_variant_option(a->variant);
    std::unique_ptr<LoadedPolicy> policy;
    if (!a->policy.empty()) policy = std::make_unique<LoadedPolicy>(a->policy);
    const sim::BaselineController baseline;
    const learn::Controller controller =
        policy ? policy->as_flight_controller() : [&baseline](const sim::Observation& o) { return baseline.step(o); };
    int landed = 0, rescued = 0, unsaved = 0;
    std::uint64_t sequences = 0;
    for (int i = 0; i < a->episodes; ++i) {
      const std::uint64_t episode_seed = fw::derive_seed(a->seed, static_cast<std::uint64_t>(i));
      const learn::FlightRecord flown = learn::fly_episode(controller, a->search.variant, episode_seed, i);
      if (flown.outcome == sim::Outcome::landed) {
        ++landed;
        continue;
      }
      const learn::RescueResult r = learn::search_rescue(episode_seed, a->search);
      (r.landed ? rescued : unsaved) += 1;
      sequences += r.sequences;
      learn::JsonLine j;
      j.add("episode", i).add("outcome", sim::to_string(flown.outcome));
      j.add("x", r.start.x).add("y", r.start.y).add("theta", r.start.theta);
      j.add("rescued", r.landed).add("sequences", r.sequences).add("rescue_return", r.landing_return);
      std::printf("%s\n", j.str().c_str());
    }
    const double n = a->episodes;
    learn::JsonLine j;
    j.add("episodes", a->episodes).add("controller", a->policy.empty() ? std::string("baseline") : a->policy);
    j.add("landing_rate", landed / n).add("failures", a->episodes - landed).add("rescued", rescued).add("unsaved", unsaved);
    j.add("sequences", sequences).add("landing_rate_bound", (a->episodes - unsaved) / n);
    std::printf("%s\n", j.str().c_str());
  });
}

// The observation/command stream of a controller-in-the-loop run (lander/fw/record_stream.hpp), for
// processor-in-the-loop replay on the target.
void register_record(CLI::App& app) {
  struct Args {
    std::string policy, out, variant = "original";
    int episodes = 20;
    std::uint64_t seed = 1;
    bool stochastic = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("record", "Record a controller-in-the-loop stream (observations and commands) for PIL replay");
  cmd->add_option("policy", a->policy, "Blob file (.llpb)")->required()->check(given_value());
  add_integer_option(*cmd, "--episodes", a->episodes, "Episodes flown", 1, 100000)->capture_default_str();
  add_integer_option(*cmd, "--seed", a->seed, "Seed of the initial states")->capture_default_str();
  cmd->add_option("--out", a->out, "Stream file to write")->required()->check(given_value());
  cmd->add_flag("--stochastic", a->stochastic,
                "Sample the policy (the controller's stochastic mode seeded with --seed; needs a blob exported --with-sigma)");
  add_variant_option(*cmd, a->variant);
  add_math_option(*cmd);
  cmd->callback([a] {
    refuse_output_over("--out", a->out, {a->policy});
    LoadedPolicy policy(a->policy, a->stochastic, a->seed);
    using Record = fw::record_stream::Record;
    std::vector<Record> records;
    auto note = [&](const sim::Observation& o) {
      const fw::Command c = policy.controller.step(o);
      Record r{};
      std::copy(o.begin(), o.end(), r.obs);
      r.thrust = c.thrust;
      r.rcs = c.rcs;
      r.status = c.status;
      records.push_back(r);
      return sim::Action{c.thrust, c.rcs};
    };
    for (int e = 0; e < a->episodes; ++e) {
      learn::fly_episode(note, parse_variant_option(a->variant), fw::derive_seed(a->seed, static_cast<std::uint64_t>(e)), e);
    }
    // Then inputs no flight produces: clipped, wrapped, mirrored at the boundary, non-finite.
    const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
    const sim::Observation extra[] = {
        {45, 25, 12, -12, 0.1, 3},   {-45, -3, -12, 12, -0.1, -3}, {-0.0, 5, 0.5, -1, -0.0, 0.0},
        {3, 5, 0.5, -1, 7.5, 0.2},   {3, 5, 0.5, -1, -1e6, 0.2},   {3, 5, 0.5, -1, 0x1.0p31 * 3.2, 0.2},
        {nan, 5, 0.5, -1, 0.1, 0.2}, {3, inf, 0.5, -1, 0.1, 0.2},  {3, 5, 0.5, -1, -inf, 0.2},
        {1e300, 1e300, -1e300, 1e300, 1e300, -1e300}, {5e-324, -5e-324, 0, -0.0, 5e-324, 0}};
    for (const sim::Observation& o : extra) note(o);
    std::string bytes(fw::record_stream::kMagic, sizeof fw::record_stream::kMagic);
    auto u32 = [&bytes](std::uint32_t v) { bytes.append(reinterpret_cast<const char*>(&v), 4); };
    u32(fw::record_stream::kVersion);
    u32(static_cast<std::uint32_t>(records.size()));
    u32(a->stochastic ? 1 : 0);
    bytes.append(reinterpret_cast<const char*>(records.data()), records.size() * sizeof(Record));
    learn::write_file_atomically(a->out, bytes);
    learn::JsonLine j;
    j.add("out", a->out).add("records", static_cast<std::uint64_t>(records.size())).add("episodes", a->episodes)
        .add("mode", a->stochastic ? "stochastic" : "greedy");
    std::printf("%s\n", j.str().c_str());
  });
}

void register_replay(CLI::App& app) {
  struct Args {
    std::string policy, out, variant = "original";
    std::uint64_t seed = 1;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("replay", "Draw one descent flown by a policy (trajectory, attitude, thrust) with gnuplot");
  cmd->add_option("policy", a->policy, "Blob file (.llpb)")->required()->check(given_value());
  add_integer_option(*cmd, "--seed", a->seed, "Seed of the episode's initial state")->capture_default_str();
  cmd->add_option("--out", a->out, "Picture to write: .png or .svg")->required()->check(given_value());
  add_variant_option(*cmd, a->variant);
  add_math_option(*cmd);
  cmd->callback([a] {
    const std::string ext = fs::path(a->out).extension().string();
    if (ext != ".png" && ext != ".svg") throw UsageError("--out: the picture must end in .png or .svg");
    refuse_output_over("--out", a->out, {a->policy});
    // The script names the picture (a temporary beside it) in a gnuplot string, which cannot hold a
    // control character: refused before the flight.
    try {
      learn::gnuplot_quote(a->out);
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("--out: ") + e.what());
    }
    LoadedPolicy policy(a->policy);
    // Absolute: the script names the trace, and a relative name starting with '<' is a command to gnuplot.
    // A fresh private directory (mkdtemp: mode 0700, a name no other process chose first). A Ctrl-C
    // ends the process without the destructor: the signal handler removes the trace and the
    // directory, registered before a signal can come.
    std::string dir_name = (fs::absolute(fs::temp_directory_path()) / "lander-replay-XXXXXX").string();
    learn::RemovedOnSignal data_on_signal, dir_on_signal;
    {
      const learn::SignalsHeld held;
      if (::mkdtemp(dir_name.data()) == nullptr) learn::throw_io_error("cannot create", dir_name);
      data_on_signal = learn::RemovedOnSignal(fs::path(dir_name) / "trace.csv");
      dir_on_signal = learn::RemovedOnSignal(dir_name, true);
    }
    const fs::path dir = dir_name;
    struct RemoveDir {
      fs::path p;
      ~RemoveDir() {
        std::error_code ignored;
        fs::remove_all(p, ignored);
      }
    } remove_dir{dir};
    const fs::path data = dir / "trace.csv";
    learn::FlightRecord rec;
    {
      CheckedFile trace("replay", data.string());
      learn::write_trace_header(trace.stream());
      // The first episode of `lander fly POLICY --seed S`.
      rec = learn::fly_episode(policy.as_flight_controller(), parse_variant_option(a->variant),
                               fw::derive_seed(a->seed, 0), 0, &trace.stream());
      trace.finish();
    }
    const std::string csv = learn::gnuplot_quote(data.string());
    const auto script = [&](const std::vector<std::string>& outputs) {
      std::ostringstream gp;
      gp << (ext == ".png" ? "set terminal pngcairo size 1200,900 font ',10'\n" : "set terminal svg size 1200,900 font ',10'\n");
      gp << "set output " << outputs[0] << "\nset datafile separator ','\nset key autotitle columnhead\n"
         << "set multiplot layout 2,2 title 'lander replay: seed " << a->seed << ", "
         << sim::to_string(rec.outcome) << ", return " << rec.ret << ", final |x| " << rec.abs_x << " m'\n"
         << "set grid\nset title 'trajectory'\nset xlabel 'x (m)'\nset ylabel 'y (m)'\n"
         << "plot " << csv << " using 4:5 with linespoints pt 7 ps 0.4 title 'centre of mass', "
         << "0 with lines lw 2 lc rgb 'gray40' title 'ground'\n"
         << "set title 'attitude'\nset xlabel 't (s)'\nset ylabel 'rad, rad/s'\n"
         << "plot " << csv << " using 3:8 with lines title 'theta', '' using 3:9 with lines title 'omega'\n"
         << "set title 'thrust'\nset ylabel 'm/s^2'\n"
         << "plot " << csv << " using 3:10 with steps title 'thrust', " << sim::constants::kGravity
         << " with lines dt 2 title 'lunar g'\n"
         << "set title 'RCS and velocity'\nset ylabel 'rad/s^2, m/s'\nset y2tics\n"
         << "plot " << csv << " using 3:11 with steps title 'rcs', '' using 3:6 with lines axes x1y2 title 'vx', "
         << "'' using 3:7 with lines axes x1y2 title 'vy'\n"
         << "unset multiplot\n";
      return gp.str();
    };
    learn::draw_pictures({"gnuplot", "is gnuplot-nox installed?", "'" + a->out + "'", "--out"}, {a->out}, script);
    learn::JsonLine j;
    j.add("out", a->out).add("seed", a->seed).add("outcome", sim::to_string(rec.outcome)).add("return", rec.ret)
        .add("decisions", rec.decisions).add("final_abs_x", rec.abs_x).add("peak_impact", rec.peak_impact);
    std::printf("%s\n", j.str().c_str());
  });
}

}  // namespace lander::cli
