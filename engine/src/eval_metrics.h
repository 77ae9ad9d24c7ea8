// The paper's affordance and pose metrics, as DESIGN.md defines them (torch-free; candidates to
// move to core/ so that metrics/ and engine/ share one implementation).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "affordbench/core/pose.h"
#include "affordbench/engine/engine.h"

namespace affordbench::engine {

// Acc: pooled point accuracy over all pairs. mAcc: per affordance text, pooled binary accuracy
// (TP+TN)/points, averaged over texts. mIoU: per text, pooled foreground IoU TP/(TP+FP+FN),
// averaged (unweighted) over texts with a non-empty union.
class AffordanceMetricAccumulator {
 public:
  void Add(const std::string& text, const std::vector<uint8_t>& predicted,
           const std::vector<uint8_t>& truth);
  void Finish(EvaluationMetrics* out) const;

 private:
  struct Counts {
    int64_t tp = 0, tn = 0, fp = 0, fn = 0;
  };
  std::map<std::string, Counts> per_text_;
  int pairs_ = 0;
};

// Per pair: D = 7-D Euclidean distances between GT (canonicalised qw >= 0) and predicted poses.
// CR = share of GT poses with some prediction within 0.2; ESM = min over all (GT, pred).
// mCR = mean CR over pairs; mESM = mean ESM over pairs with ESM <= 1.0.
class PoseMetricAccumulator {
 public:
  void Add(const std::vector<Pose7>& truth, const std::vector<Pose7>& predicted);
  void Finish(EvaluationMetrics* out) const;

 private:
  std::vector<double> cr_, esm_;
};

double PoseDistance7(const Pose7& a, const Pose7& b);

}  // namespace affordbench::engine
