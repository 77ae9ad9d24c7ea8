// Labelled point clouds (3DAP style): N points in O, and for each affordance text a per-point
// 0/1 label for its region (what the text refers to; the affordance map's ground truth) and
// its grasp region (where the pads should touch to enable it; equal to the region for
// grasp-type words). Stored as PLY (see core/README.md for the exact layout), readable by
// Open3D and CloudCompare.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

namespace affordbench {

/// One affordance text of a cloud: its region and grasp region, one 0/1 label per point.
struct AffordanceLabels {
  std::string text;                   // natural-language affordance, e.g. "wrap grasp"
  bool grasp_type = true;             // the word *is* a grasp (grasp, open, lift, wrap grasp...)
  std::vector<uint8_t> region;        // (n_points) 0/1: the text's region
  std::vector<uint8_t> grasp_region;  // (n_points) 0/1: where the pads should touch
};

/// A labelled cloud (file comment above): points in O, optional normals, affordance labels.
struct LabelledCloud {
  std::vector<Eigen::Vector3f> points;   // (n_points) O frame, metres
  std::vector<Eigen::Vector3f> normals;  // (n_points) unit outward normals, or empty
  std::vector<AffordanceLabels> affordances;

  size_t size() const { return points.size(); }
  /// Index of the affordance with this exact text, or -1.
  int FindAffordance(const std::string& text) const;
};

/// Writes binary little-endian PLY atomically. Throws InputError naming the path on I/O error.
void WriteCloudPly(const std::string& path, const LabelledCloud& cloud);

/// Reads ASCII or binary PLY with at least float/double x, y, z (labels and normals optional).
/// Throws InputError naming the file and what was wrong (bad header, truncated data, non-finite
/// coordinates, label values other than 0/1, too many points).
LabelledCloud ReadCloudPly(const std::string& path, size_t max_points = 1000000);

}  // namespace affordbench
