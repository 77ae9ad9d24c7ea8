// Detect latency (one 2048-point cloud, one text, 2,000 poses) split into text encoder /
// PointNet++ / affordance head / pose sampling, for DDPM (1000 steps) and DDIM (50 steps);
// and training throughput (pairs/s) of the light configuration.
//
//   engine_detect_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
//
// Uses ENGINE_BENCH_MODEL or else the shipped checkpoint if present, else a freshly initialised
// light model (latency depends on the configuration, not on the weights' values).
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include <cstdlib>
#include <filesystem>

#include "../engine/src/network.h"
#include "../tests/engine/engine_fixtures.h"
#include "affordbench/core/files.h"
#include "affordbench/engine/engine.h"

namespace affordbench::engine {
namespace {

// 2 threads (the target machine) unless ENGINE_BENCH_THREADS says otherwise.
void SetThreads() {
  const char* env = std::getenv("ENGINE_BENCH_THREADS");
  torch::set_num_threads(env ? std::max(1, std::atoi(env)) : 2);
}

std::shared_ptr<Model> BenchModel(const std::string& which) {
  static std::map<std::string, std::shared_ptr<Model>> cache;
  auto& m = cache[which];
  if (m) return m;
  SetThreads();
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

void Detect(benchmark::State& state, const std::string& which, Sampler sampler, int steps) {
  const auto model = BenchModel(which);
  const auto cloud = testing::MakeBoxSample(0, 2048, 1).cloud.points;
  DetectOptions o;
  o.num_poses = 2000;
  o.sampler = sampler;
  o.steps = steps;
  DetectTiming sum;
  int64_t n = 0;
  uint64_t seed = 0;
  for (auto _ : state) {
    o.seed = ++seed;
    // A fresh text each time so the encoder's cache does not hide its cost.
    const Detection d = model->Detect(cloud, {"grasp variant " + std::to_string(seed)}, o);
    benchmark::DoNotOptimize(d.poses[0].data());
    sum.text += d.timing.text;
    sum.points += d.timing.points;
    sum.affordance += d.timing.affordance;
    sum.sampling += d.timing.sampling;
    sum.total += d.timing.total;
    ++n;
  }
  state.counters["text_ms"] = sum.text / n;
  state.counters["points_ms"] = sum.points / n;
  state.counters["affordance_ms"] = sum.affordance / n;
  state.counters["sampling_ms"] = sum.sampling / n;
  state.counters["total_ms"] = sum.total / n;
}

void BM_DetectDdpm1000(benchmark::State& s) { Detect(s, "default", Sampler::kDdpm, 0); }
void BM_DetectDdim50(benchmark::State& s) { Detect(s, "default", Sampler::kDdim, 50); }
void BM_DetectPaperConfigDdim50(benchmark::State& s) { Detect(s, "paper", Sampler::kDdim, 50); }
BENCHMARK(BM_DetectDdpm1000)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_DetectDdim50)->Unit(benchmark::kMillisecond)->Iterations(5);
BENCHMARK(BM_DetectPaperConfigDdim50)->Unit(benchmark::kMillisecond)->Iterations(3);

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
BENCHMARK(BM_TrainLightEpoch)->Arg(0)->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(BM_TrainLightEpoch)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace
}  // namespace affordbench::engine

BENCHMARK_MAIN();
