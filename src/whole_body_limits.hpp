#pragma once
// Private to whole_body.cpp and whole_body_limits.cpp: the buffers of the contact and torque limits
// of WholeBodyController (include/bimanual/whole_body.hpp).

#include "bimanual/small_qp.hpp"
#include "bimanual/whole_body.hpp"

#include <Eigen/Core>

namespace bimanual {

/// Rows of one world contact's limits: 5 (normal force, four sides of the pyramid), 9 for a
/// surface contact (four more for its centre of pressure); rigid contacts none.
inline int contactLimitRows(ContactType type) {
  return type == ContactType::Rigid ? 0 : (type == ContactType::Surface ? 9 : 5);
}

struct WholeBodyController::Limits {
  Limits(int nv, int nc, int nu, int rows);
  int f = 0;              ///< free torque coordinates nu - (nv - n_c)
  Eigen::MatrixXd AT;     ///< (nu, nv - n_c) (P S^T)^T, then its Householder QR in place
  Eigen::VectorXd hh;     ///< (nv - n_c) its coefficients
  Eigen::MatrixXd N;      ///< (nu, f) the torques that leave a_des unchanged
  Eigen::MatrixXd StN;    ///< (nv, f) S^T N
  Eigen::MatrixXd D;      ///< (n_c, f) d lambda_c / d z = -D
  Eigen::MatrixXd WN;     ///< (nu, f)
  Eigen::MatrixXd H;      ///< (f, f) N^T W N
  Eigen::VectorXd g;      ///< (f)
  Eigen::MatrixXd C;      ///< (rows, f) the limit rows in z
  Eigen::VectorXd lo, up; ///< (rows)
  Eigen::VectorXd tau_star, lambda_star;  ///< the analytic optimum's
  SmallQp qp;
};

}  // namespace bimanual
