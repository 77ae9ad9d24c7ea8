// libFuzzer target for protocol files (sim/trial.h LoadProtocolFile, hence ParseProtocol).
// Built by scripts/fuzz.sh only. Every input must parse or throw InputError; anything else
// is a finding. A parsed protocol must also survive ProtocolToYaml -> LoadProtocolFile.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "affordbench/core/error.h"
#include "affordbench/sim/trial.h"
#include "fuzz_files.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = affordbench_fuzz::WriteScratch("protocol.yaml", data, size);
  affordbench::ProtocolParams p;
  try {
    p = affordbench::LoadProtocolFile(path);
  } catch (const affordbench::InputError&) {
    return 0;  // the expected way to refuse input
  }
  if (!(p.time_step_s > 0.0) || !std::isfinite(p.time_step_s)) std::abort();
  // What the parser accepted, printed and read back, must be accepted again.
  const std::string again = affordbench_fuzz::WriteScratch("again.yaml", ProtocolToYaml(p));
  (void)affordbench::LoadProtocolFile(again);
  return 0;
}
