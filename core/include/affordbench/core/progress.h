// A thread-safe progress bar on stderr: count, rate, ETA. On a terminal it redraws one line;
// otherwise (CI logs) it prints a line at every 10 % so logs stay short.
#pragma once

#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace affordbench {

/// The progress bar of long work (file comment above); thread-safe.
class ProgressBar {
 public:
  /// `unit` names what is counted ("trials", "objects"). `enabled` false makes it silent.
  ProgressBar(std::string label, uint64_t total, std::string unit, bool enabled = true);
  ~ProgressBar();
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;

  void Advance(uint64_t n = 1);
  /// Extra text shown after the counters (e.g. "loss 0.123").
  void SetStatus(const std::string& status);
  void Finish();
  double ElapsedSeconds() const;

 private:
  void DrawLocked(bool final_line);

  std::string label_;
  std::string unit_;
  std::string status_;
  uint64_t total_;
  uint64_t done_ = 0;
  bool enabled_;
  bool tty_;
  bool finished_ = false;
  int last_decile_ = -1;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_;
  mutable std::mutex mutex_;
};

}  // namespace affordbench
