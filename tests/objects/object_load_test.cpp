// LoadObjectMesh and ObjectFromParts: formats, mass properties, collision parts, frames.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>

#include "affordbench/core/error.h"
#include "affordbench/sim/object.h"
#include "mesh_fixtures.h"

namespace affordbench {
namespace {

using fixtures::Box;
using fixtures::NamedPart;

class ObjectLoad : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = fixtures::MakeTempDir(); }
  void TearDown() override { fixtures::RemoveTree(dir_); }
  std::string Path(const std::string& name) const { return dir_ + "/" + name; }
  std::string dir_;
};

// A 40 mm cube: by default 3 kg/m^2 over its 9600 mm^2 of surface, 28.8 g; a solid of
// 150 kg/m^3, 9.6 g.
constexpr double kCube = 0.040;
constexpr double kCubeVolume = kCube * kCube * kCube;
constexpr double kCubeMass = 150.0 * kCubeVolume;
constexpr double kCubeArealMass = kDefaultArealDensity_kg_m2 * 6 * kCube * kCube;

void ExpectCubeAt(const ObjectAsset& a, const Eigen::Vector3d& centre) {
  EXPECT_NEAR(a.volume_m3, kCubeVolume, 1e-6 * kCubeVolume);
  EXPECT_NEAR(a.mass_kg, kCubeArealMass, 1e-7 * kCubeArealMass);
  EXPECT_EQ(a.mass_model, "areal");
  EXPECT_NEAR((a.p_OCm - centre).norm(), 0.0, 1e-7);
  EXPECT_EQ(a.volume_method, "surface");
  ASSERT_EQ(a.parts.size(), 1u);
  EXPECT_EQ(a.parts[0].hull_vertices.size(), 8u);
  EXPECT_EQ(a.mesh.triangles.size(), 12u);
  EXPECT_EQ(a.mesh.vertices.size(), 8u);
  EXPECT_NEAR(a.collision_margin_m, 0.001, 1e-12);
}

TEST_F(ObjectLoad, ObjCubeHasVolumeMassAndCentre) {
  const Eigen::Vector3d c(0.01, -0.02, 0.03);
  ExpectCubeAt(LoadObjectMesh(fixtures::WriteObj(Path("cube.obj"), Box({kCube, kCube, kCube}, c))),
               c);
}

TEST_F(ObjectLoad, AsciiStlCubeLoads) {
  const Eigen::Vector3d c(0, 0, 0.02);
  ExpectCubeAt(
      LoadObjectMesh(fixtures::WriteAsciiStl(Path("cube.stl"), Box({kCube, kCube, kCube}, c))), c);
}

TEST_F(ObjectLoad, BinaryStlCubeLoads) {
  const Eigen::Vector3d c(0, 0, 0.02);
  ExpectCubeAt(
      LoadObjectMesh(fixtures::WriteBinaryStl(Path("cube.stl"), Box({kCube, kCube, kCube}, c))), c);
}

TEST_F(ObjectLoad, AsciiAndBinaryPlyCubesLoad) {
  const Eigen::Vector3d c(0.1, 0, 0);
  const TriangleMesh box = Box({kCube, kCube, kCube}, c);
  ExpectCubeAt(LoadObjectMesh(fixtures::WritePly(Path("a.ply"), box, false)), c);
  ExpectCubeAt(LoadObjectMesh(fixtures::WritePly(Path("b.ply"), box, true)), c);
}

TEST_F(ObjectLoad, GlbCubeLoadsWithNodeTranslationApplied) {
  const TriangleMesh box = Box({kCube, kCube, kCube}, Eigen::Vector3d::Zero());
  const Eigen::Vector3d t(0.05, 0.0, -0.01);
  ExpectCubeAt(LoadObjectMesh(fixtures::WriteGlb(Path("cube.glb"), {{"cube", box}}, {t})), t);
}

TEST_F(ObjectLoad, TextGltfWithEmbeddedBufferLoads) {
  const TriangleMesh box = Box({kCube, kCube, kCube}, Eigen::Vector3d::Zero());
  const Eigen::Vector3d t(0.0, 0.02, 0.0);
  ExpectCubeAt(LoadObjectMesh(fixtures::WriteGlb(Path("cube.gltf"), {{"cube", box}}, {t}, 0, true)),
               t);
}

TEST_F(ObjectLoad, GlbNodesBecomePartsInTheSceneFrame) {
  const TriangleMesh box = Box({0.02, 0.02, 0.02}, Eigen::Vector3d::Zero());
  const ObjectAsset a = LoadObjectMesh(fixtures::WriteGlb(
      Path("two.glb"), {{"left", box}, {"right", box}}, {{-0.03, 0, 0}, {0.03, 0, 0}}));
  ASSERT_EQ(a.parts.size(), 2u);
  EXPECT_EQ(a.part_names[0], "left");
  EXPECT_NEAR(a.bounds_O.min().x(), -0.04, 1e-7);
  EXPECT_NEAR(a.bounds_O.max().x(), 0.04, 1e-7);
  EXPECT_NEAR(a.p_OCm.norm(), 0.0, 1e-7);
}

TEST_F(ObjectLoad, ObjBlockWithTwoMaterialsIsStillOnePart) {
  const TriangleMesh box = Box({kCube, kCube, kCube}, Eigen::Vector3d::Zero());
  std::ostringstream obj;
  obj << "mtllib none.mtl\no box\n";
  for (const auto& v : box.vertices) obj << "v " << v.x() << " " << v.y() << " " << v.z() << "\n";
  for (size_t f = 0; f < box.triangles.size(); ++f) {
    if (f == 0) obj << "usemtl red\n";
    if (f == 6) obj << "usemtl blue\n";
    const auto& t = box.triangles[f];
    obj << "f " << t[0] + 1 << " " << t[1] + 1 << " " << t[2] + 1 << "\n";
  }
  fixtures::WriteText(Path("two_mtl.obj"), obj.str());
  ExpectCubeAt(LoadObjectMesh(Path("two_mtl.obj")), Eigen::Vector3d::Zero());
}

TEST_F(ObjectLoad, ScaleMultipliesCoordinatesAndMassGoesWithVolume) {
  // A 40-unit cube in millimetres, loaded with scale 0.001.
  const Eigen::Vector3d c_mm(10, 20, 30);
  ObjectLoadOptions options;
  options.scale = 0.001;
  options.density_kg_m3 = 300.0;
  const ObjectAsset a =
      LoadObjectMesh(fixtures::WriteObj(Path("mm.obj"), Box({40, 40, 40}, c_mm)), options);
  EXPECT_NEAR(a.volume_m3, kCubeVolume, 1e-6 * kCubeVolume);
  EXPECT_NEAR(a.mass_kg, 2 * kCubeMass, 1e-8);
  EXPECT_DOUBLE_EQ(a.density_kg_m3, 300.0);
  EXPECT_NEAR((a.p_OCm - 0.001 * c_mm).norm(), 0.0, 1e-9);
  EXPECT_NEAR(a.bounds_O.max().z(), 0.050, 1e-9);
  EXPECT_DOUBLE_EQ(a.scale, 0.001);
}

TEST_F(ObjectLoad, SolidBoxInertiaMatchesAnalytic) {
  const double x = 0.02, y = 0.04, z = 0.10;
  ObjectLoadOptions solid;
  solid.density_kg_m3 = 150.0;
  const ObjectAsset a = LoadObjectMesh(
      fixtures::WriteObj(Path("bar.obj"), Box({x, y, z}, Eigen::Vector3d(0.3, 0.2, 0.1))), solid);
  EXPECT_EQ(a.mass_model, "density");
  const double m = 150.0 * x * y * z;
  // assimp reads coordinates in single precision: ~1e-7 relative.
  EXPECT_NEAR(a.mass_kg, m, 1e-6 * m);
  EXPECT_NEAR(a.I_Cm_O(0, 0), m / 12 * (y * y + z * z), 1e-6 * a.I_Cm_O(0, 0));
  EXPECT_NEAR(a.I_Cm_O(1, 1), m / 12 * (x * x + z * z), 1e-6 * a.I_Cm_O(1, 1));
  EXPECT_NEAR(a.I_Cm_O(2, 2), m / 12 * (x * x + y * y), 1e-6 * a.I_Cm_O(2, 2));
  EXPECT_NEAR(a.I_Cm_O(0, 1), 0.0, 1e-12);
  EXPECT_NEAR(a.I_Cm_O(0, 2), 0.0, 1e-12);
  EXPECT_NEAR(a.I_Cm_O(1, 2), 0.0, 1e-12);
}

TEST_F(ObjectLoad, DefaultMassIsAShellOverTheSurfaceWithShellInertia) {
  // A hollow cube of side a and mass m: I = 5/18 m a^2 about each axis through its centre.
  const Eigen::Vector3d c(0.1, 0.0, 0.05);
  const ObjectAsset a =
      LoadObjectMesh(fixtures::WriteObj(Path("cube.obj"), Box({kCube, kCube, kCube}, c)));
  EXPECT_NEAR(a.mass_kg, kCubeArealMass, 1e-7 * kCubeArealMass);
  EXPECT_NEAR((a.p_OCm - c).norm(), 0.0, 1e-7);
  const double I = 5.0 / 18.0 * kCubeArealMass * kCube * kCube;
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(a.I_Cm_O(k, k), I, 1e-6 * I);
  EXPECT_NEAR(a.I_Cm_O(0, 1), 0.0, 1e-12);
  EXPECT_NEAR(a.density_kg_m3, kCubeArealMass / kCubeVolume, 1e-3);  // effective
}

TEST_F(ObjectLoad, GivenMassScalesTheDistributionOfEitherModel) {
  const std::string path =
      fixtures::WriteObj(Path("cube.obj"), Box({kCube, kCube, kCube}, Eigen::Vector3d::Zero()));
  const ObjectAsset areal = LoadObjectMesh(path);
  ObjectLoadOptions given;
  given.mass_kg = 0.250;
  const ObjectAsset a = LoadObjectMesh(path, given);
  EXPECT_DOUBLE_EQ(a.mass_kg, 0.250);
  EXPECT_EQ(a.mass_model, "areal, mass_kg");
  EXPECT_NEAR((a.I_Cm_O - areal.I_Cm_O * (0.250 / areal.mass_kg)).norm(), 0.0,
              1e-12 * a.I_Cm_O.norm());
  given.density_kg_m3 = 150.0;  // the mass still wins; the distribution is the solid's
  const ObjectAsset b = LoadObjectMesh(path, given);
  EXPECT_DOUBLE_EQ(b.mass_kg, 0.250);
  EXPECT_EQ(b.mass_model, "density, mass_kg");
  const double I_solid = 0.250 * kCube * kCube / 6.0;
  EXPECT_NEAR(b.I_Cm_O(2, 2), I_solid, 1e-6 * I_solid);
  EXPECT_NEAR(b.density_kg_m3, 0.250 / kCubeVolume, 1e-3);
}

TEST_F(ObjectLoad, ShiftedOriginIsPreservedInO) {
  // The object sits 0.5 m from the file's origin: O is not re-centred.
  const Eigen::Vector3d c(0.5, -0.25, 0.125);
  const ObjectAsset a =
      LoadObjectMesh(fixtures::WriteObj(Path("far.obj"), Box({kCube, kCube, kCube}, c)));
  EXPECT_NEAR((a.p_OCm - c).norm(), 0.0, 1e-7);
  EXPECT_NEAR((a.bounds_O.center() - c).norm(), 0.0, 1e-7);  // float coordinates
  for (const auto& v : a.parts[0].hull_vertices) {
    EXPECT_NEAR((v - c).cwiseAbs().maxCoeff(), kCube / 2, 1e-7);
  }
}

TEST_F(ObjectLoad, InsideOutMeshIsReorientedWithPositiveVolume) {
  TriangleMesh box = Box({kCube, kCube, kCube}, Eigen::Vector3d::Zero());
  for (auto& t : box.triangles) std::swap(t[1], t[2]);
  box.triangles[3] = Eigen::Vector3i(box.triangles[3][0], box.triangles[3][2],
                                     box.triangles[3][1]);  // one face the other way round
  const ObjectAsset a = LoadObjectMesh(fixtures::WriteObj(Path("inv.obj"), box));
  EXPECT_NEAR(a.volume_m3, kCubeVolume, 1e-6 * kCubeVolume);
  // Triangles now face outwards: the first one's normal points away from the centre.
  const auto& t = a.mesh.triangles[0];
  const Eigen::Vector3d n = (a.mesh.vertices[t[1]] - a.mesh.vertices[t[0]])
                                .cross(a.mesh.vertices[t[2]] - a.mesh.vertices[t[0]]);
  EXPECT_GT(n.dot(a.mesh.vertices[t[0]]), 0.0);
}

TEST_F(ObjectLoad, MultiPartObjGetsOneHullPerObjectBlock) {
  const std::vector<NamedPart> parts = {
      {"body", Box({0.06, 0.06, 0.10}, Eigen::Vector3d(0, 0, 0.05))},
      {"handle", Box({0.02, 0.01, 0.06}, Eigen::Vector3d(0.045, 0, 0.05))},
      {"lid", Box({0.07, 0.07, 0.01}, Eigen::Vector3d(0, 0, 0.105))}};
  for (const std::string keyword : {"o", "g"}) {
    const ObjectAsset a = LoadObjectMesh(fixtures::WriteObj(Path("mug.obj"), parts, keyword));
    ASSERT_EQ(a.parts.size(), 3u) << keyword;
    ASSERT_EQ(a.part_names.size(), 3u) << keyword;
    EXPECT_EQ(a.part_names[1], "handle") << keyword;
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(a.parts[i].source_part, i);
      EXPECT_EQ(a.parts[i].hull_vertices.size(), 8u);
    }
    const double v = 0.06 * 0.06 * 0.10 + 0.02 * 0.01 * 0.06 + 0.07 * 0.07 * 0.01;
    EXPECT_NEAR(a.volume_m3, v, 1e-6 * v) << keyword;
    EXPECT_EQ(a.triangle_part.size(), a.mesh.triangles.size());
    EXPECT_EQ(a.triangle_part.back(), 2);
  }
}

TEST_F(ObjectLoad, ConcaveLShapeIsDecomposedIntoHullsCoveringItsVolume) {
  const double s = 0.04;
  const ObjectAsset a = LoadObjectMesh(fixtures::WriteObj(Path("l.obj"), fixtures::LShape(s)));
  EXPECT_NEAR(a.volume_m3, 3 * s * s * s, 1e-6 * s * s * s);
  EXPECT_NEAR(a.hull_volume_m3, 3.5 * s * s * s, 1e-6 * s * s * s);
  // The cut falls on the reflex edge: a 2s x s bar and an s x s block, no overlap.
  EXPECT_EQ(a.parts.size(), 2u);
  // The hulls' union is the L, not its hull (3.5 s^3).
  EXPECT_NEAR(a.collision_volume_m3 / a.volume_m3, 1.0, 0.02);
  for (const auto& p : a.parts) EXPECT_LE(p.hull_vertices.size(), 64u);
}

TEST_F(ObjectLoad, ConcaveUShapeGetsAtLeastThreeHullsCoveringItsVolume) {
  const double w = 0.02, h = 0.03;
  const ObjectAsset a =
      LoadObjectMesh(fixtures::WritePly(Path("u.ply"), fixtures::UShape(w, h), true));
  EXPECT_NEAR(a.volume_m3, 5 * w * w * h, 1e-6 * a.volume_m3);
  EXPECT_NEAR(a.hull_volume_m3, 6 * w * w * h, 1e-6 * a.volume_m3);
  EXPECT_GE(a.parts.size(), 3u);  // a U is not the union of two convex sets
  EXPECT_LE(a.parts.size(), 32u);
  EXPECT_NEAR(a.collision_volume_m3 / a.volume_m3, 1.0, 0.03);
}

TEST_F(ObjectLoad, CurvedConcaveScanIsDecomposedWithinTheCaps) {
  const TriangleMesh banana = fixtures::Banana();
  ASSERT_GE(banana.triangles.size(), 16000u);
  const std::string path = fixtures::WritePly(Path("banana.ply"), banana, true);
  const ObjectAsset a = LoadObjectMesh(path);
  EXPECT_GT(a.hull_volume_m3 / a.volume_m3, 1.25);  // clearly concave
  EXPECT_GE(a.parts.size(), 3u);
  EXPECT_LT(a.collision_volume_m3 / a.volume_m3, 1.15);  // far closer than its hull
  for (const auto& p : a.parts) EXPECT_LE(p.hull_vertices.size(), 64u);

  ObjectLoadOptions capped;
  capped.max_hulls = 3;
  capped.max_hull_vertices = 16;
  const ObjectAsset c = LoadObjectMesh(path, capped);
  EXPECT_LE(c.parts.size(), 3u);
  EXPECT_GE(c.parts.size(), 2u);
  for (const auto& p : c.parts) EXPECT_LE(p.hull_vertices.size(), 16u);
  EXPECT_DOUBLE_EQ(c.volume_m3, a.volume_m3);  // mass properties do not depend on hulls
}

TEST_F(ObjectLoad, LoadingIsDeterministic) {
  const std::string path = fixtures::WriteObj(Path("u.obj"), fixtures::UShape(0.02, 0.03));
  const ObjectAsset a = LoadObjectMesh(path), b = LoadObjectMesh(path);
  ASSERT_EQ(a.parts.size(), b.parts.size());
  for (size_t i = 0; i < a.parts.size(); ++i) {
    ASSERT_EQ(a.parts[i].hull_vertices.size(), b.parts[i].hull_vertices.size());
    for (size_t k = 0; k < a.parts[i].hull_vertices.size(); ++k) {
      EXPECT_EQ(a.parts[i].hull_vertices[k], b.parts[i].hull_vertices[k]);
    }
  }
  EXPECT_EQ(a.I_Cm_O, b.I_Cm_O);
}

TEST_F(ObjectLoad, HullModeGivesOneHullForAConcaveShape) {
  ObjectLoadOptions options;
  options.decomposition = "hull";
  const ObjectAsset a =
      LoadObjectMesh(fixtures::WriteObj(Path("l.obj"), fixtures::LShape(0.04)), options);
  EXPECT_EQ(a.parts.size(), 1u);
  EXPECT_NEAR(a.collision_volume_m3, a.hull_volume_m3, 1e-9);
}

TEST_F(ObjectLoad, ConvexMeshGetsOneCappedHullWhileThatFitsAndMoreWhenNot) {
  // 64 vertices of a 15 mm sphere stay within 0.8 mm of its surface: one hull. Of a 50 mm
  // sphere they would not (the chords sag ~1.2 mm), so it is cut until each piece fits.
  const double pi = std::acos(-1.0);
  for (const double r : {0.015, 0.05}) {
    const TriangleMesh sphere = fixtures::Sphere(
        40, 40, [r](double, double) { return r; }, Eigen::Vector3d::Zero());
    const ObjectAsset a = LoadObjectMesh(fixtures::WriteObj(Path("ball.obj"), sphere));
    if (r == 0.015) {
      ASSERT_EQ(a.parts.size(), 1u);
      EXPECT_EQ(a.parts[0].hull_vertices.size(), 64u);
    } else {
      EXPECT_GT(a.parts.size(), 1u);
      EXPECT_LT(a.parts.size(), 40u);
    }
    for (const auto& p : a.parts) EXPECT_LE(p.hull_vertices.size(), 64u);
    EXPECT_NEAR(a.volume_m3, 4.0 / 3.0 * pi * r * r * r, 0.01 * a.volume_m3);
    // The hulls lie inside the sphere (an inner approximation) and fill it.
    EXPECT_LE(a.collision_volume_m3, a.volume_m3 * (1 + 1e-9));
    EXPECT_GT(a.collision_volume_m3, 0.9 * a.volume_m3);
  }
}

TEST_F(ObjectLoad, ScannedLikeBlobLoadsWithSaneProperties) {
  const Eigen::Vector3d centre(0.21, -0.13, 0.07);  // origin far from the object
  const TriangleMesh clean = fixtures::ScannedBlob(centre, false);
  const TriangleMesh scan = fixtures::ScannedBlob(centre, true);
  ASSERT_GE(scan.triangles.size(), 16000u);
  // The subject is mass properties and clean-up: one hull keeps the test fast (the noise, up
  // to 1.3 mm, takes hundreds of hulls to follow; the coverage tests cover that).
  ObjectLoadOptions options;
  options.decomposition = "hull";
  options.density_kg_m3 = 150.0;
  const ObjectAsset reference =
      LoadObjectMesh(fixtures::WriteObj(Path("clean.obj"), clean), options);
  for (const std::string& path : {fixtures::WriteObj(Path("scan.obj"), scan),
                                  fixtures::WritePly(Path("scan.ply"), scan, true)}) {
    const ObjectAsset a = LoadObjectMesh(path, options);
    EXPECT_NEAR(a.volume_m3 / reference.volume_m3, 1.0, 0.01) << path;
    EXPECT_NEAR((a.p_OCm - reference.p_OCm).norm(), 0.0, 0.001) << path;
    EXPECT_NEAR((a.p_OCm - centre).norm(), 0.0, 0.01) << path;
    EXPECT_GT(a.mass_kg, 0.05);  // ~ 4/3 pi 60 45 45 mm^3 * 150 = 0.076 kg, minus dents
    EXPECT_LT(a.mass_kg, 0.08);
    ASSERT_EQ(a.parts.size(), 1u);
    for (const auto& p : a.parts) EXPECT_LE(p.hull_vertices.size(), 64u);
    EXPECT_LT(a.mesh.triangles.size(), scan.triangles.size());  // defects removed
    // Inertia: symmetric positive definite, largest about the short axes (elongated in x).
    EXPECT_NEAR((a.I_Cm_O - a.I_Cm_O.transpose()).norm(), 0.0, 1e-12);
    EXPECT_GT(a.I_Cm_O(1, 1), a.I_Cm_O(0, 0));
  }
}

TEST_F(ObjectLoad, ScanWithAFewMissingFacesKeepsItsSurfaceVolume) {
  const Eigen::Vector3d centre(0.0, 0.0, 0.05);
  const TriangleMesh clean = fixtures::ScannedBlob(centre, false);
  TriangleMesh holed = clean;
  holed.triangles.erase(holed.triangles.begin() + 5000, holed.triangles.begin() + 1003 * 5);
  ObjectLoadOptions one_hull;  // the subject is the volume (see above)
  one_hull.decomposition = "hull";
  const ObjectAsset reference = LoadObjectMesh(fixtures::WriteObj(Path("c.obj"), clean), one_hull);
  const ObjectAsset a = LoadObjectMesh(fixtures::WritePly(Path("h.ply"), holed, true), one_hull);
  EXPECT_EQ(a.volume_method, "surface");
  EXPECT_NEAR(a.volume_m3 / reference.volume_m3, 1.0, 0.01);
}

TEST_F(ObjectLoad, OpenScanIsAShellNotASolid) {
  // A 20 mm ball scanned standing on a table: everything below 7 mm above its lowest point
  // is missing. Its hulls are a shell behind the surface (the inside stays empty) and its
  // mass is the areal default over the surface that is there.
  TriangleMesh open = fixtures::Sphere(
      24, 24, [](double, double) { return 0.02; }, Eigen::Vector3d(0, 0, 0.02));
  std::vector<Eigen::Vector3i> kept;
  for (const auto& t : open.triangles) {
    if (open.vertices[t[0]].z() > 0.007 || open.vertices[t[1]].z() > 0.007 ||
        open.vertices[t[2]].z() > 0.007) {
      kept.push_back(t);
    }
  }
  open.triangles = kept;
  const ObjectAsset a = LoadObjectMesh(fixtures::WriteObj(Path("open.obj"), open));
  EXPECT_EQ(a.volume_method, "hulls");
  EXPECT_GT(a.boundary_edges, 20);
  EXPECT_GT(a.parts.size(), 1u);
  const double pi = std::acos(-1.0);
  const double ball = 4.0 / 3.0 * pi * 0.02 * 0.02 * 0.02;
  EXPECT_LT(a.collision_volume_m3, 0.35 * ball);  // a 1.5 mm shell (~0.2 of it), not the ball
  EXPECT_NEAR(a.shell_thickness_m, 0.0015, 1e-12);
  EXPECT_NEAR(a.mass_kg, kDefaultArealDensity_kg_m2 * a.surface_area_m2, 1e-12);
  EXPECT_EQ(a.mass_model, "areal");
}

TEST_F(ObjectLoad, FlatSheetLoadsAsAShell) {
  fixtures::WriteText(Path("sheet.obj"),
                      "v 0 0 0\nv 0.04 0 0\nv 0.04 0.04 0\nv 0 0.04 0\nf 1 2 3\nf 1 3 4\n");
  const ObjectAsset a = LoadObjectMesh(Path("sheet.obj"));
  ASSERT_EQ(a.parts.size(), 1u);
  EXPECT_NEAR(a.mass_kg, kDefaultArealDensity_kg_m2 * 0.0016, 1e-9);  // float coordinates
  // The hull is the sheet thickened 1.5 mm behind its (upward) face.
  Eigen::AlignedBox3d hull;
  for (const auto& v : a.parts[0].hull_vertices) hull.extend(v);
  EXPECT_NEAR(hull.sizes().z(), 0.0015, 1e-9);
}

TEST(ShippedAsset, DemoBoxIsA40MillimetreCubeOf28Point8Grams) {
  const ObjectAsset a =
      LoadObjectMesh(std::string(AFFORDBENCH_SOURCE_DIR) + "/assets/objects/box_40mm.obj");
  ExpectCubeAt(a, Eigen::Vector3d::Zero());
  EXPECT_NEAR(a.bounds_O.sizes().maxCoeff(), 0.040, 1e-9);
  EXPECT_EQ(a.part_names.front(), "box_40mm");
}

TEST(ObjectFromParts, EachPartBecomesOneHullAndTheSurfaceIsTheirUnion) {
  const std::vector<TriangleMesh> parts = {Box({0.1, 0.02, 0.02}, Eigen::Vector3d(0, 0, 0)),
                                           Box({0.02, 0.02, 0.05}, Eigen::Vector3d(0.06, 0, 0))};
  const ObjectAsset a = ObjectFromParts("hammer", parts, 150.0, false);
  ASSERT_EQ(a.parts.size(), 2u);
  EXPECT_EQ(a.parts[1].source_part, 1);
  EXPECT_EQ(a.mesh.triangles.size(), 24u);
  const double v = 0.1 * 0.02 * 0.02 + 0.02 * 0.02 * 0.05;
  EXPECT_NEAR(a.volume_m3, v, 1e-6 * v);
  EXPECT_NEAR(a.mass_kg, 150.0 * v, 1e-9);
  const double x_cm = (0.1 * 0.02 * 0.02 * 0.0 + 0.02 * 0.02 * 0.05 * 0.06) / v;
  EXPECT_NEAR(a.p_OCm.x(), x_cm, 1e-9);
  EXPECT_EQ(a.name, "hammer");
}

TEST(ObjectFromParts, ConcavePartIsDecomposedOnlyWhenAsked) {
  const std::vector<TriangleMesh> parts = {fixtures::LShape(0.04)};
  EXPECT_EQ(ObjectFromParts("l", parts, 150.0, false).parts.size(), 1u);
  const ObjectAsset decomposed = ObjectFromParts("l", parts, 150.0, true);
  EXPECT_GE(decomposed.parts.size(), 2u);
  for (const auto& p : decomposed.parts) EXPECT_EQ(p.source_part, 0);
}

}  // namespace
}  // namespace affordbench
