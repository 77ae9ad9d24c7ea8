// The bad-input catalogue (issue 7 item 3; the list is tests/bad_inputs/README.md): every
// command, fed a broken file or argument, must
//   - exit with code 2 (not crash, not be killed by a signal, not "internal error" 3),
//   - print exactly one `affordbench: error: <file or option>: ...` line that names the file (or
//     option) first and says what was wrong,
//   - leave no new or changed file behind in the case's folder (no partial output, no temp),
//   - leave a pre-existing results store byte-identical, where the command writes one.
// Each case builds its inputs in its own folder, mostly from the shared tiny world
// (cli_fixtures.h): a copy of its dataset, checkpoint or results store with one thing broken.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli/cli_fixtures.h"
#include "dataset/pickle_writer.h"

namespace affordbench {
namespace {

namespace fs = std::filesystem;
using clitest::Result;
using clitest::RunAffordbench;
using clitest::Slurp;
using clitest::WriteBytes;
using nlohmann::json;
using ::testing::HasSubstr;
using testing::Py;
using ::testing::StartsWith;

const std::string kBoxObj = std::string(AFFORDBENCH_SOURCE_DIR) + "/assets/objects/box_40mm.obj";
constexpr const char* kTopGrasp = "1 0 0 0 0 0 0.13";  // from above, pads across the box

// ---------------------------------------------------------------- inputs the cases share ----

// Deterministic junk (an LCG), with a NUL and high bytes in the first few.
std::string Garbage(size_t n) {
  std::string bytes(n, '\0');
  uint32_t x = 12345;
  for (size_t i = 0; i < n; ++i) {
    x = x * 1103515245u + 12345u;
    bytes[i] = static_cast<char>(x >> 24);
  }
  bytes[1] = '\0';
  bytes[2] = '\xff';
  return bytes;
}

// A binary little-endian xyz PLY cloud of n points (x = i mm) whose vertex 0 has x = `first_x`.
std::string BinaryCloud(int n, float first_x = 0.0f) {
  std::string ply = "ply\nformat binary_little_endian 1.0\nelement vertex " + std::to_string(n) +
                    "\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  for (int i = 0; i < n; ++i) {
    const float xyz[3] = {i == 0 ? first_x : 0.001f * i, 0.01f * (i % 7), 0.02f * (i % 5)};
    ply.append(reinterpret_cast<const char*>(xyz), sizeof(xyz));
  }
  return ply;
}

// Only a header: declares `n` points, carries none (the reader must refuse before allocating).
std::string CloudHeaderOnly(long n) {
  return "ply\nformat binary_little_endian 1.0\nelement vertex " + std::to_string(n) +
         "\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
}

// The 40 mm box as ASCII PLY whose header declares `faces` faces (12 are present).
std::string BoxPlyDeclaring(long faces) {
  std::string ply =
      "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\n"
      "property float z\nelement face " +
      std::to_string(faces) + "\nproperty list uchar int vertex_indices\nend_header\n";
  for (int i = 0; i < 8; ++i) {
    ply += std::string(i & 1 ? "0.02" : "-0.02") + (i & 2 ? " 0.02" : " -0.02") +
           (i & 4 ? " 0.02\n" : " -0.02\n");
  }
  const int f[12][3] = {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 1, 5}, {0, 5, 4},
                        {2, 6, 7}, {2, 7, 3}, {0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}};
  for (const auto& t : f) {
    ply += "3 " + std::to_string(t[0]) + " " + std::to_string(t[1]) + " " + std::to_string(t[2]) +
           "\n";
  }
  return ply;
}

// Three triangles whose vertices are collinear: faces, but no area at all.
const char* kZeroAreaObj =
    "v 0 0 0\nv 0.01 0 0\nv 0.02 0 0\nv 0.03 0 0\nf 1 2 3\nf 2 3 4\nf 1 3 4\n";

// A small 3DAP-release pickle (one entry, 16 points); `X_OG` is its one grasp pose, row-major.
std::string ThreeDapPickle(const std::vector<double>& X_OG, float first_x = 0.0f) {
  std::vector<float> points, grasp;
  for (int i = 0; i < 16; ++i) {
    points.insert(points.end(), {i == 0 ? first_x : 0.001f * i, 0.02f, 0.03f});
    grasp.push_back(i % 2 ? 1.f : 0.f);
  }
  const Py entry = Py::Dict({
      {Py::Str("shape_id"), Py::Str("b1")},
      {Py::Str("semantic class"), Py::Str("Bottle")},
      {Py::Str("affordance"), Py::List({Py::Str("grasp")})},
      {Py::Str("full_shape"),
       Py::Dict({{Py::Str("coordinate"), Py::ArrayOf<float>("f4", {16, 3}, points)},
                 {Py::Str("label"),
                  Py::Dict({{Py::Str("grasp"), Py::ArrayOf<float>("f4", {16}, grasp)}})}})},
      {Py::Str("pose"),
       Py::Dict({{Py::Str("grasp"), Py::List({Py::ArrayOf<double>("f8", {4, 4}, X_OG)})}})},
  });
  return testing::DumpPickle(Py::List({entry}), 4);
}
const std::vector<double> kIdentity4 = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0.1, 0, 0, 0, 1};

// ---------------------------------------------------------------------- the case harness ----

// One case's folder. Everything a case writes goes under `root`; the snapshot of `root` before
// and after the command must be equal (files; SQLite sidecars and the capture folder ignored).
struct CaseDir {
  const clitest::TinyWorld& world;
  std::string root;
  std::string store;  // a pre-existing results store the command must not change ("" = none)

  std::string Path(const std::string& name) const { return root + "/" + name; }
  std::string Write(const std::string& name, const std::string& bytes) const {
    WriteBytes(Path(name), bytes);
    return Path(name);
  }
  // A copy of the tiny dataset (for a case to break).
  std::string Dataset(const std::string& name = "dataset") const {
    fs::copy(world.dataset, Path(name), fs::copy_options::recursive);
    return Path(name);
  }
  // The first object's cloud and grasps files in a dataset copy.
  static std::string FirstObjectFile(const std::string& dataset, const std::string& key) {
    const json manifest = json::parse(Slurp(dataset + "/manifest.json"));
    return dataset + "/" + manifest["objects"][0][key].get<std::string>();
  }
  // An output folder holding a copy of the tiny run's store (run "tiny").
  std::string OutWithStore(const std::string& name = "out") {
    fs::create_directories(Path(name));
    store = Path(name) + "/results.sqlite";
    fs::copy_file(world.store, store);
    return Path(name);
  }
  // The tiny scenario renamed "other" (so it does not collide with the stored run "tiny"), with
  // `extra` YAML lines appended and, if given, another model.
  std::string Scenario(const std::string& name, const std::string& extra = "",
                       const std::string& model = "") const {
    std::string yaml = clitest::TinyScenarioYaml("other", model.empty() ? world.model : model);
    return Write(name, yaml + extra);
  }
};

struct Invocation {
  std::vector<std::string> args;
  std::string names;  // the error line starts with "affordbench: error: " + names
  std::string says;   // ... and contains this
  long long max_file_bytes = -1;
};

struct Case {
  std::string name;  // gtest name: <command>_<what>
  std::function<Invocation(CaseDir&)> make;
};
void PrintTo(const Case& c, std::ostream* os) { *os << c.name; }

Invocation Detect(const CaseDir& /*c*/, const std::string& model, const std::string& cloud,
                  const std::string& text, const std::string& out, const std::string& names,
                  const std::string& says) {
  return {{"detect", "--model", model, "--cloud", cloud, "--text", text, "--out", out, "--poses",
           "2", "--sampler", "ddim", "--steps", "2", "--threads", "1"},
          names,
          says};
}

Invocation Trial(const std::string& object, const std::string& pose, const std::string& names,
                 const std::string& says, std::vector<std::string> extra = {}) {
  Invocation inv{{"trial", "--object", object, "--pose", pose}, names, says};
  inv.args.insert(inv.args.end(), extra.begin(), extra.end());
  return inv;
}

Invocation Train(const std::string& data, const std::string& out, const std::string& names,
                 const std::string& says, std::vector<std::string> extra = {}) {
  Invocation inv{{"train", "--data", data, "--out", out, "--config", "tiny", "--epochs", "1",
                  "--threads", "1", "--val-every", "0"},
                 names,
                 says};
  inv.args.insert(inv.args.end(), extra.begin(), extra.end());
  return inv;
}

Invocation Evaluate(const std::string& model, const std::string& data, const std::string& names,
                    const std::string& says, const std::string& split = "all") {
  return {{"evaluate", "--model", model, "--data", data, "--split", split, "--poses", "2",
           "--sampler", "ddim", "--steps", "2", "--threads", "1", "--json"},
          names,
          says};
}

Invocation Run(const std::string& scenario, const std::string& out, const std::string& names,
               const std::string& says, std::vector<std::string> extra = {}) {
  Invocation inv{{"run", scenario, "--out", out, "--quiet"}, names, says};
  inv.args.insert(inv.args.end(), extra.begin(), extra.end());
  return inv;
}

// A copy of the tiny checkpoint with `edit` applied.
std::string Checkpoint(const CaseDir& c, const std::string& name,
                       const std::function<std::string(std::string)>& edit) {
  return c.Write(name, edit(Slurp(c.world.model)));
}

// Sets PRAGMA user_version of an SQLite file with the sqlite3 shell (scripts/setup.sh installs
// it), as a newer AffordBench or a foreign tool would leave it.
void SetUserVersion(const std::string& db, int version) {
  const std::string command =
      "sqlite3 '" + db + "' 'PRAGMA user_version = " + std::to_string(version) + ";'";
  ASSERT_EQ(std::system(command.c_str()), 0) << command;
}

std::vector<Case> Catalogue() {
  std::vector<Case> cases;
  auto add = [&](std::string name, std::function<Invocation(CaseDir&)> make) {
    cases.push_back({std::move(name), std::move(make)});
  };

  // --- trial: meshes, poses, protocol files
  add("trial_EmptyMeshFile", [](CaseDir& c) {
    const std::string mesh = c.Write("empty.obj", "");
    return Trial(mesh, kTopGrasp, mesh, "empty");
  });
  add("trial_BinaryGarbageMesh", [](CaseDir& c) {
    const std::string mesh = c.Write("garbage.stl", Garbage(3000));
    return Trial(mesh, kTopGrasp, mesh, "");
  });
  add("trial_ZeroAreaMesh", [](CaseDir& c) {
    const std::string mesh = c.Write("flat.obj", kZeroAreaObj);
    return Trial(mesh, kTopGrasp, mesh, "zero area");
  });
  add("trial_PlyHeaderDeclaresTenMillionFaces", [](CaseDir& c) {
    const std::string mesh = c.Write("big.ply", BoxPlyDeclaring(10000000));
    return Trial(mesh, kTopGrasp, mesh, "");
  });
  add("trial_NanInPose",
      [](CaseDir&) { return Trial(kBoxObj, "1 0 0 0 0 nan 0.13", "--pose", "non-finite"); });
  add("trial_InfInPose",
      [](CaseDir&) { return Trial(kBoxObj, "inf 0 0 0 0 0 0.13", "--pose", "non-finite"); });
  add("trial_ZeroQuaternion",
      [](CaseDir&) { return Trial(kBoxObj, "0 0 0 0 0 0 0.13", "--pose", "zero length"); });
  add("trial_SixNumberPose",
      [](CaseDir&) { return Trial(kBoxObj, "1 0 0 0 0 0.13", "--pose", "expected 7 numbers"); });
  add("trial_ProtocolUnknownKey", [](CaseDir& c) {
    const std::string protocol = c.Write("protocol.yaml", "close_forse_n: 60\n");
    return Trial(kBoxObj, kTopGrasp, protocol, "close_forse_n", {"--protocol", protocol});
  });
  add("trial_ProtocolWrongType", [](CaseDir& c) {
    const std::string protocol = c.Write("protocol.yaml", "close_force_n: strong\n");
    return Trial(kBoxObj, kTopGrasp, protocol, "close_force_n", {"--protocol", protocol});
  });
  add("trial_ProtocolNanFriction", [](CaseDir& c) {
    const std::string protocol = c.Write("protocol.yaml", "friction: .nan\n");
    return Trial(kBoxObj, kTopGrasp, protocol, "friction", {"--protocol", protocol});
  });

  // --- dataset build / stats / import-3dap
  add("datasetbuild_OutputUnderARegularFile", [](CaseDir& c) {
    c.Write("a_file", "x\n");
    return Invocation{{"dataset", "build", "--out", c.Path("a_file/ds"), "--objects", "1",
                       "--candidates", "2", "--threads", "1", "--quiet"},
                      c.Path("a_file/ds"),
                      ""};
  });
  add("datasetbuild_OutputInProcfs", [](CaseDir&) {
    return Invocation{{"dataset", "build", "--out", "/proc/affordbench-ds", "--objects", "1",
                       "--candidates", "2", "--threads", "1", "--quiet"},
                      "/proc/affordbench-ds",
                      ""};
  });
  add("datasetbuild_DiskFull", [](CaseDir& c) {
    Invocation inv{{"dataset", "build", "--out", c.Path("ds"), "--objects", "1", "--candidates",
                    "2", "--threads", "1", "--quiet"},
                   c.Path("ds"),
                   "File too large"};
    inv.max_file_bytes = 16 * 1024;  // a 2048-point cloud is 60 KB
    return inv;
  });
  add("datasetbuild_GarbageProtocol", [](CaseDir& c) {
    const std::string protocol = c.Write("protocol.yaml", Garbage(200));
    return Invocation{{"dataset", "build", "--out", c.Path("ds"), "--objects", "1", "--candidates",
                       "2", "--protocol", protocol, "--quiet"},
                      protocol,
                      ""};
  });
  add("datasetbuild_MeshListUnknownKey", [](CaseDir& c) {
    const std::string list = c.Write("meshes.txt", kBoxObj + " colour=red\n");
    return Invocation{{"dataset", "build", "--out", c.Path("ds"), "--objects", "0", "--meshes",
                       list, "--candidates", "2", "--quiet"},
                      list + ": line 1",
                      "unknown key 'colour'"};
  });
  add("datasetbuild_ZeroAreaMesh", [](CaseDir& c) {
    const std::string mesh = c.Write("scans/flat_1.obj", kZeroAreaObj);
    return Invocation{{"dataset", "build", "--out", c.Path("ds"), "--objects", "1", "--meshes",
                       c.Path("scans"), "--candidates", "2", "--threads", "1", "--quiet"},
                      mesh,
                      "zero area"};
  });
  add("datasetbuild_MeshFolderWithoutMeshes", [](CaseDir& c) {
    c.Write("scans/readme.txt", "no meshes here\n");
    return Invocation{
        {"dataset", "build", "--out", c.Path("ds"), "--meshes", c.Path("scans"), "--quiet"},
        c.Path("scans"),
        "no .obj, .ply or .stl file"};
  });
  add("datasetlabel_MissingMeshList", [](CaseDir& c) {
    return Invocation{{"dataset", "label", "--meshes", c.Path("nowhere.txt"), "--out",
                       c.Path("labels"), "--quiet"},
                      c.Path("nowhere.txt"),
                      ""};
  });
  add("datasetstats_EmptyManifest", [](CaseDir& c) {
    c.Write("ds/manifest.json", "");
    return Invocation{{"dataset", "stats", c.Path("ds")}, c.Path("ds/manifest.json"), "JSON"};
  });
  add("datasetstats_GarbageManifest", [](CaseDir& c) {
    c.Write("ds/manifest.json", Garbage(500));
    return Invocation{{"dataset", "stats", c.Path("ds")}, c.Path("ds/manifest.json"), "JSON"};
  });
  add("datasetstats_ObjectsOfTheWrongType", [](CaseDir& c) {
    const std::string ds = c.Dataset();
    json m = json::parse(Slurp(ds + "/manifest.json"));
    m["objects"] = "many";
    c.Write("dataset/manifest.json", m.dump());
    return Invocation{{"dataset", "stats", ds}, ds + "/manifest.json", "objects"};
  });
  add("datasetstats_NewerManifestVersion", [](CaseDir& c) {
    const std::string ds = c.Dataset();
    json m = json::parse(Slurp(ds + "/manifest.json"));
    m["version"] = 99;
    c.Write("dataset/manifest.json", m.dump());
    return Invocation{{"dataset", "stats", ds}, ds + "/manifest.json", "version"};
  });
  add("datasetstats_TruncatedGraspsFile", [](CaseDir& c) {
    const std::string ds = c.Dataset();
    const std::string grasps = CaseDir::FirstObjectFile(ds, "grasps");
    const std::string bytes = Slurp(grasps);
    WriteBytes(grasps, bytes.substr(0, bytes.size() / 2));
    return Invocation{{"dataset", "stats", ds}, grasps, "JSON"};
  });
  add("importthreedap_EmptyPickle", [](CaseDir& c) {
    const std::string pkl = c.Write("empty.pkl", "");
    return Invocation{{"dataset", "import-3dap", pkl, "--out", c.Path("ds"), "--quiet"}, pkl, ""};
  });
  add("importthreedap_BinaryGarbage", [](CaseDir& c) {
    const std::string pkl = c.Write("garbage.pkl", Garbage(4096));
    return Invocation{{"dataset", "import-3dap", pkl, "--out", c.Path("ds"), "--quiet"}, pkl, ""};
  });
  add("importthreedap_NanInPose", [](CaseDir& c) {
    std::vector<double> X = kIdentity4;
    X[3] = std::numeric_limits<double>::quiet_NaN();
    const std::string pkl = c.Write("nan_pose.pkl", ThreeDapPickle(X));
    return Invocation{
        {"dataset", "import-3dap", pkl, "--out", c.Path("ds"), "--quiet"}, pkl, "non-finite"};
  });
  add("importthreedap_ScaledRotationIsNotAUnitQuaternion", [](CaseDir& c) {
    std::vector<double> X = kIdentity4;
    for (int k : {0, 5, 10}) X[k] = 2.0;
    const std::string pkl = c.Write("scaled.pkl", ThreeDapPickle(X));
    return Invocation{
        {"dataset", "import-3dap", pkl, "--out", c.Path("ds"), "--quiet"}, pkl, "rotation"};
  });
  add("importthreedap_InfInCloud", [](CaseDir& c) {
    const std::string pkl = c.Write(
        "inf_cloud.pkl", ThreeDapPickle(kIdentity4, std::numeric_limits<float>::infinity()));
    return Invocation{
        {"dataset", "import-3dap", pkl, "--out", c.Path("ds"), "--quiet"}, pkl, "non-finite"};
  });

  // --- train
  add("train_MissingDataset", [](CaseDir& c) {
    return Train(c.Path("nowhere"), c.Path("m.abck"), c.Path("nowhere"), "manifest.json");
  });
  add("train_NanInACloud", [](CaseDir& c) {
    const std::string ds = c.Dataset();
    const std::string cloud = CaseDir::FirstObjectFile(ds, "cloud");
    std::string bytes = Slurp(cloud);
    const float nan = std::numeric_limits<float>::quiet_NaN();
    std::memcpy(&bytes[bytes.find("end_header\n") + 11], &nan, sizeof(nan));  // vertex 0, x
    WriteBytes(cloud, bytes);
    return Train(ds, c.Path("m.abck"), cloud, "non-finite");
  });
  add("train_CloudOfAMillionAndOnePoints", [](CaseDir& c) {
    const std::string ds = c.Dataset();
    const std::string cloud = CaseDir::FirstObjectFile(ds, "cloud");
    WriteBytes(cloud, CloudHeaderOnly(1000001));
    return Train(ds, c.Path("m.abck"), cloud, "1000001");
  });
  add("train_ZeroQuaternionInAVerifiedPose", [](CaseDir& c) {
    // A grasps file whose verified pose for an affordance has q = 0 (no rotation at all).
    const std::string ds = c.Dataset();
    const std::string grasps = CaseDir::FirstObjectFile(ds, "grasps");
    json g = json::parse(Slurp(grasps));
    g["candidates"][0]["pose"] = {0, 0, 0, 0, 0, 0, 0.1};
    for (auto& [text, indices] : g["affordances"].items()) indices = json::array({0});
    WriteBytes(grasps, g.dump());
    return Train(ds, c.Path("m.abck"), grasps, "candidates[0].pose");
  });
  add("train_ResumeFromACheckpointOfAnotherVersion", [](CaseDir& c) {
    const std::string ckpt = Checkpoint(
        c, "v9.abck", [](std::string b) { return clitest::CheckpointWithVersion(b, 9); });
    return Train(c.world.dataset, ckpt, ckpt, "version 9", {"--resume"});
  });
  add("train_DiskFull", [](CaseDir& c) {
    Invocation inv = Train(c.world.dataset, c.Path("m.abck"), c.Path("m.abck"), "File too large");
    inv.max_file_bytes = 64 * 1024;  // the tiny training checkpoint is ~700 KB
    return inv;
  });
  add("train_OutputInProcfs", [](CaseDir& c) {
    return Train(c.world.dataset, "/proc/affordbench.abck", "/proc/affordbench.abck", "write");
  });

  // --- detect: checkpoints, clouds, texts, outputs
  add("detect_MissingModelFile", [](CaseDir& c) {
    return Detect(c, c.Path("nope.abck"), c.world.cloud, "grasp", c.Path("o.json"),
                  c.Path("nope.abck"), "cannot open");
  });
  add("detect_EmptyCheckpoint", [](CaseDir& c) {
    const std::string ckpt = c.Write("empty.abck", "");
    return Detect(c, ckpt, c.world.cloud, "grasp", c.Path("o.json"), ckpt, "");
  });
  add("detect_GarbageCheckpoint", [](CaseDir& c) {
    const std::string ckpt = c.Write("garbage.abck", Garbage(5000));
    return Detect(c, ckpt, c.world.cloud, "grasp", c.Path("o.json"), ckpt, "magic");
  });
  add("detect_TruncatedCheckpoint", [](CaseDir& c) {
    const std::string ckpt =
        Checkpoint(c, "cut.abck", [](std::string b) { return b.substr(0, b.size() - 1000); });
    return Detect(c, ckpt, c.world.cloud, "grasp", c.Path("o.json"), ckpt, "truncated");
  });
  add("detect_CorruptedCheckpoint", [](CaseDir& c) {
    const std::string ckpt = Checkpoint(c, "flip.abck", [](std::string b) {
      b[b.size() - 5000] ^= 0x01;
      return b;
    });
    return Detect(c, ckpt, c.world.cloud, "grasp", c.Path("o.json"), ckpt, "checksum");
  });
  add("detect_CheckpointOfAnotherVersion", [](CaseDir& c) {
    const std::string ckpt = Checkpoint(
        c, "v9.abck", [](std::string b) { return clitest::CheckpointWithVersion(b, 9); });
    return Detect(c, ckpt, c.world.cloud, "grasp", c.Path("o.json"), ckpt, "version 9");
  });
  add("detect_EmptyCloudFile", [](CaseDir& c) {
    const std::string cloud = c.Write("empty.ply", "");
    return Detect(c, c.world.model, cloud, "grasp", c.Path("o.json"), cloud, "PLY");
  });
  add("detect_GarbageCloud", [](CaseDir& c) {
    const std::string cloud = c.Write("garbage.ply", Garbage(2000));
    return Detect(c, c.world.model, cloud, "grasp", c.Path("o.json"), cloud, "PLY");
  });
  add("detect_NanInCloud", [](CaseDir& c) {
    const std::string cloud =
        c.Write("nan.ply", BinaryCloud(64, std::numeric_limits<float>::quiet_NaN()));
    return Detect(c, c.world.model, cloud, "grasp", c.Path("o.json"), cloud, "non-finite");
  });
  add("detect_InfInCloud", [](CaseDir& c) {
    const std::string cloud =
        c.Write("inf.ply", BinaryCloud(64, -std::numeric_limits<float>::infinity()));
    return Detect(c, c.world.model, cloud, "grasp", c.Path("o.json"), cloud, "non-finite");
  });
  add("detect_CloudOfZeroPoints", [](CaseDir& c) {
    const std::string cloud = c.Write("zero.ply", BinaryCloud(0));
    return Detect(c, c.world.model, cloud, "grasp", c.Path("o.json"), cloud, "at least 16");
  });
  add("detect_CloudOfAMillionAndOnePoints", [](CaseDir& c) {
    const std::string cloud = c.Write("huge.ply", CloudHeaderOnly(1000001));
    return Detect(c, c.world.model, cloud, "grasp", c.Path("o.json"), cloud, "1000001");
  });
  add("detect_EmptyAffordanceText", [](CaseDir& c) {
    return Detect(c, c.world.model, c.world.cloud, "", c.Path("o.json"), "--text", "empty");
  });
  add("detect_DiskFull", [](CaseDir& c) {
    Invocation inv = Detect(c, c.world.model, c.world.cloud, "grasp", c.Path("o.json"),
                            c.Path("o.json"), "File too large");
    inv.max_file_bytes = 16 * 1024;  // the JSON of 2048 scores is ~50 KB
    return inv;
  });
  add("detect_OutputInProcfs", [](CaseDir& c) {
    return Detect(c, c.world.model, c.world.cloud, "grasp", "/proc/affordbench.json",
                  "/proc/affordbench.json", "cannot write");
  });
  add("detect_OutputIsAFolder", [](CaseDir& c) {
    fs::create_directories(c.Path("out.json"));
    return Detect(c, c.world.model, c.world.cloud, "grasp", c.Path("out.json"), c.Path("out.json"),
                  "");
  });

  // --sampler fast --steps N with N outside 1..T (the tiny world's model has T = 1000 or less)
  for (const char* steps : {"0", "1000001"}) {
    add(std::string("detect_FastSamplerSteps") + (steps[0] == '0' ? "Zero" : "AboveT"),
        [steps](CaseDir& c) {
          Invocation inv = Detect(c, c.world.model, c.world.cloud, "grasp", c.Path("o.json"),
                                  "--steps", "sampling steps");
          for (size_t i = 0; i + 1 < inv.args.size(); ++i) {
            if (inv.args[i] == "--sampler") inv.args[i + 1] = "fast";
            if (inv.args[i] == "--steps") inv.args[i + 1] = steps;
          }
          return inv;
        });
  }

  // --select / --oversample / --refine-steps (pose selection)
  add("detect_UnknownSelection", [](CaseDir& c) {
    Invocation inv = Detect(c, c.world.model, c.world.cloud, "grasp", c.Path("o.json"), "--select",
                            "expected 'raw' or 'evaluator', got 'best'");
    inv.args.insert(inv.args.end(), {"--select", "best"});
    return inv;
  });
  add("detect_OversampleZero", [](CaseDir& c) {
    Invocation inv = Detect(c, c.world.model, c.world.cloud, "grasp", c.Path("o.json"),
                            "--oversample", "expected >= 1 candidates per returned pose, got 0");
    inv.args.insert(inv.args.end(), {"--select", "evaluator", "--oversample", "0"});
    return inv;
  });
  add("detect_NegativePoolSteps", [](CaseDir& c) {
    Invocation inv = Detect(c, c.world.model, c.world.cloud, "grasp", c.Path("o.json"),
                            "--pool-steps", "expected >= 0 steps (0: 60 % of --steps), got -2");
    inv.args.insert(inv.args.end(), {"--select", "evaluator", "--pool-steps", "-2"});
    return inv;
  });
  add("detect_NegativeRefineSteps", [](CaseDir& c) {
    Invocation inv = Detect(c, c.world.model, c.world.cloud, "grasp", c.Path("o.json"),
                            "--refine-steps", "expected >= 0 steps, got -1");
    inv.args.insert(inv.args.end(), {"--select", "evaluator", "--refine-steps", "-1"});
    return inv;
  });

  // --- evaluate
  add("evaluate_CheckpointOfAnotherVersion", [](CaseDir& c) {
    const std::string ckpt = Checkpoint(
        c, "v9.abck", [](std::string b) { return clitest::CheckpointWithVersion(b, 9); });
    return Evaluate(ckpt, c.world.dataset, ckpt, "version 9");
  });
  add("evaluate_UnknownSplit", [](CaseDir& c) {
    // (The message names the option by its field name, "split", not the file.)
    return Evaluate(c.world.model, c.world.dataset, "split", "tset", "tset");
  });
  add("evaluate_EmptySplit", [](CaseDir& c) {
    // The tiny dataset has one object per category: all in train, none in test.
    return Evaluate(c.world.model, c.world.dataset, c.world.dataset, "test", "test");
  });
  add("evaluate_NanInACloud", [](CaseDir& c) {
    const std::string ds = c.Dataset();
    const std::string cloud = CaseDir::FirstObjectFile(ds, "cloud");
    std::string bytes = Slurp(cloud);
    const float inf = std::numeric_limits<float>::infinity();
    std::memcpy(&bytes[bytes.find("end_header\n") + 15], &inf, sizeof(inf));  // vertex 0, y
    WriteBytes(cloud, bytes);
    return Evaluate(c.world.model, ds, cloud, "non-finite");
  });

  // --- report: stores and output folders
  add("report_EmptyStoreFile", [](CaseDir& c) {
    const std::string store = c.Write("results.sqlite", "");
    return Invocation{{"report", store, "--out", c.Path("report")}, store, "empty"};
  });
  add("report_GarbageStore", [](CaseDir& c) {
    const std::string store = c.Write("results.sqlite", Garbage(8192));
    return Invocation{{"report", store, "--out", c.Path("report")}, store, ""};
  });
  add("report_StoreFromANewerSchema", [](CaseDir& c) {
    const std::string store = c.Path("out/results.sqlite");
    c.OutWithStore();
    SetUserVersion(store, 99);
    return Invocation{{"report", store, "--out", c.Path("report")}, store, "newer"};
  });
  add("report_SqliteFileThatIsNoResultsStore", [](CaseDir& c) {
    const std::string store = c.Path("out/results.sqlite");
    c.OutWithStore();
    SetUserVersion(store, 0);
    return Invocation{
        {"report", store, "--out", c.Path("report")}, store, "not an AffordBench results store"};
  });
  add("report_OutputInProcfs", [](CaseDir& c) {
    c.OutWithStore();
    return Invocation{{"report", c.store, "--out", "/proc/affordbench-report", "--no-pictures"},
                      "/proc/affordbench-report",
                      ""};
  });
  add("report_OutputIsARegularFile", [](CaseDir& c) {
    c.OutWithStore();
    const std::string file = c.Write("report", "x\n");
    return Invocation{{"report", c.store, "--out", file}, file, "not a folder"};
  });
  add("report_DiskFull", [](CaseDir& c) {
    c.OutWithStore();
    Invocation inv{
        {"report", c.store, "--out", c.Path("report")}, c.Path("report/"), "File too large"};
    inv.max_file_bytes = 48 * 1024;  // report.json (7 KB) fits, report.html (100 KB) does not
    return inv;
  });

  // --- run: scenarios, models, meshes, stores (out/ always holds the stored run "tiny")
  add("run_EmptyScenarioFile", [](CaseDir& c) {
    const std::string s = c.Write("s.yaml", "");
    return Run(s, c.OutWithStore(), s, "");
  });
  add("run_BinaryGarbageScenario", [](CaseDir& c) {
    const std::string s = c.Write("s.yaml", Garbage(1000));
    return Run(s, c.OutWithStore(), s, "");
  });
  add("run_UnknownScenarioKey", [](CaseDir& c) {
    const std::string s = c.Scenario("s.yaml", "poses_per_qeury: 4\n");
    return Run(s, c.OutWithStore(), s, "poses_per_qeury");
  });
  // sampler.select: an unknown selection, and one listed twice.
  for (const char* select : {"best", "[raw, raw]"}) {
    const bool twice = select[0] == '[';
    add(twice ? "run_SelectionListedTwice" : "run_UnknownSelection", [select, twice](CaseDir& c) {
      std::string yaml = clitest::TinyScenarioYaml("other", c.world.model);
      const std::string sampler = "sampler: {name: ddim, steps: 3}";
      yaml.replace(yaml.find(sampler), sampler.size(),
                   "sampler: {name: ddim, steps: 3, select: " + std::string(select) + "}");
      const std::string s = c.Write("s.yaml", yaml);
      return Run(s, c.OutWithStore(), s,
                 twice ? "sampler.select[1]: selection 'raw' is listed twice"
                       : "sampler.select: expected raw, evaluator or a list of them");
    });
  }
  add("run_WrongTypeForAKey", [](CaseDir& c) {
    const std::string s =
        c.Write("s.yaml",
                "name: other\nmodel: " + c.world.model +
                    "\nobjects:\n  - generated: {category: mug, count: many}\nqueries: [grasp]\n");
    return Run(s, c.OutWithStore(), s, "count");
  });
  add("run_BadGeneratedShapes", [](CaseDir& c) {
    const std::string s = c.Write(
        "s.yaml", "name: other\nmodel: " + c.world.model +
                      "\nobjects:\n  - generated: {category: mug, shapes: v3}\nqueries: [grasp]\n");
    return Run(s, c.OutWithStore(), s, "objects[0].generated.shapes: expected v1 or v2, got 'v3'");
  });
  add("run_MissingModelFile", [](CaseDir& c) {
    const std::string s = c.Scenario("s.yaml", "", c.Path("nope.abck"));
    return Run(s, c.OutWithStore(), s, "nope.abck");
  });
  add("run_ModelOfAnotherVersion", [](CaseDir& c) {
    const std::string ckpt = Checkpoint(
        c, "v9.abck", [](std::string b) { return clitest::CheckpointWithVersion(b, 9); });
    return Run(c.Scenario("s.yaml", "", ckpt), c.OutWithStore(), ckpt, "version 9");
  });
  add("run_ZeroAreaMeshObject", [](CaseDir& c) {
    const std::string mesh = c.Write("flat.obj", kZeroAreaObj);
    const std::string s =
        c.Write("s.yaml", "name: other\nmodel: " + c.world.model +
                              "\nobjects:\n  - mesh: {file: " + mesh + "}\nqueries: [grasp]\n");
    return Run(s, c.OutWithStore(), mesh, "zero area");
  });
  add("run_MeshHeaderDeclaresTenMillionFaces", [](CaseDir& c) {
    const std::string mesh = c.Write("big.ply", BoxPlyDeclaring(10000000));
    const std::string s =
        c.Write("s.yaml", "name: other\nmodel: " + c.world.model +
                              "\nobjects:\n  - mesh: {file: " + mesh + "}\nqueries: [grasp]\n");
    return Run(s, c.OutWithStore(), mesh, "");
  });
  add("run_NanInLabelledCloud", [](CaseDir& c) {
    const std::string labels =
        c.Write("labels.ply", BinaryCloud(64, std::numeric_limits<float>::quiet_NaN()));
    const std::string s = c.Write("s.yaml", "name: other\nmodel: " + c.world.model +
                                                "\nobjects:\n  - mesh: {file: " + kBoxObj +
                                                ", labels: " + labels + "}\nqueries: [grasp]\n");
    return Run(s, c.OutWithStore(), labels, "non-finite");
  });
  add("run_EmptyQueryText", [](CaseDir& c) {
    const std::string s = c.Write("s.yaml", "name: other\nmodel: " + c.world.model +
                                                "\nobjects:\n  - generated: {category: mug}\n"
                                                "queries: [grasp, \"\"]\n");
    return Run(s, c.OutWithStore(), s, "queries[1]");
  });
  add("run_NanInProtocol", [](CaseDir& c) {
    const std::string s = c.Scenario("s.yaml", "protocol: {friction: .nan}\n");
    return Run(s, c.OutWithStore(), s, "friction");
  });
  add("run_ResumeIntoAStoreFromANewerSchema", [](CaseDir& c) {
    const std::string out = c.OutWithStore();
    SetUserVersion(c.store, 99);
    return Run(c.Scenario("s.yaml"), out, c.store, "newer", {"--resume"});
  });
  add("run_OutputIsARegularFile", [](CaseDir& c) {
    c.OutWithStore();
    const std::string file = c.Write("out_file", "x\n");
    return Run(c.Scenario("s.yaml"), file, file, "");
  });
  add("run_DiskFullBeforeTheFirstTrial", [](CaseDir& c) {
    // Below the store's size: the first write to it (or its WAL) fails; nothing is recorded.
    Invocation inv = Run(c.Scenario("s.yaml"), c.OutWithStore(), c.Path("out/results.sqlite"), "");
    inv.max_file_bytes = 4096;
    return inv;
  });

  // --- bench: baselines
  add("bench_MissingBaseline", [](CaseDir& c) {
    const std::string out = c.OutWithStore();
    return Invocation{
        {"bench", c.Scenario("s.yaml"), "--out", out, "--quiet", "--baseline", c.Path("none.json")},
        c.Path("none.json"),
        "cannot open"};
  });
  add("bench_GarbageBaseline", [](CaseDir& c) {
    const std::string out = c.OutWithStore();
    const std::string baseline = c.Write("baseline.json", Garbage(300));
    return Invocation{
        {"bench", c.Scenario("s.yaml"), "--out", out, "--quiet", "--baseline", baseline},
        baseline,
        "JSON"};
  });
  add("bench_BaselineOfAnotherVersion", [](CaseDir& c) {
    const std::string out = c.OutWithStore();
    const std::string baseline =
        c.Write("baseline.json",
                R"({"format": "affordbench-bench-baseline", "version": 7, "affordances": [], )"
                R"("performance": {"trials_per_s": 1, "detect_ms": 1}})");
    return Invocation{
        {"bench", c.Scenario("s.yaml"), "--out", out, "--quiet", "--baseline", baseline},
        baseline,
        "version"};
  });
  add("bench_UnknownScenarioKey", [](CaseDir& c) {
    const std::string out = c.OutWithStore();
    const std::string s =
        c.Write("s.yaml", "name: other\nmodel: " + c.world.model +
                              "\nobjects:\n  - generated: {category: mug}\n"
                              "queries: [grasp]\nsampler: {name: ddim, stpes: 3}\n");
    return Invocation{
        {"bench", s, "--out", out, "--quiet", "--baseline", c.Path("b.json"), "--update-baseline"},
        s,
        "stpes"};
  });
  return cases;
}

// ------------------------------------------------------------------------------ the test ----

class BadInput : public ::testing::TestWithParam<Case> {
 protected:
  static void SetUpTestSuite() { world_ = &clitest::SharedTinyWorld(); }
  void SetUp() override {
    ASSERT_TRUE(world_->ok) << world_->error;
    dir_ = clitest::MakeTempDir("badinput");
  }
  void TearDown() override { fs::remove_all(dir_); }

  static const clitest::TinyWorld* world_;
  std::string dir_;
};

const clitest::TinyWorld* BadInput::world_ = nullptr;

// Regular files only: a folder a command created and left empty is not output.
std::map<std::string, uint64_t> Files(const std::string& dir) {
  std::map<std::string, uint64_t> files;
  for (const auto& [path, checksum] : clitest::Snapshot(dir)) {
    if (checksum != 0) files[path] = checksum;
  }
  return files;
}

TEST_P(BadInput, ExitsTwoWithOneMessageAndLeavesNothingBehind) {
  CaseDir c{*world_, dir_, ""};
  const Invocation inv = GetParam().make(c);
  ASSERT_FALSE(HasFatalFailure());
  const auto before = Files(dir_);
  const uint64_t store_before = c.store.empty() ? 0 : clitest::FileChecksum(c.store);

  clitest::RunLimits limits;
  limits.max_file_bytes = inv.max_file_bytes;
  const Result r = RunAffordbench(inv.args, dir_ + "/capture", limits);

  EXPECT_EQ(r.term_signal, 0) << "killed by a signal\n" << r.Describe();
  EXPECT_EQ(r.exit_code, 2) << r.Describe();
  const std::vector<std::string> errors = r.ErrorLines();
  ASSERT_EQ(errors.size(), 1u) << "expected exactly one error line\n" << r.Describe();
  EXPECT_THAT(errors[0], StartsWith("affordbench: error: " + inv.names)) << "names the file";
  EXPECT_THAT(errors[0], HasSubstr(inv.says)) << "says what was wrong";
  EXPECT_THAT(errors[0], ::testing::Not(HasSubstr("internal error")));

  const auto after = Files(dir_);
  for (const auto& [path, checksum] : after) {
    if (!before.count(path)) ADD_FAILURE() << "left behind: " << path;
  }
  for (const auto& [path, checksum] : before) {
    const auto it = after.find(path);
    if (it == after.end()) {
      ADD_FAILURE() << "removed: " << path;
    } else if (it->second != checksum) {
      ADD_FAILURE() << "changed: " << path;
    }
  }
  if (!c.store.empty()) {
    EXPECT_EQ(clitest::FileChecksum(c.store), store_before) << "the results store changed";
  }
}

INSTANTIATE_TEST_SUITE_P(Catalogue, BadInput, ::testing::ValuesIn(Catalogue()),
                         [](const ::testing::TestParamInfo<Case>& info) {
                           return info.param.name;
                         });

TEST(BadInputCatalogue, ReadmeListsEveryCase) {
  const std::string readme =
      Slurp(std::string(AFFORDBENCH_SOURCE_DIR) + "/tests/bad_inputs/README.md");
  const auto cases = Catalogue();
  EXPECT_GE(cases.size(), 30u);
  for (const Case& c : cases) {
    EXPECT_THAT(readme, HasSubstr("`" + c.name + "`")) << "tests/bad_inputs/README.md";
  }
}

// ------------------------------------------- inputs that look bad but are not errors ----

class AcceptedInput : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = clitest::MakeTempDir("acceptedinput"); }
  void TearDown() override { fs::remove_all(dir_); }
  Result Run(const std::vector<std::string>& args) const {
    return RunAffordbench(args, dir_ + "/capture");
  }
  static std::string Outcome(const Result& r) {
    if (r.exit_code != 0) return "exit " + std::to_string(r.exit_code) + ": " + r.err;
    return json::parse(r.out)["outcome"];
  }
  std::string dir_;
};

// A 200 mm cube cannot fit in the 85 mm stroke: a valid trial whose outcome is a failure.
TEST_F(AcceptedInput, ObjectLargerThanTheGripperIsATrialNotAnError) {
  const Result r =
      Run({"trial", "--object", kBoxObj, "--scale", "5", "--pose", "1 0 0 0 0 0 0.23", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.Describe();
  const std::string outcome = Outcome(r);
  EXPECT_NE(outcome, "success");
  EXPECT_THAT(outcome, ::testing::AnyOf("collision_at_spawn", "empty", "slipped"));
}

// `trial --pose` documents that the quaternion is normalised on input: (2,0,0,0) is the same
// rotation as (1,0,0,0), so the same trial.
TEST_F(AcceptedInput, NonUnitQuaternionIsNormalisedAsDocumented) {
  const Result unit = Run({"trial", "--object", kBoxObj, "--pose", kTopGrasp, "--json"});
  const Result scaled = Run({"trial", "--object", kBoxObj, "--pose", "2 0 0 0 0 0 0.13", "--json"});
  ASSERT_EQ(unit.exit_code, 0) << unit.Describe();
  ASSERT_EQ(scaled.exit_code, 0) << scaled.Describe();
  EXPECT_EQ(Outcome(unit), "success");
  json a = json::parse(unit.out), b = json::parse(scaled.out);
  EXPECT_EQ(a["pose_X_OG_xyzw_xyz"], b["pose_X_OG_xyzw_xyz"]);
  EXPECT_EQ(a["outcome"], b["outcome"]);
  EXPECT_EQ(a["steps"], b["steps"]);
}

// The disk fills up in the middle of a run: the store may not grow at all, or by 28 kB. What
// runs out first is the write-ahead log, which sits beside the store under the same per-file
// limit and must hold every page the run writes until the checkpoint at close: three mugs
// (18 trials) write more than 390 kB of it, so both limits stop the run with at least 170 kB to
// spare. (With one mug the log needed 218 kB and fitted under the store's size + 28 kB; the
// checkpoint then failed quietly at close, which is harmless, since the log keeps the data.) The
// run stops with exit 2 naming the store, the run already recorded there is intact, and --resume
// finishes the new run once there is space.
class MidRun : public AcceptedInput {};

TEST_F(MidRun, DiskFullExitsTwoKeepsTheStoreAndResumes) {
  const clitest::TinyWorld& world = clitest::SharedTinyWorld();
  ASSERT_TRUE(world.ok) << world.error;
  const std::string scenario = dir_ + "/s.yaml";
  std::string yaml = clitest::TinyScenarioYaml("other", world.model);
  const std::string one_mug = "count: 1,";
  ASSERT_NE(yaml.find(one_mug), std::string::npos) << yaml;
  yaml.replace(yaml.find(one_mug), one_mug.size(), "count: 3,");
  WriteBytes(scenario, yaml);
  const long long store_size = static_cast<long long>(fs::file_size(world.store));
  for (const long long extra : {0LL, 28LL * 1024}) {
    SCOPED_TRACE("RLIMIT_FSIZE = store size + " + std::to_string(extra) + " bytes");
    const std::string out = dir_ + "/out" + std::to_string(extra);
    const std::string store = out + "/results.sqlite";
    fs::create_directories(out);
    fs::copy_file(world.store, store);
    auto report_of_tiny = [&](const std::string& name) {
      const std::string report = out + "-" + name;
      const Result r = Run({"report", store, "--run", "tiny", "--out", report, "--no-pictures"});
      EXPECT_EQ(r.exit_code, 0) << r.Describe();
      json j = json::parse(Slurp(report + "/report.json"));
      j.erase("store");
      return j;
    };
    const json tiny_before = report_of_tiny("before");

    clitest::RunLimits limits;
    limits.max_file_bytes = store_size + extra;
    const Result full =
        RunAffordbench({"run", scenario, "--out", out, "--quiet"}, dir_ + "/capture", limits);
    EXPECT_EQ(full.term_signal, 0) << full.Describe();
    EXPECT_EQ(full.exit_code, 2) << full.Describe();
    ASSERT_EQ(full.ErrorLines().size(), 1u) << full.Describe();
    EXPECT_THAT(full.ErrorLines()[0], StartsWith("affordbench: error: " + store));

    EXPECT_EQ(report_of_tiny("after"), tiny_before) << "the recorded run changed";
    const Result resumed = Run({"run", scenario, "--out", out, "--quiet", "--resume"});
    ASSERT_EQ(resumed.exit_code, 0) << resumed.Describe();
    EXPECT_THAT(resumed.out, HasSubstr("18 trials"));
    EXPECT_EQ(report_of_tiny("final"), tiny_before);
  }
}

}  // namespace
}  // namespace affordbench
