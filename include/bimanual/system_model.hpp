#pragma once
/// The constant description of the closed chain: two arms in one Pinocchio model, the two grasp
/// frames, the object, the task space, joint damping and the actuation matrix S.
/// It plays the role of pinocchio::Model; the per-step buffers live in bimanual::Workspace.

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
};

}  // namespace bimanual
