#include "affordbench/metrics/pose_metrics.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

#include "affordbench/core/robotiq_2f85.h"

namespace affordbench::metrics {
namespace {

// X_OG with the quaternion normalised; a zero quaternion is treated as identity rotation so
// that a degenerate prediction is far from everything rather than an exception mid-report.
Eigen::Isometry3d ToIsometry(const Pose7& pose) {
  Eigen::Quaterniond q(pose[3], pose[0], pose[1], pose[2]);  // Eigen ctor is (w, x, y, z)
  const double n = q.norm();
  q = n > 1e-12 ? Eigen::Quaterniond(q.coeffs() / n) : Eigen::Quaterniond::Identity();
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = q.toRotationMatrix();
  X.translation() = Eigen::Vector3d(pose[4], pose[5], pose[6]);
  return X;
}

template <typename Distance>
double MinDistance(const Pose7& truth, const std::vector<Pose7>& predicted, Distance d) {
  double best = std::numeric_limits<double>::infinity();
  for (const Pose7& p : predicted) best = std::min(best, d(truth, p));
  return best;
}

double TranslationDistance(const Pose7& a, const Pose7& b) {
  return std::sqrt((a[4] - b[4]) * (a[4] - b[4]) + (a[5] - b[5]) * (a[5] - b[5]) +
                   (a[6] - b[6]) * (a[6] - b[6]));
}

}  // namespace

double PoseDistance7d(const Pose7& a, const Pose7& b) {
  const Pose7 ca = CanonicalizePose7(a), cb = CanonicalizePose7(b);
  double s = 0;
  for (int i = 0; i < 7; ++i) s += (ca[i] - cb[i]) * (ca[i] - cb[i]);
  return std::sqrt(s);
}

const std::array<Eigen::Vector3d, 3>& Robotiq2f85ControlPoints() {
  static const std::array<Eigen::Vector3d, 3> points = {
      Eigen::Vector3d(0, 0, 0),
      Eigen::Vector3d(-robotiq_2f85::kStrokeM / 2, 0, robotiq_2f85::kPadCentreDepthOpenM),
      Eigen::Vector3d(robotiq_2f85::kStrokeM / 2, 0, robotiq_2f85::kPadCentreDepthOpenM)};
  return points;
}

double ControlPointDistance(const Pose7& a, const Pose7& b) {
  const Eigen::Isometry3d Xa = ToIsometry(a), Xb = ToIsometry(b);
  const auto& c = Robotiq2f85ControlPoints();
  std::array<Eigen::Vector3d, 3> pa, pb;
  for (int i = 0; i < 3; ++i) {
    pa[i] = Xa * c[i];
    pb[i] = Xb * c[i];
  }
  const double direct =
      ((pa[0] - pb[0]).norm() + (pa[1] - pb[1]).norm() + (pa[2] - pb[2]).norm()) / 3;
  const double swapped =
      ((pa[0] - pb[0]).norm() + (pa[1] - pb[2]).norm() + (pa[2] - pb[1]).norm()) / 3;
  return std::min(direct, swapped);
}

PairPoseMetrics ComputePairPoseMetrics(const PosePair& pair) {
  PairPoseMetrics m;
  if (pair.truth.empty()) return m;  // nothing to cover: every metric undefined
  int covered = 0, cp_covered = 0, t_covered = 0;
  double esm = std::numeric_limits<double>::infinity(), cp_sum = 0;
  for (const Pose7& t : pair.truth) {
    if (pair.predicted.empty()) break;
    const double d = MinDistance(t, pair.predicted, PoseDistance7d);
    const double dcp = MinDistance(t, pair.predicted, ControlPointDistance);
    const double dt = MinDistance(t, pair.predicted, TranslationDistance);
    esm = std::min(esm, d);
    if (d <= kCoverageThreshold7d) ++covered;
    if (dcp <= kControlPointCoverageRadius) ++cp_covered;
    if (dt <= kTranslationCoverageRadius) ++t_covered;
    cp_sum += dcp;
  }
  const double n = static_cast<double>(pair.truth.size());
  m.cr = covered / n;
  m.cp_coverage = cp_covered / n;
  m.translation_coverage = t_covered / n;
  if (!pair.predicted.empty()) {
    m.esm = esm;
    m.cp_min_distance_m = cp_sum / n;
  }
  return m;
}

PoseMetrics ComputePoseMetrics(const std::vector<PosePair>& pairs) {
  PoseMetrics m;
  double cr = 0, esm = 0, cpc = 0, cpd = 0, tc = 0;
  int cpd_n = 0;
  for (const PosePair& pair : pairs) {
    ++m.pairs;
    const PairPoseMetrics p = ComputePairPoseMetrics(pair);
    if (!p.cr) continue;
    ++m.pairs_with_truth;
    cr += *p.cr;
    cpc += *p.cp_coverage;
    tc += *p.translation_coverage;
    if (p.cp_min_distance_m) {
      cpd += *p.cp_min_distance_m;
      ++cpd_n;
    }
    if (p.esm) {
      if (*p.esm > kEsmDropAbove) {
        ++m.esm_dropped;
      } else {
        esm += *p.esm;
        ++m.esm_pairs;
      }
    }
  }
  if (m.pairs_with_truth > 0) {
    m.mcr = cr / m.pairs_with_truth;
    m.cp_coverage = cpc / m.pairs_with_truth;
    m.translation_coverage = tc / m.pairs_with_truth;
  }
  if (m.esm_pairs > 0) m.mesm = esm / m.esm_pairs;
  if (cpd_n > 0) m.cp_min_distance_m = cpd / cpd_n;
  return m;
}

}  // namespace affordbench::metrics
