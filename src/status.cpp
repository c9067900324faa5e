#include "bimanual/status.hpp"

#include "bimanual/errors.hpp"

#include <Eigen/LU>

#include <cmath>
#include <sstream>

namespace bimanual {

const char* toString(Status status) {
  switch (status) {
    case Status::Ok: return "Ok";
    case Status::Singular: return "Singular";
    case Status::InvalidInput: return "InvalidInput";
    case Status::NonFinite: return "NonFinite";
    case Status::Constrained: return "Constrained";
    case Status::Relaxed: return "Relaxed";
    case Status::Infeasible: return "Infeasible";
  }
  return "unknown status";
}

std::string describe(const StepReport& r) {
  using detail::fmt;
  std::ostringstream msg;
  switch (r.check) {
    case Check::None:
      msg << "no failure (status " << toString(r.status) << ")";
      break;
    case Check::Size:
      msg << r.what << ": expected a vector of size " << r.expected << " (" << r.expected_words
          << "), got size " << r.received;
      break;
    case Check::NonFiniteValue:
      msg << r.what << ": expected finite values, got " << r.value << " at index ";
      if (r.col < 0)
        msg << r.index;
      else
        msg << "(" << r.index << ", " << r.col << ")";
      break;
    case Check::Overflow:
      msg << r.what << ": expected |x| <= " << fmt(r.bound)
          << " (larger values overflow the dynamics), got " << fmt(r.value) << " at index "
          << r.index;
      break;
    case Check::NotRotation:
      msg << r.what << ": expected a rotation matrix, got max |R^T R - I| = " << fmt(r.value);
      break;
    case Check::NotRightHanded:
      msg << r.what << ": expected a rotation matrix with det R = +1, got det R = "
          << fmt(r.value);
      break;
    case Check::GraspJacobianRank:
      msg << "grasp Jacobian: smallest |diag(R)| = " << fmt(r.value)
          << " <= rank_tolerance = " << fmt(r.bound) << " (J_g rank " << r.received << " of "
          << r.expected
          << "): the arms are at a singular configuration (stretched or aligned)";
      break;
    case Check::ConstraintRank:
      msg << r.what << ": smallest |diag(R)| = " << fmt(r.value) << " <= rank_tolerance = "
          << fmt(r.bound) << " (rank " << r.received << " of " << r.expected
          << "): at this q the contacts constrain dependent directions, or an arm or a leg is "
             "singular";
      break;
    case Check::TaskRank:
      msg << "object task: [J_g; J_ob] must have rank 2k = " << r.expected
          << " for eq. (21); got smallest pivot |diag(R)| = " << fmt(r.value)
          << " <= rank_tolerance = " << fmt(r.bound) << " (rank " << r.received << " of "
          << r.expected << ", QR of [J_g; J_ob]^T): the arms are at a singular configuration";
      break;
    case Check::HandJacobianRank:
      msg << "hand Jacobian J = [J_a; J_b]: smallest |diag(R)| = " << fmt(r.value)
          << " <= rank_tolerance = " << fmt(r.bound)
          << ": a hand is at a singular configuration, eq. (14) has no unique solution";
      break;
    case Check::HandJacobianConditioning:
      msg << "hand Jacobian J = [J_a; J_b]: smallest |diag(R)| = " << fmt(r.value)
          << " <= rank_tolerance^(1/2) = " << fmt(r.bound) << " (rank " << r.received << " of "
          << r.expected
          << " at that tolerance): the contact-force cost of eq. (15) squares the condition "
             "number of J (W_c = C^T W_lambda C); a hand is at or near a singular configuration";
      break;
    case Check::ActuationRank:
      msg << "S: P S^T must have full row rank nv - k = " << r.expected
          << " so that the actuation can produce every constraint-consistent motion; got "
             "smallest |diag(R)| of the QR of W^-1/2 (P S^T)^T = "
          << fmt(r.value) << " <= rank_tolerance = " << fmt(r.bound) << " (rank " << r.received
          << " of " << r.expected << ")";
      break;
    case Check::NotConvex:
      msg << "W_lambda: the contact-force cost is not strictly convex on the constraint-consistent "
             "torques here (S W_c S^T + alpha A^T A is not positive definite)";
      break;
    case Check::Closure:
      if (r.status == Status::InvalidInput) {  // the caller's a_des (Controller::computeTorque)
        msg << r.what << ": expected a constraint-consistent acceleration, J_g a + Jdot_g v = 0 "
                         "(eq. (6) differentiated), got a residual "
            << fmt(r.value) << " > " << fmt(r.bound) << " (relative to the terms' scale)";
        break;
      }
      msg << "closure: the desired acceleration violates J_g a + Jdot_g v = 0 (eq. (6) "
             "differentiated) by "
          << fmt(r.value) << " > " << fmt(r.bound)
          << " (relative to the terms' scale); smallest pivot |diag(R)| of the QRs of J_g^T and "
             "[J_g; J_ob]^T = "
          << fmt(r.pivot) << ": the arms are at or near a singular configuration";
      break;
    case Check::NonFiniteResult:
      msg << r.what << ": the computation gave non-finite values (ill-conditioned "
                       "configuration); smallest pivot |diag(R)| = "
          << fmt(r.pivot);
      break;
    case Check::InternalForces:
      msg << r.what << ": the internal-force coordinates are undefined here (pivot "
          << fmt(r.value) << " <= " << fmt(r.bound)
          << "): the grasp points coincide, or the cost does not fix the free coordinates";
      break;
    case Check::Limits: {
      const std::string what = r.what;
      msg << "limits: no torque within the limits realises the object's motion ("
          << r.expected_words << "); the analytic optimum breaks " << what;
      if (r.index >= 0)
        msg << (what.rfind("tau", 0) == 0 ? " at joint " : " at row ") << r.index;
      msg << " by " << fmt(r.value) << " (relative to max(1, |bound|); tolerance "
          << fmt(r.bound) << ")";
      break;
    }
  }
  return msg.str();
}

void throwIfFailed(const StepReport& r) {
  switch (r.status) {
    case Status::Ok:
    case Status::Constrained:
    case Status::Relaxed: return;
    case Status::InvalidInput: throw InvalidArgument(describe(r));
    case Status::Infeasible: throw LimitsInfeasible(describe(r));
    case Status::Singular:
    case Status::NonFinite: throw SingularConfiguration(describe(r));
  }
  throw SingularConfiguration(describe(r));
}

namespace detail {

bool tryCheckVector(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Index expected,
                    const char* name, const char* what, StepReport& r) {
  if (x.size() != expected) {
    r.status = Status::InvalidInput;
    r.check = Check::Size;
    r.what = name;
    r.expected_words = what;
    r.expected = static_cast<int>(expected);
    r.received = static_cast<int>(x.size());
    return false;
  }
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    const double xi = x[i];
    if (std::isfinite(xi) && std::abs(xi) <= kInputBound) continue;
    r.status = Status::InvalidInput;
    r.check = std::isfinite(xi) ? Check::Overflow : Check::NonFiniteValue;
    r.what = name;
    r.index = static_cast<int>(i);
    r.value = xi;
    r.bound = kInputBound;
    return false;
  }
  return true;
}

bool tryCheckRotation(const Eigen::Matrix3d& R, const char* name, StepReport& r) {
  for (int j = 0; j < 3; ++j)
    for (int i = 0; i < 3; ++i)
      if (!std::isfinite(R(i, j))) {
        r.status = Status::InvalidInput;
        r.check = Check::NonFiniteValue;
        r.what = name;
        r.index = i;
        r.col = j;
        r.value = R(i, j);
        return false;
      }
  const double orth = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (!(orth <= 1e-9)) {
    r.status = Status::InvalidInput;
    r.check = Check::NotRotation;
    r.what = name;
    r.value = orth;
    r.bound = 1e-9;
    return false;
  }
  const double det = R.determinant();
  if (det < 0) {
    r.status = Status::InvalidInput;
    r.check = Check::NotRightHanded;
    r.what = name;
    r.value = det;
    return false;
  }
  return true;
}

}  // namespace detail
}  // namespace bimanual
