#include "affordbench/core/sampling.h"

#include <gtest/gtest.h>

#include "affordbench/core/random.h"

namespace affordbench {
namespace {

TEST(AreaWeightedSampler, PicksTrianglesByAreaAndPointsInsideThem) {
  AreaWeightedSampler s;
  // Triangle 0: area 0.5 in z = 0; triangle 1: area 1.5 in z = 1 (3x as likely).
  EXPECT_TRUE(s.Add({0, 0, 0}, {1, 0, 0}, {0, 1, 0}));
  EXPECT_FALSE(s.Add({0, 0, 5}, {1e-8, 0, 5}, {0, 1e-8, 5}));  // 5e-17 m^2: skipped
  EXPECT_TRUE(s.Add({0, 0, 1}, {3, 0, 1}, {0, 1, 1}));
  ASSERT_EQ(s.size(), 2u);
  EXPECT_DOUBLE_EQ(s.total_area(), 2.0);
  EXPECT_TRUE(s.Normal(1).isApprox(Eigen::Vector3d::UnitZ()));
  Rng rng(3);
  int on_second = 0;
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    const AreaWeightedSampler::Sample p = s.Draw(rng);
    ASSERT_LT(p.triangle, 2u);
    EXPECT_DOUBLE_EQ(p.p.z(), p.triangle == 0 ? 0.0 : 1.0);
    const double x_max = p.triangle == 0 ? 1.0 : 3.0;
    EXPECT_GE(p.p.x(), -1e-12);
    EXPECT_GE(p.p.y(), -1e-12);
    EXPECT_LE(p.p.x() / x_max + p.p.y(), 1.0 + 1e-12);  // inside the triangle
    on_second += p.triangle == 1;
  }
  EXPECT_NEAR(on_second / double(n), 0.75, 0.015);  // 5 binomial standard deviations
}

TEST(AreaWeightedSampler, SameSeedSamePoints) {
  AreaWeightedSampler s;
  s.Add({0, 0, 0}, {1, 0, 0}, {0, 1, 0});
  s.Add({0, 0, 0}, {0, 1, 0}, {0, 0, 1});
  Rng a(9), b(9);
  for (int i = 0; i < 100; ++i) EXPECT_EQ(s.Draw(a).p, s.Draw(b).p);
}

TEST(FarthestPointIndices, StartsAtTheFirstPointAndTakesTheFarthestNext) {
  const std::vector<Eigen::Vector3d> points = {{0, 0, 0}, {1, 0, 0}, {5, 0, 0}, {2, 0, 0}};
  EXPECT_EQ(FarthestPointIndices(points, 3), (std::vector<size_t>{0, 2, 3}));
  EXPECT_EQ(FarthestPointIndices(points, 9).size(), 4u);
}

}  // namespace
}  // namespace affordbench
