#include "affordbench/metrics/ranking_metrics.h"

#include <algorithm>
#include <numeric>
#include <stdexcept>

namespace affordbench::metrics {

double AveragePrecision(const std::vector<float>& scores, const std::vector<uint8_t>& labels) {
  if (scores.size() != labels.size()) {
    throw std::invalid_argument("AveragePrecision: scores and labels differ in length");
  }
  std::vector<size_t> order(scores.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return scores[a] > scores[b]; });
  const long positives = std::count_if(labels.begin(), labels.end(), [](uint8_t l) { return l; });
  if (positives == 0) return 0.0;
  // Walk the thresholds (distinct scores, descending): AP = sum (R_k - R_{k-1}) P_k.
  double ap = 0.0;
  long true_positives = 0, seen = 0;
  for (size_t i = 0; i < order.size();) {
    size_t j = i;
    long tp_here = 0;
    while (j < order.size() && scores[order[j]] == scores[order[i]]) {
      tp_here += labels[order[j]] ? 1 : 0;
      ++j;
    }
    seen += static_cast<long>(j - i);
    true_positives += tp_here;
    ap += static_cast<double>(tp_here) / positives * (static_cast<double>(true_positives) / seen);
    i = j;
  }
  return ap;
}

double ThresholdAccuracy(const std::vector<float>& scores, const std::vector<uint8_t>& labels,
                         float threshold) {
  if (scores.size() != labels.size()) {
    throw std::invalid_argument("ThresholdAccuracy: scores and labels differ in length");
  }
  if (scores.empty()) return 0.0;
  long right = 0;
  for (size_t i = 0; i < scores.size(); ++i) {
    right += ((scores[i] >= threshold) == (labels[i] != 0)) ? 1 : 0;
  }
  return static_cast<double>(right) / static_cast<double>(scores.size());
}

}  // namespace affordbench::metrics
