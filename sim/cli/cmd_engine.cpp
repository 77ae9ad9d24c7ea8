// `affordbench train | detect | evaluate`: the 3DAPNet engine on the command line.
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "affordbench/core/cloud.h"
#include "affordbench/core/dataset.h"
#include "affordbench/core/error.h"
#include "affordbench/core/files.h"
#include "affordbench/engine/engine.h"
#include "affordbench/sim/gripper.h"
#include "commands.h"

namespace affordbench::cli {
namespace {

std::string Fixed(double v, int digits) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", digits, v);
  return buffer;
}

// The paper's tables give percentages; undefined metrics are null / "n/a", never 0.
nlohmann::json PercentJson(const std::optional<double>& v) {
  return v ? nlohmann::json(100.0 * *v) : nlohmann::json(nullptr);
}
std::string PercentText(const std::optional<double>& v) {
  return v ? Fixed(100.0 * *v, 2) + " %" : "n/a";
}

std::string ModelPathOrDefault(const std::string& path) {
  return path.empty() ? DataPath(engine::kDefaultModelPath) : path;
}

// --steps: unset = the sampler's default (DDIM 50, fast 10); else 1..T (the model's T).
int StepsOption(const std::optional<int>& steps, const engine::Model& model) {
  if (!steps) return 0;
  const int T = model.config().diffusion_steps;
  if (*steps < 1 || *steps > T) {
    throw InputError("", "--steps",
                     "expected 1.." + std::to_string(T) + " sampling steps (the model's T), got " +
                         std::to_string(*steps));
  }
  return *steps;
}

engine::ModelConfig ConfigByName(const std::string& name) {
  if (name == "light") return engine::LightConfig();
  if (name == "paper") return engine::PaperConfig();
  if (name == "tiny") return engine::TinyConfig();
  throw InputError("", "--config", "expected light, paper or tiny; got '" + name + "'");
}

// Keeps only the labels whose text has held-out phrasings and renames each to its first
// phrasing (same region and poses), so that evaluation asks in words the model never saw.
std::vector<DatasetSample> WithHeldoutPhrasings(std::vector<DatasetSample> samples,
                                                const DatasetManifest& manifest) {
  if (manifest.heldout_phrasings.empty()) {
    throw InputError(manifest.dir + "/manifest.json", "heldout_phrasings",
                     "the dataset declares no held-out phrasings");
  }
  for (DatasetSample& s : samples) {
    std::map<std::string, std::vector<Pose7>> poses;
    std::vector<AffordanceLabels> labels;
    for (AffordanceLabels& label : s.cloud.affordances) {
      auto it = manifest.heldout_phrasings.find(label.text);
      if (it == manifest.heldout_phrasings.end() || it->second.empty()) continue;
      auto p = s.poses.find(label.text);
      if (p != s.poses.end()) poses[it->second[0]] = p->second;
      label.text = it->second[0];
      labels.push_back(std::move(label));
    }
    s.cloud.affordances = std::move(labels);
    s.poses = std::move(poses);
  }
  return samples;
}

void AddTrain(CLI::App& app, int& exit_code) {
  struct Options {
    std::string data, out, config = "light", export_path, init_from;
    int epochs = 60, batch = 16, poses_per_pair = 16, threads = 2, val_every = 5;
    int pose_steps = 0, pose_batch = 1024, pose_rotations = 24, pose_val_every = 2000;
    double pose_lr = 1e-3;
    int evaluator_steps = 0, evaluator_objects = 16, evaluator_rows = 64, evaluator_rotations = 4;
    int evaluator_val_every = 1000;
    double evaluator_lr = 1e-3;
    std::vector<int> denoiser_widths;
    bool resume = false, no_rotate = false, init_denoiser = false;
    uint64_t seed = 1;
    double lr = 1e-3, time_limit_min = 0;
  };
  auto o = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand(
      "train",
      "Train 3DAPNet (affordance head + pose diffusion) on a dataset's train split, validating "
      "on its val split; the checkpoint (with optimizer state) is written after every epoch.");
  cmd->add_option("--data", o->data, "dataset folder (manifest.json)")->required();
  cmd->add_option("--out", o->out, "checkpoint to write (.abck)")->required();
  cmd->add_option("--epochs", o->epochs, "total epochs (passes over all object-affordance pairs)")
      ->capture_default_str();
  cmd->add_option("--batch", o->batch, "object-affordance pairs per step")->capture_default_str();
  cmd->add_option("--poses-per-pair", o->poses_per_pair,
                  "GT poses drawn per pair per step for the diffusion loss")
      ->capture_default_str();
  cmd->add_option("--config", o->config, "network size: light | paper | tiny")
      ->capture_default_str();
  cmd->add_option("--lr", o->lr, "Adam learning rate")->capture_default_str();
  cmd->add_option("--denoiser-widths", o->denoiser_widths,
                  "override the config's denoiser U-Net widths, e.g. 6,4,2 (the paper's)")
      ->delimiter(',')
      ->expected(3);
  cmd->add_option("--export", o->export_path,
                  "also write a weights-only checkpoint (no optimizer state; for shipping)");
  cmd->add_option("--pose-steps", o->pose_steps,
                  "after the epochs, train the denoiser alone for this many steps on cached "
                  "features of the frozen backbone (0 = no pose stage)")
      ->capture_default_str();
  cmd->add_option("--pose-batch", o->pose_batch, "(pair, azimuth, GT pose) rows per pose step")
      ->capture_default_str();
  cmd->add_option("--pose-rotations", o->pose_rotations,
                  "azimuths per training cloud whose features the pose stage caches")
      ->capture_default_str();
  cmd->add_option("--pose-lr", o->pose_lr, "pose-stage Adam rate (cosine-decayed to 1 %)")
      ->capture_default_str();
  cmd->add_option("--pose-val-every", o->pose_val_every,
                  "pose steps between validation passes and checkpoint saves")
      ->capture_default_str();
  cmd->add_option("--evaluator-steps", o->evaluator_steps,
                  "after the pose stage, train the grasp evaluator for this many steps on the "
                  "dataset's candidates, failures included (0 = the model has no evaluator)")
      ->capture_default_str();
  cmd->add_option("--evaluator-objects", o->evaluator_objects,
                  "(cloud, azimuth) pairs per evaluator step")
      ->capture_default_str();
  cmd->add_option("--evaluator-rows", o->evaluator_rows,
                  "(text, candidate) rows per cloud per evaluator step")
      ->capture_default_str();
  cmd->add_option("--evaluator-rotations", o->evaluator_rotations,
                  "azimuths per training cloud whose point features the evaluator stage caches")
      ->capture_default_str();
  cmd->add_option("--evaluator-lr", o->evaluator_lr,
                  "evaluator-stage Adam rate (cosine-decayed to 1 %)")
      ->capture_default_str();
  cmd->add_option("--evaluator-val-every", o->evaluator_val_every,
                  "evaluator steps between validation passes (AP on val) and checkpoint saves")
      ->capture_default_str();
  cmd->add_option("--init-from", o->init_from,
                  "start the backbone and affordance head from this checkpoint (its network "
                  "configuration and text encoder; --config then only sets the evaluator)");
  cmd->add_flag("--init-denoiser", o->init_denoiser,
                "with --init-from: the denoiser too (fine-tune a trained model on new data)");
  cmd->add_flag("--resume", o->resume, "continue from --out if it exists (same config)");
  cmd->add_flag("--no-rotate", o->no_rotate, "disable rotation augmentation about z");
  cmd->add_option("--seed", o->seed, "training seed")->capture_default_str();
  cmd->add_option("--threads", o->threads, "LibTorch intra-op threads")->capture_default_str();
  cmd->add_option("--val-every", o->val_every, "epochs between validation passes (0 = never)")
      ->capture_default_str();
  cmd->add_option("--time-limit-min", o->time_limit_min,
                  "stop after the epoch that crosses this wall time (0 = none)")
      ->capture_default_str();
  cmd->callback([o, &exit_code] {
    engine::SetNumThreads(o->threads);
    const DatasetManifest manifest = LoadDatasetManifest(o->data);
    RequireRobotiq2f85Poses(manifest);
    const auto train = LoadDatasetSplit(manifest, "train");
    const auto val = LoadDatasetSplit(manifest, "val");
    engine::TrainOptions t;
    t.config = ConfigByName(o->config);
    if (!o->denoiser_widths.empty()) t.config.denoiser_widths = o->denoiser_widths;
    t.out_path = o->out;
    t.resume = o->resume;
    t.epochs = o->epochs;
    t.batch = o->batch;
    t.poses_per_pair = o->poses_per_pair;
    t.lr = o->lr;
    t.rotate_z = !o->no_rotate;
    t.seed = o->seed;
    t.val_every = o->val_every;
    t.time_limit_s = o->time_limit_min * 60.0;
    t.pose_steps = o->pose_steps;
    t.pose_batch = o->pose_batch;
    t.pose_rotations = o->pose_rotations;
    t.pose_lr = o->pose_lr;
    t.pose_val_every = o->pose_val_every;
    t.init_from = o->init_from;
    t.init_denoiser = o->init_denoiser;
    if (t.init_denoiser && t.init_from.empty()) {
      throw InputError("", "--init-denoiser", "needs --init-from CKPT");
    }
    t.evaluator_steps = o->evaluator_steps;
    t.evaluator_objects = o->evaluator_objects;
    t.evaluator_rows = o->evaluator_rows;
    t.evaluator_rotations = o->evaluator_rotations;
    t.evaluator_lr = o->evaluator_lr;
    t.evaluator_val_every = o->evaluator_val_every;
    if (t.evaluator_steps < 0 || t.evaluator_objects < 1 || t.evaluator_rows < 1 ||
        t.evaluator_rotations < 1 || t.evaluator_val_every < 1) {
      throw InputError(
          "", "--evaluator-*",
          "expected evaluator steps >= 0 and objects, rows, rotations, val-every >= 1");
    }
    if (t.pose_batch < 1 || t.pose_rotations < 1 || t.pose_val_every < 1 || t.pose_steps < 0) {
      throw InputError("", "--pose-*",
                       "expected pose steps >= 0 and batch, rotations, "
                       "val-every >= 1");
    }
    std::fprintf(stderr, "train: %zu train objects, %zu val objects, config %s\n", train.size(),
                 val.size(), o->config.c_str());
    const engine::TrainResult r = engine::Train(train, val, t);
    if (!o->export_path.empty()) r.model->Save(o->export_path);
    double seconds = 0, pairs_per_s = 0;
    for (const auto& e : r.epochs) {
      seconds += e.seconds;
      pairs_per_s += e.samples_per_s / r.epochs.size();
    }
    std::printf("trained %zu epochs (%d in total) in %.1f s (%.2f pairs/s)", r.epochs.size(),
                r.epochs_done, seconds, pairs_per_s);
    if (o->pose_steps > 0) {
      std::printf("; pose stage %d steps in total (%.1f s here, last loss %.4f)", r.pose_steps_done,
                  r.pose_stage_seconds, r.pose_stage_loss);
    }
    if (o->evaluator_steps > 0) {
      std::printf("; evaluator stage %d steps in total", r.evaluator_steps_done);
    }
    std::printf("; wrote %s\n", o->out.c_str());
    exit_code = kExitOk;
  });
}

void AddDetect(CLI::App& app, int& exit_code) {
  struct Options {
    std::string model, cloud, out, sampler = "fast", select = "raw";
    std::vector<std::string> texts;
    int poses = 2000, threads = 2, oversample = 4, refine_steps = 0, pool_steps = 0;
    std::optional<int> steps;
    double guidance = -1, pool_guidance = 0;
    uint64_t seed = 0;
  };
  auto o = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand(
      "detect",
      "Predict affordance maps and sample 6-DoF grasp poses X_OG for one point cloud and one or "
      "more affordance texts; writes one JSON object (poses as [qx,qy,qz,qw,tx,ty,tz] in O).");
  cmd->add_option("--model", o->model, "checkpoint (default: assets/models/3dapnet-default.abck)");
  cmd->add_option("--cloud", o->cloud, "point cloud (.ply, O frame, metres)")->required();
  cmd->add_option("--text", o->texts, "affordance text (repeatable)")->required();
  cmd->add_option("--poses", o->poses, "poses per text")->capture_default_str();
  cmd->add_option(
         "--sampler", o->sampler,
         "fast (DPM-Solver++ 2M on the fused denoiser) | ddim | ddpm (1000 steps, the paper's)")
      ->capture_default_str();
  cmd->add_option("--steps", o->steps, "DDIM / fast steps, 1..T (default: ddim 50, fast 10)");
  cmd->add_option("--guidance", o->guidance, "classifier-free guidance w (default: model's, 0.2)");
  cmd->add_option("--seed", o->seed, "sampling seed")->capture_default_str();
  cmd->add_option("--select", o->select,
                  "raw (the sampler's first draws, the paper's method) | evaluator (oversample, "
                  "drop poses whose open 2F-85 contains a cloud point, keep the best-scored by "
                  "the checkpoint's grasp evaluator; the JSON then has per-pose scores and "
                  "collision flags)")
      ->capture_default_str();
  cmd->add_option("--oversample", o->oversample,
                  "evaluator: candidates drawn per returned pose (>= 1)")
      ->capture_default_str();
  cmd->add_option("--refine-steps", o->refine_steps,
                  "evaluator: gradient-ascent steps on the evaluator's score (>= 0)")
      ->capture_default_str();
  cmd->add_option("--pool-steps", o->pool_steps,
                  "evaluator: steps of the oversampled draws (0: 60 % of --steps, rounded up)")
      ->capture_default_str();
  cmd->add_option("--pool-guidance", o->pool_guidance,
                  "evaluator: guidance w of the oversampled draws (< 0: --guidance)")
      ->capture_default_str();
  cmd->add_option("--threads", o->threads, "LibTorch intra-op threads")->capture_default_str();
  cmd->add_option("--out", o->out, "output JSON")->required();
  cmd->callback([o, &exit_code] {
    for (const std::string& t : o->texts) {  // an empty query would get an arbitrary embedding
      if (t.find_first_not_of(" \t\r\n") == std::string::npos)
        throw InputError("", "--text",
                         "empty affordance text; expected a phrase such as \"grasp\"");
    }
    const engine::Selection selection = engine::ParseSelection(o->select);
    if (o->oversample < 1) {
      throw InputError(
          "", "--oversample",
          "expected >= 1 candidates per returned pose, got " + std::to_string(o->oversample));
    }
    if (o->refine_steps < 0) {
      throw InputError("", "--refine-steps",
                       "expected >= 0 steps, got " + std::to_string(o->refine_steps));
    }
    if (o->pool_steps < 0) {
      throw InputError(
          "", "--pool-steps",
          "expected >= 0 steps (0: 60 % of --steps), got " + std::to_string(o->pool_steps));
    }
    if (!std::isfinite(o->pool_guidance)) {
      throw InputError("", "--pool-guidance", "expected a finite number (< 0: --guidance)");
    }
    engine::SetNumThreads(o->threads);
    const std::string model_path = ModelPathOrDefault(o->model);
    const auto model = engine::Model::Load(model_path);
    if (selection == engine::Selection::kEvaluator && !model->has_evaluator()) {
      throw InputError(model_path, "--select",
                       "this checkpoint has no grasp evaluator (use --select raw, or a checkpoint "
                       "trained with one)");
    }
    const LabelledCloud cloud = ReadCloudPly(o->cloud);
    engine::DetectOptions d;
    d.select = selection;
    d.oversample = o->oversample;
    d.refine_steps = o->refine_steps;
    d.pool_steps = o->pool_steps;
    d.pool_guidance = o->pool_guidance;
    if (selection == engine::Selection::kEvaluator) {
      // The open 2F-85's collision boxes, for the engine's cloud-collision filter.
      const auto gripper = GripperModel::Load(GripperModel::DefaultUrdfPath());
      for (const auto& [X_GB, size_m] : gripper->CollisionBoxesInG(0.0)) {
        engine::GripperBoxG box;
        box.X_GB = X_GB;
        box.size_m = size_m;
        d.gripper_boxes_G.push_back(box);
      }
    }
    d.num_poses = o->poses;
    d.sampler = engine::ParseSampler(o->sampler);
    d.steps = StepsOption(o->steps, *model);
    d.guidance = o->guidance;
    d.seed = o->seed;
    engine::Detection det;
    try {
      det = model->Detect(cloud.points, o->texts, d);
    } catch (const InputError& e) {
      throw InputError(o->cloud, "", e.what());  // e.what() already starts with the field
    }
    // The raw draws' guidance w as resolved (the checkpoint's default when --guidance < 0).
    const double guidance = d.guidance < 0 ? model->config().guidance : d.guidance;
    nlohmann::json j;
    j["model"] = model_path;
    j["texts"] = det.texts;
    j["affordance"] = nlohmann::json::array();
    j["poses"] = nlohmann::json::array();
    for (size_t i = 0; i < det.texts.size(); ++i) {
      j["affordance"].push_back({{"text", det.texts[i]},
                                 {"scores", det.affordance[i].scores},
                                 {"mask", det.affordance[i].mask}});
      nlohmann::json poses = {{"text", det.texts[i]}, {"poses", det.poses[i]}};
      if (selection == engine::Selection::kEvaluator) {
        // Per returned pose (best first): the evaluator's score and whether the open gripper
        // contains a cloud point (a fill-up when too few candidates were collision-free).
        poses["scores"] = i < det.pose_scores.size() ? nlohmann::json(det.pose_scores[i])
                                                     : nlohmann::json::array();
        poses["collides"] = i < det.pose_collides.size() ? nlohmann::json(det.pose_collides[i])
                                                         : nlohmann::json::array();
        poses["candidates"] = i < det.candidates.size() ? det.candidates[i] : 0;
        poses["collision_dropped"] =
            i < det.collision_dropped.size() ? det.collision_dropped[i] : 0;
      }
      j["poses"].push_back(std::move(poses));
    }
    j["selection"] = {{"name", engine::SelectionName(selection)}};
    if (selection == engine::Selection::kEvaluator) {
      j["selection"]["oversample"] = o->oversample;
      j["selection"]["refine_steps"] = o->refine_steps;
      j["selection"]["pool_steps"] =
          d.sampler == engine::Sampler::kDdpm
              ? model->config().diffusion_steps
              : engine::PoolSamplerSteps(d.sampler, d.steps, d.pool_steps);
      j["selection"]["pool_guidance"] = engine::PoolSamplerGuidance(guidance, d.pool_guidance);
      j["selection"]["collision_boxes"] = d.gripper_boxes_G.size();
    }
    j["pose_format"] = "X_OG as [qx,qy,qz,qw,tx,ty,tz], quaternion scalar-last, qw >= 0, metres";
    j["sampler"] = {{"name", o->sampler},
                    {"steps", d.sampler == engine::Sampler::kDdpm ? model->config().diffusion_steps
                              : d.steps > 0                       ? d.steps
                                            : engine::DefaultSamplerSteps(d.sampler)},
                    {"guidance", guidance},
                    {"seed", o->seed}};
    j["timing_ms"] = {{"text", det.timing.text},
                      {"points", det.timing.points},
                      {"affordance", det.timing.affordance},
                      {"sampling", det.timing.sampling},
                      {"select", det.timing.select},
                      {"total", det.timing.total}};
    WriteFileAtomic(o->out, j.dump() + "\n");
    std::string select;  // the evaluator's part, if it ran
    if (selection == engine::Selection::kEvaluator) {
      long candidates = 0, dropped = 0;
      for (int n : det.candidates) candidates += n;
      for (int n : det.collision_dropped) dropped += n;
      char text[160];
      std::snprintf(text, sizeof(text),
                    ", select %.1f: evaluator kept the best of %ld candidates, %ld dropped by the "
                    "cloud-collision filter",
                    det.timing.select, candidates, dropped);
      select = text;
    }
    std::printf(
        "%zu texts, %zu points, %d poses each: %.1f ms (text %.1f, points %.1f, "
        "affordance %.1f, sampling %.1f%s); wrote %s\n",
        det.texts.size(), cloud.points.size(), o->poses, det.timing.total, det.timing.text,
        det.timing.points, det.timing.affordance, det.timing.sampling, select.c_str(),
        o->out.c_str());
    exit_code = kExitOk;
  });
}

void AddEvaluate(CLI::App& app, int& exit_code) {
  struct Options {
    std::string model, data, split = "test", sampler = "ddpm", phrasings = "trained";
    int poses = 200, threads = 2;
    std::optional<int> steps;
    double guidance = -1;
    uint64_t seed = 0;
    bool json = false;
  };
  auto o = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand(
      "evaluate",
      "The paper's metrics on a dataset split: Acc, mAcc, mIoU (%; miou_texts = the paper's mean "
      "over affordance texts, miou_pairs = weighted by (object, text) pairs), mESM (7-D "
      "distance, pairs above 1.0 dropped), mCR (% of GT poses with a prediction within 0.2). "
      "Definitions: metrics/README.md.");
  cmd->add_option("--model", o->model, "checkpoint (default: assets/models/3dapnet-default.abck)");
  cmd->add_option("--data", o->data, "dataset folder (manifest.json)")->required();
  cmd->add_option("--split", o->split, "train | val | test | heldout_category | all")
      ->capture_default_str();
  cmd->add_option("--phrasings", o->phrasings,
                  "trained | heldout (only labels with held-out phrasings, asked in those words)")
      ->capture_default_str();
  cmd->add_option("--poses", o->poses, "poses sampled per (object, affordance)")
      ->capture_default_str();
  cmd->add_option("--sampler", o->sampler, "ddpm | ddim | fast")->capture_default_str();
  cmd->add_option("--steps", o->steps, "DDIM / fast steps, 1..T (default: ddim 50, fast 10)");
  cmd->add_option("--guidance", o->guidance, "guidance w (default: model's, 0.2)");
  cmd->add_option("--seed", o->seed, "sampling seed")->capture_default_str();
  cmd->add_option("--threads", o->threads, "LibTorch intra-op threads")->capture_default_str();
  cmd->add_flag("--json", o->json, "print one JSON object instead of a table");
  cmd->callback([o, &exit_code] {
    engine::SetNumThreads(o->threads);
    const std::string model_path = ModelPathOrDefault(o->model);
    const auto model = engine::Model::Load(model_path);
    const DatasetManifest manifest = LoadDatasetManifest(o->data);
    RequireRobotiq2f85Poses(manifest);
    auto samples = LoadDatasetSplit(manifest, o->split);
    if (samples.empty())  // metrics of nothing are undefined, not 0 %
      throw InputError(manifest.dir + "/manifest.json", "split",
                       "no objects in split '" + o->split + "'");
    if (o->phrasings == "heldout") {
      samples = WithHeldoutPhrasings(std::move(samples), manifest);
    } else if (o->phrasings != "trained") {
      throw InputError("", "--phrasings", "expected trained or heldout");
    }
    engine::EvaluateOptions e;
    e.num_poses = o->poses;
    e.sampler = engine::ParseSampler(o->sampler);
    e.steps = StepsOption(o->steps, *model);
    e.guidance = o->guidance;
    e.seed = o->seed;
    e.progress = !o->json;
    const engine::EvaluationMetrics m = engine::Evaluate(*model, samples, e);
    const metrics::AffordanceMetrics& a = m.affordance;
    const metrics::PoseMetrics& p = m.poses;
    nlohmann::json iou_per_affordance = nlohmann::json::object();
    for (const auto& [text, t] : a.per_text) {
      if (t.iou) iou_per_affordance[text] = 100.0 * *t.iou;
    }
    if (o->json) {
      nlohmann::json j = {{"model", model_path},
                          {"split", o->split},
                          {"phrasings", o->phrasings},
                          {"pairs", a.pairs},
                          {"pose_pairs", p.pairs_with_truth},
                          {"poses", o->poses},
                          {"sampler", o->sampler},
                          {"acc", PercentJson(a.acc)},
                          {"macc", PercentJson(a.macc)},
                          {"miou_texts", PercentJson(a.miou_texts)},
                          {"miou_pairs", PercentJson(a.miou_pairs)},
                          {"mesm", p.mesm ? nlohmann::json(*p.mesm) : nlohmann::json(nullptr)},
                          {"mesm_pairs", p.esm_pairs},
                          {"mesm_dropped_above_1", p.esm_dropped},
                          {"mcr", PercentJson(p.mcr)},
                          {"iou_per_affordance", iou_per_affordance}};
      const engine::EvaluatorMetrics& ev = m.evaluator;
      j["evaluator"] = ev.available
                           ? nlohmann::json{{"rows", ev.rows},
                                            {"positives", ev.positives},
                                            {"accuracy", 100.0 * ev.accuracy},
                                            {"average_precision", 100.0 * ev.average_precision},
                                            {"base_rate", 100.0 * ev.base_rate}}
                           : nlohmann::json(nullptr);
      std::printf("%s\n", j.dump(2).c_str());
    } else {
      std::printf("split %s (%s phrasings), %d pairs, %d poses each (%s)\n", o->split.c_str(),
                  o->phrasings.c_str(), a.pairs, o->poses, o->sampler.c_str());
      std::printf("  Acc %s   mAcc %s   mIoU %s (per text; %s pair-weighted)\n",
                  PercentText(a.acc).c_str(), PercentText(a.macc).c_str(),
                  PercentText(a.miou_texts).c_str(), PercentText(a.miou_pairs).c_str());
      std::printf("  mESM %s (%d pairs <= 1, %d dropped)   mCR %s (%d pairs with GT poses)\n",
                  p.mesm ? Fixed(*p.mesm, 3).c_str() : "n/a", p.esm_pairs, p.esm_dropped,
                  PercentText(p.mcr).c_str(), p.pairs_with_truth);
      for (const auto& [text, iou] : iou_per_affordance.items()) {
        std::printf("    IoU %-24s %6.2f %%\n", text.c_str(), iou.get<double>());
      }
      const engine::EvaluatorMetrics& ev = m.evaluator;
      if (ev.available) {
        std::printf(
            "  grasp evaluator on the split's candidates: AP %.1f %% (random ranking %.1f "
            "%%), accuracy %.1f %% at 0.5, %ld rows, %ld positive\n",
            100.0 * ev.average_precision, 100.0 * ev.base_rate, 100.0 * ev.accuracy, ev.rows,
            ev.positives);
      } else {
        std::printf("  grasp evaluator: %s\n", model->has_evaluator()
                                                   ? "n/a (the split has no candidates)"
                                                   : "none in this checkpoint");
      }
    }
    exit_code = kExitOk;
  });
}

}  // namespace

void AddEngineCommands(CLI::App& app, int& exit_code) {
  AddTrain(app, exit_code);
  AddDetect(app, exit_code);
  AddEvaluate(app, exit_code);
}

}  // namespace affordbench::cli
