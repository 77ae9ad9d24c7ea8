// `ImportThreeDap`: 3DAP-shaped pickles written by the test (dataset/pickle_writer.h) become a
// valid AffordBench dataset; malformed ones fail with a message naming the field and leave nothing.
#include "affordbench/sim/import_3dap.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <stdlib.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "affordbench/core/dataset.h"
#include "affordbench/core/error.h"
#include "affordbench/core/pose.h"
#include "affordbench/core/robotiq_2f85.h"
#include "dataset/pickle_writer.h"

namespace affordbench {
namespace {

namespace fs = std::filesystem;
using testing::DumpPickle;
using ::testing::HasSubstr;
using testing::Py;

constexpr int kPoints = 2048;

class TempFolder {
 public:
  TempFolder() {
    char pattern[] = "/tmp/affordbench-import3dap-XXXXXX";
    path_ = mkdtemp(pattern);
  }
  ~TempFolder() { fs::remove_all(path_); }
  const std::string& path() const { return path_; }
  std::string operator/(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

// Row-major 4x4 of X_OG, as 3DAP stores it.
std::vector<double> Matrix(const Eigen::Isometry3d& X) {
  std::vector<double> m(16);
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) m[4 * r + c] = X.matrix()(r, c);
  }
  return m;
}

Eigen::Isometry3d Pose(double angle, const Eigen::Vector3d& axis, const Eigen::Vector3d& t) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  X.translation() = t;
  return X;
}

struct Shape {
  std::string id;
  std::string category;
  std::vector<float> points;  // (kPoints x 3)
  std::vector<std::pair<std::string, std::vector<float>>> labels;
  std::vector<std::pair<std::string, std::vector<Eigen::Isometry3d>>> poses;
};

Shape Mug() {
  Shape s{"8f6c", "Mug", {}, {}, {}};
  std::vector<float> grasp(kPoints), wrap(kPoints);
  for (int i = 0; i < kPoints; ++i) {
    const double a = 0.01 * i;
    s.points.insert(s.points.end(),
                    {float(0.05 * std::cos(a)), float(0.05 * std::sin(a)), float(0.0001 * i)});
    grasp[i] = i < 300 ? 1.f : 0.f;
    wrap[i] = i >= 300 ? 1.f : 0.f;
  }
  s.labels = {{"grasp", grasp}, {"wrap_grasp", wrap}};
  s.poses = {
      {"grasp",
       {Pose(M_PI / 2, {0, 0, 1}, {0.1, 0, 0.02}), Pose(3 * M_PI / 2, {1, 0, 0}, {0, -0.1, 0.05})}},
      {"wrap_grasp", {Pose(0.3, {1, 1, 0}, {0.0, 0.0, 0.15})}}};
  return s;
}

Shape Display() {
  Shape s{"a1/b2", "Display", {}, {}, {}};
  std::vector<float> display(kPoints);
  for (int i = 0; i < kPoints; ++i) {
    s.points.insert(s.points.end(), {float(0.001 * (i % 64)), float(0.001 * (i / 64)), 0.f});
    display[i] = (i % 2) ? 1.f : 0.f;
  }
  s.labels = {{"displaY", display}};
  s.poses = {{"displaY", {Pose(-1.0, {0, 1, 0}, {0.02, 0.03, 0.1})}}};
  return s;
}

// One 3DAP entry. `label_as_column` stores labels as (N, 1); `poses_as_block` stores a pose list
// as one (K, 4, 4) array instead of a list of (4, 4) arrays.
Py Entry(const Shape& s, bool label_as_column = false, bool poses_as_block = false) {
  std::vector<Py> affordances;
  std::vector<std::pair<Py, Py>> labels, poses;
  for (const auto& [name, values] : s.labels) {
    const int64_t n_labels = static_cast<int64_t>(values.size());
    affordances.push_back(Py::Str(name));
    labels.emplace_back(Py::Str(name), label_as_column
                                           ? Py::ArrayOf<float>("f4", {n_labels, 1}, values)
                                           : Py::ArrayOf<float>("f4", {n_labels}, values));
  }
  for (const auto& [name, list] : s.poses) {
    if (poses_as_block) {
      std::vector<double> block;
      for (const auto& X : list) {
        const auto m = Matrix(X);
        block.insert(block.end(), m.begin(), m.end());
      }
      poses.emplace_back(
          Py::Str(name),
          Py::ArrayOf<double>("f8", {static_cast<int64_t>(list.size()), 4, 4}, block));
    } else {
      std::vector<Py> matrices;
      for (const auto& X : list) matrices.push_back(Py::ArrayOf<double>("f8", {4, 4}, Matrix(X)));
      poses.emplace_back(Py::Str(name), Py::List(matrices));
    }
  }
  return Py::Dict({
      {Py::Str("shape_id"), Py::Str(s.id)},
      {Py::Str("semantic class"), Py::Str(s.category)},
      {Py::Str("affordance"), Py::List(affordances)},
      {Py::Str("full_shape"),
       Py::Dict(
           {{Py::Str("coordinate"),
             Py::ArrayOf<float>("f4", {static_cast<int64_t>(s.points.size() / 3), 3}, s.points)},
            {Py::Str("label"), Py::Dict(labels)}})},
      {Py::Str("pose"), Py::Dict(poses)},
  });
}

std::string WritePickle(const TempFolder& dir, const Py& value, int protocol,
                        const std::string& name = "full_shape_release.pkl") {
  const std::string path = dir / name;
  std::ofstream(path, std::ios::binary) << DumpPickle(value, protocol);
  return path;
}

Import3dapOptions Quiet() {
  Import3dapOptions o;
  o.progress = false;
  return o;
}

std::string ImportError(const std::string& pkl, const std::string& out,
                        const Import3dapOptions& options = Quiet()) {
  try {
    ImportThreeDap(pkl, out, options);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

// Nothing at `out` and no temporary folder left beside it.
void ExpectNothingWritten(const TempFolder& dir, const std::string& out) {
  EXPECT_FALSE(fs::exists(out));
  for (const auto& entry : fs::directory_iterator(dir.path())) {
    EXPECT_EQ(entry.path().filename().string().find(".import-"), std::string::npos) << entry.path();
  }
}

// `actual` is the 3DAP (Franka-hand) pose X converted to the 2F-85, qw >= 0.
void ExpectPoseEq(const Pose7& actual, const Eigen::Isometry3d& X) {
  const Pose7 expected = XyzwXyzFromPose(FrankaToRobotiq2f85(X));
  for (int k = 0; k < 7; ++k) EXPECT_NEAR(actual[k], expected[k], 1e-12) << "component " << k;
  EXPECT_GE(actual[3], 0.0);
}

TEST(Import3dap, TwoObjectPickleBecomesAValidDatasetAtProtocols2And4) {
  for (int protocol : {2, 4}) {
    SCOPED_TRACE("protocol " + std::to_string(protocol));
    TempFolder dir;
    const Shape mug = Mug(), display = Display();
    const std::string pkl = WritePickle(
        dir, Py::List({Entry(mug), Entry(display, /*label_as_column=*/true, true)}), protocol);
    const std::string out = dir / "dataset";
    const Import3dapReport report = ImportThreeDap(pkl, out, Quiet());

    EXPECT_EQ(report.objects, 2);
    EXPECT_EQ(report.categories, 2);
    EXPECT_EQ(report.affordances, 3);
    EXPECT_EQ(report.poses, 4);
    EXPECT_EQ(report.points_per_cloud, kPoints);
    EXPECT_EQ(report.renamed_affordances.at("wrap_grasp"), "wrap grasp");
    EXPECT_EQ(report.renamed_affordances.at("displaY"), "display");
    EXPECT_EQ(report.renamed_categories.at("Mug"), "mug");
    EXPECT_EQ(report.renamed_ids.at("a1/b2"), "a1_b2");
    EXPECT_TRUE(fs::exists(out + "/import_report.json"));

    const DatasetManifest manifest = LoadDatasetManifest(out);
    EXPECT_EQ(manifest.source, "3dap-import");
    EXPECT_EQ(manifest.gripper, kGripperRobotiq2f85);
    EXPECT_EQ(report.gripper, kGripperRobotiq2f85);
    EXPECT_NO_THROW(RequireRobotiq2f85Poses(manifest));
    EXPECT_EQ(manifest.points_per_cloud, kPoints);
    EXPECT_EQ(manifest.affordances, (std::vector<std::string>{"display", "grasp", "wrap grasp"}));
    ASSERT_EQ(manifest.objects.size(), 2u);
    EXPECT_EQ(manifest.objects[0].id, "8f6c");
    EXPECT_EQ(manifest.objects[0].category, "mug");
    EXPECT_EQ(manifest.objects[1].id, "a1_b2");
    // 2 objects: floor(0.7 * 2) = 1 train, floor(0.1 * 2) = 0 val, 1 test.
    EXPECT_EQ(report.split_objects.at("train"), 1);
    EXPECT_EQ(report.split_objects.at("test"), 1);
    EXPECT_NE(manifest.objects[0].split, manifest.objects[1].split);

    const std::vector<DatasetSample> samples = LoadDatasetSplit(manifest, "all");
    ASSERT_EQ(samples.size(), 2u);
    const DatasetSample& m = samples[0];
    ASSERT_EQ(m.cloud.size(), static_cast<size_t>(kPoints));
    for (int i : {0, 1, 777, kPoints - 1}) {
      for (int k = 0; k < 3; ++k) EXPECT_EQ(m.cloud.points[i][k], mug.points[3 * i + k]);
    }
    const int grasp = m.cloud.FindAffordance("grasp");
    const int wrap = m.cloud.FindAffordance("wrap grasp");
    ASSERT_GE(grasp, 0);
    ASSERT_GE(wrap, 0);
    EXPECT_TRUE(m.cloud.affordances[grasp].grasp_type);
    for (int i : {0, 299, 300, kPoints - 1}) {
      EXPECT_EQ(m.cloud.affordances[grasp].region[i], i < 300 ? 1 : 0);
      EXPECT_EQ(m.cloud.affordances[wrap].region[i], i >= 300 ? 1 : 0);
      EXPECT_EQ(m.cloud.affordances[wrap].grasp_region[i], m.cloud.affordances[wrap].region[i]);
    }
    ASSERT_EQ(m.poses.at("grasp").size(), 2u);
    ExpectPoseEq(m.poses.at("grasp")[0], mug.poses[0].second[0]);
    // 270 degrees about x: Eigen may give qw < 0; the file must hold the qw >= 0 twin.
    ExpectPoseEq(m.poses.at("grasp")[1], mug.poses[0].second[1]);
    EXPECT_NEAR(m.poses.at("grasp")[1][0], -std::sqrt(0.5), 1e-12);
    ASSERT_EQ(m.poses.at("wrap grasp").size(), 1u);
    ExpectPoseEq(m.poses.at("wrap grasp")[0], mug.poses[1].second[0]);

    const DatasetSample& d = samples[1];
    const int shown = d.cloud.FindAffordance("display");
    ASSERT_GE(shown, 0);
    EXPECT_FALSE(d.cloud.affordances[shown].grasp_type);  // a function word
    EXPECT_EQ(d.cloud.affordances[shown].region[1], 1);
    EXPECT_EQ(d.cloud.affordances[shown].region[2], 0);
    ASSERT_EQ(d.poses.at("display").size(), 1u);
    ExpectPoseEq(d.poses.at("display")[0], display.poses[0].second[0]);
  }
}

TEST(Import3dap, FrankaPosesBecome2F85PosesWithTheGraspCentreKeptUnlessAskedToKeepThem) {
  TempFolder dir;
  Shape display = Display();
  const Eigen::Isometry3d X_franka = display.poses[0].second[0];
  const std::string pkl = WritePickle(dir, Py::List({Entry(display)}), 4);

  const std::string converted = dir / "converted";
  ImportThreeDap(pkl, converted, Quiet());
  const Pose7 p = LoadDatasetSplit(LoadDatasetManifest(converted), "all")[0].poses.at("display")[0];
  const Eigen::Isometry3d X_2f85 = PoseFromXyzwXyz(p);
  // Same orientation; the 2F-85's open pad centre sits where the Franka TCP was, so its base
  // is 130.3 - 103.4 = 26.9 mm further back along the approach.
  EXPECT_TRUE(X_2f85.linear().isApprox(X_franka.linear(), 1e-12));
  const Eigen::Vector3d approach = X_franka.linear().col(2);
  EXPECT_TRUE((X_2f85 * Eigen::Vector3d(0, 0, robotiq_2f85::kPadCentreDepthOpenM))
                  .isApprox(X_franka * Eigen::Vector3d(0, 0, kFrankaTcpDepth), 1e-12));
  EXPECT_NEAR((X_franka.translation() - X_2f85.translation()).dot(approach), 0.0269, 1e-12);

  Import3dapOptions keep = Quiet();
  keep.keep_franka_poses = true;
  const std::string kept = dir / "kept";
  const Import3dapReport report = ImportThreeDap(pkl, kept, keep);
  EXPECT_EQ(report.gripper, kGripperFrankaHand);
  const DatasetManifest manifest = LoadDatasetManifest(kept);
  EXPECT_EQ(manifest.gripper, kGripperFrankaHand);
  const Pose7 k = LoadDatasetSplit(manifest, "all")[0].poses.at("display")[0];
  EXPECT_TRUE(PoseFromXyzwXyz(k).isApprox(X_franka, 1e-12));
  try {
    RequireRobotiq2f85Poses(manifest);
    ADD_FAILURE() << "a Franka-hand dataset was accepted";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("manifest.json: gripper"));
    EXPECT_THAT(e.what(), HasSubstr("franka-hand"));
  }
}

TEST(Import3dap, NamesAreNormalisedForTheVocabulary) {
  EXPECT_EQ(NormaliseAffordanceText("wrap_grasp"), "wrap grasp");
  EXPECT_EQ(NormaliseAffordanceText("displaY"), "display");
  EXPECT_EQ(NormaliseAffordanceText("  grasp  to_pour "), "grasp to pour");
  EXPECT_EQ(NormaliseAffordanceText("grasp"), "grasp");
}

TEST(Import3dap, SplitIsSevenOneTwoByObjectAndSeeded) {
  std::vector<Py> entries;
  for (int i = 0; i < 10; ++i) {
    Shape s = Mug();
    s.id = "shape" + std::to_string(i);
    entries.push_back(Entry(s));
  }
  TempFolder dir;
  const std::string pkl = WritePickle(dir, Py::List(entries), 4);
  auto splits = [&](uint64_t seed, const std::string& name) {
    Import3dapOptions o = Quiet();
    o.seed = seed;
    const Import3dapReport r = ImportThreeDap(pkl, dir / name, o);
    EXPECT_EQ(r.split_objects.at("train"), 7);
    EXPECT_EQ(r.split_objects.at("val"), 1);
    EXPECT_EQ(r.split_objects.at("test"), 2);
    std::vector<std::string> out;
    for (const auto& e : LoadDatasetManifest(dir / name).objects) out.push_back(e.split);
    return out;
  };
  const std::vector<std::string> seven = splits(7, "a");
  EXPECT_EQ(splits(7, "b"), seven);
  EXPECT_NE(splits(8, "c"), seven);
}

TEST(Import3dap, SplitsFileFixesEverySplit) {
  TempFolder dir;
  const std::string pkl = WritePickle(dir, Py::List({Entry(Mug()), Entry(Display())}), 2);
  std::ofstream(dir / "splits.txt") << "# shape_id split\n8f6c val\na1/b2 train\n";
  Import3dapOptions o = Quiet();
  o.splits_file = dir / "splits.txt";
  ImportThreeDap(pkl, dir / "out", o);
  const DatasetManifest m = LoadDatasetManifest(dir / "out");
  EXPECT_EQ(m.objects[0].split, "val");
  EXPECT_EQ(m.objects[1].split, "train");

  std::ofstream(dir / "partial.txt") << "8f6c val\n";
  o.splits_file = dir / "partial.txt";
  EXPECT_THAT(ImportError(pkl, dir / "out2", o), HasSubstr("shape_id 'a1/b2'"));
  ExpectNothingWritten(dir, dir / "out2");
}

TEST(Import3dap, TruncatedPickleFailsAndWritesNothing) {
  TempFolder dir;
  const std::string full = DumpPickle(Py::List({Entry(Mug()), Entry(Display())}), 4);
  const std::string pkl = dir / "truncated.pkl";
  std::ofstream(pkl, std::ios::binary) << full.substr(0, full.size() / 2);
  const std::string message = ImportError(pkl, dir / "out");
  EXPECT_THAT(message, HasSubstr(pkl));
  EXPECT_THAT(message, HasSubstr("truncated"));
  ExpectNothingWritten(dir, dir / "out");
}

TEST(Import3dap, NonRotationMatricesAreRefusedWithTheirField) {
  TempFolder dir;
  Shape scaled = Mug();
  scaled.poses[0].second[1].linear() *= 1.1;  // not orthonormal
  std::string message =
      ImportError(WritePickle(dir, Py::List({Entry(Mug()), Entry(scaled)}), 4), dir / "out");
  EXPECT_THAT(message, HasSubstr("[1] shape_id '8f6c'.pose['grasp'][1]"));
  EXPECT_THAT(message, HasSubstr("not a proper rotation matrix"));
  ExpectNothingWritten(dir, dir / "out");

  Shape mirrored = Mug();
  mirrored.poses[1].second[0].linear().col(0) *= -1.0;  // det -1
  message = ImportError(WritePickle(dir, Py::List({Entry(mirrored)}), 2, "m.pkl"), dir / "out");
  EXPECT_THAT(message, HasSubstr("pose['wrap_grasp'][0]"));
  EXPECT_THAT(message, HasSubstr("det R = -1"));
  ExpectNothingWritten(dir, dir / "out");
}

TEST(Import3dap, FractionalLabelsAreRefusedOrBinarisedOnRequest) {
  TempFolder dir;
  Shape soft = Mug();
  soft.labels[0].second[5] = 0.5f;
  soft.labels[0].second[6] = 0.75f;
  const std::string pkl = WritePickle(dir, Py::List({Entry(soft)}), 4);
  const std::string message = ImportError(pkl, dir / "out");
  EXPECT_THAT(message, HasSubstr("full_shape.label['grasp']"));
  EXPECT_THAT(message, HasSubstr("2 of 2048 labels are neither 0 nor 1 (first: 0.5 at point 5)"));
  ExpectNothingWritten(dir, dir / "out");

  Import3dapOptions o = Quiet();
  o.binarize_threshold = 0.6;
  const Import3dapReport r = ImportThreeDap(pkl, dir / "out", o);
  EXPECT_EQ(r.binarised_labels, 2);
  const auto samples = LoadDatasetSplit(LoadDatasetManifest(dir / "out"), "all");
  const auto& region =
      samples[0].cloud.affordances[samples[0].cloud.FindAffordance("grasp")].region;
  EXPECT_EQ(region[5], 0);
  EXPECT_EQ(region[6], 1);
}

TEST(Import3dap, MalformedLayoutsNameTheField) {
  TempFolder dir;
  auto error_for = [&](const Py& value) {
    return ImportError(WritePickle(dir, value, 4, "bad.pkl"), dir / "out");
  };
  EXPECT_THAT(error_for(Py::Dict({})), HasSubstr("expected a list of shape dicts"));
  EXPECT_THAT(error_for(Py::List({})), HasSubstr("empty"));
  Py no_pose = Entry(Mug());
  no_pose.dict.pop_back();
  EXPECT_THAT(error_for(Py::List({no_pose})), HasSubstr("missing key 'pose'"));
  Shape short_labels = Mug();
  short_labels.labels[1].second.resize(100);
  EXPECT_THAT(error_for(Py::List({Entry(short_labels)})),
              HasSubstr("label['wrap_grasp']: expected shape (2048,) or (2048, 1)"));
  Shape few_points = Display();
  few_points.points.resize(30);
  for (auto& l : few_points.labels) l.second.resize(10);
  EXPECT_THAT(error_for(Py::List({Entry(Mug()), Entry(few_points)})),
              HasSubstr("10 points, but object 0 has 2048"));
  Shape nan_point = Mug();
  nan_point.points[7] = NAN;
  EXPECT_THAT(error_for(Py::List({Entry(nan_point)})),
              HasSubstr("non-finite coordinate at point 2"));
  ExpectNothingWritten(dir, dir / "out");
}

TEST(Import3dap, ExistingFolderIsNeverOverwritten) {
  TempFolder dir;
  const std::string pkl = WritePickle(dir, Py::List({Entry(Mug())}), 4);
  fs::create_directory(dir / "out");
  std::ofstream(dir / "out/keep.txt") << "precious";
  EXPECT_THAT(ImportError(pkl, dir / "out"), HasSubstr("not an empty folder"));
  EXPECT_TRUE(fs::exists(dir / "out/keep.txt"));
  EXPECT_FALSE(fs::exists(dir / "out/manifest.json"));
  // An empty folder is fine (e.g. made by the caller), also spelt with a trailing slash.
  fs::create_directory(dir / "empty");
  ImportThreeDap(pkl, dir / "empty/", Quiet());
  EXPECT_TRUE(fs::exists(dir / "empty/manifest.json"));
  ExpectNothingWritten(dir, dir / "never-made");
}

}  // namespace
}  // namespace affordbench
