#include "affordbench/sim/gripper.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "affordbench/core/error.h"
#include "affordbench/core/robotiq_2f85.h"
#include "affordbench/sim/trial.h"
#include "physics_fixtures.h"

namespace affordbench {
namespace {

using testing::ShippedGripper;

// The reference table (docs/design.md, "The 2F-85"): opening between the pad faces and
// pad-centre depth vs drive angle.
struct PathPoint {
  double theta, opening_mm, depth_mm;
};
constexpr PathPoint kDesignTable[] = {{0.0, 86.0, 130.3}, {0.4, 46.6, 141.6}, {0.8, 1.5, 144.3}};

TEST(GripperModel, ParsesTheShippedUrdfWithTheReal2F85Structure) {
  const auto g = ShippedGripper();
  EXPECT_DOUBLE_EQ(g->min_angle(), 0.0);
  EXPECT_DOUBLE_EQ(g->max_angle(), 0.8);
  EXPECT_NEAR(g->total_mass_kg(), 0.92, 0.01);
  EXPECT_EQ(g->links().size(), 11u);  // base + 2 x (2 knuckles, outer finger, inner finger, pad)
  // The pads (and the inner fingers behind them) translate; knuckles and outer fingers swing.
  EXPECT_EQ(g->pad_assembly_links()[0].size(), 2u);
  EXPECT_EQ(g->swinging_links()[1].size(), 3u);
  // Pad box in G axes: 6.35 mm along the closing axis, 22 wide, 37.5 along the approach.
  EXPECT_NEAR(g->pad_size_m().x(), 0.00635, 1e-9);
  EXPECT_NEAR(g->pad_size_m().y(), 0.022, 1e-9);
  EXPECT_NEAR(g->pad_size_m().z(), 0.0375, 1e-9);
}

TEST(GripperModel, PadPathFromUrdfKinematicsMatchesDesignTable) {
  const auto g = ShippedGripper();
  for (const PathPoint& p : kDesignTable) {
    EXPECT_NEAR(g->Opening(p.theta) * 1e3, p.opening_mm, 0.1) << "theta " << p.theta;
    EXPECT_NEAR(g->PadCentreDepth(p.theta) * 1e3, p.depth_mm, 0.1) << "theta " << p.theta;
  }
  // Left pad at -x, right at +x, symmetric; pads keep their orientation (parallel gripper).
  const Eigen::Isometry3d left = g->X_GP(GripperModel::kLeft, 0.3);
  const Eigen::Isometry3d right = g->X_GP(GripperModel::kRight, 0.3);
  EXPECT_LT(left.translation().x(), 0.0);
  EXPECT_NEAR(left.translation().x(), -right.translation().x(), 1e-12);
  EXPECT_TRUE(g->X_GP(0, 0.0).linear().isApprox(g->X_GP(0, 0.8).linear(), 1e-12));
}

// core/robotiq_2f85.h carries the numbers metrics and the renderer need without the URDF; the
// URDF is the one description, so they must be what GripperModel computes from it.
TEST(GripperModel, CoreNumbersOfThe2F85AreWhatTheUrdfGives) {
  namespace r2f85 = robotiq_2f85;
  const auto g = ShippedGripper();
  EXPECT_NEAR(g->PadCentreDepth(g->min_angle()), r2f85::kPadCentreDepthOpenM, 1e-4);
  EXPECT_NEAR(g->PadCentreDepth(g->max_angle()), r2f85::kPadCentreDepthClosedM, 1e-4);
  EXPECT_NEAR(g->pad_size_m().x(), r2f85::kPadThicknessM, 1e-9);
  EXPECT_NEAR(g->pad_size_m().y(), r2f85::kPadWidthM, 1e-9);
  EXPECT_NEAR(g->pad_size_m().z(), r2f85::kPadLengthM, 1e-9);
  // The nominal stroke is the open opening within the model's 1.5 mm rounding, never more.
  EXPECT_GE(g->Opening(g->min_angle()), r2f85::kStrokeM);
  EXPECT_LT(g->Opening(g->min_angle()) - r2f85::kStrokeM, 0.0015);
  // The palm is the top of the base link's collision boxes.
  double palm = 0;
  for (const GripperBox& b : g->boxes()) {
    if (b.link == g->base_link())
      palm = std::max(palm, b.X_LB.translation().z() + b.size_m.z() / 2);
  }
  EXPECT_NEAR(palm, r2f85::kPalmDepthM, 1e-9);
}

TEST(GripperModel, PathInverseRoundTrips) {
  const auto g = ShippedGripper();
  for (double theta : {0.0, 0.13, 0.4, 0.71, 0.8}) {
    const double x = g->PadCentreHalfSpan(theta);
    EXPECT_NEAR(g->AngleForHalfSpan(x), theta, 1e-5);
    EXPECT_NEAR(g->DepthForHalfSpan(x), g->PadCentreDepth(theta), 1e-6);
  }
}

TEST(GripperModel, SimulatedPadsFollowDesignTableWithin2mm) {
  const auto g = ShippedGripper();
  const ProtocolParams protocol;
  for (const PathPoint& p : kDesignTable) {
    const SimulatedPads pads = DriveSimulatedGripper(*g, p.theta, protocol);
    EXPECT_NEAR(pads.opening_m * 1e3, p.opening_mm, 2.0) << "theta " << p.theta;
    EXPECT_NEAR(pads.depth_m * 1e3, p.depth_mm, 2.0) << "theta " << p.theta;
    // Closing along x of G: the pads stay on the G x axis.
    EXPECT_NEAR(pads.p_G_left.y(), 0.0, 1e-4);
    EXPECT_NEAR(pads.p_G_right.y(), 0.0, 1e-4);
    EXPECT_NEAR(pads.p_G_left.x(), -pads.p_G_right.x(), 1e-4);
  }
}

TEST(GripperModel, RejectsUrdfWithoutMimicJoints) {
  const std::string urdf = R"(<robot name="x"><link name="base_link"/><link name="a"/>
    <joint name="finger_joint" type="revolute"><parent link="base_link"/><child link="a"/>
    <axis xyz="1 0 0"/><limit lower="0" upper="0.8" effort="1" velocity="1"/></joint></robot>)";
  try {
    GripperModel::FromUrdfString(urdf, "bad.urdf");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.urdf"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("mimic"), std::string::npos);
  }
  EXPECT_THROW(GripperModel::FromUrdfString("<robot", "broken.urdf"), InputError);
}

}  // namespace
}  // namespace affordbench
