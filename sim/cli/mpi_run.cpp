// `mpirun -np N affordbench run SCENARIO --out DIR`: the only MPI code (README "Running on a
// cluster"). Rank 0 plans the scenario's objects and hands them out one at a time, on request
// (real scans differ 10x in cost); every rank, rank 0 included, runs the objects it gets through
// the runner's stages into its own shard store DIR/shards/rank-K.sqlite (marked as MPI shard K
// of N, each object marked done when its last trial is stored) and, as it finishes each object,
// packs that object's rows (ResultsStore::ExportObjects, an SQLite image) and sends them to rank
// 0, whose merger thread copies them at once into the partial DIR/results.sqlite (the streaming
// merge, metrics/merge.h StreamMerge); when every rank has finished, rank 0 copies what did not
// arrive (objects stored before a --resume) from the shards, checks them as `merge` does, writes
// the digest, renames the output into place and writes the report. Rank 0 never reads a shard
// another rank is still writing (SQLite's WAL is unsafe over a network file system): only packs
// until every rank has finished. `--merge-at-end` merges everything after the run instead. On
// one machine the merged run equals a single-process run for any N (same run digest): every
// object is built, detected and trialled exactly as in the whole run (its seeds derive from its
// id).
//
// Hand-out (mpi_work.h, shared with `dataset build`): a thread on rank 0 answers requests
// (MPI_Iprobe every 2 ms, so it costs no core); rank 0's own runner takes objects from the same
// queue without MPI. Only one thread of a process calls MPI at a time (MPI_THREAD_SERIALIZED).
//
// Faults: a killed rank leaves its shard with the objects it finished; mpirun then stops the
// job. `--resume` with the same N re-opens every shard: finished objects are not handed out
// again, an object a rank had started goes back to that rank (its stored maps and trials are
// kept, only the missing trials run), the rest are handed out as before.
#include <time.h>
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "affordbench/core/error.h"
#include "affordbench/metrics/merge.h"
#include "affordbench/metrics/store.h"
#include "affordbench/runner/runner.h"
#include "affordbench/sim/scenario.h"
#include "commands.h"

#ifdef AFFORDBENCH_HAVE_MPI
#include "mpi_work.h"
#endif

namespace affordbench::cli {

int MpiLaunchSize() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE"}) {
    const char* value = std::getenv(name);
    if (value && *value) return std::atoi(value);
  }
  return 0;
}

#ifndef AFFORDBENCH_HAVE_MPI

bool MpiBuilt() { return false; }
int RunMpiJob(const MpiRunRequest&) {
  throw InputError("mpirun", "", "this affordbench was built without MPI");
}

#else

bool MpiBuilt() { return true; }

namespace {

namespace fs = std::filesystem;

using mpi::WorkQueue;

double ThreadCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Rank 0's streaming merge: object packs queue up (from the dispatcher: the other ranks'
// objects; from rank 0's runner: its own) and one thread copies each into the partial output as
// it comes (no MPI here). The first error stops the merging (later packs are dropped); the job
// then reports it and exits 2, the partial output removed.
class Merger {
 public:
  explicit Merger(const std::string& out_path) : merge_(out_path), thread_([this] { Loop(); }) {}
  ~Merger() { Drain(); }
  void Add(std::string pack) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      queue_.push_back(std::move(pack));
    }
    wake_.notify_one();
  }
  // Waits until every pack added so far is merged, and stops the thread.
  void Drain() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      closing_ = true;
    }
    wake_.notify_one();
    if (thread_.joinable()) thread_.join();
  }
  int64_t MergedObjects() {  // so far
    std::lock_guard<std::mutex> lock(mutex_);
    return merged_objects_;
  }
  // After Drain:
  metrics::StreamMerge& merge() { return merge_; }
  const std::string& error() const { return error_; }
  // The merger thread's CPU time in AddPack: the first pack's (it creates the output store) and
  // the others', with their trials.
  double first_cpu_s() const { return first_cpu_s_; }
  double cpu_s() const { return cpu_s_; }
  int64_t trials_after_first() const { return trials_after_first_; }

 private:
  void Loop() {
    for (;;) {
      std::string pack;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        wake_.wait(lock, [this] { return closing_ || !queue_.empty(); });
        if (queue_.empty()) return;
        pack = std::move(queue_.front());
        queue_.pop_front();
      }
      if (!error_.empty()) continue;
      const double cpu = ThreadCpuSeconds();
      const int64_t trials = merge_.trials();
      try {
        merge_.AddPack(pack);
      } catch (const std::exception& e) {
        error_ = e.what();
      }
      if (trials == 0 && first_cpu_s_ == 0) {
        first_cpu_s_ = ThreadCpuSeconds() - cpu;
      } else {
        cpu_s_ += ThreadCpuSeconds() - cpu;
        trials_after_first_ += merge_.trials() - trials;
      }
      std::lock_guard<std::mutex> lock(mutex_);
      merged_objects_ = merge_.objects();
    }
  }

  metrics::StreamMerge merge_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<std::string> queue_;
  bool closing_ = false;
  int64_t merged_objects_ = 0;
  std::string error_;
  double first_cpu_s_ = 0, cpu_s_ = 0;
  int64_t trials_after_first_ = 0;
  std::thread thread_;  // last: starts once the rest is constructed
};

std::string ShardPath(const std::string& out_dir, int rank) {
  return out_dir + "/shards/rank-" + std::to_string(rank) + ".sqlite";
}

// What rank 0 checks before any rank starts (so that bad input stops every rank with one
// message and exit 2, nothing written): the scenario, an existing job without --resume, a
// resume with another rank count. Fills the queue.
void PlanJob(const MpiRunRequest& request, const Scenario& scenario, const std::string& out_dir,
             int size, WorkQueue& queue) {
  const std::vector<std::string> ids = runner::PlanObjectIds(scenario);
  std::map<std::string, int> position;
  for (int p = 0; p < static_cast<int>(ids.size()); ++p) position[ids[p]] = p;
  std::set<int> taken;
  const std::string shards_dir = out_dir + "/shards";
  std::error_code error;
  if (fs::is_directory(shards_dir, error)) {
    for (const auto& entry : fs::directory_iterator(shards_dir)) {
      const std::string name = entry.path().filename().string();
      if (name.rfind("rank-", 0) != 0 || entry.path().extension() != ".sqlite") continue;
      const std::string path = entry.path().string();
      if (!request.resume) {
        throw InputError(path, "",
                         "an MPI job already wrote this shard; pass --resume to continue it, or "
                         "--out to write elsewhere");
      }
      if (metrics::ResultsStore::IsBlank(path)) continue;
      metrics::ResultsStore store(path, metrics::ResultsStore::Mode::kReadOnly);
      const std::vector<metrics::StoredRun> runs = store.Runs();
      if (runs.empty()) continue;
      const auto shard = store.LoadRunShard(runs[0].id);
      if (runs.size() != 1 || !shard || shard->scheme != "mpi") {
        throw InputError(path, "run_shard", "is not a shard of an MPI job");
      }
      if (shard->count != size) {
        throw InputError(path, "run_shard",
                         "was written by a job of " + std::to_string(shard->count) +
                             " ranks; resume it with mpirun -np " + std::to_string(shard->count));
      }
      const auto done = store.LoadShardObjectsDone(runs[0].id);
      for (const auto& [id, trials] : done) {
        if (position.count(id)) taken.insert(position[id]);
      }
      for (const auto& check : store.LoadObjectChecks(runs[0].id)) {
        if (done.count(check.object_id) || !position.count(check.object_id)) continue;
        queue.pinned[shard->index].push_back(position[check.object_id]);
        taken.insert(position[check.object_id]);
      }
    }
  }
  const std::string merged = out_dir + "/results.sqlite";
  if (request.resume && fs::is_directory(out_dir, error)) {  // a merge killed with the job
    for (const auto& entry : fs::directory_iterator(out_dir)) {
      if (entry.path().filename().string().rfind("results.sqlite.partial-", 0) == 0) {
        fs::remove(entry.path(), error);
      }
    }
  }
  if (!request.resume && fs::exists(merged)) {
    throw InputError(merged, "",
                     "already exists; pass --resume to continue the job, or --out to write "
                     "elsewhere");
  }
  for (int p = 0; p < static_cast<int>(ids.size()); ++p) {
    if (!taken.count(p)) queue.open.push_back(p);
  }
}

}  // namespace

int RunMpiJob(const MpiRunRequest& request) {
  int provided = 0;
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_SERIALIZED, &provided);
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);

  // 1. Plan (rank 0) and agree: one error message, every rank exits 2.
  WorkQueue queue;
  Scenario scenario;
  std::string out_dir, problem;
  try {
    scenario = LoadScenario(request.scenario);
    out_dir = request.out.empty() ? scenario.out_dir : request.out;
    if (provided < MPI_THREAD_SERIALIZED) {
      throw InputError("mpirun", "", "the MPI library does not allow calls from two threads");
    }
    if (rank == 0) PlanJob(request, scenario, out_dir, size, queue);
  } catch (const InputError& e) {
    problem = e.what();
  }
  if (mpi::AnyFailed(rank, problem)) {
    MPI_Finalize();
    return kExitBadInput;
  }

  // 2. Every rank runs the objects it is handed into its shard.
  const int threads = mpi::ThreadsPerRank(request.threads);
  runner::RunOptions options;
  options.out_dir = out_dir;
  options.store_path = ShardPath(out_dir, rank);
  options.threads = threads;
  options.resume = request.resume;
  options.progress = rank == 0 && !request.quiet;
  options.report = false;
  metrics::ShardInfo shard;
  shard.scheme = "mpi";
  shard.index = rank;
  shard.count = size;
  shard.plan_objects = static_cast<int64_t>(runner::PlanObjectIds(scenario).size());
  options.shard = shard;
  std::unique_ptr<Merger> merger;  // rank 0, streaming (outlives the dispatcher that feeds it)
  std::unique_ptr<mpi::Dispatcher> dispatcher;
  mpi::WorkClient client;
  const bool stream = !request.merge_at_end;
  int64_t packs = 0;
  double pack_cpu_s = 0;  // this rank's CPU time packing its objects
  auto pack = [&](const metrics::ResultsStore& store, int64_t run_id,
                  const std::vector<std::string>& ids) {
    const double cpu = ThreadCpuSeconds();
    std::string bytes = store.ExportObjects(run_id, ids);
    pack_cpu_s += ThreadCpuSeconds() - cpu;
    ++packs;
    if (rank == 0) {
      merger->Add(std::move(bytes));
    } else {
      client.SendObject(bytes);
    }
  };
  if (stream) options.on_objects_done = pack;
  try {
    if (rank == 0) {
      options.next_object = [&queue] { return queue.Next(0); };
      if (stream) {
        merger = std::make_unique<Merger>(out_dir + "/results.sqlite");
        dispatcher = std::make_unique<mpi::Dispatcher>(
            queue, size, mpi::Dispatcher::ResultFn{},
            [&merger](int, const std::string& bytes) { merger->Add(bytes); });
      } else {
        dispatcher = std::make_unique<mpi::Dispatcher>(queue, size);
      }
    } else {
      options.next_object = [&client] { return client.Next(); };
    }
    fs::create_directories(out_dir + "/shards");
    const runner::RunSummary summary = runner::RunScenario(scenario, options);
    if (rank != 0) {
      if (stream && !request.quiet && packs > 0) {
        std::printf("rank %d: %ld objects packed for the streaming merge (%.1f ms CPU each)\n",
                    rank, static_cast<long>(packs), 1e3 * pack_cpu_s / packs);
      }
      client.Finish();
      const int exit_code = client.WaitExitCode();
      MPI_Finalize();
      return exit_code;
    }
    dispatcher->Join();  // every other rank has finished: the merge's tail starts here
    const auto tail_start = std::chrono::steady_clock::now();
    const int64_t merged_before_end = merger ? merger->MergedObjects() : 0;
    if (!request.quiet) {
      std::printf("rank 0: %ld objects, %ld trials run now (%.1f trials/s)\n", summary.objects,
                  summary.trials_run_now, summary.trials_per_s);
    }
    // 3. Rank 0 merges what is left (every rank's shard without streaming) and writes the report.
    std::vector<std::string> stores;
    for (int r = 0; r < size; ++r) stores.push_back(ShardPath(out_dir, r));
    int exit_code = kExitOk;
    try {
      if (merger) {
        merger->Drain();
        if (!merger->error().empty()) {
          throw InputError(out_dir + "/results.sqlite", "", "streaming merge: " + merger->error());
        }
      }
      const double drain_s = SecondsSince(tail_start);
      const double finish_s =
          MergeAndReport(stores, out_dir, /*replace=*/true, !request.no_report && scenario.report,
                         merger ? &merger->merge() : nullptr);
      std::printf("MPI job: %d ranks, shards in %s/shards/\n", size, out_dir.c_str());
      if (merger) {
        const metrics::StreamMerge& m = merger->merge();
        std::printf(
            "streaming merge: %ld objects (%ld trials) merged while the run went (%ld before the "
            "last rank finished), %ld copied from the shards at the end; rank 0 merge CPU %.1f "
            "us per streamed trial after the first object (%.1f ms, creating the output)\n",
            static_cast<long>(m.objects()), static_cast<long>(m.trials()),
            static_cast<long>(merged_before_end), static_cast<long>(m.copied_at_end()),
            merger->trials_after_first() > 0
                ? 1e6 * merger->cpu_s() / static_cast<double>(merger->trials_after_first())
                : 0.0,
            1e3 * merger->first_cpu_s());
      }
      std::printf(
          "merge tail: %.3f s from the last rank's end to results.sqlite in place (%.3f s "
          "draining the streamed objects)\n",
          drain_s + finish_s, drain_s);
    } catch (const InputError& e) {
      std::fprintf(stderr, "affordbench: error: %s\n", e.what());
      exit_code = kExitBadInput;
    }
    mpi::SendExitCode(exit_code, size);
    MPI_Finalize();
    return exit_code;
  } catch (const std::exception& e) {
    // One rank failed mid-job: its shard keeps what it finished; stop the job (--resume goes on).
    const bool input = dynamic_cast<const InputError*>(&e) != nullptr;
    std::fprintf(stderr, "affordbench: %s (rank %d of %d): %s\n",
                 input ? "error" : "internal error", rank, size, e.what());
    std::fflush(stderr);
    MPI_Abort(MPI_COMM_WORLD, input ? kExitBadInput : 3);
    return input ? kExitBadInput : 3;
  }
}

#endif  // AFFORDBENCH_HAVE_MPI

}  // namespace affordbench::cli
