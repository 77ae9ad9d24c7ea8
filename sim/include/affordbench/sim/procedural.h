// Procedural objects with named parts and affordance texts (a 3DAP-style object generator).
//
// Every category is parametric (proportions, sizes, handle shapes) and seeded, so hundreds of
// distinct instances exist. Two shape families (ShapeFamily): v1, the original generator and the
// default, and v2, with several sub-shapes per category and sizes spanning the paper's 5-30 cm
// (sim/src/dataset/README.md, "Shape families"). Frame O: z up, centred on the bounding box,
// metres; the longest side spans 5-30 cm. Every part is a list of closed convex triangle meshes
// ("pieces"), so each piece becomes one collision hull without decomposition.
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

// A generator's shape family. v1 never changes (datasets, run digests and the shipped model's
// training data reproduce bit for bit); v2 has more sub-shapes per category and wider sizes,
// with the same categories, part names and affordances.
enum class ShapeFamily { kV1 = 1, kV2 = 2 };
inline constexpr ShapeFamily kDefaultShapeFamily = ShapeFamily::kV1;

// "v1" or "v2".
const char* ShapeFamilyName(ShapeFamily shapes);
// Parses "v1" or "v2"; throws InputError(where, key, "expected v1 or v2, got '...'").
ShapeFamily ParseShapeFamily(const std::string& text, const std::string& where,
                             const std::string& key);
// What a dataset manifest records as an object's origin.generator: "procedural/<category>" for
// v1 (as before shape families existed), "procedural-v2/<category>" for v2.
std::string ProceduralGeneratorName(const std::string& category, ShapeFamily shapes);
// The family a recorded generator names: v2 for "procedural-v2/...", else v1.
ShapeFamily ShapeFamilyOfGenerator(const std::string& generator);

// The generated categories, sorted ("bottle", "bowl", "cup", ...).
const std::vector<std::string>& ProceduralCategories();

// The affordance specs of a category, without generating an instance (same as an instance's).
std::vector<AffordanceSpec> CategoryAffordances(const std::string& category);

// Generates one instance. `seed` drives every parameter; same (category, seed, shapes) -> same
// mesh. Throws InputError for an unknown category.
ProceduralObject GenerateProceduralObject(const std::string& category, uint64_t seed,
                                          const std::string& id,
                                          ShapeFamily shapes = kDefaultShapeFamily);

}  // namespace affordbench
