// Geometric part labels for a mesh object (a scan or a user's file) without part names: a few
// simple rules on its surface samples in O (z up, the object standing upright), each either
// labelling parts or labelling nothing. The rules and their thresholds are documented in
// sim/src/dataset/README.md ("Part labels of mesh objects").
//
//   open container  the top band of the surface is a ring around a floor well below it:
//                   rim (the ring) + body; with a handle: also handle (a thin part sticking out
//                   of the body on one side)
//   hammer-like     elongated; one end a short, broad head, the rest a thin handle:
//                   head + handle
//   screwdriver-like elongated; one end a thick (in both cross directions) handle, the other a
//                   long thin shaft whose last 10 % is the tip: handle + shaft + tip
//   otherwise       nothing ("none"): the object is one part and its only affordance is `grasp`
#pragma once

#include <string>
#include <vector>

#include "affordbench/sim/grasp_sampler.h"
#include "affordbench/sim/procedural.h"

namespace affordbench {

struct MeshPartLabels {
  std::string rule = "none";  // "open_container", "open_container_with_handle",
                              // "hammer_like", "screwdriver_like" or "none"
  // The labelled object: parts (names only; no pieces) and affordance specs as a procedural
  // object's, so that MakeLabelledCloud labels a cloud from `part`.
  ProceduralObject object;
  std::vector<int> part;  // (samples) index into object.parts of every surface sample
};

// Applies the rules to `samples` (SampleSurface of the mesh-backed solid). Deterministic.
// With no rule firing: one part "object" and the affordance `grasp` (region = everything).
// When a rule finds a handle, `grasp` is the handle (as for procedural mugs, hammers and
// screwdrivers); the other affordances are listed in the README's table.
MeshPartLabels LabelMeshParts(const std::string& id, const std::string& category,
                              const SurfaceSamples& samples);

}  // namespace affordbench
