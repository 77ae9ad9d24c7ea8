// Synthetic 3DAP-style samples for engine tests: boxes with a labelled top half ("grasp",
// grasped from above) and a labelled bottom half ("contain", grasped from the side).
#pragma once

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "affordbench/core/dataset.h"
#include "affordbench/core/random.h"

namespace affordbench::engine::testing {

inline Pose7 TopDownGrasp(double yaw, double top_z) {
  // R = Rz(yaw) * Rx(pi): +z of G points down (-z of O). Quaternion (x, y, z, w).
  const double c = std::cos(yaw / 2), s = std::sin(yaw / 2);
  return {c, s, 0.0, 0.0, 0.0, 0.0, top_z + 0.10};
}

inline Pose7 SideGrasp(double x_face, double z) {
  // Rotation of +90 deg about y: +z of G points along +x of O.
  const double h = std::sqrt(0.5);
  return {0.0, h, 0.0, h, x_face - 0.10, 0.0, z};
}

inline DatasetSample MakeBoxSample(int index, int n_points, uint64_t seed) {
  Rng rng(DeriveSeed(seed, {static_cast<uint64_t>(index)}));
  const double sx = rng.Uniform(0.05, 0.10), sy = rng.Uniform(0.05, 0.10),
               sz = rng.Uniform(0.08, 0.20);
  DatasetSample sample;
  sample.entry.id = "box" + std::to_string(index);
  sample.entry.category = "box";
  sample.entry.split = "train";
  AffordanceLabels grasp{"grasp", true, {}, {}}, contain{"contain", false, {}, {}};
  for (int i = 0; i < n_points; ++i) {
    // Uniform-ish surface samples: pick a face, then a point on it.
    Eigen::Vector3f p(static_cast<float>(rng.Uniform(-sx / 2, sx / 2)),
                      static_cast<float>(rng.Uniform(-sy / 2, sy / 2)),
                      static_cast<float>(rng.Uniform(0, sz)));
    const int face = static_cast<int>(rng.UniformInt(6));
    if (face == 0) p.x() = static_cast<float>(-sx / 2);
    if (face == 1) p.x() = static_cast<float>(sx / 2);
    if (face == 2) p.y() = static_cast<float>(-sy / 2);
    if (face == 3) p.y() = static_cast<float>(sy / 2);
    if (face == 4) p.z() = 0.0f;
    if (face == 5) p.z() = static_cast<float>(sz);
    sample.cloud.points.push_back(p);
    const bool top = p.z() > sz / 2;
    grasp.region.push_back(top);
    contain.region.push_back(!top);
  }
  grasp.grasp_region = grasp.region;
  contain.grasp_region = grasp.region;
  sample.cloud.affordances = {grasp, contain};
  for (int k = 0; k < 8; ++k) {
    sample.poses["grasp"].push_back(TopDownGrasp(k * M_PI / 8, sz));
    sample.poses["contain"].push_back(SideGrasp(-sx / 2, sz * (0.15 + 0.05 * k)));
  }
  // Candidates as a dataset's grasps file lists them: the verified poses of both texts, then
  // eight misses 15 cm above the box (the grasp evaluator's negatives).
  for (const char* text : {"grasp", "contain"}) {
    for (const Pose7& pose : sample.poses[text]) {
      sample.candidate_served[text].push_back(static_cast<int>(sample.candidate_poses.size()));
      sample.candidate_poses.push_back(pose);
    }
  }
  for (int k = 0; k < 8; ++k) sample.candidate_poses.push_back(TopDownGrasp(k * M_PI / 8, sz + 0.15));
  return sample;
}

inline std::vector<DatasetSample> MakeBoxDataset(int count, int n_points, uint64_t seed) {
  std::vector<DatasetSample> out;
  for (int i = 0; i < count; ++i) out.push_back(MakeBoxSample(i, n_points, seed));
  return out;
}

inline std::string TempPath(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / "affordbench_engine_tests";
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

}  // namespace affordbench::engine::testing
