#include "affordbench/metrics/ranking_metrics.h"

#include <gtest/gtest.h>

namespace affordbench::metrics {
namespace {

TEST(AveragePrecision, PerfectRankingIsOneAndTheWorstIsTheHarmonicTail) {
  EXPECT_DOUBLE_EQ(AveragePrecision({0.9f, 0.8f, 0.2f, 0.1f}, {1, 1, 0, 0}), 1.0);
  // Positives ranked last of four: precisions 1/3 and 2/4 -> (1/3 + 1/2) / 2.
  EXPECT_DOUBLE_EQ(AveragePrecision({0.9f, 0.8f, 0.2f, 0.1f}, {0, 0, 1, 1}), (1.0 / 3 + 0.5) / 2);
}

TEST(AveragePrecision, MatchesAHandComputedMixedRanking) {
  // Ranked labels 1 0 1 0 1: precisions at the positives 1, 2/3, 3/5.
  EXPECT_NEAR(AveragePrecision({5, 4, 3, 2, 1}, {1, 0, 1, 0, 1}), (1.0 + 2.0 / 3 + 0.6) / 3, 1e-12);
}

TEST(AveragePrecision, TiesShareOneThresholdWhateverTheirOrder) {
  // All tied: one threshold, precision = base rate 2/4, for either order of the rows.
  EXPECT_DOUBLE_EQ(AveragePrecision({0.5f, 0.5f, 0.5f, 0.5f}, {1, 1, 0, 0}), 0.5);
  EXPECT_DOUBLE_EQ(AveragePrecision({0.5f, 0.5f, 0.5f, 0.5f}, {0, 0, 1, 1}), 0.5);
}

TEST(AveragePrecision, NoPositiveIsZeroAndLengthsMustAgree) {
  EXPECT_EQ(AveragePrecision({0.3f, 0.2f}, {0, 0}), 0.0);
  EXPECT_THROW(AveragePrecision({0.3f}, {0, 1}), std::invalid_argument);
}

TEST(ThresholdAccuracy, CountsRowsOnTheirLabelsSideOfTheThreshold) {
  EXPECT_DOUBLE_EQ(ThresholdAccuracy({0.9f, 0.4f, 0.6f, 0.1f}, {1, 1, 0, 0}, 0.5f), 0.5);
  EXPECT_DOUBLE_EQ(ThresholdAccuracy({0.5f}, {1}, 0.5f), 1.0);
  EXPECT_EQ(ThresholdAccuracy({}, {}, 0.5f), 0.0);
}

}  // namespace
}  // namespace affordbench::metrics
