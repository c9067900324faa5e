#pragma once
/// Exceptions of the bimanual library. Every message names the argument, what was expected and what
/// was received; a numerical failure carries the measured number. The Python bindings raise
/// InvalidArgumentError (a ValueError) and SingularConfigurationError (a RuntimeError) with the same
/// text. The real-time step does not throw: Controller::tryStep returns a Status and records a
/// StepReport (status.hpp); step() turns a bad report into these exceptions (throwIfFailed).

#include <Eigen/Core>

#include <stdexcept>
#include <string>

namespace bimanual {

/// A caller passed a value of the wrong size, a non-finite number, a weight that is not symmetric
/// positive definite, or an unknown name.
class InvalidArgument : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// A frame name that the robot model does not have; the message lists the frames it has.
class UnknownFrame : public InvalidArgument {
 public:
  using InvalidArgument::InvalidArgument;
};

/// A robot description that cannot be read (missing file, malformed URDF or archive).
class ModelFileError : public InvalidArgument {
 public:
  using InvalidArgument::InvalidArgument;
};

/// A configuration at which the method is undefined: a grasp Jacobian J_g or a stacked hand
/// Jacobian J of rank below its row count, or an actuation that cannot produce the
/// constraint-consistent motions (P S^T of rank below nv - k).
class SingularConfiguration : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// No torque within the controller's limits (torque, friction cones, grip force) realises the
/// object's motion, even relaxed (Status::Infeasible).
class LimitsInfeasible : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A method called before the one it needs (e.g. computeTorque before computeTerms).
class CallOrderError : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

namespace detail {

/// Throws InvalidArgument unless `x` has `expected` entries and all of them are finite and of
/// magnitude <= kInputBound (status.hpp; the checks below bound their entries the same way).
/// `what` describes the expected size in words, e.g. "model.nq".
void checkVector(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Index expected,
                 const char* name, const char* what);

/// Throws InvalidArgument unless `X` is `rows` x `cols` and finite.
void checkMatrix(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::Index rows, Eigen::Index cols,
                 const char* name);

/// Throws InvalidArgument unless `W` is n x n, finite, symmetric (to a relative 1e-10) and
/// positive definite. `what` says what it weighs.
void checkWeight(const Eigen::Ref<const Eigen::MatrixXd>& W, Eigen::Index n, const char* name);

/// Throws InvalidArgument unless `R` is a finite 3x3 rotation matrix (R^T R = I to 1e-9, det +1).
void checkRotation(const Eigen::Ref<const Eigen::MatrixXd>& R, const char* name);

/// Throws InvalidArgument unless `T` is a finite 4x4 rigid transform (rotation block, last row
/// 0 0 0 1).
void checkRigidTransform(const Eigen::Ref<const Eigen::MatrixXd>& T, const char* name);

/// Throws InvalidArgument unless `x` is finite, positive and <= kInputBound.
void checkPositive(double x, const char* name);

/// "3.1e-13": a number formatted for messages.
std::string fmt(double x);

}  // namespace detail
}  // namespace bimanual
