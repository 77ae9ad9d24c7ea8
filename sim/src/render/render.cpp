#include "affordbench/sim/render.h"

#include <GL/gl.h>
#include <GL/osmesa.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <stdexcept>

#include "affordbench/core/error.h"
#include "affordbench/core/robotiq_2f85.h"
#include "offscreen.h"

namespace affordbench::render {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Column-major 4x4 for glLoadMatrixd.
using Mat4 = Eigen::Matrix<double, 4, 4, Eigen::ColMajor>;

Mat4 LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  const Eigen::Vector3d f = (target - eye).normalized();
  Eigen::Vector3d s = f.cross(up);
  if (s.norm() < 1e-9) s = f.cross(Eigen::Vector3d::UnitY());
  s.normalize();
  const Eigen::Vector3d u = s.cross(f);
  Mat4 m = Mat4::Identity();
  m.block<1, 3>(0, 0) = s.transpose();
  m.block<1, 3>(1, 0) = u.transpose();
  m.block<1, 3>(2, 0) = -f.transpose();
  m(0, 3) = -s.dot(eye);
  m(1, 3) = -u.dot(eye);
  m(2, 3) = f.dot(eye);
  return m;
}

Mat4 Perspective(double fovy_rad, double aspect, double near, double far) {
  const double t = 1.0 / std::tan(fovy_rad / 2);
  Mat4 m = Mat4::Zero();
  m(0, 0) = t / aspect;
  m(1, 1) = t;
  m(2, 2) = (far + near) / (near - far);
  m(2, 3) = 2 * far * near / (near - far);
  m(3, 2) = -1;
  return m;
}

void DrawBox(const GlyphBox& box) {
  const Eigen::Vector3d& c = box.centre_G;
  const Eigen::Vector3d& h = box.half_extent;
  glBegin(GL_QUADS);
  for (int axis = 0; axis < 3; ++axis) {
    for (int sign = -1; sign <= 1; sign += 2) {
      Eigen::Vector3d n = Eigen::Vector3d::Zero();
      n[axis] = sign;
      const int a = (axis + 1) % 3, b = (axis + 2) % 3;
      glNormal3d(n.x(), n.y(), n.z());
      // Counter-clockwise seen from outside.
      const double corners[4][2] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
      for (int k = 0; k < 4; ++k) {
        const int kk = sign > 0 ? k : 3 - k;
        Eigen::Vector3d p = c;
        p[axis] += sign * h[axis];
        p[a] += corners[kk][0] * h[a];
        p[b] += corners[kk][1] * h[b];
        glVertex3d(p.x(), p.y(), p.z());
      }
    }
  }
  glEnd();
}

}  // namespace

std::vector<GlyphBox> Robotiq2f85GlyphBoxes(double opening_m) {
  namespace r2f85 = robotiq_2f85;
  const double w = std::clamp(opening_m, 0.0, r2f85::kStrokeM);
  const double half_gap = w / 2;
  const double pad_thickness = r2f85::kPadThicknessM, pad_half_width = r2f85::kPadWidthM / 2,
               pad_half_length = r2f85::kPadLengthM / 2;
  // The pad centre moves forward linearly with the closing (open 130.3 mm, closed 144.3 mm).
  const double pad_z =
      r2f85::kPadCentreDepthOpenM +
      (r2f85::kPadCentreDepthClosedM - r2f85::kPadCentreDepthOpenM) * (1.0 - w / r2f85::kStrokeM);
  const double palm = r2f85::kPalmDepthM;
  // Drawing stand-ins (not collision geometry): a 66 x 60 x 75 mm housing, a 15 mm palm bar,
  // 8 mm finger beams behind the pads.
  const double finger_x = half_gap + pad_thickness + 0.004;  // finger beam behind the pad
  std::vector<GlyphBox> boxes;
  boxes.push_back({{0, 0, 0.0375}, {0.033, 0.030, 0.0375}});  // housing, base to 75 mm
  boxes.push_back({{0, 0, palm - 0.0075}, {finger_x + 0.004, 0.012, 0.0075}});  // palm bar
  for (int side = -1; side <= 1; side += 2) {
    const double beam_top = pad_z + pad_half_length;
    boxes.push_back({{side * finger_x, 0, (palm + beam_top) / 2},
                     {0.004, pad_half_width, (beam_top - palm) / 2}});  // finger
    boxes.push_back({{side * (half_gap + pad_thickness / 2), 0, pad_z},
                     {pad_thickness / 2, pad_half_width, pad_half_length}});  // pad
  }
  return boxes;
}

namespace {

std::vector<GlyphBox> GlyphBoxesToDraw(const GripperGlyph& g) {
  std::vector<GlyphBox> boxes = Robotiq2f85GlyphBoxes(g.opening_m);
  if (!g.full_body) boxes[0].half_extent.head<2>().setConstant(0.006);  // housing -> stem
  return boxes;
}

}  // namespace

Image RenderScene(const Scene& scene, int width, int height) {
  if (width <= 0 || height <= 0 || width > 8192 || height > 8192) {
    throw InputError("render", "size",
                     "image size " + std::to_string(width) + "x" + std::to_string(height) +
                         " must be 1..8192 per side");
  }
  std::lock_guard<std::mutex> lock(RenderMutex());
  OffscreenContext context(width, height);

  // What the camera frames.
  std::vector<Eigen::Vector3d> framed;
  for (const ColouredPoint& p : scene.points) framed.push_back(p.p_O.cast<double>());
  for (const GripperGlyph& g : scene.grippers) {
    for (const GlyphBox& b : GlyphBoxesToDraw(g)) {
      const bool is_housing = b.centre_G.z() < 0.07;
      if (scene.fit_points_and_pads && is_housing) continue;
      for (int k = 0; k < 8; ++k) {
        const Eigen::Vector3d corner(k & 1 ? 1 : -1, k & 2 ? 1 : -1, k & 4 ? 1 : -1);
        framed.push_back(g.X_OG * (b.centre_G + corner.cwiseProduct(b.half_extent)));
      }
    }
  }
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double radius = 0.05;
  if (!framed.empty()) {
    Eigen::AlignedBox3d box;
    for (const auto& p : framed) box.extend(p);
    centre = box.center();
    radius = 0;
    for (const auto& p : framed) radius = std::max(radius, (p - centre).norm());
    radius = std::max(radius, 1e-3);
  }
  const double az = scene.azimuth_deg * kPi / 180, el = scene.elevation_deg * kPi / 180;
  const Eigen::Vector3d view_dir(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az),
                                 std::sin(el));
  const double fov = scene.field_of_view_deg * kPi / 180;
  const double aspect = static_cast<double>(width) / height;
  const double fit_fov = aspect < 1 ? 2 * std::atan(std::tan(fov / 2) * aspect) : fov;
  const double distance = radius / std::sin(fit_fov / 2) * 1.04;
  const Eigen::Vector3d eye = centre + distance * view_dir;
  const double scene_far = distance + 4 * radius;  // glyphs cut from the fit may stick out

  glViewport(0, 0, width, height);
  glClearColor(scene.background.r / 255.f, scene.background.g / 255.f, scene.background.b / 255.f,
               1);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glEnable(GL_DEPTH_TEST);
  glMatrixMode(GL_PROJECTION);
  const Mat4 P = Perspective(fov, aspect, std::max(1e-4, distance - 4 * radius), scene_far);
  glLoadMatrixd(P.data());
  glMatrixMode(GL_MODELVIEW);
  const Mat4 V = LookAt(eye, centre, Eigen::Vector3d::UnitZ());
  glLoadMatrixd(V.data());

  // Points: unlit, darkened with depth so the shape reads in 3D.
  if (!scene.points.empty()) {
    glDisable(GL_LIGHTING);
    glEnable(GL_POINT_SMOOTH);
    glEnable(GL_BLEND);
    glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
    glPointSize(scene.point_size_px);
    glBegin(GL_POINTS);
    for (const ColouredPoint& p : scene.points) {
      const double depth = (eye - p.p_O.cast<double>()).norm();
      const double t = std::clamp((depth - (distance - radius)) / (2 * radius), 0.0, 1.0);
      const float shade = static_cast<float>(1.0 - 0.45 * t);
      glColor3f(shade * p.colour.r / 255.f, shade * p.colour.g / 255.f, shade * p.colour.b / 255.f);
      glVertex3f(p.p_O.x(), p.p_O.y(), p.p_O.z());
    }
    glEnd();
    glDisable(GL_BLEND);
    glDisable(GL_POINT_SMOOTH);
  }

  // Gripper glyphs: lit boxes (a head light plus ambient).
  if (!scene.grippers.empty()) {
    glEnable(GL_LIGHTING);
    glEnable(GL_LIGHT0);
    glEnable(GL_NORMALIZE);
    glEnable(GL_COLOR_MATERIAL);
    glColorMaterial(GL_FRONT_AND_BACK, GL_AMBIENT_AND_DIFFUSE);
    glPushMatrix();
    glLoadIdentity();  // light given in eye coordinates: from over the viewer's shoulder
    const GLfloat light_pos[] = {0.4f, 0.7f, 1.0f, 0.0f};
    const GLfloat ambient[] = {0.35f, 0.35f, 0.35f, 1.0f};
    const GLfloat diffuse[] = {0.75f, 0.75f, 0.75f, 1.0f};
    glLightfv(GL_LIGHT0, GL_POSITION, light_pos);
    glLightfv(GL_LIGHT0, GL_DIFFUSE, diffuse);
    glLightModelfv(GL_LIGHT_MODEL_AMBIENT, ambient);
    glPopMatrix();
    for (const GripperGlyph& g : scene.grippers) {
      glPushMatrix();
      const Mat4 X = g.X_OG.matrix();
      glMultMatrixd(X.data());
      glColor3f(g.colour.r / 255.f, g.colour.g / 255.f, g.colour.b / 255.f);
      for (const GlyphBox& b : GlyphBoxesToDraw(g)) DrawBox(b);
      glPopMatrix();
    }
    glDisable(GL_LIGHTING);
  }
  glFinish();

  Image image;
  image.width = width;
  image.height = height;
  image.rgb.resize(static_cast<size_t>(width) * height * 3);
  const std::vector<uint8_t>& rgba = context.buffer();
  for (int y = 0; y < height; ++y) {
    const uint8_t* src = rgba.data() + static_cast<size_t>(height - 1 - y) * width * 4;  // flip
    uint8_t* dst = image.rgb.data() + static_cast<size_t>(y) * width * 3;
    for (int x = 0; x < width; ++x) {
      dst[3 * x] = src[4 * x];
      dst[3 * x + 1] = src[4 * x + 1];
      dst[3 * x + 2] = src[4 * x + 2];
    }
  }
  return image;
}

int64_t CountPixelsUnlike(const Image& image, Rgb colour) {
  int64_t n = 0;
  for (size_t i = 0; i + 2 < image.rgb.size(); i += 3) {
    n +=
        !(image.rgb[i] == colour.r && image.rgb[i + 1] == colour.g && image.rgb[i + 2] == colour.b);
  }
  return n;
}

}  // namespace affordbench::render
