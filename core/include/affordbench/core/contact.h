// The one pad-contact type: what a trial measures (sim's TrialResult), what the store and the
// reports read (metrics' TrialRecord) and what a dataset's grasps file keeps (core's
// GraspCandidateRecord) are the same four fields, so they are one struct and no copy converts.
#pragma once

#include <Eigen/Core>

namespace affordbench {

/// One contact of a 2F-85 pad with the object, at a step of a trial.
struct PadContact {
  int pad = 0;                                    // 0 = left (-x of G), 1 = right (+x of G)
  Eigen::Vector3d p_O = Eigen::Vector3d::Zero();  // contact point on the object, O frame (m)
  Eigen::Vector3d n_O = Eigen::Vector3d::Zero();  // unit normal, O frame, into the object
  double impulse = 0.0;                           // normal impulse over the last step (N s)
};

}  // namespace affordbench
