// Internals of the procedural generator: the v2 shape family (procedural.h, ShapeFamily::kV2).
// Not a public API. Every builder names its parts exactly as the v1 builder of its category.
#pragma once

#include <string>

#include "affordbench/core/random.h"
#include "affordbench/sim/procedural.h"

namespace affordbench {
namespace dataset_internal {

// Builds the v2 shape of `category` into `o` (parts only; the caller sets the affordances and
// centres the object). Returns false for a category without a v2 builder.
bool MakeProceduralV2(const std::string& category, ProceduralObject& o, Rng& rng);

}  // namespace dataset_internal
}  // namespace affordbench
