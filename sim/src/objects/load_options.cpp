// Parsing of the loader's user-facing options (scale by unit name).
#include <Eigen/Geometry>
#include <cmath>
#include <cstdlib>

#include "affordbench/core/error.h"
#include "affordbench/sim/object.h"

namespace affordbench {

double ParseScale(const std::string& text, const std::string& where) {
  if (text == "m") return 1.0;  // exact factors, so that `scale: mm` equals `scale: 0.001`
  if (text == "cm") return 0.01;
  if (text == "mm") return 0.001;
  if (text == "in") return 0.0254;
  char* end = nullptr;
  const double value = text.empty() ? 0.0 : std::strtod(text.c_str(), &end);
  if (text.empty() || end == nullptr || *end != '\0' || !std::isfinite(value) || !(value > 0.0)) {
    throw InputError(where, "scale",
                     "expected m, cm, mm, in or a positive number, got '" + text + "'");
  }
  return value;
}

Eigen::Matrix3d UpAxisRotation(const std::string& up, const std::string& where) {
  const double half_pi = 0.5 * std::acos(-1.0);
  using Eigen::AngleAxisd;
  using Eigen::Vector3d;
  if (up == "z" || up == "+z") return Eigen::Matrix3d::Identity();
  // +-x, +-y: 90 degrees about up x z (the smallest rotation taking `up` to +z).
  Vector3d axis;
  double angle = half_pi;
  if (up == "-z") {
    axis = Vector3d::UnitX();
    angle = 2 * half_pi;
  } else if (up == "x" || up == "+x") {
    axis = Vector3d::UnitX();
  } else if (up == "-x") {
    axis = -Vector3d::UnitX();
  } else if (up == "y" || up == "+y") {
    axis = Vector3d::UnitY();
  } else if (up == "-y") {
    axis = -Vector3d::UnitY();
  } else {
    throw InputError(where, "up", "expected one of z, y, x, -z, -y, -x, got '" + up + "'");
  }
  if (angle == half_pi) axis = axis.cross(Vector3d::UnitZ());
  Eigen::Matrix3d R = AngleAxisd(angle, axis).toRotationMatrix();
  // Exact zeros and ones: `up: y` must equal a pre-rotated file bit for bit.
  R = R.array().round().matrix();
  return R;
}

}  // namespace affordbench
