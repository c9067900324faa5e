#include "bimanual/inverse_dynamics.hpp"

#include "bimanual/errors.hpp"

#include <limits>
#include <sstream>

namespace bimanual {

InverseDynamics::InverseDynamics(int nv, int k, int nu) : W_llt(nu), gram_llt(nv - k) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  A.setConstant(nv - k, nu, nan);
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

bool tryFactorizeWeightedInverse(const Eigen::Ref<const Eigen::MatrixXd>& P,
                                 const Eigen::Ref<const Eigen::MatrixXd>& S,
                                 double rank_tolerance, InverseDynamics& id) {
  actuatedProjector(P, S, id.A);
  id.Winv_At = id.A.transpose();
  id.W_llt.solveInPlace(id.Winv_At);
  id.gram.noalias() = id.A * id.Winv_At;
  id.gram_llt.compute(id.gram);
  const auto L = id.gram_llt.matrixLLT().diagonal();
  id.max_pivot = id.gram.diagonal().maxCoeff();
  id.min_pivot = id.gram_llt.info() == Eigen::Success ? L.cwiseAbs2().minCoeff() : 0.0;
  return id.min_pivot > rank_tolerance * rank_tolerance * std::max(id.max_pivot, 1e-300);
}

void factorizeWeightedInverse(const Eigen::Ref<const Eigen::MatrixXd>& P,
                              const Eigen::Ref<const Eigen::MatrixXd>& S, double rank_tolerance,
                              InverseDynamics& id) {
  if (!tryFactorizeWeightedInverse(P, S, rank_tolerance, id)) {
    std::ostringstream msg;
    msg << "S: P S^T must have full row rank nv - k = " << id.A.rows()
        << " so that the actuation can produce every constraint-consistent motion; got "
           "smallest pivot of (P S^T) W^-1 (P S^T)^T = "
        << detail::fmt(id.min_pivot) << " (largest " << detail::fmt(id.max_pivot) << ")";
    throw SingularConfiguration(msg.str());
  }
}

void applyWeightedInverse(InverseDynamics& id, const Eigen::Ref<const Eigen::VectorXd>& y,
                          Eigen::Ref<Eigen::VectorXd> out) {
  id.r = y;
  id.gram_llt.solveInPlace(id.r);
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
  id.gram_llt.solveInPlace(id.r);
  id.tau = id.Winv_tau0;
  id.tau.noalias() += id.Winv_At * id.r;
}

}  // namespace bimanual
