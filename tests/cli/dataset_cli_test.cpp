// `affordbench dataset build` / `dataset stats` as a user runs them.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <stdlib.h>
#include <sys/wait.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "cli/cli_fixtures.h"

namespace affordbench {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

using clitest::Result;
using clitest::Slurp;

class DatasetCli : public ::testing::Test {
 protected:
  void SetUp() override {
    char pattern[] = "/tmp/affordbench-datasetcli-XXXXXX";
    dir_ = mkdtemp(pattern);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string Path(const std::string& name) const { return dir_ + "/" + name; }

  Result Run(const std::string& args) const {
    return clitest::RunShell(std::string(AFFORDBENCH_EXE) + " " + args, Path("cmd"));
  }

  std::string dir_;
};

TEST_F(DatasetCli, BadArgumentsExitTwo) {
  EXPECT_EQ(Run("dataset build").exit_code, 2);  // --out is required
  EXPECT_EQ(Run("dataset build --out " + Path("d") + " --objects 0").exit_code, 2);
  EXPECT_EQ(Run("dataset build --out " + Path("d") + " --objects many").exit_code, 2);
  EXPECT_EQ(Run("dataset build --out " + Path("d") + " --candidates -3").exit_code, 2);
  EXPECT_EQ(Run("dataset build --out " + Path("d") + " --threads -1").exit_code, 2);
  EXPECT_EQ(Run("dataset build --out " + Path("d") + " --protocol " + Path("none.yaml")).exit_code,
            2);
  EXPECT_EQ(Run("dataset build --out " + Path("d") + " --bogus").exit_code, 2);
  const Result shapes = Run("dataset build --out " + Path("d") + " --objects 1 --shapes v3");
  EXPECT_EQ(shapes.exit_code, 2);
  EXPECT_THAT(shapes.err, HasSubstr("--shapes: expected v1 or v2, got 'v3'"));
  EXPECT_EQ(Run("dataset stats").exit_code, 2);
  EXPECT_FALSE(fs::exists(Path("d") + "/manifest.json"));
}

TEST_F(DatasetCli, StatsOfAMissingOrBrokenDatasetNameTheFile) {
  Result r = Run("dataset stats " + Path("nowhere"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("manifest.json"));
  fs::create_directories(Path("broken"));
  std::ofstream(Path("broken/manifest.json")) << "{\"format\": \"affordbench-dataset\"";
  r = Run("dataset stats " + Path("broken"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("invalid JSON"));
}

TEST_F(DatasetCli, TinyBuildThenStatsJsonHasIntegerCounts) {
  const std::string out = Path("tiny");
  Result r = Run("dataset build --out " + out + " --objects 2 --candidates 2 --seed 3 --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr("2 objects"));
  ASSERT_TRUE(fs::exists(out + "/manifest.json"));
  r = Run("dataset stats " + out + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  for (const char* key : {"objects", "categories", "affordances", "poses", "points_per_cloud"}) {
    ASSERT_TRUE(j.contains(key)) << key;
    EXPECT_TRUE(j[key].is_number_integer()) << key;
  }
  EXPECT_EQ(j["objects"], 2);
  EXPECT_EQ(j["categories"], 2);
  EXPECT_EQ(j["points_per_cloud"], 2048);
  EXPECT_GE(j["affordances"].get<int>(), 3);
  r = Run("dataset stats " + out);
  ASSERT_EQ(r.exit_code, 0);
  EXPECT_THAT(r.out, HasSubstr("success%"));
  EXPECT_EQ(Run("dataset build --help").exit_code, 0);
}

// A 30 x 40 x 60 mm box as OBJ (a stand-in for a scan) in the test's folder.
void WriteBoxObj(const std::string& path) {
  std::ofstream out(path);
  for (int i = 0; i < 8; ++i) {
    out << "v " << (i & 1 ? 0.015 : -0.015) << " " << (i & 2 ? 0.02 : -0.02) << " "
        << (i & 4 ? 0.03 : -0.03) << "\n";
  }
  out << "f 1 3 4\nf 1 4 2\nf 5 6 8\nf 5 8 7\nf 1 2 6\nf 1 6 5\n"
      << "f 3 7 8\nf 3 8 4\nf 1 5 7\nf 1 7 3\nf 2 4 8\nf 2 8 6\n";
}

TEST_F(DatasetCli, MeshesAreBuiltBesideProceduralObjectsAndLabelledApart) {
  fs::create_directories(Path("scans"));
  WriteBoxObj(Path("scans/box_1.obj"));
  const std::string out = Path("ds");
  Result r = Run("dataset build --out " + out + " --objects 1 --meshes " + Path("scans") +
                 " --candidates 4 --threads 1 --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr("2 objects (1 from meshes, 0 rotated copies, 0 partial views)"));
  const nlohmann::json manifest = nlohmann::json::parse(Slurp(out + "/manifest.json"));
  EXPECT_EQ(manifest["version"], 4);
  EXPECT_EQ(manifest["source"], "procedural+mesh");
  const nlohmann::json& mesh = manifest["objects"][1];
  EXPECT_EQ(mesh["id"], "mesh_box_1");
  EXPECT_EQ(mesh["category"], "box");
  EXPECT_EQ(mesh["origin"]["kind"], "mesh");
  EXPECT_EQ(mesh["origin"]["path"], Path("scans/box_1.obj"));
  EXPECT_EQ(manifest["objects"][0]["origin"]["kind"], "procedural");
  r = Run("dataset stats " + out + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json stats = nlohmann::json::parse(r.out);
  EXPECT_EQ(stats["origins"]["mesh"], 1);
  EXPECT_EQ(stats["origins"]["procedural"], 1);
  EXPECT_TRUE(stats["by_category"].contains("box"));

  // A list overrides the category; --objects 0 builds the meshes only.
  std::ofstream(Path("list.txt")) << "scans/box_1.obj category=crate\n";
  r = Run("dataset build --out " + Path("ds2") + " --objects 0 --meshes " + Path("list.txt") +
          " --candidates 2 --threads 1 --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(Slurp(Path("ds2/manifest.json")))["objects"][0]["category"],
            "crate");
  EXPECT_EQ(Run("dataset build --out " + Path("ds3") + " --objects 0").exit_code, 2);
  EXPECT_EQ(
      Run("dataset build --out " + Path("ds3") + " --meshes " + Path("scans") + " --mesh-up w")
          .exit_code,
      2);
  EXPECT_FALSE(fs::exists(Path("ds3")));

  // `dataset label`: a labelled cloud per mesh and a summary, for evaluation only.
  r = Run("dataset label --meshes " + Path("scans") + " --out " + Path("labels") + " --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr("box_1.obj: none"));
  const nlohmann::json labels = nlohmann::json::parse(Slurp(Path("labels/labels.json")));
  EXPECT_EQ(labels["format"], "affordbench-mesh-labels");
  ASSERT_EQ(labels["objects"].size(), 1u);
  EXPECT_EQ(labels["objects"][0]["rule"], "none");
  EXPECT_EQ(labels["objects"][0]["labels"], "box_1.ply");
  EXPECT_TRUE(fs::exists(Path("labels/box_1.ply")));
  EXPECT_EQ(Run("dataset label --help").exit_code, 0);
}

}  // namespace
}  // namespace affordbench
