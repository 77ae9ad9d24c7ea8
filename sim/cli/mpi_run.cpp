// `mpirun -np N affordbench run SCENARIO --out DIR`: the only MPI code (README "Running on a
// cluster"). Rank 0 plans the scenario's objects and hands them out one at a time, on request
// (real scans differ 10x in cost); every rank, rank 0 included, runs the objects it gets through
// the runner's stages into its own shard store DIR/shards/rank-K.sqlite (marked as MPI shard K
// of N, each object marked done when its last trial is stored); when every rank has finished,
// rank 0 merges the shards into DIR/results.sqlite (metrics/merge.h) and writes the report. On
// one machine the merged run equals a single-process run for any N (same run digest): every
// object is built, detected and trialled exactly as in the whole run (its seeds derive from its
// id).
//
// Hand-out: a thread on rank 0 answers requests (MPI_Iprobe every 2 ms, so it costs no core);
// rank 0's own runner takes objects from the same queue without MPI. Only one thread of a
// process calls MPI at a time (MPI_THREAD_SERIALIZED).
//
// Faults: a killed rank leaves its shard with the objects it finished; mpirun then stops the
// job. `--resume` with the same N re-opens every shard: finished objects are not handed out
// again, an object a rank had started goes back to that rank (its stored maps and trials are
// kept, only the missing trials run), the rest are handed out as before.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <filesystem>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "affordbench/core/error.h"
#include "affordbench/metrics/store.h"
#include "affordbench/runner/runner.h"
#include "affordbench/sim/scenario.h"
#include "commands.h"

#ifdef AFFORDBENCH_HAVE_MPI
#include <mpi.h>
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

constexpr int kTagRequest = 1;   // worker -> 0: the next object, please
constexpr int kTagObject = 2;    // 0 -> worker: an object position, or -1: no more
constexpr int kTagFinished = 3;  // worker -> 0: my shard is complete and closed
constexpr int kTagExit = 4;      // 0 -> worker: the job's exit code (after the merge)

std::string ShardPath(const std::string& out_dir, int rank) {
  return out_dir + "/shards/rank-" + std::to_string(rank) + ".sqlite";
}

// Rank 0's queue: the objects still to hand out, and per rank the objects it had started before
// a kill (resume), which go back to it first.
struct WorkQueue {
  std::mutex mutex;
  std::deque<int> open;
  std::map<int, std::deque<int> > pinned;
  int Next(int rank) {
    std::lock_guard<std::mutex> lock(mutex);
    std::deque<int>& mine = pinned[rank];
    std::deque<int>& from = mine.empty() ? open : mine;
    if (from.empty()) return -1;
    const int position = from.front();
    from.pop_front();
    return position;
  }
};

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

// Waits for a message with `tag` from `source` without spinning (MPI's blocking receive
// busy-polls, which would take a core from the ranks still working).
void SleepUntilMessage(int source, int tag) {
  for (;;) {
    int flag = 0;
    MPI_Iprobe(source, tag, MPI_COMM_WORLD, &flag, MPI_STATUS_IGNORE);
    if (flag) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
}

void Broadcast(std::string& text) {
  int length = static_cast<int>(text.size());
  MPI_Bcast(&length, 1, MPI_INT, 0, MPI_COMM_WORLD);
  text.resize(static_cast<size_t>(length));
  MPI_Bcast(text.data(), length, MPI_CHAR, 0, MPI_COMM_WORLD);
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
  std::string agreed = rank == 0 ? problem : std::string();
  Broadcast(agreed);  // rank 0's message, if any, is the job's
  int failed = problem.empty() ? 0 : 1, any_failed = 0;
  MPI_Allreduce(&failed, &any_failed, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
  if (any_failed) {
    if (rank == 0 && failed) std::fprintf(stderr, "affordbench: error: %s\n", agreed.c_str());
    if (rank != 0 && failed && agreed.empty()) {  // this rank alone (another file system?)
      std::fprintf(stderr, "affordbench: error (rank %d): %s\n", rank, problem.c_str());
    }
    MPI_Finalize();
    return kExitBadInput;
  }

  // 2. Every rank runs the objects it is handed into its shard.
  int threads = request.threads;
  if (threads < 0) {  // the machine's cores over its ranks
    const char* local = std::getenv("OMPI_COMM_WORLD_LOCAL_SIZE");
    const int ranks_here = local ? std::max(1, std::atoi(local)) : 1;
    threads = std::max(1, static_cast<int>(std::thread::hardware_concurrency()) / ranks_here);
  }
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
  std::thread dispatcher;
  if (rank == 0) {
    options.next_object = [&queue] { return queue.Next(0); };
    dispatcher = std::thread([&queue, size] {
      int finished = 0;
      while (finished < size - 1) {
        int flag = 0;
        MPI_Status status;
        MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, &status);
        if (!flag) {
          std::this_thread::sleep_for(std::chrono::milliseconds(2));
          continue;
        }
        int message = 0;
        MPI_Recv(&message, 1, MPI_INT, status.MPI_SOURCE, status.MPI_TAG, MPI_COMM_WORLD,
                 MPI_STATUS_IGNORE);
        if (status.MPI_TAG == kTagFinished) {
          ++finished;
        } else if (status.MPI_TAG == kTagRequest) {
          int position = queue.Next(status.MPI_SOURCE);
          MPI_Send(&position, 1, MPI_INT, status.MPI_SOURCE, kTagObject, MPI_COMM_WORLD);
        }
      }
    });
  } else {
    options.next_object = [] {
      int request_message = 0, position = -1;
      MPI_Send(&request_message, 1, MPI_INT, 0, kTagRequest, MPI_COMM_WORLD);
      SleepUntilMessage(0, kTagObject);
      MPI_Recv(&position, 1, MPI_INT, 0, kTagObject, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
      return position;
    };
  }
  try {
    fs::create_directories(out_dir + "/shards");
    const runner::RunSummary summary = runner::RunScenario(scenario, options);
    if (rank != 0) {
      int done = 0;
      MPI_Send(&done, 1, MPI_INT, 0, kTagFinished, MPI_COMM_WORLD);
      SleepUntilMessage(0, kTagExit);
      int exit_code = 0;
      MPI_Recv(&exit_code, 1, MPI_INT, 0, kTagExit, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
      MPI_Finalize();
      return exit_code;
    }
    dispatcher.join();
    if (!request.quiet) {
      std::printf("rank 0: %ld objects, %ld trials run now (%.1f trials/s)\n", summary.objects,
                  summary.trials_run_now, summary.trials_per_s);
    }
    // 3. Rank 0 merges every rank's shard and writes the report.
    std::vector<std::string> stores;
    for (int r = 0; r < size; ++r) stores.push_back(ShardPath(out_dir, r));
    int exit_code = kExitOk;
    try {
      MergeAndReport(stores, out_dir, /*replace=*/true, !request.no_report && scenario.report);
      std::printf("MPI job: %d ranks, shards in %s/shards/\n", size, out_dir.c_str());
    } catch (const InputError& e) {
      std::fprintf(stderr, "affordbench: error: %s\n", e.what());
      exit_code = kExitBadInput;
    }
    for (int r = 1; r < size; ++r) MPI_Send(&exit_code, 1, MPI_INT, r, kTagExit, MPI_COMM_WORLD);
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
