// Procedural objects with named parts and affordance texts (a 3DAP-style object generator).
//
// Every category is parametric (proportions, sizes, handle shapes) and seeded, so hundreds of
// distinct instances exist. Frame O: z up, centred on the bounding box, metres; the longest
// side spans 5-30 cm. Every part is a list of closed convex triangle meshes ("pieces"), so each
// piece becomes one collision hull without decomposition.
//
// Affordance texts follow 3D AffordanceNet's words as natural language ("grasp",
// "wrap grasp", "contain", "pour", "cut", "stab", "pound", "open", "support", ...). Each
// (category, affordance) declares its region (parts the text refers to) and its grasp region
// (parts the pads should touch): equal for grasp-type words, the held part for function-type
// words (a knife's handle for "cut"). See sim/src/dataset/README.md for the table.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "affordbench/sim/object.h"

namespace affordbench {

struct ProceduralPart {
  std::string name;                  // e.g. "handle", "body", "rim"
  std::vector<TriangleMesh> pieces;  // closed convex meshes, O frame, outward-facing triangles
};

struct AffordanceSpec {
  std::string text;                       // natural-language affordance
  bool grasp_type = true;                 // the word is itself a grasp
  std::vector<std::string> region_parts;  // what the text refers to
  std::vector<std::string> grasp_parts;   // where the pads should touch
};

struct ProceduralObject {
  std::string id;  // "<category>_<index>", file-name safe
  std::string category;
  uint64_t seed = 0;  // the seed it was generated from
  std::vector<ProceduralPart> parts;
  std::vector<AffordanceSpec> affordances;

  // Index of the part with this name, or -1.
  int FindPart(const std::string& name) const;
  // All pieces of all parts, in part order (the input of ObjectFromParts).
  std::vector<TriangleMesh> AllPieces() const;
  // For each piece of AllPieces(), the index of its part.
  std::vector<int> PiecePartIndices() const;
};

// The generated categories, sorted ("bottle", "bowl", "cup", ...).
const std::vector<std::string>& ProceduralCategories();

// The affordance specs of a category, without generating an instance (same as an instance's).
std::vector<AffordanceSpec> CategoryAffordances(const std::string& category);

// Generates one instance. `seed` drives every parameter; same (category, seed) -> same mesh.
// Throws InputError for an unknown category.
ProceduralObject GenerateProceduralObject(const std::string& category, uint64_t seed,
                                          const std::string& id);

}  // namespace affordbench
