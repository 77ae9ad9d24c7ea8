// The Robotiq 2F-85 numbers that code without the URDF needs: metrics' control points, the
// report pictures' gripper glyph, the Franka-hand conversion (pose.h). The gripper's one
// description is its URDF (assets/grippers/robotiq_2f85/robotiq_2f85.urdf), which sim's
// GripperModel parses and the physics simulates; tests/physics/gripper_test.cpp asserts that
// every number here equals what GripperModel computes from it (to the rounding stated).
//
// Frame G: origin at the mounting face, +z = approach, closing along +-x (docs/design.md).
#pragma once

namespace affordbench::robotiq_2f85 {

// Nominal stroke: the pad-face opening of the open gripper. The URDF's forward kinematics opens
// 86.0 mm at drive angle 0 (the 85 mm of the datasheet plus the model's rounding); control
// points and glyphs use the nominal value, the test bounds the difference at 1.5 mm.
inline constexpr double kStrokeM = 0.085;
// Pad centre along +z of G: open (drive angle 0) and closed (0.8 rad); the pads move 14 mm
// forward while closing. Equal to GripperModel::PadCentreDepth within 0.1 mm.
inline constexpr double kPadCentreDepthOpenM = 0.1303;
inline constexpr double kPadCentreDepthClosedM = 0.1443;
// Pad box, in G axes: thickness along the closing axis x, width along y, length along the
// approach z. Equal to GripperModel::pad_size_m().
inline constexpr double kPadThicknessM = 0.00635;
inline constexpr double kPadWidthM = 0.022;
inline constexpr double kPadLengthM = 0.0375;
// Top of the palm on the centre line (the highest base-link collision box), along +z of G.
inline constexpr double kPalmDepthM = 0.090;

}  // namespace affordbench::robotiq_2f85
