// Convex decomposition driven by the hull fit (see objects_internal.h and README.md): recursive
// axis-aligned bisection of the part's bounding box, each piece's hull computed exactly from
// the surface clipped to the piece's box (plus the box corners inside the solid, for a closed
// surface; plus the clipped surface moved inward by a shell thickness, for an open one), and
// a piece split again while any of its surface samples lies farther than the tolerance from its
// (vertex-capped) hull. Why not HACD (libbullet-extras-dev): measured on a 40 mm L (exact
// answer: two boxes) subdivided to 320 / 1280 triangles, HACD needed 0.2-0.4 s / 1.6-7.4 s and
// its hulls overshot the L's volume by 8-38 %; V-HACD and CoACD are not packaged in Debian 12.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <tuple>

#include "objects_internal.h"

namespace affordbench {
namespace objects_internal {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Sutherland-Hodgman clip of a polygon against one axis-aligned half-space.
std::vector<Eigen::Vector3d> Clip(const std::vector<Eigen::Vector3d>& polygon, int axis,
                                  double bound, bool keep_above) {
  std::vector<Eigen::Vector3d> out;
  const size_t n = polygon.size();
  for (size_t e = 0; e < n; ++e) {
    const Eigen::Vector3d& p = polygon[e];
    const Eigen::Vector3d& q = polygon[(e + 1) % n];
    const double dp = keep_above ? p[axis] - bound : bound - p[axis];
    const double dq = keep_above ? q[axis] - bound : bound - q[axis];
    if (dp >= 0) out.push_back(p);
    if ((dp >= 0) != (dq >= 0)) {
      const double t = dp / (dp - dq);
      Eigen::Vector3d x = p + t * (q - p);
      x[axis] = bound;
      out.push_back(x);
    }
  }
  return out;
}

// A piece: the part of the object inside an axis-aligned box (outer faces at infinity), or
// after merging, inside a union of such boxes.
struct Piece {
  std::vector<Eigen::AlignedBox3d> boxes;  // one until merged
  std::vector<int> triangles;              // those whose bounds meet the box (until merged)
  std::vector<int> samples;                // evaluation samples inside the box(es)
  std::vector<Eigen::Vector3d> exact;      // vertices of the piece's exact (uncapped) hull
  ConvexHull hull;                         // of the piece, vertex-capped
  // Area (m^2) of the piece's surface farther than the tolerance from its hull, plus the area
  // of its hull's surface off the object.
  double misfit_area = 0.0;
  bool final = false;  // cannot be split further
  bool alive = true;   // not merged into another piece
};

bool Touch(const Eigen::AlignedBox3d& a, const Eigen::AlignedBox3d& b) {
  for (int k = 0; k < 3; ++k) {
    if (a.max()[k] != b.min()[k] && a.min()[k] != b.max()[k]) continue;
    bool overlap = true;
    for (int m = 0; m < 3 && overlap; ++m) {
      if (m == k) continue;
      overlap = std::min(a.max()[m], b.max()[m]) > std::max(a.min()[m], b.min()[m]);
    }
    if (overlap) return true;
  }
  return false;
}

bool Adjacent(const Piece& a, const Piece& b) {
  for (const auto& x : a.boxes) {
    for (const auto& y : b.boxes) {
      if (Touch(x, y)) return true;
    }
  }
  return false;
}

class Decomposer {
 public:
  Decomposer(const TriangleMesh& mesh, bool closed, const DecompositionParams& params)
      : mesh_(mesh), closed_(closed), params_(params), surface_(mesh) {
    for (const auto& v : mesh.vertices) bounds_.extend(v);
    for (const auto& t : mesh.triangles) {
      Eigen::AlignedBox3d b;
      for (int k = 0; k < 3; ++k) b.extend(mesh.vertices[t[k]]);
      triangle_boxes_.push_back(b);
      const Eigen::Vector3d n = (mesh.vertices[t[1]] - mesh.vertices[t[0]])
                                    .cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
      normals_.push_back(n.norm() > 0 ? Eigen::Vector3d(n.normalized()) : Eigen::Vector3d::Zero());
    }
    for (const SurfaceSample& s : SampleSurface(mesh, params.samples, 0x5eedf17ull)) {
      samples_.push_back(s.p);
      sample_triangles_.push_back(s.triangle);
    }
    area_ = SurfaceArea(mesh);
    sample_area_ = area_ / std::max<size_t>(1, samples_.size());
    if (closed_) winding_ = std::make_unique<WindingIndex>(mesh);
    if (!closed_) {
      // Per triangle, how far its shell reaches behind it: the shell thickness, or less where
      // another sheet of the surface is near (the other side of a thin wall), so that the
      // shell does not poke through it.
      for (size_t t = 0; t < mesh.triangles.size(); ++t) {
        const Eigen::Vector3d c =
            (mesh.vertices[mesh.triangles[t][0]] + mesh.vertices[mesh.triangles[t][1]] +
             mesh.vertices[mesh.triangles[t][2]]) /
            3.0;
        double thickness = params.shell_thickness_m;
        while (thickness > 0.2 * params.shell_thickness_m &&
               surface_.Distance(c - thickness * normals_[t], thickness) < 0.5 * thickness) {
          thickness *= 0.7;
        }
        shell_offsets_.push_back(thickness * normals_[t]);
      }
    }
    // Far beyond graspable sizes (a millimetre file read as metres) a millimetre means nothing:
    // the tolerances grow with the object.
    const double diagonal = bounds_.diagonal().norm();
    tolerance_m_ = std::max(params_.tolerance_m, 1e-3 * diagonal);
    min_piece_size_m_ = std::max(params_.min_piece_size_m, 2e-3 * diagonal);
    // An open surface's hulls reach the shell thickness inward by construction.
    overhang_tolerance_m_ = closed_ ? tolerance_m_ : params_.shell_thickness_m + tolerance_m_;
  }

  std::vector<ConvexHull> Run() {
    std::vector<Piece> pieces;
    {
      Piece root;
      root.boxes = {
          Eigen::AlignedBox3d(Eigen::Vector3d::Constant(-kInf), Eigen::Vector3d::Constant(kInf))};
      for (int t = 0; t < static_cast<int>(mesh_.triangles.size()); ++t)
        root.triangles.push_back(t);
      for (int s = 0; s < static_cast<int>(samples_.size()); ++s) root.samples.push_back(s);
      Finish(root);
      pieces.push_back(std::move(root));
    }
    // Misfits are cut away worst first until what remains is within the budget (a few scan
    // pits or burrs are not worth a hull each) or the hull cap is reached.
    // Surfaces that no affordable number of hulls fits (noise beyond the tolerance) stop when
    // the misfit no longer shrinks: less than 5 % over the last 128 cuts.
    const double budget = params_.misfit_budget * area_;
    std::vector<double> history;
    while (static_cast<int>(pieces.size()) < params_.max_split_pieces) {
      double total = 0.0;
      int worst = -1;
      for (int p = 0; p < static_cast<int>(pieces.size()); ++p) {
        total += pieces[p].misfit_area;
        if (pieces[p].final || pieces[p].misfit_area == 0.0) continue;
        if (worst < 0 || pieces[p].misfit_area > pieces[worst].misfit_area) worst = p;
      }
      if (worst < 0 || total <= budget) break;
      history.push_back(total);
      constexpr size_t kStallWindow = 128;
      if (history.size() > 2 * kStallWindow &&
          total > 0.95 * history[history.size() - 1 - kStallWindow]) {
        break;
      }
      Piece left, right;
      if (!Split(pieces[worst], &left, &right)) {
        pieces[worst].final = true;
        continue;
      }
      const bool keep_left = left.hull.volume > 0.0, keep_right = right.hull.volume > 0.0;
      if (!keep_left && !keep_right) {
        pieces[worst].final = true;
        continue;
      }
      pieces[worst] = std::move(keep_left ? left : right);
      if (keep_left && keep_right) pieces.push_back(std::move(right));
    }
    MergeWhileFit(pieces);
    std::vector<ConvexHull> hulls;
    for (Piece& p : pieces) {
      if (p.alive && p.hull.volume > 0.0) hulls.push_back(std::move(p.hull));
    }
    return hulls;
  }

 private:
  // The piece's exact hull (capped) and how many of its samples it misses or buries, plus
  // how many samples of its hull's surface lie outside the solid and off its surface (a hull
  // spanning empty space).
  void Finish(Piece& piece) const {
    const ConvexHull exact = ComputeHull(PiecePoints(piece));
    piece.exact = exact.vertices;
    piece.hull = CapHull(exact, params_.max_hull_vertices);
    piece.misfit_area = MisfitArea(piece.hull, piece.samples, piece.boxes);
  }

  // Stops counting once the area exceeds `limit`.
  double MisfitArea(const ConvexHull& hull, const std::vector<int>& samples,
                    const std::vector<Eigen::AlignedBox3d>& boxes, double limit = kInf) const {
    if (hull.volume <= 0.0) return sample_area_ * static_cast<double>(samples.size());
    const PolytopeQuery query(hull);
    const double on_face = 1e-9 * bounds_.diagonal().norm();
    int misfits = 0;
    for (int s : samples) {
      const Eigen::Vector3d& p = samples_[s];
      const double d = query.SignedPlaneDistance(p);
      if (d < -tolerance_m_) {
        ++misfits;  // the hull bulges beyond the surface here
      } else if (d > tolerance_m_) {
        // Missed, unless the sample lies on a face of a box: the neighbour covers it then.
        bool on_boundary = false;
        for (const auto& box : boxes) {
          for (int a = 0; a < 3; ++a) {
            on_boundary = on_boundary || std::abs(p[a] - box.min()[a]) <= on_face ||
                          std::abs(p[a] - box.max()[a]) <= on_face;
          }
        }
        if (!on_boundary) ++misfits;
      }
      if (sample_area_ * misfits > limit) return sample_area_ * misfits;
    }
    // The hull's surface off the object: estimated from random samples and, so that a face
    // bridging a small concavity is never missed, from every face's centroid (weighted by the
    // face's area); the larger estimate counts.
    const double surface_misfit = sample_area_ * misfits;
    // At least the hull-fit check's sampling density: with a fixed count a large hull's
    // overhang went unseen (book_holder_2: 1.07 % measured, none estimated).
    const double hull_area = SurfaceArea(hull.mesh);
    const int n_hull =
        std::max(params_.hull_samples,
                 static_cast<int>(std::ceil(params_.hull_sample_density * hull_area / area_)));
    const double hull_sample_area = hull_area / n_hull;
    double random = 0.0, faces = 0.0;
    for (const SurfaceSample& q : SampleSurface(hull.mesh, n_hull, 17)) {
      if (Overhang(q.p, overhang_tolerance_m_) > 0.0) random += hull_sample_area;
      if (surface_misfit + random > limit) return surface_misfit + random;
    }
    for (const Eigen::Vector3i& t : hull.mesh.triangles) {
      const Eigen::Vector3d& a = hull.mesh.vertices[t[0]];
      const Eigen::Vector3d& b = hull.mesh.vertices[t[1]];
      const Eigen::Vector3d& c = hull.mesh.vertices[t[2]];
      if (Overhang((a + b + c) / 3.0, overhang_tolerance_m_) > 0.0) {
        faces += 0.5 * (b - a).cross(c - a).norm();
        if (surface_misfit + faces > limit) return surface_misfit + faces;
      }
    }
    return surface_misfit + std::max(random, faces);
  }

  // Greedy merging of adjacent pieces whose merged hull fits as well as the two did (the
  // bisection cuts whole pieces, so it splits regions that fitted already): the pair adding
  // the least hull volume first.
  void MergeWhileFit(std::vector<Piece>& pieces) const {
    struct Candidate {
      double added_volume;
      int a, b;
      bool operator<(const Candidate& o) const {
        return std::tie(added_volume, a, b) < std::tie(o.added_volume, o.a, o.b);
      }
    };
    const int n = static_cast<int>(pieces.size());
    std::vector<std::vector<int>> neighbours(n);
    for (int a = 0; a < n; ++a) {
      for (int b = a + 1; b < n; ++b) {
        if (pieces[a].hull.volume > 0.0 && pieces[b].hull.volume > 0.0 &&
            Adjacent(pieces[a], pieces[b])) {
          neighbours[a].push_back(b);
          neighbours[b].push_back(a);
        }
      }
    }
    std::set<Candidate> queue;
    std::map<std::pair<int, int>, Piece> merged;
    auto consider = [&](int a, int b) {
      if (a > b) std::swap(a, b);
      Piece m;
      m.boxes = pieces[a].boxes;
      m.boxes.insert(m.boxes.end(), pieces[b].boxes.begin(), pieces[b].boxes.end());
      m.samples = pieces[a].samples;
      m.samples.insert(m.samples.end(), pieces[b].samples.begin(), pieces[b].samples.end());
      std::vector<Eigen::Vector3d> points = pieces[a].exact;
      points.insert(points.end(), pieces[b].exact.begin(), pieces[b].exact.end());
      const ConvexHull exact = ComputeHull(points);
      m.exact = exact.vertices;
      m.hull = CapHull(exact, params_.max_hull_vertices);
      const double allowed = pieces[a].misfit_area + pieces[b].misfit_area;
      m.misfit_area = MisfitArea(m.hull, m.samples, m.boxes, allowed);
      if (m.misfit_area > allowed) return;
      queue.insert({exact.volume - pieces[a].hull.volume - pieces[b].hull.volume, a, b});
      merged[{a, b}] = std::move(m);
    };
    for (int a = 0; a < n; ++a) {
      for (int b : neighbours[a]) {
        if (a < b) consider(a, b);
      }
    }
    while (!queue.empty()) {
      const Candidate best = *queue.begin();
      queue.erase(queue.begin());
      const auto found = merged.find({best.a, best.b});
      if (found == merged.end()) continue;
      const int a = best.a, b = best.b;
      pieces[a] = std::move(found->second);
      pieces[b].alive = false;
      // Drop every candidate of a or b; a's neighbours become those of both.
      for (auto it = merged.begin(); it != merged.end();) {
        const bool stale = it->first.first == a || it->first.second == a || it->first.first == b ||
                           it->first.second == b;
        it = stale ? merged.erase(it) : std::next(it);
      }
      std::set<int> around(neighbours[a].begin(), neighbours[a].end());
      around.insert(neighbours[b].begin(), neighbours[b].end());
      around.erase(a);
      around.erase(b);
      neighbours[a].assign(around.begin(), around.end());
      for (int c : around) {
        auto& list = neighbours[c];
        list.erase(std::remove(list.begin(), list.end(), b), list.end());
        if (std::find(list.begin(), list.end(), a) == list.end()) list.push_back(a);
        consider(a, c);
      }
    }
  }

  // How far beyond `threshold` a point of a hull's surface lies off the object (0 if inside
  // the solid or close to its surface).
  double Overhang(const Eigen::Vector3d& p, double threshold) const {
    if (closed_ && winding_->Inside(p)) return 0.0;
    return std::max(0.0, surface_.Distance(p, threshold + tolerance_m_) - threshold);
  }

  // Vertices of conv(piece): the surface clipped to the box; for a closed surface, the box
  // corners inside the solid; for an open one, the clipped surface moved inward by the shell
  // thickness.
  std::vector<Eigen::Vector3d> PiecePoints(const Piece& piece) const {
    const Eigen::AlignedBox3d& box = piece.boxes.front();
    std::vector<Eigen::Vector3d> points;
    const double scale = bounds_.diagonal().norm();
    for (int t : piece.triangles) {
      std::vector<Eigen::Vector3d> polygon;
      for (int k = 0; k < 3; ++k) polygon.push_back(mesh_.vertices[mesh_.triangles[t][k]]);
      if (!FacesIntoBox(polygon, box)) continue;
      if (!box.contains(triangle_boxes_[t])) {
        for (int a = 0; a < 3 && !polygon.empty(); ++a) {
          if (std::isfinite(box.min()[a])) polygon = Clip(polygon, a, box.min()[a], true);
          if (!polygon.empty() && std::isfinite(box.max()[a])) {
            polygon = Clip(polygon, a, box.max()[a], false);
          }
        }
      }
      // A triangle that only touches the box (along an edge or at a vertex) adds nothing.
      if (polygon.size() < 3) continue;
      Eigen::Vector3d area = Eigen::Vector3d::Zero();
      for (size_t k = 1; k + 1 < polygon.size(); ++k) {
        area += (polygon[k] - polygon[0]).cross(polygon[k + 1] - polygon[0]);
      }
      if (area.norm() <= 1e-12 * scale * scale) continue;
      points.insert(points.end(), polygon.begin(), polygon.end());
      if (!closed_) {
        for (const auto& p : polygon) points.push_back(p - shell_offsets_[t]);
      }
    }
    if (closed_) {
      for (int c = 0; c < 8; ++c) {
        Eigen::Vector3d corner;
        bool finite = true;
        for (int a = 0; a < 3; ++a) {
          corner[a] = (c >> a) & 1 ? box.max()[a] : box.min()[a];
          finite = finite && std::isfinite(corner[a]);
        }
        if (finite && winding_->Inside(corner)) points.push_back(corner);
      }
    }
    return points;
  }

  // A triangle lying in one of the box's faces bounds the solid on one side only: it belongs
  // to the box only if the solid is inside (outward normal pointing out of the box).
  bool FacesIntoBox(const std::vector<Eigen::Vector3d>& tri, const Eigen::AlignedBox3d& box) const {
    const double eps = 1e-9 * bounds_.diagonal().norm();
    const Eigen::Vector3d n = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
    for (int a = 0; a < 3; ++a) {
      for (int side = 0; side < 2; ++side) {
        const double bound = side == 0 ? box.min()[a] : box.max()[a];
        if (!std::isfinite(bound)) continue;
        bool in_plane = true;
        for (const auto& v : tri) in_plane = in_plane && std::abs(v[a] - bound) <= eps;
        if (in_plane) return side == 0 ? n[a] < 0 : n[a] > 0;
      }
    }
    return true;
  }

  // Estimated misfit of splitting `samples` at `plane` along `axis`: for each side, the hull
  // of that side's samples, how far its samples lie inside it and how far its surface lies off
  // the object, beyond a fraction of the tolerance, weighted by area (the exact hulls are
  // computed only for the chosen cut).
  double SplitCost(const std::vector<int>& samples, double sample_area, int axis,
                   double plane) const {
    double cost = 0.0;
    const double slack = 0.25 * tolerance_m_;
    for (int side = 0; side < 2; ++side) {
      std::vector<Eigen::Vector3d> points;
      for (int s : samples) {
        if ((samples_[s][axis] < plane) == (side == 0)) points.push_back(samples_[s]);
      }
      const size_t n_surface = points.size();
      if (n_surface < 4) continue;
      if (!closed_) {  // the shell behind an open surface, as the piece's hull will have it
        for (int s : samples) {
          if ((samples_[s][axis] < plane) == (side == 0)) {
            points.push_back(samples_[s] - shell_offsets_[sample_triangles_[s]]);
          }
        }
      }
      const ConvexHull hull = ComputeHull(points);
      if (hull.volume <= 0.0) continue;
      const PolytopeQuery query(hull);
      for (size_t k = 0; k < n_surface; ++k) {
        cost += sample_area * std::max(0.0, -query.SignedPlaneDistance(points[k]) - slack);
      }
      const int n = params_.split_hull_samples;
      const double hull_sample_area = SurfaceArea(hull.mesh) / n;
      const double threshold = overhang_tolerance_m_ - tolerance_m_ + slack;
      for (const SurfaceSample& q : SampleSurface(hull.mesh, n, 29)) {
        cost += hull_sample_area * Overhang(q.p, threshold);
      }
    }
    return cost;
  }

  bool Split(const Piece& piece, Piece* left, Piece* right) const {
    // The piece's samples, thinned for the candidate evaluation.
    std::vector<int> subset;
    const size_t stride =
        std::max<size_t>(1, piece.samples.size() / static_cast<size_t>(params_.split_samples));
    for (size_t i = 0; i < piece.samples.size(); i += stride) subset.push_back(piece.samples[i]);
    const double subset_area = sample_area_ * static_cast<double>(stride);
    Eigen::AlignedBox3d extent;
    for (int s : piece.samples) extent.extend(samples_[s]);
    for (int t : piece.triangles) {
      // Clip the surface's extent to the box: the cut must fall inside the material.
      Eigen::AlignedBox3d b = triangle_boxes_[t].intersection(piece.boxes.front());
      if (!b.isEmpty()) extent.extend(b);
    }
    extent = extent.intersection(piece.boxes.front());
    // The deepest misfitting sample marks the concavity: a cut through it is often the right
    // one (the reflex edge of an L).
    Eigen::Vector3d deepest = extent.center();
    {
      const PolytopeQuery query(piece.hull);
      double worst = 0.0;
      for (int s : piece.samples) {
        const double d = std::abs(query.SignedPlaneDistance(samples_[s]));
        if (d > worst) {
          worst = d;
          deepest = samples_[s];
        }
      }
    }
    double best_cost = kInf;
    int best_axis = -1;
    double best_plane = 0.0;
    for (int a = 0; a < 3; ++a) {
      const double lo = extent.min()[a], hi = extent.max()[a];
      if (!(hi - lo > min_piece_size_m_)) continue;
      const double margin = 0.5 * min_piece_size_m_;
      // The middle, and the deepest misfit when it is inside (12 candidates instead of these
      // 6 gave 5-15 % fewer hulls on the dev scans for ~1.5x the load time).
      std::vector<double> planes = {lo + 0.5 * (hi - lo)};
      if (deepest[a] > lo + margin && deepest[a] < hi - margin) planes.push_back(deepest[a]);
      for (double plane : planes) {
        const double cost = SplitCost(subset, subset_area, a, plane);
        // Ties (e.g. no misfit estimated on either side) go to the longest axis's middle.
        const double tie_break = 1e-12 * (hi - lo);
        if (cost - tie_break < best_cost) {
          best_cost = cost - tie_break;
          best_axis = a;
          best_plane = plane;
        }
      }
    }
    if (best_axis < 0) return false;
    left->boxes = piece.boxes;
    right->boxes = piece.boxes;
    left->boxes.front().max()[best_axis] = best_plane;
    right->boxes.front().min()[best_axis] = best_plane;
    for (Piece* child : {left, right}) {
      for (int t : piece.triangles) {
        if (child->boxes.front().intersects(triangle_boxes_[t])) child->triangles.push_back(t);
      }
    }
    // A sample in the cut plane belongs to both sides (its face may be the boundary of either).
    const double on_plane = 1e-9 * bounds_.diagonal().norm();
    for (int s : piece.samples) {
      const double x = samples_[s][best_axis];
      if (x < best_plane + on_plane) left->samples.push_back(s);
      if (x > best_plane - on_plane) right->samples.push_back(s);
    }
    Finish(*left);
    Finish(*right);
    return true;
  }

  const TriangleMesh& mesh_;
  const bool closed_;
  const DecompositionParams params_;
  Eigen::AlignedBox3d bounds_;
  std::vector<Eigen::AlignedBox3d> triangle_boxes_;
  std::vector<Eigen::Vector3d> normals_;
  std::vector<Eigen::Vector3d> shell_offsets_;  // open surfaces: per triangle, inward
  std::vector<Eigen::Vector3d> samples_;
  std::vector<int> sample_triangles_;
  std::unique_ptr<WindingIndex> winding_;
  SurfaceDistance surface_;
  double area_ = 0.0;
  double sample_area_ = 0.0;
  double overhang_tolerance_m_ = 0.0;
  double tolerance_m_ = 0.0;
  double min_piece_size_m_ = 0.0;
};

}  // namespace

std::vector<ConvexHull> DecomposeToFit(const TriangleMesh& mesh, bool closed,
                                       const DecompositionParams& params) {
  std::vector<ConvexHull> hulls;
  if (mesh.triangles.size() >= 2) hulls = Decomposer(mesh, closed, params).Run();
  if (hulls.empty()) hulls.push_back(ComputeHull(mesh.vertices, params.max_hull_vertices));
  MergeHullsToCap(hulls, params.max_hulls, params.max_hull_vertices);
  return hulls;
}

}  // namespace objects_internal
}  // namespace affordbench
