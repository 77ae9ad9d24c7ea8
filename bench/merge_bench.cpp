// The cost of `affordbench merge` (metrics::MergeShardStores) per trial: 4 synthetic shards of
// one run, each object with one map of 2048 points and its trials, every trial with 26 contacts
// (13 per phase: the mean of a real run's trials, scenarios/scaling.yaml). The figure for the
// README's cluster estimate is the time per merged trial (`per_trial_us`).
//
// The streaming merge of `mpirun` (metrics/merge.h StreamMerge) on the same shards:
// BM_PackObjects is a rank's cost of packing each finished object (ResultsStore::ExportObjects,
// per trial), BM_StreamMerge rank 0's CPU per streamed trial (`add_cpu_us_per_trial`: AddPack,
// one object's pack at a time) and the tail after the last object (`finish_ms`: Finish, the
// shards' checks, the digest and the rename), the part that is left after the run.
#include <benchmark/benchmark.h>
#include <time.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "affordbench/metrics/digest.h"
#include "affordbench/metrics/merge.h"
#include "affordbench/metrics/store.h"

namespace affordbench::metrics {
namespace {

namespace fs = std::filesystem;
constexpr int kShards = 4;
// Poses (trials) per object: 64, or a benchmark's second argument (the streaming merge's cost has
// a part per object).
int kPosesPerObject = 64;

void WriteShard(const std::string& path, int index, int trials) {
  ResultsStore store(path);
  RunInfo info;
  info.name = "merge-bench";
  info.scenario = "bench.yaml";
  info.scenario_hash = "s";
  info.checkpoint_hash = "c";
  info.protocol = "p";
  const int64_t run = store.OpenRun(info);
  const int objects = trials / kPosesPerObject;
  store.PutRunShard(run, {"static", index, kShards, static_cast<int64_t>(objects * kShards)});
  RunReplayInfo replay;
  replay.performance_json = "{}";
  store.PutRunReplay(run, replay);
  std::vector<TrialRecord> batch;
  for (int o = 0; o < objects; ++o) {
    const std::string id = "obj_" + std::to_string(index) + "_" + std::to_string(o);
    ObjectCheckRecord check;
    check.object_id = id;
    store.PutObjectCheck(run, check);
    ObjectCloudRecord cloud{id, "mug",
                            std::vector<Eigen::Vector3f>(2048, Eigen::Vector3f(1, 2, 3))};
    store.PutObjectCloud(run, cloud);
    AffordanceMapRecord map;
    map.object_id = id;
    map.text = "grasp";
    map.predicted.assign(2048, 1);
    map.scores.assign(2048, 0.5f);
    map.predicted_poses.assign(kPosesPerObject, Pose7{0, 0, 0, 1, 0, 0, 0});
    store.PutAffordanceMap(run, map);
    for (int i = 0; i < kPosesPerObject; ++i) {
      TrialRecord t;
      t.key = {run, id, "grasp", i};
      t.category = "mug";
      t.X_OG = {0, 0, 0, 1, 0.001 * i, 0, 0.1};
      t.outcome = "success";
      for (int k = 0; k < 13; ++k) {
        ContactRecord c;
        c.pad = k % 2;
        c.p_O = Eigen::Vector3d(0.001 * k, 0.002, 0.003);
        c.n_O = Eigen::Vector3d(1, 0, 0);
        c.impulse = 0.1 * k;
        t.contacts_after_close.push_back(c);
        t.contacts_final.push_back(c);
      }
      t.steps = 2000;
      t.input_digest = "i";
      t.output_digest = TrialOutputDigest(t);
      batch.push_back(std::move(t));
    }
    store.PutShardObjectDone(run, id, kPosesPerObject);
  }
  store.InsertTrials(batch);
}

void BM_MergeShards(benchmark::State& state) {
  const int per_shard = static_cast<int>(state.range(0));
  const std::string dir = "/tmp/affordbench-merge-bench-" + std::to_string(getpid());
  fs::create_directories(dir);
  std::vector<std::string> shards;
  for (int k = 0; k < kShards; ++k) {
    shards.push_back(dir + "/s" + std::to_string(k) + ".sqlite");
    WriteShard(shards.back(), k, per_shard);
  }
  for (auto _ : state) {
    fs::remove(dir + "/out.sqlite");
    const MergeResult r = MergeShardStores(shards, dir + "/out.sqlite");
    benchmark::DoNotOptimize(r.trials);
  }
  const double trials = static_cast<double>(per_shard) * kShards;
  state.counters["trials"] = trials;
  state.counters["per_trial_us"] =
      benchmark::Counter(trials * state.iterations() * 1e-6,
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["out_MB"] = static_cast<double>(fs::file_size(dir + "/out.sqlite")) / 1e6;
  fs::remove_all(dir);
}
BENCHMARK(BM_MergeShards)->Arg(1024)->Arg(8192)->Unit(benchmark::kMillisecond)->Iterations(2);

double ThreadCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

// Each shard's objects packed as its rank packs them (one object at a time).
std::vector<std::string> PackAll(const std::vector<std::string>& shards, int per_shard) {
  std::vector<std::string> packs;
  for (int k = 0; k < static_cast<int>(shards.size()); ++k) {
    ResultsStore store(shards[k]);
    const int64_t run = store.FindRun("").id;
    for (int o = 0; o < per_shard / kPosesPerObject; ++o) {
      packs.push_back(
          store.ExportObjects(run, {"obj_" + std::to_string(k) + "_" + std::to_string(o)}));
    }
  }
  return packs;
}

std::vector<std::string> WriteShards(const std::string& dir, int per_shard) {
  fs::create_directories(dir);
  std::vector<std::string> shards;
  for (int k = 0; k < kShards; ++k) {
    shards.push_back(dir + "/s" + std::to_string(k) + ".sqlite");
    WriteShard(shards.back(), k, per_shard);
  }
  return shards;
}

void BM_PackObjects(benchmark::State& state) {
  const int per_shard = static_cast<int>(state.range(0));
  const std::string dir = "/tmp/affordbench-pack-bench-" + std::to_string(getpid());
  const std::vector<std::string> shards = WriteShards(dir, per_shard);
  double bytes = 0;
  for (auto _ : state) {
    const std::vector<std::string> packs = PackAll(shards, per_shard);
    bytes = 0;
    for (const std::string& p : packs) bytes += static_cast<double>(p.size());
  }
  const double trials = static_cast<double>(per_shard) * kShards;
  state.counters["per_trial_us"] =
      benchmark::Counter(trials * state.iterations() * 1e-6,
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["pack_kB_per_object"] = bytes / 1e3 / (trials / kPosesPerObject);
  fs::remove_all(dir);
}
BENCHMARK(BM_PackObjects)->Arg(8192)->Unit(benchmark::kMillisecond)->Iterations(2);

void BM_StreamMerge(benchmark::State& state) {
  const int per_shard = static_cast<int>(state.range(0));
  kPosesPerObject = static_cast<int>(state.range(1));
  const std::string dir = "/tmp/affordbench-stream-bench-" + std::to_string(getpid());
  const std::vector<std::string> shards = WriteShards(dir, per_shard);
  const std::vector<std::string> packs = PackAll(shards, per_shard);
  double add_cpu = 0, finish_wall = 0, finish_cpu = 0;
  for (auto _ : state) {
    fs::remove(dir + "/out.sqlite");
    StreamMerge merge(dir + "/out.sqlite");
    const double cpu0 = ThreadCpuSeconds();
    for (const std::string& p : packs) merge.AddPack(p);
    const double cpu1 = ThreadCpuSeconds();
    const auto wall1 = std::chrono::steady_clock::now();
    const MergeResult r = merge.Finish(shards);
    finish_wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - wall1).count();
    finish_cpu += ThreadCpuSeconds() - cpu1;
    add_cpu += cpu1 - cpu0;
    benchmark::DoNotOptimize(r.trials);
  }
  const double trials = static_cast<double>(per_shard) * kShards;
  const double n = static_cast<double>(state.iterations());
  state.counters["trials"] = trials;
  state.counters["add_cpu_us_per_trial"] = 1e6 * add_cpu / n / trials;
  state.counters["finish_ms"] = 1e3 * finish_wall / n;
  state.counters["finish_cpu_us_per_trial"] = 1e6 * finish_cpu / n / trials;
  fs::remove_all(dir);
  kPosesPerObject = 64;
}
BENCHMARK(BM_StreamMerge)
    ->Args({1024, 64})
    ->Args({8192, 64})
    ->Args({8192, 16})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(2);

// The same on a real shard (AFFORDBENCH_MERGE_BENCH_SHARD: a shard store, e.g. an MPI rank's
// DIR/shards/rank-0.sqlite; skipped without it): its objects packed one at a time and streamed.
void BM_StreamRealShard(benchmark::State& state) {
  const char* shard = std::getenv("AFFORDBENCH_MERGE_BENCH_SHARD");
  if (!shard || !*shard) {
    state.SkipWithError("set AFFORDBENCH_MERGE_BENCH_SHARD to a shard store");
    return;
  }
  const std::string dir = "/tmp/affordbench-real-stream-bench-" + std::to_string(getpid());
  fs::create_directories(dir);
  const std::string copy = dir + "/shard.sqlite";
  fs::copy_file(shard, copy);
  std::vector<std::string> packs;
  {
    ResultsStore store(copy);
    const int64_t run = store.FindRun("").id;
    for (const auto& [id, trials] : store.LoadShardObjectsDone(run)) {
      packs.push_back(store.ExportObjects(run, {id}));
    }
  }
  double add_cpu = 0, first_cpu = 0, trials = 0, bytes = 0;
  for (auto _ : state) {
    fs::remove(dir + "/out.sqlite");
    StreamMerge merge(dir + "/out.sqlite");
    const double cpu0 = ThreadCpuSeconds();
    merge.AddPack(packs[0]);
    const double cpu1 = ThreadCpuSeconds();
    for (size_t i = 1; i < packs.size(); ++i) merge.AddPack(packs[i]);
    first_cpu += cpu1 - cpu0;
    add_cpu += ThreadCpuSeconds() - cpu0;
    trials = static_cast<double>(merge.trials());
  }
  for (const std::string& p : packs) bytes += static_cast<double>(p.size());
  const double n = static_cast<double>(state.iterations());
  state.counters["objects"] = static_cast<double>(packs.size());
  state.counters["trials"] = trials;
  state.counters["add_cpu_us_per_trial"] = 1e6 * add_cpu / n / trials;
  state.counters["first_pack_ms"] = 1e3 * first_cpu / n;
  state.counters["pack_kB"] = bytes / 1e3 / static_cast<double>(packs.size());
  fs::remove_all(dir);
}
BENCHMARK(BM_StreamRealShard)->Unit(benchmark::kMillisecond)->Iterations(5);

}  // namespace
}  // namespace affordbench::metrics

BENCHMARK_MAIN();
