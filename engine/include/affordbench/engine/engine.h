// The 3DAPNet engine (read this first). From a point cloud in O and affordance texts it
// predicts a per-point affordance map and samples 6-DoF gripper poses X_OG with a guided
// diffusion model. Knows nothing of Bullet; LibTorch stays inside engine/src.
//
//   auto model = engine::Model::Load("assets/models/3dapnet-default.abck");
//   engine::Detection d = model->Detect(points_O, {"grasp", "pour"}, engine::DetectOptions{});
//   d.affordance[0].mask;   // (n_points) 0/1 in the cloud's point order
//   d.poses[0];             // (num_poses) X_OG as [qx,qy,qz,qw,tx,ty,tz], qw >= 0, unit q
//
// Model (immutable, shared read-only across threads) vs. per-call state (Detection).
// Training and evaluation work on std::vector<DatasetSample> (core/dataset.h).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "affordbench/core/dataset.h"
#include "affordbench/core/pose.h"
#include "affordbench/engine/text_encoder.h"
#include "affordbench/metrics/affordance_metrics.h"
#include "affordbench/metrics/pose_metrics.h"

namespace affordbench::engine {

inline constexpr const char* kDefaultModelPath = "assets/models/3dapnet-default.abck";

// LibTorch intra-op threads for this process (call once at start-up; results do not depend on it).
void SetNumThreads(int threads);

// ---------------------------------------------------------------------------------------------
// Model configuration (stored as JSON inside checkpoints).

struct SetAbstractionConfig {          // one multi-scale-grouping SA layer
  int npoint = 512;                    // centroids (farthest-point sampled)
  std::vector<float> radii;            // per scale, in normalised units (see length_scale)
  std::vector<int> nsamples;           // per scale, neighbours kept (index-ordered)
  std::vector<std::vector<int>> mlps;  // per scale, widths (Linear+BN+ReLU)
};

// The grasp evaluator on top of the sampler (engine/README.md, "Grasp evaluator"): the
// `neighbours` cloud points nearest a point crop_depth_m ahead of G's origin along the approach
// (near the open pads' centre), in G and normalised units, each with the backbone's point
// feature projected to feature_dim, through a shared MLP and a max-pool; joined with the text
// projected to text_dim, an MLP gives one logit of P(the grasp holds through shake-v2 and its
// pads lie on the text's grasp region). Trained on the dataset's candidates, failures included,
// on the frozen backbone (TrainOptions::evaluator_steps).
struct EvaluatorConfig {
  bool enabled = false;  // false: no evaluator (every checkpoint of format version 1)
  int feature_dim = 32;
  int text_dim = 32;
  int neighbours = 64;
  double crop_depth_m = 0.12;
  std::vector<int> point_mlp = {64, 64};
  std::vector<int> head_mlp = {64, 32};
};

struct ModelConfig {
  std::string name = "light";
  // Geometry normalisation: the network sees p' = (p_O - centroid) / length_scale and poses
  // g' = [q, (t - centroid) / length_scale], centroid = mean of the cloud's points. 0.1 m makes
  // 5-30 cm objects and their grasp translations O(1), matching the N(0, I) prior.
  double length_scale = 0.1;
  SetAbstractionConfig sa1, sa2;
  std::vector<int> sa3_mlp;  // group-all SA; last width = global feature c
  std::vector<int> fp3_mlp, fp2_mlp, fp1_mlp;
  int point_feature_dim = 512;  // width of F (the head's Linear+BN, no ReLU)
  int text_dim = 256;           // the encoder's width (projected to F's if different)
  // Denoiser U-Net widths after down1..down3 (the paper's 7->6->4->2 is {6, 4, 2}); the
  // context width of decoder stage k is the width it scales (2, 4, 6 in the paper).
  std::vector<int> denoiser_widths = {6, 4, 2};
  std::vector<int> cloud_net0 = {512, 128, 32};
  std::vector<int> text_net0 = {256, 128, 32};
  int diffusion_steps = 1000;  // T
  double beta_start = 1e-4, beta_end = 0.02;
  double p_uncond = 0.1;      // both conditions dropped together
  double guidance = 0.2;      // default w for sampling
  double eta_init = 2.65926;  // ln(1/0.07), used raw (not exponentiated)
  EvaluatorConfig evaluator;  // enabled by the three named configs below
};

// The paper's network (PointNet++ MSG, 2048 points, F 512, c 1024).
ModelConfig PaperConfig();
// Narrower and sparser, trainable on 2 CPU cores in <= 2 h (see engine/README.md).
ModelConfig LightConfig();
// Tiny (for unit tests).
ModelConfig TinyConfig();

// ---------------------------------------------------------------------------------------------
// Detection.

// kDdpm: the paper's ancestral sampler, all T steps. kDdim: deterministic DDIM (x0 clipped).
// kFast: DPM-Solver++ 2M (deterministic, x0 clipped) on the trained schedule, run by the fused
// Eigen denoiser (engine/README.md, "Fast path"); results do not depend on the thread count.
enum class Sampler { kDdpm, kDdim, kFast };
Sampler ParseSampler(const std::string& name);  // "ddpm" | "ddim" | "fast"; InputError otherwise
const char* SamplerName(Sampler sampler);       // the inverse of ParseSampler
// Steps taken when DetectOptions::steps is 0: DDIM 50, fast 10 (DDPM always takes T).
int DefaultSamplerSteps(Sampler sampler);
// The evaluator selection's steps for the oversampled draws: pool_steps, or when 0 60 % of the
// raw selection's steps (steps, or DefaultSamplerSteps when 0), rounded up: fast 6, DDIM 30.
int PoolSamplerSteps(Sampler sampler, int steps, int pool_steps);
// The evaluator selection's guidance for the oversampled draws: pool_guidance, or when < 0 the
// raw selection's (`guidance` resolved: the checkpoint's default when it is < 0).
double PoolSamplerGuidance(double guidance, double pool_guidance);

// How Detect picks the poses it returns (engine/README.md, "Grasp evaluator"). kRaw: the
// sampler's first num_poses draws, the paper's method. kEvaluator: num_poses x oversample draws,
// those whose open gripper would contain a point of the cloud dropped, the rest scored by the
// checkpoint's grasp evaluator (optionally refined by gradient ascent on that score), the best
// num_poses returned, best first.
enum class Selection { kRaw, kEvaluator };
Selection ParseSelection(const std::string& name);  // "raw" | "evaluator"; InputError otherwise
const char* SelectionName(Selection selection);     // the inverse of ParseSelection

// One collision box of the open gripper: the pose of its centre in G and its full edge lengths
// (box axes). The caller fills these from its gripper model (the engine knows no URDF).
struct GripperBoxG {
  Eigen::Isometry3d X_GB = Eigen::Isometry3d::Identity();
  Eigen::Vector3d size_m = Eigen::Vector3d::Zero();
};

struct DetectOptions {
  int num_poses = 2000;
  Sampler sampler = Sampler::kDdpm;
  // DDIM / fast steps, 1..T (0 = DefaultSamplerSteps); anything else is an InputError
  // ("--steps"). DDPM always takes all T steps.
  int steps = 0;
  double guidance = -1;  // w; < 0 = the checkpoint's default (0.2)
  uint64_t seed = 0;
  Selection select = Selection::kRaw;
  int oversample = 4;    // kEvaluator: candidates drawn per returned pose, >= 1 ("--oversample")
  int refine_steps = 0;  // kEvaluator: gradient-ascent steps on the score, >= 0 ("--refine-steps")
  // kEvaluator: the oversampled draws' steps and guidance. The evaluator picks among them, so
  // they need less polish than the raw selection's draws (engine/README.md, "Grasp evaluator").
  // pool_steps 0 = 60 % of the steps, rounded up ("--pool-steps"; DDPM always takes T);
  // pool_guidance < 0 = `guidance` ("--pool-guidance"). Unguided draws are text-conditioned.
  int pool_steps = 0;
  double pool_guidance = 0.0;
  // kEvaluator: the cloud-collision filter's boxes (empty: no filter). A candidate is dropped if
  // a cloud point lies inside a box grown by collision_margin_m; if fewer than num_poses remain,
  // the best-scored dropped ones fill up (flagged in Detection::pose_collides).
  std::vector<GripperBoxG> gripper_boxes_G;
  double collision_margin_m = 0.002;  // the cloud is sparse (~4 mm spacing): a thin margin
};

struct AffordanceMap {
  std::string text;
  std::vector<float> scores;  // (n_points) P(affordance) = softmax over {none, text}
  std::vector<uint8_t> mask;  // (n_points) 1 iff cos(F, t_text) > cos(F, t_none)
};

struct DetectTiming {  // milliseconds, measured in-process
  double text = 0, points = 0, affordance = 0, sampling = 0, select = 0, total = 0;
};

struct Detection {
  std::vector<std::string> texts;
  std::vector<AffordanceMap> affordance;  // one per text
  std::vector<std::vector<Pose7>> poses;  // one list per text; X_OG, qw >= 0, unit q
  // kEvaluator only (empty for kRaw), per text and returned pose: the evaluator's score in
  // [0, 1] (P(the grasp holds and serves the text)) and whether the open gripper contains a
  // cloud point; `candidates` / `collision_dropped` count the draws and those dropped.
  std::vector<std::vector<float>> pose_scores;
  std::vector<std::vector<uint8_t>> pose_collides;
  std::vector<int> candidates, collision_dropped;
  DetectTiming timing;
};

struct ModelImpl;  // LibTorch internals (engine/src/model_impl.h)

class Model {
 public:
  // A freshly initialised network (seeded).
  static std::shared_ptr<Model> Create(const ModelConfig& config,
                                       std::shared_ptr<const TextEncoder> encoder,
                                       uint64_t seed = 1);
  // Reads a checkpoint. Throws InputError naming the file and what is wrong (magic, version,
  // checksum, truncation, unknown encoder, tensor names or shapes).
  static std::shared_ptr<Model> Load(const std::string& path);
  // Writes the checkpoint atomically (weights only).
  void Save(const std::string& path) const;

  ~Model();
  Model(const Model&) = delete;
  Model& operator=(const Model&) = delete;

  const ModelConfig& config() const;
  const TextEncoder& encoder() const;
  int64_t NumParameters() const;
  // Whether the checkpoint carries a grasp evaluator (format version >= 2 trained with one).
  // Detect with Selection::kEvaluator on a model without one is an InputError.
  bool has_evaluator() const;

  // Affordance maps and poses. `points_O` in metres (any count >= 16; the paper uses 2048).
  Detection Detect(const std::vector<Eigen::Vector3f>& points_O,
                   const std::vector<std::string>& texts, const DetectOptions& options) const;

  // Internals (engine/src and tests only).
  ModelImpl& impl() const { return *impl_; }
  static std::shared_ptr<Model> FromImpl(std::unique_ptr<ModelImpl> impl);

 private:
  Model();
  std::unique_ptr<ModelImpl> impl_;
};

// ---------------------------------------------------------------------------------------------
// Training.

struct TrainOptions {
  ModelConfig config = LightConfig();
  std::string encoder_id = "wordnet-v1-d256";
  std::string out_path;  // checkpoint (model + optimizer + progress), saved every epoch
  bool resume = false;   // continue from out_path if it exists
  int epochs = 60;
  int batch = 16;           // (object, affordance) pairs per step
  int poses_per_pair = 16;  // GT poses drawn per pair per step for the diffusion loss
  double lr = 1e-3;
  double weight_decay = 1e-5;  // coupled L2, as torch.optim.Adam
  bool rotate_z = true;        // rotation augmentation about z through the centroid
  uint64_t seed = 1;
  int val_every = 5;        // epochs between validation passes (0 = never)
  int val_poses = 50;       // poses per pair in validation (DDIM, 20 steps)
  double time_limit_s = 0;  // stop (and save) after this much wall time; 0 = none
  // Pose stage, after the joint epochs: the denoiser alone is trained for pose_steps steps of
  // pose_batch (object, affordance, GT pose) rows on global features c of the frozen backbone,
  // cached for pose_rotations azimuths per training cloud (rotation augmentation about z).
  // One backbone pass per cloud and azimuth instead of one per row makes ~100x more pose
  // updates affordable on a CPU (engine/README.md, "Training").
  int pose_steps = 0;
  int pose_batch = 1024;
  int pose_rotations = 24;
  double pose_lr = 1e-3;      // cosine-decayed to 1 % over the stage
  int pose_val_every = 2000;  // steps between validation passes and checkpoint saves
  // Initialise the backbone and affordance head from this checkpoint, e.g. to re-run the pose
  // stage on a new dataset; "" = from scratch. The network's configuration and text encoder
  // are then the checkpoint's (`config` contributes only its evaluator). With init_denoiser,
  // the denoiser too (fine-tuning a trained model, or training only its evaluator).
  std::string init_from;
  bool init_denoiser = false;
  // Evaluator stage, after the pose stage: evaluator_steps steps of Adam (evaluator_lr,
  // cosine-decayed to 1 %) on the evaluator alone, each on evaluator_objects (cloud, azimuth)
  // pairs x evaluator_rows (text, candidate) rows drawn from the dataset's candidates, failures
  // included (label: the candidate is a verified pose of the text), on point features of the
  // frozen backbone cached for evaluator_rotations azimuths per training cloud. With
  // evaluator_steps 0 a fresh model has no evaluator (ModelConfig::evaluator.enabled false).
  int evaluator_steps = 0;
  int evaluator_objects = 16;
  int evaluator_rows = 64;
  int evaluator_rotations = 4;
  double evaluator_lr = 1e-3;
  int evaluator_val_every = 1000;
  bool progress = true;
  std::function<void(const std::string&)> log;  // lines for the user (default: stderr)
};

struct EpochStats {
  int epoch = 0;
  double loss_affordance = 0, loss_pose = 0, seconds = 0, samples_per_s = 0;
};

struct TrainResult {
  std::vector<EpochStats> epochs;  // those run in this call
  int epochs_done = 0;             // in total, including resumed ones
  int pose_steps_done = 0;         // pose-stage steps in total
  int evaluator_steps_done = 0;    // evaluator-stage steps in total
  double pose_stage_seconds = 0;   // wall time of the pose stage in this call
  double pose_stage_loss = 0;      // mean pose loss over the last pose_val_every steps
  std::shared_ptr<Model> model;
};

// Trains on `train` (and validates on `val`, may be empty). Every (object, affordance label)
// pair of a sample is a training pair; its poses come from sample.poses[text] (may be empty:
// then only the affordance loss applies).
TrainResult Train(const std::vector<DatasetSample>& train, const std::vector<DatasetSample>& val,
                  const TrainOptions& options);

// ---------------------------------------------------------------------------------------------
// Evaluation: the paper's protocol (detect every (object, labelled text) pair of a split) scored
// by metrics' one implementation of the paper's metrics (affordbench_metrics_core; definitions in
// metrics/README.md, comparison with the paper and the official code in docs/3dapnet.md).

struct EvaluateOptions {
  int num_poses = 200;          // poses sampled per pair (the paper: 200)
  bool score_evaluator = true;  // also EvaluateGraspEvaluator (when the model has an evaluator)
  Sampler sampler = Sampler::kDdpm;
  int steps = 0;
  double guidance = -1;
  uint64_t seed = 0;
  bool progress = true;
};

// The grasp evaluator scored on a split's candidates (every candidate of every labelled
// (object, text) pair, failures included; positive = a verified pose of the text).
struct EvaluatorMetrics {
  bool available = false;  // the model has an evaluator and the split has candidates
  long rows = 0, positives = 0;
  double accuracy = 0;           // at score 0.5, [0, 1]
  double average_precision = 0;  // metrics::AveragePrecision, [0, 1]
  double base_rate = 0;          // positives / rows: the AP of a random ranking
};

struct EvaluationMetrics {
  metrics::AffordanceMetrics affordance;  // Acc, mAcc, mIoU (per text and pair weighted), [0, 1]
  metrics::PoseMetrics poses;             // mCR, mESM (paper-compatible); AffordBench coverage
  EvaluatorMetrics evaluator;
};

// Only the evaluator's figures (no detection): what the training stage validates with.
EvaluatorMetrics EvaluateGraspEvaluator(const Model& model,
                                        const std::vector<DatasetSample>& samples);

EvaluationMetrics Evaluate(const Model& model, const std::vector<DatasetSample>& samples,
                           const EvaluateOptions& options);

}  // namespace affordbench::engine
