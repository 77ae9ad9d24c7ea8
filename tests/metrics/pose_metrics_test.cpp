#include "affordbench/metrics/pose_metrics.h"

#include <gtest/gtest.h>

#include <cmath>

namespace affordbench::metrics {
namespace {

Pose7 At(double x, double y = 0, double z = 0) { return {0, 0, 0, 1, x, y, z}; }

TEST(PoseDistance7d, QAndMinusQAreTheSameRotation) {
  const Pose7 a = {0.1, 0.2, 0.3, 0.927362, 0.01, 0.02, 0.03};
  const Pose7 b = {-0.1, -0.2, -0.3, -0.927362, 0.01, 0.02, 0.03};
  EXPECT_NEAR(PoseDistance7d(a, b), 0.0, 1e-12);
}

TEST(PoseDistance7d, TranslationOnlyIsTheEuclideanDistance) {
  EXPECT_DOUBLE_EQ(PoseDistance7d(At(0), At(0.3, 0.4)), 0.5);
}

TEST(PoseDistance7d, NinetyDegreesAboutZIsTwoSinOfAQuarterAngle) {
  const double s = std::sqrt(0.5);
  EXPECT_NEAR(PoseDistance7d(At(0), {0, 0, s, s, 0, 0, 0}), 2 * std::sin(M_PI / 8), 1e-12);
}

TEST(ControlPointDistance, PureTranslationMovesEveryPointEqually) {
  EXPECT_NEAR(ControlPointDistance(At(0), At(0, 0, 0.05)), 0.05, 1e-12);
}

TEST(ControlPointDistance, HalfTurnAboutTheApproachAxisIsTheSameGrasp) {
  EXPECT_NEAR(ControlPointDistance(At(0), {0, 0, 1, 0, 0, 0, 0}), 0.0, 1e-12);
}

TEST(ControlPointDistance, QuarterTurnAboutTheApproachAxisMovesEachPadBySqrtTwoHalfStroke) {
  const double s = std::sqrt(0.5);
  // Base fixed; each pad centre moves 0.0425 * sqrt(2); mean over 3 points.
  EXPECT_NEAR(ControlPointDistance(At(0), {0, 0, s, s, 0, 0, 0}), 2 * 0.0425 * std::sqrt(2.0) / 3,
              1e-12);
}

TEST(PoseMetrics, HandComputedPairs) {
  // Pair 1: GT at x=0 and x=0.5; predictions at x=0.1 twice (duplicate, once as -q).
  PosePair p1{"o1", "grasp", {At(0), At(0.5)}, {At(0.1), {0, 0, 0, -1, 0.1, 0, 0}}};
  // Pair 2: the only prediction is 2.0 away: CR 0, ESM 2.0 > 1.0 (dropped).
  PosePair p2{"o2", "grasp", {At(2.0)}, {At(0)}};
  // Pair 3: no ground truth: not averaged. Pair 4: GT but no prediction: CR 0, no ESM.
  PosePair p3{"o3", "grasp", {}, {At(0)}};
  PosePair p4{"o4", "grasp", {At(0)}, {}};

  const PairPoseMetrics m1 = ComputePairPoseMetrics(p1);
  EXPECT_DOUBLE_EQ(*m1.cr, 0.5);
  EXPECT_NEAR(*m1.esm, 0.1, 1e-12);
  EXPECT_DOUBLE_EQ(*m1.translation_coverage, 0.0);  // 10 cm > 2 cm
  EXPECT_DOUBLE_EQ(*m1.cp_coverage, 0.0);
  EXPECT_NEAR(*m1.cp_min_distance_m, (0.1 + 0.4) / 2, 1e-12);
  EXPECT_FALSE(ComputePairPoseMetrics(p3).cr.has_value());
  EXPECT_FALSE(ComputePairPoseMetrics(p4).esm.has_value());
  EXPECT_DOUBLE_EQ(*ComputePairPoseMetrics(p4).cr, 0.0);

  const PoseMetrics m = ComputePoseMetrics({p1, p2, p3, p4});
  EXPECT_EQ(m.pairs, 4);
  EXPECT_EQ(m.pairs_with_truth, 3);
  EXPECT_NEAR(*m.mcr, (0.5 + 0 + 0) / 3, 1e-12);
  EXPECT_NEAR(*m.mesm, 0.1, 1e-12);
  EXPECT_EQ(m.esm_pairs, 1);
  EXPECT_EQ(m.esm_dropped, 1);
  EXPECT_NEAR(*m.cp_min_distance_m, (0.25 + 2.0) / 2, 1e-12);
}

TEST(PoseMetrics, PredictionWithinTwoCentimetresCoversInTranslationAndControlPoints) {
  const PairPoseMetrics m = ComputePairPoseMetrics({"o", "t", {At(0)}, {At(0.015)}});
  EXPECT_DOUBLE_EQ(*m.translation_coverage, 1.0);
  EXPECT_DOUBLE_EQ(*m.cp_coverage, 1.0);
  EXPECT_DOUBLE_EQ(*m.cr, 1.0);
}

TEST(PoseMetrics, NoPairsLeaveEverythingUndefined) {
  const PoseMetrics m = ComputePoseMetrics({});
  EXPECT_FALSE(m.mcr.has_value());
  EXPECT_FALSE(m.mesm.has_value());
}

}  // namespace
}  // namespace affordbench::metrics
