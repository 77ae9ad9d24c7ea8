// Helpers for CLI tests that run the `affordbench` binary as a user would: fork/exec without a
// shell (so empty and unicode arguments pass through unchanged), optional RLIMIT_FSIZE in the
// child, file checksums and folder snapshots (to prove "no partial output"), and the shared tiny
// world (dataset, trained tiny checkpoint, results store of a tiny run).
//
// The tiny world costs ~10 s of torch start-ups and training, and CTest runs every test in its
// own process, so it is built once per affordbench binary (keyed by the binary's path, size and
// mtime) into /tmp/affordbench-clitests-<key>/ under an flock, and only read by tests afterwards
// (tests that change a fixture copy it first).
#pragma once

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/file.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace affordbench::clitest {

namespace fs = std::filesystem;

inline std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

inline void WriteBytes(const std::string& path, const std::string& bytes) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream(path, std::ios::binary) << bytes;
}

// FNV-1a 64 of a file's bytes ("" hashes the empty file; a missing file hashes as 0).
inline uint64_t FileChecksum(const std::string& path) {
  if (!fs::exists(path)) return 0;
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : Slurp(path)) h = (h ^ c) * 1099511628211ull;
  return h;
}

inline bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// Every regular file under `dir` (relative path -> checksum + 1), and every folder (0), so that
// two snapshots differ if anything was created, removed or changed. Skipped: the `capture`
// folder (RunAffordbench's stdout/stderr) and SQLite's WAL sidecars (`-wal`, `-shm`), which any
// reader of a WAL store creates next to it without changing the store.
inline std::map<std::string, uint64_t> Snapshot(const std::string& dir) {
  std::map<std::string, uint64_t> files;
  if (!fs::exists(dir)) return files;
  for (const auto& entry : fs::recursive_directory_iterator(dir)) {
    const std::string rel = fs::relative(entry.path(), dir).string();
    if (rel == "capture" || rel.rfind("capture/", 0) == 0) continue;
    if (EndsWith(rel, ".sqlite-wal") || EndsWith(rel, ".sqlite-shm")) continue;
    files[rel] = entry.is_regular_file() ? FileChecksum(entry.path().string()) + 1 : 0;
  }
  return files;
}

inline std::string MakeTempDir(const std::string& tag) {
  std::string pattern = "/tmp/affordbench-" + tag + "-XXXXXX";
  std::vector<char> buffer(pattern.begin(), pattern.end());
  buffer.push_back('\0');
  const char* dir = mkdtemp(buffer.data());
  if (dir == nullptr) throw std::runtime_error("mkdtemp failed for " + pattern);
  return dir;
}

inline std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    // Progress bars redraw with '\r'; only the last redraw of a line counts.
    const size_t cr = line.find_last_of('\r');
    if (cr != std::string::npos) line = line.substr(cr + 1);
    if (!line.empty()) lines.push_back(line);
  }
  return lines;
}

struct Result {
  int exit_code = -1;   // -1 if the process did not exit normally
  int term_signal = 0;  // the signal that killed it, if any
  std::string out;
  std::string err;

  // The lines of stderr that are error messages (main() prints "affordbench: error: ...").
  std::vector<std::string> ErrorLines() const {
    std::vector<std::string> errors;
    for (const std::string& line : Lines(err)) {
      if (line.rfind("affordbench: error:", 0) == 0 ||
          line.rfind("affordbench: internal error:", 0) == 0) {
        errors.push_back(line);
      }
    }
    return errors;
  }
  std::string Describe() const {
    return "exit " + std::to_string(exit_code) +
           (term_signal ? " (killed by signal " + std::to_string(term_signal) + ")" : "") +
           "\nstderr:\n" + err + "\nstdout:\n" + out.substr(0, 2000);
  }
};

// Runs `command` through /bin/sh (so tests may write "exe args" as one string), capturing
// stdout and stderr in `scratch`.out / `scratch`.err.
inline Result RunShell(const std::string& command, const std::string& scratch) {
  const std::string full = command + " >" + scratch + ".out 2>" + scratch + ".err";
  const int status = std::system(full.c_str());
  Result r;
  if (WIFEXITED(status)) r.exit_code = WEXITSTATUS(status);
  if (WIFSIGNALED(status)) r.term_signal = WTERMSIG(status);
  r.out = Slurp(scratch + ".out");
  r.err = Slurp(scratch + ".err");
  return r;
}

struct RunLimits {
  long long max_file_bytes = -1;  // RLIMIT_FSIZE for the child (SIGXFSZ left at its default)
  std::string cwd;                // working folder of the child ("" = the test's)
};

// Runs `affordbench args...`; stdout and stderr go to files in `capture_dir`.
inline Result RunAffordbench(const std::vector<std::string>& args, const std::string& capture_dir,
                             const RunLimits& limits = {}) {
  if (getenv("AFFORDBENCH_HOME") == nullptr) setenv("AFFORDBENCH_HOME", AFFORDBENCH_SOURCE_DIR, 1);
  fs::create_directories(capture_dir);
  const std::string out_path = capture_dir + "/stdout.txt", err_path = capture_dir + "/stderr.txt";
  std::vector<std::string> storage = {AFFORDBENCH_EXE};
  storage.insert(storage.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& s : storage) argv.push_back(s.data());
  argv.push_back(nullptr);
  std::fflush(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {  // only async-signal-safe calls until exec
    const int in = open("/dev/null", O_RDONLY);
    const int out = open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int err = open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (in < 0 || out < 0 || err < 0) _exit(126);
    dup2(in, 0);
    dup2(out, 1);
    dup2(err, 2);
    struct sigaction dfl {};
    dfl.sa_handler = SIG_DFL;
    sigaction(SIGXFSZ, &dfl, nullptr);  // as in a user's shell: the binary must cope itself
    sigset_t none;
    sigemptyset(&none);
    sigprocmask(SIG_SETMASK, &none, nullptr);
    if (limits.max_file_bytes >= 0) {
      struct rlimit rl;
      rl.rlim_cur = rl.rlim_max = static_cast<rlim_t>(limits.max_file_bytes);
      if (setrlimit(RLIMIT_FSIZE, &rl) != 0) _exit(126);
    }
    if (!limits.cwd.empty() && chdir(limits.cwd.c_str()) != 0) _exit(126);
    execv(argv[0], argv.data());
    _exit(127);
  }
  Result r;
  int status = 0;
  if (pid < 0 || waitpid(pid, &status, 0) != pid) return r;
  if (WIFEXITED(status)) r.exit_code = WEXITSTATUS(status);
  if (WIFSIGNALED(status)) r.term_signal = WTERMSIG(status);
  r.out = Slurp(out_path);
  r.err = Slurp(err_path);
  return r;
}

// The tiny world every engine/report/bad-input test shares (read-only; copy before changing).
struct TinyWorld {
  bool ok = false;
  std::string error;    // why it could not be built
  std::string dir;      // the cache folder
  std::string dataset;  // dataset build --objects 4 --candidates 10 --seed 3
  std::string model;    // train --config tiny --epochs 2 (training checkpoint, with Adam state)
  std::string cloud;    // one of the dataset's labelled 2048-point clouds
  std::string run_dir;  // run of a tiny scenario (1 mug, queries grasp + grip, 3 poses each)
  std::string store;    // run_dir/results.sqlite (run name "tiny")
};

// The tiny scenario of the shared run (model: the tiny checkpoint).
inline std::string TinyScenarioYaml(const std::string& name, const std::string& model) {
  return "name: " + name + "\nseed: 5\nmodel: " + model +
         "\nthreads: 1\nreport: false\nobjects:\n  - generated: {category: mug, count: 1, seed: "
         "9}\n"
         "queries: [grasp, {text: grip, ground_truth: grasp}]\nposes_per_query: 3\n"
         "sampler: {name: ddim, steps: 3}\n";
}

namespace internal {

inline bool Step(const std::vector<std::string>& args, const std::string& dir, std::string* error) {
  const Result r = RunAffordbench(args, dir + "/log");
  if (r.exit_code == 0) return true;
  *error = "affordbench";
  for (const std::string& a : args) *error += " '" + a + "'";
  *error += " failed: " + r.Describe();
  return false;
}

inline TinyWorld BuildTinyWorld() {
  TinyWorld w;
  struct stat st {};
  if (stat(AFFORDBENCH_EXE, &st) != 0) {
    w.error = std::string("cannot stat ") + AFFORDBENCH_EXE;
    return w;
  }
  const std::string exe = AFFORDBENCH_EXE;
  uint64_t path_hash = 1469598103934665603ull;
  for (unsigned char c : exe) path_hash = (path_hash ^ c) * 1099511628211ull;
  char prefix[64], key[160];
  std::snprintf(prefix, sizeof(prefix), "affordbench-clitests-%016llx",
                static_cast<unsigned long long>(path_hash));
  std::snprintf(key, sizeof(key), "%s-%llx-%llx-%llx", prefix,
                static_cast<unsigned long long>(st.st_size),
                static_cast<unsigned long long>(st.st_mtim.tv_sec),
                static_cast<unsigned long long>(st.st_mtim.tv_nsec));
  w.dir = std::string("/tmp/") + key;
  w.dataset = w.dir + "/dataset";
  w.model = w.dir + "/tiny.abck";
  w.run_dir = w.dir + "/run";
  w.store = w.run_dir + "/results.sqlite";

  const std::string lock_path = w.dir + ".lock";
  const int lock = open(lock_path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (lock < 0 || flock(lock, LOCK_EX) != 0) {
    w.error = "cannot lock " + lock_path;
    return w;
  }
  if (!fs::exists(w.dir + "/complete")) {
    // Older caches of the same binary path are stale (the binary was rebuilt).
    for (const auto& entry : fs::directory_iterator("/tmp")) {
      const std::string name = entry.path().filename().string();
      if (name.rfind(prefix, 0) == 0 && name.rfind(key, 0) != 0) {
        std::error_code ignored;
        fs::remove_all(entry.path(), ignored);
      }
    }
    const std::string work = w.dir + ".partial";
    fs::remove_all(work);
    fs::create_directories(work);
    std::string error;
    const bool built =
        Step({"dataset", "build", "--out", work + "/dataset", "--objects", "4", "--candidates",
              "10", "--seed", "3", "--threads", "1", "--quiet"},
             work, &error) &&
        Step({"train", "--data", work + "/dataset", "--out", work + "/tiny.abck", "--config",
              "tiny", "--epochs", "2", "--threads", "1", "--val-every", "0", "--seed", "1"},
             work, &error);
    if (built) {
      // The scenario names the model by its final path; write it after the rename.
      fs::remove_all(w.dir);
      fs::rename(work, w.dir);
      WriteBytes(w.dir + "/tiny.yaml", TinyScenarioYaml("tiny", w.model));
    }
    if (built &&
        Step({"run", w.dir + "/tiny.yaml", "--out", w.run_dir, "--quiet"}, w.dir, &error)) {
      WriteBytes(w.dir + "/complete", "");
    } else {
      w.error = error;
      flock(lock, LOCK_UN);
      close(lock);
      return w;
    }
  }
  flock(lock, LOCK_UN);
  close(lock);
  for (const auto& entry : fs::directory_iterator(w.dataset + "/objects")) {
    if (entry.path().extension() == ".ply" && (w.cloud.empty() || entry.path().string() < w.cloud))
      w.cloud = entry.path().string();
  }
  w.ok = !w.cloud.empty() && fs::exists(w.model) && fs::exists(w.store);
  if (!w.ok) w.error = "incomplete tiny world in " + w.dir;
  return w;
}

}  // namespace internal

inline const TinyWorld& SharedTinyWorld() {
  static const TinyWorld world = internal::BuildTinyWorld();
  return world;
}

// CRC-32 (IEEE), as the .abck checkpoint's trailer (engine/README.md).
inline uint32_t Crc32(const std::string& bytes) {
  uint32_t crc = 0xFFFFFFFFu;
  for (unsigned char c : bytes) {
    crc ^= c;
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
  }
  return crc ^ 0xFFFFFFFFu;
}

// A copy of a checkpoint with another format version (u32 at offset 8) and a valid checksum, so
// that only the version is wrong.
inline std::string CheckpointWithVersion(const std::string& checkpoint, uint32_t version) {
  std::string bytes = checkpoint;
  for (int i = 0; i < 4; ++i) bytes[8 + i] = static_cast<char>((version >> (8 * i)) & 0xFF);
  const uint32_t crc = Crc32(bytes.substr(0, bytes.size() - 4));
  for (int i = 0; i < 4; ++i)
    bytes[bytes.size() - 4 + i] = static_cast<char>((crc >> (8 * i)) & 0xFF);
  return bytes;
}

}  // namespace affordbench::clitest
