// Simulation statistics: success rates with Wilson 95% intervals, outcome counts, and the
// affordance-contact check (docs/design.md §5; definitions in metrics/README.md).
#pragma once

#include <Eigen/Core>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "affordbench/metrics/records.h"

namespace affordbench::metrics {

// A proportion k / n with its Wilson score interval (95%, z = 1.959964).
struct Proportion {
  int64_t k = 0;
  int64_t n = 0;
  std::optional<double> rate;  // k / n; nullopt when n == 0
  double lo = 0.0;             // Wilson interval; [0, 1] when n == 0
  double hi = 1.0;
};
Proportion WilsonInterval(int64_t k, int64_t n, double z = 1.959963984540054);

// Two-sided Fisher exact test of k1/n1 against k2/n2 (the 2x2 table's hypergeometric law given
// its margins): the probability, if both came from one rate, of a table at most as likely as the
// observed one. 1 when the tables are equal or a sample is empty.
double FisherExactTwoSided(int64_t k1, int64_t n1, int64_t k2, int64_t n2);

// Holm's step-down procedure: which of the hypotheses with these p-values are rejected with the
// family-wise error rate held at `alpha` (same order as `p_values`).
std::vector<bool> HolmReject(const std::vector<double>& p_values, double alpha);

// The smallest change a two-sided Fisher test at level `alpha` detects from k of n with a second
// sample of n: the largest k_down < k and the smallest k_up > k whose test against k/n gives
// p < alpha (-1 / n + 1 when no such count exists).
struct DetectableCounts {
  int64_t k_down = -1;
  int64_t k_up = -1;
};
DetectableCounts SmallestDetectableChange(int64_t k, int64_t n, double alpha);

inline constexpr double kContactMatchRadius = 0.005;  // m: pad contact -> nearest cloud point

// Nearest-neighbour lookup in an object's cloud (a PCL k-d tree), built once per object.
class CloudIndex {
 public:
  explicit CloudIndex(const std::vector<Eigen::Vector3f>& points_O);
  ~CloudIndex();
  CloudIndex(const CloudIndex&) = delete;
  CloudIndex& operator=(const CloudIndex&) = delete;
  // Index of the nearest cloud point within `radius` (m) of p_O, or -1.
  int Nearest(const Eigen::Vector3d& p_O, double radius = kContactMatchRadius) const;
  size_t size() const { return size_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  size_t size_ = 0;
};

// Each contact's nearest cloud point within `radius` (m), or -1 (unmatched).
std::vector<int> MatchContacts(const std::vector<ContactRecord>& contacts, const CloudIndex& cloud,
                               double radius = kContactMatchRadius);

/// The "pads in the region" rule: the one definition of whether a grasp's pads touch a region
/// of the cloud, used by the contact check of every report (CheckContacts) and by the dataset
/// builder's curation of affordance-specific poses (which asks the stricter threshold).
///
/// Each contact is matched to its nearest cloud point (MatchContacts); an unmatched contact
/// counts as outside (it touched something the cloud does not cover). A pad (0 = -x, 1 = +x of
/// G) is inside `mask` when it has contacts of positive total weight and at least
/// `min_pad_share` of its weight lies on matched points inside the mask. Weights are the
/// contacts' normal impulses (clamped at 0; if every contact has zero impulse, each counts
/// once) or, with `weight_by_impulse` false, one per contact. Contacts of other pads are
/// ignored (the simulator reports pads 0 and 1 only).
struct PadRegionRule {
  double min_pad_share = 0.5;
  bool weight_by_impulse = true;
};
// Reports: at least half of each pad's impulse inside the region.
inline constexpr PadRegionRule kReportPadRule{0.5, true};
// Dataset curation: every contact of each pad inside the region.
inline constexpr PadRegionRule kCurationPadRule{1.0, false};

// Both pads inside `mask` (0/1 over the cloud; empty = unknown: false). `nearest` is
// MatchContacts' result for `contacts`.
bool BothPadsInRegion(const std::vector<ContactRecord>& contacts, const std::vector<int>& nearest,
                      const std::vector<uint8_t>& mask, const PadRegionRule& rule);

// The contact check of one trial (contacts after the close).
struct ContactCheck {
  int contacts = 0;
  int matched = 0;                      // contacts with a cloud point within 5 mm
  std::optional<double> share_in_pred;  // impulse-weighted share inside the predicted region
  std::optional<double> share_in_gt;    // ... inside the ground-truth grasp region
  std::optional<double> agreement;      // ... of matched contacts where predicted == GT region
  bool both_pads_in_pred = false;
  bool both_pads_in_gt = false;
};

// `predicted`, `gt_grasp_region`, `gt_region` are 0/1 masks over the cloud (empty = unknown:
// the corresponding share is nullopt and both-pads is false). Both-pads flags use
// kReportPadRule.
ContactCheck CheckContacts(const std::vector<ContactRecord>& contacts, const CloudIndex& cloud,
                           const std::vector<uint8_t>& predicted,
                           const std::vector<uint8_t>& gt_grasp_region,
                           const std::vector<uint8_t>& gt_region);

// A trial with its contact check, as the aggregation takes it.
struct CheckedTrial {
  const TrialRecord* trial = nullptr;
  ContactCheck check;
};

// The functional verdict of a checked trial (metrics/README.md "Functional success"): nullopt
// when the trial has no functional test (function-v1 off, or a word the table does not know);
// otherwise one of KnownFunctionalVerdicts():
//   pass             the shake succeeded and: grasp-type words, both pads in the ground-truth
//                    grasp region (= affordance-consistent success); tested words, the test's
//                    stored outcome is pass
//   fail_dropped     the test ran and the object was dropped (or moved beyond the thresholds)
//   fail_obstructed  the gripper was too close to the word's region
//   fail_off_region  grasp-type word: held, but not with both pads in the grasp region
//   not_tested       the shake failed, or (no ground-truth region) no test could run
inline constexpr const char* kFunctionalFailOffRegion = "fail_off_region";
const std::vector<std::string>& KnownFunctionalVerdicts();
std::optional<std::string> FunctionalVerdict(const CheckedTrial& trial);

// Aggregate over a group of trials (one affordance, one category, one object, or all).
struct GroupStats {
  std::string name;
  std::string kind;  // affordance kind, for affordance groups
  int64_t trials = 0;
  std::map<std::string, int64_t> outcomes;  // outcome -> count (every known outcome present)
  Proportion success;
  Proportion consistent_success;  // success and both pads in the GT grasp region
  // Functional success (function-v1): verdict pass, over the group's trials that have a
  // functional test (for an affordance with a test: all of its trials, so it never exceeds
  // success); n == 0 when function-v1 was off or no word of the group has a test.
  Proportion functional_success;
  int64_t function_trials = 0;  // trials of the group run with function-v1 enabled
  std::map<std::string, int64_t> functional_outcomes;  // verdict -> count (all present when
                                                       // function_trials > 0), tested trials
  Proportion both_pads_in_gt;
  Proportion both_pads_in_pred;
  std::optional<double> contact_in_pred;  // mean share over trials with contacts
  std::optional<double> contact_in_gt;
  std::optional<double> contact_agreement;
  int64_t trials_with_contacts = 0;
};
GroupStats Aggregate(const std::string& name, const std::vector<CheckedTrial>& trials);

// Groups by a key of the trial and aggregates each group (sorted by name).
enum class GroupBy { kAffordance, kCategory, kObject };
std::vector<GroupStats> AggregateBy(GroupBy by, const std::vector<CheckedTrial>& trials);

}  // namespace affordbench::metrics
