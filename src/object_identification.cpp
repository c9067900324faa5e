#include "bimanual/object_identification.hpp"

#include "bimanual/errors.hpp"
#include "bimanual/validation.hpp"

#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/regressor.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/spatial.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

namespace bimanual {

namespace {

using Matrix10d = Eigen::Matrix<double, 10, 10>;

constexpr const char* kParameterNames[kInertialParameterCount] = {
    "mass",       "first_moment_x", "first_moment_y", "first_moment_z", "inertia_xx",
    "inertia_xy", "inertia_yy",     "inertia_xz",     "inertia_yz",     "inertia_zz"};

/// Fills `r` for an entry of `what` that is not finite or beyond kInputBound; false then.
template <typename Matrix>
bool tryCheckFinite(const Matrix& X, const char* name, StepReport& r) {
  for (Eigen::Index j = 0; j < X.cols(); ++j)
    for (Eigen::Index i = 0; i < X.rows(); ++i) {
      const double x = X(i, j);
      if (std::isfinite(x) && std::abs(x) <= kInputBound) continue;
      r.status = Status::InvalidInput;
      r.check = std::isfinite(x) ? Check::Overflow : Check::NonFiniteValue;
      r.what = name;
      r.index = static_cast<int>(i);
      r.col = X.cols() > 1 ? static_cast<int>(j) : -1;
      r.value = x;
      r.bound = kInputBound;
      return false;
    }
  return true;
}

void checkParametersFinite(const InertialParameters& pi, const char* name) {
  for (int i = 0; i < kInertialParameterCount; ++i)
    if (!std::isfinite(pi[i]))
      throw InvalidArgument(std::string(name) + ": expected finite inertial parameters, got " +
                            kParameterNames[i] + " = " + detail::fmt(pi[i]));
}

void checkNumber(double x, double lo, double hi, bool lo_open, bool hi_open, const char* name,
                 const char* unit) {
  const bool ok = std::isfinite(x) && (lo_open ? x > lo : x >= lo) && (hi_open ? x < hi : x <= hi);
  if (!ok)
    throw InvalidArgument(std::string(name) + ": expected a number in " + (lo_open ? "(" : "[") +
                          detail::fmt(lo) + ", " + detail::fmt(hi) + (hi_open ? ")" : "]") +
                          unit + ", got " + detail::fmt(x));
}

}  // namespace

const char* inertialParameterName(int i) {
  if (i < 0 || i >= kInertialParameterCount)
    throw InvalidArgument("index: expected an inertial parameter index in [0, 9], got " +
                          std::to_string(i));
  return kParameterNames[i];
}

// --- conversions ---------------------------------------------------------------------------------

InertialParameters parametersFromObject(const ObjectModel& object,
                                        const Eigen::Matrix4d& reference_in_object) {
  object.validate();
  detail::checkRigidTransform(reference_in_object, "reference_in_object");
  const Eigen::Matrix3d Rr = reference_in_object.topLeftCorner<3, 3>();
  const Eigen::Vector3d c = -Rr.transpose() * reference_in_object.topRightCorner<3, 1>();
  const Eigen::Matrix3d I_c = Rr.transpose() * object.inertia * Rr;
  // pinocchio::Inertia(m, c, I_c) holds the inertia about the CoM; its dynamic parameters carry
  // the inertia about the origin, I_c + m (|c|^2 1 - c c^T).
  return pinocchio::Inertia(object.mass, c, 0.5 * (I_c + I_c.transpose())).toDynamicParameters();
}

ObjectModel objectFromParameters(const InertialParameters& pi, const ObjectModel& reference) {
  checkParametersFinite(pi, "parameters");
  if (!(pi[0] > 0))
    throw InvalidArgument("parameters: expected a positive mass, got " + detail::fmt(pi[0]) +
                          " kg (consistentParameters makes the parameters physical)");
  const pinocchio::Inertia inertia = pinocchio::Inertia::FromDynamicParameters(pi);
  const Eigen::Vector3d c = inertia.lever();
  ObjectModel o;
  o.mass = pi[0];
  o.inertia = inertia.inertia().matrix();  // about the CoM: I - m (|c|^2 1 - c c^T)
  // The CoM frame is the reference frame translated by c: grasp_i' = translation(-c) grasp_i.
  o.grasp_a = reference.grasp_a;
  o.grasp_b = reference.grasp_b;
  o.grasp_a.topRightCorner<3, 1>() -= c;
  o.grasp_b.topRightCorner<3, 1>() -= c;
  try {
    validateObjectInertia(o.inertia, "parameters (inertia about the CoM)");
  } catch (const InvalidArgument& e) {
    throw InvalidArgument(std::string(e.what()) +
                          " (consistentParameters makes the parameters physical)");
  }
  detail::checkRigidTransform(o.grasp_a, "reference.grasp_a");
  detail::checkRigidTransform(o.grasp_b, "reference.grasp_b");
  return o;
}

Eigen::Matrix4d pseudoInertia(const InertialParameters& pi) {
  return pinocchio::PseudoInertia::FromDynamicParameters(pi).toMatrix();
}

InertialParameters parametersFromPseudoInertia(const Eigen::Matrix4d& J) {
  return pinocchio::PseudoInertia::FromMatrix(J).toDynamicParameters();
}

// --- physical consistency ------------------------------------------------------------------------

bool isConsistent(const InertialParameters& pi, const ConsistencySettings& s) {
  if (!pi.allFinite() || !(pi[0] >= s.min_mass)) return false;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(pseudoInertia(pi),
                                                           Eigen::EigenvaluesOnly);
  return eig.eigenvalues().minCoeff() >= s.epsilon;
}

InertialParameters consistentParameters(const InertialParameters& pi,
                                        const ConsistencySettings& s) {
  if (isConsistent(pi, s)) return pi;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(pseudoInertia(pi));
  const Eigen::Vector4d l = eig.eigenvalues().cwiseMax(s.epsilon);
  Eigen::Matrix4d J = eig.eigenvectors() * l.asDiagonal() * eig.eigenvectors().transpose();
  J = 0.5 * (J + J.transpose());
  if (J(3, 3) < s.min_mass) J(3, 3) = s.min_mass;  // a PSD matrix plus a diagonal >= 0 stays PSD
  return parametersFromPseudoInertia(J);
}

// --- regressor and wrench ------------------------------------------------------------------------

void objectRegressor(const Eigen::Matrix3d& R, const Eigen::Vector3d& v_lin,
                     const Eigen::Vector3d& omega, const Eigen::Vector3d& a_lin,
                     const Eigen::Vector3d& alpha, const Eigen::Vector3d& gravity,
                     ObjectRegressorMatrix& Y) {
  const Eigen::Matrix3d Rt = R.transpose();
  // Local spatial velocity and acceleration: the spatial linear acceleration is the classical
  // one minus omega x v; gravity enters as the acceleration -g (a body at rest feels I (-g)).
  const pinocchio::Motion v(Rt * v_lin, Rt * omega);
  const pinocchio::Motion a(Rt * (a_lin - omega.cross(v_lin) - gravity), Rt * alpha);
  pinocchio::bodyRegressor(v, a, Y);
}

void objectRegressor(const ObjectMotionState& m, const Eigen::Vector3d& gravity,
                     ObjectRegressorMatrix& Y) {
  objectRegressor(m.R, m.v_lin, m.omega, m.a_lin, m.alpha, gravity, Y);
}

void objectWrenchOnObject(const Eigen::Ref<const Eigen::VectorXd>& lambda_a,
                          const Eigen::Ref<const Eigen::VectorXd>& lambda_b,
                          const Eigen::Vector3d& p_a, const Eigen::Vector3d& p_b,
                          const Eigen::Matrix3d& R, const Eigen::Vector3d& p, Vector6d& w) {
  detail::checkVector(lambda_a, 6, "lambda_a", "spatial wrench (force, moment)");
  detail::checkVector(lambda_b, 6, "lambda_b", "spatial wrench (force, moment)");
  const Eigen::Vector3d f_a = lambda_a.head<3>(), f_b = lambda_b.head<3>();
  const Eigen::Vector3d f = -(f_a + f_b);
  const Eigen::Vector3d n =
      -(lambda_a.tail<3>() + (p_a - p).cross(f_a) + lambda_b.tail<3>() + (p_b - p).cross(f_b));
  w.head<3>().noalias() = R.transpose() * f;
  w.tail<3>().noalias() = R.transpose() * n;
}

// --- object motion from the arms -----------------------------------------------------------------

struct ObjectMotion::Buffers {
  explicit Buffers(const pinocchio::Model& model) : data(model) {}
  pinocchio::Data data;
};

ObjectMotion::ObjectMotion(const SystemModel& system, const Eigen::Matrix4d& reference_in_grasp_a)
    : system_(std::make_shared<const SystemModel>(system)),
      reference_in_grasp_a_(reference_in_grasp_a) {
  if (system.taskSpace() != TaskSpace::Spatial)
    throw InvalidArgument("system: the object's identification needs a spatial system (k = 6), "
                          "got a planar one (k = 3)");
  detail::checkRigidTransform(reference_in_grasp_a, "reference_in_grasp_a");
  buffers_ = std::make_unique<Buffers>(system_->robot());
}

ObjectMotion::~ObjectMotion() = default;

const ObjectMotionState& ObjectMotion::compute(const Eigen::Ref<const Eigen::VectorXd>& q,
                                               const Eigen::Ref<const Eigen::VectorXd>& v,
                                               const Eigen::Ref<const Eigen::VectorXd>& a) {
  const SystemModel& s = *system_;
  detail::checkVector(q, s.nq(), "q", "model.nq");
  detail::checkVector(v, s.nv(), "v", "model.nv");
  detail::checkVector(a, s.nv(), "a", "model.nv");
  const pinocchio::Model& model = s.robot();
  pinocchio::Data& data = buffers_->data;
  pinocchio::forwardKinematics(model, data, q, v, a);
  const pinocchio::FrameIndex fid = s.frameA();
  const pinocchio::SE3& oMa = pinocchio::updateFramePlacement(model, data, fid);
  const pinocchio::Motion v_a =
      pinocchio::getFrameVelocity(model, data, fid, pinocchio::LOCAL_WORLD_ALIGNED);
  const pinocchio::Motion a_a =
      pinocchio::getFrameClassicalAcceleration(model, data, fid, pinocchio::LOCAL_WORLD_ALIGNED);
  ObjectMotionState& m = state_;
  const Eigen::Vector3d r = oMa.rotation() * reference_in_grasp_a_.topRightCorner<3, 1>();
  m.R.noalias() = oMa.rotation() * reference_in_grasp_a_.topLeftCorner<3, 3>();
  m.p = oMa.translation() + r;
  m.omega = v_a.angular();
  m.alpha = a_a.angular();
  m.v_lin = v_a.linear() + m.omega.cross(r);
  m.a_lin = a_a.linear() + m.alpha.cross(r) + m.omega.cross(m.omega.cross(r));
  return m;
}

// --- the identifier ------------------------------------------------------------------------------

void validateIdentifierSettings(const ObjectIdentifierSettings& s) {
  checkNumber(s.forgetting, 0.0, 1.0, true, false, "forgetting", "");
  checkNumber(s.force_noise, 0.0, kInputBound, true, false, "force_noise", " [N]");
  checkNumber(s.moment_noise, 0.0, kInputBound, true, false, "moment_noise", " [N m]");
  checkNumber(s.prior_mass_std, 0.0, kInputBound, true, false, "prior_mass_std", " [kg]");
  checkNumber(s.prior_com_std, 0.0, kInputBound, true, false, "prior_com_std", " [m]");
  checkNumber(s.prior_inertia_std, 0.0, kInputBound, true, false, "prior_inertia_std",
              " [kg m^2]");
  checkNumber(s.identified_ratio, 0.0, 1.0, true, true, "identified_ratio", "");
  checkNumber(s.consistency.min_mass, 0.0, kInputBound, true, false, "min_mass", " [kg]");
  checkNumber(s.consistency.epsilon, 0.0, kInputBound, true, false, "consistency_epsilon", "");
  // 1/std^2 must be a finite, non-zero information.
  for (const auto& [x, name] : {std::pair{s.force_noise, "force_noise"},
                                std::pair{s.moment_noise, "moment_noise"},
                                std::pair{s.prior_mass_std, "prior_mass_std"},
                                std::pair{s.prior_com_std, "prior_com_std"},
                                std::pair{s.prior_inertia_std, "prior_inertia_std"}}) {
    const double info = 1.0 / (x * x);
    if (!(std::isfinite(info) && info > 0))
      throw InvalidArgument(std::string(name) + ": expected a std whose information 1/std^2 is "
                            "a finite positive number, got " + detail::fmt(x));
  }
}

ObjectIdentifier::ObjectIdentifier(const ObjectModel& prior, const ObjectIdentifierSettings& s)
    : settings_(s) {
  validateIdentifierSettings(settings_);
  const double sf = 1.0 / (s.force_noise * s.force_noise);
  const double sm = 1.0 / (s.moment_noise * s.moment_noise);
  w_diag_ << sf, sf, sf, sm, sm, sm;
  reset(prior);
}

void ObjectIdentifier::reset(const ObjectModel& prior) {
  try {
    prior.validate();
  } catch (const InvalidArgument& e) {
    throw InvalidArgument(std::string("prior: ") + e.what());
  }
  const ObjectIdentifierSettings& s = settings_;
  const double h_std = prior.mass * s.prior_com_std;  // std of m c from the std of c
  InertialParameters prior_std;
  prior_std << s.prior_mass_std, h_std, h_std, h_std, s.prior_inertia_std, s.prior_inertia_std,
      s.prior_inertia_std, s.prior_inertia_std, s.prior_inertia_std, s.prior_inertia_std;
  const InertialParameters lambda0 = prior_std.array().square().inverse();
  if (!lambda0.allFinite() || !(lambda0.array() > 0).all())
    throw InvalidArgument("prior_com_std: expected prior.mass * prior_com_std with a finite "
                          "positive information 1/std^2, got a std of " + detail::fmt(h_std) +
                          " kg m");
  prior_ = prior;
  pi0_ = parametersFromObject(prior);
  lambda0_ = lambda0;
  Lambda_ = lambda0_.asDiagonal();
  b_ = lambda0_.cwiseProduct(pi0_);
  D_.setZero();
  pi_hat_ = pi0_;
  llt_.compute(Lambda_);
  samples_ = 0;
  report_ = StepReport{};
}

bool ObjectIdentifier::tryUpdate(const ObjectRegressorMatrix& Y, const Vector6d& w) {
  report_ = StepReport{};
  if (!tryCheckFinite(Y, "Y", report_) || !tryCheckFinite(w, "w", report_)) return false;
  const double beta = settings_.forgetting;
  // Y^T W Y and Y^T W w, W diagonal
  scratch_.noalias() = Y.transpose() * w_diag_.asDiagonal() * Y;
  InertialParameters yw;
  yw.noalias() = Y.transpose() * w_diag_.cwiseProduct(w);
  if (!scratch_.allFinite() || !yw.allFinite()) {  // products overflowing a double
    report_.status = Status::InvalidInput;
    report_.check = Check::Overflow;
    report_.what = scratch_.allFinite() ? "w" : "Y";
    report_.value = scratch_.allFinite() ? w.cwiseAbs().maxCoeff() : Y.cwiseAbs().maxCoeff();
    report_.bound = kInputBound;
    return false;
  }
  if (beta < 1.0) {
    Lambda_ *= beta;
    Lambda_.diagonal() += (1.0 - beta) * lambda0_;
    b_ *= beta;
    b_ += (1.0 - beta) * lambda0_.cwiseProduct(pi0_);
    D_ *= beta;
  }
  Lambda_ += scratch_;
  D_ += scratch_;
  b_ += yw;
  // From Lambda = Lambda0 at reset, Lambda = Lambda0 + D after every update (beta Lambda0 +
  // (1 - beta) Lambda0 = Lambda0): positive definite, so the Cholesky succeeds.
  llt_.compute(Lambda_);
  pi_hat_ = llt_.solve(b_);
  ++samples_;
  return true;
}

void ObjectIdentifier::update(const ObjectRegressorMatrix& Y, const Vector6d& w) {
  if (!tryUpdate(Y, w)) throwIfFailed(report_);
}

InertialParameters ObjectIdentifier::consistentEstimate() const {
  return consistentParameters(pi_hat_, settings_.consistency);
}

Eigen::Matrix<double, 10, 10> ObjectIdentifier::covariance() const {
  return llt_.solve(Matrix10d::Identity());
}

InertialParameters ObjectIdentifier::parameterStd() const {
  scratch_ = llt_.solve(Matrix10d::Identity());
  return scratch_.diagonal().cwiseSqrt();
}

const IdentificationReport& ObjectIdentifier::excitation() const {
  IdentificationReport& r = excitation_;
  const ObjectIdentifierSettings& s = settings_;
  scratch_ = llt_.solve(Matrix10d::Identity());  // the covariance
  const Matrix10d& C = scratch_;
  r.parameter_std = C.diagonal().cwiseSqrt();
  r.prior_std = lambda0_.cwiseSqrt().cwiseInverse();
  for (int i = 0; i < kInertialParameterCount; ++i)
    r.parameter_identified[i] = r.parameter_std[i] < s.identified_ratio * r.prior_std[i];
  r.mass_std = r.parameter_std[0];
  r.mass_identified = r.parameter_identified[0];
  // c = h / m to first order about the estimate: dc_i = (dh_i - c_i dm) / m.
  const double m = pi_hat_[0];
  for (int i = 0; i < 3; ++i) {
    const double c_i = m > 0 ? pi_hat_[1 + i] / m : 0.0;
    const double var = C(1 + i, 1 + i) - 2.0 * c_i * C(0, 1 + i) + c_i * c_i * C(0, 0);
    r.com_std[i] = m > 0 ? std::sqrt(std::max(var, 0.0)) / m
                         : std::numeric_limits<double>::infinity();
    r.com_identified[i] = r.com_std[i] < s.identified_ratio * s.prior_com_std;
  }
  for (int i = 0; i < 6; ++i) r.inertia_identified[i] = r.parameter_identified[4 + i];
  eigen_.compute(D_);
  r.information_eigenvalues = eigen_.eigenvalues();
  r.information_eigenvectors = eigen_.eigenvectors();
  r.samples = samples_;
  return r;
}

ObjectModel ObjectIdentifier::objectModel() const {
  const IdentificationReport& r = excitation();
  // In (m, c): an unidentified mass is the prior's; an unidentified CoM coordinate is the
  // prior's, c_i = 0 (the prior's CoM is the reference origin); then m c.
  const double m_hat = pi_hat_[0];
  const double m = r.mass_identified ? m_hat : pi0_[0];
  InertialParameters pi = pi_hat_;
  pi[0] = m;
  for (int i = 0; i < 3; ++i)
    pi[1 + i] = r.com_identified[i] && m_hat > 0 ? m * (pi_hat_[1 + i] / m_hat) : 0.0;
  for (int i = 0; i < 6; ++i)
    if (!r.inertia_identified[i]) pi[4 + i] = pi0_[4 + i];
  return objectFromParameters(consistentParameters(pi, settings_.consistency), prior_);
}

}  // namespace bimanual
