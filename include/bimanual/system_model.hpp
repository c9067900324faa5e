#pragma once
/// The constant description of the closed chain: two arms in one Pinocchio model, the two grasp
/// frames, the object, the task space, joint damping and the actuation matrix S.
/// It plays the role of pinocchio::Model; the per-step buffers live in bimanual::Workspace.

#include "bimanual/contact_set.hpp"
#include "bimanual/object_model.hpp"
#include "bimanual/task_space.hpp"

#include <pinocchio/multibody/fwd.hpp>

#include <Eigen/Core>

#include <memory>
#include <string>
#include <vector>

namespace bimanual {

class SystemModel {
 public:
  /// Copies `robot`. `frame_a`, `frame_b` are frame names of `robot` (the grasp points);
  /// throws UnknownFrame listing the frames if one is missing.
  SystemModel(const pinocchio::Model& robot, const std::string& frame_a,
              const std::string& frame_b, TaskSpace space, const ObjectModel& object);

  /// Loads the robot from a URDF file. `locked_joints` are joint names fixed at `q_locked`
  /// (the neutral configuration when empty): head, fingers, legs...
  static SystemModel fromUrdfFile(const std::string& path, const std::string& frame_a,
                                  const std::string& frame_b, TaskSpace space,
                                  const ObjectModel& object,
                                  const std::vector<std::string>& locked_joints = {},
                                  const Eigen::VectorXd& q_locked = Eigen::VectorXd());
  /// As fromUrdfFile, from the URDF's XML text.
  static SystemModel fromUrdfString(const std::string& xml, const std::string& frame_a,
                                    const std::string& frame_b, TaskSpace space,
                                    const ObjectModel& object,
                                    const std::vector<std::string>& locked_joints = {},
                                    const Eigen::VectorXd& q_locked = Eigen::VectorXd());
  /// From a pinocchio::Model serialised as a Boost text archive (Python: `model.saveToString()`).
  static SystemModel fromSerializedRobot(const std::string& archive, const std::string& frame_a,
                                         const std::string& frame_b, TaskSpace space,
                                         const ObjectModel& object);

  SystemModel(const SystemModel&);
  SystemModel& operator=(const SystemModel&);
  SystemModel(SystemModel&&) noexcept;
  SystemModel& operator=(SystemModel&&) noexcept;
  ~SystemModel();

  const pinocchio::Model& robot() const { return *robot_; }
  /// The robot model as a Boost text archive (Python: `pinocchio.Model().loadFromString(s)`).
  std::string serializedRobot() const;

  int nq() const;
  int nv() const;
  int k() const { return taskDimension(space_); }
  /// Number of actuators m = rows of S.
  int nu() const { return static_cast<int>(S_.rows()); }
  TaskSpace taskSpace() const { return space_; }

  const std::string& frameNameA() const { return frame_a_; }
  const std::string& frameNameB() const { return frame_b_; }
  pinocchio::FrameIndex frameA() const { return fid_a_; }
  pinocchio::FrameIndex frameB() const { return fid_b_; }
  std::vector<std::string> frameNames() const;
  std::vector<std::string> jointNames() const;

  const ObjectModel& object() const { return object_; }
  void setObject(const ObjectModel& object);

  /// Viscous joint damping d (nv): h(q, v) includes diag(d) v. Default zero.
  const Eigen::VectorXd& damping() const { return damping_; }
  void setDamping(const Eigen::VectorXd& d);

  /// Actuation matrix S (nu x nv) of eq. (1): the joints feel S^T tau. Default identity.
  const Eigen::MatrixXd& actuation() const { return S_; }
  void setActuation(const Eigen::MatrixXd& S);

  /// Gravity (world, linear) acting on the arms and on the object [m/s^2].
  Eigen::Vector3d gravity() const;
  void setGravity(const Eigen::Vector3d& g);

  /// Neutral configuration of the robot (nq).
  Eigen::VectorXd neutralConfiguration() const;
  /// A configuration at which the chain closes with this object (e.g. the paper's q0); the
  /// neutral configuration unless set.
  const Eigen::VectorXd& referenceConfiguration() const { return q_reference_; }
  void setReferenceConfiguration(const Eigen::VectorXd& q);

  /// A further grasp of the object (the third, fourth, ...), beside a and b: `frame` of the robot,
  /// its placement in the object frame (4x4) and its type (rigid, surface or point). Throws
  /// UnknownFrame, or InvalidArgument for a frame already in use or a placement not rigid.
  void addGrasp(const std::string& frame, const Eigen::Matrix4d& placement_in_object,
                ContactType type = ContactType::Rigid);
  /// A contact of the robot with the world (a foot, a wheel, a hand on a table) at `spec.frame`,
  /// held still: J_c v = 0 on its rows. Throws as addGrasp, or InvalidArgument naming a bad
  /// friction coefficient or foot size.
  void addWorldContact(const WorldContactSpec& spec);
  /// The grasps beyond a and b, in the order added.
  const std::vector<GraspSpec>& extraGrasps() const { return grasps_; }
  /// The world contacts, in the order added.
  const std::vector<WorldContactSpec>& worldContacts() const { return contacts_; }
  /// Number of grasps N (2 + extra grasps).
  int graspCount() const { return 2 + static_cast<int>(grasps_.size()); }
  /// Rows of the stacked constraint Jacobian J_c: k for grasp a, the rows of each further grasp,
  /// the rows of each world contact (contactDimension).
  int constraintDimension() const;
  /// True if the robot's root joint is a free flyer (a floating base: nq = nv + 1).
  bool hasFloatingBase() const;
  /// True if the model has more than the two grasps a, b or any world contact: a case for
  /// WholeBodyController (whole_body.hpp), which the two-grasp Controller refuses.
  bool hasContactList() const { return !grasps_.empty() || !contacts_.empty(); }

  /// World placements (4x4) of grasp frames a and b at q (not real-time: allocates its own data).
  std::pair<Eigen::Matrix4d, Eigen::Matrix4d> handPoses(const Eigen::VectorXd& q) const;

 private:
  std::unique_ptr<pinocchio::Model> robot_;
  std::string frame_a_, frame_b_;
  pinocchio::FrameIndex fid_a_ = 0, fid_b_ = 0;
  TaskSpace space_;
  ObjectModel object_;
  Eigen::VectorXd damping_;
  Eigen::MatrixXd S_;
  Eigen::VectorXd q_reference_;
  std::vector<GraspSpec> grasps_;
  std::vector<WorldContactSpec> contacts_;
  pinocchio::FrameIndex checkedContactFrame(const std::string& frame, const char* argument) const;
};

}  // namespace bimanual
