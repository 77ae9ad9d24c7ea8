// libFuzzer target for the scenario parser (sim/scenario.h ParseScenario; its protocol block
// goes through ParseProtocol). Built by scripts/fuzz.sh only.
//
// Every input must parse or throw InputError; anything else is a finding. Paths a scenario
// names resolve against a private scratch folder holding a few empty files (mesh.obj,
// labels.ply, model.abck), and AFFORDBENCH_HOME points there too, so file checks are real
// but touch nothing of the project. The parser only stat()s files; it never opens them.
#include <cstdint>
#include <cstdlib>
#include <string>

#include "affordbench/core/error.h"
#include "affordbench/sim/scenario.h"
#include "fuzz_files.h"

using affordbench_fuzz::ScratchDir;
using affordbench_fuzz::WriteScratch;

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  for (const char* name : {"mesh.obj", "labels.ply", "model.abck"}) WriteScratch(name, "");
  setenv("AFFORDBENCH_HOME", ScratchDir().c_str(), 1);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const affordbench::Scenario s = affordbench::ParseScenario(text, "fuzz.yaml", ScratchDir());
    // The parser's promises: at least one object and one query, sane counts.
    if (s.objects.empty() || s.queries.empty() || s.poses_per_query < 1) std::abort();
    for (const auto& q : s.queries) {
      if (q.text.empty() || q.ground_truth.empty()) std::abort();
    }
  } catch (const affordbench::InputError&) {
    // the expected way to refuse input
  }
  return 0;
}
