#include "bimanual/internal_forces.hpp"

#include "bimanual/errors.hpp"
#include "bimanual/structured_route.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <string>

namespace bimanual {

namespace {
const char* const kPlanarNames[] = {"squeeze", "moment_a", "moment_b"};
const char* const kSpatialNames[] = {"squeeze", "twist",   "bend_a1",
                                     "bend_a2", "bend_b1", "bend_b2"};
}  // namespace

InternalForceFrame internalForceFrame(TaskSpace space, const ObjectModel& object) {
  Eigen::Vector3d d = object.grasp_b.block<3, 1>(0, 3) - object.grasp_a.block<3, 1>(0, 3);
  if (space == TaskSpace::Planar) d.z() = 0;
  const double length = d.norm();
  if (!(length >= 1e-9))
    throw InvalidArgument(
        std::string("object.grasp_a, object.grasp_b: expected distinct grasp points (the "
                    "squeeze acts along the line between them), got them ") +
        detail::fmt(length) + " m apart");
  InternalForceFrame f;
  f.length = length;
  f.e = d / length;
  if (space == TaskSpace::Planar) {
    f.e1 = Eigen::Vector3d::UnitZ().cross(f.e);  // in the plane, across the line
    f.e2 = Eigen::Vector3d::UnitZ();
    return f;
  }
  Eigen::Index j = 0;
  f.e.cwiseAbs().minCoeff(&j);  // the object axis least aligned with e
  Eigen::Vector3d axis = Eigen::Vector3d::Unit(j);
  f.e1 = (axis - axis.dot(f.e) * f.e).normalized();
  f.e2 = f.e.cross(f.e1);
  return f;
}

const char* internalForceName(TaskSpace space, int i) {
  const int k = taskDimension(space);
  if (i < 0 || i >= k) return "?";
  return space == TaskSpace::Planar ? kPlanarNames[i] : kSpatialNames[i];
}

const char* internalForceUnit(TaskSpace space, int i) {
  const int k = taskDimension(space);
  if (i < 0 || i >= k) return "?";
  return i == 0 ? "N" : "N m";
}

void internalForceMap(TaskSpace space, const InternalForceFrame& frame, const Eigen::Matrix3d& R_o,
                      Eigen::Ref<Eigen::MatrixXd> Z) {
  // Rows read w_i = -lambda_i, the wrench hand i applies on the object.
  Z.setZero();
  const Eigen::Vector3d e = R_o * frame.e;
  if (space == TaskSpace::Planar) {
    Z(0, 0) = -0.5 * e.x(), Z(0, 1) = -0.5 * e.y();  // squeeze = (f_a - f_b).e / 2
    Z(0, 3) = 0.5 * e.x(), Z(0, 4) = 0.5 * e.y();
    Z(1, 2) = -1.0;  // moment_a = m_a
    Z(2, 5) = -1.0;  // moment_b = m_b
    return;
  }
  const Eigen::Vector3d e1 = R_o * frame.e1, e2 = R_o * frame.e2;
  Z.block<1, 3>(0, 0) = -0.5 * e.transpose();  // squeeze
  Z.block<1, 3>(0, 6) = 0.5 * e.transpose();
  Z.block<1, 3>(1, 3) = -0.5 * e.transpose();  // twist = (m_a - m_b).e / 2
  Z.block<1, 3>(1, 9) = 0.5 * e.transpose();
  Z.block<1, 3>(2, 3) = -e1.transpose();  // bending moments at a
  Z.block<1, 3>(3, 3) = -e2.transpose();
  Z.block<1, 3>(4, 9) = -e1.transpose();  // and at b
  Z.block<1, 3>(5, 9) = -e2.transpose();
}

ForceFamily::ForceFamily(int k, int nu)
    : Z(Eigen::MatrixXd::Zero(k, 2 * k)),
      V(Eigen::MatrixXd::Zero(2 * k, k)),
      T(Eigen::MatrixXd::Zero(nu, k)),
      lambda_0(Eigen::VectorXd::Zero(2 * k)),
      tau_0(Eigen::VectorXd::Zero(nu)),
      H(Eigen::MatrixXd::Zero(k, k)),
      z_opt(Eigen::VectorXd::Zero(k)),
      z(Eigen::VectorXd::Zero(k)),
      ZE(Eigen::MatrixXd::Zero(k, k)),
      WT(Eigen::MatrixXd::Zero(std::max(nu, 2 * k), k)),
      Hff(Eigen::MatrixXd::Zero(k, k)),
      kv(Eigen::VectorXd::Zero(k)),
      kv2(Eigen::VectorXd::Zero(k)) {}

bool internalForceBasis(const Eigen::Ref<const Eigen::MatrixXd>& G_ab, double rank_tolerance,
                        ForceFamily& f) {
  const Eigen::Index k = G_ab.rows();
  // Z E = Z_a - Z_b G_ab^T, E = [I; -G_ab^T]
  f.ZE = f.Z.leftCols(k);
  f.ZE.noalias() -= f.Z.rightCols(k) * G_ab.transpose();
  // V_a = (Z E)^-1 by Gauss-Jordan elimination with partial pivoting (k <= 6), in place on V's
  // top block: the first k rows of V start as I.
  auto Va = f.V.topRows(k);
  Va.setIdentity();
  const double scale = f.ZE.cwiseAbs().maxCoeff();
  if (!(scale > 0)) return false;
  for (Eigen::Index c = 0; c < k; ++c) {
    Eigen::Index p = c;
    f.ZE.col(c).tail(k - c).cwiseAbs().maxCoeff(&p);
    p += c;
    if (!(std::abs(f.ZE(p, c)) > rank_tolerance * scale)) return false;
    if (p != c) {
      f.ZE.row(p).swap(f.ZE.row(c));
      Va.row(p).swap(Va.row(c));
    }
    const double inv = 1.0 / f.ZE(c, c);
    f.ZE.row(c) *= inv;
    Va.row(c) *= inv;
    for (Eigen::Index r = 0; r < k; ++r) {
      if (r == c) continue;
      const double m = f.ZE(r, c);
      if (m == 0) continue;
      f.ZE.row(r) -= m * f.ZE.row(c);
      Va.row(r) -= m * Va.row(c);
    }
  }
  f.V.bottomRows(k).noalias() = -G_ab.transpose() * Va;
  return true;
}

bool internalForceSetpoint(const Eigen::Ref<const Eigen::VectorXd>& z_des, ForceFamily& f) {
  const Eigen::Index k = f.z_opt.size(), m = z_des.size(), n = k - m;
  f.z.head(m) = z_des;
  if (n == 0) return true;
  // z_F = z*_F - H_FF^-1 H_FS (z_des - z*_S)
  f.kv.head(m) = z_des - f.z_opt.head(m);
  auto rhs = f.kv2.head(n);
  rhs.noalias() = f.H.bottomLeftCorner(n, m) * f.kv.head(m);
  auto R = f.Hff.topLeftCorner(n, n);
  R = f.H.bottomRightCorner(n, n);
  if (!choleskyUpperInPlace(R)) return false;
  solveUpperTransposeInPlace(f.Hff, static_cast<int>(n), f.kv2);
  solveUpperInPlace(f.Hff, static_cast<int>(n), f.kv2);
  f.z.tail(n) = f.z_opt.tail(n) - rhs;
  return true;
}

}  // namespace bimanual
