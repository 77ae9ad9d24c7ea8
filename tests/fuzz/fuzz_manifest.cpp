// libFuzzer target for the dataset JSON files (core/dataset.h): every input is read both as
// DIR/manifest.json (LoadDatasetManifest) and as an <id>.grasps.json (ReadObjectGrasps).
// Built by scripts/fuzz.sh only. Each read must succeed or throw InputError; anything else is
// a finding.
#include <cstdint>
#include <cstdlib>
#include <string>

#include "affordbench/core/dataset.h"
#include "affordbench/core/error.h"
#include "fuzz_files.h"

using affordbench_fuzz::ScratchDir;
using affordbench_fuzz::WriteScratch;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  WriteScratch("manifest.json", data, size);
  try {
    const affordbench::DatasetManifest m = affordbench::LoadDatasetManifest(ScratchDir());
    for (const auto& o : m.objects) {
      if (o.cloud_file.empty() || o.cloud_file[0] == '/') std::abort();  // must stay inside DIR
    }
  } catch (const affordbench::InputError&) {
    // the expected way to refuse input
  }
  const std::string grasps = WriteScratch("x.grasps.json", data, size);
  try {
    const affordbench::ObjectGrasps g = affordbench::ReadObjectGrasps(grasps);
    for (const auto& [text, indices] : g.affordance_poses) {
      for (int i : indices) {
        if (i < 0 || static_cast<size_t>(i) >= g.candidates.size()) std::abort();
      }
    }
  } catch (const affordbench::InputError&) {
    // the expected way to refuse input
  }
  return 0;
}
