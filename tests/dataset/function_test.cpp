// function-v1 on procedural objects (physics README, "Functional test"): a held grasp on the
// part the word's function needs free (a mug's rim for pour, a knife's blade for cut) fails as
// obstructed; one on the part meant to be held passes.
#include <gtest/gtest.h>

#include <algorithm>
#include <set>

#include "affordbench/sim/grasp_sampler.h"
#include "affordbench/sim/gripper.h"
#include "affordbench/sim/procedural.h"
#include "affordbench/sim/trial.h"

namespace affordbench {
namespace {

std::shared_ptr<const GripperModel> Gripper() {
  static const auto model = GripperModel::Load(std::string(AFFORDBENCH_SOURCE_DIR) +
                                               "/assets/grippers/robotiq_2f85/robotiq_2f85.urdf");
  return model;
}

struct Tally {
  int held = 0;  // shake verdict success
  int pass = 0, dropped = 0, obstructed = 0;
};

// Runs antipodal candidates whose entry and exit both lie on `part` with the functional test
// of `word`, until `wanted` of them held (or the candidates run out).
Tally RunOnPart(const ProceduralObject& object, const std::string& word, const std::string& part,
                int wanted) {
  const ObjectSolid solid(object);
  const SurfaceSamples surface = SampleSurface(solid, 8192, 3);
  const ObjectAsset asset = ObjectFromParts(object.id, object.AllPieces(), 150.0, false);
  const auto spec = std::find_if(object.affordances.begin(), object.affordances.end(),
                                 [&](const AffordanceSpec& s) { return s.text == word; });
  EXPECT_NE(spec, object.affordances.end()) << word;
  std::set<int> region_parts;
  for (const std::string& name : spec->region_parts) region_parts.insert(object.FindPart(name));
  FunctionTask task;
  task.kind = FunctionKindOf(word);
  for (size_t i = 0; i < surface.p_O.size(); ++i) {
    if (region_parts.count(surface.part[i])) task.region_points_O.push_back(surface.p_O[i]);
  }
  EXPECT_GT(task.region_points_O.size(), 50u);
  const int part_index = object.FindPart(part);
  // The part of a surface point: its nearest sample's.
  auto part_of = [&](const Eigen::Vector3d& p) {
    size_t best = 0;
    for (size_t i = 1; i < surface.p_O.size(); ++i) {
      if ((surface.p_O[i] - p).squaredNorm() < (surface.p_O[best] - p).squaredNorm()) best = i;
    }
    return surface.part[best];
  };
  ProtocolParams protocol;
  protocol.function.enabled = true;
  Tally tally;
  for (const GraspCandidate& c :
       SampleAntipodalCandidates(solid, surface, *Gripper(), 120, 5, AntipodalOptions())) {
    if (c.precheck_collision || part_of(c.p_O_entry) != part_index ||
        part_of(c.p_O_exit) != part_index) {
      continue;
    }
    const TrialResult r = RunTrial(*Gripper(), asset, c.X_OG, protocol, nullptr, &task);
    if (r.outcome != Outcome::kSuccess) {
      EXPECT_EQ(r.functional_outcome, FunctionalOutcome::kNotTested);
      continue;
    }
    ++tally.held;
    EXPECT_TRUE(std::isfinite(r.function_clearance_m));
    tally.pass += r.functional_outcome == FunctionalOutcome::kPass;
    tally.dropped += r.functional_outcome == FunctionalOutcome::kFailDropped;
    tally.obstructed += r.functional_outcome == FunctionalOutcome::kFailObstructed;
    if (tally.held >= wanted) break;
  }
  return tally;
}

TEST(FunctionTest, TheTableNamesEachWordOnce) {
  EXPECT_EQ(FunctionKindOf("pour"), FunctionKind::kPour);
  EXPECT_EQ(FunctionKindOf("cut"), FunctionKind::kCut);
  EXPECT_EQ(FunctionKindOf("pound"), FunctionKind::kPound);
  EXPECT_EQ(FunctionKindOf("grasp"), FunctionKind::kGraspType);
  EXPECT_EQ(FunctionKindOf("wrap grasp"), FunctionKind::kGraspType);
  EXPECT_EQ(FunctionKindOf("juggle"), FunctionKind::kUnknown);
  EXPECT_STREQ(FunctionalOutcomeName(FunctionalOutcome::kFailObstructed), "fail_obstructed");
  EXPECT_EQ(ParseFunctionalOutcome("pass", "t"), FunctionalOutcome::kPass);
  EXPECT_THROW(ParseFunctionalOutcome("maybe", "t"), std::exception);
}

// Held by the handle, `word`'s test passes at least once and is never obstructed; held by
// `function_part`, every held grasp fails obstructed.
void ExpectHandlePassesAndFunctionPartIsObstructed(const ProceduralObject& object,
                                                   const std::string& word,
                                                   const std::string& function_part) {
  const Tally handle = RunOnPart(object, word, "handle", 3);
  ASSERT_GE(handle.held, 1);
  EXPECT_GE(handle.pass, 1);
  EXPECT_EQ(handle.obstructed, 0);
  const Tally other = RunOnPart(object, word, function_part, 3);
  ASSERT_GE(other.held, 1);
  EXPECT_EQ(other.obstructed, other.held);
}

TEST(FunctionTest, PourPassesHeldByTheHandleAndIsObstructedHeldByTheRim) {
  ExpectHandlePassesAndFunctionPartIsObstructed(GenerateProceduralObject("mug", 11, "mug_0"),
                                                "pour", "rim");
}

TEST(FunctionTest, CutPassesHeldByTheHandleAndIsObstructedHeldByTheBlade) {
  ExpectHandlePassesAndFunctionPartIsObstructed(GenerateProceduralObject("knife", 4, "knife_0"),
                                                "cut", "blade");
}

TEST(FunctionTest, OffByDefaultAndNotTestedForGraspWords) {
  const ProceduralObject mug = GenerateProceduralObject("mug", 11, "mug_0");
  const ObjectAsset asset = ObjectFromParts(mug.id, mug.AllPieces(), 150.0, false);
  const ObjectSolid solid(mug);
  const SurfaceSamples surface = SampleSurface(solid, 4096, 3);
  FunctionTask task;
  task.kind = FunctionKind::kGraspType;
  task.region_points_O = surface.p_O;
  ProtocolParams enabled;
  enabled.function.enabled = true;
  int held = 0;
  for (const GraspCandidate& c : SampleAntipodalCandidates(solid, surface, *Gripper(), 20, 9)) {
    if (c.precheck_collision) continue;
    const TrialResult off = RunTrial(*Gripper(), asset, c.X_OG, ProtocolParams(), nullptr, &task);
    const TrialResult grasp_word = RunTrial(*Gripper(), asset, c.X_OG, enabled, nullptr, &task);
    EXPECT_EQ(off.functional_outcome, FunctionalOutcome::kNotTested);
    EXPECT_EQ(grasp_word.functional_outcome, FunctionalOutcome::kNotTested);
    // The functional test never changes the shake verdict.
    EXPECT_EQ(off.outcome, grasp_word.outcome);
    held += off.outcome == Outcome::kSuccess;
    if (held >= 2) break;
  }
  EXPECT_GE(held, 1);
}

}  // namespace
}  // namespace affordbench
