// `affordbench dataset import-3dap` as a user runs it: a good pickle imports; hostile,
// truncated and malformed pickles exit 2 with one message, run nothing and write nothing.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <stdlib.h>
#include <sys/wait.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "cli/cli_fixtures.h"
#include "dataset/pickle_writer.h"

namespace affordbench {
namespace {

namespace fs = std::filesystem;
using namespace std::string_literals;
using testing::DumpPickle;
using ::testing::HasSubstr;
using testing::Py;

using clitest::Result;

class ImportCli : public ::testing::Test {
 protected:
  void SetUp() override {
    char pattern[] = "/tmp/affordbench-importcli-XXXXXX";
    dir_ = mkdtemp(pattern);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string Path(const std::string& name) const { return dir_ + "/" + name; }

  std::string Write(const std::string& name, const std::string& bytes) const {
    std::ofstream(Path(name), std::ios::binary) << bytes;
    return Path(name);
  }

  Result Run(const std::string& args) const {
    return clitest::RunShell(std::string(AFFORDBENCH_EXE) + " " + args, Path("cmd"));
  }

  // A hostile pickle must be refused before anything is created: no payload marker, no output.
  void ExpectRefused(const std::string& pkl, const std::string& global) {
    const Result r = Run("dataset import-3dap " + pkl + " --out " + Path("out") + " --quiet");
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_THAT(r.err, HasSubstr("affordbench: error: " + pkl));
    EXPECT_THAT(r.err, HasSubstr("refuses global '" + global + "'"));
    EXPECT_FALSE(fs::exists(Path("pwned"))) << "the payload ran";
    EXPECT_FALSE(fs::exists(Path("out")));
  }

  std::string dir_;
};

Py Entry(const std::string& id, double angle) {
  std::vector<float> points, grasp;
  for (int i = 0; i < 2048; ++i) {
    points.insert(points.end(), {0.0001f * i, 0.02f, 0.03f});
    grasp.push_back(i % 3 == 0 ? 1.f : 0.f);
  }
  const double c = std::cos(angle), s = std::sin(angle);
  const std::vector<double> X_OG = {c, -s, 0, 0.01, s, c, 0, 0.02, 0, 0, 1, 0.1, 0, 0, 0, 1};
  return Py::Dict({
      {Py::Str("shape_id"), Py::Str(id)},
      {Py::Str("semantic class"), Py::Str("Bottle")},
      {Py::Str("affordance"), Py::List({Py::Str("grasp")})},
      {Py::Str("full_shape"),
       Py::Dict({{Py::Str("coordinate"), Py::ArrayOf<float>("f4", {2048, 3}, points)},
                 {Py::Str("label"),
                  Py::Dict({{Py::Str("grasp"), Py::ArrayOf<float>("f4", {2048}, grasp)}})}})},
      {Py::Str("pose"),
       Py::Dict({{Py::Str("grasp"), Py::List({Py::ArrayOf<double>("f8", {4, 4}, X_OG)})}})},
  });
}

TEST_F(ImportCli, ThreeDapPickleImportsAndStatsReadIt) {
  const std::string pkl = Write("full_shape_release.pkl",
                                DumpPickle(Py::List({Entry("b1", 0.5), Entry("b2", 1.0)}), 4));
  const Result r = Run("dataset import-3dap " + pkl + " --out " + Path("ds") + " --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("imported 2 objects (1 categories, 1 affordances, 2 poses for "
                               "the robotiq-2f85, 2048 points per cloud)"));
  EXPECT_TRUE(fs::exists(Path("ds/manifest.json")));
  EXPECT_TRUE(fs::exists(Path("ds/objects/b1.ply")));
  EXPECT_TRUE(fs::exists(Path("ds/objects/b2.grasps.json")));

  const Result stats = Run("dataset stats " + Path("ds") + " --json");
  ASSERT_EQ(stats.exit_code, 0) << stats.err;
  EXPECT_THAT(stats.out, HasSubstr("\"objects\": 2"));
  EXPECT_THAT(stats.out, HasSubstr("\"points_per_cloud\": 2048"));
  EXPECT_THAT(stats.out, HasSubstr("\"gripper\": \"robotiq-2f85\""));

  // Kept for the Franka hand, the dataset is readable but neither trainable nor evaluated.
  const Result kept = Run("dataset import-3dap " + pkl + " --out " + Path("franka") +
                          " --keep-franka-poses --quiet");
  ASSERT_EQ(kept.exit_code, 0) << kept.err;
  EXPECT_THAT(kept.out, HasSubstr("poses for the franka-hand"));
  const Result evaluate = Run("evaluate --data " + Path("franka") + " --split all --poses 2");
  EXPECT_EQ(evaluate.exit_code, 2);
  EXPECT_THAT(evaluate.err, HasSubstr("manifest.json: gripper: the poses are for the franka-hand"));
}

TEST_F(ImportCli, OsSystemPayloadIsRefusedAndNeverRuns) {
  // pickle.loads() of this would run `touch <dir>/pwned` through os.system.
  ExpectRefused(Write("os_system.pkl", "cos\nsystem\n(S'touch " + Path("pwned") + "'\ntR."),
                "os.system");
  ExpectRefused(Write("posix_system.pkl", "cposix\nsystem\n(S'touch " + Path("pwned") + "'\ntR."),
                "posix.system");
}

TEST_F(ImportCli, BuiltinsEvalPayloadIsRefusedAndNeverRuns) {
  const std::string code = "open('" + Path("pwned") + "', 'w')";
  std::string bytes =
      "\x80\x04\x8c\x08"
      "builtins\x94\x8c\x04"
      "eval\x94\x93\x94\x8c"s;
  bytes += static_cast<char>(code.size());
  bytes += code + "\x94\x85\x94R\x94.";
  ExpectRefused(Write("eval.pkl", bytes), "builtins.eval");
}

TEST_F(ImportCli, SubprocessPopenPayloadIsRefusedAndNeverRuns) {
  // subprocess.Popen(['touch', '<dir>/pwned']) at protocol 2.
  const std::string target = Path("pwned");
  std::string bytes =
      "\x80\x02"
      "csubprocess\nPopen\nq\x00]q\x01(X\x05\x00\x00\x00touchq\x02X"s;
  for (int k = 0; k < 4; ++k) bytes += static_cast<char>((target.size() >> (8 * k)) & 0xFF);
  bytes += target +
           "q\x03"
           "e\x85q\x04Rq\x05."s;
  ExpectRefused(Write("popen.pkl", bytes), "subprocess.Popen");
}

TEST_F(ImportCli, PayloadHiddenInsideA3dapEntryIsRefused) {
  // A valid-looking first entry, then os.system inside the second one's shape_id.
  const std::string bytes = DumpPickle(Py::List({Entry("b1", 0.5)}), 2);
  // The one-item list ends "a."; before STOP, append os.system('touch ...') as a 2nd item.
  std::string hostile =
      bytes.substr(0, bytes.size() - 1) + "cos\nsystem\n(S'touch " + Path("pwned") + "'\ntRa.";
  ExpectRefused(Write("nested.pkl", hostile), "os.system");
}

TEST_F(ImportCli, TruncatedAndOversizedPicklesExit2) {
  const std::string full = DumpPickle(Py::List({Entry("b1", 0.5)}), 4);
  const std::string truncated = Write("truncated.pkl", full.substr(0, full.size() - 100));
  Result r = Run("dataset import-3dap " + truncated + " --out " + Path("out") + " --quiet");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("affordbench: error: " + truncated + ": byte "));
  EXPECT_FALSE(fs::exists(Path("out")));

  const std::string huge = Write("huge.pkl",
                                 "\x80\x04\x8d\xff\xff\xff\xff\xff\xff\xff\x7f"
                                 "abc."s);
  r = Run("dataset import-3dap " + huge + " --out " + Path("out") + " --quiet");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("declares 9223372036854775807 bytes of text but only 4 remain"));
  EXPECT_FALSE(fs::exists(Path("out")));
}

TEST_F(ImportCli, NonUnitRotationExits2NamingThePose) {
  Py entry = Entry("b1", 0.5);
  // Scale the rotation block of the first grasp pose by 2.
  Py& matrix = entry.dict[4].second.dict[0].second.items[0];
  double* m = reinterpret_cast<double*>(matrix.s.data());
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) m[4 * r + c] *= 2.0;
  }
  const std::string pkl = Write("scaled.pkl", DumpPickle(Py::List({entry}), 4));
  const Result r = Run("dataset import-3dap " + pkl + " --out " + Path("out") + " --quiet");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("[0] shape_id 'b1'.pose['grasp'][0]: rotation is not a proper "
                               "rotation matrix"));
  EXPECT_FALSE(fs::exists(Path("out")));
}

TEST_F(ImportCli, BadArgumentsExit2AndHelpExits0) {
  EXPECT_EQ(Run("dataset import-3dap").exit_code, 2);  // FILE and --out missing
  EXPECT_EQ(Run("dataset import-3dap " + Path("missing.pkl") + " --out " + Path("o")).exit_code, 2);
  const Result help = Run("dataset import-3dap --help");
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_THAT(help.out, HasSubstr("restricted unpickler"));
}

}  // namespace
}  // namespace affordbench
