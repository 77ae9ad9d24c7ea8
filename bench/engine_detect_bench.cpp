// Detect latency (one 2048-point box cloud, one text, 2,000 poses) split into text encoder /
// PointNet++ / affordance head / pose sampling, for the fast path (DPM-Solver++ 2M, 10 steps, the
// fused denoiser), DDIM (50 steps) and DDPM (1000 steps), at 1 and 2 LibTorch threads; the fused
// denoiser alone under DDIM 50 (sampling only); a run's per-object detection (8 texts x 16
// poses, 1 thread; with the evaluator selection, its pool by default or drawn as the raw draws);
// a dev-scan run's (2 texts x 32 poses; ENGINE_BENCH_CLOUD=FILE.ply detects on that cloud
// instead of the box, e.g. a scan's from `dataset build --meshes`); and training throughput
// (pairs/s) of the light configuration. Counters: milliseconds per part, the process's peak RSS so
// far (MB; the benchmarks run in the order listed, the fast path first) and the 1-minute load
// average after each benchmark (the machine is shared: compare ratios within one run). "Time" is
// wall time, "CPU" the process's CPU time (all threads; on a loaded machine wall ~ CPU / the share
// of the cores it got). Medians of the repetitions:
//
//   engine_detect_bench --benchmark_report_aggregates_only=true
//       --benchmark_filter='Detect|Fused'        (one line; skips the training benchmarks)
//
// Uses ENGINE_BENCH_MODEL or else the shipped checkpoint if present, else a freshly initialised
// light model (latency depends on the configuration, not on the weights' values).
#include <benchmark/benchmark.h>
#include <sys/resource.h>
#include <torch/torch.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "../engine/src/fused_denoiser.h"
#include "../engine/src/network.h"
#include "../tests/engine/engine_fixtures.h"
#include "affordbench/core/cloud.h"
#include "affordbench/core/files.h"
#include "affordbench/engine/engine.h"
#include "affordbench/sim/gripper.h"

namespace affordbench::engine {
namespace {

// 2 threads (the target machine) unless ENGINE_BENCH_THREADS says otherwise.
void SetThreads() {
  const char* env = std::getenv("ENGINE_BENCH_THREADS");
  torch::set_num_threads(env ? std::max(1, std::atoi(env)) : 2);
}

double PeakRssMb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;  // Linux: kilobytes
}

double Load1() {
  std::ifstream f("/proc/loadavg");
  double load = -1;
  f >> load;
  return load;
}

std::shared_ptr<Model> BenchModel(const std::string& which) {
  static std::map<std::string, std::shared_ptr<Model>> cache;
  auto& m = cache[which];
  if (m) return m;
  const char* env_model = std::getenv("ENGINE_BENCH_MODEL");
  const std::string shipped = env_model ? env_model : DataPath(kDefaultModelPath);
  if (which == "default" && std::filesystem::exists(shipped)) {
    m = Model::Load(shipped);
  } else {
    m = Model::Create(which == "paper" ? PaperConfig() : LightConfig(),
                      MakeWordNetTextEncoder(256));
  }
  return m;
}

// The open 2F-85's collision boxes in G, from the shipped URDF (as the runner passes them).
std::vector<GripperBoxG> OpenGripperBoxes() {
  static const std::vector<GripperBoxG> boxes = [] {
    const auto gripper = GripperModel::Load(std::string(AFFORDBENCH_SOURCE_DIR) +
                                            "/assets/grippers/robotiq_2f85/robotiq_2f85.urdf");
    std::vector<GripperBoxG> out;
    for (const auto& [X_GB, size] : gripper->CollisionBoxesInG(gripper->min_angle())) {
      out.push_back({X_GB, size});
    }
    return out;
  }();
  return boxes;
}

// ENGINE_BENCH_CLOUD (a .ply, e.g. a dataset object's cloud) or else a 2048-point box.
std::vector<Eigen::Vector3f> BenchCloud() {
  const char* path = std::getenv("ENGINE_BENCH_CLOUD");
  if (path && *path) return ReadCloudPly(path).points;
  return testing::MakeBoxSample(0, 2048, 1).cloud.points;
}

// threads: 0 = SetThreads() (ENGINE_BENCH_THREADS or 2). oversample 0: the raw selection, else
// the evaluator selection with that oversampling (needs a checkpoint with an evaluator), its
// pool drawn as the raw selection's draws (full_pool: same steps and guidance) or by default.
void Detect(benchmark::State& state, const std::string& which, Sampler sampler, int steps,
            int texts = 1, int poses = 2000, int oversample = 0, bool full_pool = false) {
  const int threads = static_cast<int>(state.range(0));
  if (threads > 0) {
    torch::set_num_threads(threads);
  } else {
    SetThreads();
  }
  const auto model = BenchModel(which);
  const auto cloud = BenchCloud();
  DetectOptions o;
  o.num_poses = poses;
  o.sampler = sampler;
  o.steps = steps;
  if (oversample > 0) {
    if (!model->has_evaluator()) {
      state.SkipWithError("the model has no grasp evaluator (set ENGINE_BENCH_MODEL)");
      return;
    }
    o.select = Selection::kEvaluator;
    o.oversample = oversample;
    o.gripper_boxes_G = OpenGripperBoxes();
    if (full_pool) {
      o.pool_steps = steps;
      o.pool_guidance = -1;
    }
  }
  DetectTiming sum;
  int64_t n = 0;
  static uint64_t seed = 0;
  for (auto _ : state) {
    o.seed = ++seed;
    // Fresh texts each time so the encoder's cache does not hide its cost.
    std::vector<std::string> queries;
    for (int j = 0; j < texts; ++j) {
      queries.push_back("grasp variant " + std::to_string(seed) + "_" + std::to_string(j));
    }
    const Detection d = model->Detect(cloud, queries, o);
    benchmark::DoNotOptimize(d.poses[0].data());
    sum.text += d.timing.text;
    sum.points += d.timing.points;
    sum.affordance += d.timing.affordance;
    sum.sampling += d.timing.sampling;
    sum.select += d.timing.select;
    sum.total += d.timing.total;
    ++n;
  }
  state.counters["text_ms"] = sum.text / n;
  state.counters["points_ms"] = sum.points / n;
  state.counters["affordance_ms"] = sum.affordance / n;
  state.counters["sampling_ms"] = sum.sampling / n;
  state.counters["select_ms"] = sum.select / n;
  state.counters["total_ms"] = sum.total / n;
  state.counters["peak_rss_mb"] = PeakRssMb();
  state.counters["load1"] = Load1();
}

void BM_DetectFast10(benchmark::State& s) { Detect(s, "default", Sampler::kFast, 10); }
void BM_DetectDdim50(benchmark::State& s) { Detect(s, "default", Sampler::kDdim, 50); }
void BM_DetectDdpm1000(benchmark::State& s) { Detect(s, "default", Sampler::kDdpm, 0); }
void BM_DetectPaperConfigDdim50(benchmark::State& s) { Detect(s, "paper", Sampler::kDdim, 50); }
// A run's detection of one object: 8 texts x 16 poses on one thread (the runner's setting).
void BM_DetectRunObjectFast10(benchmark::State& s) {
  Detect(s, "default", Sampler::kFast, 10, 8, 16);
}
void BM_DetectRunObjectDdim50(benchmark::State& s) {
  Detect(s, "default", Sampler::kDdim, 50, 8, 16);
}
// The same object with the evaluator selection: x4 and x2 candidates, filter, scores.
void BM_DetectRunObjectFast10Evaluator4(benchmark::State& s) {
  Detect(s, "default", Sampler::kFast, 10, 8, 16, 4);
}
void BM_DetectRunObjectFast10Evaluator2(benchmark::State& s) {
  Detect(s, "default", Sampler::kFast, 10, 8, 16, 2);
}
// The dev-scan scenario's detection of one object: 2 texts x 32 poses (set ENGINE_BENCH_CLOUD
// to a scan's cloud), raw and x4.
void BM_DetectScanObjectFast10(benchmark::State& s) {
  Detect(s, "default", Sampler::kFast, 10, 2, 32);
}
void BM_DetectScanObjectFast10Evaluator4(benchmark::State& s) {
  Detect(s, "default", Sampler::kFast, 10, 2, 32, 4);
}
// x4 with the pool drawn as the raw draws (10 steps, guided): the evaluator path before
// pool_steps / pool_guidance.
void BM_DetectRunObjectFast10Evaluator4FullPool(benchmark::State& s) {
  Detect(s, "default", Sampler::kFast, 10, 8, 16, 4, true);
}
BENCHMARK(BM_DetectFast10)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->MeasureProcessCPUTime()
    ->UseRealTime()
    ->Iterations(5)
    ->Repetitions(5);
BENCHMARK(BM_DetectDdim50)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->MeasureProcessCPUTime()
    ->UseRealTime()
    ->Iterations(1)
    ->Repetitions(3);
BENCHMARK(BM_DetectDdpm1000)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->MeasureProcessCPUTime()
    ->UseRealTime()
    ->Iterations(1)
    ->Repetitions(1);
// One object's detection, as a run does it: 1 thread, 5 iterations x 3 repetitions.
void RunObjectSettings(benchmark::internal::Benchmark* b) {
  b->Arg(1)
      ->Unit(benchmark::kMillisecond)
      ->MeasureProcessCPUTime()
      ->UseRealTime()
      ->Iterations(5)
      ->Repetitions(3);
}
BENCHMARK(BM_DetectRunObjectFast10)->Apply(RunObjectSettings);
BENCHMARK(BM_DetectRunObjectFast10Evaluator4)->Apply(RunObjectSettings);
BENCHMARK(BM_DetectRunObjectFast10Evaluator2)->Apply(RunObjectSettings);
BENCHMARK(BM_DetectScanObjectFast10)->Apply(RunObjectSettings);
BENCHMARK(BM_DetectScanObjectFast10Evaluator4)->Apply(RunObjectSettings);
BENCHMARK(BM_DetectRunObjectFast10Evaluator4FullPool)->Apply(RunObjectSettings);
BENCHMARK(BM_DetectRunObjectDdim50)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->MeasureProcessCPUTime()
    ->UseRealTime()
    ->Iterations(3)
    ->Repetitions(3);
BENCHMARK(BM_DetectPaperConfigDdim50)
    ->Arg(0)
    ->Unit(benchmark::kMillisecond)
    ->MeasureProcessCPUTime()
    ->UseRealTime()
    ->Iterations(3);

// Sampling only (2,000 poses, one text) with the fused denoiser under the DDIM-50 schedule: the
// fused evaluation's gain alone, against BM_DetectDdim50's sampling_ms.
void BM_SampleFusedDdim50(benchmark::State& state) {
  torch::set_num_threads(static_cast<int>(state.range(0)));
  const auto model = BenchModel("default");
  const ModelImpl& impl = model->impl();
  torch::NoGradGuard no_grad;
  Eigen::Vector3d centroid;
  const auto cloud = testing::MakeBoxSample(0, 2048, 1).cloud.points;
  const torch::Tensor xyz = impl.NormalisedCloud(cloud, &centroid);
  net::Network network = impl.network;  // shallow handle copy (non-const access)
  const torch::Tensor c = network->backbone->forward(xyz, {0}).global_feature[0];
  const torch::Tensor text = impl.EncodeTexts({"grasp"});
  uint64_t seed = 0;
  for (auto _ : state) {
    const auto g = SamplePosesFused(impl, c, text, 2000, Sampler::kDdim, 50, 0.2, {++seed});
    benchmark::DoNotOptimize(g[0].data_ptr<float>());
  }
  state.counters["peak_rss_mb"] = PeakRssMb();
  state.counters["load1"] = Load1();
  state.SetLabel(std::string("kernels: ") + fused::KernelName());
}
BENCHMARK(BM_SampleFusedDdim50)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->MeasureProcessCPUTime()
    ->UseRealTime()
    ->Iterations(2)
    ->Repetitions(3);

// One epoch over 16 synthetic 2048-point boxes x 2 affordances (32 pairs), batch 16.
void BM_TrainLightEpoch(benchmark::State& state) {
  SetThreads();
  const auto data = testing::MakeBoxDataset(16, 2048, 3);
  double pairs_per_s = 0;
  int64_t n = 0;
  for (auto _ : state) {
    TrainOptions o;
    o.config = state.range(0) ? PaperConfig() : LightConfig();
    o.epochs = 1;
    o.batch = 16;
    o.progress = false;
    o.val_every = 0;
    o.log = [](const std::string&) {};
    const TrainResult r = Train(data, {}, o);
    pairs_per_s += r.epochs[0].samples_per_s;
    ++n;
  }
  state.counters["pairs_per_s"] = pairs_per_s / n;
}
BENCHMARK(BM_TrainLightEpoch)
    ->Arg(0)
    ->Unit(benchmark::kMillisecond)
    ->MeasureProcessCPUTime()
    ->UseRealTime()
    ->Iterations(2);
BENCHMARK(BM_TrainLightEpoch)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->MeasureProcessCPUTime()
    ->UseRealTime()
    ->Iterations(1);

}  // namespace
}  // namespace affordbench::engine

// The load of the shared machine before and after (every benchmark also records load1).
namespace {
std::string LoadLine() {
  std::ifstream f("/proc/loadavg");
  std::string line;
  std::getline(f, line);
  return line;
}
}  // namespace

int main(int argc, char** argv) {
  std::printf("load average before: %s\n", LoadLine().c_str());
  std::printf("fused kernels: %s\n", affordbench::engine::fused::KernelName());
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  std::printf("load average after: %s\n", LoadLine().c_str());
  return 0;
}
