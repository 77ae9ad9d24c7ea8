// Small statistics shared by the commands that print timings and the runner's summary.
#pragma once

#include <vector>

namespace affordbench {

// The median: the middle value, or the mean of the two middle values for an even count;
// 0 for no values.
double Median(std::vector<double> values);

}  // namespace affordbench
