// The detection calibration (a fixed LibTorch matrix product) and the machine fingerprint: the
// two things of a run that need LibTorch itself rather than the engine (affordbench_runner only).
#include <ATen/Version.h>
#include <dlfcn.h>
#include <gnu/libc-version.h>
#include <torch/torch.h>
#include <torch/version.h>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "affordbench/metrics/digest.h"
#include "affordbench/runner/stages.h"
#include "affordbench/sim/trial.h"

namespace affordbench::runner {
namespace {

// The shared libraries mapped into this process whose file name contains one of `needles`.
std::vector<std::string> MappedLibraries(std::initializer_list<const char*> needles) {
  std::set<std::string> names;
  std::ifstream maps("/proc/self/maps");
  std::string line;
  while (std::getline(maps, line)) {
    const size_t slash = line.find_last_of('/');
    if (slash == std::string::npos) continue;
    const std::string name = line.substr(slash + 1);
    for (const char* needle : needles) {
      if (name.find(needle) != std::string::npos) names.insert(name);
    }
  }
  return {names.begin(), names.end()};
}

// OpenBLAS's own answer to which kernels it chose for this processor (run-time dispatch), if
// OpenBLAS is loaded; "" otherwise.
std::string OpenBlasString(const char* function) {
  using Getter = char* (*)();
  const auto getter = reinterpret_cast<Getter>(dlsym(RTLD_DEFAULT, function));
  if (getter == nullptr) return "";
  const char* text = getter();
  return text ? text : "";
}

// Which vectorised kernels LibTorch's own operators dispatch to on this processor (its run-time
// choice, overridable with ATEN_CPU_CAPABILITY), as its configuration report says it.
std::string AtenCpuCapability() {
  std::istringstream config(at::show_config());
  for (std::string line; std::getline(config, line);) {
    const size_t at = line.find("CPU capability usage:");
    if (at != std::string::npos) return line.substr(at + 22);
  }
  return "";
}

}  // namespace

CalibrationTime RunMatmulCalibration() {
  // Fixed content (no random generator involved) and a fixed size; one LibTorch thread, as in
  // detection (RunScenario sets it).
  constexpr int kSize = 128, kRepeats = 40;
  static const torch::Tensor a =
      torch::arange(kSize * kSize, torch::kFloat32).reshape({kSize, kSize}).div(kSize * kSize);
  static const torch::Tensor b = a.transpose(0, 1).contiguous();
  torch::NoGradGuard no_grad;
  const auto start = std::chrono::steady_clock::now();
  const double cpu_start = ThreadCpuSeconds();
  torch::Tensor c = a;
  for (int i = 0; i < kRepeats; ++i) c = torch::mm(c, b).div_(kSize);
  volatile float sink = c[0][0].item<float>();  // the products must be computed
  (void)sink;
  CalibrationTime time;
  time.cpu_s = ThreadCpuSeconds() - cpu_start;
  time.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return time;
}

std::string MachineFingerprintJson(const std::string& bullet_version) {
  nlohmann::json fingerprint;
  std::ifstream cpuinfo("/proc/cpuinfo");
  std::string line, model, flags;
  while (std::getline(cpuinfo, line) && (model.empty() || flags.empty())) {
    const size_t colon = line.find(':');
    if (colon == std::string::npos) continue;
    const std::string key = line.substr(0, line.find_first_of(" \t"));
    const std::string value = colon + 2 <= line.size() ? line.substr(colon + 2) : "";
    if (key == "model" && line.rfind("model name", 0) == 0 && model.empty()) model = value;
    if (key == "flags" && flags.empty()) flags = value;
  }
  // The instruction-set extensions that decide which BLAS / vectorised kernels run.
  std::string simd;
  std::istringstream words(flags);
  for (std::string flag; words >> flag;) {
    static const std::set<std::string> kSimd = {
        "sse4_2",   "avx",      "avx2",     "fma",         "f16c",        "avx512f", "avx512bw",
        "avx512vl", "avx512dq", "avx512cd", "avx512_vnni", "avx512_bf16", "amx_tile"};
    if (kSimd.count(flag)) simd += (simd.empty() ? "" : " ") + flag;
  }
  fingerprint["cpu_model"] = model;
  fingerprint["cpu_simd_flags"] = simd;
  fingerprint["cpu_flags_digest"] = metrics::Digest().Add(flags).Hex();
  fingerprint["blas_libraries"] = MappedLibraries({"blas", "lapack", "mkl"});
  fingerprint["openblas_core"] = OpenBlasString("openblas_get_corename");
  fingerprint["openblas_config"] = OpenBlasString("openblas_get_config");
  fingerprint["openmp_libraries"] = MappedLibraries({"gomp", "iomp", "libomp"});
  fingerprint["torch_version"] = TORCH_VERSION;
  fingerprint["aten_cpu_capability"] = AtenCpuCapability();
  fingerprint["bullet_version"] = bullet_version;
  fingerprint["glibc_version"] = gnu_get_libc_version();
  fingerprint["compiler"] = __VERSION__;
  return fingerprint.dump();
}

}  // namespace affordbench::runner
