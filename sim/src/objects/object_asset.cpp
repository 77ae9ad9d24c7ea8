// Assembly of an ObjectAsset from surface parts: clean-up, collision hulls, mass properties.
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "affordbench/core/error.h"
#include "objects_internal.h"

namespace affordbench {
namespace objects_internal {
namespace {

// A closed surface whose volume is below this fraction of its hull's is "concave" and, in
// "auto" mode, gets decomposed (an L of three cubes: 0.75; a mug: ~0.5; a noisy sphere: >0.95).
constexpr double kConcaveVolumeRatio = 0.9;
// Accept the divergence-theorem volume when openings change it by less than this.
constexpr double kMaxClosureError = 0.01;
constexpr double kMinSize_m = 1e-5;
constexpr double kMaxSize_m = 1e3;

std::string Describe(double value) {
  std::ostringstream s;
  s << value;
  return s.str();
}

void CheckOptions(const std::string& name, const ObjectLoadOptions& options) {
  if (!(options.scale > 0.0) || !std::isfinite(options.scale)) {
    throw InputError(name, "scale",
                     "expected a positive finite number, got " + Describe(options.scale));
  }
  auto check_non_negative = [&](double value, const char* field, const char* unit) {
    if (!(value >= 0.0) || !std::isfinite(value)) {
      throw InputError(name, field,
                       std::string("expected a finite number >= 0 (") + unit +
                           "; 0 = not given), got " + Describe(value));
    }
  };
  check_non_negative(options.density_kg_m3, "density", "kg/m^3");
  check_non_negative(options.mass_kg, "mass_kg", "kg");
  if (!(options.areal_density_kg_m2 > 0.0) || !std::isfinite(options.areal_density_kg_m2)) {
    throw InputError(
        name, "areal_density",
        "expected a positive finite number (kg/m^2), got " + Describe(options.areal_density_kg_m2));
  }
  if (options.max_hulls < 1) {
    throw InputError(name, "max_hulls", "expected >= 1, got " + Describe(options.max_hulls));
  }
  if (options.max_hull_vertices < 4) {
    throw InputError(name, "max_hull_vertices",
                     "expected >= 4, got " + Describe(options.max_hull_vertices));
  }
  if (!(options.collision_margin_m >= 0.0) || !std::isfinite(options.collision_margin_m)) {
    throw InputError(name, "collision_margin",
                     "expected a finite number >= 0, got " + Describe(options.collision_margin_m));
  }
}

struct PreparedPart {
  int index = 0;  // position in the input parts
  PartMesh part;
  ConvexHull full_hull;  // uncapped: for the concavity ratio and the volume fallback
  VolumeIntegrals surface;
  bool surface_valid = false;
  bool concave = false;
  EdgeCounts edges;
};

}  // namespace

ObjectAsset BuildAsset(const std::string& name, std::vector<PartMesh> parts,
                       const ObjectLoadOptions& options, const std::string& mode,
                       bool decompose_concave) {
  CheckOptions(name, options);
  size_t n_input_triangles = 0;
  Eigen::AlignedBox3d all_bounds;
  const Eigen::Matrix3d R_OF = UpAxisRotation(options.up, name);
  for (auto& p : parts) {
    n_input_triangles += p.mesh.triangles.size();
    for (auto& v : p.mesh.vertices) {
      v = R_OF * (options.scale * v);
      if (!v.allFinite()) {
        throw InputError(
            name, "vertices",
            "coordinates are not finite (NaN/Inf) after scale " + Describe(options.scale));
      }
      all_bounds.extend(v);
    }
    for (const auto& t : p.mesh.triangles) {
      for (int k = 0; k < 3; ++k) {
        if (t[k] < 0 || t[k] >= static_cast<int>(p.mesh.vertices.size())) {
          throw InputError(name, p.name, "a triangle refers to a vertex that does not exist");
        }
      }
    }
  }
  if (n_input_triangles == 0) {
    throw InputError(name, "", "the mesh is empty (no triangles); expected a closed surface");
  }
  const double diag = all_bounds.diagonal().norm();
  // Graspable objects are millimetres to metres across; far outside that the scale is wrong
  // (e.g. a millimetre file loaded without scale 0.001 is still accepted: 40 m for a mug).
  if (!(diag <= kMaxSize_m) || (diag < kMinSize_m && diag > 0.0)) {
    throw InputError(name, "scale",
                     "after scale " + Describe(options.scale) + " the object is " + Describe(diag) +
                         " m across; expected " + Describe(kMinSize_m) + " to " +
                         Describe(kMaxSize_m) + " m (wrong scale?)");
  }
  // Relative to the size, but never below what the coordinates' magnitude can resolve (keeps
  // the weld grid's integer keys in range for objects far from the origin).
  const double max_abs =
      all_bounds.min().cwiseAbs().cwiseMax(all_bounds.max().cwiseAbs()).maxCoeff();
  const double weld_tolerance = std::max({1e-7 * diag, 1e-15 * max_abs, 1e-12});

  std::vector<std::string> part_names;
  for (size_t i = 0; i < parts.size(); ++i) {
    part_names.push_back(parts[i].name.empty() ? "part" + std::to_string(i) : parts[i].name);
  }
  std::vector<PreparedPart> prepared;
  for (size_t index = 0; index < parts.size(); ++index) {
    PartMesh& p = parts[index];
    CleanMesh(p.mesh, weld_tolerance);
    if (p.mesh.triangles.empty()) continue;
    OrientConsistently(p.mesh);
    PreparedPart pp;
    pp.edges = CountEdges(p.mesh);
    pp.index = static_cast<int>(index);
    pp.full_hull = ComputeHull(p.mesh.vertices);
    double closure_error = 0.0;
    pp.surface = SurfaceIntegrals(p.mesh, &closure_error);
    pp.surface_valid = closure_error < kMaxClosureError && pp.surface.volume > 0.0 &&
                       pp.surface.volume <= 1.02 * pp.full_hull.volume;
    pp.concave = pp.surface_valid && pp.surface.volume < kConcaveVolumeRatio * pp.full_hull.volume;
    pp.part = std::move(p);
    prepared.push_back(std::move(pp));
  }
  if (prepared.empty()) {
    throw InputError(name, "", "the mesh has zero area (every triangle is degenerate)");
  }

  ObjectAsset asset;
  asset.name = name;
  asset.scale = options.scale;
  asset.up = options.up;
  asset.R_OF = R_OF;
  asset.collision_margin_m = options.collision_margin_m;

  // Surface mesh: parts concatenated in order.
  asset.part_names = std::move(part_names);
  double area = 0.0;
  for (size_t i = 0; i < prepared.size(); ++i) {
    const TriangleMesh& m = prepared[i].part.mesh;
    area += SurfaceArea(m);
    asset.boundary_edges += prepared[i].edges.boundary;
    asset.nonmanifold_edges += prepared[i].edges.nonmanifold;
    const int offset = static_cast<int>(asset.mesh.vertices.size());
    asset.mesh.vertices.insert(asset.mesh.vertices.end(), m.vertices.begin(), m.vertices.end());
    for (const auto& t : m.triangles) {
      asset.mesh.triangles.push_back(t + Eigen::Vector3i::Constant(offset));
      asset.triangle_part.push_back(prepared[i].index);
    }
  }
  for (const auto& v : asset.mesh.vertices) asset.bounds_O.extend(v);
  asset.surface_area_m2 = area;
  if (!(area > 1e-12 * diag * diag)) {
    throw InputError(name, "", "the mesh has zero area");
  }

  // Collision hulls.
  DecompositionParams params;
  params.max_hulls = options.max_hulls;
  params.max_split_pieces = 2 * options.max_hulls;
  for (const auto& pp : prepared) {
    if (!pp.surface_valid) asset.shell_thickness_m = params.shell_thickness_m;
  }
  params.max_hull_vertices = options.max_hull_vertices;
  std::vector<std::vector<ConvexHull>> part_hulls(prepared.size());
  std::vector<ConvexHull> hulls;
  std::vector<int> hull_source;
  auto add = [&](size_t part, std::vector<ConvexHull> hs) {
    for (auto& h : hs) {
      hulls.push_back(h);
      hull_source.push_back(prepared[part].index);
    }
    part_hulls[part] = std::move(hs);
  };
  if (mode == "hull") {
    std::vector<Eigen::Vector3d> hull_points;
    for (const auto& pp : prepared) {
      hull_points.insert(hull_points.end(), pp.full_hull.vertices.begin(),
                         pp.full_hull.vertices.end());
    }
    hulls.push_back(ComputeHull(hull_points, options.max_hull_vertices));
    hull_source.push_back(prepared[0].index);
  } else {
    for (size_t i = 0; i < prepared.size(); ++i) {
      const PreparedPart& pp = prepared[i];
      // "auto": every part decomposed until its hulls fit it (one hull if it is convex);
      // "parts": one hull per part (procedural pieces are convex), unless asked otherwise.
      const bool decompose = mode == "auto" || (mode == "parts" && decompose_concave && pp.concave);
      if (decompose) {
        add(i, DecomposeToFit(pp.part.mesh, pp.surface_valid, params));
      } else {
        add(i, {CapHull(pp.full_hull, options.max_hull_vertices)});
      }
    }
  }
  if (static_cast<int>(hulls.size()) > options.max_hulls) {
    // Merging loses the per-hull source; keep the source of the hull nearest the merged one.
    std::vector<ConvexHull> original = hulls;
    MergeHullsToCap(hulls, options.max_hulls, options.max_hull_vertices);
    std::vector<int> merged_source;
    for (const auto& h : hulls) {
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      for (const auto& v : h.vertices) c += v;
      c /= double(h.vertices.size());
      size_t best = 0;
      double best_d = std::numeric_limits<double>::infinity();
      for (size_t k = 0; k < original.size(); ++k) {
        for (const auto& v : original[k].vertices) {
          const double d = (v - c).squaredNorm();
          if (d < best_d) {
            best_d = d;
            best = k;
          }
        }
      }
      merged_source.push_back(hull_source[best]);
    }
    hull_source = merged_source;
  }
  for (size_t k = 0; k < hulls.size(); ++k) {
    ConvexPart part;
    part.hull_vertices = hulls[k].vertices;
    part.source_part = hull_source[k];
    asset.collision_volume_m3 += hulls[k].volume;
    asset.parts.push_back(std::move(part));
  }
  if (prepared.size() == 1) {
    asset.hull_volume_m3 = prepared[0].full_hull.volume;
  } else {
    std::vector<Eigen::Vector3d> hull_points;  // the parts' hull vertices span the same hull
    for (const auto& pp : prepared) {
      hull_points.insert(hull_points.end(), pp.full_hull.vertices.begin(),
                         pp.full_hull.vertices.end());
    }
    asset.hull_volume_m3 = ComputeHull(hull_points).volume;
  }

  // Mass properties. The solid: per part from its closed surface, else from its hulls.
  std::vector<VolumeIntegrals> solids, shells;
  int n_surface = 0;
  for (size_t i = 0; i < prepared.size(); ++i) {
    const PreparedPart& pp = prepared[i];
    shells.push_back(ShellIntegrals(pp.part.mesh));
    if (pp.surface_valid) {
      solids.push_back(pp.surface);
      ++n_surface;
      continue;
    }
    const std::vector<ConvexHull>& hs = part_hulls[i];
    std::vector<VolumeIntegrals> from_hulls;
    if (hs.empty()) {
      from_hulls.push_back(HullIntegrals(pp.full_hull));
    } else {
      for (const auto& h : hs) from_hulls.push_back(HullIntegrals(h));
    }
    solids.push_back(Combine(from_hulls));
  }
  const VolumeIntegrals solid = Combine(solids);
  asset.volume_method = n_surface == static_cast<int>(prepared.size()) ? "surface"
                        : n_surface == 0                               ? "hulls"
                                                                       : "mixed";
  asset.volume_m3 = solid.volume;
  // The mass distribution: a solid of the given density, or the default shell over the surface.
  const bool solid_model = options.density_kg_m3 > 0.0;
  if (solid_model && !(solid.volume > 1e-9 * diag * diag * diag)) {
    throw InputError(name, "density",
                     "the mesh encloses no volume (flat or open surface) for a density to fill; "
                     "give the mass instead (mass_kg)");
  }
  VolumeIntegrals mass = solid_model ? Scaled(solid, options.density_kg_m3)
                                     : Scaled(Combine(shells), options.areal_density_kg_m2);
  asset.mass_model = solid_model ? "density" : "areal";
  if (options.mass_kg > 0.0) {
    mass = Scaled(mass, options.mass_kg / mass.volume);
    asset.mass_model += ", mass_kg";
  }
  asset.mass_kg = mass.volume;
  asset.density_kg_m3 = solid.volume > 0.0 ? asset.mass_kg / solid.volume : 0.0;
  if (solid_model && options.mass_kg == 0.0) asset.density_kg_m3 = options.density_kg_m3;
  asset.p_OCm = mass.centroid;
  asset.I_Cm_O = InertiaFromSecondMoment(mass.second_moment, 1.0);
  return asset;
}

}  // namespace objects_internal

ObjectAsset ObjectFromParts(const std::string& name, const std::vector<TriangleMesh>& parts,
                            double density_kg_m3, bool decompose_concave) {
  ObjectLoadOptions options;
  options.density_kg_m3 = density_kg_m3;  // a solid (procedural pieces are closed)
  return ObjectFromParts(name, parts, options, decompose_concave);
}

ObjectAsset ObjectFromParts(const std::string& name, const std::vector<TriangleMesh>& parts,
                            const ObjectLoadOptions& options, bool decompose_concave) {
  std::vector<objects_internal::PartMesh> part_meshes;
  for (size_t i = 0; i < parts.size(); ++i) {
    part_meshes.push_back({"part" + std::to_string(i), parts[i]});
  }
  return objects_internal::BuildAsset(name, std::move(part_meshes), options, "parts",
                                      decompose_concave);
}

TriangleMesh ConvexPartMesh(const ConvexPart& part) {
  return objects_internal::ComputeHull(part.hull_vertices).mesh;
}

}  // namespace affordbench
