#include "eval_metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "affordbench/core/error.h"

namespace affordbench::engine {

void AffordanceMetricAccumulator::Add(const std::string& text,
                                      const std::vector<uint8_t>& predicted,
                                      const std::vector<uint8_t>& truth) {
  if (predicted.size() != truth.size()) {
    throw InputError("", "labels." + text, "prediction and label sizes differ");
  }
  Counts& c = per_text_[text];
  for (size_t i = 0; i < truth.size(); ++i) {
    const bool p = predicted[i] != 0, t = truth[i] != 0;
    c.tp += p && t;
    c.tn += !p && !t;
    c.fp += p && !t;
    c.fn += !p && t;
  }
  ++pairs_;
}

void AffordanceMetricAccumulator::Finish(EvaluationMetrics* out) const {
  int64_t correct = 0, total = 0;
  double acc_sum = 0, iou_sum = 0;
  int acc_n = 0, iou_n = 0;
  for (const auto& [text, c] : per_text_) {
    const int64_t n = c.tp + c.tn + c.fp + c.fn;
    correct += c.tp + c.tn;
    total += n;
    if (n > 0) {
      acc_sum += double(c.tp + c.tn) / n;
      ++acc_n;
    }
    const int64_t uni = c.tp + c.fp + c.fn;
    if (uni > 0) {
      const double iou = double(c.tp) / uni;
      iou_sum += iou;
      ++iou_n;
      out->iou_per_affordance[text] = 100.0 * iou;
    }
  }
  out->pairs = pairs_;
  out->acc = total > 0 ? 100.0 * correct / total : 0.0;
  out->macc = acc_n > 0 ? 100.0 * acc_sum / acc_n : 0.0;
  out->miou = iou_n > 0 ? 100.0 * iou_sum / iou_n : 0.0;
}

double PoseDistance7(const Pose7& a, const Pose7& b) {
  double s = 0;
  for (int k = 0; k < 7; ++k) s += (a[k] - b[k]) * (a[k] - b[k]);
  return std::sqrt(s);
}

void PoseMetricAccumulator::Add(const std::vector<Pose7>& truth_in,
                                const std::vector<Pose7>& predicted) {
  if (truth_in.empty() || predicted.empty()) return;
  std::vector<Pose7> truth;
  for (const Pose7& p : truth_in) truth.push_back(CanonicalizePose7(p));
  int covered = 0;
  double esm = std::numeric_limits<double>::infinity();
  for (const Pose7& g : truth) {
    double best = std::numeric_limits<double>::infinity();
    for (const Pose7& p : predicted) best = std::min(best, PoseDistance7(g, p));
    covered += best <= 0.2;
    esm = std::min(esm, best);
  }
  cr_.push_back(double(covered) / truth.size());
  esm_.push_back(esm);
}

void PoseMetricAccumulator::Finish(EvaluationMetrics* out) const {
  out->pose_pairs = static_cast<int>(cr_.size());
  double cr = 0, esm = 0;
  int kept = 0;
  for (double v : cr_) cr += v;
  for (double v : esm_) {
    if (v <= 1.0) {
      esm += v;
      ++kept;
    }
  }
  out->mcr = cr_.empty() ? 0.0 : 100.0 * cr / cr_.size();
  out->mesm = kept > 0 ? esm / kept : std::nan("");  // no pair within 1.0
  out->mesm_pairs = kept;
}

}  // namespace affordbench::engine
