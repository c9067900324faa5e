#pragma once
/// Online identification of the held object: its mass, centre of mass and inertia (the 10
/// inertial parameters) from the arms' joint data and the grasp wrenches, by recursive least
/// squares on the linear regressor of the object's Newton-Euler equation, kept physically
/// consistent.
///
/// The pieces, in the order a control loop calls them:
///   ObjectMotion::compute(q, v, a)      pose, velocity and classical acceleration of a frame fixed
///                                       on the object, from hand a's kinematics (rigid grasp)
///   objectWrenchOnObject(lambda_a, ...) the wrench the hands apply on the object, from the grasp
///                                       wrenches: measured by wrist sensors, or the controller's
///                                       virtual force sensor ([Shahbazi] eqs. (12), (2))
///   objectRegressor(motion, g, Y)       Y (6 x 10) with w = Y pi, [Atkeson 1986]
///   ObjectIdentifier::update(Y, w)      information-form RLS with a prior; the consistent estimate
///                                       (pseudo-inertia PSD, [Wensing 2017]); which parameters
///                                       the motion excites; the ObjectModel for setObject
/// and Controller::setObject(identifier.objectModel()) hands the result to the controller.
/// Every step of the loop allocates no heap memory after construction.
///
/// The reference frame. The parameters are expressed in a frame fixed on the object: in use, the
/// CoM frame of the prior object model (the frame the controller assumed at the start). Its
/// origin stays where the prior put the CoM; the identified CoM is c in it.
///
/// Spatial systems only (k = 6): a planar system's wrenches (f_x, f_y, m_z) reveal only m,
/// m c_x, m c_y and the moment about z, and are not handled here.

#include "bimanual/object_model.hpp"
#include "bimanual/status.hpp"
#include "bimanual/system_model.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>

#include <array>
#include <memory>

namespace bimanual {

/// The 10 inertial parameters in Pinocchio's order (pinocchio::Inertia::toDynamicParameters):
///   pi = (m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz)
/// [kg, kg m (x3), kg m^2 (x6)], with c the CoM in the reference frame and I the rotational
/// inertia about the reference frame's *origin* (not the CoM), in its axes:
/// I = I_c + m ([c]x^T [c]x) = I_c + m (|c|^2 1 - c c^T). The wrench is linear in pi.
using InertialParameters = Eigen::Matrix<double, 10, 1>;
using Vector6d = Eigen::Matrix<double, 6, 1>;
using ObjectRegressorMatrix = Eigen::Matrix<double, 6, 10>;

/// Number of inertial parameters, and their names in the order of InertialParameters:
/// "mass", "first_moment_x" .. "first_moment_z" (m c), "inertia_xx", "inertia_xy", "inertia_yy",
/// "inertia_xz", "inertia_yz", "inertia_zz" (about the reference origin).
inline constexpr int kInertialParameterCount = 10;
const char* inertialParameterName(int i);

/// The parameters of `object` in a reference frame whose placement in the object's CoM frame is
/// `reference_in_object` (4x4 rigid; the identity: the object's own CoM frame, where m c = 0 and
/// I = the inertia about the CoM). With T = reference_in_object = (R_r, t_r): c = R_r^T (-t_r),
/// I = R_r^T I_c R_r + m (|c|^2 1 - c c^T). Throws InvalidArgument naming `object` or
/// `reference_in_object`.
InertialParameters parametersFromObject(
    const ObjectModel& object,
    const Eigen::Matrix4d& reference_in_object = Eigen::Matrix4d::Identity());

/// The ObjectModel of parameters `pi` expressed in the CoM frame of `reference` (whose grasp
/// placements locate the hands in that frame; its mass and inertia are not used): the new CoM
/// frame is the reference frame translated by c = h / m (axes unchanged), grasp_i' =
/// translation(-c) grasp_i, and the inertia about the CoM I_c = I - m (|c|^2 1 - c c^T)
/// (parallel-axis theorem). Throws InvalidArgument naming `parameters` when they are not finite
/// or not physical (mass <= 0, or I_c not a rigid body's inertia: ObjectModel::validate);
/// consistentParameters makes them physical. Allocates nothing on success.
ObjectModel objectFromParameters(const InertialParameters& pi, const ObjectModel& reference);

/// The 4x4 pseudo-inertia J(pi) = [[Sigma, h], [h^T, m]], Sigma = 1/2 tr(I) 1 - I, h = m c, of
/// [Wensing 2017]: pi is the parameter vector of some rigid body (a non-negative mass density)
/// iff J is positive semidefinite. Inverse: I = tr(Sigma) 1 - Sigma.
Eigen::Matrix4d pseudoInertia(const InertialParameters& pi);
InertialParameters parametersFromPseudoInertia(const Eigen::Matrix4d& J);

/// Settings of the physical-consistency projection.
struct ConsistencySettings {
  double min_mass = 1e-6;  ///< [kg] floor of the mass
  /// [kg m^2, kg m, kg: the units of J] floor of J's eigenvalues: J >= epsilon 1 makes the
  /// inertia about the CoM positive definite (principal moments >= 2 epsilon) with strict
  /// triangle inequalities, so that the result passes ObjectModel::validate.
  double epsilon = 1e-9;
};

/// The parameters nearest to `pi` (in the Frobenius norm of the pseudo-inertia) whose J has
/// eigenvalues >= epsilon, then with the mass raised to min_mass if below (adding to J's last
/// diagonal entry keeps it positive definite): eigenvalue clipping of J = V diag(l) V^T. Returns
/// `pi` itself, bit for bit, when it is already consistent (every eigenvalue >= epsilon and
/// m >= min_mass). Limits: the Frobenius norm of J mixes units (kg m^2, kg m, kg), so the nearest
/// point depends on the unit of length; it is the identity on the consistent set and moves an
/// inconsistent estimate (noise, little data) the least in J, not in the statistical metric of
/// the estimator's covariance. Allocates nothing. `pi` must be finite.
InertialParameters consistentParameters(const InertialParameters& pi,
                                        const ConsistencySettings& settings = {});
/// True when J(pi) >= epsilon 1 (eigenvalues) and m >= min_mass.
bool isConsistent(const InertialParameters& pi, const ConsistencySettings& settings = {});

/// The motion of the reference frame: world pose, velocity and classical acceleration of its
/// origin (the second derivative of p), world angular velocity and acceleration.
struct ObjectMotionState {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  ///< world rotation of the reference frame
  Eigen::Vector3d p = Eigen::Vector3d::Zero();      ///< world position of its origin [m]
  Eigen::Vector3d v_lin = Eigen::Vector3d::Zero();  ///< dp/dt [m/s]
  Eigen::Vector3d omega = Eigen::Vector3d::Zero();  ///< world angular velocity [rad/s]
  Eigen::Vector3d a_lin = Eigen::Vector3d::Zero();  ///< d^2p/dt^2, classical [m/s^2]
  Eigen::Vector3d alpha = Eigen::Vector3d::Zero();  ///< d(omega)/dt [rad/s^2]
};

/// The regressor Y (6 x 10) of the object's Newton-Euler equation, w = Y pi [Atkeson 1986], with
/// w the total wrench the hands (and anything else but gravity) apply on the object, in the
/// reference frame's axes at its origin, force first; `gravity` is world [m/s^2]. It is
/// pinocchio::bodyRegressor(v, a - g) with the local spatial velocity v = (R^T v_lin, R^T omega)
/// and spatial acceleration a = (R^T (a_lin - omega x v_lin), R^T alpha), gravity included as
/// -R^T g in its linear part: w = I (a - g) + v x* I v. Allocates nothing; the inputs are not
/// checked (ObjectIdentifier::update rejects a non-finite Y).
void objectRegressor(const Eigen::Matrix3d& R, const Eigen::Vector3d& v_lin,
                     const Eigen::Vector3d& omega, const Eigen::Vector3d& a_lin,
                     const Eigen::Vector3d& alpha, const Eigen::Vector3d& gravity,
                     ObjectRegressorMatrix& Y);
void objectRegressor(const ObjectMotionState& motion, const Eigen::Vector3d& gravity,
                     ObjectRegressorMatrix& Y);

/// The wrench the two hands apply on the object, in the reference frame (pose R, p) at its
/// origin, force first: what Y pi equals. `lambda_a`, `lambda_b` (6 each) are the force and
/// moment the object applies on hand i, world axes, at grasp point p_i (the controller's
/// convention, [Shahbazi]; wrist sensors give the same after their own frame change):
///   f = -(f_a + f_b),  n_p = -sum_i (m_i + (p_i - p) x f_i),  w = (R^T f, R^T n_p).
/// Throws InvalidArgument naming lambda_a or lambda_b when it has not 6 finite entries;
/// allocates nothing on success.
void objectWrenchOnObject(const Eigen::Ref<const Eigen::VectorXd>& lambda_a,
                          const Eigen::Ref<const Eigen::VectorXd>& lambda_b,
                          const Eigen::Vector3d& p_a, const Eigen::Vector3d& p_b,
                          const Eigen::Matrix3d& R, const Eigen::Vector3d& p, Vector6d& w);

/// The motion of the reference frame from the arms' joint data. The grasp of hand a is rigid, so
/// the frame follows hand a's frame at a constant placement `reference_in_grasp_a` (4x4; for the
/// prior's CoM frame: inverse(grasp_a) of the prior model). Holds its own pinocchio::Data.
class ObjectMotion {
 public:
  /// Throws InvalidArgument for a planar system (spatial only) or a reference that is not a
  /// rigid transform (naming reference_in_grasp_a).
  ObjectMotion(const SystemModel& system, const Eigen::Matrix4d& reference_in_grasp_a);
  ~ObjectMotion();
  ObjectMotion(const ObjectMotion&) = delete;
  ObjectMotion& operator=(const ObjectMotion&) = delete;

  /// Forward kinematics with (q, v, a) (pinocchio::forwardKinematics), hand a's velocity and
  /// classical acceleration in LOCAL_WORLD_ALIGNED, then the rigid offset r = R_a t (world):
  ///   p = p_a + r, R = R_a R_t, v = v_a + omega x r, a = a_a + alpha x r + omega x (omega x r).
  /// Throws InvalidArgument naming q, v or a (sizes, finite, |x| <= kInputBound). Allocates
  /// nothing on success.
  const ObjectMotionState& compute(const Eigen::Ref<const Eigen::VectorXd>& q,
                                   const Eigen::Ref<const Eigen::VectorXd>& v,
                                   const Eigen::Ref<const Eigen::VectorXd>& a);
  const ObjectMotionState& state() const { return state_; }
  const Eigen::Matrix4d& referenceInGraspA() const { return reference_in_grasp_a_; }

 private:
  std::shared_ptr<const SystemModel> system_;
  Eigen::Matrix4d reference_in_grasp_a_;
  struct Buffers;
  std::unique_ptr<Buffers> buffers_;
  ObjectMotionState state_;
};

/// Settings of ObjectIdentifier. Units SI.
struct ObjectIdentifierSettings {
  /// Forgetting factor beta in (0, 1]: each update first scales the information by beta and
  /// adds back (1 - beta) of the prior's, so that old data fade towards the prior, not to no
  /// information. 1: no forgetting (the exact Bayesian posterior of all the data).
  double forgetting = 1.0;
  double force_noise = 1.0;   ///< std of each force component of w [N]; weight 1/sigma^2
  double moment_noise = 0.1;  ///< std of each moment component of w [N m]
  /// The prior, as independent Gaussian stds about the prior model: of the mass [kg], of each
  /// CoM coordinate [m] (times the prior mass m0: the std of m c), and of each inertia entry
  /// about the reference origin [kg m^2]. Prior information Lambda0 = diag(1 / std^2).
  double prior_mass_std = 1.0;
  double prior_com_std = 0.1;
  double prior_inertia_std = 0.1;
  /// A parameter counts as identified when the data has cut its posterior std below this
  /// fraction of its prior std (mass: std(m) / prior_mass_std; CoM: std(c_i) / prior_com_std,
  /// std(c_i) to first order in (m, m c); inertia: std(I_ij) / prior_inertia_std). In (0, 1).
  double identified_ratio = 0.1;
  ConsistencySettings consistency;  ///< of consistentEstimate() and objectModel()
};

/// Throws InvalidArgument naming the setting (forgetting, force_noise, ...) with the expected
/// range and the received value.
void validateIdentifierSettings(const ObjectIdentifierSettings& settings);

/// Which parameters the data reveal (ObjectIdentifier::excitation).
struct IdentificationReport {
  InertialParameters parameter_std;     ///< posterior std of each parameter, sqrt(diag(Lambda^-1))
  InertialParameters prior_std;         ///< prior std of each parameter, sqrt(diag(Lambda0^-1))
  std::array<bool, 10> parameter_identified{};  ///< std < identified_ratio * prior_std
  double mass_std = 0;                  ///< [kg]
  Eigen::Vector3d com_std = Eigen::Vector3d::Zero();  ///< [m], first order in (m, m c)
  bool mass_identified = false;
  std::array<bool, 3> com_identified{};  ///< c_x, c_y, c_z
  /// inertia_xx, _xy, _yy, _xz, _yz, _zz (about the reference origin): parameter_identified[4..9]
  std::array<bool, 6> inertia_identified{};
  /// Eigenvalues (ascending) and eigenvectors (columns) of the data information matrix D
  /// (Y^T W Y summed with the forgetting, without the prior). Their units are those of 1/pi_i
  /// pi_j: compare eigenvalues within one kind of parameter, or read the eigenvectors; a zero
  /// eigenvalue is a combination of parameters the motion does not excite.
  InertialParameters information_eigenvalues;
  Eigen::Matrix<double, 10, 10> information_eigenvectors;
  long samples = 0;  ///< number of updates since reset
};

/// Recursive least squares in information form with a Gaussian prior:
///   Lambda <- beta Lambda + (1 - beta) Lambda0 + Y^T W Y,
///   b      <- beta b      + (1 - beta) Lambda0 pi0 + Y^T W w,
///   pi_hat = Lambda^-1 b  (fixed-size 10 x 10 Cholesky),
/// W = diag(1/force_noise^2 (x3), 1/moment_noise^2 (x3)). With beta = 1 this is the posterior
/// mean of pi given the prior N(pi0, Lambda0^-1) and the samples w = Y pi + noise (noise of the
/// stated stds), and Lambda^-1 its covariance [kg^2, ...]: the errors pi_hat - pi are then
/// Gaussian with that covariance. Directions the motion does not excite keep the prior's
/// information and so stay at the prior. Allocates nothing after construction.
class ObjectIdentifier {
 public:
  /// Validates `settings`, then reset(prior).
  ObjectIdentifier(const ObjectModel& prior, const ObjectIdentifierSettings& settings = {});

  /// Starts over from `prior`, expressed in the reference frame (its own CoM frame: pi0 =
  /// parametersFromObject(prior), m c = 0): Lambda = Lambda0, b = Lambda0 pi0, D = 0.
  /// Throws InvalidArgument naming prior (ObjectModel::validate).
  void reset(const ObjectModel& prior);

  /// One sample: the regressor Y (objectRegressor) and the wrench w (objectWrenchOnObject) at
  /// one instant. Returns false, leaving the estimate unchanged, when Y or w is not finite or
  /// its magnitude exceeds kInputBound (the detail in lastReport(), as Controller::tryStep);
  /// allocates nothing either way.
  bool tryUpdate(const ObjectRegressorMatrix& Y, const Vector6d& w);
  /// tryUpdate, throwing InvalidArgument naming Y or w on a bad sample.
  void update(const ObjectRegressorMatrix& Y, const Vector6d& w);
  /// What the last tryUpdate found (status Ok after success).
  const StepReport& lastReport() const { return report_; }

  /// The raw least-squares (posterior mean) parameters pi_hat.
  const InertialParameters& estimate() const { return pi_hat_; }
  /// pi_hat projected onto the physically consistent set (consistentParameters).
  InertialParameters consistentEstimate() const;
  /// Lambda^-1: the posterior covariance (W carries the noise, so in SI units squared).
  Eigen::Matrix<double, 10, 10> covariance() const;
  /// sqrt(diag(Lambda^-1)): the posterior std of each parameter.
  InertialParameters parameterStd() const;
  /// Information of the data alone, D = sum Y^T W Y (with the same forgetting).
  const Eigen::Matrix<double, 10, 10>& informationMatrix() const { return D_; }
  const Eigen::Matrix<double, 10, 10>& information() const { return Lambda_; }
  /// Which parameters the motion excites (see IdentificationReport). Allocates nothing.
  const IdentificationReport& excitation() const;

  /// The ObjectModel to hand to Controller::setObject. Parameters not identified (excitation())
  /// take the prior's values exactly: an unidentified mass is the prior's mass, an unidentified
  /// CoM coordinate the prior's (0 in the reference frame, the prior's CoM frame; the identified
  /// ones are c_i = (m c_i) / m of the estimate, and m c is rebuilt with the chosen m), an
  /// unidentified inertia entry (about the reference origin) the prior's. Then the consistent
  /// projection (consistentParameters), then objectFromParameters with the prior's grasp
  /// placements. The posterior mean already stays near the prior in unexcited directions (the
  /// prior's information is all there is there); this makes it exact, so that a direction the
  /// motion barely excites does not drift the model. The prior is the model given to reset().
  /// Allocates nothing.
  ObjectModel objectModel() const;
  /// The prior model of the last reset (its CoM frame is the reference frame).
  const ObjectModel& prior() const { return prior_; }

  const ObjectIdentifierSettings& settings() const { return settings_; }
  const InertialParameters& priorParameters() const { return pi0_; }
  long samples() const { return samples_; }

 private:
  ObjectIdentifierSettings settings_;
  ObjectModel prior_;
  InertialParameters pi0_, lambda0_, pi_hat_;
  Vector6d w_diag_;
  Eigen::Matrix<double, 10, 10> Lambda_, D_;
  InertialParameters b_;
  Eigen::LLT<Eigen::Matrix<double, 10, 10>> llt_;
  long samples_ = 0;
  StepReport report_;
  mutable IdentificationReport excitation_;
  mutable Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 10, 10>> eigen_;
  mutable Eigen::Matrix<double, 10, 10> scratch_;
};

}  // namespace bimanual
