// The scenario's `view` key (full, a camera mapping, a sweep; per object override).
#include <gtest/gtest.h>

#include <string>

#include "affordbench/core/error.h"
#include "affordbench/sim/scenario.h"

namespace affordbench {
namespace {

Scenario Parse(const std::string& extra) {
  return ParseScenario("objects: [{generated: {category: mug}}]\nqueries: [grasp]\n" + extra,
                       "s.yaml", AFFORDBENCH_SOURCE_DIR);
}

std::string ErrorOf(const std::string& extra) {
  try {
    Parse(extra);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(ScenarioView, DefaultIsTheFullCloud) {
  const Scenario s = Parse("");
  ASSERT_EQ(s.views.size(), 1u);
  EXPECT_TRUE(s.views[0].full);
  EXPECT_EQ(s.views[0].name, "full");
  EXPECT_TRUE(s.objects[0].views.empty());
  EXPECT_TRUE(Parse("view: full\n").views[0].full);
}

TEST(ScenarioView, ACameraMappingAndASweepWithAPerObjectOverride) {
  const Scenario s = ParseScenario(
      "objects:\n"
      "  - {generated: {category: mug}}\n"
      "  - {generated: {category: knife}, view: full}\n"
      "queries: [grasp]\n"
      "view: [full, {camera: d435, azimuth_deg: 30, elevation_deg: 20, distance_m: 0.6, noise: "
      "true}, {azimuth_deg: 210}]\n",
      "s.yaml", AFFORDBENCH_SOURCE_DIR);
  ASSERT_EQ(s.views.size(), 3u);
  EXPECT_TRUE(s.views[0].full);
  EXPECT_FALSE(s.views[1].full);
  EXPECT_EQ(s.views[1].camera, "d435");
  EXPECT_DOUBLE_EQ(s.views[1].azimuth_deg, 30);
  EXPECT_DOUBLE_EQ(s.views[1].elevation_deg, 20);
  EXPECT_DOUBLE_EQ(s.views[1].distance_m, 0.6);
  EXPECT_TRUE(s.views[1].noise);
  EXPECT_EQ(s.views[1].name, "d435_az30_el20_d0.6_noise");
  EXPECT_EQ(s.views[2].name, "d435_az210_el30_d0.5");  // documented defaults
  EXPECT_FALSE(s.views[2].noise);
  EXPECT_TRUE(s.objects[0].views.empty());
  ASSERT_EQ(s.objects[1].views.size(), 1u);
  EXPECT_TRUE(s.objects[1].views[0].full);
}

TEST(ScenarioView, AnExplicitCameraPose) {
  const Scenario s = Parse("view: {X_OC: [0, 0, 0, 1, 0, 0, -0.5], name: below}\n");
  ASSERT_EQ(s.views.size(), 1u);
  EXPECT_TRUE(s.views[0].has_X_OC);
  EXPECT_DOUBLE_EQ(s.views[0].X_OC[6], -0.5);
  EXPECT_EQ(s.views[0].name, "below");
}

TEST(ScenarioView, BadViewsNameTheKey) {
  EXPECT_NE(ErrorOf("view: partial\n").find("s.yaml:3: view: expected full"), std::string::npos)
      << ErrorOf("view: partial\n");
  EXPECT_NE(ErrorOf("view: {camera: kinect}\n").find("view.camera: expected d435"),
            std::string::npos);
  EXPECT_NE(ErrorOf("view: {elevation_deg: 95}\n").find("view.elevation_deg"), std::string::npos);
  EXPECT_NE(ErrorOf("view: {distance_m: 0}\n").find("view.distance_m"), std::string::npos);
  EXPECT_NE(ErrorOf("view: {azimuth: 3}\n").find("view.azimuth: unknown key"), std::string::npos);
  EXPECT_NE(ErrorOf("view: []\n").find("non-empty list"), std::string::npos);
  EXPECT_NE(ErrorOf("view: [{azimuth_deg: 3}, {azimuth_deg: 3}]\n").find("repeats"),
            std::string::npos);
  EXPECT_NE(ErrorOf("view: {X_OC: [0, 0, 1]}\n").find("view.X_OC"), std::string::npos);
  EXPECT_NE(ErrorOf("view: {X_OC: [0, 0, 0, 1, 0, 0, 1], azimuth_deg: 3}\n").find("not both"),
            std::string::npos);
  EXPECT_NE(ErrorOf("view: {name: a@b}\n").find("view.name"), std::string::npos);
}

}  // namespace
}  // namespace affordbench
