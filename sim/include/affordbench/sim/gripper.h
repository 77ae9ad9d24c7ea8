// The Robotiq 2F-85 as an immutable model parsed (urdfdom) from our URDF
// (assets/grippers/robotiq_2f85/robotiq_2f85.urdf). Built once, shared read-only by all trial
// threads.
//
// Frame G (docs/design.md §2): origin at the gripper base / mounting face, approach +z, closing
// +-x; the left pad (side 0) sits at -x, the right pad (side 1) at +x. Our URDF's root link frame
// is G itself (the ros-industrial model closes along y; the URDF rotates its base-attached joints
// by Rz(-90 deg), see the asset README), so no extra rotation is applied here.
//
// The pad-path kinematics (opening and pad-centre depth versus the drive angle theta) come from
// forward kinematics through the URDF's joint origins and mimic multipliers, not from closed
// forms: a change to the URDF changes them.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace affordbench {

/// One URDF collision box.
struct GripperBox {
  std::string link;                                        // URDF link it belongs to
  Eigen::Isometry3d X_LB = Eigen::Isometry3d::Identity();  // box centre frame in the link frame
  Eigen::Vector3d size_m = Eigen::Vector3d::Zero();        // full edge lengths, box axes
};

/// One URDF link: its collision boxes and mass.
struct GripperLink {
  std::string name;
  double mass_kg = 0.0;                              // 0 when the URDF has no <inertial>
  Eigen::Vector3d p_LCm = Eigen::Vector3d::Zero();   // centre of mass in the link frame
  Eigen::Matrix3d I_Cm_L = Eigen::Matrix3d::Zero();  // inertia about Cm, link axes (kg m^2)
};

/// The immutable 2F-85 model (file comment above): links, boxes and pad-path kinematics in G.
class GripperModel {
 public:
  static constexpr int kLeft = 0;   // pad at -x of G
  static constexpr int kRight = 1;  // pad at +x of G

  /// Parses and validates the URDF. Throws InputError naming the file and the element
  /// (link/joint) on a malformed URDF or a missing part of the 2F-85 structure.
  static std::shared_ptr<const GripperModel> Load(const std::string& urdf_path);
  static std::shared_ptr<const GripperModel> FromUrdfString(const std::string& urdf_xml,
                                                            const std::string& source);
  /// The shipped model: DataPath("assets/grippers/robotiq_2f85/robotiq_2f85.urdf").
  static std::string DefaultUrdfPath();

  const std::string& source() const { return source_; }
  double min_angle() const { return min_angle_; }  // drive angle theta, open (rad)
  double max_angle() const { return max_angle_; }  // closed (rad)
  double total_mass_kg() const { return total_mass_kg_; }
  const std::vector<GripperLink>& links() const { return links_; }

  /// Pose of every link frame in G at drive angle theta (mimic joints follow theta).
  std::map<std::string, Eigen::Isometry3d> LinkPoses(double theta) const;
  /// The same, indexed like links() (no allocation per link: the per-step path).
  void LinkPosesByIndex(double theta, std::vector<Eigen::Isometry3d>* X_GL) const;
  /// Index of a link in links(), or -1.
  int LinkIndex(const std::string& name) const;
  /// Every collision box, as (pose of the box centre in G, size), at drive angle theta.
  std::vector<std::pair<Eigen::Isometry3d, Eigen::Vector3d>> CollisionBoxesInG(double theta) const;

  /// Pad frame P (its origin is the pad box centre) in G.
  Eigen::Isometry3d X_GP(int side, double theta) const;
  /// Gap between the two pad inner faces along x (m).
  double Opening(double theta) const;
  /// Pad-centre position along the approach (z of G), mean of both sides (m).
  double PadCentreDepth(double theta) const;
  /// |x| of a pad centre (mean of both sides) (m); decreases monotonically with theta.
  double PadCentreHalfSpan(double theta) const;
  /// Inverse of PadCentreHalfSpan on [min_angle, max_angle], clamped (table + interpolation).
  double AngleForHalfSpan(double half_span_m) const;
  /// Pad-centre depth as a function of the pad-centre |x|: the path the pads follow.
  double DepthForHalfSpan(double half_span_m) const;

  /// Pad box size in the pad frame; in G axes: x = thickness (closing), y = width, z = length.
  const Eigen::Vector3d& pad_size_m() const { return pad_size_m_; }

  /// Names of the URDF parts the Bullet realisation uses.
  const std::string& base_link() const { return base_link_; }
  const std::string& pad_link(int side) const { return pad_links_[side]; }
  /// Links that translate rigidly with each pad (inner finger + pad; the parallel 4-bar keeps
  /// their orientation fixed), and those that swing with theta (knuckles, outer finger).
  const std::array<std::vector<std::string>, 2>& pad_assembly_links() const {
    return pad_assembly_links_;
  }
  const std::array<std::vector<std::string>, 2>& swinging_links() const { return swinging_links_; }
  const std::vector<GripperBox>& boxes() const { return boxes_; }
  const GripperLink& link(const std::string& name) const;

  /// The URDF joint tree (fixed and revolute joints), parents before children: what a second
  /// engine needs to rebuild the same linkage (sim/src/crosscheck).
  struct Joint {
    std::string name, parent, child;
    Eigen::Isometry3d X_PJ = Eigen::Isometry3d::Identity();  // joint frame in parent link
    Eigen::Vector3d axis = Eigen::Vector3d::UnitX();         // in joint frame
    bool revolute = false;
    double multiplier = 0.0;  // q = multiplier * theta + offset (drive: 1, 0)
    double offset = 0.0;
    int parent_index = -1, child_index = -1;  // into links_
  };
  const std::vector<Joint>& joints() const { return joints_; }
  static constexpr const char* kDriveJoint = "finger_joint";

 private:
  GripperModel() = default;
  void BuildPathTable();

  std::string source_;
  double min_angle_ = 0.0, max_angle_ = 0.8;
  double total_mass_kg_ = 0.0;
  std::string base_link_;
  std::vector<GripperLink> links_;
  std::vector<Joint> joints_;  // topologically ordered (parents before children)
  std::vector<GripperBox> boxes_;
  std::array<std::string, 2> pad_links_;
  std::array<std::vector<std::string>, 2> pad_assembly_links_;
  std::array<std::vector<std::string>, 2> swinging_links_;
  Eigen::Vector3d pad_size_m_ = Eigen::Vector3d::Zero();
  /// Sampled pad path: theta_i, half span, depth (n_samples), theta increasing.
  std::vector<double> table_theta_, table_half_span_, table_depth_;
};

}  // namespace affordbench
