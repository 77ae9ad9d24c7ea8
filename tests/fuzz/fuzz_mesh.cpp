// libFuzzer target for mesh import (sim/object.h LoadObjectMesh): assimp for OBJ, STL and OFF,
// our own reader (sim/src/objects/ply_reader.cpp) for PLY, then the whole asset build (clean,
// orient, mass properties, hulls, decomposition). Built by scripts/fuzz.sh only.
//
// Input layout: byte 0 picks the file extension (bits 0-1: obj, stl, ply, off) and the
// decomposition mode (bits 2-3: hull, auto, decompose, hull); the rest is the file. Every input
// must load or throw InputError; anything else is a finding. A loaded asset must be finite.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "affordbench/core/error.h"
#include "affordbench/sim/object.h"
#include "fuzz_files.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  static const char* const kExtensions[4] = {"obj", "stl", "ply", "off"};
  static const char* const kModes[4] = {"hull", "auto", "decompose", "hull"};
  const std::string path = affordbench_fuzz::WriteScratch(
      std::string("mesh.") + kExtensions[data[0] & 3], data + 1, size - 1);
  affordbench::ObjectLoadOptions options;
  options.decomposition = kModes[(data[0] >> 2) & 3];
  // Bounded work per input: decomposing into the default 1024 hulls takes over 10 s under the
  // sanitizers even for a 9-vertex concave mesh (its cost depends on the caps, not the input).
  options.max_hulls = 4;
  options.max_hull_vertices = 16;
  try {
    const affordbench::ObjectAsset asset = affordbench::LoadObjectMesh(path, options);
    if (!std::isfinite(asset.mass_kg) || !(asset.mass_kg > 0.0)) std::abort();
    for (const auto& v : asset.mesh.vertices) {
      if (!v.allFinite()) std::abort();
    }
  } catch (const affordbench::InputError&) {
    // the expected way to refuse input
  }
  return 0;
}
