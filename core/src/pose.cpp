#include "affordbench/core/pose.h"

#include <cmath>
#include <sstream>
#include <vector>

#include "affordbench/core/error.h"
#include "affordbench/core/robotiq_2f85.h"

namespace affordbench {

Eigen::Isometry3d PoseFromXyzwXyz(const Pose7& pose, const std::string& source) {
  for (double v : pose) {
    if (!std::isfinite(v))
      throw InputError(source, "pose", "contains a non-finite value (NaN or Inf)");
  }
  const Eigen::Quaterniond q(pose[3], pose[0], pose[1], pose[2]);  // Eigen ctor is (w, x, y, z)
  const double norm = q.norm();
  if (!(norm > 1e-9)) {
    throw InputError(source, "pose",
                     "quaternion (qx qy qz qw) has zero length; expected a rotation");
  }
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = q.normalized().toRotationMatrix();
  X.translation() = Eigen::Vector3d(pose[4], pose[5], pose[6]);
  return X;
}

Pose7 CanonicalizePose7(const Pose7& pose) {
  Pose7 out = pose;
  const double norm =
      std::sqrt(pose[0] * pose[0] + pose[1] * pose[1] + pose[2] * pose[2] + pose[3] * pose[3]);
  if (norm > 0) {
    for (int i = 0; i < 4; ++i) out[i] /= norm;
  }
  // Sign: qw > 0; if qw == 0, the first non-zero of (qx, qy, qz) positive.
  double key = out[3];
  for (int i = 0; key == 0.0 && i < 3; ++i) key = out[i];
  if (key < 0) {
    for (int i = 0; i < 4; ++i) out[i] = -out[i];
  }
  return out;
}

Pose7 XyzwXyzFromPose(const Eigen::Isometry3d& X_OG) {
  const Eigen::Quaterniond q(X_OG.rotation());
  const Eigen::Vector3d p = X_OG.translation();
  return CanonicalizePose7({q.x(), q.y(), q.z(), q.w(), p.x(), p.y(), p.z()});
}

Pose7 ParsePose7(const std::string& text, const std::string& source) {
  std::string cleaned = text;
  for (char& c : cleaned) {
    if (c == ',' || c == '[' || c == ']') c = ' ';
  }
  std::istringstream in(cleaned);
  std::vector<double> values;
  std::string token;
  while (in >> token) {
    try {
      size_t used = 0;
      const double v = std::stod(token, &used);
      if (used != token.size()) throw std::invalid_argument(token);
      values.push_back(v);
    } catch (const std::exception&) {
      throw InputError(source, "pose",
                       "'" + token + "' is not a number; expected \"qx qy qz qw tx ty tz\"");
    }
  }
  if (values.size() != 7) {
    throw InputError(source, "pose",
                     "expected 7 numbers \"qx qy qz qw tx ty tz\" (quaternion x,y,z,w then "
                     "translation in metres), got " +
                         std::to_string(values.size()));
  }
  Pose7 pose;
  for (int i = 0; i < 7; ++i) pose[i] = values[i];
  PoseFromXyzwXyz(pose, source);  // validates finiteness and quaternion length
  return pose;
}

Eigen::Isometry3d FrankaToRobotiq2f85(const Eigen::Isometry3d& X_OG_franka) {
  Eigen::Isometry3d X = X_OG_franka;
  const Eigen::Vector3d approach_O = X_OG_franka.rotation().col(2);
  X.translation() -= (robotiq_2f85::kPadCentreDepthOpenM - kFrankaTcpDepth) * approach_O;
  return X;
}

Eigen::Isometry3d Robotiq2f85ToFranka(const Eigen::Isometry3d& X_OG_robotiq) {
  Eigen::Isometry3d X = X_OG_robotiq;
  const Eigen::Vector3d approach_O = X_OG_robotiq.rotation().col(2);
  X.translation() += (robotiq_2f85::kPadCentreDepthOpenM - kFrankaTcpDepth) * approach_O;
  return X;
}

}  // namespace affordbench
