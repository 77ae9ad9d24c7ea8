// Procedural categories. Each generator draws its proportions from Rng(seed), builds parts from
// convex pieces (convex_geometry.h), and the object is then centred on its bounding box.
// Vessels (mug, cup, bowl, pan) are hollow: a base disc plus a ring of wall sectors, the top
// band of which is the "rim" part, so they can be pinched at the wall and really contain.
#include "affordbench/sim/procedural.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>

#include "affordbench/core/error.h"
#include "affordbench/core/random.h"
#include "convex_geometry.h"
#include "procedural_v2.h"

namespace affordbench {

using dataset_internal::AnnularSector;
using dataset_internal::Bar;
using dataset_internal::Box;
using dataset_internal::ExtrudedPolygon;
using dataset_internal::Frustum;

int ProceduralObject::FindPart(const std::string& name) const {
  for (size_t i = 0; i < parts.size(); ++i) {
    if (parts[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

std::vector<TriangleMesh> ProceduralObject::AllPieces() const {
  std::vector<TriangleMesh> all;
  for (const auto& part : parts) all.insert(all.end(), part.pieces.begin(), part.pieces.end());
  return all;
}

std::vector<int> ProceduralObject::PiecePartIndices() const {
  std::vector<int> indices;
  for (size_t i = 0; i < parts.size(); ++i)
    indices.insert(indices.end(), parts[i].pieces.size(), i);
  return indices;
}

namespace {

using Vec3 = Eigen::Vector3d;
using Vec2 = Eigen::Vector2d;

Eigen::Isometry3d Translation(double x, double y, double z) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Vec3(x, y, z);
  return X;
}

// Local z onto `axis` (rotation about the perpendicular), then translation.
Eigen::Isometry3d AlongAxis(const Vec3& axis, const Vec3& origin) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() =
      Eigen::Quaterniond::FromTwoVectors(Vec3::UnitZ(), axis.normalized()).toRotationMatrix();
  X.translation() = origin;
  return X;
}

AffordanceSpec Spec(const std::string& text, bool grasp_type, std::vector<std::string> region,
                    std::vector<std::string> grasp) {
  return AffordanceSpec{text, grasp_type, std::move(region), std::move(grasp)};
}

// A hollow vessel of `segments` wall sectors standing on z = 0: outer radius r0 at the bottom,
// r1 at height h; the top `rim_h` of the wall is the part "rim".
void AddVessel(ProceduralObject& o, double r0, double r1, double h, double wall, double base,
               double rim_h, int segments) {
  ProceduralPart base_part{"base", {Frustum(r0, r0 + (r1 - r0) * base / h, 0.0, base, segments)}};
  ProceduralPart wall_part{"wall", {}};
  ProceduralPart rim_part{"rim", {}};
  auto radius = [&](double z) { return r0 + (r1 - r0) * z / h; };
  const double z_rim = h - rim_h;
  for (int i = 0; i < segments; ++i) {
    const double a0 = 2.0 * M_PI * i / segments;
    const double a1 = 2.0 * M_PI * (i + 1) / segments;
    // Sectors are polygonal: keep the inner corners inside the outer chord's polygon.
    wall_part.pieces.push_back(AnnularSector(radius(base) - wall, radius(base),
                                             radius(z_rim) - wall, radius(z_rim), a0, a1, base,
                                             z_rim));
    rim_part.pieces.push_back(AnnularSector(radius(z_rim) - wall, radius(z_rim), radius(h) - wall,
                                            radius(h), a0, a1, z_rim, h));
  }
  o.parts.push_back(std::move(base_part));
  o.parts.push_back(std::move(wall_part));
  o.parts.push_back(std::move(rim_part));
}

// A handle as a chain of bars through `points` (in the x-z plane at y = 0).
std::vector<TriangleMesh> BarChain(const std::vector<Vec3>& points, double thickness,
                                   double width) {
  std::vector<TriangleMesh> pieces;
  for (size_t i = 0; i + 1 < points.size(); ++i) {
    pieces.push_back(Bar(points[i], points[i + 1], thickness, width,
                         Vec3::UnitY().cross(points[i + 1] - points[i]), 0.5 * thickness));
  }
  return pieces;
}

// Side handle on +x of a vessel: `round` = arc, else a squared "D".
std::vector<TriangleMesh> SideHandle(Rng& rng, double attach_x, double z_low, double z_high,
                                     double reach, double thickness, double width, bool round) {
  std::vector<Vec3> points;
  if (round) {
    const int n = 6;
    const double zc = 0.5 * (z_low + z_high), rz = 0.5 * (z_high - z_low);
    for (int i = 0; i <= n; ++i) {
      const double a = -0.5 * M_PI + M_PI * i / n;
      points.emplace_back(attach_x - 0.004 + (reach + 0.004) * std::cos(a), 0.0,
                          zc - rz * std::sin(a));
    }
  } else {
    const double corner = rng.Uniform(0.2, 0.35) * reach;
    points = {{attach_x - 0.004, 0, z_high},          {attach_x + reach - corner, 0, z_high},
              {attach_x + reach, 0, z_high - corner}, {attach_x + reach, 0, z_low + corner},
              {attach_x + reach - corner, 0, z_low},  {attach_x - 0.004, 0, z_low}};
  }
  return BarChain(points, thickness, width);
}

// A straight grip along +x from x0 to x1: a box or an octagonal prism.
TriangleMesh Grip(double x0, double x1, double width, double thickness, bool octagonal,
                  double y = 0.0, double z = 0.0) {
  if (!octagonal) {
    return Box(Vec3(0.5 * (x1 - x0), 0.5 * width, 0.5 * thickness),
               Translation(0.5 * (x0 + x1), y, z));
  }
  std::vector<Vec2> octagon;
  for (int i = 0; i < 8; ++i) {
    const double a = M_PI / 8 + M_PI / 4 * i;
    octagon.emplace_back(0.5 * width * std::cos(a), 0.5 * thickness * std::sin(a));
  }
  // Local z along +x: columns (y, z, x).
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() << 0, 0, 1, 1, 0, 0, 0, 1, 0;
  X.translation() = Vec3(0, y, z);
  return ExtrudedPolygon(octagon, x0, x1, X);
}

// Flat plate (polygon in x-y) with thickness along z, centred at z.
TriangleMesh Plate(const std::vector<Vec2>& polygon, double thickness, double z = 0.0) {
  return ExtrudedPolygon(polygon, z - 0.5 * thickness, z + 0.5 * thickness);
}

// ---- categories -------------------------------------------------------------------------

void MakeMug(ProceduralObject& o, Rng& rng) {
  const double r0 = rng.Uniform(0.030, 0.038), r1 = r0 * rng.Uniform(1.0, 1.1);
  const double h = rng.Uniform(0.075, 0.11);
  AddVessel(o, r0, r1, h, rng.Uniform(0.004, 0.006), 0.006, rng.Uniform(0.008, 0.012), 16);
  const bool round = rng.Uniform() < 0.5;
  const double z_low = h * rng.Uniform(0.15, 0.3), z_high = h * rng.Uniform(0.7, 0.85);
  o.parts.push_back(
      {"handle", SideHandle(rng, 0.5 * (r0 + r1), z_low, z_high, rng.Uniform(0.022, 0.032),
                            rng.Uniform(0.008, 0.012), rng.Uniform(0.012, 0.02), round)});
}

void MakeCup(ProceduralObject& o, Rng& rng) {
  const double r0 = rng.Uniform(0.022, 0.03), r1 = std::min(0.041, r0 * rng.Uniform(1.15, 1.4));
  AddVessel(o, r0, r1, rng.Uniform(0.07, 0.12), rng.Uniform(0.0025, 0.004), 0.004,
            rng.Uniform(0.008, 0.012), 16);
}

void MakeBowl(ProceduralObject& o, Rng& rng) {
  const double r0 = rng.Uniform(0.03, 0.045), r1 = rng.Uniform(0.06, 0.09);
  AddVessel(o, r0, r1, rng.Uniform(0.04, 0.07), rng.Uniform(0.003, 0.006), 0.005,
            rng.Uniform(0.008, 0.012), 20);
}

void MakePan(ProceduralObject& o, Rng& rng) {
  const double r0 = rng.Uniform(0.055, 0.07), r1 = r0 + rng.Uniform(0.008, 0.015);
  const double h = rng.Uniform(0.03, 0.05);
  AddVessel(o, r0, r1, h, rng.Uniform(0.003, 0.005), 0.005, rng.Uniform(0.006, 0.01), 20);
  const double length = rng.Uniform(0.10, 0.13), rise = rng.Uniform(0.0, 0.02);
  const double x0 = -(0.5 * (r0 + r1) - 0.004);
  o.parts.push_back(
      {"handle",
       {Bar(Vec3(x0, 0, 0.6 * h), Vec3(x0 - length, 0, 0.6 * h + rise), rng.Uniform(0.010, 0.014),
            rng.Uniform(0.018, 0.026), Vec3::UnitZ(), 0.0)}});
}

void MakeBottle(ProceduralObject& o, Rng& rng) {
  const int n = 16;
  const double r_body = rng.Uniform(0.025, 0.037), h_body = rng.Uniform(0.09, 0.17);
  const double h_shoulder = rng.Uniform(0.02, 0.04), r_neck = rng.Uniform(0.010, 0.015);
  const double h_neck = rng.Uniform(0.015, 0.035);
  const double r_cap = r_neck + rng.Uniform(0.001, 0.003), h_cap = rng.Uniform(0.012, 0.022);
  double z = 0.0;
  o.parts.push_back({"body", {Frustum(r_body, r_body, z, z + h_body, n)}});
  z += h_body;
  o.parts.push_back({"shoulder", {Frustum(r_body, r_neck, z, z + h_shoulder, n)}});
  z += h_shoulder;
  o.parts.push_back({"neck", {Frustum(r_neck, r_neck, z, z + h_neck, n)}});
  z += h_neck;
  o.parts.push_back({"cap", {Frustum(r_cap, r_cap, z - 0.004, z + h_cap, n)}});
}

void MakeKnife(ProceduralObject& o, Rng& rng) {
  const double lh = rng.Uniform(0.09, 0.12), hw = rng.Uniform(0.018, 0.025);
  const double ht = rng.Uniform(0.012, 0.018);
  const double lb = rng.Uniform(0.10, 0.16), bw = rng.Uniform(0.02, 0.035);
  const double bt = rng.Uniform(0.0025, 0.004);
  o.parts.push_back({"handle", {Grip(-lh, 0.0, hw, ht, rng.Uniform() < 0.5)}});
  const double spine = 0.3 * hw, x_tip = 0.8 * lb, taper = rng.Uniform(0.7, 0.95);
  o.parts.push_back(
      {"blade",
       {Plate({{-0.005, spine}, {-0.005, spine - bw}, {x_tip, spine - taper * bw}, {x_tip, spine}},
              bt)}});
  o.parts.push_back(
      {"tip",
       {Plate({{x_tip - 0.001, spine}, {x_tip - 0.001, spine - taper * bw}, {lb, spine - 0.002}},
              bt)}});
}

void MakeHammer(ProceduralObject& o, Rng& rng) {
  const double lh = rng.Uniform(0.18, 0.25);
  const double hx = rng.Uniform(0.025, 0.035), hz = rng.Uniform(0.025, 0.035);
  const double hy = rng.Uniform(0.08, 0.12);
  o.parts.push_back(
      {"handle",
       {Grip(0.0, lh, rng.Uniform(0.022, 0.03), rng.Uniform(0.016, 0.024), rng.Uniform() < 0.5)}});
  o.parts.push_back(
      {"head",
       {Box(Vec3(0.5 * hx, 0.5 * hy, 0.5 * hz), Translation(lh + 0.5 * hx - 0.004, 0, 0))}});
}

void MakeScissors(ProceduralObject& o, Rng& rng) {
  const double t = rng.Uniform(0.006, 0.009);
  const double lb = rng.Uniform(0.07, 0.11), bw = rng.Uniform(0.014, 0.02);
  const double x_tip = 0.8 * lb;
  o.parts.push_back(
      {"blade",
       {Plate({{0.0, 0.5 * bw}, {0.0, -0.5 * bw}, {x_tip, -0.25 * bw}, {x_tip, 0.25 * bw}}, t)}});
  o.parts.push_back(
      {"tip", {Plate({{x_tip - 0.001, 0.25 * bw}, {x_tip - 0.001, -0.25 * bw}, {lb, 0.0}}, t)}});
  o.parts.push_back({"pivot", {Frustum(0.006, 0.006, -0.5 * t - 0.001, 0.5 * t + 0.001, 10)}});
  ProceduralPart handle{"handle", {}};
  const double ring_x = -rng.Uniform(0.035, 0.05), ring_y = rng.Uniform(0.014, 0.02);
  const double rx = rng.Uniform(0.012, 0.018), ry = rng.Uniform(0.01, 0.014);
  const double bar = rng.Uniform(0.004, 0.006);
  for (double side : {-1.0, 1.0}) {
    const Vec3 centre(ring_x, side * ring_y, 0.0);
    std::vector<Vec3> ring;
    for (int i = 0; i <= 8; ++i) {
      const double a = 2.0 * M_PI * i / 8;
      ring.emplace_back(centre + Vec3(rx * std::cos(a), ry * std::sin(a), 0.0));
    }
    for (size_t i = 0; i + 1 < ring.size(); ++i) {
      handle.pieces.push_back(
          Bar(ring[i], ring[i + 1], bar, t, Vec3::UnitZ().cross(ring[i + 1] - ring[i]), 0.5 * bar));
    }
    handle.pieces.push_back(Bar(centre + Vec3(rx, 0, 0), Vec3(0.0, side * 0.003, 0.0), bar, t,
                                Vec3::UnitY(), 0.5 * bar));
  }
  o.parts.push_back(std::move(handle));
}

void MakeSpatula(ProceduralObject& o, Rng& rng) {
  const double lh = rng.Uniform(0.10, 0.14);
  o.parts.push_back({"handle",
                     {Grip(-lh, 0.0, rng.Uniform(0.018, 0.025), rng.Uniform(0.012, 0.018),
                           rng.Uniform() < 0.5)}});
  const double ln = rng.Uniform(0.03, 0.05);
  o.parts.push_back(
      {"neck", {Box(Vec3(0.5 * ln + 0.004, 0.006, 0.002), Translation(0.5 * ln, 0, 0))}});
  const double l = rng.Uniform(0.06, 0.09), w = rng.Uniform(0.05, 0.08);
  const double t = rng.Uniform(0.002, 0.004), c = rng.Uniform(0.005, 0.015);
  const double x0 = ln - 0.002;
  o.parts.push_back({"head",
                     {Plate({{x0, -0.3 * w},
                             {x0 + c, -0.5 * w},
                             {x0 + l - c, -0.5 * w},
                             {x0 + l, -0.5 * w + c},
                             {x0 + l, 0.5 * w - c},
                             {x0 + l - c, 0.5 * w},
                             {x0 + c, 0.5 * w},
                             {x0, 0.3 * w}},
                            t)}});
}

void MakeScrewdriver(ProceduralObject& o, Rng& rng) {
  const double lh = rng.Uniform(0.08, 0.11), r = rng.Uniform(0.012, 0.017);
  const double taper = rng.Uniform(0.75, 0.95);
  const int sides = rng.Uniform() < 0.5 ? 6 : 12;
  o.parts.push_back(
      {"handle", {Frustum(r * taper, r, -lh, 0.0, sides, AlongAxis(Vec3::UnitX(), Vec3::Zero()))}});
  const double rs = rng.Uniform(0.0025, 0.004), ls = rng.Uniform(0.07, 0.13);
  o.parts.push_back(
      {"shaft", {Frustum(rs, rs, -0.003, ls, 8, AlongAxis(Vec3::UnitX(), Vec3::Zero()))}});
  const double lt = 0.008;
  o.parts.push_back(
      {"tip", {Box(Vec3(0.5 * lt, rs, 0.6 * rs), Translation(ls + 0.5 * lt - 0.001, 0, 0))}});
}

void MakeKettle(ProceduralObject& o, Rng& rng) {
  const int n = 16;
  const double r0 = rng.Uniform(0.05, 0.065), r1 = r0 * rng.Uniform(0.75, 0.9);
  const double h = rng.Uniform(0.10, 0.14);
  o.parts.push_back({"body", {Frustum(r0, r1, 0.0, h, n)}});
  const double lid_r = r1 * rng.Uniform(0.6, 0.8);
  o.parts.push_back({"lid",
                     {Frustum(lid_r, lid_r * 0.9, h - 0.002, h + 0.008, n),
                      Frustum(0.008, 0.006, h + 0.007, h + 0.02, 8)}});
  // Spout on -x, tilted up.
  const double angle = rng.Uniform(0.6, 0.9), length = rng.Uniform(0.05, 0.07);
  const Vec3 axis(-std::cos(angle), 0.0, std::sin(angle));
  const Vec3 root(-(r0 + r1) * 0.5 + 0.01, 0.0, h * 0.35);
  o.parts.push_back({"spout", {Frustum(0.014, 0.006, 0.0, length, 10, AlongAxis(axis, root))}});
  if (rng.Uniform() < 0.5) {
    // Arched top handle from front to back.
    const double top = h + rng.Uniform(0.05, 0.07), span = r1 * 0.7;
    std::vector<Vec3> points;
    for (int i = 0; i <= 6; ++i) {
      const double a = M_PI * i / 6;
      points.emplace_back(-span * std::cos(a), 0.0, h - 0.006 + (top - h) * std::sin(a));
    }
    o.parts.push_back({"handle", BarChain(points, 0.012, 0.02)});
  } else {
    o.parts.push_back({"handle", SideHandle(rng, 0.5 * (r0 + r1) - 0.006, h * 0.25, h * 0.85,
                                            rng.Uniform(0.03, 0.04), 0.012, 0.02, true)});
  }
}

struct Category {
  std::function<void(ProceduralObject&, Rng&)> make;
  std::vector<AffordanceSpec> affordances;
};

const std::map<std::string, Category>& Categories() {
  static const std::map<std::string, Category> kCategories = {
      {"mug",
       {MakeMug,
        {Spec("grasp", true, {"handle"}, {"handle"}), Spec("wrap grasp", true, {"wall"}, {"wall"}),
         Spec("contain", false, {"base", "wall"}, {"handle", "wall"}),
         Spec("pour", false, {"rim"}, {"handle"})}}},
      {"cup",
       {MakeCup,
        {Spec("grasp", true, {"wall", "rim"}, {"wall", "rim"}),
         Spec("wrap grasp", true, {"wall"}, {"wall"}),
         Spec("contain", false, {"base", "wall"}, {"wall"}),
         Spec("pour", false, {"rim"}, {"wall"})}}},
      {"bowl",
       {MakeBowl,
        {Spec("grasp", true, {"rim", "wall"}, {"rim", "wall"}),
         Spec("contain", false, {"base", "wall"}, {"rim", "wall"}),
         Spec("pour", false, {"rim"}, {"wall"})}}},
      {"pan",
       {MakePan,
        {Spec("grasp", true, {"handle"}, {"handle"}),
         Spec("contain", false, {"base", "wall"}, {"handle"}),
         Spec("pour", false, {"rim"}, {"handle"})}}},
      {"bottle",
       {MakeBottle,
        {Spec("open", true, {"cap"}, {"cap"}),
         Spec("grasp", true, {"neck", "body"}, {"neck", "body"}),
         Spec("wrap grasp", true, {"body"}, {"body"}),
         Spec("contain", false, {"body", "shoulder"}, {"body", "neck"}),
         Spec("pour", false, {"neck"}, {"body"})}}},
      {"knife",
       {MakeKnife,
        {Spec("grasp", true, {"handle"}, {"handle"}),
         Spec("grasp to cut", true, {"handle"}, {"handle"}),
         Spec("cut", false, {"blade"}, {"handle"}), Spec("stab", false, {"tip"}, {"handle"})}}},
      {"hammer",
       {MakeHammer,
        {Spec("grasp", true, {"handle"}, {"handle"}), Spec("pound", false, {"head"}, {"handle"})}}},
      {"scissors",
       {MakeScissors,
        {Spec("grasp", true, {"handle"}, {"handle"}), Spec("cut", false, {"blade"}, {"handle"}),
         Spec("stab", false, {"tip"}, {"handle"})}}},
      {"spatula",
       {MakeSpatula,
        {Spec("grasp", true, {"handle"}, {"handle"}),
         Spec("support", false, {"head"}, {"handle"})}}},
      {"screwdriver",
       {MakeScrewdriver,
        {Spec("grasp", true, {"handle"}, {"handle"}), Spec("screw", false, {"tip"}, {"handle"})}}},
      {"kettle",
       {MakeKettle,
        {Spec("grasp", true, {"handle"}, {"handle"}), Spec("contain", false, {"body"}, {"handle"}),
         Spec("pour", false, {"spout"}, {"handle"}), Spec("open", true, {"lid"}, {"lid"})}}},
  };
  return kCategories;
}

const Category& FindCategory(const std::string& category) {
  const auto& all = Categories();
  const auto it = all.find(category);
  if (it == all.end()) {
    std::string known;
    for (const auto& [name, unused] : all) known += (known.empty() ? "" : ", ") + name;
    throw InputError("category", "",
                     "unknown procedural category '" + category + "'; known: " + known);
  }
  return it->second;
}

}  // namespace

const std::vector<std::string>& ProceduralCategories() {
  static const std::vector<std::string> kNames = [] {
    std::vector<std::string> names;
    for (const auto& [name, unused] : Categories()) names.push_back(name);
    return names;
  }();
  return kNames;
}

std::vector<AffordanceSpec> CategoryAffordances(const std::string& category) {
  return FindCategory(category).affordances;
}

const char* ShapeFamilyName(ShapeFamily shapes) { return shapes == ShapeFamily::kV2 ? "v2" : "v1"; }

ShapeFamily ParseShapeFamily(const std::string& text, const std::string& where,
                             const std::string& key) {
  if (text == "v1") return ShapeFamily::kV1;
  if (text == "v2") return ShapeFamily::kV2;
  throw InputError(where, key, "expected v1 or v2, got '" + text + "'");
}

std::string ProceduralGeneratorName(const std::string& category, ShapeFamily shapes) {
  return (shapes == ShapeFamily::kV2 ? "procedural-v2/" : "procedural/") + category;
}

ShapeFamily ShapeFamilyOfGenerator(const std::string& generator) {
  return generator.rfind("procedural-v2/", 0) == 0 ? ShapeFamily::kV2 : ShapeFamily::kV1;
}

ProceduralObject GenerateProceduralObject(const std::string& category, uint64_t seed,
                                          const std::string& id, ShapeFamily shapes) {
  const Category& spec = FindCategory(category);
  ProceduralObject object;
  object.id = id;
  object.category = category;
  object.seed = seed;
  Rng rng(seed);
  if (shapes == ShapeFamily::kV2) {
    dataset_internal::MakeProceduralV2(category, object, rng);
  } else {
    spec.make(object, rng);
  }
  object.affordances = spec.affordances;
  // Canonical frame: centred on the bounding box (z up is how the generators build).
  Eigen::AlignedBox3d bounds;
  for (const auto& part : object.parts) {
    for (const auto& piece : part.pieces) {
      for (const auto& v : piece.vertices) bounds.extend(v);
    }
  }
  const Eigen::Vector3d centre = bounds.center();
  for (auto& part : object.parts) {
    for (auto& piece : part.pieces) {
      for (auto& v : piece.vertices) v -= centre;
    }
  }
  return object;
}

}  // namespace affordbench
