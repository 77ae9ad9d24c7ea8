// Checks on a loaded object: how well its collision hulls fit its surface (the hull-fit
// coverage figure), and plausibility warnings for user meshes (wrong units, implausible mass,
// poor hull fit; open or non-manifold surfaces as information). `affordbench object`, `trial`
// and `run` print them; a dataset build that takes meshes must call CheckObject() too.
// Definitions and thresholds: sim/src/objects/README.md ("Checking an object").
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "affordbench/sim/object.h"

namespace affordbench {

// The hull-fit goal: at most kHullFitGoalShare of the surface samples more than
// kHullFitTolerance_m outside the collision geometry, and at most as many that deep inside it.
inline constexpr double kHullFitTolerance_m = 0.001;
inline constexpr double kHullFitGoalShare = 0.01;

struct HullFitOptions {
  int samples = 10000;         // area-weighted surface samples
  uint64_t seed = 0x9e3779b9;  // sampling seed (the figure is deterministic)
  double tolerance_m = kHullFitTolerance_m;
  bool union_volume = true;  // also estimate the volume of the union of the hulls
};

// Surface samples against the collision hulls, and collision-surface samples against the
// surface. A surface sample of one source part that lies inside another closed part (an
// overlap of procedural pieces, a handle sunk into a body) is not on the object's surface and
// is left out (`samples_interior`); so are the hull faces that lie inside the object (cuts
// between hulls) or inside another hull.
struct HullFit {
  int samples = 0;           // samples on the object's surface (used for the shares)
  int samples_interior = 0;  // left out: inside another part
  // Missed material: the distance from the sample to the nearest hull (true point-to-polytope
  // distance) exceeds the tolerance.
  double outside_share = 0.0;
  double max_outside_m = 0.0;
  // Phantom material, seen from the surface: the sample lies deeper than the tolerance inside
  // some hull, i.e. a hull bulges more than that beyond the surface there.
  double buried_share = 0.0;
  double max_buried_m = 0.0;
  // Phantom material, seen from the hulls: of area-weighted samples on the collision surface
  // (hull faces inside no other hull, and not cuts through the material: faces inside the
  // object count only within the tolerance of its surface), the share outside the object and
  // farther than the tolerance from its surface (an open surface, which has no inside: farther
  // than the tolerance plus the shell thickness its hulls reach behind it). This catches what
  // `buried` cannot: a thin hull spanning empty space (a slab across a bowl buries no surface point
  // deeper than half its thickness).
  int collision_samples = 0;
  double overhang_share = 0.0;
  double max_overhang_m = 0.0;  // capped at 50 mm
  double tolerance_m = kHullFitTolerance_m;
  // Volume of the union of the hulls, from a 1/160-of-the-longest-side grid (0 if not asked).
  double union_volume_m3 = 0.0;

  bool MeetsGoal() const {
    return outside_share <= kHullFitGoalShare && buried_share <= kHullFitGoalShare &&
           overhang_share <= kHullFitGoalShare;
  }
};

HullFit MeasureHullFit(const ObjectAsset& asset, const HullFitOptions& options = {});

// One finding about an object. Warnings are what --strict (or `strict: true`) turns into
// errors; information (open or non-manifold surfaces, common in scans) never is.
struct ObjectNote {
  enum class Level { kInfo, kWarning };
  Level level = Level::kInfo;
  std::string code;     // "extent", "mass", "hull_fit", "open_surface", "non_manifold"
  std::string message;  // one line, naming the file and the likely fix
};

struct ObjectCheck {
  std::string name;  // file path or object id, as in the messages
  HullFit fit;
  double extent_m = 0.0;  // longest side of the axis-aligned bounds, O frame
  std::vector<ObjectNote> notes;

  int Warnings() const;
  // The warnings as one text (one per line), for an InputError under --strict.
  std::string WarningText() const;
};

// Plausibility ranges (issue: a millimetre file read as metres is 1000x too large).
inline constexpr double kPlausibleMinExtent_m = 0.01;
inline constexpr double kPlausibleMaxExtent_m = 1.0;
inline constexpr double kPlausibleMinMass_kg = 0.001;
inline constexpr double kPlausibleMaxMass_kg = 5.0;

// Measures the hull fit and checks extent, mass and fit against the ranges above; adds the
// surface's openings and non-manifold edges as information.
ObjectCheck CheckObject(const ObjectAsset& asset, const HullFitOptions& options = {});

// Turns the check's warnings into an error: throws InputError naming `where` (the option or
// scenario key that asked for strictness) and listing every warning, if there is any.
void ThrowIfWarnings(const ObjectCheck& check, const std::string& where);

// A user mesh as every mesh input loads it (`trial`, `run`, and the dataset build once it
// takes meshes): loaded, checked, and with `strict`, refused on any warning
// (InputError, exit 2).
struct CheckedObject {
  ObjectAsset asset;
  ObjectCheck check;
  double load_ms = 0.0;  // LoadObjectMesh wall time
};
CheckedObject LoadCheckedObject(const std::string& path, const ObjectLoadOptions& options,
                                bool strict, const std::string& strict_where = "--strict");

// Writes the collision hulls as one OBJ, one `o hull_<k>` block per hull (triangulated
// faces, outward), so that anyone can look at them. Atomic; throws InputError on I/O errors.
void WriteHullsObj(const ObjectAsset& asset, const std::string& path);

}  // namespace affordbench
