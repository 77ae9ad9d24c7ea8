// A virtual depth camera: what a RealSense D435's depth stream would see of an object. The
// object's surface mesh is rendered headless with OSMesa (depth buffer only), optionally
// corrupted by the sensor's noise model (seeded), back-projected to points in the object frame
// O, and thinned to the engine's cloud size with PCL's voxel grid and farthest-point sampling.
// Numbers and the noise model: sim/src/render/README.md, "Depth camera".
//
// Frames: O the object (mesh) frame; C the camera, OpenCV convention: +z along the optical
// axis (into the scene), +x to the right in the image, +y down. X_OC is C in O. Pixel (u, v)
// is column u, row v (top-down), its centre at integer coordinates.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "affordbench/core/cloud.h"
#include "affordbench/sim/object.h"

namespace affordbench::render {

/// Pinhole intrinsics of a depth stream (pixels) and its valid range (metres).
struct DepthIntrinsics {
  int width = 640;
  int height = 480;
  double fx = 385.0, fy = 385.0;  // focal lengths, px
  double cx = 319.5, cy = 239.5;  // principal point, px (the image centre)
  double min_depth_m = 0.105;     // closer surfaces read 0 (D435 minimum z at 640 x 480)
  double max_depth_m = 10.0;      // farther ones read 0 too
};
/// The D435's depth stream at 640 x 480 (a typical factory calibration rounds to these numbers:
/// fx = fy = 385 px, principal point at the centre, horizontal FOV 2 atan(320/385) = 79.4 deg).
DepthIntrinsics D435Depth640x480();

/// The sensor's noise (off by default). Applied per valid pixel, seeded, in this order:
///  1. edge dropout: a pixel whose 4-neighbourhood holds background or a depth step larger
///     than `edge_step_m` is dropped (reads 0) with probability `edge_dropout`: stereo
///     matching fails on occluding edges, where a real D435 leaves holes;
///  2. axial noise: z += N(0, (depth_sigma_per_m * z)^2), a depth-proportional Gaussian.
/// The defaults: sigma = 0.2 % of the depth (1.0 mm at 0.5 m, the D435's stereo RMS
/// z^2 * 0.08 px / (fx * 50 mm baseline) at that range; the datasheet's "<= 2 % at 2 m"
/// bounds it from above), half of the edge pixels dropped.
struct DepthNoise {
  bool enabled = false;
  double depth_sigma_per_m = 0.002;
  double edge_dropout = 0.5;
  double edge_step_m = 0.01;
  uint64_t seed = 0;
};

/// Where the camera is. Either an orbit around the centre of the object's bounding box (the
/// camera at `distance_m` along the direction of azimuth (about +z of O, from +x) and elevation
/// (above the xy plane), looking at the centre, image up towards +z of O), or an explicit X_OC.
struct CameraPose {
  double azimuth_deg = 0.0;
  double elevation_deg = 30.0;
  double distance_m = 0.5;
  std::optional<Eigen::Isometry3d> X_OC;  // given: used instead of the orbit
};

/// X_OC of an orbit pose (above) around `target_O`. Throws InputError for a distance <= 0.
Eigen::Isometry3d OrbitCameraPose(const Eigen::Vector3d& target_O, double azimuth_deg,
                                  double elevation_deg, double distance_m);

/// A rendered depth image: z along the optical axis (metres), 0 = no return. Rows top-down.
struct DepthImage {
  int width = 0, height = 0;
  std::vector<float> z_m;  // (height x width)
  float At(int u, int v) const { return z_m[static_cast<size_t>(v) * width + u]; }
  int64_t ValidPixels() const;
};

/// Renders the depth of `mesh` (O frame) seen from X_OC (OSMesa, serialised with the report
/// renderer, safe to call from several threads). No noise. Throws InputError for bad
/// intrinsics and std::runtime_error if OSMesa cannot create a context.
DepthImage RenderDepth(const TriangleMesh& mesh, const Eigen::Isometry3d& X_OC,
                       const DepthIntrinsics& intrinsics);

/// Applies DepthNoise (above) to a depth image in place. Deterministic for a given seed.
void ApplyDepthNoise(DepthImage& image, const DepthNoise& noise);

/// Every valid pixel back-projected through the intrinsics, in O.
std::vector<Eigen::Vector3f> BackProject(const DepthImage& image, const DepthIntrinsics& intrinsics,
                                         const Eigen::Isometry3d& X_OC);

/// Thins or fills `points` to exactly `n` points: a PCL voxel grid of `voxel_m` (evens out
/// the pixel density, which grows on surfaces close to or facing the camera), then, with more
/// than `n` voxels, farthest-point sampling down to `n`; with fewer, the voxels plus draws with
/// replacement from them (seeded) up to `n`. Empty in, empty out.
std::vector<Eigen::Vector3f> ResampleCloud(const std::vector<Eigen::Vector3f>& points, size_t n,
                                           double voxel_m, uint64_t seed);

/// A partial view: the cloud the engine gets and what the camera saw.
struct PartialView {
  std::vector<Eigen::Vector3f> points;  // (n) O frame
  int64_t seen_points = 0;              // valid depth pixels on the object (after noise)
  int64_t distinct_points = 0;          // distinct points in `points` (< n when refilled)
  Eigen::Isometry3d X_OC = Eigen::Isometry3d::Identity();
  double render_ms = 0;  // render + noise + back-projection + resampling, wall
};

struct PartialViewOptions {
  DepthIntrinsics intrinsics = D435Depth640x480();
  CameraPose pose;
  DepthNoise noise;
  size_t n_points = 2048;
  double voxel_m = 0.001;
  uint64_t seed = 0;  // the refill's draws (the noise has its own seed)
  /// Names the view in errors, e.g. "objects[2] view d435_az30_el20_d0.50".
  std::string where = "view";
};

/// Renders, back-projects and resamples (above). Throws InputError(where, ...) naming the view
/// when the camera sees no point of the object (behind it, too close, out of range, or the
/// object out of the field of view), never an empty cloud.
PartialView RenderPartialView(const TriangleMesh& mesh, const PartialViewOptions& options);

/// The labels of `points` taken from the nearest point of `labelled` (same frame): for each
/// affordance, region and grasp region of the nearest labelled point, and its normal when
/// `labelled` has normals. A `labelled` without labels or normals gives a bare cloud.
LabelledCloud TransferLabels(const LabelledCloud& labelled,
                             const std::vector<Eigen::Vector3f>& points);

}  // namespace affordbench::render
