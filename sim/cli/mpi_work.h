// The MPI hand-out shared by the jobs that run under mpirun (`run`: mpi_run.cpp, `dataset
// build`: mpi_dataset.cpp). Only included where AFFORDBENCH_HAVE_MPI is defined.
//
// Rank 0 plans a phase's items (object positions) into a WorkQueue; a Dispatcher thread on rank
// 0 answers the other ranks' requests one item at a time (MPI_Iprobe every 2 ms, so it costs no
// core) and passes on what they report (a result text per item); rank 0's own workers take items
// from the same queue without MPI. A phase ends when every other rank has said it is finished.
// Only one thread of a process calls MPI at a time (MPI_THREAD_SERIALIZED): on rank 0 the
// dispatcher while a phase runs, on the others a WorkClient's calls under one mutex.
#pragma once

#include <mpi.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <thread>

namespace affordbench::cli::mpi {

constexpr int kTagRequest = 1;   // worker -> 0: the next item, please (empty)
constexpr int kTagItem = 2;      // 0 -> worker: an item (int), or -1: no more
constexpr int kTagFinished = 3;  // worker -> 0: this rank is done with the phase (empty)
constexpr int kTagExit = 4;      // 0 -> worker: the job's exit code (int)
constexpr int kTagResult = 5;    // worker -> 0: what an item gave (text)
constexpr int kTagObject = 6;    // worker -> 0: a finished object's rows (`run`: an object pack)

// Waits for a message with `tag` from `source` without spinning (MPI's blocking receive
// busy-polls, which would take a core from the ranks still working).
inline void SleepUntilMessage(int source, int tag) {
  for (;;) {
    int flag = 0;
    MPI_Iprobe(source, tag, MPI_COMM_WORLD, &flag, MPI_STATUS_IGNORE);
    if (flag) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
}

// Worker threads per rank: `requested` when > 0, else the machine's cores over the ranks
// mpirun started on it.
inline int ThreadsPerRank(int requested) {
  if (requested > 0) return requested;
  const char* local = std::getenv("OMPI_COMM_WORLD_LOCAL_SIZE");
  const int ranks_here = local ? std::max(1, std::atoi(local)) : 1;
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()) / ranks_here);
}

// Rank 0's `text` on every rank.
inline void Broadcast(std::string& text) {
  int length = static_cast<int>(text.size());
  MPI_Bcast(&length, 1, MPI_INT, 0, MPI_COMM_WORLD);
  text.resize(static_cast<size_t>(length));
  MPI_Bcast(text.data(), length, MPI_CHAR, 0, MPI_COMM_WORLD);
}

// Whether any rank has a `problem` (bad input found before the work starts). If so, one message
// is printed: rank 0's (every rank read the same input), or a rank's own when rank 0 found none
// (another file system?). Collective.
inline bool AnyFailed(int rank, const std::string& problem) {
  std::string agreed = rank == 0 ? problem : std::string();
  Broadcast(agreed);
  int failed = problem.empty() ? 0 : 1, any_failed = 0;
  MPI_Allreduce(&failed, &any_failed, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
  if (!any_failed) return false;
  if (rank == 0 && failed) std::fprintf(stderr, "affordbench: error: %s\n", agreed.c_str());
  if (rank != 0 && failed && agreed.empty()) {
    std::fprintf(stderr, "affordbench: error (rank %d): %s\n", rank, problem.c_str());
  }
  return true;
}

// Rank 0's queue: the items still to hand out, and per rank the items that go to it first
// (`pinned`: what it had started before a kill, or a mesh it has already loaded). With `steal`,
// a rank that has nothing of its own and finds `open` empty takes the last pinned item of the
// rank with the most left; without, pinned items stay with their rank. Stop() empties it.
struct WorkQueue {
  std::mutex mutex;
  std::deque<int> open;
  std::map<int, std::deque<int> > pinned;
  bool steal = false;
  int Next(int rank) {
    std::lock_guard<std::mutex> lock(mutex);
    std::deque<int>& mine = pinned[rank];
    if (!mine.empty()) return Pop(mine, true);
    if (!open.empty()) return Pop(open, true);
    if (!steal) return -1;
    std::deque<int>* longest = nullptr;
    for (auto& [other, items] : pinned) {
      if (!items.empty() && (!longest || items.size() > longest->size())) longest = &items;
    }
    return longest ? Pop(*longest, false) : -1;
  }
  void Stop() {
    std::lock_guard<std::mutex> lock(mutex);
    open.clear();
    pinned.clear();
  }

 private:
  static int Pop(std::deque<int>& from, bool front) {
    const int item = front ? from.front() : from.back();
    if (front) {
      from.pop_front();
    } else {
      from.pop_back();
    }
    return item;
  }
};

// Rank 0's answering thread for one phase: hands out items from `queue` as the other ranks ask,
// passes each result text to `on_result(source rank, text)` and each object pack to
// `on_object(source rank, bytes)` (both on this thread), and ends when all `size - 1` other ranks
// have finished. A rank's messages arrive in the order it sent them (MPI's non-overtaking rule),
// so its packs all arrive before its kTagFinished.
class Dispatcher {
 public:
  using ResultFn = std::function<void(int source, const std::string& text)>;
  Dispatcher(WorkQueue& queue, int size, ResultFn on_result = {}, ResultFn on_object = {})
      : thread_([&queue, size, on_result = std::move(on_result), on_object = std::move(on_object)] {
          int finished = 0;
          std::string text;
          while (finished < size - 1) {
            int flag = 0;
            MPI_Status status;
            MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, &status);
            if (!flag) {
              std::this_thread::sleep_for(std::chrono::milliseconds(2));
              continue;
            }
            int length = 0;
            MPI_Get_count(&status, MPI_CHAR, &length);
            text.resize(static_cast<size_t>(std::max(length, 0)));
            MPI_Recv(text.data(), length, MPI_CHAR, status.MPI_SOURCE, status.MPI_TAG,
                     MPI_COMM_WORLD, MPI_STATUS_IGNORE);
            if (status.MPI_TAG == kTagFinished) {
              ++finished;
            } else if (status.MPI_TAG == kTagRequest) {
              int item = queue.Next(status.MPI_SOURCE);
              MPI_Send(&item, 1, MPI_INT, status.MPI_SOURCE, kTagItem, MPI_COMM_WORLD);
            } else if (status.MPI_TAG == kTagResult && on_result) {
              on_result(status.MPI_SOURCE, text);
            } else if (status.MPI_TAG == kTagObject && on_object) {
              on_object(status.MPI_SOURCE, text);
            }
          }
        }) {}
  void Join() {
    if (thread_.joinable()) thread_.join();
  }
  ~Dispatcher() { Join(); }

 private:
  std::thread thread_;
};

// A rank other than 0 asking for items and reporting results; thread-safe.
class WorkClient {
 public:
  int Next() {
    std::lock_guard<std::mutex> lock(mutex_);
    int item = -1;
    MPI_Send(nullptr, 0, MPI_CHAR, 0, kTagRequest, MPI_COMM_WORLD);
    SleepUntilMessage(0, kTagItem);
    MPI_Recv(&item, 1, MPI_INT, 0, kTagItem, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    return item;
  }
  void SendResult(const std::string& text) { Send(text, kTagResult); }
  // A finished object's pack (blocks until rank 0's dispatcher has taken it, for large packs).
  void SendObject(const std::string& bytes) { Send(bytes, kTagObject); }
  // This rank is done with the phase (once, after all its threads are).
  void Finish() {
    std::lock_guard<std::mutex> lock(mutex_);
    MPI_Send(nullptr, 0, MPI_CHAR, 0, kTagFinished, MPI_COMM_WORLD);
  }
  // The job's exit code, once rank 0 has finished (SendExitCode).
  int WaitExitCode() {
    std::lock_guard<std::mutex> lock(mutex_);
    SleepUntilMessage(0, kTagExit);
    int code = 0;
    MPI_Recv(&code, 1, MPI_INT, 0, kTagExit, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    return code;
  }

 private:
  void Send(const std::string& bytes, int tag) {
    std::lock_guard<std::mutex> lock(mutex_);
    MPI_Send(bytes.data(), static_cast<int>(bytes.size()), MPI_CHAR, 0, tag, MPI_COMM_WORLD);
  }
  std::mutex mutex_;
};

// Rank 0: the job's exit code to every other rank.
inline void SendExitCode(int code, int size) {
  for (int r = 1; r < size; ++r) MPI_Send(&code, 1, MPI_INT, r, kTagExit, MPI_COMM_WORLD);
}

}  // namespace affordbench::cli::mpi
