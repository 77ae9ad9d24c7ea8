// Bad mesh files and options: every case is an InputError whose message names the file.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <iterator>
#include <limits>

#include "affordbench/core/error.h"
#include "affordbench/sim/object.h"
#include "mesh_fixtures.h"

namespace affordbench {
namespace {

using ::testing::HasSubstr;

class ObjectErrors : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = fixtures::MakeTempDir(); }
  void TearDown() override { fixtures::RemoveTree(dir_); }
  std::string Path(const std::string& name) const { return dir_ + "/" + name; }

  // Loads `path` expecting an InputError naming it and mentioning `needle`.
  void ExpectInputError(const std::string& path, const std::string& needle,
                        const ObjectLoadOptions& options = {}) {
    try {
      LoadObjectMesh(path, options);
      ADD_FAILURE() << "no error for " << path;
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), HasSubstr(path));
      EXPECT_THAT(e.what(), HasSubstr(needle)) << e.what();
    }
  }

  std::string Cube(const std::string& name) {
    return fixtures::WriteObj(Path(name), fixtures::Box({0.04, 0.04, 0.04}, {0, 0, 0}));
  }

  std::string dir_;
};

long PeakRssKb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss;
}

TEST_F(ObjectErrors, MissingFileIsNamed) {
  ExpectInputError(Path("no_such_mesh.obj"), "cannot open");
}

TEST_F(ObjectErrors, DirectoryIsNotAMesh) { ExpectInputError(dir_, "not a regular file"); }

TEST_F(ObjectErrors, UnreadableFileIsReported) {
  const std::string path = Cube("locked.obj");
  chmod(path.c_str(), 0);
  if (geteuid() != 0) {
    ExpectInputError(path, "cannot read");
    return;
  }
  // Root reads files whatever their mode (and CI runs as root), so the load runs in a child that
  // has dropped to the unprivileged uid 65534: the refusal a user meets.
  chmod(dir_.c_str(), 0755);  // the child must reach the file
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    int code = 3;
    if (setgid(65534) == 0 && setuid(65534) == 0) {
      try {
        LoadObjectMesh(path);
        code = 1;
      } catch (const InputError& e) {
        const std::string what = e.what();
        code = what.find(path) != std::string::npos && what.find("cannot read") != std::string::npos
                   ? 0
                   : 2;
      } catch (...) {
        code = 4;
      }
    }
    _exit(code);
  }
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0)
      << "1: loaded, 2: another message, 3: cannot drop to uid 65534, 4: another exception";
}

TEST_F(ObjectErrors, EmptyFileIsReported) {
  fixtures::WriteText(Path("empty.stl"), "");
  ExpectInputError(Path("empty.stl"), "empty");
}

TEST_F(ObjectErrors, BinaryGarbageIsRejectedWhateverTheExtension) {
  std::string garbage;
  uint32_t x = 12345;
  for (int i = 0; i < 4096; ++i) {
    x = x * 1664525u + 1013904223u;  // fixed LCG: deterministic bytes
    garbage.push_back(static_cast<char>(x >> 24));
  }
  for (const std::string name :
       {"junk.obj", "junk.stl", "junk.ply", "junk.glb", "junk.gltf", "junk.off", "junk.xyz"}) {
    fixtures::WriteText(Path(name), garbage);
    try {
      LoadObjectMesh(Path(name));
      ADD_FAILURE() << "garbage accepted as " << name;
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), HasSubstr(Path(name)));
    }
  }
}

TEST_F(ObjectErrors, UnsupportedFormatIsReported) {
  fixtures::WriteText(Path("notes.txt"), "just some words, not a mesh\n");
  ExpectInputError(Path("notes.txt"), "cannot read as a mesh");
}

TEST_F(ObjectErrors, FileWithoutFacesIsEmpty) {
  fixtures::WriteText(Path("points.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
  ExpectInputError(Path("points.obj"), "empty");
  fixtures::WriteText(Path("lines.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2\nl 2 3\n");
  ExpectInputError(Path("lines.obj"), "empty");
}

TEST_F(ObjectErrors, NonFiniteCoordinatesAreRejected) {
  TriangleMesh box = fixtures::Box({0.04, 0.04, 0.04}, {0, 0, 0});
  box.vertices[3].y() = std::numeric_limits<double>::quiet_NaN();
  ExpectInputError(fixtures::WriteObj(Path("nan.obj"), box), "not finite");
  ExpectInputError(fixtures::WritePly(Path("nan.ply"), box, false), "not finite");
  ExpectInputError(fixtures::WritePly(Path("nan_b.ply"), box, true), "not finite");
  ExpectInputError(fixtures::WriteBinaryStl(Path("nan.stl"), box), "not finite");
  box.vertices[3].y() = std::numeric_limits<double>::infinity();
  ExpectInputError(fixtures::WriteAsciiStl(Path("inf.stl"), box), "not finite");
}

TEST_F(ObjectErrors, ZeroAreaMeshIsRejected) {
  // Every triangle is collinear or has a repeated vertex.
  fixtures::WriteText(Path("flat.obj"),
                      "v 0 0 0\nv 0.01 0 0\nv 0.02 0 0\nv 0.03 0 0\nf 1 2 3\nf 2 3 4\nf 1 2 4\n");
  ExpectInputError(Path("flat.obj"), "zero area");
}

TEST_F(ObjectErrors, ZeroVolumeMeshIsRejectedForADensity) {
  // A single square sheet under one hull (no shell behind it) encloses nothing for a density
  // to fill (its default areal mass and shell hulls are tested in object_load_test).
  fixtures::WriteText(Path("sheet.obj"),
                      "v 0 0 0\nv 0.04 0 0\nv 0.04 0.04 0\nv 0 0.04 0\nf 1 2 3\nf 1 3 4\n");
  ObjectLoadOptions solid;
  solid.density_kg_m3 = 1000.0;
  solid.decomposition = "hull";
  ExpectInputError(Path("sheet.obj"), "no volume", solid);
}

TEST_F(ObjectErrors, HeaderPromisingTenMillionFacesDoesNotAllocateOrCrash) {
  const TriangleMesh box = fixtures::Box({0.04, 0.04, 0.04}, {0, 0, 0});
  const long rss_before_kb = PeakRssKb();
  ExpectInputError(fixtures::WritePly(Path("big_b.ply"), box, true, 10000000), "header");
  ExpectInputError(fixtures::WritePly(Path("big_a.ply"), box, false, 10000000), "header");
  ExpectInputError(fixtures::WriteBinaryStl(Path("big.stl"), box, 10000000), "10000000");
  std::ostringstream off;
  off << "OFF\n8 10000000 0\n";
  for (const auto& v : box.vertices) off << v.x() << " " << v.y() << " " << v.z() << "\n";
  for (const auto& t : box.triangles) off << "3 " << t[0] << " " << t[1] << " " << t[2] << "\n";
  fixtures::WriteText(Path("big.off"), off.str());
  ExpectInputError(Path("big.off"), "header");
  try {
    LoadObjectMesh(fixtures::WriteGlb(Path("big.glb"), {{"box", box}}, {}, 10000000));
    ADD_FAILURE() << "glb with 10^7 declared elements accepted";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr(Path("big.glb")));
  }
  // Ten million faces would take hundreds of MB in any representation.
  EXPECT_LT(PeakRssKb() - rss_before_kb, 100 * 1024);
}

TEST_F(ObjectErrors, AbsurdScaleIsRejected) {
  const std::string path = Cube("cube.obj");
  for (double scale : {0.0, -1.0, std::numeric_limits<double>::quiet_NaN(),
                       std::numeric_limits<double>::infinity()}) {
    ObjectLoadOptions options;
    options.scale = scale;
    ExpectInputError(path, "scale", options);
  }
  ObjectLoadOptions huge;
  huge.scale = 1e308;  // finite, but the object would be ~1e306 m across
  ExpectInputError(path, "m across", huge);
  huge.scale = 1e6;  // 40 km
  ExpectInputError(path, "m across", huge);
  ObjectLoadOptions tiny;
  tiny.scale = 1e-6;  // 40 nm
  ExpectInputError(path, "m across", tiny);
}

TEST_F(ObjectErrors, BadDensityAndUnknownDecompositionAreRejected) {
  const std::string path = Cube("cube.obj");
  ObjectLoadOptions density;
  density.density_kg_m3 = -150.0;
  ExpectInputError(path, "density", density);
  ObjectLoadOptions mode;
  mode.decomposition = "vhacd";
  ExpectInputError(path, "decomposition", mode);
  ObjectLoadOptions mass;
  mass.mass_kg = std::nan("");
  ExpectInputError(path, "mass_kg", mass);
  ObjectLoadOptions up;
  up.up = "sideways";
  ExpectInputError(path, "up", up);
}

// Truncated and bit-flipped versions of valid files: each either loads or is an InputError
// (never a crash, a hang or another exception type).
TEST_F(ObjectErrors, DamagedFilesLoadOrFailCleanly) {
  const TriangleMesh mesh = fixtures::Sphere(
      8, 8, [](double, double) { return 0.03; }, Eigen::Vector3d(0.01, 0, 0));
  const std::vector<std::string> originals = {fixtures::WriteObj(Path("s.obj"), mesh),
                                              fixtures::WriteAsciiStl(Path("s_a.stl"), mesh),
                                              fixtures::WriteBinaryStl(Path("s_b.stl"), mesh),
                                              fixtures::WritePly(Path("s_a.ply"), mesh, false),
                                              fixtures::WritePly(Path("s_b.ply"), mesh, true),
                                              fixtures::WriteGlb(Path("s.glb"), {{"s", mesh}}, {})};
  uint32_t state = 2024;
  auto next = [&state] {
    state = state * 1664525u + 1013904223u;
    return state >> 8;
  };
  int loaded = 0, rejected = 0;
  for (const std::string& original : originals) {
    std::ifstream in(original, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::string ext = original.substr(original.find_last_of('.'));
    for (int trial = 0; trial < 24; ++trial) {
      std::string damaged = bytes;
      if (trial % 3 == 0) {
        damaged.resize(next() % damaged.size());  // truncated
      } else {
        for (int flips = 0; flips < 1 + trial % 4; ++flips) {
          damaged[next() % damaged.size()] = static_cast<char>(next() & 0xff);
        }
      }
      const std::string path = Path("damaged" + std::to_string(trial) + ext);
      fixtures::WriteText(path, damaged);
      try {
        ObjectLoadOptions one_hull;       // the subject is the parser: a byte flip can make a spike
        one_hull.decomposition = "hull";  // that costs the decomposition seconds to follow
        const ObjectAsset a = LoadObjectMesh(path, one_hull);
        EXPECT_TRUE(std::isfinite(a.mass_kg) && a.mass_kg > 0) << path;
        ++loaded;
      } catch (const InputError& e) {
        EXPECT_THAT(e.what(), HasSubstr(path));
        EXPECT_LT(std::string(e.what()).size(), path.size() + 300);  // one readable line
        ++rejected;
      }
    }
  }
  EXPECT_GT(rejected, 0);
  EXPECT_EQ(loaded + rejected, 6 * 24);
}

TEST(ObjectFromPartsErrors, EmptyPartsAreRejectedByName) {
  try {
    ObjectFromParts("empty_mug", {TriangleMesh{}}, 150.0, false);
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("empty_mug"));
  }
  TriangleMesh bad = fixtures::Box({0.01, 0.01, 0.01}, {0, 0, 0});
  bad.triangles[0][1] = 99;  // no such vertex
  EXPECT_THROW(ObjectFromParts("bad_index", {bad}, 150.0, false), InputError);
}

}  // namespace
}  // namespace affordbench
