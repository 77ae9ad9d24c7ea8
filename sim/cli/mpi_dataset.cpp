// `mpirun -np N affordbench dataset build --out DIR ...` (README "Running on a cluster",
// sim/src/dataset/README.md "Running"): the build's steps (dataset_build_steps.h) spread over
// ranks with the hand-out of `run` (mpi_work.h). The folder is the one a single-process build
// writes, byte for byte: each object's files depend only on its plan entry and the options, and
// rank 0 writes the manifest from every object's summary in plan order.
//
//   0. Every rank reads the command line's files; rank 0 plans. Bad input: one message, exit 2
//      on every rank, nothing written.
//   1. The meshes are handed out one at a time, as ranks ask; each rank loads and checks its
//      meshes and keeps them, and sends rank 0 their hashes and warnings. Rank 0 prints the
//      warnings in mesh order, refuses with --strict or on a mesh that does not load (one
//      message, exit 2 everywhere, nothing written), creates DIR and sends every rank the
//      hashes.
//   2. The objects are handed out one at a time, a mesh object first to the rank that loaded
//      it (a rank with nothing left takes another rank's, loading that mesh again); each rank
//      builds its objects and writes their files (atomically, as the single-process build) and
//      sends rank 0 each object's summary. An object that fails stops the hand-out; rank 0
//      prints its message and every rank exits 2 (bad input) or 3.
//   3. Rank 0 writes manifest.json and prints the build's counts.
// No rank writes what another does; DIR must be on a file system every rank sees. Like the
// single-process build, a killed build leaves whole object files and no manifest; building
// again writes the same files.
#include "mpi_dataset.h"

#include <atomic>
#include <chrono>
#include <cstdio>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>
#include <vector>

#include "affordbench/core/error.h"
#include "affordbench/core/files.h"
#include "affordbench/core/progress.h"
#include "affordbench/sim/dataset_build_steps.h"
#include "affordbench/sim/gripper.h"
#include "commands.h"

#ifdef AFFORDBENCH_HAVE_MPI
#include "mpi_work.h"
#endif

namespace affordbench::cli {

#ifndef AFFORDBENCH_HAVE_MPI

int RunMpiDatasetBuild(const MpiDatasetRequest&) {
  throw InputError("mpirun", "", "this affordbench was built without MPI");
}

#else

namespace {

// A failure of one item, as rank 0 reports it: exit 2 for bad input, 3 otherwise.
struct Failure {
  std::string message;
  int code = 0;
  void Set(const std::string& m, int c) {
    if (code == 0) {
      message = m;
      code = c;
    }
  }
};

// Runs `work(item)` on `threads` threads of this rank for every item the phase hands it: on
// rank 0 from `queue`, on the others from rank 0 by `client`. A thread stops at the first item
// that throws (`failed` is then set for this rank's threads). Rank 0 also runs `dispatcher`
// until every rank has finished the phase.
template <typename Work>
void RunPhase(int rank, int size, int threads, mpi::WorkQueue& queue, mpi::WorkClient& client,
              const mpi::Dispatcher::ResultFn& on_result, Work work) {
  std::unique_ptr<mpi::Dispatcher> dispatcher;
  if (rank == 0) dispatcher = std::make_unique<mpi::Dispatcher>(queue, size, on_result);
  std::atomic<bool> failed{false};
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) {
    pool.emplace_back([&] {
      while (!failed) {
        const int item = rank == 0 ? queue.Next(0) : client.Next();
        if (item < 0) return;
        if (!work(item)) failed = true;
      }
    });
  }
  for (std::thread& t : pool) t.join();
  if (rank == 0) {
    dispatcher->Join();
  } else {
    client.Finish();
  }
}

}  // namespace

int RunMpiDatasetBuild(const MpiDatasetRequest& request) {
  int provided = 0;
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_SERIALIZED, &provided);
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  const auto start = std::chrono::steady_clock::now();

  // 0. Read and plan.
  DatasetBuildOptions options;
  std::vector<PlannedObject> plan;
  std::shared_ptr<const GripperModel> gripper;
  std::string problem;
  try {
    if (provided < MPI_THREAD_SERIALIZED) {
      throw InputError("mpirun", "", "the MPI library does not allow calls from two threads");
    }
    options = request.options();
    CheckDatasetOptions(options);
    plan = PlanDataset(options);
    gripper = GripperModel::Load(GripperModel::DefaultUrdfPath());
  } catch (const InputError& e) {
    problem = e.what();
  }
  if (mpi::AnyFailed(rank, problem)) {
    MPI_Finalize();
    return kExitBadInput;
  }
  const int threads = mpi::ThreadsPerRank(options.threads);
  const bool progress = rank == 0 && options.progress;
  mpi::WorkClient client;
  Failure failure;   // rank 0's view of the job
  std::mutex mutex;  // rank 0: failure, results; every rank: its loaded meshes

  // 1. Meshes: loaded and checked where they are handed out.
  const int n_meshes = static_cast<int>(options.meshes.size());
  std::map<int, std::shared_ptr<LoadedDatasetMesh> > loaded;  // this rank's
  std::vector<std::string> hashes(n_meshes);
  std::vector<MeshCheckReport> reports(n_meshes);
  std::vector<int> loader(n_meshes, 0);
  std::map<int, Failure> load_failures;  // by mesh index: the first in mesh order is reported
  {
    mpi::WorkQueue queue;
    for (int k = 0; k < n_meshes; ++k) queue.open.push_back(k);
    ProgressBar bar("load meshes", options.meshes.size(), "meshes", progress && n_meshes > 0);
    auto record = [&](int source, const nlohmann::json& r) {  // rank 0, under `mutex`
      const int k = r.at("mesh");
      if (r.contains("error")) {
        load_failures[k].Set(r.at("error"), r.at("code"));
        queue.Stop();
        return;
      }
      hashes[k] = r.at("hash");
      reports[k].warnings = r.at("warnings").get<std::vector<std::string> >();
      reports[k].strict_error = r.at("strict_error");
      loader[k] = source;
      bar.Advance();
    };
    RunPhase(
        rank, size, threads, queue, client,
        [&](int source, const std::string& text) {
          std::lock_guard<std::mutex> lock(mutex);
          record(source, nlohmann::json::parse(text));
        },
        [&](int k) {
          nlohmann::json r{{"mesh", k}};
          bool ok = true;
          try {
            auto mesh = std::make_shared<LoadedDatasetMesh>(LoadDatasetMesh(options.meshes[k]));
            const MeshCheckReport report = SummarizeMeshCheck(mesh->object.check, options);
            r["hash"] = mesh->hash;
            r["warnings"] = report.warnings;
            r["strict_error"] = report.strict_error;
            std::lock_guard<std::mutex> lock(mutex);
            loaded[k] = std::move(mesh);
          } catch (const InputError& e) {
            r["error"] = e.what();
            r["code"] = kExitBadInput;
            ok = false;
          } catch (const std::exception& e) {
            r["error"] = options.meshes[k].path + ": " + e.what();
            r["code"] = 3;
            ok = false;
          }
          if (rank == 0) {
            std::lock_guard<std::mutex> lock(mutex);
            record(0, r);
          } else {
            client.SendResult(r.dump());
          }
          return ok;
        });
    bar.Finish();
  }
  // Rank 0 decides, as the single-process build would: a mesh that does not load, else the
  // warnings and --strict; then DIR. Every rank learns the outcome and the hashes.
  std::string verdict;
  int verdict_code = 0;
  if (rank == 0) {
    try {
      if (!load_failures.empty()) {
        failure = load_failures.begin()->second;
      } else {
        ReportMeshChecks(reports);
        CreateDirectories(options.out_dir, "--out");
        CreateDirectories(options.out_dir + "/objects", "--out");
      }
    } catch (const InputError& e) {
      failure.Set(e.what(), kExitBadInput);
    }
    verdict =
        nlohmann::json{{"code", failure.code}, {"message", failure.message}, {"hashes", hashes}}
            .dump();
  }
  mpi::Broadcast(verdict);
  {
    const nlohmann::json v = nlohmann::json::parse(verdict);
    verdict_code = v.at("code");
    hashes = v.at("hashes").get<std::vector<std::string> >();
  }
  if (verdict_code != 0) {
    if (rank == 0) {
      std::fprintf(stderr, "affordbench: %s: %s\n",
                   verdict_code == kExitBadInput ? "error" : "internal error",
                   failure.message.c_str());
    }
    MPI_Finalize();
    return verdict_code;
  }
  SetMeshHashes(plan, hashes);

  // 2. Objects: mesh objects first to the rank that loaded the mesh.
  std::vector<BuiltObjectFiles> done(plan.size());
  {
    mpi::WorkQueue queue;
    queue.steal = true;
    for (int i = 0; i < static_cast<int>(plan.size()); ++i) {
      if (plan[i].mesh >= 0) {
        queue.pinned[loader[plan[i].mesh]].push_back(i);
      } else {
        queue.open.push_back(i);
      }
    }
    ProgressBar bar("dataset build", plan.size(), "objects", progress);
    long total_poses = 0;
    auto record = [&](const nlohmann::json& r) {  // rank 0, under `mutex`
      if (r.contains("error")) {
        failure.Set(r.at("error"), r.at("code"));
        queue.Stop();
        return;
      }
      const int i = r.at("object");
      done[i] = BuiltObjectFilesFromJson(r.at("built").get<std::string>());
      total_poses += done[i].poses;
      bar.SetStatus("poses " + std::to_string(total_poses));
      bar.Advance();
    };
    RunPhase(
        rank, size, threads, queue, client,
        [&](int, const std::string& text) {
          std::lock_guard<std::mutex> lock(mutex);
          record(nlohmann::json::parse(text));
        },
        [&](int i) {
          nlohmann::json r{{"object", i}};
          bool ok = true;
          try {
            std::shared_ptr<LoadedDatasetMesh> mesh;
            const int k = plan[i].mesh;
            if (k >= 0) {
              {
                std::lock_guard<std::mutex> lock(mutex);
                if (loaded.count(k)) mesh = loaded[k];
              }
              if (!mesh) {  // another rank's mesh: this rank had nothing left
                mesh = std::make_shared<LoadedDatasetMesh>(LoadDatasetMesh(options.meshes[k]));
                std::lock_guard<std::mutex> lock(mutex);
                loaded[k] = mesh;
              }
            }
            const BuiltObjectFiles built = BuildAndWriteObject(
                plan[i], mesh ? &mesh->object.asset : nullptr, *gripper, options);
            r["built"] = BuiltObjectFilesToJson(built);
          } catch (const InputError& e) {
            r["error"] = e.what();
            r["code"] = kExitBadInput;
            ok = false;
          } catch (const std::exception& e) {
            r["error"] = plan[i].entry.id + ": " + e.what();
            r["code"] = 3;
            ok = false;
          }
          if (rank == 0) {
            std::lock_guard<std::mutex> lock(mutex);
            record(r);
          } else {
            client.SendResult(r.dump());
          }
          return ok;
        });
    bar.Finish();
  }

  // 3. The manifest, and every rank's exit code.
  if (rank != 0) {
    const int code = client.WaitExitCode();
    MPI_Finalize();
    return code;
  }
  int code = failure.code;
  if (code == 0) {
    try {
      DatasetBuildSummary s = WriteBuildManifest(options, plan, done);
      s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      std::fprintf(stderr,
                   "dataset build: %d objects (%d from meshes, %d rotated copies, %d partial "
                   "views), %ld candidates, %ld trials, %ld successes (%.1f%%), %ld verified "
                   "affordance-specific poses in %.1f s -> %s (MPI: %d ranks, %d threads each)\n",
                   s.objects, s.mesh_objects, s.rotated_copies, s.partial_views, s.candidates,
                   s.trials, s.successes, s.trials ? 100.0 * s.successes / s.trials : 0.0, s.poses,
                   s.seconds, options.out_dir.c_str(), size, threads);
    } catch (const InputError& e) {
      failure.Set(e.what(), kExitBadInput);
      code = kExitBadInput;
    }
  }
  if (code != 0) {
    std::fprintf(stderr, "affordbench: %s: %s\n",
                 code == kExitBadInput ? "error" : "internal error", failure.message.c_str());
  }
  mpi::SendExitCode(code, size);
  MPI_Finalize();
  return code;
}

#endif  // AFFORDBENCH_HAVE_MPI

}  // namespace affordbench::cli
