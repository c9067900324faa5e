#include "bimanual/errors.hpp"

#include "bimanual/status.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include <cmath>
#include <cstdio>
#include <sstream>

namespace bimanual::detail {

std::string fmt(double x) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.3g", x);
  return buffer;
}

namespace {
template <typename Derived>
void checkFinite(const Eigen::DenseBase<Derived>& x, const char* name) {
  for (Eigen::Index j = 0; j < x.cols(); ++j)
    for (Eigen::Index i = 0; i < x.rows(); ++i)
      if (!std::isfinite(x(i, j))) {
        std::ostringstream msg;
        msg << name << ": expected finite values, got " << x(i, j) << " at index ";
        if (x.cols() == 1)
          msg << i;
        else
          msg << "(" << i << ", " << j << ")";
        throw InvalidArgument(msg.str());
      } else if (std::abs(x(i, j)) > kInputBound) {
        std::ostringstream msg;
        msg << name << ": expected |x| <= " << fmt(kInputBound)
            << " (larger values overflow the dynamics), got " << fmt(x(i, j)) << " at index ";
        if (x.cols() == 1)
          msg << i;
        else
          msg << "(" << i << ", " << j << ")";
        throw InvalidArgument(msg.str());
      }
}
}  // namespace

void checkVector(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Index expected,
                 const char* name, const char* what) {
  if (x.size() != expected) {
    std::ostringstream msg;
    msg << name << ": expected a vector of size " << expected << " (" << what << "), got size "
        << x.size();
    throw InvalidArgument(msg.str());
  }
  checkFinite(x, name);
}

void checkMatrix(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::Index rows, Eigen::Index cols,
                 const char* name) {
  if (X.rows() != rows || X.cols() != cols) {
    std::ostringstream msg;
    msg << name << ": expected a " << rows << "x" << cols << " matrix, got " << X.rows() << "x"
        << X.cols();
    throw InvalidArgument(msg.str());
  }
  checkFinite(X, name);
}

void checkWeight(const Eigen::Ref<const Eigen::MatrixXd>& W, Eigen::Index n, const char* name) {
  checkMatrix(W, n, n, name);
  const double scale = std::max(1.0, W.cwiseAbs().maxCoeff());
  const double asym = (W - W.transpose()).cwiseAbs().maxCoeff();
  if (asym > 1e-10 * scale)
    throw InvalidArgument(std::string(name) +
                          ": expected a symmetric matrix, got max |W - W^T| = " + fmt(asym));
  // A 3x3 weight (an inertia) takes the fixed-size solver: no heap, so that checking an object
  // model (Controller::setObject) can run in the control loop.
  const double lmin =
      n == 3 ? Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(Eigen::Matrix3d(W),
                                                              Eigen::EigenvaluesOnly)
                   .eigenvalues()
                   .minCoeff()
             : Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(W, Eigen::EigenvaluesOnly)
                   .eigenvalues()
                   .minCoeff();
  if (!(lmin > 1e-12 * scale))
    throw InvalidArgument(std::string(name) +
                          ": expected a positive definite matrix, got smallest eigenvalue " +
                          fmt(lmin));
}

void checkRotation(const Eigen::Ref<const Eigen::MatrixXd>& R, const char* name) {
  checkMatrix(R, 3, 3, name);
  const Eigen::Matrix3d R3 = R;
  const double orth = (R3.transpose() * R3 - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (!(orth <= 1e-9))
    throw InvalidArgument(std::string(name) + ": expected a rotation matrix, got max |R^T R - I| = " +
                          fmt(orth));
  if (R3.determinant() < 0)
    throw InvalidArgument(std::string(name) +
                          ": expected a rotation matrix with det R = +1, got det R = " +
                          fmt(R3.determinant()));
}

void checkRigidTransform(const Eigen::Ref<const Eigen::MatrixXd>& T, const char* name) {
  checkMatrix(T, 4, 4, name);
  const Eigen::Matrix4d T4 = T;
  if (!T4.row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1), 1e-12))
    throw InvalidArgument(std::string(name) +
                          ": expected a rigid 4x4 transform with last row 0 0 0 1, got last row " +
                          fmt(T4(3, 0)) + " " + fmt(T4(3, 1)) + " " + fmt(T4(3, 2)) + " " +
                          fmt(T4(3, 3)));
  checkRotation(T4.topLeftCorner<3, 3>(), name);
}

void checkPositive(double x, const char* name) {
  if (!(std::isfinite(x) && x > 0))
    throw InvalidArgument(std::string(name) + ": expected a finite positive number, got " +
                          fmt(x));
  if (x > kInputBound)
    throw InvalidArgument(std::string(name) + ": expected a number <= " + fmt(kInputBound) +
                          " (larger values overflow the dynamics), got " + fmt(x));
}

}  // namespace bimanual::detail
