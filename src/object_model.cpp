#include "bimanual/object_model.hpp"

#include "bimanual/errors.hpp"
#include "bimanual/validation.hpp"

#include <Eigen/LU>

#include <cmath>
#include <string>

namespace bimanual {

Eigen::Matrix4d planarPose(double x, double y, double theta) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  const double c = std::cos(theta), s = std::sin(theta);
  T.topLeftCorner<2, 2>() << c, -s, s, c;
  T(0, 3) = x;
  T(1, 3) = y;
  return T;
}

Eigen::Matrix4d inverseRigid(const Eigen::Matrix4d& T) {
  Eigen::Matrix4d Ti = Eigen::Matrix4d::Identity();
  Ti.topLeftCorner<3, 3>() = T.topLeftCorner<3, 3>().transpose();
  Ti.topRightCorner<3, 1>() = -T.topLeftCorner<3, 3>().transpose() * T.topRightCorner<3, 1>();
  return Ti;
}

ObjectModel ObjectModel::fromPoses(double mass, const Eigen::Matrix3d& inertia,
                                   const Eigen::Matrix4d& object_pose,
                                   const Eigen::Matrix4d& hand_a_pose,
                                   const Eigen::Matrix4d& hand_b_pose) {
  detail::checkRigidTransform(object_pose, "object_pose");
  detail::checkRigidTransform(hand_a_pose, "hand_a_pose");
  detail::checkRigidTransform(hand_b_pose, "hand_b_pose");
  ObjectModel o;
  o.mass = mass;
  o.inertia = inertia;
  const Eigen::Matrix4d inv = inverseRigid(object_pose);
  o.grasp_a = inv * hand_a_pose;
  o.grasp_b = inv * hand_b_pose;
  o.validate();
  return o;
}

ObjectModel ObjectModel::planar(double mass, double izz, const Eigen::Vector3d& a,
                                const Eigen::Vector3d& b) {
  ObjectModel o;
  o.mass = mass;
  o.inertia = izz * Eigen::Matrix3d::Identity();
  o.grasp_a = planarPose(a.x(), a.y(), a.z());
  o.grasp_b = planarPose(b.x(), b.y(), b.z());
  o.validate();
  return o;
}

namespace {
void checkRigid(const Eigen::Matrix4d& T, const char* name) {
  detail::checkMatrix(T, 4, 4, name);
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const double orth = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  const bool last_row = T.row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1), 1e-12);
  if (orth > 1e-9 || R.determinant() < 0 || !last_row)
    throw InvalidArgument(std::string(name) +
                          ": expected a rigid 4x4 transform (rotation with det +1, last row "
                          "0 0 0 1), got max |R^T R - I| = " +
                          detail::fmt(orth) + ", det R = " + detail::fmt(R.determinant()));
}
}  // namespace

void ObjectModel::validate() const {
  detail::checkPositive(mass, "object.mass");
  validateObjectInertia(inertia, "object.inertia");
  checkRigid(grasp_a, "object.grasp_a");
  checkRigid(grasp_b, "object.grasp_b");
}

}  // namespace bimanual
