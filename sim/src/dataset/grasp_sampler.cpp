#include "affordbench/sim/grasp_sampler.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "affordbench/core/random.h"
#include "affordbench/core/sampling.h"
#include "affordbench/sim/gripper.h"
#include "convex_geometry.h"
#include "mesh_ray_caster.h"

namespace affordbench {

using dataset_internal::ConvexPiece;
using dataset_internal::PieceFromMesh;
using dataset_internal::PieceUnion;

ObjectSolid::ObjectSolid(const ProceduralObject& object) : object_(object) {
  piece_part_ = object_.PiecePartIndices();
  std::vector<ConvexPiece> pieces;
  for (const auto& mesh : object_.AllPieces()) pieces.push_back(PieceFromMesh(mesh));
  union_ = std::make_unique<PieceUnion>(std::move(pieces));
}

ObjectSolid::ObjectSolid(const std::string& id, const std::string& category,
                         const TriangleMesh& mesh_O) {
  object_.id = id;
  object_.category = category;
  object_.parts.push_back({"object", {mesh_O}});
  object_.affordances.push_back({"grasp", true, {"object"}, {"object"}});
  piece_part_ = {0};
  caster_ = std::make_unique<dataset_internal::MeshRayCaster>(mesh_O);
}

ObjectSolid::~ObjectSolid() = default;

const PieceUnion& ObjectSolid::pieces() const {
  if (!union_) throw std::logic_error("ObjectSolid::pieces: a mesh-backed solid has no pieces");
  return *union_;
}

void ObjectSolid::RayExits(const Eigen::Vector3d& p, const Eigen::Vector3d& d,
                           std::vector<std::pair<double, Eigen::Vector3d>>* exits) const {
  if (caster_) {
    // Skip the start triangle itself: 1 um is far below any wall a gripper could pinch.
    caster_->RayExits(p, d, 1e-6, exits);
  } else {
    union_->RayExits(p, d, exits);
  }
}

SurfaceSamples SampleSurface(const ObjectSolid& solid, size_t count, uint64_t seed) {
  AreaWeightedSampler triangles;
  std::vector<int> triangle_piece;  // per added triangle
  const std::vector<TriangleMesh> meshes = solid.object().AllPieces();
  for (size_t k = 0; k < meshes.size(); ++k) {
    for (const auto& t : meshes[k].triangles) {
      if (triangles.Add(meshes[k].vertices[t[0]], meshes[k].vertices[t[1]],
                        meshes[k].vertices[t[2]])) {
        triangle_piece.push_back(static_cast<int>(k));
      }
    }
  }
  SurfaceSamples out;
  if (triangles.size() == 0) return out;
  Rng rng(seed);
  // Faces shared by touching pieces are inside the union: reject points within this distance
  // of another piece (it also trims a sub-millimetre band along outer seams, harmlessly).
  constexpr double kSeamTolerance = 2e-4;
  const size_t max_draws = 50 * count + 1000;
  for (size_t draw = 0; draw < max_draws && out.p_O.size() < count; ++draw) {
    const AreaWeightedSampler::Sample s = triangles.Draw(rng);
    const int piece = triangle_piece[s.triangle];
    if (!solid.mesh_backed() && solid.pieces().InsideOther(s.p, piece, kSeamTolerance)) continue;
    out.p_O.push_back(s.p);
    out.n_O.push_back(triangles.Normal(s.triangle));
    out.part.push_back(solid.piece_part()[piece]);
  }
  return out;
}

LabelledCloud MakeLabelledCloud(const ProceduralObject& object, const SurfaceSamples& dense,
                                size_t n_points) {
  const std::vector<size_t> chosen = FarthestPointIndices(dense.p_O, n_points);
  LabelledCloud cloud;
  for (size_t i : chosen) {
    cloud.points.push_back(dense.p_O[i].cast<float>());
    cloud.normals.push_back(dense.n_O[i].cast<float>());
  }
  for (const AffordanceSpec& spec : object.affordances) {
    AffordanceLabels labels;
    labels.text = spec.text;
    labels.grasp_type = spec.grasp_type;
    auto mask = [&](const std::vector<std::string>& parts) {
      std::vector<bool> in_part(object.parts.size(), false);
      for (const auto& name : parts) {
        const int index = object.FindPart(name);
        if (index >= 0) in_part[index] = true;
      }
      std::vector<uint8_t> out;
      for (size_t i : chosen) out.push_back(in_part[dense.part[i]] ? 1 : 0);
      return out;
    };
    labels.region = mask(spec.region_parts);
    labels.grasp_region = mask(spec.grasp_parts);
    cloud.affordances.push_back(std::move(labels));
  }
  return cloud;
}

namespace {

struct OpenBox {
  Eigen::Isometry3d X_BG;       // G -> box frame
  Eigen::Vector3d half_extent;  // inflated
};

std::vector<OpenBox> OpenGripperBoxes(const GripperModel& gripper, double margin_m) {
  std::vector<OpenBox> boxes;
  for (const auto& [X_GB, size] : gripper.CollisionBoxesInG(gripper.min_angle())) {
    boxes.push_back({X_GB.inverse(), 0.5 * size + Eigen::Vector3d::Constant(margin_m)});
  }
  return boxes;
}

bool Overlaps(const std::vector<OpenBox>& boxes, const Eigen::Isometry3d& X_OG,
              const std::vector<Eigen::Vector3d>& surface_O) {
  const Eigen::Isometry3d X_GO = X_OG.inverse();
  for (const auto& p_O : surface_O) {
    const Eigen::Vector3d p_G = X_GO * p_O;
    for (const auto& box : boxes) {
      const Eigen::Vector3d p_B = box.X_BG * p_G;
      if ((p_B.cwiseAbs().array() <= box.half_extent.array()).all()) return true;
    }
  }
  return false;
}

}  // namespace

bool GripperOverlapsSurface(const GripperModel& gripper, const Eigen::Isometry3d& X_OG,
                            const std::vector<Eigen::Vector3d>& surface_O, double margin_m) {
  return Overlaps(OpenGripperBoxes(gripper, margin_m), X_OG, surface_O);
}

std::vector<GraspCandidate> SampleAntipodalCandidates(
    const ObjectSolid& solid, const SurfaceSamples& surface, const GripperModel& gripper, int count,
    uint64_t seed, const AntipodalOptions& options, SamplerCounts* counts,
    const std::vector<uint8_t>* preferred) {
  SamplerCounts local;
  SamplerCounts& c = counts ? *counts : local;
  std::vector<GraspCandidate> candidates;
  if (surface.p_O.empty() || count <= 0) return candidates;
  const std::vector<OpenBox> boxes = OpenGripperBoxes(gripper, options.precheck_margin_m);
  const double max_width = gripper.Opening(gripper.min_angle()) - options.width_clearance_m;
  const double pad_thickness = gripper.pad_size_m().x();
  const double cos_max = std::cos(options.max_normal_angle_rad);
  std::vector<size_t> preferred_indices;
  if (preferred != nullptr) {
    for (size_t i = 0; i < preferred->size() && i < surface.p_O.size(); ++i) {
      if ((*preferred)[i]) preferred_indices.push_back(i);
    }
  }
  Rng rng(seed);
  const long max_attempts = static_cast<long>(count) * options.max_attempts_per_candidate;
  for (long attempt = 0; attempt < max_attempts && static_cast<int>(candidates.size()) < count;
       ++attempt) {
    ++c.attempts;
    const bool from_preferred = rng.Uniform() < options.preferred_fraction;
    const size_t any = rng.UniformInt(surface.p_O.size());
    const size_t i = from_preferred && !preferred_indices.empty()
                         ? preferred_indices[any % preferred_indices.size()]
                         : any;
    const Eigen::Vector3d p = surface.p_O[i];
    const Eigen::Vector3d d = -surface.n_O[i];
    const bool flip = rng.Uniform() < 0.5;
    // Any exit within the stroke with an antiparallel normal: for a hollow vessel that is the
    // wall pinch (inner face) or the wrap across the whole vessel (far outer face).
    std::vector<std::pair<double, Eigen::Vector3d>> exits;
    solid.RayExits(p, d, &exits);
    std::vector<std::pair<double, Eigen::Vector3d>> in_stroke, antipodal;
    for (const auto& e : exits) {
      if (e.first >= options.min_width_m && e.first <= max_width) in_stroke.push_back(e);
    }
    for (const auto& e : in_stroke) {
      if (e.second.dot(d) >= cos_max) antipodal.push_back(e);
    }
    const size_t pick = rng.UniformInt(16);  // drawn every attempt: a fixed stream per attempt
    if (in_stroke.empty()) {
      ++c.no_opposite_surface;
      continue;
    }
    if (antipodal.empty()) {
      ++c.not_antipodal;
      continue;
    }
    const double width = antipodal[pick % antipodal.size()].first;
    GraspCandidate g;
    g.p_O_entry = p;
    g.p_O_exit = p + width * d;
    g.width_m = width;
    const Eigen::Vector3d x = flip ? Eigen::Vector3d(-d) : d;
    Eigen::Vector3d helper =
        std::abs(x.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
    const Eigen::Vector3d u = x.cross(helper).normalized();
    const Eigen::Vector3d v = x.cross(u);
    const Eigen::Vector3d centre = 0.5 * (g.p_O_entry + g.p_O_exit);
    // Where the pad centres will be when they reach the surfaces (they move forward while
    // closing).
    const double contact_depth = gripper.DepthForHalfSpan(0.5 * width + 0.5 * pad_thickness);
    // Roll the approach about the closing axis (and shift the depth) until the open gripper
    // clears the object; keep the last try if none does (recorded as a pre-check collision).
    g.precheck_collision = true;
    for (int roll = 0; roll < options.approach_tries && g.precheck_collision; ++roll) {
      const double phi = rng.Uniform(0.0, 2.0 * M_PI);
      const double depth =
          contact_depth + rng.Uniform(options.depth_offset_min_m, options.depth_offset_max_m);
      const Eigen::Vector3d z = std::cos(phi) * u + std::sin(phi) * v;
      const Eigen::Vector3d y = z.cross(x);
      g.X_OG.linear().col(0) = x;
      g.X_OG.linear().col(1) = y;
      g.X_OG.linear().col(2) = z;
      g.X_OG.translation() = centre - depth * z;
      g.precheck_collision = Overlaps(boxes, g.X_OG, surface.p_O);
    }
    if (g.precheck_collision) ++c.precheck_collisions;
    candidates.push_back(g);
  }
  return candidates;
}

std::vector<uint8_t> GraspRegionMask(const ProceduralObject& object,
                                     const SurfaceSamples& surface) {
  std::vector<bool> in_grasp_region(object.parts.size(), false);
  for (const auto& spec : object.affordances) {
    for (const auto& name : spec.grasp_parts) {
      const int index = object.FindPart(name);
      if (index >= 0) in_grasp_region[index] = true;
    }
  }
  std::vector<uint8_t> mask;
  for (int part : surface.part) mask.push_back(in_grasp_region[part] ? 1 : 0);
  return mask;
}

}  // namespace affordbench
