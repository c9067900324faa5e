#pragma once
/// Whole-body inverse dynamics of one object held by N >= 2 grasps while the robot stands on M >= 0
/// contacts with the world, on a fixed or a floating base: [Shahbazi]'s projector route with the
/// constraint set of the whole body.
///
/// Constraints. The object is eliminated through grasp b (eq. 5, v_o = G_ob^-1 J_b v); every other
/// grasp i is constrained against b, J_gi = J_i - G_ib J_b with G_ib = G_oi G_ob^-1 (for i = a this
/// is the paper's J_g of eq. 7), and every world contact holds its frame still, J_w v = 0. A point
/// contact keeps the linear rows. Stacked: J_c (n_c x nv), J_c a + Jdot_c v = 0, and eq. (8)
/// becomes M_hat a + h_hat = S^T tau + J_c^T lambda_c with lambda_c = [lambda_a; lambda_i...;
/// f_w...]: the forces of the object on the grasps other than b, then the forces of the world on
/// the robot, each at its frame's origin in world axes (linear first).
///
/// Torque: eq. (10) with P from the QR of J_c^T (eq. 11) and S the actuation matrix: for a
/// floating base S = [0 I] (the base rows are the equalities P S^T tau = P (M_hat a + h_hat)), and
/// the free force coordinates number n_c - 6. Forces: eq. (12) for lambda_c, then the object's
/// Newton-Euler equation (2) for lambda_b. With two grasps and no world contact every quantity is
/// the two-grasp Controller's on the paper's route (tests/cpp/test_whole_body.cpp).
///
/// Tasks, in strict priority (each level solved in least squares in the null space of the levels
/// above, by QRs with the library's rank test):
///   1. the contact constraints, J_c a = -Jdot_c v (exact: the grasps stay closed, the feet still);
///   2. the object's acceleration of eq. (21) and, when set, the centre of mass
///      a_com = a_com,des + K_d,com (v_com,des - v_com) + K_p,com (c_des - c);
///   3. the posture, a = K_p,q (q_posture minus q) - K_d,q v, on the configuration space
///      (pinocchio::difference: a free flyer's quaternion is never subtracted).
/// When level 2 is rank deficient in the null space of level 1 (a CoM motion the contacts do not
/// allow, a singular arm), it is relaxed: a damped least squares (damping task_damping), status
/// Relaxed, and the posture takes what is left. Level 1 is never relaxed.
///
/// Contact conditions. Surface contacts (feet) need f_n >= 0, |f_t| <= mu f_n and the centre of
/// pressure inside the sole; point contacts f_n >= 0 and |f_t| <= mu f_n. The step reports the
/// worst margin over all contacts (contactMargin) and which contact and condition it is. Without
/// WholeBodySettings::contact_limits the forces are the torque optimum and are not bent to
/// satisfy them; with it, a QP over the torques that realise the same a_des keeps them (and the
/// torque bounds), and when none does the posture, then the CoM task, give way (settings).

#include "bimanual/combined_dynamics.hpp"
#include "bimanual/grasp_jacobian.hpp"
#include "bimanual/grasp_map.hpp"
#include "bimanual/inverse_dynamics.hpp"
#include "bimanual/object_task.hpp"
#include "bimanual/projector.hpp"
#include "bimanual/robot_terms.hpp"
#include "bimanual/status.hpp"
#include "bimanual/system_model.hpp"

#include <Eigen/Core>
#include <Eigen/QR>

#include <memory>
#include <vector>

namespace bimanual {

struct WholeBodySettings {
  Eigen::MatrixXd W_tau;  ///< (nu, nu) torque weight of eq. (10); empty = identity
  Eigen::VectorXd b_tau;  ///< (nu) linear torque cost: tau0 = -b_tau; empty = zero
  Eigen::MatrixXd Kp;     ///< (k, k) object stiffness, eq. (21); empty = 100 I
  Eigen::MatrixXd Kd;     ///< (k, k) object damping; empty = 20 I
  /// Centre-of-mass task (spatial task space only): used when the reference sets one.
  double com_kp = 100.0, com_kd = 20.0;
  double posture_kp = 25.0, posture_kd = 10.0;  ///< level-3 gains [1/s^2], [1/s] (>= 0)
  Eigen::VectorXd q_posture;  ///< (nq) posture reference; empty = the reference configuration
  double rank_tolerance = 1e-9;  ///< relative threshold of the rank tests (qrDiagonalRank)
  double task_damping = 1e-3;    ///< damping of a rank-deficient level 2, in [1e-12, 1)
  /// Bound on |J_c a_des + Jdot_c v|_inf relative to 1 + |Jdot_c v|_inf (the closure check), in
  /// [1e-12, 1).
  double closure_tolerance = 1e-6;
  /// Keep every surface and point world contact's force inside its friction pyramid (inscribed
  /// in the Coulomb cone: |f_t1|, |f_t2| <= mu / sqrt(2) f_n), its normal force >=
  /// min_normal_force and a surface contact's centre of pressure inside its sole. When the
  /// analytic optimum breaks one (or a torque bound), the step solves the QP of the torque cost
  /// over the nu - (nv - n_c) torques that realise a_des (status Constrained); when no such
  /// torque exists it relaxes the tasks (status Relaxed): first without the posture, then without
  /// the CoM; else status Infeasible.
  bool contact_limits = false;
  double min_normal_force = 0.0;  ///< [N] (>= 0), with contact_limits
  Eigen::VectorXd tau_max;        ///< (nu) |tau_i| <= tau_max_i (> 0); empty = none
};

/// What a whole-body step tracks. The centre of mass is used when `com_task` is true.
struct WholeBodyReference {
  ObjectReference object;
  bool com_task = false;
  Eigen::Vector3d com = Eigen::Vector3d::Zero();               ///< [m]
  Eigen::Vector3d com_velocity = Eigen::Vector3d::Zero();      ///< [m/s]
  Eigen::Vector3d com_acceleration = Eigen::Vector3d::Zero();  ///< [m/s^2]
};

/// Terms of one contact frame (an extra grasp or a world contact) at the step's state.
struct ContactFrameTerms {
  ContactFrameTerms(int k, int nv);
  Eigen::MatrixXd J;      ///< (k, nv) frame Jacobian, world-aligned at the frame
  Eigen::VectorXd Jdot_v; ///< (k)
  Eigen::VectorXd vel;    ///< (k)
  Eigen::Vector3d p;      ///< world position of the frame
  Eigen::Matrix3d R;      ///< world orientation
  Eigen::MatrixXd G;      ///< (k, k) grasps: G_ib = G_oi G_ob^-1; world contacts unused
  Eigen::MatrixXd Gdot;   ///< (k, k) its rate
  Eigen::MatrixXd G_oi;   ///< (k, k) grasps: G_oi of eq. (3)
};

/// The step's buffers (allocated once, from the system's sizes).
struct WholeBodyWorkspace {
  explicit WholeBodyWorkspace(const SystemModel& system);
  RobotTerms robot;
  GraspMap grasp;
  GraspJacobian grasp_jacobian;
  CombinedDynamics dynamics;
  std::vector<ContactFrameTerms> grasps;    ///< the grasps beyond a and b
  std::vector<ContactFrameTerms> contacts;  ///< the world contacts
  Eigen::MatrixXd J_c;       ///< (n_c, nv) stacked constraint Jacobian
  Eigen::VectorXd Jdot_c_v;  ///< (n_c)
  Projector projector;       ///< QR of J_c^T, P (nv - n_c rows)
  InverseDynamics inverse_dynamics;  ///< eq. (10) with S
  Eigen::VectorXd tau0;      ///< (nu) -b_tau
  // tasks
  Eigen::MatrixXd J_com;     ///< (3, nv)
  Eigen::Vector3d com, com_velocity, Jdot_com_v;
  ObjectTask object;         ///< the object's error and commanded acceleration (a_o)
  Eigen::VectorXd a1;        ///< (nv) minimum-norm solution of level 1
  Eigen::MatrixXd T2;        ///< (k + 3, nv) level-2 rows [J_ob; J_com]
  Eigen::VectorXd e2;        ///< (k + 3) level-2 right-hand side minus T2 a1
  Eigen::MatrixXd T2Z;       ///< (k + 3, nv - n_c) level 2 in the null space of level 1
  Eigen::HouseholderQR<Eigen::MatrixXd> qr2;  ///< of (T2 Z)^T
  Eigen::HouseholderQR<Eigen::MatrixXd> qr2_object;  ///< of (J_ob Z)^T: level 2 without the CoM
  Eigen::MatrixXd Q2;        ///< (nv - n_c, nv - n_c)
  Eigen::VectorXd hh2;       ///< householder workspace
  Eigen::MatrixXd gram2;     ///< (k + 3, k + 3) damped Gram matrix of a relaxed level 2
  Eigen::VectorXd y, y2, yp; ///< (nv - n_c) null-space coordinates
  Eigen::VectorXd w2;        ///< (k + 3)
  Eigen::VectorXd posture_error, a_posture;  ///< (nv)
  Eigen::VectorXd a_des;     ///< (nv)
  Eigen::VectorXd closure;   ///< (n_c) J_c a_des + Jdot_c v
  // forces
  Eigen::VectorXd residual;  ///< (nv) M_hat a + h_hat - S^T tau
  Eigen::VectorXd lambda_c;  ///< (n_c)
  Eigen::MatrixXd lambda_grasps;  ///< (k, N) the object's wrench on each grasp: a, b, then extra
  Eigen::VectorXd vdot_o, w; ///< (k)
};

/// Which contact condition is closest to breaking (or most broken) after a step.
struct ContactMargin {
  /// min over the world contacts of the margins: f_n (unilateral), mu f_n - |f_t| (friction),
  /// f_n half_length - |moment| (centre of pressure), in newtons (moments divided by the sole's
  /// half-length); +inf when no contact has a condition. Negative: broken.
  double margin = 0;
  int contact = -1;          ///< index into SystemModel::worldContacts()
  const char* condition = "";  ///< "normal force", "friction", "centre of pressure x", "... y"
};

class WholeBodyController {
 public:
  /// Checks the settings (InvalidArgument naming the setting). The system needs
  /// nu >= nv - n_c actuators: S^T tau must reach every constraint-consistent motion.
  explicit WholeBodyController(const SystemModel& system, const WholeBodySettings& settings = {});
  ~WholeBodyController();

  const SystemModel& system() const { return *system_; }
  const WholeBodySettings& settings() const { return settings_; }

  /// One step at (q, v): tau (nu). Never throws; the status says whether tau is valid.
  Status tryStep(const Eigen::Ref<const Eigen::VectorXd>& q,
                 const Eigen::Ref<const Eigen::VectorXd>& v, const WholeBodyReference& reference);
  /// As tryStep; throws the library's exception when the status is not a success.
  const Eigen::VectorXd& step(const Eigen::Ref<const Eigen::VectorXd>& q,
                              const Eigen::Ref<const Eigen::VectorXd>& v,
                              const WholeBodyReference& reference);
  /// Eq. (10) and the forces for a caller's a (nv) at the state of the last step (whose terms
  /// are kept): the torque that realises a if a is constraint consistent.
  Status tryTorque(const Eigen::Ref<const Eigen::VectorXd>& a);

  const StepReport& lastReport() const { return report_; }
  const Eigen::VectorXd& tau() const { return ws_.inverse_dynamics.tau; }
  const Eigen::VectorXd& aDes() const { return ws_.a_des; }
  /// (n_c) constraint forces lambda_c = [lambda_a; extra grasps; world contacts].
  const Eigen::VectorXd& constraintForces() const { return ws_.lambda_c; }
  /// (k, N) the object's wrench on each grasp, columns a, b, then the extra grasps.
  const Eigen::MatrixXd& graspForces() const { return ws_.lambda_grasps; }
  /// The world contact j's force (its contactDimension rows: force, then moment for surface and
  /// rigid contacts), the world's on the robot at the contact frame, world axes.
  Eigen::VectorXd contactForce(int j) const;
  /// Row of contact j's force inside constraintForces().
  int contactOffset(int j) const;
  const ContactMargin& contactMargin() const { return margin_; }
  /// max |J_c a_des + Jdot_c v| of the last step.
  double closureResidual() const { return closure_residual_; }
  const WholeBodyWorkspace& workspace() const { return ws_; }

 private:
  bool terms(const Eigen::Ref<const Eigen::VectorXd>& q,
             const Eigen::Ref<const Eigen::VectorXd>& v);
  bool desiredAcceleration(const Eigen::Ref<const Eigen::VectorXd>& q,
                           const Eigen::Ref<const Eigen::VectorXd>& v,
                           const WholeBodyReference& reference);
  bool torqueAndForces(const Eigen::Ref<const Eigen::VectorXd>& a);
  bool forces(const Eigen::Ref<const Eigen::VectorXd>& a);  // lambda_c, lambda_grasps of id.tau
  void contactConditions();
  bool limitsEnabled() const;
  double limitViolation();  // > 0: a contact condition or torque bound is broken
  bool limitsQp();          // the torque QP of the limits; false: infeasible
  bool closureHolds();      // |J_c a_des + Jdot_c v| within its bound (else the report says)
  bool limitStage(const Eigen::Ref<const Eigen::VectorXd>& q,
                  const Eigen::Ref<const Eigen::VectorXd>& v, const WholeBodyReference& reference);
  Status fail();
  struct Limits;  // whole_body_limits.hpp
  struct LimitsDelete {
    void operator()(Limits* p) const;
  };
  std::unique_ptr<Limits, LimitsDelete> limits_;
  ObjectTaskGains gains_;  // Kp, Kd of the object (filled once)
  int relax_ = 0;          // 0: all tasks; 1: without the posture; 2: without posture and CoM

  std::shared_ptr<SystemModel> system_;
  WholeBodySettings settings_;
  WholeBodyWorkspace ws_;
  StepReport report_;
  ContactMargin margin_;
  double closure_residual_ = 0;
  bool terms_ready_ = false;
  std::vector<int> offsets_;  ///< row of each world contact in lambda_c
  std::vector<int> grasp_offsets_;  ///< row of each extra grasp in lambda_c
};

}  // namespace bimanual
