// Geometric part rules for mesh objects (mesh_parts.h; thresholds in README.md, "Part labels of
// mesh objects"). Every rule only labels when all its conditions hold; otherwise "none".
#include "affordbench/sim/mesh_parts.h"

#include <algorithm>
#include <cmath>

namespace affordbench {
namespace {

constexpr double kPi = 3.14159265358979323846;

double Percentile(std::vector<double> values, double q) {
  if (values.empty()) return 0.0;
  const size_t k = std::min(values.size() - 1, static_cast<size_t>(q * (values.size() - 1) + 0.5));
  std::nth_element(values.begin(), values.begin() + k, values.end());
  return values[k];
}

MeshPartLabels Unlabelled(const std::string& id, const std::string& category, size_t n) {
  MeshPartLabels out;
  out.object.id = id;
  out.object.category = category;
  out.object.parts.push_back({"object", {}});
  out.object.affordances.push_back({"grasp", true, {"object"}, {"object"}});
  out.part.assign(n, 0);
  return out;
}

// The open-container rule. Returns false (and leaves `out` alone) unless it fires.
bool OpenContainer(const std::vector<Eigen::Vector3d>& p, const Eigen::AlignedBox3d& box,
                   MeshPartLabels* out) {
  const Eigen::Vector3d size = box.sizes();
  const double H = size.z();
  if (H < 0.005) return false;
  const double band = std::max(0.002, 0.06 * H);
  const double z_top = box.max().z() - band;
  std::vector<double> xs, ys;
  for (const auto& q : p) {
    if (q.z() >= z_top) xs.push_back(q.x()), ys.push_back(q.y());
  }
  if (xs.size() < 50) return false;
  // The ring's centre: the middle of its extent (a median leans towards denser sides).
  const auto [x_lo, x_hi] = std::minmax_element(xs.begin(), xs.end());
  const auto [y_lo, y_hi] = std::minmax_element(ys.begin(), ys.end());
  const Eigen::Vector2d c(0.5 * (*x_lo + *x_hi), 0.5 * (*y_lo + *y_hi));
  std::vector<double> r_top;
  for (size_t i = 0; i < xs.size(); ++i)
    r_top.push_back((Eigen::Vector2d(xs[i], ys[i]) - c).norm());
  const double R = Percentile(r_top, 0.9);
  if (R < 0.25 * std::max(size.x(), size.y())) return false;  // a hole, not the object's mouth
  const long inner =
      std::count_if(r_top.begin(), r_top.end(), [&](double r) { return r < 0.5 * R; });
  if (inner > 0.02 * static_cast<double>(r_top.size())) return false;  // not a ring
  // A floor well below the ring near the axis (an opening all the way down is no container).
  double floor_top = -1e9;
  int near_axis = 0;
  for (const auto& q : p) {
    if ((q.head<2>() - c).norm() < 0.3 * R) floor_top = std::max(floor_top, q.z()), ++near_axis;
  }
  if (near_axis < 20 || floor_top > box.max().z() - std::max(0.3 * H, 0.005)) return false;

  // Handle: below the rim band, points farther out than the body at their height and angle
  // sector, all on one side. Body radius per height bin: the median over 36 angular sectors of
  // the sector's largest radius (a handle occupies few sectors).
  constexpr int kBins = 8, kSectors = 36;
  const double z0 = box.min().z();
  auto bin_of = [&](double z) {
    return std::clamp(static_cast<int>((z - z0) / (z_top - z0) * kBins), 0, kBins - 1);
  };
  auto sector_of = [&](const Eigen::Vector2d& d) {
    const double a = std::atan2(d.y(), d.x()) + kPi;
    return std::clamp(static_cast<int>(a / (2 * kPi) * kSectors), 0, kSectors - 1);
  };
  std::vector<std::vector<double>> sector_max(kBins, std::vector<double>(kSectors, -1.0));
  for (const auto& q : p) {
    if (q.z() >= z_top) continue;
    const Eigen::Vector2d d = q.head<2>() - c;
    double& m = sector_max[bin_of(q.z())][sector_of(d)];
    m = std::max(m, d.norm());
  }
  std::vector<double> body_r(kBins, 0.0);
  for (int b = 0; b < kBins; ++b) {
    std::vector<double> filled;
    for (double m : sector_max[b]) {
      if (m >= 0) filled.push_back(m);
    }
    body_r[b] = Percentile(filled, 0.5);
  }
  std::vector<uint8_t> handle(p.size(), 0);
  Eigen::Vector2d mean_dir = Eigen::Vector2d::Zero();
  int handle_n = 0;
  double handle_z_lo = 1e9, handle_z_hi = -1e9;
  for (size_t i = 0; i < p.size(); ++i) {
    if (p[i].z() >= z_top) continue;
    const Eigen::Vector2d d = p[i].head<2>() - c;
    const double rb = body_r[bin_of(p[i].z())];
    if (d.norm() > rb + std::max(0.006, 0.15 * rb)) {
      handle[i] = 1;
      ++handle_n;
      mean_dir += d.normalized();
      handle_z_lo = std::min(handle_z_lo, p[i].z()), handle_z_hi = std::max(handle_z_hi, p[i].z());
    }
  }
  // 1-15 % of the surface, on one side (mean direction length >= 0.7), and elongated: spanning
  // at least 30 % of the height.
  const double share = static_cast<double>(handle_n) / p.size();
  const bool has_handle = share >= 0.01 && share <= 0.15 &&
                          mean_dir.norm() / std::max(1, handle_n) >= 0.7 &&
                          handle_z_hi - handle_z_lo >= 0.3 * H;

  ProceduralObject& o = out->object;
  o.parts = {{"rim", {}}, {"body", {}}};
  out->part.assign(p.size(), 1);
  for (size_t i = 0; i < p.size(); ++i) {
    if (p[i].z() >= z_top) out->part[i] = 0;
  }
  if (has_handle) {
    out->rule = "open_container_with_handle";
    o.parts.push_back({"handle", {}});
    for (size_t i = 0; i < p.size(); ++i) {
      if (handle[i]) out->part[i] = 2;
    }
    o.affordances = {{"grasp", true, {"handle"}, {"handle"}},
                     {"wrap grasp", true, {"body"}, {"body"}},
                     {"contain", false, {"body"}, {"handle", "body"}},
                     {"pour", false, {"rim"}, {"handle"}}};
  } else {
    out->rule = "open_container";
    o.affordances = {{"grasp", true, {"rim", "body"}, {"rim", "body"}},
                     {"contain", false, {"body"}, {"body"}},
                     {"pour", false, {"rim"}, {"body"}}};
  }
  return true;
}

// The two elongated-tool rules, along the longest side of the axis-aligned bounds.
bool ElongatedTool(const std::vector<Eigen::Vector3d>& p, const Eigen::AlignedBox3d& box,
                   MeshPartLabels* out) {
  const Eigen::Vector3d size = box.sizes();
  int a = 0;
  size.maxCoeff(&a);
  const int u = (a + 1) % 3, v = (a + 2) % 3;
  const double L = size[a];
  if (L < 0.05) return false;
  constexpr int kBins = 20;
  std::vector<double> lo_u(kBins, 1e9), hi_u(kBins, -1e9), lo_v(kBins, 1e9), hi_v(kBins, -1e9);
  std::vector<int> bin(p.size());
  for (size_t i = 0; i < p.size(); ++i) {
    const int b = std::clamp(static_cast<int>((p[i][a] - box.min()[a]) / L * kBins), 0, kBins - 1);
    bin[i] = b;
    lo_u[b] = std::min(lo_u[b], p[i][u]), hi_u[b] = std::max(hi_u[b], p[i][u]);
    lo_v[b] = std::min(lo_v[b], p[i][v]), hi_v[b] = std::max(hi_v[b], p[i][v]);
  }
  std::vector<double> wide(kBins, 0.0), thick(kBins, 0.0);  // per bin: larger, smaller extent
  for (int b = 0; b < kBins; ++b) {
    if (hi_u[b] < lo_u[b]) return false;  // an empty slice: not one elongated piece
    const double wu = hi_u[b] - lo_u[b], wv = hi_v[b] - lo_v[b];
    wide[b] = std::max(wu, wv);
    thick[b] = std::min(wu, wv);
  }
  // Bin index counted from end `e` (0: low end, 1: high end).
  auto at = [&](int e, int k) { return e == 0 ? k : kBins - 1 - k; };

  // Hammer-like: a short broad head at one end, a thin handle making up most of the rest.
  const double h = Percentile(wide, 0.5);
  for (int e = 0; e < 2; ++e) {
    int run = 0;
    while (run < kBins && wide[at(e, run)] >= 2.0 * h) ++run;
    if (run < 1) continue;
    while (run < kBins && wide[at(e, run)] > 1.5 * h) ++run;  // the head's tapering side
    if (run > 7) continue;
    double head_w = 0;
    for (int k = 0; k < run; ++k) head_w = std::max(head_w, wide[at(e, k)]);
    int thin = 0;
    for (int k = run; k < kBins; ++k) thin += wide[at(e, k)] <= 1.5 * h;
    if (head_w < 0.35 * L || thin < 0.9 * (kBins - run) || wide[at(e, kBins - 1)] > 1.5 * h) {
      continue;
    }
    out->rule = "hammer_like";
    out->object.parts = {{"handle", {}}, {"head", {}}};
    out->object.affordances = {{"grasp", true, {"handle"}, {"handle"}},
                               {"pound", false, {"head"}, {"handle"}}};
    out->part.assign(p.size(), 0);
    for (size_t i = 0; i < p.size(); ++i) {
      const int k = e == 0 ? bin[i] : kBins - 1 - bin[i];
      if (k < run) out->part[i] = 1;
    }
    return true;
  }

  // Screwdriver-like: a thick handle (in both cross directions) at one end, a long thin shaft.
  for (int e = 0; e < 2; ++e) {
    std::vector<double> far_w, far_t;
    for (int k = kBins - 8; k < kBins; ++k) {
      far_w.push_back(wide[at(e, k)]), far_t.push_back(thick[at(e, k)]);
    }
    const double shaft_w = Percentile(far_w, 0.5), shaft_t = Percentile(far_t, 0.5);
    if (shaft_w <= 0 || shaft_w > 0.1 * L) continue;
    int run = 0;
    while (run < kBins && wide[at(e, run)] >= 2.5 * shaft_w && thick[at(e, run)] >= 2.5 * shaft_t) {
      ++run;
    }
    if (run < 5 || run > 12) continue;  // the handle: 25-60 % of the length
    int thin = 0;
    for (int k = run; k < kBins; ++k) thin += wide[at(e, k)] <= 1.5 * shaft_w;
    // Allow one transition slice (the ferrule) between handle and shaft.
    if (thin < kBins - run - 1 || kBins - run < 7) continue;
    out->rule = "screwdriver_like";
    out->object.parts = {{"handle", {}}, {"shaft", {}}, {"tip", {}}};
    out->object.affordances = {{"grasp", true, {"handle"}, {"handle"}},
                               {"screw", false, {"tip"}, {"handle"}}};
    out->part.assign(p.size(), 1);
    for (size_t i = 0; i < p.size(); ++i) {
      const int k = e == 0 ? bin[i] : kBins - 1 - bin[i];
      if (k < run) out->part[i] = 0;
      if (k >= kBins - 2) out->part[i] = 2;  // the last 10 % of the length
    }
    return true;
  }
  return false;
}

}  // namespace

MeshPartLabels LabelMeshParts(const std::string& id, const std::string& category,
                              const SurfaceSamples& samples) {
  MeshPartLabels out = Unlabelled(id, category, samples.p_O.size());
  if (samples.p_O.size() < 200) return out;
  Eigen::AlignedBox3d box;
  for (const auto& q : samples.p_O) box.extend(q);
  MeshPartLabels labelled = out;
  if (OpenContainer(samples.p_O, box, &labelled) || ElongatedTool(samples.p_O, box, &labelled)) {
    return labelled;
  }
  return out;
}

}  // namespace affordbench
