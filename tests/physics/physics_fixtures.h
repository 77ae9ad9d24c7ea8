// Small objects with analytic mass properties, built in the test (no mesh files), and the
// common grasp poses.
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <memory>
#include <string>

#include "affordbench/sim/gripper.h"
#include "affordbench/sim/object.h"

namespace affordbench::testing {

inline std::shared_ptr<const GripperModel> ShippedGripper() {
  static const auto model = GripperModel::Load(std::string(AFFORDBENCH_SOURCE_DIR) +
                                               "/assets/grippers/robotiq_2f85/robotiq_2f85.urdf");
  return model;
}

// A solid box centred on O, edges along O's axes (full sizes in metres).
inline ObjectAsset BoxAsset(const Eigen::Vector3d& size, double density = 150.0) {
  ObjectAsset a;
  a.name = "box";
  ConvexPart part;
  const Eigen::Vector3d h = 0.5 * size;
  for (int i = 0; i < 8; ++i) {
    part.hull_vertices.emplace_back((i & 1) ? h.x() : -h.x(), (i & 2) ? h.y() : -h.y(),
                                    (i & 4) ? h.z() : -h.z());
  }
  a.parts.push_back(part);
  a.density_kg_m3 = density;
  a.volume_m3 = size.prod();
  a.mass_kg = density * a.volume_m3;
  a.I_Cm_O = Eigen::Matrix3d::Zero();
  a.I_Cm_O(0, 0) = a.mass_kg / 12 * (size.y() * size.y() + size.z() * size.z());
  a.I_Cm_O(1, 1) = a.mass_kg / 12 * (size.x() * size.x() + size.z() * size.z());
  a.I_Cm_O(2, 2) = a.mass_kg / 12 * (size.x() * size.x() + size.y() * size.y());
  a.bounds_O = Eigen::AlignedBox3d(-h, h);
  return a;
}

// A solid cylinder about O's z axis, centred on O (hull of `segments`-gon prism).
inline ObjectAsset CylinderAsset(double radius, double height, int segments = 32,
                                 double density = 150.0) {
  ObjectAsset a;
  a.name = "cylinder";
  ConvexPart part;
  for (int i = 0; i < segments; ++i) {
    const double phi = 2.0 * M_PI * i / segments;
    for (double z : {-0.5 * height, 0.5 * height}) {
      part.hull_vertices.emplace_back(radius * std::cos(phi), radius * std::sin(phi), z);
    }
  }
  a.parts.push_back(part);
  a.density_kg_m3 = density;
  a.volume_m3 = M_PI * radius * radius * height;
  a.mass_kg = density * a.volume_m3;
  a.I_Cm_O = Eigen::Matrix3d::Zero();
  a.I_Cm_O(0, 0) = a.I_Cm_O(1, 1) = a.mass_kg * (3 * radius * radius + height * height) / 12;
  a.I_Cm_O(2, 2) = a.mass_kg * radius * radius / 2;
  a.bounds_O = Eigen::AlignedBox3d(Eigen::Vector3d(-radius, -radius, -0.5 * height),
                                   Eigen::Vector3d(radius, radius, 0.5 * height));
  return a;
}

// Gripper above O looking down (+z of G = -z of O), closing along O's x; base at height
// `base_height` above the point (x, y) of O.
inline Eigen::Isometry3d TopDownPose(double base_height, double x = 0.0, double y = 0.0) {
  Eigen::Isometry3d X_OG = Eigen::Isometry3d::Identity();
  X_OG.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  X_OG.translation() = Eigen::Vector3d(x, y, base_height);
  return X_OG;
}

}  // namespace affordbench::testing
