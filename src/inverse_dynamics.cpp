#include "bimanual/inverse_dynamics.hpp"

#include "bimanual/errors.hpp"
#include "bimanual/projector.hpp"
#include "bimanual/structured_route.hpp"

#include <limits>
#include <sstream>

namespace bimanual {

InverseDynamics::InverseDynamics(int nv, int k, int nu) : W_llt(nu) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  A.setConstant(nv - k, nu, nan);
  LinvAt.setConstant(nu, nv - k, nan);
  LinvAt_hcoeffs.setConstant(nv - k, nan);
  d.setConstant(nv - k, nan);
  Winv_At.setConstant(nu, nv - k, nan);
  gram.setConstant(nv - k, nv - k, nan);
  Winv_tau0.setConstant(nu, nan);
  tau.setConstant(nu, nan);
  rhs.setConstant(nv, nan);
  r.setConstant(nv - k, nan);
}

void actuatedProjector(const Eigen::Ref<const Eigen::MatrixXd>& P,
                       const Eigen::Ref<const Eigen::MatrixXd>& S, Eigen::Ref<Eigen::MatrixXd> A) {
  // Full actuation (S = I) is the common case: skip the (nv - k) x nv x nv product.
  if (S.rows() == S.cols() && S.isIdentity(0.0))
    A = P;
  else
    A.noalias() = P * S.transpose();
}

void solveGramInPlace(const InverseDynamics& id, Eigen::Ref<Eigen::MatrixXd> X) {
  const Eigen::Index m = id.LinvAt.cols();
  const auto R = id.LinvAt.topLeftCorner(m, m).triangularView<Eigen::Upper>();
  R.transpose().solveInPlace(X);
  R.solveInPlace(X);
}

bool tryFactorizeWeightedInverse(const Eigen::Ref<const Eigen::MatrixXd>& P,
                                 const Eigen::Ref<const Eigen::MatrixXd>& S,
                                 double rank_tolerance, InverseDynamics& id) {
  actuatedProjector(P, S, id.A);
  // W = L L^T: A W^-1 A^T = (L^-1 A^T)^T (L^-1 A^T) = R^T R with L^-1 A^T = Q [R; 0].
  id.LinvAt = id.A.transpose();
  id.W_llt.matrixL().solveInPlace(id.LinvAt);
  id.Winv_At = id.LinvAt;
  id.W_llt.matrixU().solveInPlace(id.Winv_At);
  householderQrInPlace(id.LinvAt, id.LinvAt_hcoeffs);
  const Eigen::Index m = id.LinvAt.cols();
  id.rank = qrDiagonalRank(id.LinvAt, rank_tolerance, id.min_pivot, id.max_pivot);
  id.gram.noalias() = id.A * id.Winv_At;
  return id.rank == m;
}

void factorizeWeightedInverse(const Eigen::Ref<const Eigen::MatrixXd>& P,
                              const Eigen::Ref<const Eigen::MatrixXd>& S, double rank_tolerance,
                              InverseDynamics& id) {
  if (!tryFactorizeWeightedInverse(P, S, rank_tolerance, id)) {
    std::ostringstream msg;
    msg << "S: P S^T must have full row rank nv - k = " << id.A.rows()
        << " so that the actuation can produce every constraint-consistent motion; got "
           "smallest |diag(R)| of the QR of W^-1/2 (P S^T)^T = "
        << detail::fmt(id.min_pivot) << " <= rank_tolerance = " << detail::fmt(rank_tolerance)
        << " (rank " << id.rank << ", largest " << detail::fmt(id.max_pivot) << ")";
    throw SingularConfiguration(msg.str());
  }
}

void applyWeightedInverse(InverseDynamics& id, const Eigen::Ref<const Eigen::VectorXd>& y,
                          Eigen::Ref<Eigen::VectorXd> out) {
  id.r = y;
  solveGramInPlace(id, id.r);
  out.noalias() = id.Winv_At * id.r;
}

void computeTorque(const Eigen::Ref<const Eigen::MatrixXd>& P,
                   const Eigen::Ref<const Eigen::MatrixXd>& M_hat,
                   const Eigen::Ref<const Eigen::VectorXd>& h_hat,
                   const Eigen::Ref<const Eigen::VectorXd>& a_des,
                   const Eigen::Ref<const Eigen::VectorXd>& tau0, InverseDynamics& id) {
  id.rhs = h_hat;
  id.rhs.noalias() += M_hat * a_des;
  id.d.noalias() = P * id.rhs;
  id.Winv_tau0 = tau0;
  id.W_llt.solveInPlace(id.Winv_tau0);
  // tau = W^-1 tau0 + A^# (d - A W^-1 tau0)
  id.r = id.d;
  id.r.noalias() -= id.A * id.Winv_tau0;
  solveGramInPlace(id, id.r);
  id.tau = id.Winv_tau0;
  id.tau.noalias() += id.Winv_At * id.r;
}

}  // namespace bimanual
