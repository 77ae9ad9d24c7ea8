// The v2 shape family (sim/src/dataset/README.md, "Shape families"): per category several
// sub-shapes (body profiles, cross-sections, handle, head and blade kinds) and overall sizes
// spanning the paper's 5-30 cm where the category allows. Parts are built from closed convex
// pieces as in v1 and carry v1's part names. The v1 builders (procedural.cpp) are untouched.
#include "procedural_v2.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>

#include "convex_geometry.h"

namespace affordbench {
namespace dataset_internal {
namespace {

using Vec3 = Eigen::Vector3d;
using Vec2 = Eigen::Vector2d;

Eigen::Isometry3d Translation(double x, double y, double z) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Vec3(x, y, z);
  return X;
}

Eigen::Isometry3d RotZ(double angle) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Eigen::AngleAxisd(angle, Vec3::UnitZ()).toRotationMatrix();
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

// Local z along +x: columns (y, z, x), so a polygon's local x is O's y and its local y is O's z.
Eigen::Isometry3d AlongX(double y = 0.0, double z = 0.0) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() << 0, 0, 1, 1, 0, 0, 0, 1, 0;
  X.translation() = Vec3(0, y, z);
  return X;
}

int Pick(Rng& rng, int n) { return static_cast<int>(rng.UniformInt(static_cast<uint64_t>(n))); }

// An ellipse (half axes a, b) as an n-gon.
std::vector<Vec2> Ellipse(double a, double b, int n, double phase = 0.0) {
  std::vector<Vec2> polygon;
  for (int i = 0; i < n; ++i) {
    const double angle = phase + 2.0 * M_PI * i / n;
    polygon.emplace_back(a * std::cos(angle), b * std::sin(angle));
  }
  return polygon;
}

// A rectangle (half sides a, b) with its corners cut by c.
std::vector<Vec2> ChamferedRect(double a, double b, double c) {
  return {{a, -(b - c)}, {a, b - c},     {a - c, b},     {-(a - c), b},
          {-a, b - c},   {-a, -(b - c)}, {-(a - c), -b}, {a - c, -b}};
}

// A straight grip from x0 to x1 along +x centred at (y, z): a box, an octagonal prism, or an
// octagonal prism tapering from `taper` x its size at x0 to 1 at x1.
TriangleMesh GripV2(int kind, double x0, double x1, double width, double thickness,
                    double taper = 1.0, double y = 0.0, double z = 0.0) {
  if (kind == 0) {
    return Box(Vec3(0.5 * (x1 - x0), 0.5 * width, 0.5 * thickness),
               Translation(0.5 * (x0 + x1), y, z));
  }
  const std::vector<Vec2> octagon = Ellipse(0.5 * width, 0.5 * thickness, 8, M_PI / 8);
  if (kind == 1) return ExtrudedPolygon(octagon, x0, x1, AlongX(y, z));
  return TaperedPolygon(octagon, taper, 1.0, x0, x1, AlongX(y, z));
}

// Flat plate (polygon in x-y) with thickness along z, centred at z.
TriangleMesh Plate(const std::vector<Vec2>& polygon, double thickness, double z = 0.0) {
  return ExtrudedPolygon(polygon, z - 0.5 * thickness, z + 0.5 * thickness);
}

// A chain of bars through `points` (x-z plane, y = 0): joints overlap by half the thickness,
// the two ends are extended by `end_extend` (into what they attach to).
std::vector<TriangleMesh> Chain(const std::vector<Vec3>& points, double thickness, double width,
                                double end_extend) {
  std::vector<TriangleMesh> pieces;
  for (size_t i = 0; i + 1 < points.size(); ++i) {
    const Vec3 dir = (points[i + 1] - points[i]).normalized();
    const double e0 = i == 0 ? end_extend : 0.5 * thickness;
    const double e1 = i + 2 == points.size() ? end_extend : 0.5 * thickness;
    pieces.push_back(Bar(points[i] - e0 * dir, points[i + 1] + e1 * dir, thickness, width,
                         Vec3::UnitY().cross(dir), 0.0));
  }
  return pieces;
}

// ---- vessels ------------------------------------------------------------------------------

// Outer radius as a piecewise-linear function of height (z ascending from 0 to the height).
struct Profile {
  std::vector<double> z, r;
  double height() const { return z.back(); }
  double At(double q) const {
    if (q <= z.front()) return r.front();
    for (size_t i = 1; i < z.size(); ++i) {
      if (q <= z[i]) return r[i - 1] + (r[i] - r[i - 1]) * (q - z[i - 1]) / (z[i] - z[i - 1]);
    }
    return r.back();
  }
  double Max() const { return *std::max_element(r.begin(), r.end()); }
};

Profile Linear(double r0, double r1, double h) { return {{0.0, h}, {r0, r1}}; }

// r(t) for t = z / h in [0, 1], sampled at `knots` + 1 heights.
Profile Curve(const std::function<double(double)>& r_of_t, double h, int knots) {
  Profile p;
  for (int i = 0; i <= knots; ++i) {
    const double t = static_cast<double>(i) / knots;
    p.z.push_back(t * h);
    p.r.push_back(r_of_t(t));
  }
  return p;
}

// A hollow vessel standing on z = 0 along `profile`, with `segments` flat sides (a side, not a
// corner, facing +x): the base disc, the wall bands, and the top `rim_h` of the wall as "rim".
void AddProfileVessel(ProceduralObject& o, const Profile& profile, double wall, double base,
                      double rim_h, int segments) {
  const double phase = M_PI / segments;
  const double h = profile.height();
  const double z_rim = h - rim_h;
  ProceduralPart base_part{
      "base", {Frustum(profile.At(0.0), profile.At(base), 0.0, base, segments, RotZ(phase))}};
  auto bands = [&](double z0, double z1) {
    std::vector<double> zs = {z0};
    for (double z : profile.z) {
      if (z > z0 + 1e-4 && z < z1 - 1e-4) zs.push_back(z);
    }
    zs.push_back(z1);
    std::vector<TriangleMesh> pieces;
    for (size_t k = 0; k + 1 < zs.size(); ++k) {
      const double ra = profile.At(zs[k]), rb = profile.At(zs[k + 1]);
      for (int i = 0; i < segments; ++i) {
        const double a0 = phase + 2.0 * M_PI * i / segments;
        const double a1 = phase + 2.0 * M_PI * (i + 1) / segments;
        pieces.push_back(AnnularSector(ra - wall, ra, rb - wall, rb, a0, a1, zs[k], zs[k + 1]));
      }
    }
    return pieces;
  };
  o.parts.push_back(std::move(base_part));
  o.parts.push_back({"wall", bands(base, z_rim)});
  o.parts.push_back({"rim", bands(z_rim, h)});
}

// Where a side handle's centre line meets a vessel's wall on +x at height z: the middle of the
// wall's flat face.
std::function<double(double)> WallX(const Profile& p, int segments, double inset) {
  const double c = std::cos(M_PI / segments);
  return [p, c, inset](double z) { return p.At(z) * c - inset; };
}

// A side handle on +x from z_high down to z_low, `reach` beyond the wall: 0 loop (a
// semi-ellipse, rounder or squarer), 1 squared D, 2 angular (out and down, straight down, back
// in).
std::vector<TriangleMesh> SideHandleV2(Rng& rng, int kind, const std::function<double(double)>& x,
                                       double z_low, double z_high, double reach, double thickness,
                                       double width) {
  std::vector<Vec3> points;
  const double span = z_high - z_low;
  if (kind == 0) {
    const int n = 8;
    const double zc = 0.5 * (z_low + z_high), rz = 0.5 * span;
    const double power = rng.Uniform(0.55, 1.0);  // < 1: squarer
    for (int i = 0; i <= n; ++i) {
      const double a = -0.5 * M_PI + M_PI * i / n;
      const double z = zc - rz * std::sin(a);
      points.emplace_back(x(z) + reach * std::pow(std::max(0.0, std::cos(a)), power), 0.0, z);
    }
  } else if (kind == 1) {
    const double x_out = std::max(x(z_high), x(z_low)) + reach;
    const double c = rng.Uniform(0.2, 0.4) * std::min(reach, 0.5 * span);
    points = {{x(z_high), 0, z_high}, {x_out - c, 0, z_high}, {x_out, 0, z_high - c},
              {x_out, 0, z_low + c},  {x_out - c, 0, z_low},  {x(z_low), 0, z_low}};
  } else {
    const double x_out = std::max(x(z_high), x(z_low)) + reach;
    const double z_knee = z_high - rng.Uniform(0.3, 0.5) * span;
    points = {{x(z_high), 0, z_high},
              {x(z_high) + 0.35 * reach, 0, z_high},
              {x_out, 0, z_knee},
              {x_out, 0, z_low + 0.15 * span},
              {x(z_low), 0, z_low}};
  }
  return Chain(points, thickness, width, 0.0);
}

void MugV2(ProceduralObject& o, Rng& rng) {
  const int body = Pick(rng, 5);  // straight, tapered, barrel, polygonal, bell
  const double r = rng.Uniform(0.026, 0.046);
  const double h = std::clamp(2.0 * r * rng.Uniform(0.75, 1.7), 0.055, 0.145);
  int n = rng.Uniform() < 0.5 ? 16 : 20;
  Profile p;
  if (body == 0) {
    p = Linear(r, r, h);
  } else if (body == 1) {
    p = Linear(r, r * rng.Uniform(0.8, 1.2), h);
  } else if (body == 2) {
    const double b = rng.Uniform(0.06, 0.14);
    p = Curve([&](double t) { return r * (1.0 + b * std::sin(M_PI * t)); }, h, 5);
  } else if (body == 3) {
    n = rng.Uniform() < 0.5 ? 6 : 8;
    p = Linear(r, r * rng.Uniform(0.95, 1.1), h);
  } else {
    const double flare = rng.Uniform(0.2, 0.35);
    p = Curve([&](double t) { return r * (0.9 + flare * t * t); }, h, 4);
  }
  const double wall = rng.Uniform(0.004, 0.007);
  AddProfileVessel(o, p, wall, 0.006, rng.Uniform(0.008, 0.012), n);
  // Handle: loop, D, angular, or a small ear near the top; attached at varying heights.
  const int handle = Pick(rng, 4);
  double z_high = h * rng.Uniform(0.68, 0.9), z_low = 0.0, reach = 0.0;
  if (handle == 3) {
    z_low = z_high - std::min(0.6 * h, rng.Uniform(0.026, 0.036));
    reach = rng.Uniform(0.017, 0.024);
  } else {
    z_low = std::max(0.1 * h, z_high - std::max(0.03, h * rng.Uniform(0.4, 0.7)));
    reach = rng.Uniform(0.02, 0.036);
  }
  o.parts.push_back(
      {"handle", SideHandleV2(rng, handle == 3 ? 0 : handle, WallX(p, n, 0.5 * wall), z_low, z_high,
                              reach, rng.Uniform(0.008, 0.013), rng.Uniform(0.011, 0.02))});
}

void CupV2(ProceduralObject& o, Rng& rng) {
  const int body = Pick(rng, 6);  // tapered, straight, barrel, polygonal, flared lip, espresso
  double r0 = rng.Uniform(0.02, 0.034);
  double h = rng.Uniform(0.05, 0.16);
  int n = 16;
  Profile p;
  if (body == 0) {
    p = Linear(r0, std::min(0.043, r0 * rng.Uniform(1.15, 1.45)), h);
  } else if (body == 1) {
    p = Linear(r0, r0 * rng.Uniform(0.97, 1.05), h);
  } else if (body == 2) {
    const double b = rng.Uniform(0.06, 0.12);
    p = Curve([&](double t) { return r0 * (1.0 + b * std::sin(M_PI * t)); }, h, 5);
  } else if (body == 3) {
    n = rng.Uniform() < 0.5 ? 6 : 8;
    p = Linear(r0, std::min(0.043, r0 * rng.Uniform(1.0, 1.3)), h);
  } else if (body == 4) {
    const double r_mid = r0 * rng.Uniform(1.0, 1.12);
    p = {{0.0, 0.78 * h, h}, {r0, r_mid, std::min(0.044, r_mid * rng.Uniform(1.12, 1.3))}};
  } else {
    r0 = rng.Uniform(0.022, 0.03);
    h = rng.Uniform(0.05, 0.065);
    p = Linear(r0, r0 * rng.Uniform(1.1, 1.3), h);
  }
  AddProfileVessel(o, p, rng.Uniform(0.0025, 0.004), 0.004, rng.Uniform(0.008, 0.012), n);
}

void BowlV2(ProceduralObject& o, Rng& rng) {
  const int body = Pick(rng, 5);  // conical, rounded, steep, polygonal, shallow dish
  const double r1 = rng.Uniform(0.04, 0.15);
  int n = r1 < 0.08 ? 20 : 28;
  double r0 = r1 * rng.Uniform(0.4, 0.65), h = r1 * rng.Uniform(0.4, 0.75);
  if (body == 2) {
    r0 = r1 * rng.Uniform(0.7, 0.85);
    h = r1 * rng.Uniform(0.5, 0.8);
  } else if (body == 3) {
    n = 8;
  } else if (body == 4) {
    r0 = r1 * rng.Uniform(0.5, 0.75);
    h = r1 * rng.Uniform(0.22, 0.35);
  }
  h = std::clamp(h, 0.03, 0.12);
  const Profile p = body == 1 ? Curve([&](double t) { return r0 + (r1 - r0) * std::sqrt(t); }, h, 5)
                              : Linear(r0, r1, h);
  AddProfileVessel(o, p, rng.Uniform(0.003, 0.006), 0.005, rng.Uniform(0.008, 0.012), n);
}

void PanV2(ProceduralObject& o, Rng& rng) {
  const int body = Pick(rng, 4);  // frying pan, saucepan, saute pan, wok-like
  double r0 = 0, r1 = 0, h = 0;
  Profile p;
  if (body == 0) {
    r0 = rng.Uniform(0.05, 0.11);
    r1 = r0 + rng.Uniform(0.01, 0.025);
    h = rng.Uniform(0.025, 0.05);
  } else if (body == 1) {
    r0 = rng.Uniform(0.045, 0.08);
    r1 = r0 + rng.Uniform(0.0, 0.005);
    h = rng.Uniform(0.06, 0.1);
  } else if (body == 2) {
    r0 = rng.Uniform(0.06, 0.11);
    r1 = r0 + rng.Uniform(0.002, 0.008);
    h = rng.Uniform(0.04, 0.065);
  } else {
    r1 = rng.Uniform(0.07, 0.115);
    r0 = r1 * rng.Uniform(0.45, 0.6);
    h = rng.Uniform(0.04, 0.07);
  }
  p = body == 3 ? Curve([&](double t) { return r0 + (r1 - r0) * std::sqrt(t); }, h, 4)
                : Linear(r0, r1, h);
  const int n = r1 > 0.08 ? 24 : 20;
  const double wall = rng.Uniform(0.003, 0.005);
  AddProfileVessel(o, p, wall, 0.005, rng.Uniform(0.006, 0.01), n);
  // Handle on -x: straight bar, rising bar, octagonal grip, or a neck rising from the wall then
  // a level grip.
  const int handle = Pick(rng, 4);
  const double length = std::max(0.07, std::min(rng.Uniform(0.08, 0.17), 0.29 - 2.0 * r1));
  const double thickness = rng.Uniform(0.010, 0.016), width = rng.Uniform(0.018, 0.028);
  const double z = h * rng.Uniform(0.5, 0.8);
  const double x0 = -WallX(p, n, 0.5 * wall)(z);
  std::vector<TriangleMesh> pieces;
  if (handle == 0 || handle == 1) {
    const double rise = handle == 0 ? 0.0 : rng.Uniform(0.015, 0.04);
    pieces.push_back(
        Bar(Vec3(x0, 0, z), Vec3(x0 - length, 0, z + rise), thickness, width, Vec3::UnitZ(), 0.0));
  } else if (handle == 2) {
    const double tilt = rng.Uniform(0.0, 0.25);
    const std::vector<Vec2> octagon = Ellipse(0.5 * thickness, 0.5 * width, 8, M_PI / 8);
    pieces.push_back(
        ExtrudedPolygon(octagon, -0.002, length,
                        AlongAxis(Vec3(-std::cos(tilt), 0.0, std::sin(tilt)), Vec3(x0, 0.0, z))));
  } else {
    const double up = rng.Uniform(0.015, 0.035), out = rng.Uniform(0.02, 0.035);
    const Vec3 knee(x0 - out, 0.0, z + up);
    pieces = Chain({Vec3(x0, 0, z), knee, Vec3(x0 - length, 0, z + up)}, thickness, width, 0.0);
  }
  o.parts.push_back({"handle", std::move(pieces)});
}

// ---- bottle -------------------------------------------------------------------------------

void BottleV2(ProceduralObject& o, Rng& rng) {
  const double total = rng.Uniform(0.10, 0.30);
  const double r = rng.Uniform(0.018, 0.027) + 0.065 * (total - 0.10);
  // Body cross-section: round, square with cut corners, oval, hexagonal.
  const int section = Pick(rng, 4);
  std::vector<Vec2> polygon;
  double inradius = 0.0;
  if (section == 0) {
    polygon = Ellipse(r, r, 16);
    inradius = r * std::cos(M_PI / 16);
  } else if (section == 1) {
    const double a = r * rng.Uniform(0.8, 0.95);
    polygon = ChamferedRect(a, a, a * rng.Uniform(0.15, 0.35));
    inradius = a;
  } else if (section == 2) {
    const double b = r * rng.Uniform(0.55, 0.8);
    polygon = Ellipse(r, b, 16);
    inradius = b * std::cos(M_PI / 16);
  } else {
    polygon = Ellipse(r, r, 6);
    inradius = r * std::cos(M_PI / 6);
  }
  // Neck: short, long (wine) or tapered; cap: plain or a stepped sports cap.
  const int neck_kind = Pick(rng, 3);
  const double r_neck = std::min(rng.Uniform(0.009, 0.016), 0.7 * inradius);
  double r_neck_base = r_neck, h_neck = rng.Uniform(0.01, 0.025);
  if (neck_kind == 1) h_neck = rng.Uniform(0.035, 0.07);
  if (neck_kind == 2) {
    r_neck_base = std::min(r_neck * rng.Uniform(1.2, 1.5), 0.85 * inradius);
    h_neck = rng.Uniform(0.02, 0.045);
  }
  const double r_cap = r_neck + rng.Uniform(0.001, 0.004), h_cap = rng.Uniform(0.01, 0.025);
  // Shoulder: conical, rounded (a quarter ellipse in three bands) or abrupt.
  const int shoulder_kind = Pick(rng, 3);
  double h_shoulder = shoulder_kind == 2 ? rng.Uniform(0.006, 0.012) : rng.Uniform(0.015, 0.045);
  const double s_top = std::min(1.0, 1.1 * r_neck_base / inradius);
  const double h_body = std::max(0.04, total - h_shoulder - h_neck - h_cap);

  double z = 0.0;
  ProceduralPart body{"body", {}};
  if (section == 0 && rng.Uniform() < 0.35) {  // waisted (hourglass) round body
    const double waist = rng.Uniform(0.82, 0.92), z_w = h_body * rng.Uniform(0.35, 0.6);
    body.pieces.push_back(TaperedPolygon(polygon, 1.0, waist, 0.0, z_w));
    body.pieces.push_back(TaperedPolygon(polygon, waist, 1.0, z_w, h_body));
  } else {
    body.pieces.push_back(ExtrudedPolygon(polygon, 0.0, h_body));
  }
  o.parts.push_back(std::move(body));
  z = h_body;
  ProceduralPart shoulder{"shoulder", {}};
  if (shoulder_kind == 1) {
    auto s = [&](double t) { return s_top + (1.0 - s_top) * std::sqrt(1.0 - t * t); };
    for (int k = 0; k < 3; ++k) {
      const double t0 = k / 3.0, t1 = (k + 1) / 3.0;
      shoulder.pieces.push_back(
          TaperedPolygon(polygon, s(t0), s(t1), z + t0 * h_shoulder, z + t1 * h_shoulder));
    }
  } else {
    shoulder.pieces.push_back(TaperedPolygon(polygon, 1.0, s_top, z, z + h_shoulder));
  }
  o.parts.push_back(std::move(shoulder));
  z += h_shoulder;
  o.parts.push_back({"neck", {Frustum(r_neck_base, r_neck, z - 0.002, z + h_neck, 16)}});
  z += h_neck;
  ProceduralPart cap{"cap", {Frustum(r_cap, r_cap, z - 0.004, z + h_cap, 16)}};
  if (rng.Uniform() < 0.3) {  // sports cap: a narrower spout on top
    const double r_top = r_cap * rng.Uniform(0.5, 0.7);
    cap.pieces.push_back(
        Frustum(r_top, r_top * 0.9, z + h_cap - 0.001, z + h_cap + rng.Uniform(0.006, 0.012), 16));
  }
  o.parts.push_back(std::move(cap));
}

// ---- long tools ---------------------------------------------------------------------------

// Drops the vertices of a convex polygon that lie on the line through their neighbours (a flat
// spine sampled at several x), so that no face has a zero-area triangle.
std::vector<Vec2> WithoutCollinear(const std::vector<Vec2>& polygon) {
  std::vector<Vec2> out;
  const size_t n = polygon.size();
  for (size_t i = 0; i < n; ++i) {
    const Vec2& a = polygon[(i + n - 1) % n];
    const Vec2& b = polygon[i];
    const Vec2& c = polygon[(i + 1) % n];
    const Vec2 u = b - a, v = c - b;
    if (std::abs(u.x() * v.y() - u.y() * v.x()) > 1e-9 * u.norm() * v.norm()) out.push_back(b);
  }
  return out;
}

// A blade outline in the x-y plane between top(x) (concave) and bottom(x) (convex), split at
// x_tip into "blade" (x_start..x_tip) and "tip" (x_tip..x_end) plates of thickness t.
void AddBlade(ProceduralObject& o, const std::function<double(double)>& top,
              const std::function<double(double)>& bottom, double x_start, double x_tip,
              double x_end, double t) {
  auto outline = [&](double x0, double x1, int samples) {
    std::vector<Vec2> upper, lower;
    for (int i = 0; i <= samples; ++i) {
      const double x = x0 + (x1 - x0) * i / samples;
      upper.emplace_back(x, top(x));
      lower.emplace_back(x, bottom(x));
    }
    std::vector<Vec2> polygon;
    for (const Vec2& p : upper) polygon.push_back(p);
    for (auto it = lower.rbegin(); it != lower.rend(); ++it) {
      // Closed ends (the tip's point): one vertex where the outline pinches.
      if ((*it - polygon.back()).norm() < 6e-4 || (*it - polygon.front()).norm() < 6e-4) continue;
      polygon.push_back(*it);
    }
    return WithoutCollinear(polygon);
  };
  o.parts.push_back({"blade", {Plate(outline(x_start, x_tip, 6), t)}});
  o.parts.push_back({"tip", {Plate(outline(x_tip - 0.001, x_end, 6), t)}});
}

void KnifeV2(ProceduralObject& o, Rng& rng) {
  const int handle_kind = Pick(rng, 3);
  const double lh = rng.Uniform(0.075, 0.13), hw = rng.Uniform(0.016, 0.026);
  const double ht = rng.Uniform(0.011, 0.02);
  ProceduralPart handle{"handle", {GripV2(handle_kind, -lh, 0.0, hw, ht, rng.Uniform(0.8, 0.95))}};
  if (rng.Uniform() < 0.4) {  // a bolster where the blade starts
    handle.pieces.push_back(
        Box(Vec3(0.006, 0.5 * hw + 0.002, 0.5 * ht + 0.002), Translation(-0.006, 0, 0)));
  }
  o.parts.push_back(std::move(handle));
  // Blade: chef, paring, slicer (rounded end), santoku (spine falls to the tip), cleaver, or
  // v1's tapered blade with a triangular tip.
  const int blade = Pick(rng, 6);
  const double bt = rng.Uniform(0.002, 0.004);
  double lb = 0, bw = 0, spine = rng.Uniform(0.2, 0.45) * hw;
  std::function<double(double)> top, bottom;
  if (blade == 0) {
    lb = rng.Uniform(0.12, 0.19);
    bw = rng.Uniform(0.03, 0.05);
  } else if (blade == 1) {
    lb = rng.Uniform(0.05, 0.09);
    bw = rng.Uniform(0.013, 0.02);
  } else if (blade == 2) {
    lb = rng.Uniform(0.13, 0.19);
    bw = rng.Uniform(0.018, 0.03);
  } else if (blade == 3) {
    lb = rng.Uniform(0.10, 0.17);
    bw = rng.Uniform(0.03, 0.045);
  } else if (blade == 4) {
    lb = rng.Uniform(0.09, 0.14);
    bw = rng.Uniform(0.045, 0.075);
    spine = 0.5 * hw;
  } else {
    lb = rng.Uniform(0.10, 0.16);
    bw = rng.Uniform(0.02, 0.035);
  }
  lb = std::min(lb, 0.295 - lh);
  const double x_tip = lb * rng.Uniform(0.75, 0.85);
  const double b = spine - bw;  // the edge's lowest line
  if (blade == 0) {
    const double drop = rng.Uniform(0.2, 0.4) * bw;
    top = [=](double x) {
      const double u = std::max(0.0, (x - 0.6 * lb) / (0.4 * lb));
      return spine - drop * u * u;
    };
    bottom = [=](double x) {
      const double u = std::max(0.0, (x - 0.3 * lb) / (0.7 * lb));
      return b + (bw - drop - 0.0005) * std::pow(u, 1.6);
    };
  } else if (blade == 1) {
    top = [=](double) { return spine; };
    bottom = [=](double x) {
      const double u = std::max(0.0, (x - 0.4 * lb) / (0.6 * lb));
      return b + (bw - 0.0015) * u * u;
    };
  } else if (blade == 2) {
    auto round = [=](double x) {
      const double u = std::clamp((x - 0.88 * lb) / (0.12 * lb), 0.0, 1.0);
      return 0.5 * bw * (1.0 - std::sqrt(1.0 - u * u));
    };
    top = [=](double x) { return spine - round(x); };
    bottom = [=](double x) { return b + round(x); };
  } else if (blade == 3) {
    top = [=](double x) {
      const double u = std::max(0.0, (x - 0.45 * lb) / (0.55 * lb));
      return spine - 0.9 * bw * u * u;
    };
    bottom = [=](double x) {
      const double u = std::max(0.0, (x - 0.8 * lb) / (0.2 * lb));
      return b + 0.1 * bw * u * u;
    };
  } else if (blade == 4) {
    top = [=](double) { return spine; };
    bottom = [=](double) { return b; };
  } else {
    const double taper = rng.Uniform(0.7, 0.95);
    top = [=](double) { return spine; };
    bottom = [=](double x) {
      if (x <= x_tip) return spine - bw + (1.0 - taper) * bw * std::max(0.0, x) / x_tip;
      return spine - taper * bw + (taper * bw - 0.002) * (x - x_tip) / (lb - x_tip);
    };
  }
  AddBlade(o, top, bottom, -0.005, x_tip, lb, bt);
}

void HammerV2(ProceduralObject& o, Rng& rng) {
  // Head: box, round (cylinder across), claw (box + face + claw wedge), mallet, or octagonal.
  const int head = Pick(rng, 5);
  double hx = rng.Uniform(0.022, 0.035), hz = rng.Uniform(0.022, 0.035);
  double hy = rng.Uniform(0.07, 0.13), radius = 0.0;
  if (head == 1) radius = rng.Uniform(0.012, 0.02);
  if (head == 3) {
    radius = rng.Uniform(0.022, 0.035);
    hy = rng.Uniform(0.07, 0.12);
  }
  if (head == 1 || head == 3) hx = hz = 2.0 * radius;
  const double lh = std::min(rng.Uniform(0.12, 0.27), 0.295 - hx);
  o.parts.push_back({"handle",
                     {GripV2(Pick(rng, 3), 0.0, lh, rng.Uniform(0.02, 0.032),
                             rng.Uniform(0.015, 0.025), rng.Uniform(1.05, 1.2))}});
  const double cx = lh + 0.5 * hx - 0.004;
  ProceduralPart part{"head", {}};
  if (head == 0) {
    part.pieces.push_back(Box(Vec3(0.5 * hx, 0.5 * hy, 0.5 * hz), Translation(cx, 0, 0)));
  } else if (head == 1 || head == 3) {
    part.pieces.push_back(Frustum(radius, radius, -0.5 * hy, 0.5 * hy, head == 1 ? 12 : 16,
                                  AlongAxis(Vec3::UnitY(), Vec3(cx, 0, 0))));
  } else if (head == 2) {
    const double face = hy * rng.Uniform(0.45, 0.55), r_face = 0.5 * std::min(hx, hz) * 1.05;
    part.pieces.push_back(
        Box(Vec3(0.5 * hx, 0.5 * face, 0.5 * hz), Translation(cx, 0.5 * face - 0.01, 0)));
    part.pieces.push_back(
        Frustum(r_face, r_face, face - 0.012, face, 10, AlongAxis(Vec3::UnitY(), Vec3(cx, 0, 0))));
    const double claw = hy - face;
    part.pieces.push_back(Plate({{cx - 0.5 * hx, -0.005},
                                 {cx + 0.5 * hx, -0.005},
                                 {cx + 0.15 * hx, -0.01 - claw},
                                 {cx - 0.15 * hx, -0.01 - claw}},
                                0.6 * hz));
  } else {
    const double c = rng.Uniform(0.2, 0.3) * std::min(hx, hz);
    part.pieces.push_back(ExtrudedPolygon(ChamferedRect(0.5 * hx, 0.5 * hz, c), -0.5 * hy, 0.5 * hy,
                                          AlongAxis(Vec3::UnitY(), Vec3(cx, 0, 0))));
  }
  o.parts.push_back(std::move(part));
}

void ScissorsV2(ProceduralObject& o, Rng& rng) {
  const double t = rng.Uniform(0.005, 0.009);
  const double ring_x = -rng.Uniform(0.03, 0.055), ring_y = rng.Uniform(0.013, 0.02);
  const double rx = rng.Uniform(0.011, 0.02), ry = rng.Uniform(0.009, 0.014);
  const bool asymmetric = rng.Uniform() < 0.5;  // a larger finger loop
  const double grow_x = asymmetric ? rng.Uniform(1.1, 1.5) : 1.0;
  const double grow_y = asymmetric ? rng.Uniform(1.1, 1.6) : 1.0;
  const double lb =
      std::min(rng.Uniform(0.05, 0.15), 0.245 + ring_x - rx * grow_x);  // total <= 25 cm
  const double bw = rng.Uniform(0.012, 0.026);
  const double x_tip = lb * rng.Uniform(0.75, 0.85);
  const bool blunt = rng.Uniform() < 0.5;
  const double end_w = rng.Uniform(0.2, 0.35) * bw;  // the blade's half width at x_tip
  const bool straight = rng.Uniform() < 0.4;         // parallel blades, else tapered
  const double w_tip = straight ? 0.45 * bw : end_w;
  o.parts.push_back(
      {"blade", {Plate({{0.0, 0.5 * bw}, {0.0, -0.5 * bw}, {x_tip, -w_tip}, {x_tip, w_tip}}, t)}});
  std::vector<Vec2> tip = {{x_tip - 0.001, w_tip}, {x_tip - 0.001, -w_tip}};
  if (blunt) {
    for (int i = 1; i < 6; ++i) {
      const double a = -0.5 * M_PI + M_PI * i / 6;
      tip.emplace_back(x_tip + (lb - x_tip) * std::cos(a), w_tip * std::sin(a));
    }
  } else {
    tip.emplace_back(lb, 0.0);
  }
  o.parts.push_back({"tip", {Plate(tip, t)}});
  const double r_pivot = rng.Uniform(0.005, 0.008);
  o.parts.push_back({"pivot", {Frustum(r_pivot, r_pivot, -0.5 * t - 0.001, 0.5 * t + 0.001, 10)}});
  ProceduralPart handle{"handle", {}};
  const double bar = rng.Uniform(0.004, 0.007);
  for (double side : {-1.0, 1.0}) {
    const double sx = side > 0 ? rx * grow_x : rx, sy = side > 0 ? ry * grow_y : ry;
    const Vec3 centre(ring_x - (sx - rx), side * std::max(ring_y, sy + 0.003), 0.0);
    std::vector<Vec3> ring;
    for (int i = 0; i <= 10; ++i) {
      const double a = 2.0 * M_PI * i / 10;
      ring.emplace_back(centre + Vec3(sx * std::cos(a), sy * std::sin(a), 0.0));
    }
    for (size_t i = 0; i + 1 < ring.size(); ++i) {
      handle.pieces.push_back(
          Bar(ring[i], ring[i + 1], bar, t, Vec3::UnitZ().cross(ring[i + 1] - ring[i]), 0.5 * bar));
    }
    handle.pieces.push_back(Bar(centre + Vec3(sx, 0, 0), Vec3(0.0, side * 0.003, 0.0), bar, t,
                                Vec3::UnitY(), 0.5 * bar));
  }
  o.parts.push_back(std::move(handle));
}

void SpatulaV2(ProceduralObject& o, Rng& rng) {
  const double lh = rng.Uniform(0.07, 0.17);
  o.parts.push_back({"handle",
                     {GripV2(Pick(rng, 3), -lh, 0.0, rng.Uniform(0.018, 0.026),
                             rng.Uniform(0.012, 0.018), rng.Uniform(0.85, 0.95))}});
  // Neck: flat and level, or angled down (an offset turner).
  const double ln = rng.Uniform(0.02, 0.07);
  const double drop = rng.Uniform() < 0.4 ? rng.Uniform(0.01, 0.03) : 0.0;
  o.parts.push_back({"neck",
                     {Bar(Vec3(-0.004, 0, 0), Vec3(ln + 0.004, 0, -drop), 0.004,
                          rng.Uniform(0.01, 0.016), Vec3::UnitZ(), 0.0)}});
  // Head: chamfered rectangle, rounded end, fan (wider at the end), or slotted (slats).
  const int head = Pick(rng, 4);
  const double l = std::min(rng.Uniform(0.05, 0.11), 0.295 - lh - ln);
  const double w = rng.Uniform(0.04, 0.10), t = rng.Uniform(0.002, 0.004);
  const double x0 = ln - 0.002, z = -drop;
  ProceduralPart part{"head", {}};
  if (head == 0) {
    const double c = rng.Uniform(0.005, 0.015);
    part.pieces.push_back(Plate({{x0, -0.3 * w},
                                 {x0 + c, -0.5 * w},
                                 {x0 + l - c, -0.5 * w},
                                 {x0 + l, -0.5 * w + c},
                                 {x0 + l, 0.5 * w - c},
                                 {x0 + l - c, 0.5 * w},
                                 {x0 + c, 0.5 * w},
                                 {x0, 0.3 * w}},
                                t, z));
  } else if (head == 1) {
    const double r = 0.5 * w, straight = std::max(0.0, l - r);
    std::vector<Vec2> polygon = {{x0, -0.3 * w}, {x0 + 0.2 * straight, -r}};
    for (int i = 0; i <= 8; ++i) {
      const double a = -0.5 * M_PI + M_PI * i / 8;
      polygon.emplace_back(x0 + straight + r * std::cos(a), r * std::sin(a));
    }
    polygon.emplace_back(x0 + 0.2 * straight, r);
    polygon.emplace_back(x0, 0.3 * w);
    part.pieces.push_back(Plate(polygon, t, z));
  } else if (head == 2) {
    part.pieces.push_back(
        Plate({{x0, -0.2 * w}, {x0 + l, -0.5 * w}, {x0 + l, 0.5 * w}, {x0, 0.2 * w}}, t, z));
  } else {
    const int slats = 3 + Pick(rng, 3);
    const double bar = 0.008, gap = rng.Uniform(0.003, 0.006);
    const double slat_w = (w - (slats - 1) * gap) / slats;
    part.pieces.push_back(
        Plate({{x0, -0.5 * w}, {x0 + bar, -0.5 * w}, {x0 + bar, 0.5 * w}, {x0, 0.5 * w}}, t, z));
    part.pieces.push_back(Plate(
        {{x0 + l - bar, -0.5 * w}, {x0 + l, -0.5 * w}, {x0 + l, 0.5 * w}, {x0 + l - bar, 0.5 * w}},
        t, z));
    for (int k = 0; k < slats; ++k) {
      const double y0 = -0.5 * w + k * (slat_w + gap);
      part.pieces.push_back(Plate({{x0 + bar - 0.001, y0},
                                   {x0 + l - bar + 0.001, y0},
                                   {x0 + l - bar + 0.001, y0 + slat_w},
                                   {x0 + bar - 0.001, y0 + slat_w}},
                                  t, z));
    }
  }
  o.parts.push_back(std::move(part));
}

void ScrewdriverV2(ProceduralObject& o, Rng& rng) {
  const double lh = rng.Uniform(0.05, 0.13), r = rng.Uniform(0.009, 0.02);
  const int sides_options[] = {6, 8, 12, 16};
  const int sides = sides_options[Pick(rng, 4)];
  const Eigen::Isometry3d X = AlongAxis(Vec3::UnitX(), Vec3::Zero());
  // Handle: tapered, bulbous (wide in the middle), or with a flange at the front.
  const int handle_kind = Pick(rng, 3);
  ProceduralPart handle{"handle", {}};
  if (handle_kind == 0) {
    handle.pieces.push_back(Frustum(r * rng.Uniform(0.75, 0.95), r, -lh, 0.0, sides, X));
  } else if (handle_kind == 1) {
    const double z_mid = -lh * rng.Uniform(0.4, 0.65);
    handle.pieces.push_back(Frustum(0.8 * r, r, -lh, z_mid, sides, X));
    handle.pieces.push_back(Frustum(r, 0.8 * r, z_mid, 0.0, sides, X));
  } else {
    handle.pieces.push_back(Frustum(r * 0.9, r * 0.9, -lh, -0.004, sides, X));
    handle.pieces.push_back(Frustum(r * 1.1, r * 1.1, -0.006, 0.0, sides, X));
  }
  o.parts.push_back(std::move(handle));
  const double rs = rng.Uniform(0.002, 0.0045);
  const double ls = std::min(rng.Uniform(0.025, 0.17), 0.285 - lh);
  o.parts.push_back({"shaft", {Frustum(rs, rs, -0.003, ls, 8, X)}});
  // Tip: flat blade, cross (Phillips), a taper to a point, or hexagonal.
  const int tip = Pick(rng, 4);
  const double lt = rng.Uniform(0.006, 0.012);
  ProceduralPart tip_part{"tip", {}};
  if (tip == 0) {
    tip_part.pieces.push_back(
        Box(Vec3(0.5 * lt, rs, 0.6 * rs), Translation(ls + 0.5 * lt - 0.001, 0, 0)));
  } else if (tip == 1) {
    tip_part.pieces.push_back(
        Box(Vec3(0.5 * lt, rs, 0.35 * rs), Translation(ls + 0.5 * lt - 0.001, 0, 0)));
    tip_part.pieces.push_back(
        Box(Vec3(0.5 * lt, 0.35 * rs, rs), Translation(ls + 0.5 * lt - 0.001, 0, 0)));
  } else if (tip == 2) {
    tip_part.pieces.push_back(Frustum(rs, 0.3 * rs, ls - 0.001, ls + lt, 8, X));
  } else {
    tip_part.pieces.push_back(Frustum(rs, rs, ls - 0.001, ls + lt, 6, X));
  }
  o.parts.push_back(std::move(tip_part));
}

void KettleV2(ProceduralObject& o, Rng& rng) {
  const int body = Pick(rng, 4);  // tapered, straight, rounded, polygonal
  const double r0 = rng.Uniform(0.045, 0.095), h = rng.Uniform(0.09, 0.19);
  int n = 16;
  Profile p;
  if (body == 0) {
    p = Linear(r0, r0 * rng.Uniform(0.7, 0.9), h);
  } else if (body == 1) {
    p = Linear(r0, r0 * rng.Uniform(0.95, 1.0), h);
  } else if (body == 2) {
    const double b = rng.Uniform(0.08, 0.15);
    p = Curve([&](double t) { return r0 * (0.9 + b * std::sin(M_PI * (0.2 + 0.7 * t))); }, h, 5);
  } else {
    n = 8;
    p = Linear(r0, r0 * rng.Uniform(0.8, 0.95), h);
  }
  ProceduralPart body_part{"body", {}};
  for (size_t k = 0; k + 1 < p.z.size(); ++k) {
    body_part.pieces.push_back(Frustum(p.r[k], p.r[k + 1], p.z[k], p.z[k + 1], n, RotZ(M_PI / n)));
  }
  o.parts.push_back(std::move(body_part));
  const double r_top = p.r.back();
  const double lid_r = r_top * rng.Uniform(0.55, 0.8);
  o.parts.push_back({"lid",
                     {Frustum(lid_r, lid_r * 0.9, h - 0.002, h + 0.008, 16),
                      Frustum(0.008, 0.006, h + 0.007, h + 0.02, 8)}});
  // Spout on -x, tilted up.
  const double angle = rng.Uniform(0.5, 1.0), length = rng.Uniform(0.04, 0.08);
  const double z_root = h * rng.Uniform(0.2, 0.45);
  const Vec3 axis(-std::cos(angle), 0.0, std::sin(angle));
  const Vec3 root(-WallX(p, n, 0.01)(z_root), 0.0, z_root);
  o.parts.push_back({"spout",
                     {Frustum(rng.Uniform(0.011, 0.016), rng.Uniform(0.005, 0.008), 0.0, length, 10,
                              AlongAxis(axis, root))}});
  if (rng.Uniform() < 0.4) {
    // Top handle from front to back: a round or a squared arch.
    const double top = h + rng.Uniform(0.05, 0.07), span = r_top * rng.Uniform(0.55, 0.75);
    std::vector<Vec3> points;
    if (rng.Uniform() < 0.5) {
      for (int i = 0; i <= 6; ++i) {
        const double a = M_PI * i / 6;
        points.emplace_back(-span * std::cos(a), 0.0, h - 0.006 + (top - h) * std::sin(a));
      }
    } else {
      const double c = rng.Uniform(0.3, 0.5) * (top - h);
      points = {{-span, 0, h - 0.006}, {-span, 0, top - c}, {-span + c, 0, top},
                {span - c, 0, top},    {span, 0, top - c},  {span, 0, h - 0.006}};
    }
    o.parts.push_back({"handle", Chain(points, rng.Uniform(0.01, 0.014), 0.02, 0.006)});
  } else {
    const double z_high = h * rng.Uniform(0.75, 0.9);
    const double z_low = h * rng.Uniform(0.2, 0.4);
    o.parts.push_back(
        {"handle", SideHandleV2(rng, Pick(rng, 3), WallX(p, n, 0.006), z_low, z_high,
                                rng.Uniform(0.028, 0.042), rng.Uniform(0.01, 0.014), 0.02)});
  }
}

}  // namespace

bool MakeProceduralV2(const std::string& category, ProceduralObject& o, Rng& rng) {
  static const std::map<std::string, void (*)(ProceduralObject&, Rng&)> kBuilders = {
      {"mug", MugV2},         {"cup", CupV2},
      {"bowl", BowlV2},       {"pan", PanV2},
      {"bottle", BottleV2},   {"knife", KnifeV2},
      {"hammer", HammerV2},   {"scissors", ScissorsV2},
      {"spatula", SpatulaV2}, {"screwdriver", ScrewdriverV2},
      {"kettle", KettleV2}};
  const auto it = kBuilders.find(category);
  if (it == kBuilders.end()) return false;
  it->second(o, rng);
  // The paper's size range: the longest side within 5-30 cm (a safety net; the parameter
  // ranges above aim inside it), scaled about the origin.
  Eigen::AlignedBox3d bounds;
  for (const auto& part : o.parts) {
    for (const auto& piece : part.pieces) {
      for (const auto& v : piece.vertices) bounds.extend(v);
    }
  }
  const double longest = bounds.sizes().maxCoeff();
  const double scale = longest > 0.298 ? 0.298 / longest : longest < 0.052 ? 0.052 / longest : 1.0;
  if (scale != 1.0) {
    for (auto& part : o.parts) {
      for (auto& piece : part.pieces) {
        for (auto& v : piece.vertices) v *= scale;
      }
    }
  }
  return true;
}

}  // namespace dataset_internal
}  // namespace affordbench
