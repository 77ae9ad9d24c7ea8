// `affordbench crosscheck`: the same grasps judged by our Bullet trial and by the MuJoCo
// referee (sim/src/crosscheck); prints and stores the outcome confusion matrix and the
// success/failure agreement.
#include <yaml-cpp/yaml.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "affordbench/core/error.h"
#include "affordbench/core/files.h"
#include "affordbench/core/parallel.h"
#include "affordbench/core/pose.h"
#include "affordbench/core/progress.h"
#include "affordbench/core/random.h"
#include "affordbench/metrics/crosscheck.h"
#include "affordbench/metrics/store.h"
#include "affordbench/runner/runner.h"
#include "affordbench/sim/grasp_sampler.h"
#include "affordbench/sim/gripper.h"
#include "affordbench/sim/mujoco_trial.h"
#include "affordbench/sim/object.h"
#include "affordbench/sim/trial.h"
#include "commands.h"

#ifndef AFFORDBENCH_VERSION
#define AFFORDBENCH_VERSION "dev"
#endif

namespace affordbench::cli {
namespace {

struct CrosscheckOptions {
  std::string store, run, scenario;
  bool rerun_bullet = false;
  std::vector<std::string> objects, boxes, generated;
  double scale = 1.0, density = 150.0, mass = -1.0;
  uint64_t seed = 1;
  std::string poses;
  int candidates = 0;
  int limit = 0;
  std::string protocol;
  double friction = -1.0;
  std::vector<std::string> mujoco;
  int threads = 0;
  std::string out;
  bool quiet = false;
};

// One grasp to judge.
struct Job {
  int object = 0;                         // index into the object list
  metrics::CrosscheckTrialRecord record;  // key fields and, for a store, Bullet's outcome
  bool bullet_known = false;              // the store's outcome is used (not re-run)
};

struct NamedObject {
  std::string id, category;
  ObjectAsset asset;
};

// --mass: same shape and density distribution, another total mass.
void SetMass(ObjectAsset& asset, double mass_kg) {
  asset.I_Cm_O *= mass_kg / asset.mass_kg;
  asset.mass_kg = mass_kg;
  asset.density_kg_m3 = mass_kg / std::max(asset.volume_m3, 1e-12);
}

Eigen::Vector3d ParseBoxSize(const std::string& text, double* mass_kg) {
  std::istringstream in(text);
  std::vector<double> v;
  std::string token;
  while (in >> token) {
    char* end = nullptr;
    const double x = std::strtod(token.c_str(), &end);
    if (*end != '\0' || !std::isfinite(x) || !(x > 0.0)) {
      throw InputError("--box", text, "expected \"sx sy sz [mass_kg]\" with numbers > 0 (m, kg)");
    }
    v.push_back(x);
  }
  if (v.size() != 3 && v.size() != 4) {
    throw InputError("--box", text, "expected \"sx sy sz [mass_kg]\": 3 sizes in m, optional mass");
  }
  *mass_kg = v.size() == 4 ? v[3] : -1.0;
  return Eigen::Vector3d(v[0], v[1], v[2]);
}

// One pose per line "qx qy qz qw tx ty tz" (X_OG, scalar-last quaternion, metres); blank lines
// and lines starting with # are skipped.
std::vector<Pose7> ReadPoseFile(const std::string& path) {
  std::istringstream in(ReadFileOrThrow(path));
  std::vector<Pose7> poses;
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    const size_t first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    const std::string where = path + ":" + std::to_string(number);
    const Pose7 pose = ParsePose7(line, where);
    PoseFromXyzwXyz(pose, where);  // rejects a zero or non-finite quaternion, NaN translation
    poses.push_back(CanonicalizePose7(pose));
  }
  if (poses.empty()) throw InputError(path, "", "no poses (one \"qx qy qz qw tx ty tz\" per line)");
  return poses;
}

// Antipodal candidates of the dataset sampler on the object's collision hulls (what both
// engines collide with), those the sampler's geometric pre-check flags dropped.
std::vector<Pose7> SampleCandidates(const ObjectAsset& asset, const GripperModel& gripper,
                                    int count, uint64_t seed) {
  ProceduralObject hulls;
  hulls.id = asset.name;
  ProceduralPart part;
  part.name = "collision";
  for (const ConvexPart& p : asset.parts) part.pieces.push_back(ConvexPartMesh(p));
  hulls.parts.push_back(part);
  const ObjectSolid solid(hulls);
  const SurfaceSamples surface = SampleSurface(solid, 4096, DeriveSeed(seed, {1}));
  std::vector<Pose7> poses;
  for (const GraspCandidate& c :
       SampleAntipodalCandidates(solid, surface, gripper, count, DeriveSeed(seed, {2}))) {
    if (!c.precheck_collision) poses.push_back(XyzwXyzFromPose(c.X_OG));
  }
  return poses;
}

// Mode (a): the run's objects, re-materialised from its scenario file (the store holds no
// geometry), which must still hash to what the run recorded.
std::vector<NamedObject> StoreObjects(const metrics::StoredRun& run, const std::string& store,
                                      const std::string& scenario_override) {
  const std::string path = scenario_override.empty() ? run.info.scenario : scenario_override;
  if (!std::filesystem::exists(path)) {
    throw InputError(store, "runs.scenario",
                     "run '" + run.info.name + "' was made from " + path +
                         ", which is not readable here; crosscheck rebuilds the run's objects "
                         "from it (pass --scenario FILE if it moved)");
  }
  if (runner::ScenarioHash(ReadFileOrThrow(path)) != run.info.scenario_hash) {
    throw InputError(path, "",
                     "changed since run '" + run.info.name +
                         "' was made from it (hash differs from runs.scenario_hash): its objects "
                         "may no longer be the ones the stored trials used");
  }
  std::vector<NamedObject> objects;
  for (runner::RunObject& o : runner::MaterializeObjects(LoadScenario(path))) {
    // A partial view's trials (object "<id>@<view>") ran on the object's own physics body.
    for (const ViewSpec& v : o.views) {
      if (!v.full) objects.push_back({o.id + "@" + v.name, o.category, o.asset});
    }
    objects.push_back({o.id, o.category, std::move(o.asset)});
  }
  return objects;
}

nlohmann::json ProportionJson(const metrics::Proportion& p) {
  return {{"k", p.k},
          {"n", p.n},
          {"rate", p.rate ? nlohmann::json(*p.rate) : nlohmann::json()},
          {"wilson95", {p.lo, p.hi}}};
}

nlohmann::json SummaryJson(const metrics::CrosscheckSummary& s) {
  const auto& outcomes = metrics::KnownOutcomes();
  nlohmann::json confusion = nlohmann::json::object();
  for (size_t b = 0; b < outcomes.size(); ++b) {
    for (size_t m = 0; m < outcomes.size(); ++m)
      confusion[outcomes[b]][outcomes[m]] = s.confusion[b][m];
  }
  auto groups = [](const std::vector<metrics::CrosscheckGroup>& in) {
    nlohmann::json out = nlohmann::json::array();
    for (const auto& g : in) {
      out.push_back({{"name", g.name},
                     {"trials", g.trials},
                     {"bullet_success", g.bullet_success},
                     {"mujoco_success", g.mujoco_success},
                     {"agreement", ProportionJson(g.agreement)}});
    }
    return out;
  };
  return {{"trials", s.trials},
          {"confusion_bullet_by_mujoco", confusion},
          {"agreement", ProportionJson(s.agreement)},
          {"agreement_without_shared_spawn_collisions", ProportionJson(s.agreement_stepped)},
          {"bullet_success", s.bullet_success},
          {"mujoco_success", s.mujoco_success},
          {"bullet_unstable", s.bullet_unstable},
          {"mujoco_unstable", s.mujoco_unstable},
          {"mujoco_cpu_ms_median", s.mujoco_cpu_ms_median},
          {"mujoco_wall_ms_median", s.mujoco_wall_ms_median},
          {"per_object", groups(s.per_object)},
          {"per_category", groups(s.per_category)}};
}

nlohmann::json TrialJson(const metrics::CrosscheckTrialRecord& t) {
  return {{"object", t.object_id},
          {"category", t.category},
          {"affordance", t.affordance},
          {"pose_index", t.pose_index},
          {"pose_X_OG_xyzw_xyz", t.X_OG},
          {"bullet",
           {{"outcome", t.bullet_outcome},
            {"object_translation_m", t.bullet_object_translation_m},
            {"object_rotation_rad", t.bullet_object_rotation_rad},
            {"opening_after_close_m", t.bullet_opening_after_close_m}}},
          {"mujoco",
           {{"outcome", t.mujoco_outcome},
            {"spawn_penetration_m", t.mujoco_spawn_penetration_m},
            {"opening_after_close_m", t.mujoco_opening_after_close_m},
            {"object_translation_m", t.mujoco_object_translation_m},
            {"object_rotation_rad", t.mujoco_object_rotation_rad},
            {"steps", t.mujoco_steps},
            {"wall_time_s", t.mujoco_wall_time_s},
            {"cpu_time_s", t.mujoco_cpu_time_s}}}};
}

void RunCrosscheck(const CrosscheckOptions& opt) {
  // --- every input check before any work ---
  const bool from_store = !opt.store.empty();
  const int sources =
      static_cast<int>(from_store) +
      static_cast<int>(!opt.objects.empty() || !opt.boxes.empty() || !opt.generated.empty());
  if (sources != 1) {
    throw InputError("crosscheck", "",
                     "give either --store RESULTS.sqlite, or objects (--object, --box, "
                     "--generated) with --poses or --candidates");
  }
  if (from_store && (!opt.poses.empty() || opt.candidates > 0)) {
    throw InputError("--store", opt.store,
                     "replays the stored poses; --poses/--candidates apply "
                     "to --object/--box/--generated");
  }
  if (!from_store && (opt.rerun_bullet || !opt.run.empty() || !opt.scenario.empty())) {
    throw InputError("crosscheck", "", "--run, --scenario and --rerun-bullet need --store");
  }
  if (!from_store && (opt.poses.empty() == (opt.candidates <= 0))) {
    throw InputError("crosscheck", "", "give exactly one of --poses FILE or --candidates N");
  }
  if (!(opt.scale > 0.0) || !std::isfinite(opt.scale)) {
    throw InputError("--scale", "", "expected a number > 0");
  }
  if (!(opt.density > 0.0) || !std::isfinite(opt.density)) {
    throw InputError("--density", "", "expected a number > 0");
  }
  if (opt.mass != -1.0 && !(opt.mass > 0.0 && std::isfinite(opt.mass))) {
    throw InputError("--mass", "", "expected a mass in kg > 0");
  }
  if (opt.threads < 0) throw InputError("--threads", "", "expected an integer >= 0");
  MujocoSettings settings;
  for (const std::string& kv : opt.mujoco) SetMujocoSetting(settings, kv, "--mujoco");
  if (!MujocoAvailable()) {
    throw InputError("crosscheck", "MuJoCo",
                     "this affordbench was built without MuJoCo (libmujoco-dev); install it "
                     "with scripts/setup.sh and rebuild");
  }
  const auto gripper = GripperModel::Load(GripperModel::DefaultUrdfPath());

  // --- objects, protocol and the grasps to judge ---
  std::vector<NamedObject> objects;
  std::vector<Job> jobs;
  ProtocolParams protocol;
  metrics::StoredRun run;
  if (from_store) {
    const metrics::ResultsStore store(opt.store, metrics::ResultsStore::Mode::kReadOnly);
    run = store.FindRun(opt.run);
    try {
      protocol = ParseProtocol(YAML::Load(run.info.protocol), opt.store, "runs.protocol");
    } catch (const YAML::Exception& e) {
      throw InputError(opt.store, "runs.protocol", std::string("malformed YAML: ") + e.what());
    }
    objects = StoreObjects(run, opt.store, opt.scenario);
    std::map<std::string, int> index;
    for (size_t i = 0; i < objects.size(); ++i) index[objects[i].id] = static_cast<int>(i);
    std::vector<metrics::TrialRecord> trials = store.LoadTrials(run.id);
    if (trials.empty())
      throw InputError(opt.store, "trials", "run '" + run.info.name + "' has no trials");
    // --limit N: every k-th stored trial, so the sample spans the whole run.
    const size_t stride =
        opt.limit > 0 ? std::max<size_t>(1, trials.size() / static_cast<size_t>(opt.limit)) : 1;
    for (size_t i = 0; i < trials.size() && (opt.limit <= 0 || jobs.size() < size_t(opt.limit));
         i += stride) {
      const metrics::TrialRecord& t = trials[i];
      const auto it = index.find(t.key.object_id);
      if (it == index.end()) {
        throw InputError(opt.store, "trials.object_id",
                         "object '" + t.key.object_id + "' is not in the run's scenario");
      }
      Job job;
      job.object = it->second;
      job.record.object_id = t.key.object_id;
      job.record.category = t.category;
      job.record.affordance = t.key.affordance;
      job.record.pose_index = t.key.pose_index;
      job.record.X_OG = t.X_OG;
      job.bullet_known = !opt.rerun_bullet;
      job.record.bullet_outcome = t.outcome;
      job.record.bullet_object_translation_m = t.object_translation_m;
      job.record.bullet_object_rotation_rad = t.object_rotation_rad;
      job.record.bullet_opening_after_close_m = t.opening_after_close_m;
      jobs.push_back(job);
    }
  } else {
    protocol = opt.protocol.empty() ? ProtocolParams() : LoadProtocolFile(opt.protocol);
    if (opt.friction >= 0.0) protocol.friction = opt.friction;
    // Meshes and procedural objects exactly as `run` materialises them.
    Scenario scenario;
    scenario.source = "crosscheck";
    for (const std::string& file : opt.objects) {
      ObjectSpec spec;
      spec.kind = ObjectSpec::Kind::kMesh;
      spec.mesh.file = file;
      spec.mesh.id = std::filesystem::path(file).stem().string();
      spec.mesh.category = spec.mesh.id;
      spec.mesh.scale = opt.scale;
      spec.mesh.density_kg_m3 = opt.density;
      spec.where = "--object " + file;
      scenario.objects.push_back(spec);
    }
    for (const std::string& generated : opt.generated) {
      ObjectSpec spec;
      spec.kind = ObjectSpec::Kind::kGenerated;
      const size_t colon = generated.find(':');
      spec.generated.category = generated.substr(0, colon);
      spec.generated.count = 1;
      if (colon != std::string::npos) {
        char* end = nullptr;
        const long count = std::strtol(generated.c_str() + colon + 1, &end, 10);
        if (*end != '\0' || count < 1 || count > 1000) {
          throw InputError("--generated", generated,
                           "expected CATEGORY or CATEGORY:COUNT (1-1000)");
        }
        spec.generated.count = static_cast<int>(count);
      }
      spec.generated.seed = opt.seed;
      spec.where = "--generated " + generated;
      scenario.objects.push_back(spec);
    }
    for (runner::RunObject& o : runner::MaterializeObjects(scenario)) {
      objects.push_back({o.id, o.category, std::move(o.asset)});
    }
    for (const std::string& box : opt.boxes) {
      double mass = -1.0;
      const Eigen::Vector3d size = ParseBoxSize(box, &mass);
      NamedObject o;
      char id[96];
      std::snprintf(id, sizeof(id), "box_%gx%gx%gmm", size.x() * 1e3, size.y() * 1e3,
                    size.z() * 1e3);
      o.id = id;
      o.category = "box";
      o.asset = BoxObject(size, opt.density);
      o.asset.name = o.id;
      if (mass > 0.0) {
        SetMass(o.asset, mass);
        char suffix[32];
        std::snprintf(suffix, sizeof(suffix), "_%gg", mass * 1e3);
        o.id += suffix;
      }
      objects.push_back(std::move(o));
    }
    if (opt.mass > 0.0) {
      for (NamedObject& o : objects) SetMass(o.asset, opt.mass);
    }
    std::vector<Pose7> file_poses;
    if (!opt.poses.empty()) {
      if (objects.size() != 1) {
        throw InputError("--poses", opt.poses, "a pose file is for one object; give one object");
      }
      file_poses = ReadPoseFile(opt.poses);
    }
    for (size_t o = 0; o < objects.size(); ++o) {
      const std::vector<Pose7> poses =
          opt.poses.empty() ? SampleCandidates(objects[o].asset, *gripper, opt.candidates,
                                               DeriveSeed(opt.seed, {HashString(objects[o].id)}))
                            : file_poses;
      for (size_t i = 0; i < poses.size(); ++i) {
        Job job;
        job.object = static_cast<int>(o);
        job.record.object_id = objects[o].id;
        job.record.category = objects[o].category;
        job.record.pose_index = static_cast<int>(i);
        job.record.X_OG = poses[i];
        jobs.push_back(job);
      }
    }
  }
  if (jobs.empty()) throw InputError("crosscheck", "", "no grasps to judge");

  // --- the referee models, one per object used (compiled once, shared by the threads) ---
  std::vector<std::unique_ptr<MujocoTrialModel>> models(objects.size());
  for (const Job& job : jobs) {
    if (!models[job.object]) {
      models[job.object] = std::make_unique<MujocoTrialModel>(*gripper, objects[job.object].asset,
                                                              protocol, settings);
    }
  }

  // --- judge ---
  const int threads = opt.threads > 0
                          ? opt.threads
                          : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  {
    ProgressBar bar("crosscheck", jobs.size(), "trials", !opt.quiet);
    ParallelFor(
        jobs.size(), threads,
        [&](size_t j) {
          Job& job = jobs[j];
          metrics::CrosscheckTrialRecord& r = job.record;
          const Eigen::Isometry3d X_OG = PoseFromXyzwXyz(r.X_OG, "pose");
          if (!job.bullet_known) {
            const TrialResult b = RunTrial(*gripper, objects[job.object].asset, X_OG, protocol);
            r.bullet_outcome = OutcomeName(b.outcome);
            r.bullet_object_translation_m = b.object_translation_m;
            r.bullet_object_rotation_rad = b.object_rotation_rad;
            r.bullet_opening_after_close_m = b.opening_after_close_m;
          }
          const double cpu_start = ThreadCpuSeconds();
          const TrialResult m = models[job.object]->Run(X_OG);
          r.mujoco_cpu_time_s = ThreadCpuSeconds() - cpu_start;
          r.mujoco_outcome = OutcomeName(m.outcome);
          r.mujoco_spawn_penetration_m = m.spawn_penetration_m;
          r.mujoco_opening_after_close_m = m.opening_after_close_m;
          r.mujoco_object_translation_m = m.object_translation_m;
          r.mujoco_object_rotation_rad = m.object_rotation_rad;
          r.mujoco_steps = m.steps;
          r.mujoco_wall_time_s = m.wall_time_s;
        },
        [&] { bar.Advance(); });
  }

  // --- report and record ---
  std::vector<metrics::CrosscheckTrialRecord> records;
  for (const Job& job : jobs) records.push_back(job.record);
  const metrics::CrosscheckSummary summary = metrics::SummarizeCrosscheck(records);
  metrics::CrosscheckInfo info;
  info.engine = "MuJoCo " + MujocoVersion();
  info.settings_json = MujocoSettingsJson(settings);
  info.protocol = ProtocolToYaml(protocol);
  info.bullet_source = from_store && !opt.rerun_bullet ? "stored" : "rerun";
  info.binary_version = AFFORDBENCH_VERSION;
  if (!opt.out.empty()) {
    nlohmann::json out = {{"format", "affordbench-crosscheck"},
                          {"version", 1},
                          {"engine", info.engine},
                          {"settings", nlohmann::json::parse(info.settings_json)},
                          {"protocol", info.protocol},
                          {"bullet_source", info.bullet_source},
                          {"binary_version", info.binary_version},
                          {"summary", SummaryJson(summary)},
                          {"trials", nlohmann::json::array()}};
    if (from_store) out["store"] = {{"path", opt.store}, {"run", run.info.name}};
    for (const auto& r : records) out["trials"].push_back(TrialJson(r));
    WriteFileAtomic(opt.out, out.dump(2) + "\n");
  }
  if (from_store) {
    metrics::ResultsStore store(opt.store);
    store.InsertCrosscheck(run.id, info, records);
  }
  std::printf("%s", metrics::FormatCrosscheck(summary, records).c_str());
  if (!opt.out.empty()) std::printf("\nwritten: %s\n", opt.out.c_str());
  if (from_store) {
    std::printf("stored in %s (tables crosschecks, crosscheck_trials)\n", opt.store.c_str());
  }
}

}  // namespace

void AddCrosscheckCommand(CLI::App& app, int& exit_code) {
  auto opt = std::make_shared<CrosscheckOptions>();
  CLI::App* cmd = app.add_subcommand(
      "crosscheck",
      "Judge the same grasps with a second physics engine: our Bullet trial and a MuJoCo "
      "referee (a 2F-85 generated from the same URDF, the same collision hulls and masses, the "
      "same protocol timeline). Prints the outcome confusion matrix (rows Bullet, columns "
      "MuJoCo), the success/failure agreement with its Wilson 95 % interval, per-object "
      "figures and the disagreeing trials.\n"
      "Either replay a run (--store: Bullet's stored outcomes, or --rerun-bullet; the result "
      "is also stored in the store), or give objects (--object MESH, --box, --generated; "
      "repeatable) with --poses FILE (one object) or --candidates N (the dataset sampler's "
      "antipodal grasps on each object's collision hulls); both engines then run. Exit 0 "
      "whatever the agreement, 2 on bad input or a build without MuJoCo.");
  cmd->add_option("--store", opt->store, "results store of a run (RUN/results.sqlite)");
  cmd->add_option("--run", opt->run, "run name in the store (default: the latest)");
  cmd->add_option("--scenario", opt->scenario,
                  "the run's scenario file if it moved (must be unchanged: hash-checked)");
  cmd->add_flag("--rerun-bullet", opt->rerun_bullet,
                "run this binary's Bullet trial again instead of using the stored outcomes");
  cmd->add_option("--limit", opt->limit, "with --store: judge N trials spread over the run");
  cmd->add_option("--object", opt->objects, "object mesh (OBJ, STL, PLY, GLB, ...); repeatable");
  cmd->add_option("--box", opt->boxes,
                  "a box centred on O: \"sx sy sz [mass_kg]\" (m; default mass from --density); "
                  "repeatable");
  cmd->add_option("--generated", opt->generated,
                  "procedural objects as `run` makes them: CATEGORY[:COUNT] (seed --seed); "
                  "repeatable");
  cmd->add_option("--scale", opt->scale, "uniform scale applied to every --object (default 1)");
  cmd->add_option("--density", opt->density, "object density, kg/m^3 (default 150)");
  cmd->add_option("--mass", opt->mass, "every object's mass in kg (overrides --density)");
  cmd->add_option("--seed", opt->seed, "seed of --generated and --candidates (default 1)");
  cmd->add_option("--poses", opt->poses,
                  "file of X_OG poses, one \"qx qy qz qw tx ty tz\" per line (quaternion "
                  "scalar-last, metres; # comments)");
  cmd->add_option("--candidates", opt->candidates,
                  "N antipodal candidates per object from the dataset sampler (pre-check "
                  "collisions dropped)");
  cmd->add_option("--protocol", opt->protocol,
                  "protocol YAML file (default: the shake-v2 defaults)");
  cmd->add_option("--friction", opt->friction, "pad-object friction (default: the protocol's)");
  cmd->add_option("--mujoco", opt->mujoco,
                  "a MuJoCo setting KEY=VALUE (repeatable; keys in sim/src/crosscheck/README.md)");
  cmd->add_option("--threads", opt->threads, "worker threads (default: all cores)");
  cmd->add_option("--out", opt->out, "write the result as JSON (format affordbench-crosscheck)");
  cmd->add_flag("--quiet", opt->quiet, "no progress bar");
  cmd->callback([opt, &exit_code]() {
    RunCrosscheck(*opt);
    exit_code = kExitOk;
  });
}

}  // namespace affordbench::cli
