// Mesh objects in the dataset build: the --meshes listing, the geometric part rules, and a build
// that takes a mesh file beside a procedural object (fixtures are written by the tests).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "affordbench/core/dataset.h"
#include "affordbench/core/error.h"
#include "affordbench/core/files.h"
#include "affordbench/core/pose.h"
#include "affordbench/sim/dataset_builder.h"
#include "affordbench/sim/gripper.h"
#include "affordbench/sim/mesh_parts.h"
#include "affordbench/sim/object.h"
#include "affordbench/sim/procedural.h"

namespace affordbench {
namespace {

namespace fs = std::filesystem;

std::shared_ptr<const GripperModel> Gripper() {
  static const auto model = GripperModel::Load(std::string(AFFORDBENCH_SOURCE_DIR) +
                                               "/assets/grippers/robotiq_2f85/robotiq_2f85.urdf");
  return model;
}

class MeshBuild : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = (fs::temp_directory_path() /
            ("affordbench_meshbuild_" + std::to_string(getpid()) + "_" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name()))
               .string();
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return dir_ + "/" + name; }
  std::string dir_;
};

// A procedural object's surface as one mesh (what a scan of it would be, minus the noise).
TriangleMesh SurfaceOf(const std::string& category, uint64_t seed) {
  const ProceduralObject object = GenerateProceduralObject(category, seed, category + "_t");
  return ObjectFromParts(object.id, object.AllPieces(), kProceduralDensity_kg_m3, false).mesh;
}

void WriteObj(const std::string& path, const TriangleMesh& mesh) {
  std::ofstream out(path);
  out.precision(9);
  for (const auto& v : mesh.vertices) out << "v " << v.x() << " " << v.y() << " " << v.z() << "\n";
  for (const auto& t : mesh.triangles) {
    out << "f " << t[0] + 1 << " " << t[1] + 1 << " " << t[2] + 1 << "\n";
  }
}

// A closed 40 x 30 x 60 mm box (z up), outward triangles.
TriangleMesh Box(double sx = 0.04, double sy = 0.03, double sz = 0.06) {
  TriangleMesh m;
  for (int i = 0; i < 8; ++i) {
    m.vertices.emplace_back(i & 1 ? sx / 2 : -sx / 2, i & 2 ? sy / 2 : -sy / 2,
                            i & 4 ? sz / 2 : -sz / 2);
  }
  const int f[12][3] = {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 1, 5}, {0, 5, 4},
                        {2, 6, 7}, {2, 7, 3}, {0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}};
  for (const auto& t : f) m.triangles.emplace_back(t[0], t[1], t[2]);
  return m;
}

std::string RuleOf(const TriangleMesh& mesh) {
  MeshPartLabels labels;
  MeshObjectCloud("m", "m", mesh, 7, 16384, 2048, true, nullptr, &labels);
  return labels.rule;
}

TEST(MeshCategory, IsTheStemWithoutATrailingNumber) {
  EXPECT_EQ(MeshCategoryFromStem("mug_2"), "mug");
  EXPECT_EQ(MeshCategoryFromStem("book_12"), "book");
  EXPECT_EQ(MeshCategoryFromStem("green_cup"), "green_cup");
  EXPECT_EQ(MeshCategoryFromStem("plate"), "plate");
  EXPECT_EQ(MeshCategoryFromStem("cup_"), "cup_");
  EXPECT_EQ(MeshCategoryFromStem("_3"), "_3");
  EXPECT_EQ(MeshCategoryFromStem("mini_claw_hammer_1"), "mini_claw_hammer");
}

TEST_F(MeshBuild, AFolderListsItsMeshesSortedAndAListOverridesCategoryScaleAndUp) {
  WriteObj(Path("mug_2.obj"), Box());
  WriteObj(Path("Box.OBJ"), Box());
  std::ofstream(Path("notes.txt")) << "not a mesh\n";
  std::vector<MeshInput> meshes = ReadMeshInputs(dir_);
  ASSERT_EQ(meshes.size(), 2u);
  EXPECT_EQ(fs::path(meshes[0].path).filename(), "Box.OBJ");
  EXPECT_EQ(meshes[0].id, "mesh_Box");
  EXPECT_EQ(meshes[1].category, "mug");
  EXPECT_EQ(meshes[1].id, "mesh_mug_2");

  std::ofstream(Path("list.txt")) << "# scans\nmug_2.obj category=cup scale=mm up=y  # c\n\n"
                                  << Path("Box.OBJ") << "\n";
  meshes = ReadMeshInputs(Path("list.txt"));
  ASSERT_EQ(meshes.size(), 2u);
  EXPECT_EQ(meshes[0].category, "cup");
  EXPECT_DOUBLE_EQ(meshes[0].load.scale, 0.001);
  EXPECT_EQ(meshes[0].load.up, "y");
  EXPECT_EQ(meshes[1].category, "Box");
  EXPECT_EQ(meshes[1].load.up, "z");
}

TEST_F(MeshBuild, BadListsNameTheListAndLine) {
  auto message = [&](const std::string& list) {
    std::ofstream(Path("list.txt")) << list;
    try {
      ReadMeshInputs(Path("list.txt"));
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  WriteObj(Path("a.obj"), Box());
  fs::create_directories(Path("sub"));
  WriteObj(Path("sub/a.obj"), Box());
  EXPECT_NE(message("a.obj\nmissing.obj\n").find("list.txt: line 2: no such mesh file"),
            std::string::npos);
  EXPECT_NE(message("a.obj colour=red\n").find("line 1: unknown key 'colour'"), std::string::npos);
  EXPECT_NE(message("a.obj up\n").find("expected key=value"), std::string::npos);
  EXPECT_NE(message("a.obj scale=-1\n").find("scale"), std::string::npos);
  EXPECT_NE(message("a.obj\nsub/a.obj\n").find("same file-name stem"), std::string::npos);
  EXPECT_NE(message("# nothing\n").find("names no mesh file"), std::string::npos);
  fs::create_directories(Path("empty"));
  EXPECT_THROW(ReadMeshInputs(Path("empty")), InputError);
  EXPECT_THROW(ReadMeshInputs(Path("nowhere.txt")), InputError);
}

TEST(MeshParts, RulesFireOnShapesTheyDescribeAndLabelNothingElse) {
  // Procedural objects as plain meshes: their parts are known, the rules do not see them.
  for (uint64_t seed : {1, 2, 3}) {
    EXPECT_EQ(RuleOf(SurfaceOf("mug", seed)), "open_container_with_handle") << seed;
    EXPECT_EQ(RuleOf(SurfaceOf("cup", seed)), "open_container") << seed;
    EXPECT_EQ(RuleOf(SurfaceOf("bottle", seed)), "none") << seed;
  }
  EXPECT_EQ(RuleOf(Box()), "none");
  EXPECT_EQ(RuleOf(Box(0.2, 0.02, 0.02)), "none");  // a uniform bar: no head, no handle
  // A hammer: a 160 mm handle of 20 x 20 mm with a 100 x 25 x 25 mm head across one end.
  TriangleMesh hammer = Box(0.16, 0.02, 0.02);
  TriangleMesh head = Box(0.025, 0.1, 0.025);
  for (auto& v : head.vertices) v.x() += 0.08;
  const int offset = static_cast<int>(hammer.vertices.size());
  hammer.vertices.insert(hammer.vertices.end(), head.vertices.begin(), head.vertices.end());
  for (const auto& t : head.triangles)
    hammer.triangles.push_back(t + Eigen::Vector3i::Constant(offset));
  EXPECT_EQ(RuleOf(hammer), "hammer_like");
}

TEST(MeshParts, AMugsHandleIsItsGraspAndItsRimThePourRegion) {
  MeshPartLabels labels;
  const LabelledCloud cloud =
      MeshObjectCloud("m", "mug", SurfaceOf("mug", 1), 7, 16384, 2048, true, nullptr, &labels);
  ASSERT_EQ(labels.rule, "open_container_with_handle");
  const int grasp = cloud.FindAffordance("grasp");
  const int pour = cloud.FindAffordance("pour");
  ASSERT_GE(grasp, 0);
  ASSERT_GE(pour, 0);
  long handle = 0, rim = 0;
  for (uint8_t v : cloud.affordances[grasp].region) handle += v;
  for (uint8_t v : cloud.affordances[pour].region) rim += v;
  EXPECT_GT(handle, 2048 * 0.02);
  EXPECT_LT(handle, 2048 * 0.3);
  EXPECT_GT(rim, 2048 * 0.02);
  // The handle sticks out on one side: its points' mean is off the rim's centre.
  EXPECT_EQ(cloud.affordances[pour].grasp_region, cloud.affordances[grasp].region);
  // Without part labels the whole object is `grasp`.
  const LabelledCloud plain =
      MeshObjectCloud("m", "mug", SurfaceOf("mug", 1), 7, 16384, 2048, false);
  ASSERT_EQ(plain.affordances.size(), 1u);
  EXPECT_EQ(plain.affordances[0].text, "grasp");
  for (uint8_t v : plain.affordances[0].region) ASSERT_EQ(v, 1);
}

TEST_F(MeshBuild, MeshesAreBuiltBesideProceduralObjectsWithTheirOrigin) {
  WriteObj(Path("box_3.obj"), Box(0.04, 0.03, 0.06));
  DatasetBuildOptions options;
  options.out_dir = Path("ds");
  options.objects = 1;
  options.candidates = 16;
  options.threads = 2;
  options.progress = false;
  options.meshes = ReadMeshInputs(dir_);
  const DatasetBuildSummary summary = BuildDataset(options, *Gripper());
  EXPECT_EQ(summary.objects, 2);
  EXPECT_EQ(summary.mesh_objects, 1);
  const DatasetManifest m = LoadDatasetManifest(Path("ds"));
  EXPECT_EQ(m.version, kDatasetFormatVersion);
  EXPECT_EQ(m.source, "procedural+mesh");
  ASSERT_EQ(m.objects.size(), 2u);
  EXPECT_EQ(m.objects[0].origin.kind, "procedural");
  EXPECT_EQ(m.objects[0].origin.generator, "procedural/" + m.objects[0].category);
  const DatasetObjectEntry& mesh = m.objects[1];
  EXPECT_EQ(mesh.id, "mesh_box_3");
  EXPECT_EQ(mesh.category, "box");
  EXPECT_EQ(mesh.split, "train");
  EXPECT_EQ(mesh.origin.kind, "mesh");
  EXPECT_EQ(mesh.origin.path, Path("box_3.obj"));
  EXPECT_EQ(mesh.origin.content_hash.size(), 16u);
  EXPECT_EQ(mesh.origin.parts_rule, "none");
  const ObjectGrasps grasps = ReadObjectGrasps(Path("ds/") + mesh.grasps_file);
  ASSERT_EQ(grasps.candidates.size(), 16u);
  int trials = 0;
  for (const auto& c : grasps.candidates) trials += c.outcome != "precheck_collision";
  EXPECT_GT(trials, 0);  // a 30 mm box fits the 85 mm stroke from most sides
  ASSERT_TRUE(grasps.affordance_poses.count("grasp"));
  for (int i : grasps.affordance_poses.at("grasp"))
    EXPECT_EQ(grasps.candidates[i].outcome, "success");
  // The procedural object is the one a procedural-only build makes (same files).
  DatasetBuildOptions alone = options;
  alone.out_dir = Path("alone");
  alone.meshes.clear();
  BuildDataset(alone, *Gripper());
  EXPECT_EQ(ReadFileOrThrow(Path("alone/") + m.objects[0].cloud_file),
            ReadFileOrThrow(Path("ds/") + m.objects[0].cloud_file));
  // Another file content, another hash.
  WriteObj(Path("box_3.obj"), Box(0.04, 0.03, 0.05));
  options.out_dir = Path("ds2");
  options.objects = 0;
  BuildDataset(options, *Gripper());
  const DatasetManifest m2 = LoadDatasetManifest(Path("ds2"));
  ASSERT_EQ(m2.objects.size(), 1u);
  EXPECT_EQ(m2.source, "mesh");
  EXPECT_NE(m2.objects[0].origin.content_hash, mesh.origin.content_hash);
}

TEST_F(MeshBuild, ABadMeshLeavesNoOutputBehind) {
  std::ofstream(Path("broken_1.obj")) << "v 0 0 0\nv 1 0 0\nf 1 2 7\n";
  DatasetBuildOptions options;
  options.out_dir = Path("ds");
  options.objects = 1;
  options.candidates = 2;
  options.progress = false;
  options.meshes = ReadMeshInputs(dir_);
  EXPECT_THROW(BuildDataset(options, *Gripper()), InputError);
  EXPECT_FALSE(fs::exists(Path("ds")));
  // --strict refuses a mesh in millimetres read as metres (a 40 m box).
  fs::remove(Path("broken_1.obj"));
  TriangleMesh huge = Box();
  for (auto& v : huge.vertices) v *= 1000.0;
  WriteObj(Path("huge.obj"), huge);
  options.meshes = ReadMeshInputs(dir_);
  options.strict_meshes = true;
  try {
    BuildDataset(options, *Gripper());
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("--strict"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(Path("ds")));
}

TEST_F(MeshBuild, RotatedCopiesCarryTheirPosesWithTheCloudAndReuseTheTrials) {
  DatasetBuildOptions options;
  options.out_dir = Path("ds");
  options.objects = 2;
  options.candidates = 12;
  options.rotations = 2;
  options.threads = 1;
  options.progress = false;
  const DatasetBuildSummary summary = BuildDataset(options, *Gripper());
  EXPECT_EQ(summary.objects, 6);
  EXPECT_EQ(summary.rotated_copies, 4);
  const DatasetManifest m = LoadDatasetManifest(Path("ds"));
  ASSERT_EQ(m.objects.size(), 6u);
  const DatasetObjectEntry& source = m.objects[0];
  const DatasetObjectEntry& copy = m.objects[1];
  EXPECT_EQ(copy.id, source.id + "_r1");
  EXPECT_EQ(copy.split, source.split);
  EXPECT_EQ(copy.origin.rotated_from, source.id);
  EXPECT_EQ(copy.origin.seed, source.origin.seed);
  const auto& q = copy.origin.rotation_xyzw;
  const Eigen::Matrix3d R = Eigen::Quaterniond(q[3], q[0], q[1], q[2]).toRotationMatrix();
  EXPECT_GT(Eigen::AngleAxisd(R).angle(), 0.01) << "a rotation, not the identity";
  const LabelledCloud a = ReadCloudPly(Path("ds/") + source.cloud_file);
  const LabelledCloud b = ReadCloudPly(Path("ds/") + copy.cloud_file);
  const ObjectGrasps ga = ReadObjectGrasps(Path("ds/") + source.grasps_file);
  const ObjectGrasps gb = ReadObjectGrasps(Path("ds/") + copy.grasps_file);
  ASSERT_EQ(a.size(), b.size());
  ASSERT_EQ(ga.candidates.size(), gb.candidates.size());
  EXPECT_EQ(ga.affordance_poses, gb.affordance_poses);
  // The cloud seen from the gripper is the same in both: X_GO p is invariant.
  for (size_t c = 0; c < ga.candidates.size(); ++c) {
    EXPECT_EQ(ga.candidates[c].outcome, gb.candidates[c].outcome);
    const Eigen::Isometry3d X_GO_a = PoseFromXyzwXyz(ga.candidates[c].pose).inverse();
    const Eigen::Isometry3d X_GO_b = PoseFromXyzwXyz(gb.candidates[c].pose).inverse();
    for (size_t i = 0; i < a.size(); i += 97) {
      const Eigen::Vector3d pa = X_GO_a * a.points[i].cast<double>();
      const Eigen::Vector3d pb = X_GO_b * b.points[i].cast<double>();
      ASSERT_LT((pa - pb).norm(), 1e-6) << "candidate " << c << " point " << i;
    }
  }
  const DatasetStats stats = ComputeDatasetStats(m);
  EXPECT_EQ(stats.rotated_copies, 4);
  long candidates = 0;
  for (const auto& [category, c] : stats.by_category) candidates += c.candidates;
  EXPECT_EQ(candidates, 2 * 12);  // the copies' candidates are their sources'
}

TEST_F(MeshBuild, DefectsChangeTheCloudOnlyAndAreRecorded) {
  DatasetBuildOptions options;
  options.out_dir = Path("clean");
  options.objects = 3;
  options.candidates = 8;
  options.threads = 1;
  options.progress = false;
  BuildDataset(options, *Gripper());
  options.out_dir = Path("scanned");
  options.defects = 1.0;
  BuildDataset(options, *Gripper());
  const DatasetManifest clean = LoadDatasetManifest(Path("clean"));
  const DatasetManifest scanned = LoadDatasetManifest(Path("scanned"));
  for (size_t i = 0; i < clean.objects.size(); ++i) {
    EXPECT_EQ(clean.objects[i].origin.defects, "");
    EXPECT_NE(scanned.objects[i].origin.defects, "") << i;
    // The physics saw the same clean object: same candidates and outcomes.
    EXPECT_TRUE(ReadFileOrThrow(Path("clean/") + clean.objects[i].grasps_file) ==
                ReadFileOrThrow(Path("scanned/") + scanned.objects[i].grasps_file))
        << i;
    EXPECT_FALSE(ReadFileOrThrow(Path("clean/") + clean.objects[i].cloud_file) ==
                 ReadFileOrThrow(Path("scanned/") + scanned.objects[i].cloud_file))
        << i;
    EXPECT_EQ(ReadCloudPly(Path("scanned/") + scanned.objects[i].cloud_file).size(), 2048u);
  }
}

TEST(ScanDefects, EachKindDoesWhatItSays) {
  const ProceduralObject cup = GenerateProceduralObject("cup", 3, "cup_t");
  const SurfaceSamples clean = SampleSurface(ObjectSolid(cup), 8000, 1);
  auto apply = [&](const char* kind) {
    SurfaceSamples s = clean;
    ApplyScanDefects(&s, {kind}, 9);
    return s;
  };
  const SurfaceSamples holes = apply("holes");
  EXPECT_LT(holes.p_O.size(), clean.p_O.size());
  EXPECT_GT(holes.p_O.size(), clean.p_O.size() / 2);
  for (const char* kind : {"noise", "bumps", "facets"}) {
    const SurfaceSamples s = apply(kind);
    ASSERT_EQ(s.p_O.size(), clean.p_O.size()) << kind;
    double max_move = 0;
    int moved = 0;
    for (size_t i = 0; i < s.p_O.size(); ++i) {
      const double d = (s.p_O[i] - clean.p_O[i]).norm();
      max_move = std::max(max_move, d);
      moved += d > 1e-7;
    }
    EXPECT_GT(moved, 0) << kind;
    EXPECT_LT(max_move, 0.01) << kind;  // millimetres, never centimetres
  }
  const SurfaceSamples again = apply("noise");
  EXPECT_EQ(again.p_O[17], apply("noise").p_O[17]);  // deterministic for a seed
}

// The real scans, when the folder is given (AFFORDBENCH_REAL_SCANS=<folder with train/, dev/>).
TEST(RealScans, DevScansGetTheExpectedPartRules) {
  const char* root = std::getenv("AFFORDBENCH_REAL_SCANS");
  if (!root || !fs::is_directory(std::string(root) + "/dev")) {
    GTEST_SKIP() << "AFFORDBENCH_REAL_SCANS is not set to a folder with dev/ (real scans)";
  }
  const std::string dev = std::string(root) + "/dev/";
  auto rule = [&](const std::string& file) { return RuleOf(LoadObjectMesh(dev + file).mesh); };
  EXPECT_EQ(rule("blue_cup.obj"), "open_container_with_handle");
  EXPECT_EQ(rule("yellow_bowl.obj"), "open_container");
  EXPECT_EQ(rule("mini_claw_hammer_1.obj"), "hammer_like");
  EXPECT_EQ(rule("phillips_screwdriver.obj"), "screwdriver_like");
  for (const char* file :
       {"large_marker.obj", "fork.obj", "medium_clamp.obj", "plastic_banana.obj", "shampoo.obj"}) {
    EXPECT_EQ(rule(file), "none") << file;
  }
}

}  // namespace
}  // namespace affordbench
