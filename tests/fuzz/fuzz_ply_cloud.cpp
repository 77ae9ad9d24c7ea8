// libFuzzer target for the labelled-cloud PLY reader (core/cloud.h ReadCloudPly). Built by
// scripts/fuzz.sh only. Every input must parse or throw InputError; anything else is a
// finding. A parsed cloud must keep its promises (finite points, per-point 0/1 labels).
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "affordbench/core/cloud.h"
#include "affordbench/core/error.h"
#include "fuzz_files.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = affordbench_fuzz::WriteScratch("cloud.ply", data, size);
  try {
    const affordbench::LabelledCloud cloud = affordbench::ReadCloudPly(path);
    const size_t n = cloud.size();
    if (!cloud.normals.empty() && cloud.normals.size() != n) std::abort();
    for (const auto& p : cloud.points) {
      if (!p.allFinite()) std::abort();
    }
    for (const auto& a : cloud.affordances) {
      if (a.region.size() != n || a.grasp_region.size() != n) std::abort();
      for (size_t i = 0; i < n; ++i) {
        if (a.region[i] > 1 || a.grasp_region[i] > 1) std::abort();
      }
      if (cloud.FindAffordance(a.text) < 0) std::abort();
    }
  } catch (const affordbench::InputError&) {
    // the expected way to refuse input
  }
  return 0;
}
