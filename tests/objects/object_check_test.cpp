// CheckObject (hull fit, plausibility notes), LoadCheckedObject (--strict), units by name and
// the up axis.
#include "affordbench/sim/object_check.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "affordbench/core/error.h"
#include "affordbench/sim/object.h"
#include "mesh_fixtures.h"

namespace affordbench {
namespace {

using ::testing::HasSubstr;

class ObjectCheckTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = fixtures::MakeTempDir(); }
  void TearDown() override { fixtures::RemoveTree(dir_); }
  std::string Path(const std::string& name) const { return dir_ + "/" + name; }
  std::string dir_;
};

std::string WarningsOf(const ObjectCheck& check, const std::string& code) {
  std::string text;
  for (const ObjectNote& n : check.notes) {
    if (n.level == ObjectNote::Level::kWarning && n.code == code) text += n.message + "\n";
  }
  return text;
}

// A knife-like bar, 100 mm long (z): a 15 x 10 mm handle with a 1 mm thick, 20 mm wide blade
// along one side (cross-section in xy, in metres).
TriangleMesh Knife() {
  const double mm = 0.001;
  const std::vector<Eigen::Vector2d> outline = {{0, 0},
                                                {15 * mm, 0},
                                                {15 * mm, 4.5 * mm},
                                                {35 * mm, 4.5 * mm},
                                                {35 * mm, 5.5 * mm},
                                                {15 * mm, 5.5 * mm},
                                                {15 * mm, 10 * mm},
                                                {0, 10 * mm}};
  const std::vector<Eigen::Vector3i> cap = {{0, 1, 2}, {0, 2, 5}, {0, 5, 6},
                                            {0, 6, 7}, {2, 3, 4}, {2, 4, 5}};
  return fixtures::PrismWithCaps(outline, cap, 0.0, 100 * mm);
}

// A trough with 2 mm walls: 80 mm wide, 40 mm deep, 80 mm long (a bowl's wall in section).
TriangleMesh Trough() {
  const double w = 0.080, h = 0.040, t = 0.002;
  const std::vector<Eigen::Vector2d> outline = {{0, 0},     {w, 0}, {w, h}, {w - t, h},
                                                {w - t, t}, {t, t}, {t, h}, {0, h}};
  const std::vector<Eigen::Vector3i> cap = {{0, 1, 4}, {0, 4, 5}, {1, 2, 3},
                                            {1, 3, 4}, {0, 5, 6}, {0, 6, 7}};
  return fixtures::PrismWithCaps(outline, cap, 0.0, 0.080);
}

TEST_F(ObjectCheckTest, ThinBladeAndHandleAreRepresented) {
  const ObjectAsset knife = LoadObjectMesh(fixtures::WriteObj(Path("knife.obj"), Knife()));
  const ObjectCheck check = CheckObject(knife);
  EXPECT_TRUE(check.fit.MeetsGoal()) << check.fit.outside_share << " " << check.fit.buried_share
                                     << " " << check.fit.overhang_share;
  EXPECT_GE(knife.parts.size(), 2u);          // one hull would fill the space beside the blade
  EXPECT_LT(check.fit.max_outside_m, 0.001);  // the 1 mm blade is inside the hulls
  EXPECT_EQ(WarningsOf(check, "hull_fit"), "");
}

TEST_F(ObjectCheckTest, ThinWalledTroughIsNotSimulatedSolid) {
  const ObjectAsset trough = LoadObjectMesh(fixtures::WriteObj(Path("trough.obj"), Trough()));
  const ObjectCheck check = CheckObject(trough);
  EXPECT_TRUE(check.fit.MeetsGoal()) << check.fit.outside_share << " " << check.fit.buried_share
                                     << " " << check.fit.overhang_share;
  // Walls of 2 mm: 0.59 of a 0.256 L block. The hulls' union stays near the walls' volume,
  // far from the block's.
  EXPECT_LT(check.fit.union_volume_m3, 1.2 * trough.volume_m3);
  EXPECT_GT(trough.hull_volume_m3, 10 * trough.volume_m3);
}

TEST_F(ObjectCheckTest, ScanLikeBlobWithDefectsMeetsTheGoal) {
  const ObjectAsset blob = LoadObjectMesh(
      fixtures::WriteObj(Path("blob.obj"), fixtures::ScannedBlob({0.01, 0.02, 0.03}, true)));
  const ObjectCheck check = CheckObject(blob);
  EXPECT_TRUE(check.fit.MeetsGoal()) << check.fit.outside_share << " " << check.fit.buried_share
                                     << " " << check.fit.overhang_share;
  EXPECT_EQ(check.Warnings(), 0) << check.WarningText();
  bool non_manifold_info = false;
  for (const ObjectNote& n : check.notes) {
    non_manifold_info |= n.code == "non_manifold" && n.level == ObjectNote::Level::kInfo;
  }
  EXPECT_TRUE(non_manifold_info) << "the blob's fins are reported as information";
}

TEST_F(ObjectCheckTest, MillimetreFileWarnsWithTheScaleThatFixesIt) {
  // A 40 mm box written in millimetres: read as metres it is 40 m across and 28.8 t.
  const std::string file =
      fixtures::WriteObj(Path("box_mm.obj"), fixtures::Box({40, 40, 40}, Eigen::Vector3d::Zero()));
  const ObjectCheck check = CheckObject(LoadObjectMesh(file));
  const std::string extent = WarningsOf(check, "extent");
  EXPECT_THAT(extent, HasSubstr(file));
  EXPECT_THAT(extent, HasSubstr("millimetres"));
  EXPECT_THAT(extent, HasSubstr("--scale 0.001"));
  EXPECT_THAT(extent, HasSubstr("scale: mm"));
  EXPECT_THAT(WarningsOf(check, "mass"), HasSubstr("mass_kg"));
  EXPECT_EQ(WarningsOf(check, "hull_fit"), "") << "not judged at an implausible size";

  ObjectLoadOptions mm;
  mm.scale = ParseScale("mm", "scale");
  EXPECT_EQ(LoadCheckedObject(file, mm, true).check.Warnings(), 0);
  try {
    LoadCheckedObject(file, ObjectLoadOptions(), true);
    FAIL() << "strict: a warning is an error";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("--strict"));
    EXPECT_THAT(e.what(), HasSubstr("scale: mm"));
  }
}

TEST_F(ObjectCheckTest, ScaleByUnitNameIsTheFactorBitForBit) {
  EXPECT_EQ(ParseScale("m", "s"), 1.0);
  EXPECT_EQ(ParseScale("cm", "s"), 0.01);
  EXPECT_EQ(ParseScale("mm", "s"), 0.001);
  EXPECT_EQ(ParseScale("in", "s"), 0.0254);
  EXPECT_EQ(ParseScale("0.001", "s"), 0.001);
  EXPECT_THROW(ParseScale("feet", "s"), InputError);
  EXPECT_THROW(ParseScale("-1", "s"), InputError);
  const std::string file =
      fixtures::WriteObj(Path("l_mm.obj"), fixtures::LShape(40));  // millimetre numbers
  ObjectLoadOptions by_name, by_number;
  by_name.scale = ParseScale("mm", "scale");
  by_number.scale = 0.001;
  const ObjectAsset a = LoadObjectMesh(file, by_name), b = LoadObjectMesh(file, by_number);
  EXPECT_EQ(a.mesh.vertices, b.mesh.vertices);
  EXPECT_EQ(a.mass_kg, b.mass_kg);
}

TEST(UpAxis, EachAxisGoesToPlusZByAProperRotation) {
  for (const auto& [up, axis] :
       std::vector<std::pair<std::string, Eigen::Vector3d>>{{"z", Eigen::Vector3d::UnitZ()},
                                                            {"y", Eigen::Vector3d::UnitY()},
                                                            {"x", Eigen::Vector3d::UnitX()},
                                                            {"-z", -Eigen::Vector3d::UnitZ()},
                                                            {"-y", -Eigen::Vector3d::UnitY()},
                                                            {"-x", -Eigen::Vector3d::UnitX()}}) {
    const Eigen::Matrix3d R = UpAxisRotation(up, "up");
    EXPECT_EQ(R * axis, Eigen::Vector3d::UnitZ()) << up;
    EXPECT_EQ(R.determinant(), 1.0) << up;
    EXPECT_EQ(R * R.transpose(), Eigen::Matrix3d::Identity()) << up;
  }
  // The smallest rotation: 90 degrees about x for y-up, so x stays.
  EXPECT_EQ(UpAxisRotation("y", "up") * Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitX());
  EXPECT_THROW(UpAxisRotation("w", "up"), InputError);
}

TEST_F(ObjectCheckTest, UpYEqualsAPreRotatedFile) {
  // An L, off-centre, y up in the file.
  TriangleMesh y_up = fixtures::LShape(0.03);
  for (auto& v : y_up.vertices) v = Eigen::Vector3d(v.x() + 0.01, v.z() + 0.002, -v.y());
  TriangleMesh z_up = y_up;
  for (auto& v : z_up.vertices) v = Eigen::Vector3d(v.x(), -v.z(), v.y());  // y -> z
  ObjectLoadOptions up_y;
  up_y.up = "y";
  const ObjectAsset a = LoadObjectMesh(fixtures::WriteObj(Path("y.obj"), y_up), up_y);
  const ObjectAsset b = LoadObjectMesh(fixtures::WriteObj(Path("z.obj"), z_up));
  EXPECT_EQ(a.mesh.vertices, b.mesh.vertices);
  EXPECT_EQ(a.mesh.triangles, b.mesh.triangles);
  EXPECT_EQ(a.mass_kg, b.mass_kg);
  EXPECT_EQ(a.p_OCm, b.p_OCm);
  ASSERT_EQ(a.parts.size(), b.parts.size());
  for (size_t i = 0; i < a.parts.size(); ++i) {
    EXPECT_EQ(a.parts[i].hull_vertices, b.parts[i].hull_vertices);
  }
  EXPECT_EQ(a.up, "y");
  EXPECT_EQ(a.R_OF, UpAxisRotation("y", "up"));
}

// The real scans, when the folder is given (AFFORDBENCH_REAL_SCANS=<folder with train/, dev/>):
// every one meets the hull-fit goal (book_holder_2 missed it, at 1.07 % overhang, while each
// hull's overhang estimate drew a fixed 128 samples; sim/src/objects/README.md). About two
// minutes of CPU for the 76 scans.
TEST(RealScans, EveryScanMeetsTheHullFitGoal) {
  const char* root = std::getenv("AFFORDBENCH_REAL_SCANS");
  if (!root || !std::filesystem::is_directory(std::string(root) + "/dev")) {
    GTEST_SKIP() << "AFFORDBENCH_REAL_SCANS is not set to a folder with dev/ and train/ (real "
                    "scans)";
  }
  std::vector<std::string> files;
  for (const char* split : {"dev", "train"}) {
    const std::filesystem::path folder = std::filesystem::path(root) / split;
    if (!std::filesystem::is_directory(folder)) continue;
    for (const auto& entry : std::filesystem::directory_iterator(folder)) {
      const std::string ext = entry.path().extension().string();
      if (ext == ".obj" || ext == ".ply" || ext == ".stl") files.push_back(entry.path().string());
    }
  }
  std::sort(files.begin(), files.end());
  ASSERT_FALSE(files.empty()) << root << " has no meshes in dev/ or train/";
  for (const std::string& file : files) {
    const HullFit fit = MeasureHullFit(LoadObjectMesh(file));
    EXPECT_TRUE(fit.MeetsGoal()) << file << ": outside " << fit.outside_share << ", buried "
                                 << fit.buried_share << ", overhang " << fit.overhang_share;
  }
}

}  // namespace
}  // namespace affordbench
