#include "bimanual/errors.hpp"

#include <Eigen/Eigenvalues>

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
  const double lmin = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(W, Eigen::EigenvaluesOnly)
                          .eigenvalues()
                          .minCoeff();
  if (!(lmin > 1e-12 * scale))
    throw InvalidArgument(std::string(name) +
                          ": expected a positive definite matrix, got smallest eigenvalue " +
                          fmt(lmin));
}

void checkPositive(double x, const char* name) {
  if (!(std::isfinite(x) && x > 0))
    throw InvalidArgument(std::string(name) + ": expected a finite positive number, got " +
                          fmt(x));
}

}  // namespace bimanual::detail
