// Offscreen pictures for reports: a point cloud (coloured per point) and 2F-85 glyphs at grasp
// poses, rendered headless with OSMesa (software GL, no display, works in CI), and PNG encoding.
//
// Frames: everything is given in the object frame O (z up for procedural objects). A glyph's
// pose is X_OG, the 2F-85 base G in O; G approaches along +z and closes along +-x.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "affordbench/core/robotiq_2f85.h"

namespace affordbench::render {

struct Rgb {
  uint8_t r = 0, g = 0, b = 0;
  bool operator==(const Rgb& o) const { return r == o.r && g == o.g && b == o.b; }
};

// An 8-bit RGB image, rows top-down.
struct Image {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgb;  // (height x width x 3)
  Rgb At(int x, int y) const {
    const size_t i = (static_cast<size_t>(y) * width + x) * 3;
    return {rgb[i], rgb[i + 1], rgb[i + 2]};
  }
};

struct ColouredPoint {
  Eigen::Vector3f p_O = Eigen::Vector3f::Zero();  // O frame, metres
  Rgb colour;
};

// A simplified Robotiq 2F-85 (boxes: housing, palm bar, two fingers, two pads).
struct GripperGlyph {
  Eigen::Isometry3d X_OG = Eigen::Isometry3d::Identity();
  double opening_m = robotiq_2f85::kStrokeM;  // pad face gap; the pads move forward as it closes
  Rgb colour{60, 60, 60};
  // false: the housing is drawn as a 12 mm stem, so that several glyphs around an object do
  // not hide it; true: the housing box at its real size (66 x 60 mm).
  bool full_body = false;
};

struct Scene {
  std::vector<ColouredPoint> points;
  float point_size_px = 5.0f;
  std::vector<GripperGlyph> grippers;
  Rgb background{246, 247, 249};
  // Camera on a sphere around the scene, looking at its centre, z up.
  double azimuth_deg = 35.0;    // about +z, from +x
  double elevation_deg = 25.0;  // above the xy plane
  double field_of_view_deg = 30.0;
  // true: fit the view to the points and the grippers' palms, fingers and pads (housings may
  // be cut off, so the object stays large); false: fit to everything.
  bool fit_points_and_pads = true;
};

// Renders the scene into a width x height image. Throws InputError for a non-positive or
// huge size and std::runtime_error if OSMesa cannot create a context. Serialised internally
// (one OSMesa context at a time), so safe to call from several threads.
Image RenderScene(const Scene& scene, int width, int height);

// PNG (8-bit RGB, no interlace) file content. Throws std::runtime_error on libpng failure.
std::string EncodePng(const Image& image);

// Pixels whose colour differs from `colour` (the "is it blank?" check).
int64_t CountPixelsUnlike(const Image& image, Rgb colour);

// The glyph's boxes in G: centre and half extents (metres), for a given opening.
struct GlyphBox {
  Eigen::Vector3d centre_G;
  Eigen::Vector3d half_extent;
};
std::vector<GlyphBox> Robotiq2f85GlyphBoxes(double opening_m);

}  // namespace affordbench::render
