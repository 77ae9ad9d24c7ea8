// Grasp poses and their 7-D encoding.
//
// Frames (Drake monogram notation): X_OG is the pose of the gripper base frame G in the object
// frame O. G approaches along +z and closes along +-x (the ACRONYM / 3DAPNet convention).
// The 7-D vector is [qx, qy, qz, qw, tx, ty, tz]: quaternion in (x, y, z, w) order, scalar
// LAST, as 3DAPNet's files and scipy's as_quat() write it; translation in metres.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <string>

namespace affordbench {

/// [qx, qy, qz, qw, tx, ty, tz]; quaternion scalar-last.
using Pose7 = std::array<double, 7>;

/// Builds X_OG from a 7-D pose. The quaternion is normalised; a zero-length or non-finite
/// quaternion, or a non-finite translation, throws InputError(source, "pose", ...).
Eigen::Isometry3d PoseFromXyzwXyz(const Pose7& pose, const std::string& source = "pose");

/// Encodes X_OG as [qx,qy,qz,qw,tx,ty,tz] with qw >= 0 (q and -q are the same rotation).
Pose7 XyzwXyzFromPose(const Eigen::Isometry3d& X_OG);

/// Returns the pose with the quaternion normalised and its sign flipped so that qw >= 0.
/// Ties (qw == 0) are broken on the first non-zero component being positive, so the result is
/// unique for every rotation.
Pose7 CanonicalizePose7(const Pose7& pose);

/// Parses "qx qy qz qw tx ty tz" (spaces or commas). Throws InputError naming `source`.
Pose7 ParsePose7(const std::string& text, const std::string& source = "--pose");

/// Franka-hand (6-DOF GraspNet / 3DAPNet) poses place the TCP 0.1034 m along +z of G; the 2F-85
/// pad centre (open) is robotiq_2f85::kPadCentreDepthOpenM = 0.1303 m along +z. Converting a
/// Franka-convention X_OG to the 2F-85 moves the base back along its own approach axis by the
/// difference (0.0269 m), keeping the orientation, so that both grippers' grasp centres
/// coincide.
inline constexpr double kFrankaTcpDepth = 0.1034;
Eigen::Isometry3d FrankaToRobotiq2f85(const Eigen::Isometry3d& X_OG_franka);
Eigen::Isometry3d Robotiq2f85ToFranka(const Eigen::Isometry3d& X_OG_robotiq);

}  // namespace affordbench
