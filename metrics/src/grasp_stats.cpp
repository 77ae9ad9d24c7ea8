#include "affordbench/metrics/grasp_stats.h"

#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <algorithm>
#include <cmath>

#include "affordbench/core/error.h"

namespace affordbench::metrics {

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

  // Impulse weights; if every impulse is zero (e.g. a resting contact reported without force),
  // each contact counts once instead.
  double total_impulse = 0;
  for (const ContactRecord& c : contacts) total_impulse += std::max(0.0, c.impulse);
  const bool by_count = !(total_impulse > 0);
  auto weight = [&](const ContactRecord& c) { return by_count ? 1.0 : std::max(0.0, c.impulse); };

  double w_all = 0, w_pred = 0, w_gt = 0, w_matched = 0, w_agree = 0;
  double pad_w[2] = {0, 0}, pad_pred[2] = {0, 0}, pad_gt[2] = {0, 0};
  int pad_contacts[2] = {0, 0};
  for (const ContactRecord& c : contacts) {
    const double w = weight(c);
    const int j = cloud.Nearest(c.p_O);
    const bool in_pred = j >= 0 && !predicted.empty() && predicted[j];
    const bool in_gt = j >= 0 && !gt_grasp_region.empty() && gt_grasp_region[j];
    w_all += w;
    if (in_pred) w_pred += w;
    if (in_gt) w_gt += w;
    if (j >= 0) {
      ++check.matched;
      w_matched += w;
      if (!predicted.empty() && !gt_region.empty() && (predicted[j] != 0) == (gt_region[j] != 0)) {
        w_agree += w;
      }
    }
    if (c.pad == 0 || c.pad == 1) {
      ++pad_contacts[c.pad];
      pad_w[c.pad] += w;
      if (in_pred) pad_pred[c.pad] += w;
      if (in_gt) pad_gt[c.pad] += w;
    }
  }
  if (w_all > 0) {
    if (!predicted.empty()) check.share_in_pred = w_pred / w_all;
    if (!gt_grasp_region.empty()) check.share_in_gt = w_gt / w_all;
  }
  if (w_matched > 0 && !predicted.empty() && !gt_region.empty())
    check.agreement = w_agree / w_matched;
  // A pad is inside a region when at least half of its (weighted) contacts are. A pad whose
  // contacts carry no impulse while the other pad's do is not holding anything: not inside.
  auto pad_inside = [&](const double* in, int pad, bool have_mask) {
    return have_mask && pad_contacts[pad] > 0 && pad_w[pad] > 0 && in[pad] >= 0.5 * pad_w[pad];
  };
  check.both_pads_in_pred =
      pad_inside(pad_pred, 0, !predicted.empty()) && pad_inside(pad_pred, 1, !predicted.empty());
  check.both_pads_in_gt = pad_inside(pad_gt, 0, !gt_grasp_region.empty()) &&
                          pad_inside(pad_gt, 1, !gt_grasp_region.empty());
  return check;
}

GroupStats Aggregate(const std::string& name, const std::vector<CheckedTrial>& trials) {
  GroupStats g;
  g.name = name;
  for (const std::string& o : KnownOutcomes()) g.outcomes[o] = 0;
  int64_t success = 0, consistent = 0, in_gt = 0, in_pred = 0;
  double pred_sum = 0, gt_sum = 0, agree_sum = 0;
  int64_t pred_n = 0, gt_n = 0, agree_n = 0;
  for (const CheckedTrial& t : trials) {
    ++g.trials;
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
