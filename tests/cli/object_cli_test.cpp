// `affordbench object` and the mesh flags of `trial`: plausibility warnings, --strict, units by
// name, the up axis applied to --pose.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "cli/cli_fixtures.h"

namespace affordbench {
namespace {

using ::testing::HasSubstr;
using namespace clitest;
using json = nlohmann::json;

// A 40 x 20 x 10 mm box written in millimetres (OBJ, 1-based faces, outward).
std::string BoxObjInMillimetres() {
  std::string obj;
  for (int i = 0; i < 8; ++i) {
    obj += "v " + std::to_string(i & 1 ? 20 : -20) + " " + std::to_string(i & 2 ? 10 : -10) + " " +
           std::to_string(i & 4 ? 5 : -5) + "\n";
  }
  obj += "f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n";  // -z +z -y +y -x +x
  return obj;
}

class ObjectCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = MakeTempDir("object-cli");
    mesh_ = dir_ + "/box_mm.obj";
    WriteBytes(mesh_, BoxObjInMillimetres());
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  Result Run(const std::vector<std::string>& args) const {
    return RunAffordbench(args, dir_ + "/capture");
  }
  std::string dir_, mesh_;
};

TEST_F(ObjectCli, MillimetreFileWarnsWithTheFixAndStrictExits2) {
  const Result lenient = Run({"object", mesh_});
  ASSERT_EQ(lenient.exit_code, 0) << lenient.Describe();
  EXPECT_THAT(lenient.out, HasSubstr("warning: " + mesh_ + ": 40 m across"));
  EXPECT_THAT(lenient.out, HasSubstr("--scale 0.001 or `scale: mm`"));

  const Result strict = Run({"object", mesh_, "--strict"});
  EXPECT_EQ(strict.exit_code, 2) << strict.Describe();
  EXPECT_THAT(strict.err, HasSubstr("--strict"));
  EXPECT_THAT(strict.err, HasSubstr("scale: mm"));

  const Result fixed = Run({"object", mesh_, "--scale", "mm", "--strict", "--json"});
  ASSERT_EQ(fixed.exit_code, 0) << fixed.Describe();
  const json j = json::parse(fixed.out);
  EXPECT_EQ(j["scale"], 0.001);
  EXPECT_EQ(j["warnings"], 0);
  EXPECT_EQ(j["fit"]["meets_goal"], true);
  EXPECT_NEAR(j["mass_kg"].get<double>(), 3.0 * 2 * (0.04 * 0.02 + 0.04 * 0.01 + 0.02 * 0.01),
              1e-9);
}

TEST_F(ObjectCli, TrialStrictRefusesAnImplausibleMeshAndMassOverrides) {
  const Result strict =
      Run({"trial", "--object", mesh_, "--pose", "1 0 0 0 0 0 0.13", "--strict", "--json"});
  EXPECT_EQ(strict.exit_code, 2) << strict.Describe();
  EXPECT_THAT(strict.err, HasSubstr("m across"));
  const Result r = Run({"trial", "--object", mesh_, "--scale", "mm", "--mass", "0.05", "--pose",
                        "1 0 0 0 0 0 0.13", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.Describe();
  const json j = json::parse(r.out);
  EXPECT_DOUBLE_EQ(j["object_mass_kg"].get<double>(), 0.05);
  EXPECT_EQ(j["object_mass_model"], "areal, mass_kg");
  EXPECT_EQ(j["object_warnings"], 0);
}

TEST_F(ObjectCli, UpAxisRotatesThePoseWithTheMesh) {
  // --up y: the file's +y is up, so a gripper 130 mm above along the file's y is 130 mm above
  // along O's z.
  const Result r = Run({"trial", "--object", mesh_, "--scale", "mm", "--up", "y", "--pose",
                        "0 0 0 1 0 0.13 0", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.Describe();
  const json j = json::parse(r.out);
  EXPECT_EQ(j["up"], "y");
  const std::vector<double> pose = j["pose_X_OG_xyzw_xyz"];
  ASSERT_EQ(pose.size(), 7u);
  EXPECT_NEAR(pose[4], 0.0, 1e-12);
  EXPECT_NEAR(pose[5], 0.0, 1e-12);
  EXPECT_NEAR(pose[6], 0.13, 1e-12);
  const Result bad = Run({"trial", "--object", mesh_, "--up", "w", "--pose", "0 0 0 1 0 0 0.1"});
  EXPECT_EQ(bad.exit_code, 2) << bad.Describe();
  EXPECT_THAT(bad.err, HasSubstr("--up"));
}

}  // namespace
}  // namespace affordbench
