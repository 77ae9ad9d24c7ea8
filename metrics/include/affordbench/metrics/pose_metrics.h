// Pose-generation metrics. Two families, always labelled as such in reports:
//  * paper-compatible (3DAPNet, utils/eval.py at 1ec2917): 7-D distance, mCR at 0.2, mESM;
//  * AffordBench (sounder): 2F-85 control-point distance and coverage, and 6-DOF-GraspNet's
//    translation coverage at 2 cm.
// Definitions and a worked example: metrics/README.md. Poses are X_OG as
// [qx,qy,qz,qw,tx,ty,tz] (scalar-last quaternion, metres).
#pragma once

#include <Eigen/Core>
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "affordbench/core/pose.h"

namespace affordbench::metrics {

inline constexpr double kCoverageThreshold7d = 0.2;          // mCR (3DAPNet)
inline constexpr double kEsmDropAbove = 1.0;                 // mESM filter (3DAPNet)
inline constexpr double kTranslationCoverageRadius = 0.02;   // 6-DOF GraspNet, metres
inline constexpr double kControlPointCoverageRadius = 0.02;  // AffordBench, metres

// Euclidean distance between two 7-D poses after normalising each quaternion and flipping it to
// qw >= 0 (core's CanonicalizePose7): q and -q give distance 0 in rotation.
double PoseDistance7d(const Pose7& a, const Pose7& b);

// The 2F-85 control points in G (metres): the base origin and the two open pad-face centres
// (+-0.0425, 0, 0.1303): half the 85 mm stroke and the open pad-centre depth
// (core/robotiq_2f85.h).
const std::array<Eigen::Vector3d, 3>& Robotiq2f85ControlPoints();

// Mean Euclidean distance (m) between corresponding control points of two poses, minimised over
// the pad swap (a 180-degree turn about the approach axis is the same grasp for a symmetric
// 2-finger gripper).
double ControlPointDistance(const Pose7& a, const Pose7& b);

// One (object, text) pair's ground-truth and predicted poses.
struct PosePair {
  std::string object_id;
  std::string text;
  std::vector<Pose7> truth;
  std::vector<Pose7> predicted;
};

struct PairPoseMetrics {
  std::optional<double> cr;                    // share of GT with a pred within 0.2 (7-D)
  std::optional<double> esm;                   // min over all (GT, pred) of the 7-D distance
  std::optional<double> cp_coverage;           // share of GT with a pred within 2 cm (control pts)
  std::optional<double> cp_min_distance_m;     // mean over GT of the min control-point distance
  std::optional<double> translation_coverage;  // share of GT with a pred translation within 2 cm
};
PairPoseMetrics ComputePairPoseMetrics(const PosePair& pair);

struct PoseMetrics {
  int pairs = 0;             // pairs given
  int pairs_with_truth = 0;  // pairs with >= 1 GT pose (the ones CR and coverage average over)
  // Paper-compatible.
  std::optional<double> mcr;   // mean CR over pairs with truth (no prediction: CR = 0)
  std::optional<double> mesm;  // mean ESM over pairs with ESM <= 1.0
  int esm_pairs = 0;           // pairs in mESM
  int esm_dropped = 0;         // pairs with ESM > 1.0 (dropped, as the official code does)
  // AffordBench.
  std::optional<double> cp_coverage;
  std::optional<double> cp_min_distance_m;  // over pairs with truth and predictions
  std::optional<double> translation_coverage;
};
PoseMetrics ComputePoseMetrics(const std::vector<PosePair>& pairs);

}  // namespace affordbench::metrics
