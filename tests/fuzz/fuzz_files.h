// Shared by the fuzz targets whose parser only takes paths: a private scratch folder (created
// once per process, removed at exit) and a plain file write. Fuzz targets only, never tests.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <system_error>

namespace affordbench_fuzz {

// $AFFORDBENCH_FUZZ_SCRATCH when set (scripts/fuzz.sh makes one per run and removes it:
// libFuzzer ends with _Exit, so atexit handlers do not run). Otherwise a folder mkdtemp'd once,
// in /dev/shm when there is one (no disk I/O per input). Every input overwrites the same few
// files, so space use stays constant.
inline const std::string& ScratchDir() {
  static const std::string dir = [] {
    if (const char* env = std::getenv("AFFORDBENCH_FUZZ_SCRATCH"); env != nullptr && *env) {
      return std::string(env);
    }
    char shm[] = "/dev/shm/affordbench-fuzz-XXXXXX";
    char tmp[] = "/tmp/affordbench-fuzz-XXXXXX";
    char* templ = mkdtemp(shm);
    if (templ == nullptr) templ = mkdtemp(tmp);
    if (templ == nullptr) std::abort();
    static std::string to_remove;
    to_remove = templ;
    std::atexit([] {
      std::error_code ignored;
      std::filesystem::remove_all(to_remove, ignored);
    });
    return to_remove;
  }();
  return dir;
}

inline std::string WriteScratch(const std::string& name, const uint8_t* data, size_t size) {
  const std::string path = ScratchDir() + "/" + name;
  FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) std::abort();
  if (size > 0 && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
  return path;
}

inline std::string WriteScratch(const std::string& name, const std::string& text) {
  return WriteScratch(name, reinterpret_cast<const uint8_t*>(text.data()), text.size());
}

}  // namespace affordbench_fuzz
