// Procedural shape families (procedural.h, ShapeFamily): v1 stays bit-identical to the generator
// before families existed; v2 has several sub-shapes per category and the paper's 5-30 cm sizes,
// with v1's part names, valid convex pieces and plausible assets.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <map>
#include <set>

#include "../sim/src/dataset/convex_geometry.h"
#include "affordbench/core/error.h"
#include "affordbench/core/random.h"
#include "affordbench/metrics/digest.h"
#include "affordbench/sim/dataset_builder.h"
#include "affordbench/sim/object_check.h"
#include "affordbench/sim/procedural.h"

namespace affordbench {
namespace {

// Every part name, vertex and triangle of `o`, in order.
std::string ObjectDigest(const ProceduralObject& o) {
  metrics::Digest d;
  for (const auto& part : o.parts) {
    d.Add(part.name);
    for (const auto& piece : part.pieces) {
      for (const auto& v : piece.vertices) d.Add(v.x()).Add(v.y()).Add(v.z());
      for (const auto& t : piece.triangles) {
        d.Add(int64_t{t[0]}).Add(int64_t{t[1]}).Add(int64_t{t[2]});
      }
    }
  }
  return d.Hex();
}

Eigen::AlignedBox3d Bounds(const ProceduralObject& o) {
  Eigen::AlignedBox3d b;
  for (const auto& mesh : o.AllPieces()) {
    for (const auto& v : mesh.vertices) b.extend(v);
  }
  return b;
}

std::vector<std::string> PartNames(const ProceduralObject& o) {
  std::vector<std::string> names;
  for (const auto& part : o.parts) names.push_back(part.name);
  return names;
}

uint64_t SeedOf(uint64_t k) { return DeriveSeed(7, {k}); }

// Digests computed on main before shape families existed (commit f2f1a58; seeds 0..4 and
// DeriveSeed(3, {0..4}) of every category): v1, the default, reproduces them bit for bit.
TEST(Shapes, V1IsBitIdenticalToTheGeneratorBeforeShapeFamilies) {
  const std::map<std::string, std::string> expected = {
      {"bottle", "5ce858b433b7e393"},   {"bowl", "289278046ee3faeb"},
      {"cup", "cdaeb6a148d76379"},      {"hammer", "3b0d3eacd0f09934"},
      {"kettle", "4ff79bd13c0b8490"},   {"knife", "0e5c89d2e17f1940"},
      {"mug", "26a3478368c77584"},      {"pan", "5436d60d9de8d1c7"},
      {"scissors", "64927e95e1f91774"}, {"screwdriver", "41bdca2ae208b2dd"},
      {"spatula", "e32a227c9877dbc6"}};
  ASSERT_EQ(ProceduralCategories().size(), expected.size());
  for (const auto& category : ProceduralCategories()) {
    metrics::Digest d, explicit_v1;
    for (uint64_t k = 0; k < 5; ++k) {
      d.Add(ObjectDigest(GenerateProceduralObject(category, k, "o")));
      d.Add(ObjectDigest(GenerateProceduralObject(category, DeriveSeed(3, {k}), "o")));
      explicit_v1.Add(ObjectDigest(GenerateProceduralObject(category, k, "o", ShapeFamily::kV1)));
      explicit_v1.Add(ObjectDigest(
          GenerateProceduralObject(category, DeriveSeed(3, {k}), "o", ShapeFamily::kV1)));
    }
    EXPECT_EQ(d.Hex(), expected.at(category)) << category;
    EXPECT_EQ(explicit_v1.Hex(), expected.at(category)) << category;
  }
}

TEST(Shapes, NamesParseAndRecordedGeneratorsRoundTrip) {
  EXPECT_EQ(ParseShapeFamily("v1", "f", "k"), ShapeFamily::kV1);
  EXPECT_EQ(ParseShapeFamily("v2", "f", "k"), ShapeFamily::kV2);
  EXPECT_STREQ(ShapeFamilyName(ShapeFamily::kV2), "v2");
  try {
    ParseShapeFamily("v3", "s.yaml", "objects[0].generated.shapes");
    FAIL() << "v3 parsed";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("objects[0].generated.shapes"), std::string::npos) << what;
    EXPECT_NE(what.find("expected v1 or v2, got 'v3'"), std::string::npos) << what;
  }
  // v1 records what builds recorded before families existed; older manifests read as v1.
  EXPECT_EQ(ProceduralGeneratorName("mug", ShapeFamily::kV1), "procedural/mug");
  EXPECT_EQ(ProceduralGeneratorName("mug", ShapeFamily::kV2), "procedural-v2/mug");
  EXPECT_EQ(ShapeFamilyOfGenerator("procedural/mug"), ShapeFamily::kV1);
  EXPECT_EQ(ShapeFamilyOfGenerator(""), ShapeFamily::kV1);
  EXPECT_EQ(ShapeFamilyOfGenerator("procedural-v2/mug"), ShapeFamily::kV2);
}

TEST(Shapes, V2IsDeterministicDistinctPerSeedAndNotV1) {
  for (const auto& category : ProceduralCategories()) {
    std::set<std::string> digests;
    for (uint64_t k = 0; k < 20; ++k) {
      const std::string a =
          ObjectDigest(GenerateProceduralObject(category, SeedOf(k), "a", ShapeFamily::kV2));
      const std::string b =
          ObjectDigest(GenerateProceduralObject(category, SeedOf(k), "b", ShapeFamily::kV2));
      EXPECT_EQ(a, b) << category << " seed " << k;
      EXPECT_NE(a, ObjectDigest(GenerateProceduralObject(category, SeedOf(k), "a")));
      digests.insert(a);
    }
    EXPECT_EQ(digests.size(), 20u) << category << ": seeds should give distinct instances";
  }
}

// The size range each category's v2 instances span (longest side of the bounds, metres): the
// measured minimum over 50 seeds must be at or below `lo`, the maximum at or above `hi`, and
// every instance within the paper's 5-30 cm.
TEST(Shapes, V2SizesSpanTheStatedRangesPerCategory) {
  const std::map<std::string, std::pair<double, double>> stated = {
      {"bottle", {0.11, 0.29}},      {"bowl", {0.09, 0.29}},   {"cup", {0.06, 0.15}},
      {"hammer", {0.15, 0.28}},      {"kettle", {0.17, 0.26}}, {"knife", {0.16, 0.29}},
      {"mug", {0.08, 0.14}},         {"pan", {0.19, 0.29}},    {"scissors", {0.11, 0.21}},
      {"screwdriver", {0.11, 0.27}}, {"spatula", {0.18, 0.28}}};
  for (const auto& category : ProceduralCategories()) {
    double lo = 1.0, hi = 0.0;
    for (uint64_t k = 0; k < 50; ++k) {
      const ProceduralObject o =
          GenerateProceduralObject(category, SeedOf(k), "o", ShapeFamily::kV2);
      const Eigen::AlignedBox3d b = Bounds(o);
      EXPECT_LT(b.center().norm(), 1e-9) << category;
      const double longest = b.sizes().maxCoeff();
      EXPECT_GE(longest, 0.05) << category << " seed " << k;
      EXPECT_LE(longest, 0.30) << category << " seed " << k;
      lo = std::min(lo, longest);
      hi = std::max(hi, longest);
    }
    double lo1 = 1.0, hi1 = 0.0;  // v1's, for the README's table
    for (uint64_t k = 0; k < 50; ++k) {
      const double longest =
          Bounds(GenerateProceduralObject(category, SeedOf(k), "o")).sizes().maxCoeff();
      lo1 = std::min(lo1, longest);
      hi1 = std::max(hi1, longest);
    }
    std::printf("%-12s longest side v2 %.3f - %.3f m, v1 %.3f - %.3f m\n", category.c_str(), lo, hi,
                lo1, hi1);
    EXPECT_LE(lo, stated.at(category).first) << category;
    EXPECT_GE(hi, stated.at(category).second) << category;
  }
}

TEST(Shapes, V2HasV1sPartNamesAndClosedConvexOutwardPieces) {
  for (const auto& category : ProceduralCategories()) {
    const std::vector<std::string> v1 = PartNames(GenerateProceduralObject(category, 1, "o"));
    for (uint64_t k = 0; k < 50; ++k) {
      const ProceduralObject o =
          GenerateProceduralObject(category, SeedOf(k), "o", ShapeFamily::kV2);
      ASSERT_EQ(PartNames(o), v1) << category << " seed " << k;
      for (const auto& part : o.parts) ASSERT_FALSE(part.pieces.empty()) << part.name;
      for (const auto& mesh : o.AllPieces()) {
        Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
        for (const auto& v : mesh.vertices) centroid += v;
        centroid /= mesh.vertices.size();
        const dataset_internal::ConvexPiece piece = dataset_internal::PieceFromMesh(mesh);
        ASSERT_LT(piece.SignedPlaneDistance(centroid), 0.0) << category << " seed " << k;
        for (const auto& v : mesh.vertices) {
          ASSERT_LT(piece.SignedPlaneDistance(v), 1e-9) << category << " seed " << k;
        }
        Eigen::Vector3d sum = Eigen::Vector3d::Zero();
        for (const auto& t : mesh.triangles) {
          sum += (mesh.vertices[t[1]] - mesh.vertices[t[0]])
                     .cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
        }
        ASSERT_LT(sum.norm(), 1e-12) << category << " seed " << k;
      }
    }
  }
}

// A geometric proxy for "the 2F-85 can close on the parts a grasp word targets" (the dataset
// build's trial success is the real measure, sim/src/dataset/README.md): some piece of those
// parts is at most 75 mm thick in its thinnest axis-aligned direction, and a bottle's body,
// which `wrap grasp` closes round, is at most 80 mm across in its narrower horizontal direction
// in at least 90 % of the instances.
TEST(Shapes, V2GraspPartsFitTheGripper) {
  for (const auto& category : ProceduralCategories()) {
    int graspable = 0, bodies_wrappable = 0;
    const int n = 50;
    for (uint64_t k = 0; k < n; ++k) {
      const ProceduralObject o =
          GenerateProceduralObject(category, SeedOf(k), "o", ShapeFamily::kV2);
      bool all = true;
      for (const auto& spec : o.affordances) {
        if (!spec.grasp_type) continue;
        double thinnest = 1.0;
        for (const auto& name : spec.grasp_parts) {
          for (const auto& piece : o.parts[o.FindPart(name)].pieces) {
            Eigen::AlignedBox3d b;
            for (const auto& v : piece.vertices) b.extend(v);
            thinnest = std::min(thinnest, b.sizes().minCoeff());
          }
        }
        all = all && thinnest <= 0.075;
      }
      graspable += all;
      if (category == "bottle") {
        Eigen::AlignedBox3d b;
        for (const auto& v : o.parts[o.FindPart("body")].pieces[0].vertices) b.extend(v);
        bodies_wrappable += std::min(b.sizes().x(), b.sizes().y()) <= 0.08;
      }
    }
    EXPECT_EQ(graspable, n) << category;
    if (category == "bottle") {
      EXPECT_GE(bodies_wrappable, 45);
    }
  }
}

// The objects module's checks (extent, mass, hull fit) pass on v2 instances as on v1's, with
// the dataset's density.
TEST(Shapes, V2InstancesPassTheObjectChecks) {
  HullFitOptions fit;
  fit.samples = 4000;
  fit.union_volume = false;
  for (const auto& category : ProceduralCategories()) {
    for (uint64_t k = 0; k < 6; ++k) {
      const ProceduralObject o =
          GenerateProceduralObject(category, SeedOf(k), category + "_v2", ShapeFamily::kV2);
      const ObjectAsset asset = ObjectFromParts(o.id, o.AllPieces(), kProceduralDensity_kg_m3);
      const ObjectCheck check = CheckObject(asset, fit);
      EXPECT_EQ(check.Warnings(), 0) << category << " seed " << k << ": " << check.WarningText();
      EXPECT_TRUE(check.fit.MeetsGoal())
          << category << " seed " << k << ": outside " << check.fit.outside_share << ", buried "
          << check.fit.buried_share << ", overhang " << check.fit.overhang_share;
      EXPECT_GE(asset.mass_kg, kPlausibleMinMass_kg) << category;
      EXPECT_LE(asset.mass_kg, kPlausibleMaxMass_kg) << category;
    }
  }
}

// The builder records the family in each procedural object's origin.generator, v1 as before.
TEST(Shapes, DatasetPlanRecordsTheFamilyInTheGenerator) {
  DatasetBuildOptions options;
  options.objects = 22;
  const std::vector<PlannedObject> v1 = PlanDataset(options);
  options.shapes = ShapeFamily::kV2;
  const std::vector<PlannedObject> v2 = PlanDataset(options);
  ASSERT_EQ(v1.size(), 22u);
  ASSERT_EQ(v2.size(), 22u);
  for (size_t i = 0; i < v1.size(); ++i) {
    EXPECT_EQ(v1[i].entry.origin.generator, "procedural/" + v1[i].entry.category);
    EXPECT_EQ(v2[i].entry.origin.generator, "procedural-v2/" + v2[i].entry.category);
    // Same ids, seeds and splits: only the shapes differ.
    EXPECT_EQ(v1[i].entry.id, v2[i].entry.id);
    EXPECT_EQ(v1[i].seed, v2[i].seed);
    EXPECT_EQ(v1[i].entry.split, v2[i].entry.split);
    EXPECT_EQ(ShapeFamilyOfGenerator(v2[i].entry.origin.generator), ShapeFamily::kV2);
  }
}

}  // namespace
}  // namespace affordbench
