#include "affordbench/core/dataset.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "affordbench/core/error.h"
#include "affordbench/core/files.h"

namespace affordbench {
namespace {

// A procedural object's origin (the fields the format stores for it).
ObjectOrigin ProceduralOrigin(const std::string& generator, uint64_t seed) {
  ObjectOrigin o;
  o.kind = "procedural";
  o.generator = generator;
  o.seed = seed;
  return o;
}

class DatasetFormatTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = (std::filesystem::temp_directory_path() /
            ("affordbench_dataset_test_" + std::to_string(getpid()) + "_" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name()))
               .string();
    std::filesystem::create_directories(dir_ + "/objects");
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // A one-object dataset: a 3-point cloud and two candidates, one verified for "grasp".
  DatasetManifest WriteTiny() {
    LabelledCloud cloud;
    cloud.points = {{0, 0, 0}, {0.01f, 0, 0}, {0, 0.01f, 0}};
    cloud.affordances.push_back({"grasp", true, {1, 1, 0}, {1, 1, 0}});
    WriteCloudPly(dir_ + "/objects/mug_0000.ply", cloud);
    ObjectGrasps grasps;
    grasps.object_id = "mug_0000";
    grasps.category = "mug";
    grasps.protocol = "shake-v1";
    GraspCandidateRecord a;
    a.pose = {0, 0, 0, 1, 0.1, 0.2, 0.3};
    a.outcome = "success";
    a.contacts_after_close = {{0, {0, 0, 0}, {1, 0, 0}, 0.5}, {1, {0.01, 0, 0}, {-1, 0, 0}, 0.25}};
    a.contacts_final = a.contacts_after_close;
    GraspCandidateRecord b;
    b.pose = {0, 0, 0.7071067811865476, 0.7071067811865476, 0, 0, 0};
    b.outcome = "slipped";
    grasps.candidates = {a, b};
    grasps.affordance_poses["grasp"] = {0};
    WriteObjectGrasps(dir_ + "/objects/mug_0000.grasps.json", grasps);
    DatasetManifest m;
    m.dir = dir_;
    m.seed = 42;
    m.source = "procedural";
    m.points_per_cloud = 3;
    m.affordances = {"grasp"};
    m.heldout_phrasings["grasp"] = {"hold", "grip"};
    m.heldout_categories = {"kettle"};
    m.objects.push_back(
        {"mug_0000", "mug", "train", "objects/mug_0000.ply", "objects/mug_0000.grasps.json", {}});
    m.objects.back().origin = ProceduralOrigin("procedural/mug", 7);
    WriteDatasetManifest(m);
    return m;
  }

  void WriteText(const std::string& name, const std::string& text) {
    std::ofstream(dir_ + "/" + name) << text;
  }

  std::string dir_;
};

TEST_F(DatasetFormatTest, ManifestRoundTrips) {
  WriteTiny();
  const DatasetManifest m = LoadDatasetManifest(dir_);
  EXPECT_EQ(m.seed, 42u);
  EXPECT_EQ(m.source, "procedural");
  EXPECT_EQ(m.points_per_cloud, 3);
  EXPECT_EQ(m.affordances, std::vector<std::string>{"grasp"});
  EXPECT_EQ(m.heldout_phrasings.at("grasp"), (std::vector<std::string>{"hold", "grip"}));
  EXPECT_EQ(m.heldout_categories, std::vector<std::string>{"kettle"});
  ASSERT_EQ(m.objects.size(), 1u);
  EXPECT_EQ(m.objects[0].split, "train");
  EXPECT_EQ(m.objects[0].grasps_file, "objects/mug_0000.grasps.json");
}

TEST_F(DatasetFormatTest, TheGripperIsRecordedAndVersionOneManifestsReadAsTheyWereMeant) {
  DatasetManifest written = WriteTiny();
  EXPECT_EQ(LoadDatasetManifest(dir_).version, 4);
  EXPECT_EQ(LoadDatasetManifest(dir_).gripper, kGripperRobotiq2f85);
  written.gripper = kGripperFrankaHand;
  WriteDatasetManifest(written);
  EXPECT_EQ(LoadDatasetManifest(dir_).gripper, kGripperFrankaHand);
  EXPECT_THROW(RequireRobotiq2f85Poses(LoadDatasetManifest(dir_)), InputError);
  // Version 1 had no gripper: its procedural datasets were 2F-85 poses, its 3DAP imports kept
  // the Franka hand's.
  auto version_one = [&](const std::string& source) {
    WriteText("manifest.json", R"({"format": "affordbench-dataset", "version": 1, "seed": 1,
        "source": ")" + source + R"(", "points_per_cloud": 3, "affordances": [],
        "heldout_phrasings": {}, "heldout_categories": [], "objects": []})");
    return LoadDatasetManifest(dir_);
  };
  EXPECT_EQ(version_one("procedural").gripper, kGripperRobotiq2f85);
  EXPECT_EQ(version_one("3dap-import").gripper, kGripperFrankaHand);
  // A whole version-1 dataset (manifest without gripper, grasps files of format version 1)
  // still loads.
  WriteTiny();
  std::string manifest = ReadFileOrThrow(dir_ + "/manifest.json");
  const size_t at = manifest.find("\"version\": 4");
  ASSERT_NE(at, std::string::npos);
  manifest.replace(at, 12, "\"version\": 1");
  WriteText("manifest.json", manifest);
  std::string grasps = ReadFileOrThrow(dir_ + "/objects/mug_0000.grasps.json");
  const size_t grasps_at = grasps.find("\"version\": 3");
  ASSERT_NE(grasps_at, std::string::npos);
  grasps.replace(grasps_at, 12, "\"version\": 1");
  WriteText("objects/mug_0000.grasps.json", grasps);
  EXPECT_EQ(LoadDatasetSplit(LoadDatasetManifest(dir_), "train").size(), 1u);
  WriteText("manifest.json", R"({"format": "affordbench-dataset", "version": 2, "seed": 1,
      "source": "procedural", "gripper": "panda", "points_per_cloud": 3, "affordances": [],
      "heldout_phrasings": {}, "heldout_categories": [], "objects": []})");
  EXPECT_THROW(LoadDatasetManifest(dir_), InputError);
}

TEST_F(DatasetFormatTest, OriginsRoundTripAndVersionTwoManifestsReadWithoutThem) {
  DatasetManifest m = WriteTiny();
  m.objects[0].origin = ProceduralOrigin("procedural/mug", 18446744073709551557ull);
  DatasetObjectEntry scan{
      "mesh_cup_2", "cup", "train", "objects/mesh_cup_2.ply", "objects/mesh_cup_2.grasps.json", {}};
  scan.origin.kind = "mesh";
  scan.origin.path = "/data/scans/cup_2.obj";
  scan.origin.content_hash = "0123456789abcdef";
  scan.origin.hash_algorithm = "affordbench-digest64";
  scan.origin.parts_rule = "open_container";
  m.objects.push_back(scan);
  DatasetObjectEntry copy = m.objects[0];
  copy.id = "mug_0000_r1";
  copy.origin.defects = "noise,holes";
  copy.origin.rotated_from = "mug_0000";
  copy.origin.rotation_xyzw = {0, 0, 0.6, 0.8};
  m.objects.push_back(copy);
  DatasetObjectEntry view = copy;
  view.id = "mug_0000_v1";
  SetObjectFiles(view);
  view.origin.rotated_from.clear();
  view.origin.view_of = "mug_0000";
  view.origin.view_X_OC = {0, 0, 0, 1, 0.4, 0.1, 0.2};
  view.origin.view_seen_points = 3100;
  m.objects.push_back(view);
  WriteDatasetManifest(m);
  DatasetManifest read = LoadDatasetManifest(dir_);
  EXPECT_EQ(read.version, 4);
  ASSERT_EQ(read.objects.size(), m.objects.size());
  const ObjectOrigin& v = read.objects.back().origin;
  EXPECT_EQ(v.view_of, "mug_0000");
  EXPECT_EQ(v.view_X_OC, (std::array<double, 7>{0, 0, 0, 1, 0.4, 0.1, 0.2}));
  EXPECT_EQ(v.view_seen_points, 3100);
  EXPECT_TRUE(read.objects[0].origin.view_of.empty());
  EXPECT_EQ(read.objects[0].origin.kind, "procedural");
  EXPECT_EQ(read.objects[0].origin.generator, "procedural/mug");
  EXPECT_EQ(read.objects[0].origin.seed, 18446744073709551557ull);
  const ObjectOrigin& o = read.objects[1].origin;
  EXPECT_EQ(o.kind, "mesh");
  EXPECT_EQ(o.path, "/data/scans/cup_2.obj");
  EXPECT_EQ(o.content_hash, "0123456789abcdef");
  EXPECT_EQ(o.hash_algorithm, "affordbench-digest64");
  EXPECT_EQ(o.parts_rule, "open_container");
  ASSERT_EQ(read.objects.size(), 4u);
  EXPECT_EQ(read.objects[0].origin.rotated_from, "");
  EXPECT_EQ(read.objects[2].origin.defects, "noise,holes");
  EXPECT_EQ(read.objects[2].origin.rotated_from, "mug_0000");
  EXPECT_EQ(read.objects[2].origin.rotation_xyzw, (std::array<double, 4>{0, 0, 0.6, 0.8}));
  // A version-2 manifest (no origins) reads, its objects' origins empty.
  WriteText("manifest.json", R"({"format": "affordbench-dataset", "version": 2, "seed": 1,
      "source": "procedural", "gripper": "robotiq-2f85", "points_per_cloud": 3,
      "affordances": ["grasp"], "heldout_phrasings": {}, "heldout_categories": [],
      "objects": [{"id": "mug_0000", "category": "mug", "split": "train",
                   "cloud": "objects/mug_0000.ply", "grasps": "objects/mug_0000.grasps.json"}]})");
  read = LoadDatasetManifest(dir_);
  EXPECT_EQ(read.version, 2);
  ASSERT_EQ(read.objects.size(), 1u);
  EXPECT_EQ(read.objects[0].origin.kind, "");
  EXPECT_EQ(LoadDatasetSplit(read, "train").size(), 1u);
  // Version 3 requires the origin, with a known kind and its fields.
  auto fails = [&](const std::string& object_json, const std::string& fragment) {
    WriteText("manifest.json", R"({"format": "affordbench-dataset", "version": 3, "seed": 1,
        "source": "procedural", "gripper": "robotiq-2f85", "points_per_cloud": 3,
        "affordances": [], "heldout_phrasings": {}, "heldout_categories": [],
        "objects": [{"id": "a", "category": "mug", "split": "train", "cloud": "a.ply",
                     "grasps": "a.json")" +
                                   object_json + "}]}");
    try {
      LoadDatasetManifest(dir_);
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("manifest.json"), std::string::npos) << e.what();
      return;
    }
    ADD_FAILURE() << "no error for " << object_json;
  };
  fails("", "objects[0].origin: missing");
  fails(R"(, "origin": {"kind": "scan"})", "objects[0].origin.kind");
  fails(R"(, "origin": {"kind": "mesh", "path": "x.obj"})", "objects[0].origin.content_hash");
  fails(R"(, "origin": {"kind": "procedural", "generator": "procedural/mug", "seed": "7"})",
        "objects[0].origin.seed");
  fails(R"(, "origin": {"kind": "procedural", "generator": "procedural/mug", "seed": 7,
        "rotated_from": "b", "rotation_xyzw": [0, 0, 1, 1]})",
        "objects[0].origin.rotation_xyzw");
}

TEST_F(DatasetFormatTest, GraspsRoundTripExactly) {
  WriteTiny();
  const ObjectGrasps g = ReadObjectGrasps(dir_ + "/objects/mug_0000.grasps.json");
  ASSERT_EQ(g.candidates.size(), 2u);
  EXPECT_EQ(g.candidates[1].pose[2], 0.7071067811865476);
  EXPECT_EQ(g.candidates[1].outcome, "slipped");
  ASSERT_EQ(g.candidates[0].contacts_after_close.size(), 2u);
  EXPECT_EQ(g.candidates[0].contacts_after_close[1].pad, 1);
  EXPECT_EQ(g.candidates[0].contacts_after_close[1].impulse, 0.25);
  EXPECT_EQ(g.affordance_poses.at("grasp"), std::vector<int>{0});
}

TEST_F(DatasetFormatTest, GraspsFilesOfVersionsOneAndTwoStillReadAndLaterVersionsAreRefused) {
  WriteTiny();
  const std::string path = dir_ + "/objects/mug_0000.grasps.json";
  const std::string current = ReadFileOrThrow(path);
  const size_t at = current.find("\"version\": 3");
  ASSERT_NE(at, std::string::npos);
  for (const char* older : {"\"version\": 1", "\"version\": 2"}) {
    std::string other = current;
    other.replace(at, 12, older);  // 2: what builds tying it to the manifest wrote
    WriteText("objects/mug_0000.grasps.json", other);
    EXPECT_EQ(ReadObjectGrasps(path).candidates.size(), 2u) << older;
  }
  std::string later = current;
  later.replace(at, 12, "\"version\": 4");
  WriteText("objects/mug_0000.grasps.json", later);
  EXPECT_THROW(ReadObjectGrasps(path), InputError);
}

TEST_F(DatasetFormatTest, PerturbedFlagRoundTripsAndMustBeABoolean) {
  const DatasetManifest m = WriteTiny();
  const std::string path = dir_ + "/objects/mug_0000.grasps.json";
  ObjectGrasps g = ReadObjectGrasps(path);
  ASSERT_EQ(g.candidates.size(), 2u);
  EXPECT_FALSE(g.candidates[1].perturbed);
  g.candidates[1].perturbed = true;
  WriteObjectGrasps(path, g);
  EXPECT_TRUE(ReadObjectGrasps(path).candidates[1].perturbed);
  EXPECT_FALSE(ReadObjectGrasps(path).candidates[0].perturbed);
  // Every candidate reaches the sample, with the verified poses' indices among them.
  const std::vector<DatasetSample> train = LoadDatasetSplit(m, "train");
  ASSERT_EQ(train[0].candidate_poses.size(), 2u);
  EXPECT_EQ(train[0].candidate_served.at("grasp"), std::vector<int>{0});
  std::string text = ReadFileOrThrow(path);
  const size_t at = text.find("\"perturbed\": true");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 17, "\"perturbed\": 1.0");
  WriteText("objects/mug_0000.grasps.json", text);
  try {
    ReadObjectGrasps(path);
    ADD_FAILURE() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("candidates[1].perturbed"), std::string::npos) << e.what();
  }
}

TEST_F(DatasetFormatTest, SplitLoadsCloudAndVerifiedPosesOnly) {
  const DatasetManifest m = WriteTiny();
  const std::vector<DatasetSample> train = LoadDatasetSplit(m, "train");
  ASSERT_EQ(train.size(), 1u);
  EXPECT_EQ(train[0].cloud.size(), 3u);
  ASSERT_EQ(train[0].poses.at("grasp").size(), 1u);
  EXPECT_EQ(train[0].poses.at("grasp")[0][6], 0.3);
  EXPECT_TRUE(LoadDatasetSplit(m, "test").empty());
  EXPECT_THROW(LoadDatasetSplit(m, "training"), InputError);
}

TEST_F(DatasetFormatTest, BadManifestsNameFileAndField) {
  auto expect = [&](const std::string& text, const std::string& fragment) {
    WriteText("manifest.json", text);
    try {
      LoadDatasetManifest(dir_);
      FAIL() << "expected InputError for " << text;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("manifest.json"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  expect("{", "invalid JSON");
  expect(R"({"format": "other"})", "format");
  expect(R"({"format": "affordbench-dataset", "version": 1e400})", "invalid JSON");  // fuzzing
  expect(R"({"format": "affordbench-dataset", "version": 99})", "unsupported version");
  WriteTiny();
  std::ifstream in(dir_ + "/manifest.json");
  std::string good((std::istreambuf_iterator<char>(in)), {});
  std::string bad_split = good;
  bad_split.replace(bad_split.find("\"train\""), 7, "\"trian\"");
  expect(bad_split, "objects[0].split");
  std::string escape = good;
  escape.replace(escape.find("objects/mug_0000.ply"), 20, "../../etc/passwd.ply");
  expect(escape, "relative");
  EXPECT_THROW(LoadDatasetManifest(dir_ + "/nope"), InputError);
}

TEST_F(DatasetFormatTest, GraspIndicesOutOfRangeAreRejected) {
  WriteTiny();
  WriteText("objects/bad.grasps.json",
            R"({"format": "affordbench-grasps", "version": 1, "object": "x", "category": "mug",
                "protocol": "shake-v1", "candidates": [], "affordances": {"grasp": [0]}})");
  EXPECT_THROW(ReadObjectGrasps(dir_ + "/objects/bad.grasps.json"), InputError);
}

}  // namespace
}  // namespace affordbench
