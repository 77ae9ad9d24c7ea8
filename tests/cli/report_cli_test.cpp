// `affordbench report RESULTS.sqlite --out DIR` on the results store of the shared tiny run
// (1 mug, queries `grasp` and `grip` -> grasp, 3 poses each, tiny model; cli_fixtures.h).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli/cli_fixtures.h"

namespace affordbench {
namespace {

using clitest::Result;
using clitest::RunAffordbench;
using clitest::Slurp;
using nlohmann::json;
using ::testing::HasSubstr;
using ::testing::StartsWith;

class ReportCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { world_ = &clitest::SharedTinyWorld(); }

  void SetUp() override {
    ASSERT_TRUE(world_->ok) << world_->error;
    dir_ = clitest::MakeTempDir("reportcli");
    // A private copy of the store, so that "unchanged" is checked on a file only this test uses.
    store_ = Path("results.sqlite");
    clitest::fs::copy_file(world_->store, store_);
  }
  void TearDown() override { clitest::fs::remove_all(dir_); }

  std::string Path(const std::string& name) const { return dir_ + "/" + name; }
  Result Report(std::vector<std::string> args) const {
    args.insert(args.begin(), {"report", store_});
    return RunAffordbench(args, dir_ + "/capture");
  }

  static bool IsRateOrNull(const json& v) {
    return v.is_null() || (v.is_number() && v.get<double>() >= 0.0 && v.get<double>() <= 1.0);
  }

  static const clitest::TinyWorld* world_;
  std::string dir_, store_;
};

const clitest::TinyWorld* ReportCli::world_ = nullptr;

TEST_F(ReportCli, WritesFourFilesWithARowPerAffordance) {
  const uint64_t before = clitest::FileChecksum(store_);
  const Result r = Report({"--out", Path("report")});
  ASSERT_EQ(r.exit_code, 0) << r.Describe();
  EXPECT_THAT(r.out, HasSubstr("report: run 'tiny': 6 trials, 2 affordances, 1 categories"));
  EXPECT_EQ(clitest::FileChecksum(store_), before) << "a report must not change the store";

  const json j = json::parse(Slurp(Path("report/report.json")));
  EXPECT_EQ(j["format"], "affordbench-report");
  EXPECT_EQ(j["version"], 3);
  for (const char* key : {"miou_texts", "miou_pairs"}) {
    EXPECT_TRUE(IsRateOrNull(j["affordance_metrics"][key])) << key;
  }
  EXPECT_EQ(j["run"]["name"], "tiny");
  ASSERT_TRUE(j["affordances"].is_array());
  std::vector<std::string> texts;
  for (const json& a : j["affordances"]) {
    texts.push_back(a["text"]);
    SCOPED_TRACE(texts.back());
    EXPECT_EQ(a["trials"], 3);
    for (const char* key :
         {"success_rate", "consistent_success_rate", "contact_in_pred", "contact_in_gt"}) {
      ASSERT_TRUE(a.contains(key)) << key;
      EXPECT_TRUE(IsRateOrNull(a[key])) << key << " = " << a[key];
    }
    // Both are defined once there are trials; consistent success implies success.
    ASSERT_TRUE(a["success_rate"].is_number());
    EXPECT_LE(a["consistent_success_rate"].get<double>(), a["success_rate"].get<double>());
    // Contact shares are defined exactly when some trial touched the object.
    EXPECT_EQ(a["contact_in_gt"].is_null(), a["trials_with_contacts"].get<int>() == 0);
  }
  EXPECT_THAT(texts, ::testing::UnorderedElementsAre("grasp", "grip"));

  const std::vector<std::string> csv = clitest::Lines(Slurp(Path("report/trials.csv")));
  ASSERT_EQ(csv.size(), 1u + 6u);  // header + one row per trial
  EXPECT_THAT(csv[0], StartsWith("run,object_id,category,affordance,"));

  const std::string md = Slurp(Path("report/summary.md"));
  EXPECT_THAT(md, HasSubstr("grasp"));
  EXPECT_THAT(md, HasSubstr("grip"));

  // (html is ~100 KB: test with find() so a failure does not print all of it.)
  const std::string html = Slurp(Path("report/report.html"));
  EXPECT_EQ(html.rfind("<!DOCTYPE html>", 0), 0u);
  for (const std::string& text : texts) {
    EXPECT_NE(html.find("<tr><td class='name'>" + text + "</td>"), std::string::npos) << text;
  }
  EXPECT_NE(html.find("src='data:image/png;base64,"), std::string::npos);  // inline pictures
  for (const char* remote : {"src='http", "href='http", "src=\"http", "href=\"http"}) {
    EXPECT_EQ(html.find(remote), std::string::npos) << "self-contained, but has " << remote;
  }
}

TEST_F(ReportCli, TwoReportsOfOneStoreAreByteIdentical) {
  ASSERT_EQ(Report({"--out", Path("a"), "--no-pictures"}).exit_code, 0);
  ASSERT_EQ(Report({"--out", Path("b"), "--no-pictures"}).exit_code, 0);
  for (const char* file : {"report.json", "trials.csv", "summary.md", "report.html"}) {
    EXPECT_EQ(Slurp(Path("a/") + file), Slurp(Path("b/") + file)) << file;
  }
}

// Read-only output folders, as root (chmod does not stop root): procfs refuses to create
// anything whoever asks, and a regular file where a folder is expected fails with ENOTDIR.
TEST_F(ReportCli, ReadOnlyOutputFolderExitsTwoAndWritesNothing) {
  clitest::WriteBytes(Path("a_file"), "not a folder\n");
  const auto before = clitest::Snapshot(dir_);
  for (const std::string& out :
       {std::string("/proc/affordbench-report"), Path("a_file/report"), Path("a_file")}) {
    SCOPED_TRACE(out);
    const Result r = Report({"--out", out, "--no-pictures"});
    EXPECT_EQ(r.exit_code, 2) << r.Describe();
    ASSERT_EQ(r.ErrorLines().size(), 1u) << r.Describe();
    EXPECT_THAT(r.ErrorLines()[0], StartsWith("affordbench: error: " + out));
    EXPECT_FALSE(clitest::fs::exists(out + "/report.json"));
    EXPECT_EQ(clitest::Snapshot(dir_), before) << "something was written or the store changed";
  }
}

// (A full disk while the report is written is the catalogue's report_DiskFull case,
// tests/cli/bad_inputs_test.cpp.)

TEST_F(ReportCli, UnknownRunIsRefusedNamingTheStore) {
  const Result r = Report({"--out", Path("report"), "--run", "nope"});
  EXPECT_EQ(r.exit_code, 2) << r.Describe();
  ASSERT_EQ(r.ErrorLines().size(), 1u) << r.Describe();
  EXPECT_THAT(r.ErrorLines()[0], StartsWith("affordbench: error: " + store_));
  EXPECT_THAT(r.ErrorLines()[0], HasSubstr("tiny"));  // lists the runs it has
  EXPECT_FALSE(clitest::fs::exists(Path("report/report.json")));
}

}  // namespace
}  // namespace affordbench
