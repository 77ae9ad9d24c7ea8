// `affordbench view MESH`: the D435 partial cloud as a PLY; a view that sees nothing is exit 2.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "affordbench/core/cloud.h"
#include "cli/cli_fixtures.h"

namespace affordbench {
namespace {

using ::testing::HasSubstr;
using namespace clitest;

// A 10 cm cube centred at the origin, metres (OBJ, 1-based faces, outward).
std::string CubeObj() {
  std::string obj;
  for (int i = 0; i < 8; ++i) {
    obj += std::string("v ") + (i & 1 ? "0.05" : "-0.05") + " " + (i & 2 ? "0.05" : "-0.05") + " " +
           (i & 4 ? "0.05" : "-0.05") + "\n";
  }
  obj += "f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n";
  return obj;
}

class ViewCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = MakeTempDir("view-cli");
    mesh_ = dir_ + "/cube.obj";
    WriteBytes(mesh_, CubeObj());
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  Result Run(const std::vector<std::string>& args) const {
    return RunAffordbench(args, dir_ + "/capture");
  }
  std::string dir_, mesh_;
};

TEST_F(ViewCli, WritesThePartialCloudAsAPlyOfTheEngineSize) {
  const std::string out = dir_ + "/cloud.ply";
  const Result r = Run({"view", mesh_, "--azimuth", "0", "--elevation", "0", "--distance", "0.5",
                        "--noise", "--json", "--out", out});
  ASSERT_EQ(r.exit_code, 0) << r.Describe();
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["points"], 2048);
  // The +x face: 385 * 0.1 / 0.45 = 85.6 px a side, ~7,300 pixels less the dropped edge ones.
  EXPECT_GT(j["seen_points"].get<int>(), 6500);
  EXPECT_LT(j["seen_points"].get<int>(), 7600);
  const LabelledCloud cloud = ReadCloudPly(out);
  ASSERT_EQ(cloud.size(), 2048u);
  for (const auto& p : cloud.points) ASSERT_NEAR(p.x(), 0.05, 0.006);  // 1 mm noise at 0.45 m
  EXPECT_THAT(Run({"view", "--help"}).out, HasSubstr("fx = fy = 385 px"));
}

TEST_F(ViewCli, AViewThatSeesNothingIsExit2NamingItAndWritesNothing) {
  const std::string out = dir_ + "/nothing.ply";
  const Result r = Run({"view", mesh_, "--x-oc", "0 0 0 1 0 0 0.5", "--out", out});
  EXPECT_EQ(r.exit_code, 2) << r.Describe();
  EXPECT_THAT(r.err, HasSubstr("--x-oc 0 0 0 1 0 0 0.5"));
  EXPECT_THAT(r.err, HasSubstr("sees no point of the object"));
  EXPECT_FALSE(std::filesystem::exists(out));
  const Result bad = Run({"view", mesh_, "--elevation", "120", "--out", out});
  EXPECT_EQ(bad.exit_code, 2) << bad.Describe();
  EXPECT_THAT(bad.err, HasSubstr("--elevation"));
}

TEST_F(ViewCli, AScenarioViewThatSeesNothingStopsTheRunBeforeTheStoreNamingEntryAndView) {
  const std::string scenario = dir_ + "/blind.yaml";
  WriteBytes(scenario, "name: blind\nobjects:\n  - mesh: {file: " + mesh_ +
                           "}\nqueries: [grasp]\nposes_per_query: 1\nview: [full, {X_OC: [0, 0, 0, "
                           "1, 0, 0, 0.5], name: facing-away}]\nout: " +
                           dir_ + "/out\n");
  const Result r = Run({"run", scenario});
  EXPECT_EQ(r.exit_code, 2) << r.Describe();
  EXPECT_THAT(r.err, HasSubstr("objects[0] (cube) view facing-away"));
  EXPECT_THAT(r.err, HasSubstr("sees no point of the object"));
  EXPECT_FALSE(std::filesystem::exists(dir_ + "/out/results.sqlite"));
}

}  // namespace
}  // namespace affordbench
