#include "affordbench/core/pose.h"

#include <gtest/gtest.h>

#include <cmath>

#include "affordbench/core/error.h"
#include "affordbench/core/random.h"
#include "affordbench/core/robotiq_2f85.h"

namespace affordbench {
namespace {

TEST(Pose, ParsesSpacesAndCommasAndNormalisesQuaternion) {
  const Pose7 p = ParsePose7("0, 0, 0, 2, 0.1 0.2 0.3");
  const Eigen::Isometry3d X = PoseFromXyzwXyz(p);
  EXPECT_TRUE(X.linear().isApprox(Eigen::Matrix3d::Identity()));
  EXPECT_DOUBLE_EQ(X.translation().y(), 0.2);
}

TEST(Pose, QuaternionOrderIsXyzw) {
  // 90 degrees about +z: (x,y,z,w) = (0, 0, sin45, cos45).
  const double s = std::sqrt(0.5);
  const Eigen::Isometry3d X = PoseFromXyzwXyz({0, 0, s, s, 0, 0, 0});
  const Eigen::Vector3d x_rotated = X.linear() * Eigen::Vector3d::UnitX();
  EXPECT_NEAR(x_rotated.y(), 1.0, 1e-12);
}

TEST(Pose, RejectsZeroAndNonFiniteQuaternions) {
  EXPECT_THROW(ParsePose7("0 0 0 0 0 0 0"), InputError);
  EXPECT_THROW(ParsePose7("nan 0 0 1 0 0 0"), InputError);
  EXPECT_THROW(ParsePose7("0 0 0 1 0 inf 0"), InputError);
  EXPECT_THROW(ParsePose7("0 0 0 1 0 0"), InputError);
  EXPECT_THROW(ParsePose7("0 0 0 1 0 0 x"), InputError);
}

TEST(Pose, CanonicalFormHasNonNegativeW) {
  const Pose7 a = CanonicalizePose7({0.0, 0.0, -0.6, -0.8, 1, 2, 3});
  EXPECT_NEAR(a[3], 0.8, 1e-12);
  EXPECT_NEAR(a[2], 0.6, 1e-12);
  // qw == 0: tie broken on the first non-zero component.
  const Pose7 b = CanonicalizePose7({0.0, -1.0, 0.0, 0.0, 0, 0, 0});
  EXPECT_NEAR(b[1], 1.0, 1e-12);
}

TEST(Pose, RoundTripsThroughIsometry) {
  const Pose7 p = CanonicalizePose7({0.1, -0.2, 0.3, 0.9, 0.01, 0.02, 0.03});
  const Pose7 q = XyzwXyzFromPose(PoseFromXyzwXyz(p));
  for (int i = 0; i < 7; ++i) EXPECT_NEAR(p[i], q[i], 1e-12) << i;
}

TEST(Pose, FrankaToRobotiqMovesBaseBackAlongApproach) {
  Eigen::Isometry3d X_OG = Eigen::Isometry3d::Identity();
  X_OG.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
  // Approach (+z of G) is -y of O after this rotation.
  const Eigen::Isometry3d X_robotiq = FrankaToRobotiq2f85(X_OG);
  EXPECT_NEAR(X_robotiq.translation().y(), 0.0269, 1e-9);
  // The grasp centres coincide: Franka TCP == 2F-85 open pad centre.
  const Eigen::Vector3d tcp_franka = X_OG * Eigen::Vector3d(0, 0, kFrankaTcpDepth);
  const Eigen::Vector3d pad_robotiq =
      X_robotiq * Eigen::Vector3d(0, 0, robotiq_2f85::kPadCentreDepthOpenM);
  EXPECT_LT((tcp_franka - pad_robotiq).norm(), 1e-12);
  EXPECT_TRUE(Robotiq2f85ToFranka(X_robotiq).isApprox(X_OG));
}

TEST(Random, DerivedSeedsAreStableAndDistinct) {
  EXPECT_EQ(DeriveSeed(7, {1, 2}), DeriveSeed(7, {1, 2}));
  EXPECT_NE(DeriveSeed(7, {1, 2}), DeriveSeed(7, {2, 1}));
  EXPECT_NE(DeriveSeed(7, {1}), DeriveSeed(8, {1}));
  EXPECT_EQ(HashString("grasp"), HashString("grasp"));
}

TEST(Random, UniformAndNormalHaveTheRightMoments) {
  Rng rng(42);
  double sum = 0, sum_sq = 0;
  constexpr int kN = 200000;
  for (int i = 0; i < kN; ++i) {
    const double x = rng.Normal();
    sum += x;
    sum_sq += x * x;
  }
  EXPECT_NEAR(sum / kN, 0.0, 0.01);
  EXPECT_NEAR(sum_sq / kN, 1.0, 0.02);
  for (int i = 0; i < 1000; ++i) {
    const double u = rng.Uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    ASSERT_LT(rng.UniformInt(3), 3u);
  }
}

}  // namespace
}  // namespace affordbench
