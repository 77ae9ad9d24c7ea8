// The virtual depth camera (depth_camera.h): OSMesa depth render, noise, back-projection,
// PCL voxel grid + farthest-point thinning, nearest-point label transfer.
#include "affordbench/sim/depth_camera.h"

#include <pcl/filters/voxel_grid.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "affordbench/core/error.h"
#include "affordbench/core/random.h"
#include "affordbench/core/sampling.h"
#include "offscreen.h"

namespace affordbench::render {
namespace {

constexpr double kPi = 3.14159265358979323846;
using Mat4 = Eigen::Matrix<double, 4, 4, Eigen::ColMajor>;

void CheckIntrinsics(const DepthIntrinsics& k) {
  auto bad = [](const std::string& field, const std::string& problem) {
    throw InputError("depth camera", field, problem);
  };
  if (k.width <= 0 || k.height <= 0 || k.width > 8192 || k.height > 8192) {
    bad("size", "image size " + std::to_string(k.width) + "x" + std::to_string(k.height) +
                    " must be 1..8192 per side");
  }
  if (!(k.fx > 0) || !(k.fy > 0) || !std::isfinite(k.fx) || !std::isfinite(k.fy)) {
    bad("fx/fy", "focal lengths must be positive and finite");
  }
  if (!std::isfinite(k.cx) || !std::isfinite(k.cy)) bad("cx/cy", "must be finite");
  if (!(k.min_depth_m >= 0) || !(k.max_depth_m > k.min_depth_m)) {
    bad("depth range", "expected 0 <= min_depth_m < max_depth_m");
  }
}

// The depth camera's OSMesa context, created once and kept (creating one and compiling
// llvmpipe's shaders is most of a render's cost); bound to the calling thread by each render,
// under RenderMutex(). Its colour buffer is resized when the image size changes.
struct CachedContext {
  OSMesaContext context = nullptr;
  std::vector<uint8_t> buffer;
};

void MakeCachedContextCurrent(int width, int height) {
  static CachedContext cached;  // guarded by RenderMutex()
  if (!cached.context) {
    cached.context = CreateRgbaDepth24Context();
  }
  cached.buffer.resize(static_cast<size_t>(width) * height * 4);
  if (!OSMesaMakeCurrent(cached.context, cached.buffer.data(), GL_UNSIGNED_BYTE, width, height)) {
    throw std::runtime_error("render: OSMesaMakeCurrent failed");
  }
}

}  // namespace

DepthIntrinsics D435Depth640x480() { return DepthIntrinsics{}; }

int64_t DepthImage::ValidPixels() const {
  int64_t n = 0;
  for (float z : z_m) n += z > 0;
  return n;
}

Eigen::Isometry3d OrbitCameraPose(const Eigen::Vector3d& target_O, double azimuth_deg,
                                  double elevation_deg, double distance_m) {
  if (!(distance_m > 0) || !std::isfinite(distance_m)) {
    throw InputError("camera pose", "distance_m",
                     "expected a positive distance, got " + std::to_string(distance_m));
  }
  if (!std::isfinite(azimuth_deg) || !std::isfinite(elevation_deg) || elevation_deg < -90 ||
      elevation_deg > 90) {
    throw InputError("camera pose", "elevation_deg",
                     "expected finite angles and an elevation in [-90, 90] degrees");
  }
  const double az = azimuth_deg * kPi / 180, el = elevation_deg * kPi / 180;
  const Eigen::Vector3d dir(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
  const Eigen::Vector3d eye = target_O + distance_m * dir;
  const Eigen::Vector3d z = -dir;  // optical axis, towards the target
  Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ());
  if (x.norm() < 1e-9) x = z.cross(Eigen::Vector3d::UnitY());  // straight above or below
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);  // image down: towards -z of O
  Eigen::Isometry3d X_OC = Eigen::Isometry3d::Identity();
  X_OC.linear().col(0) = x;
  X_OC.linear().col(1) = y;
  X_OC.linear().col(2) = z;
  X_OC.translation() = eye;
  return X_OC;
}

DepthImage RenderDepth(const TriangleMesh& mesh, const Eigen::Isometry3d& X_OC,
                       const DepthIntrinsics& k) {
  CheckIntrinsics(k);
  DepthImage image;
  image.width = k.width;
  image.height = k.height;
  image.z_m.assign(static_cast<size_t>(k.width) * k.height, 0.0f);
  // The depth range of the mesh in front of the camera: near and far planes hug it, so the
  // 24-bit depth buffer resolves ~1e-7 m at grasp range.
  const Eigen::Isometry3d X_CO = X_OC.inverse();
  double z_lo = std::numeric_limits<double>::infinity(), z_hi = 0;
  for (const Eigen::Vector3d& v : mesh.vertices) {
    const double z = (X_CO * v).z();
    z_lo = std::min(z_lo, z);
    z_hi = std::max(z_hi, z);
  }
  if (mesh.triangles.empty() || z_hi <= 0) return image;  // nothing in front of the camera
  const double near = std::max(1e-3, z_lo - 1e-3), far = z_hi + 1e-3;

  // OpenGL projection of the pinhole: pixel centre (u, v) (v top-down) at window
  // (u + 0.5, H - v - 0.5); eye coordinates are C with y and z flipped.
  const double W = k.width, H = k.height;
  Mat4 P = Mat4::Zero();
  P(0, 0) = 2 * k.fx / W;
  P(0, 2) = -(2 * (k.cx + 0.5) / W - 1);
  P(1, 1) = 2 * k.fy / H;
  P(1, 2) = -(2 * (H - 0.5 - k.cy) / H - 1);
  P(2, 2) = (far + near) / (near - far);
  P(2, 3) = 2 * far * near / (near - far);
  P(3, 2) = -1;
  Mat4 flip = Mat4::Identity();
  flip(1, 1) = -1;
  flip(2, 2) = -1;
  const Mat4 V = flip * X_CO.matrix();

  std::vector<float> depth(static_cast<size_t>(k.width) * k.height, 1.0f);
  {
    std::lock_guard<std::mutex> lock(RenderMutex());
    MakeCachedContextCurrent(k.width, k.height);
    glViewport(0, 0, k.width, k.height);
    glClearDepth(1.0);
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    glEnable(GL_DEPTH_TEST);
    glDepthFunc(GL_LESS);
    glDisable(GL_CULL_FACE);  // scans are often open or inconsistently wound
    glDisable(GL_LIGHTING);
    glMatrixMode(GL_PROJECTION);
    glLoadMatrixd(P.data());
    glMatrixMode(GL_MODELVIEW);
    glLoadMatrixd(V.data());
    glEnableClientState(GL_VERTEX_ARRAY);
    glVertexPointer(3, GL_DOUBLE, sizeof(Eigen::Vector3d), mesh.vertices.data());
    glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(mesh.triangles.size() * 3), GL_UNSIGNED_INT,
                   mesh.triangles.data());
    glDisableClientState(GL_VERTEX_ARRAY);
    glFinish();
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glReadPixels(0, 0, k.width, k.height, GL_DEPTH_COMPONENT, GL_FLOAT, depth.data());
  }
  for (int row = 0; row < k.height; ++row) {
    const float* src = depth.data() + static_cast<size_t>(k.height - 1 - row) * k.width;  // flip
    float* dst = image.z_m.data() + static_cast<size_t>(row) * k.width;
    for (int u = 0; u < k.width; ++u) {
      const double d = src[u];
      if (d >= 1.0) continue;  // background
      const double z_ndc = 2 * d - 1;
      const double z = 2 * far * near / ((far + near) - z_ndc * (far - near));
      if (z < k.min_depth_m || z > k.max_depth_m) continue;
      dst[u] = static_cast<float>(z);
    }
  }
  return image;
}

void ApplyDepthNoise(DepthImage& image, const DepthNoise& noise) {
  if (!noise.enabled) return;
  if (!(noise.depth_sigma_per_m >= 0) || !(noise.edge_dropout >= 0 && noise.edge_dropout <= 1) ||
      !(noise.edge_step_m > 0)) {
    throw InputError("depth noise", "",
                     "expected depth_sigma_per_m >= 0, edge_dropout in [0, 1], edge_step_m > 0");
  }
  Rng rng(noise.seed);
  const DepthImage clean = image;
  const int W = image.width, H = image.height;
  for (int v = 0; v < H; ++v) {
    for (int u = 0; u < W; ++u) {
      const float z = clean.At(u, v);
      if (z <= 0) continue;
      bool edge = false;
      const int du[4] = {1, -1, 0, 0}, dv[4] = {0, 0, 1, -1};
      for (int n = 0; n < 4 && !edge; ++n) {
        const int uu = u + du[n], vv = v + dv[n];
        if (uu < 0 || vv < 0 || uu >= W || vv >= H) continue;
        const float zn = clean.At(uu, vv);
        edge = zn <= 0 || std::abs(zn - z) > noise.edge_step_m;
      }
      float& out = image.z_m[static_cast<size_t>(v) * W + u];
      // One uniform and one normal per valid pixel, whether or not used: the draws of a pixel
      // do not depend on its neighbours' fates.
      const double drop = rng.Uniform();
      const double gauss = rng.Normal();
      if (edge && drop < noise.edge_dropout) {
        out = 0;
        continue;
      }
      out = static_cast<float>(std::max(1e-4, z + gauss * noise.depth_sigma_per_m * z));
    }
  }
}

std::vector<Eigen::Vector3f> BackProject(const DepthImage& image, const DepthIntrinsics& k,
                                         const Eigen::Isometry3d& X_OC) {
  std::vector<Eigen::Vector3f> points;
  for (int v = 0; v < image.height; ++v) {
    for (int u = 0; u < image.width; ++u) {
      const double z = image.At(u, v);
      if (z <= 0) continue;
      const Eigen::Vector3d p_C((u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z);
      points.push_back((X_OC * p_C).cast<float>());
    }
  }
  return points;
}

std::vector<Eigen::Vector3f> ResampleCloud(const std::vector<Eigen::Vector3f>& points, size_t n,
                                           double voxel_m, uint64_t seed) {
  if (points.empty() || n == 0) return {};
  Eigen::AlignedBox3f box;
  for (const auto& p : points) box.extend(p);
  // PCL's voxel grid refuses more than 2^31 voxels: widen the leaf for huge extents.
  const double extent = box.sizes().maxCoeff();
  const double leaf = std::max({voxel_m, extent / 1200.0, 1e-6});
  pcl::PointCloud<pcl::PointXYZ>::Ptr in(new pcl::PointCloud<pcl::PointXYZ>);
  in->reserve(points.size());
  for (const auto& p : points) in->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
  pcl::PointCloud<pcl::PointXYZ> voxels;
  pcl::VoxelGrid<pcl::PointXYZ> grid;
  grid.setInputCloud(in);
  const float l = static_cast<float>(leaf);
  grid.setLeafSize(l, l, l);
  grid.filter(voxels);
  std::vector<Eigen::Vector3d> centres;
  centres.reserve(voxels.size());
  for (const auto& p : voxels) centres.emplace_back(p.x, p.y, p.z);
  std::vector<Eigen::Vector3f> out;
  out.reserve(n);
  if (centres.size() >= n) {
    for (size_t i : FarthestPointIndices(centres, n)) out.push_back(centres[i].cast<float>());
    return out;
  }
  for (const auto& c : centres) out.push_back(c.cast<float>());
  Rng rng(seed);
  while (out.size() < n) out.push_back(centres[rng.UniformInt(centres.size())].cast<float>());
  return out;
}

PartialView RenderPartialView(const TriangleMesh& mesh, const PartialViewOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  PartialView view;
  if (options.pose.X_OC) {
    view.X_OC = *options.pose.X_OC;
  } else {
    Eigen::AlignedBox3d box;
    for (const Eigen::Vector3d& v : mesh.vertices) box.extend(v);
    const Eigen::Vector3d centre = mesh.vertices.empty() ? Eigen::Vector3d(Eigen::Vector3d::Zero())
                                                         : Eigen::Vector3d(box.center());
    try {
      view.X_OC = OrbitCameraPose(centre, options.pose.azimuth_deg, options.pose.elevation_deg,
                                  options.pose.distance_m);
    } catch (const InputError& e) {
      throw InputError(options.where, e.field(), e.what());
    }
  }
  DepthImage image = RenderDepth(mesh, view.X_OC, options.intrinsics);
  ApplyDepthNoise(image, options.noise);
  const std::vector<Eigen::Vector3f> seen = BackProject(image, options.intrinsics, view.X_OC);
  view.seen_points = static_cast<int64_t>(seen.size());
  if (seen.empty()) {
    const Eigen::Vector3d t = view.X_OC.translation();
    char where[160];
    std::snprintf(where, sizeof(where), "camera at (%.3f, %.3f, %.3f) m in O", t.x(), t.y(), t.z());
    throw InputError(options.where, "",
                     std::string("the camera sees no point of the object (") + where +
                         ", depth range " + std::to_string(options.intrinsics.min_depth_m) + "-" +
                         std::to_string(options.intrinsics.max_depth_m) +
                         " m); expected a view with the object in front of the camera and in "
                         "range: check azimuth, elevation, distance or X_OC");
  }
  view.points = ResampleCloud(seen, options.n_points, options.voxel_m, options.seed);
  {
    // Distinct points before the refill (FPS keeps n; a refill repeats some).
    std::vector<Eigen::Vector3f> sorted = view.points;
    auto less = [](const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
      return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
    };
    std::sort(sorted.begin(), sorted.end(), less);
    view.distinct_points = std::unique(sorted.begin(), sorted.end()) - sorted.begin();
  }
  view.render_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return view;
}

LabelledCloud TransferLabels(const LabelledCloud& labelled,
                             const std::vector<Eigen::Vector3f>& points) {
  LabelledCloud out;
  out.points = points;
  if ((labelled.affordances.empty() && labelled.normals.empty()) || labelled.points.empty()) {
    return out;
  }
  pcl::PointCloud<pcl::PointXYZ>::Ptr source(new pcl::PointCloud<pcl::PointXYZ>);
  source->reserve(labelled.points.size());
  for (const auto& p : labelled.points) source->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  tree.setInputCloud(source);
  std::vector<int> nearest(points.size(), 0);
  std::vector<int> index(1);
  std::vector<float> distance(1);
  for (size_t i = 0; i < points.size(); ++i) {
    const pcl::PointXYZ q(points[i].x(), points[i].y(), points[i].z());
    if (tree.nearestKSearch(q, 1, index, distance) > 0) nearest[i] = index[0];
  }
  if (labelled.normals.size() == labelled.points.size()) {
    out.normals.resize(points.size());
    for (size_t i = 0; i < points.size(); ++i) out.normals[i] = labelled.normals[nearest[i]];
  }
  for (const AffordanceLabels& a : labelled.affordances) {
    AffordanceLabels t;
    t.text = a.text;
    t.grasp_type = a.grasp_type;
    t.region.resize(points.size());
    t.grasp_region.resize(points.size());
    for (size_t i = 0; i < points.size(); ++i) {
      const size_t j = static_cast<size_t>(nearest[i]);
      t.region[i] = j < a.region.size() ? a.region[j] : 0;
      t.grasp_region[i] = j < a.grasp_region.size() ? a.grasp_region[j] : 0;
    }
    out.affordances.push_back(std::move(t));
  }
  return out;
}

}  // namespace affordbench::render
