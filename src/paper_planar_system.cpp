#include "bimanual/paper_planar_system.hpp"

#include "bimanual/errors.hpp"

#include <pinocchio/multibody.hpp>

#include <cmath>

namespace bimanual {

PlanarPaperParameters::PlanarPaperParameters() {
  q0 << M_PI / 3, M_PI / 3, -M_PI / 3, 2 * M_PI / 3, -M_PI / 3, M_PI / 3;
}

PlanarPaperParameters PlanarPaperParameters::paper() { return PlanarPaperParameters(); }

PlanarPaperParameters PlanarPaperParameters::authors() {
  PlanarPaperParameters p;
  p.q0[2] = -M_PI / 6;
  p.q0[5] = M_PI / 6;
  p.link_inertia_mass[2] = 1.5;
  p.gravity = 0.0;
  p.damping = 2.0;
  return p;
}

namespace {
void addArm(pinocchio::Model& model, const PlanarPaperParameters& p, const char* prefix,
            double base_x) {
  using pinocchio::SE3;
  pinocchio::JointIndex parent = 0;
  SE3 placement(Eigen::Matrix3d::Identity(), Eigen::Vector3d(base_x, 0, 0));
  const double w = p.link_width;
  for (int i = 0; i < 3; ++i) {
    const double m = p.link_mass[i], l = p.link_length[i], mi = p.link_inertia_mass[i];
    detail::checkPositive(m, "link_mass");
    detail::checkPositive(l, "link_length");
    detail::checkPositive(mi, "link_inertia_mass");
    const std::string name = std::string(prefix) + "_joint" + std::to_string(i + 1);
    const pinocchio::JointIndex j =
        model.addJoint(parent, pinocchio::JointModelRZ(), placement, name);
    // Cuboid l x w x w along the link's x axis, CoM at mid-length.
    const Eigen::Vector3d diag(mi * (2 * w * w) / 12, mi * (l * l + w * w) / 12,
                               mi * (l * l + w * w) / 12);
    model.appendBodyToJoint(
        j, pinocchio::Inertia(m, Eigen::Vector3d(l / 2, 0, 0), diag.asDiagonal()), SE3::Identity());
    model.addFrame(pinocchio::Frame(std::string(prefix) + "_link" + std::to_string(i + 1), j,
                                    SE3::Identity(), pinocchio::BODY));
    parent = j;
    placement = SE3(Eigen::Matrix3d::Identity(), Eigen::Vector3d(l, 0, 0));
  }
  model.addFrame(
      pinocchio::Frame(std::string(prefix) + "_hand", parent, placement, pinocchio::OP_FRAME));
}
}  // namespace

pinocchio::Model paperPlanarArms(const PlanarPaperParameters& p) {
  pinocchio::Model model;
  model.name = "shahbazi_planar_bimanual";
  addArm(model, p, "a", p.base_x_a);
  addArm(model, p, "b", p.base_x_b);
  model.gravity.linear(Eigen::Vector3d(0, -p.gravity, 0));
  return model;
}

SystemModel paperPlanarSystem(const PlanarPaperParameters& p) {
  detail::checkPositive(p.object_mass, "object_mass");
  detail::checkPositive(p.object_izz, "object_izz");
  // First a placeholder object to get the hands' placements at q0, then the object whose grasp
  // placements close the chain at q0: grasp_i = T_o(z_o,0)^-1 T_i(q0).
  ObjectModel object = ObjectModel::planar(p.object_mass, p.object_izz, {0, 0, 0}, {0, 0, 0});
  SystemModel system(paperPlanarArms(p), "a_hand", "b_hand", TaskSpace::Planar, object);
  const auto [T_a, T_b] = system.handPoses(p.q0);
  object = ObjectModel::fromPoses(p.object_mass, p.object_izz * Eigen::Matrix3d::Identity(),
                                  planarPose(p.object_z0.x(), p.object_z0.y(), p.object_z0.z()),
                                  T_a, T_b);
  system.setObject(object);
  system.setDamping(Eigen::VectorXd::Constant(6, p.damping));
  system.setReferenceConfiguration(p.q0);
  return system;
}

}  // namespace bimanual
