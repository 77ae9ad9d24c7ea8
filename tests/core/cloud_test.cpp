#include "affordbench/core/cloud.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include "affordbench/core/error.h"

namespace affordbench {
namespace {

class CloudPlyTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("affordbench_cloud_test_" + std::to_string(getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  std::string Write(const std::string& name, const std::string& content) const {
    std::ofstream(Path(name), std::ios::binary) << content;
    return Path(name);
  }
  std::filesystem::path dir_;
};

LabelledCloud SmallCloud() {
  LabelledCloud cloud;
  for (int i = 0; i < 5; ++i) {
    cloud.points.emplace_back(0.01f * i, -0.02f * i, 0.5f + i);
    cloud.normals.emplace_back(0.0f, 0.0f, 1.0f);
  }
  cloud.affordances.push_back({"grasp", true, {1, 1, 0, 0, 0}, {1, 1, 0, 0, 0}});
  cloud.affordances.push_back({"wrap grasp", true, {0, 0, 1, 1, 0}, {0, 0, 1, 1, 0}});
  cloud.affordances.push_back({"cut", false, {0, 0, 0, 0, 1}, {1, 1, 0, 0, 0}});
  return cloud;
}

TEST_F(CloudPlyTest, BinaryRoundTripKeepsPointsNormalsTextsAndBothLabelSets) {
  const LabelledCloud cloud = SmallCloud();
  WriteCloudPly(Path("c.ply"), cloud);
  const LabelledCloud back = ReadCloudPly(Path("c.ply"));
  ASSERT_EQ(back.size(), 5u);
  ASSERT_EQ(back.normals.size(), 5u);
  for (size_t i = 0; i < 5; ++i) {
    EXPECT_EQ(back.points[i], cloud.points[i]);
    EXPECT_EQ(back.normals[i], cloud.normals[i]);
  }
  ASSERT_EQ(back.affordances.size(), 3u);
  for (size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(back.affordances[k].text, cloud.affordances[k].text);
    EXPECT_EQ(back.affordances[k].grasp_type, cloud.affordances[k].grasp_type);
    EXPECT_EQ(back.affordances[k].region, cloud.affordances[k].region);
    EXPECT_EQ(back.affordances[k].grasp_region, cloud.affordances[k].grasp_region);
  }
  EXPECT_EQ(back.FindAffordance("wrap grasp"), 1);
  EXPECT_EQ(back.FindAffordance("hold"), -1);
}

TEST_F(CloudPlyTest, HeaderIsStandardPlyWithSanitisedPropertyNames) {
  WriteCloudPly(Path("c.ply"), SmallCloud());
  std::ifstream in(Path("c.ply"), std::ios::binary);
  std::string header, line;
  while (std::getline(in, line) && line != "end_header") header += line + "\n";
  EXPECT_NE(header.find("format binary_little_endian 1.0"), std::string::npos);
  EXPECT_NE(header.find("element vertex 5"), std::string::npos);
  EXPECT_NE(header.find("property float nx"), std::string::npos);
  EXPECT_NE(header.find("property uchar wrap_grasp\n"), std::string::npos);
  EXPECT_NE(header.find("property uchar grasp_region_wrap_grasp\n"), std::string::npos);
  EXPECT_NE(header.find("comment affordance wrap_grasp grasp_region_wrap_grasp 1 wrap grasp"),
            std::string::npos);
}

TEST_F(CloudPlyTest, ReadsPlainAsciiXyzFromOtherTools) {
  const std::string path = Write("a.ply",
                                 "ply\nformat ascii 1.0\ncomment made by hand\n"
                                 "element vertex 3\nproperty double x\nproperty double y\n"
                                 "property double z\nelement face 0\n"
                                 "property list uchar int vertex_indices\nend_header\n"
                                 "0 0 0\n1 2 3\n-1.5 0.25 1e-3\n");
  const LabelledCloud cloud = ReadCloudPly(path);
  ASSERT_EQ(cloud.size(), 3u);
  EXPECT_TRUE(cloud.normals.empty());
  EXPECT_TRUE(cloud.affordances.empty());
  EXPECT_FLOAT_EQ(cloud.points[2].x(), -1.5f);
  EXPECT_FLOAT_EQ(cloud.points[2].z(), 0.001f);
}

TEST_F(CloudPlyTest, ReadsBinaryDoubleXyzWithAnUnnamedUcharLabel) {
  std::string content =
      "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty double x\n"
      "property double y\nproperty double z\nproperty uchar handle\nend_header\n";
  for (int v = 0; v < 2; ++v) {
    for (double c : {1.0 * v, 2.0 * v, 3.0 * v}) content.append(reinterpret_cast<char*>(&c), 8);
    content += static_cast<char>(v);
  }
  const LabelledCloud cloud = ReadCloudPly(Write("b.ply", content));
  ASSERT_EQ(cloud.size(), 2u);
  EXPECT_FLOAT_EQ(cloud.points[1].z(), 3.0f);
  ASSERT_EQ(cloud.affordances.size(), 1u);
  EXPECT_EQ(cloud.affordances[0].text, "handle");
  EXPECT_EQ(cloud.affordances[0].region, (std::vector<uint8_t>{0, 1}));
}

void ExpectInputError(const std::string& path, const std::string& fragment,
                      size_t max_points = 1000000) {
  try {
    ReadCloudPly(path, max_points);
    FAIL() << "expected InputError for " << path;
  } catch (const InputError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find(path), std::string::npos) << message;
    EXPECT_NE(message.find(fragment), std::string::npos) << message;
  }
}

TEST_F(CloudPlyTest, BadFilesThrowInputErrorNamingFileAndProblem) {
  ExpectInputError(Path("missing.ply"), "cannot open");
  ExpectInputError(Write("notply.ply", "hello\n"), "not a PLY file");
  ExpectInputError(Write("noend.ply", "ply\nformat ascii 1.0\nelement vertex 1\n"),
                   "missing end_header");
  ExpectInputError(Write("noz.ply",
                         "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                         "property float y\nend_header\n0 0\n"),
                   "missing property 'z'");
  ExpectInputError(Write("short.ply",
                         "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                         "property float y\nproperty float z\nend_header\n0 0 0\n"),
                   "truncated");
  ExpectInputError(Write("nan.ply",
                         "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                         "property float y\nproperty float z\nend_header\nnan 0 0\n"),
                   "non-finite");
  // Found by fuzzing: a double beyond float range passed the finite check and became Inf.
  ExpectInputError(Write("huge.ply",
                         "ply\nformat ascii 1.0\nelement vertex 1\nproperty double x\n"
                         "property double y\nproperty double z\nend_header\n1e300 0 0\n"),
                   "beyond float range");
  // Found by fuzzing: a header promising 900,000 ASCII vertices made the reader allocate
  // for all of them before it found the data missing.
  ExpectInputError(Write("promise.ply",
                         "ply\nformat ascii 1.0\nelement vertex 900000\nproperty float x\n"
                         "property float y\nproperty float z\nend_header\n0 0 0\n"),
                   "truncated: expected 900000 vertex lines");  // the check before allocating
  ExpectInputError(Write("label.ply",
                         "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                         "property float y\nproperty float z\nproperty uchar grasp\n"
                         "end_header\n0 0 0 7\n"),
                   "not 0 or 1");
  ExpectInputError(
      Write("type.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n"),
      "unknown property type");
  WriteCloudPly(Path("full.ply"), SmallCloud());
  std::string bytes;
  {
    std::ifstream in(Path("full.ply"), std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  ExpectInputError(Write("cut.ply", bytes.substr(0, bytes.size() - 10)), "truncated");
  ExpectInputError(Path("full.ply"), "at most 4 allowed", 4);
}

}  // namespace
}  // namespace affordbench
