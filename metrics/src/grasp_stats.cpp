#include "affordbench/metrics/grasp_stats.h"

#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <algorithm>
#include <cmath>

#include "affordbench/core/error.h"

namespace affordbench::metrics {

namespace {

double LogChoose(int64_t n, int64_t k) {
  return std::lgamma(n + 1.0) - std::lgamma(k + 1.0) - std::lgamma(n - k + 1.0);
}

}  // namespace

double FisherExactTwoSided(int64_t k1, int64_t n1, int64_t k2, int64_t n2) {
  if (n1 <= 0 || n2 <= 0) return 1.0;
  const int64_t successes = k1 + k2, n = n1 + n2;
  // Table probabilities P(X = x), X = successes in sample 1, over x in [lo, hi].
  const int64_t lo = std::max<int64_t>(0, successes - n2), hi = std::min(successes, n1);
  const double log_total = LogChoose(n, successes);
  auto log_p = [&](int64_t x) {
    return LogChoose(n1, x) + LogChoose(n2, successes - x) - log_total;
  };
  const double observed = log_p(k1);
  // Tables as likely as the observed one up to rounding count as "at most as likely" (R's rule).
  const double threshold = observed + std::log1p(1e-7);
  double p = 0;
  for (int64_t x = lo; x <= hi; ++x) {
    const double lp = log_p(x);
    if (lp <= threshold) p += std::exp(lp);
  }
  return std::min(1.0, p);
}

std::vector<bool> HolmReject(const std::vector<double>& p_values, double alpha) {
  std::vector<size_t> order(p_values.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return p_values[a] < p_values[b]; });
  std::vector<bool> reject(p_values.size(), false);
  const size_t m = p_values.size();
  for (size_t rank = 0; rank < m; ++rank) {
    if (p_values[order[rank]] >= alpha / static_cast<double>(m - rank)) break;
    reject[order[rank]] = true;
  }
  return reject;
}

DetectableCounts SmallestDetectableChange(int64_t k, int64_t n, double alpha) {
  DetectableCounts out{-1, n + 1};
  for (int64_t down = k - 1; down >= 0; --down) {
    if (FisherExactTwoSided(k, n, down, n) < alpha) {
      out.k_down = down;
      break;
    }
  }
  for (int64_t up = k + 1; up <= n; ++up) {
    if (FisherExactTwoSided(k, n, up, n) < alpha) {
      out.k_up = up;
      break;
    }
  }
  return out;
}

Proportion WilsonInterval(int64_t k, int64_t n, double z) {
  Proportion p;
  p.k = k;
  p.n = n;
  if (n <= 0) return p;
  const double nn = static_cast<double>(n);
  const double phat = static_cast<double>(k) / nn;
  const double z2 = z * z;
  const double denom = 1.0 + z2 / nn;
  const double centre = (phat + z2 / (2 * nn)) / denom;
  const double half = z / denom * std::sqrt(phat * (1 - phat) / nn + z2 / (4 * nn * nn));
  p.rate = phat;
  p.lo = std::max(0.0, centre - half);
  p.hi = std::min(1.0, centre + half);
  return p;
}

struct CloudIndex::Impl {
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud{new pcl::PointCloud<pcl::PointXYZ>};
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
};

CloudIndex::CloudIndex(const std::vector<Eigen::Vector3f>& points_O)
    : impl_(std::make_unique<Impl>()), size_(points_O.size()) {
  impl_->cloud->reserve(points_O.size());
  for (const Eigen::Vector3f& p : points_O)
    impl_->cloud->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
  if (!points_O.empty()) impl_->tree.setInputCloud(impl_->cloud);
}

CloudIndex::~CloudIndex() = default;

int CloudIndex::Nearest(const Eigen::Vector3d& p_O, double radius) const {
  if (size_ == 0 || !p_O.allFinite()) return -1;
  std::vector<int> index(1);
  std::vector<float> sq_distance(1);
  const pcl::PointXYZ query(static_cast<float>(p_O.x()), static_cast<float>(p_O.y()),
                            static_cast<float>(p_O.z()));
  if (impl_->tree.nearestKSearch(query, 1, index, sq_distance) < 1) return -1;
  if (sq_distance[0] > radius * radius) return -1;
  return index[0];
}

namespace {

void CheckMask(const std::vector<uint8_t>& mask, size_t n, const char* name) {
  if (!mask.empty() && mask.size() != n) {
    throw InputError("contact check", name,
                     "mask has " + std::to_string(mask.size()) + " values but the cloud has " +
                         std::to_string(n) + " points");
  }
}

}  // namespace

std::vector<int> MatchContacts(const std::vector<ContactRecord>& contacts, const CloudIndex& cloud,
                               double radius) {
  std::vector<int> nearest;
  nearest.reserve(contacts.size());
  for (const ContactRecord& c : contacts) nearest.push_back(cloud.Nearest(c.p_O, radius));
  return nearest;
}

namespace {

// The contacts' weights under a rule: impulses (all zero: one each) or one each.
std::vector<double> ContactWeights(const std::vector<ContactRecord>& contacts,
                                   bool weight_by_impulse) {
  double total_impulse = 0;
  for (const ContactRecord& c : contacts) total_impulse += std::max(0.0, c.impulse);
  const bool by_count = !weight_by_impulse || !(total_impulse > 0);
  std::vector<double> weights;
  weights.reserve(contacts.size());
  for (const ContactRecord& c : contacts) {
    weights.push_back(by_count ? 1.0 : std::max(0.0, c.impulse));
  }
  return weights;
}

bool InMask(const std::vector<uint8_t>& mask, int j) { return j >= 0 && !mask.empty() && mask[j]; }

}  // namespace

bool BothPadsInRegion(const std::vector<ContactRecord>& contacts, const std::vector<int>& nearest,
                      const std::vector<uint8_t>& mask, const PadRegionRule& rule) {
  if (mask.empty()) return false;
  const std::vector<double> weights = ContactWeights(contacts, rule.weight_by_impulse);
  double pad_weight[2] = {0, 0}, pad_inside[2] = {0, 0};
  int pad_contacts[2] = {0, 0};
  for (size_t i = 0; i < contacts.size(); ++i) {
    const int pad = contacts[i].pad;
    if (pad != 0 && pad != 1) continue;
    ++pad_contacts[pad];
    pad_weight[pad] += weights[i];
    if (InMask(mask, nearest[i])) pad_inside[pad] += weights[i];
  }
  // A pad whose contacts carry no impulse while the other pad's do is not holding anything.
  auto inside = [&](int pad) {
    return pad_contacts[pad] > 0 && pad_weight[pad] > 0 &&
           pad_inside[pad] >= rule.min_pad_share * pad_weight[pad];
  };
  return inside(0) && inside(1);
}

ContactCheck CheckContacts(const std::vector<ContactRecord>& contacts, const CloudIndex& cloud,
                           const std::vector<uint8_t>& predicted,
                           const std::vector<uint8_t>& gt_grasp_region,
                           const std::vector<uint8_t>& gt_region) {
  CheckMask(predicted, cloud.size(), "predicted");
  CheckMask(gt_grasp_region, cloud.size(), "gt_grasp_region");
  CheckMask(gt_region, cloud.size(), "gt_region");
  ContactCheck check;
  check.contacts = static_cast<int>(contacts.size());
  if (contacts.empty()) return check;

  const std::vector<int> nearest = MatchContacts(contacts, cloud);
  const std::vector<double> weights = ContactWeights(contacts, kReportPadRule.weight_by_impulse);
  double w_all = 0, w_pred = 0, w_gt = 0, w_matched = 0, w_agree = 0;
  for (size_t i = 0; i < contacts.size(); ++i) {
    const double w = weights[i];
    const int j = nearest[i];
    w_all += w;
    if (InMask(predicted, j)) w_pred += w;
    if (InMask(gt_grasp_region, j)) w_gt += w;
    if (j >= 0) {
      ++check.matched;
      w_matched += w;
      if (!predicted.empty() && !gt_region.empty() && (predicted[j] != 0) == (gt_region[j] != 0)) {
        w_agree += w;
      }
    }
  }
  if (w_all > 0) {
    if (!predicted.empty()) check.share_in_pred = w_pred / w_all;
    if (!gt_grasp_region.empty()) check.share_in_gt = w_gt / w_all;
  }
  if (w_matched > 0 && !predicted.empty() && !gt_region.empty())
    check.agreement = w_agree / w_matched;
  check.both_pads_in_pred = BothPadsInRegion(contacts, nearest, predicted, kReportPadRule);
  check.both_pads_in_gt = BothPadsInRegion(contacts, nearest, gt_grasp_region, kReportPadRule);
  return check;
}

const std::vector<std::string>& KnownFunctionalVerdicts() {
  static const std::vector<std::string> verdicts = {kFunctionalPass, kFunctionalFailDropped,
                                                    kFunctionalFailObstructed,
                                                    kFunctionalFailOffRegion, kFunctionalNotTested};
  return verdicts;
}

std::optional<std::string> FunctionalVerdict(const CheckedTrial& t) {
  const TrialRecord& trial = *t.trial;
  if (!trial.function_enabled() || trial.function_test == kFunctionTestUnknown) return std::nullopt;
  if (!trial.success()) return std::string(kFunctionalNotTested);
  if (trial.function_test == kFunctionTestGraspType) {
    return std::string(t.check.both_pads_in_gt ? kFunctionalPass : kFunctionalFailOffRegion);
  }
  return trial.functional_outcome;
}

GroupStats Aggregate(const std::string& name, const std::vector<CheckedTrial>& trials) {
  GroupStats g;
  g.name = name;
  for (const std::string& o : KnownOutcomes()) g.outcomes[o] = 0;
  int64_t success = 0, consistent = 0, in_gt = 0, in_pred = 0;
  double pred_sum = 0, gt_sum = 0, agree_sum = 0;
  int64_t pred_n = 0, gt_n = 0, agree_n = 0;
  int64_t functional = 0, function_tested = 0;
  for (const CheckedTrial& t : trials) {
    ++g.trials;
    if (t.trial->function_enabled()) ++g.function_trials;
    if (const std::optional<std::string> verdict = FunctionalVerdict(t)) {
      ++function_tested;
      ++g.functional_outcomes[*verdict];
      functional += *verdict == kFunctionalPass;
    }
    ++g.outcomes[t.trial->outcome];
    const bool ok = t.trial->success();
    success += ok;
    consistent += ok && t.check.both_pads_in_gt;
    in_gt += t.check.both_pads_in_gt;
    in_pred += t.check.both_pads_in_pred;
    if (t.check.contacts > 0) ++g.trials_with_contacts;
    if (t.check.share_in_pred) pred_sum += *t.check.share_in_pred, ++pred_n;
    if (t.check.share_in_gt) gt_sum += *t.check.share_in_gt, ++gt_n;
    if (t.check.agreement) agree_sum += *t.check.agreement, ++agree_n;
  }
  if (!trials.empty()) g.kind = AffordanceKindName(trials.front().trial->kind);
  g.success = WilsonInterval(success, g.trials);
  g.consistent_success = WilsonInterval(consistent, g.trials);
  g.functional_success = WilsonInterval(functional, function_tested);
  if (g.function_trials > 0) {
    for (const std::string& v : KnownFunctionalVerdicts()) g.functional_outcomes.emplace(v, 0);
  }
  g.both_pads_in_gt = WilsonInterval(in_gt, g.trials);
  g.both_pads_in_pred = WilsonInterval(in_pred, g.trials);
  if (pred_n > 0) g.contact_in_pred = pred_sum / pred_n;
  if (gt_n > 0) g.contact_in_gt = gt_sum / gt_n;
  if (agree_n > 0) g.contact_agreement = agree_sum / agree_n;
  return g;
}

std::vector<GroupStats> AggregateBy(GroupBy by, const std::vector<CheckedTrial>& trials) {
  std::map<std::string, std::vector<CheckedTrial>> groups;
  for (const CheckedTrial& t : trials) {
    const std::string& key = by == GroupBy::kAffordance ? t.trial->key.affordance
                             : by == GroupBy::kCategory ? t.trial->category
                                                        : t.trial->key.object_id;
    groups[key].push_back(t);
  }
  std::vector<GroupStats> out;
  for (const auto& [key, members] : groups) out.push_back(Aggregate(key, members));
  return out;
}

}  // namespace affordbench::metrics
