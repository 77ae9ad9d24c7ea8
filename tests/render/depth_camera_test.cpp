#include "affordbench/sim/depth_camera.h"

#include <gtest/gtest.h>

#include <cmath>

#include "affordbench/core/error.h"

namespace affordbench::render {
namespace {

// A cube of side `side` centred at the origin of O, outward triangles.
TriangleMesh Cube(double side) {
  TriangleMesh m;
  const double h = side / 2;
  for (int i = 0; i < 8; ++i)
    m.vertices.emplace_back(i & 1 ? h : -h, i & 2 ? h : -h, i & 4 ? h : -h);
  const int faces[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : faces) {
    m.triangles.emplace_back(f[0], f[1], f[2]);
    m.triangles.emplace_back(f[0], f[2], f[3]);
  }
  return m;
}

PartialViewOptions FrontView(double distance_m) {
  PartialViewOptions o;
  o.pose.azimuth_deg = 0;
  o.pose.elevation_deg = 0;
  o.pose.distance_m = distance_m;
  o.where = "test view front";
  return o;
}

TEST(DepthCamera, D435NumbersAreThePinholeOfTheDocs) {
  const DepthIntrinsics k = D435Depth640x480();
  EXPECT_EQ(k.width, 640);
  EXPECT_EQ(k.height, 480);
  EXPECT_DOUBLE_EQ(k.fx, 385.0);
  EXPECT_DOUBLE_EQ(k.fy, 385.0);
  EXPECT_DOUBLE_EQ(k.cx, 319.5);
  EXPECT_DOUBLE_EQ(k.cy, 239.5);
}

TEST(DepthCamera, OrbitPoseLooksAtTheTargetWithImageUpAlongZ) {
  const Eigen::Isometry3d X_OC = OrbitCameraPose(Eigen::Vector3d(0, 0, 0.1), 90, 0, 0.5);
  EXPECT_NEAR((X_OC.translation() - Eigen::Vector3d(0, 0.5, 0.1)).norm(), 0, 1e-12);
  EXPECT_NEAR((X_OC.linear().col(2) - Eigen::Vector3d(0, -1, 0)).norm(), 0, 1e-12);  // optical
  EXPECT_NEAR((X_OC.linear().col(1) - Eigen::Vector3d(0, 0, -1)).norm(), 0, 1e-12);  // image down
  EXPECT_NEAR(X_OC.linear().determinant(), 1.0, 1e-12);
  EXPECT_THROW(OrbitCameraPose(Eigen::Vector3d::Zero(), 0, 0, 0.0), InputError);
  // Straight above still gives a proper rotation.
  const Eigen::Isometry3d top = OrbitCameraPose(Eigen::Vector3d::Zero(), 0, 90, 0.4);
  EXPECT_NEAR(top.linear().determinant(), 1.0, 1e-12);
  EXPECT_NEAR((top.linear().col(2) - Eigen::Vector3d(0, 0, -1)).norm(), 0, 1e-12);
}

TEST(DepthCamera, DepthOfACubeFaceIsItsDistanceAndItsAreaThePinholes) {
  const TriangleMesh cube = Cube(0.1);
  const DepthIntrinsics k = D435Depth640x480();
  const Eigen::Isometry3d X_OC = OrbitCameraPose(Eigen::Vector3d::Zero(), 0, 0, 0.5);
  const DepthImage image = RenderDepth(cube, X_OC, k);
  ASSERT_EQ(image.width, 640);
  ASSERT_EQ(image.height, 480);
  // The +x face is 0.45 m away along the optical axis.
  EXPECT_NEAR(image.At(320, 240), 0.45, 1e-5);
  EXPECT_NEAR(image.At(300, 220), 0.45, 1e-5);
  EXPECT_EQ(image.At(0, 0), 0.0f);  // background
  // The face spans 385 * 0.1 / 0.45 = 85.6 px on a side: ~7,320 pixels.
  const double expected = std::pow(385 * 0.1 / 0.45, 2);
  EXPECT_NEAR(static_cast<double>(image.ValidPixels()), expected, 0.03 * expected);
  // Back-projected, every point lies on the face x = 0.05 in O.
  const std::vector<Eigen::Vector3f> points = BackProject(image, k, X_OC);
  ASSERT_EQ(static_cast<int64_t>(points.size()), image.ValidPixels());
  double top = -1, bottom = 1;
  for (const auto& p : points) {
    ASSERT_NEAR(p.x(), 0.05, 1e-4);
    ASSERT_LE(std::abs(p.y()), 0.0515);
    ASSERT_LE(std::abs(p.z()), 0.0515);
    top = std::max(top, double(p.z()));
    bottom = std::min(bottom, double(p.z()));
  }
  EXPECT_NEAR(top, 0.05, 0.002);
  EXPECT_NEAR(bottom, -0.05, 0.002);
}

TEST(DepthCamera, ImageRowsAreTopDownAndColumnsLeftToRight) {
  const DepthIntrinsics k = D435Depth640x480();
  const Eigen::Isometry3d X_OC = OrbitCameraPose(Eigen::Vector3d::Zero(), 0, 0, 0.5);
  DepthImage image;
  image.width = k.width;
  image.height = k.height;
  image.z_m.assign(640 * 480, 0.0f);
  image.z_m[100 * 640 + 500] = 0.5f;  // row 100 (upper half), column 500 (right half)
  const std::vector<Eigen::Vector3f> p = BackProject(image, k, X_OC);
  ASSERT_EQ(p.size(), 1u);
  EXPECT_GT(p[0].z(), 0.1);  // up in the image is +z of O
  // Camera on +x looking at -x: image right is +y of O.
  EXPECT_GT(p[0].y(), 0.1);
  EXPECT_NEAR(p[0].z(), (239.5 - 100) * 0.5 / 385, 1e-6);
  EXPECT_NEAR(p[0].y(), (500 - 319.5) * 0.5 / 385, 1e-6);
}

TEST(DepthCamera, PartialViewHasTheEngineSizeAndRecordsWhatWasSeen) {
  const TriangleMesh cube = Cube(0.1);
  PartialViewOptions near = FrontView(0.5);
  near.pose.azimuth_deg = 30;
  near.pose.elevation_deg = 30;
  const PartialView view = RenderPartialView(cube, near);
  ASSERT_EQ(view.points.size(), 2048u);
  EXPECT_GT(view.seen_points, 2048);
  EXPECT_EQ(view.distinct_points, 2048);
  // Only the three faces towards the camera (+x, +y, +z) are seen.
  for (const auto& p : view.points) {
    const double m = std::max({p.x(), p.y(), p.z()});
    ASSERT_NEAR(m, 0.05, 1e-3);
  }
  // Far away the cube covers ~60 pixels: the cloud is refilled by draws with replacement.
  const PartialView far = RenderPartialView(cube, FrontView(5.0));
  ASSERT_EQ(far.points.size(), 2048u);
  EXPECT_NEAR(static_cast<double>(far.seen_points), std::pow(385 * 0.1 / 4.95, 2), 20);
  EXPECT_LT(far.distinct_points, 100);
  // Deterministic.
  const PartialView again = RenderPartialView(cube, FrontView(5.0));
  EXPECT_EQ(again.points, far.points);
}

TEST(DepthCamera, AViewThatSeesNothingIsAnErrorNamingTheView) {
  const TriangleMesh cube = Cube(0.1);
  PartialViewOptions away = FrontView(0.5);
  Eigen::Isometry3d X_OC = OrbitCameraPose(Eigen::Vector3d::Zero(), 0, 0, 0.5);
  X_OC.linear() = X_OC.linear() * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY());  // turned
  away.pose.X_OC = X_OC;
  try {
    RenderPartialView(cube, away);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("test view front"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("sees no point"), std::string::npos) << e.what();
  }
  // Inside the D435's minimum range (0.105 m) nothing reads either.
  PartialViewOptions close = FrontView(0.05 + 0.08);
  EXPECT_THROW(RenderPartialView(cube, close), InputError);
}

TEST(DepthCamera, NoiseIsSeededDepthProportionalAndDropsEdgePixels) {
  const TriangleMesh cube = Cube(0.1);
  const DepthIntrinsics k = D435Depth640x480();
  const Eigen::Isometry3d X_OC = OrbitCameraPose(Eigen::Vector3d::Zero(), 0, 0, 0.5);
  const DepthImage clean = RenderDepth(cube, X_OC, k);
  DepthNoise noise;
  noise.enabled = true;
  noise.seed = 7;
  DepthImage a = clean, b = clean, c = clean;
  ApplyDepthNoise(a, noise);
  ApplyDepthNoise(b, noise);
  noise.seed = 8;
  ApplyDepthNoise(c, noise);
  EXPECT_EQ(a.z_m, b.z_m);
  EXPECT_NE(a.z_m, c.z_m);
  // Axial noise: sigma = 0.2 % of 0.45 m = 0.9 mm on the interior pixels.
  double sum = 0, sum2 = 0;
  long n = 0, dropped = 0, edge = 0;
  for (int v = 1; v < 479; ++v) {
    for (int u = 1; u < 639; ++u) {
      if (clean.At(u, v) <= 0) continue;
      const bool is_edge = clean.At(u + 1, v) <= 0 || clean.At(u - 1, v) <= 0 ||
                           clean.At(u, v + 1) <= 0 || clean.At(u, v - 1) <= 0;
      edge += is_edge;
      if (a.At(u, v) <= 0) {
        ++dropped;
        EXPECT_TRUE(is_edge) << u << "," << v;
        continue;
      }
      if (is_edge) continue;
      const double d = a.At(u, v) - clean.At(u, v);
      sum += d;
      sum2 += d * d;
      ++n;
    }
  }
  ASSERT_GT(n, 5000);
  const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(sd, 0.0009, 0.0001);
  EXPECT_NEAR(mean, 0.0, 0.0001);
  // About half of the ~340 edge pixels dropped.
  ASSERT_GT(edge, 250);
  EXPECT_NEAR(static_cast<double>(dropped) / edge, 0.5, 0.12);
}

TEST(DepthCamera, ResampleThinsWithFarthestPointsAndFillsWithReplacement) {
  std::vector<Eigen::Vector3f> line;
  for (int i = 0; i < 1000; ++i) line.emplace_back(0.0005f * i, 0, 0);  // 0.5 mm apart
  // 1 mm voxels: 500 of them; thinned to 100 by farthest points: the ends are kept.
  const std::vector<Eigen::Vector3f> thin = ResampleCloud(line, 100, 0.001, 1);
  ASSERT_EQ(thin.size(), 100u);
  float lo = 1, hi = -1;
  for (const auto& p : thin) lo = std::min(lo, p.x()), hi = std::max(hi, p.x());
  EXPECT_LT(lo, 0.001f);
  EXPECT_GT(hi, 0.498f);
  const std::vector<Eigen::Vector3f> filled = ResampleCloud(line, 2048, 0.001, 1);
  ASSERT_EQ(filled.size(), 2048u);
  EXPECT_EQ(ResampleCloud(line, 2048, 0.001, 1), filled);
  EXPECT_NE(ResampleCloud(line, 2048, 0.001, 2), filled);
  EXPECT_TRUE(ResampleCloud({}, 2048, 0.001, 1).empty());
}

TEST(DepthCamera, LabelsComeFromTheNearestLabelledPoint) {
  LabelledCloud labelled;
  labelled.points = {{0.05f, 0, 0}, {-0.05f, 0, 0}};
  AffordanceLabels grasp;
  grasp.text = "grasp";
  grasp.region = {1, 0};
  grasp.grasp_region = {0, 1};
  labelled.affordances.push_back(grasp);
  const LabelledCloud out = TransferLabels(labelled, {{0.04f, 0.01f, 0}, {-0.01f, 0, 0.02f}});
  ASSERT_EQ(out.affordances.size(), 1u);
  EXPECT_EQ(out.affordances[0].text, "grasp");
  EXPECT_EQ(out.affordances[0].region, (std::vector<uint8_t>{1, 0}));
  EXPECT_EQ(out.affordances[0].grasp_region, (std::vector<uint8_t>{0, 1}));
  EXPECT_TRUE(TransferLabels(LabelledCloud{}, {{0, 0, 0}}).affordances.empty());
}

}  // namespace
}  // namespace affordbench::render
