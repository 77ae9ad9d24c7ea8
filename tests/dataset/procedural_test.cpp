#include "affordbench/sim/procedural.h"

#include <gtest/gtest.h>

#include <set>

#include "../sim/src/dataset/convex_geometry.h"
#include "affordbench/core/error.h"
#include "affordbench/core/random.h"
#include "affordbench/sim/grasp_sampler.h"
#include "affordbench/sim/object_check.h"

namespace affordbench {
namespace {

Eigen::AlignedBox3d Bounds(const ProceduralObject& o) {
  Eigen::AlignedBox3d b;
  for (const auto& mesh : o.AllPieces()) {
    for (const auto& v : mesh.vertices) b.extend(v);
  }
  return b;
}

TEST(Procedural, AtLeastTenCategoriesWithValidAffordanceSpecs) {
  const auto& categories = ProceduralCategories();
  EXPECT_GE(categories.size(), 10u);
  for (const auto& category : categories) {
    const ProceduralObject o = GenerateProceduralObject(category, 1, category + "_0");
    ASSERT_FALSE(o.affordances.empty()) << category;
    for (const auto& spec : o.affordances) {
      ASSERT_FALSE(spec.region_parts.empty()) << category << " " << spec.text;
      ASSERT_FALSE(spec.grasp_parts.empty()) << category << " " << spec.text;
      for (const auto& part : spec.region_parts) EXPECT_GE(o.FindPart(part), 0) << part;
      for (const auto& part : spec.grasp_parts) EXPECT_GE(o.FindPart(part), 0) << part;
      if (spec.grasp_type) {
        EXPECT_EQ(spec.region_parts, spec.grasp_parts) << spec.text;
      }
    }
  }
  EXPECT_THROW(GenerateProceduralObject("teapot", 1, "x"), InputError);
}

TEST(Procedural, InstancesAreCentredSizedLikeThePaperAndDistinctPerSeed) {
  for (const auto& category : ProceduralCategories()) {
    std::set<double> widths;
    for (uint64_t k = 0; k < 20; ++k) {
      const ProceduralObject o = GenerateProceduralObject(category, DeriveSeed(3, {k}), "o");
      const Eigen::AlignedBox3d b = Bounds(o);
      EXPECT_LT(b.center().norm(), 1e-9) << category;
      const double longest = b.sizes().maxCoeff();
      EXPECT_GE(longest, 0.05) << category;
      EXPECT_LE(longest, 0.30) << category;
      widths.insert(b.sizes().x());
    }
    EXPECT_EQ(widths.size(), 20u) << category << ": seeds should give distinct instances";
  }
  const ProceduralObject a = GenerateProceduralObject("mug", 9, "a");
  const ProceduralObject b = GenerateProceduralObject("mug", 9, "b");
  EXPECT_EQ(a.AllPieces()[3].vertices, b.AllPieces()[3].vertices);
}

TEST(Procedural, EveryPieceIsClosedConvexAndOutwardFacing) {
  for (const auto& category : ProceduralCategories()) {
    const ProceduralObject o = GenerateProceduralObject(category, 5, "o");
    for (const auto& mesh : o.AllPieces()) {
      Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
      for (const auto& v : mesh.vertices) centroid += v;
      centroid /= mesh.vertices.size();
      const dataset_internal::ConvexPiece piece = dataset_internal::PieceFromMesh(mesh);
      EXPECT_LT(piece.SignedPlaneDistance(centroid), 0.0) << category;
      for (const auto& v : mesh.vertices) EXPECT_LT(piece.SignedPlaneDistance(v), 1e-9);
      // Closed: the signed area vectors of the faces sum to zero.
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      for (const auto& t : mesh.triangles) {
        sum += (mesh.vertices[t[1]] - mesh.vertices[t[0]])
                   .cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
      }
      EXPECT_LT(sum.norm(), 1e-12) << category;
    }
  }
}

TEST(LabelledCloud, MugHandlePointsCarryGraspAndNotContain) {
  const ProceduralObject mug = GenerateProceduralObject("mug", 11, "mug_0");
  const ObjectSolid solid(mug);
  const SurfaceSamples dense = SampleSurface(solid, 16384, 2);
  const LabelledCloud cloud = MakeLabelledCloud(mug, dense, 2048);
  const int grasp = cloud.FindAffordance("grasp");
  const int contain = cloud.FindAffordance("contain");
  ASSERT_GE(grasp, 0);
  ASSERT_GE(contain, 0);
  // Handle points: the part label of the dense samples that were kept.
  const int handle = mug.FindPart("handle");
  int handle_points = 0;
  for (size_t i = 0; i < cloud.size(); ++i) {
    // Find the dense sample that produced this point.
    for (size_t j = 0; j < dense.p_O.size(); ++j) {
      if (dense.p_O[j].cast<float>() == cloud.points[i]) {
        if (dense.part[j] == handle) {
          ++handle_points;
          EXPECT_EQ(cloud.affordances[grasp].region[i], 1);
          EXPECT_EQ(cloud.affordances[contain].region[i], 0);
        } else {
          EXPECT_EQ(cloud.affordances[grasp].region[i], 0);
        }
        break;
      }
    }
  }
  EXPECT_GT(handle_points, 50);
  // Function-type words hold elsewhere: pour's region is the rim, its grasp region the handle.
  const int pour = cloud.FindAffordance("pour");
  ASSERT_GE(pour, 0);
  EXPECT_FALSE(cloud.affordances[pour].grasp_type);
  EXPECT_EQ(cloud.affordances[pour].grasp_region, cloud.affordances[grasp].region);
  EXPECT_NE(cloud.affordances[pour].region, cloud.affordances[grasp].region);
}

TEST(LabelledCloud, HasExactly2048FinitePointsInsideTheMeshBounds) {
  for (const auto& category : ProceduralCategories()) {
    const ProceduralObject o = GenerateProceduralObject(category, 21, "o");
    const ObjectSolid solid(o);
    const LabelledCloud cloud = MakeLabelledCloud(o, SampleSurface(solid, 8192, 4), 2048);
    ASSERT_EQ(cloud.size(), 2048u) << category;
    ASSERT_EQ(cloud.normals.size(), 2048u);
    const Eigen::AlignedBox3d b = Bounds(o);
    for (size_t i = 0; i < cloud.size(); ++i) {
      ASSERT_TRUE(cloud.points[i].allFinite());
      EXPECT_TRUE(b.exteriorDistance(cloud.points[i].cast<double>()) < 1e-6) << category;
      EXPECT_NEAR(cloud.normals[i].norm(), 1.0f, 1e-5);
    }
    for (const auto& a : cloud.affordances) {
      ASSERT_EQ(a.region.size(), 2048u);
      long n = 0;
      for (uint8_t v : a.region) n += v;
      EXPECT_GT(n, 0) << category << " " << a.text << " has no points";
    }
  }
}

TEST(LabelledCloud, SurfaceSamplesSkipFacesInsideThePartUnion) {
  // A cup's wall sectors touch side by side; no sample may lie on a shared (interior) face,
  // i.e. strictly inside the union away from the outer surface.
  const ProceduralObject cup = GenerateProceduralObject("cup", 2, "cup_0");
  const ObjectSolid solid(cup);
  const SurfaceSamples s = SampleSurface(solid, 4000, 1);
  ASSERT_EQ(s.p_O.size(), 4000u);
  for (size_t i = 0; i < s.p_O.size(); ++i) {
    // Moving a little along the outward normal must leave the solid.
    EXPECT_FALSE(solid.pieces().InsideOther(s.p_O[i] + 1e-3 * s.n_O[i], -1, 0.0));
  }
}

// The collision hulls of every category fit its surface (the hull-fit goal of
// sim/object_check.h).
TEST(Procedural, EveryCategorysHullsMeetTheHullFitGoal) {
  for (const std::string& category : ProceduralCategories()) {
    const ProceduralObject object = GenerateProceduralObject(category, 7, category + "_7");
    const ObjectAsset asset = ObjectFromParts(category, object.AllPieces());
    const ObjectCheck check = CheckObject(asset);
    EXPECT_TRUE(check.fit.MeetsGoal())
        << category << ": outside " << check.fit.outside_share << ", buried "
        << check.fit.buried_share << ", overhang " << check.fit.overhang_share;
    EXPECT_GT(check.fit.samples, 5000) << category;
    EXPECT_EQ(check.Warnings(), 0) << check.WarningText();
  }
}

}  // namespace
}  // namespace affordbench
