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

}  // namespace
}  // namespace affordbench
