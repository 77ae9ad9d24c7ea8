// Ranking metrics for binary scores (the grasp evaluator's figures in `affordbench evaluate`).
// Core + standard library only, like the paper's metrics beside it (affordbench_metrics_core).
#pragma once

#include <cstdint>
#include <vector>

namespace affordbench::metrics {

// Average precision: the mean, over the positives, of the precision among all rows scored at
// least as high as that positive (sklearn's average_precision_score: ties share one threshold,
// so the order of tied rows does not matter). `labels` 0/1, same length as `scores`. 0 when
// there is no positive.
double AveragePrecision(const std::vector<float>& scores, const std::vector<uint8_t>& labels);

// The share of rows whose (score >= threshold) equals their label.
double ThresholdAccuracy(const std::vector<float>& scores, const std::vector<uint8_t>& labels,
                         float threshold);

}  // namespace affordbench::metrics
