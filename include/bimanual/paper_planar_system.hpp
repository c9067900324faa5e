#pragma once
/// The planar bimanual system of [Shahbazi] section IV: two identical 3-link arms (revolute
/// joints about z, links along their local x) holding a 2 kg object, gravity along -y.
///
/// Printed parameters: m1 = m2 = 1.5 kg, m3 = 1 kg, l1 = l2 = 0.4 m, l3 = 0.15 m, CoM at
/// mid-length, inertias of cuboids of cross-section w x w (w = 0.1 m):
/// I_zz = m (l^2 + w^2) / 12; object m_o = 2 kg, I_zz,o = 0.0142 kg m^2;
/// q0 = [pi/3, pi/3, -pi/3, 2pi/3, -pi/3, pi/3] (arm a's three joints, then arm b's);
/// z_o,0 = (0, 0.9, 0). The text leaves the bases open: arm a at (+0.25, 0), arm b at (-0.25, 0).
/// The grasp placements on the object then follow from q0 (docs/paper_planar_system.md derives
/// them): grasp_i = T_o(z_o,0)^-1 T_i(q0).
///
/// `authors()` holds what appear to be the authors' original settings: third joints of q0 at
/// -pi/6 and +pi/6, the third link's inertia computed with 1.5 kg, no gravity, a viscous joint
/// damping of 2 N m s/rad.

#include "bimanual/system_model.hpp"

#include <Eigen/Core>

#include <array>

namespace bimanual {

struct PlanarPaperParameters {
  std::array<double, 3> link_mass{1.5, 1.5, 1.0};           ///< [kg]
  std::array<double, 3> link_length{0.4, 0.4, 0.15};        ///< [m]
  std::array<double, 3> link_inertia_mass{1.5, 1.5, 1.0};   ///< mass used in I_zz [kg]
  double link_width = 0.1;                                   ///< w [m]
  double base_x_a = 0.25;                                    ///< arm a's base (x, 0) [m]
  double base_x_b = -0.25;                                   ///< arm b's base [m]
  Eigen::Matrix<double, 6, 1> q0;                            ///< [rad]
  double object_mass = 2.0;                                  ///< [kg]
  double object_izz = 0.0142;                                ///< [kg m^2]
  Eigen::Vector3d object_z0{0.0, 0.9, 0.0};                  ///< (x, y, theta) at q0
  double gravity = 9.81;                                     ///< along -y [m/s^2]
  double damping = 0.0;                                      ///< viscous, every joint [N m s/rad]

  PlanarPaperParameters();
  /// The printed text (the default).
  static PlanarPaperParameters paper();
  /// What appear to be the authors' original settings (see above).
  static PlanarPaperParameters authors();
};

/// The two arms as one Pinocchio model: joints a_joint1..3, b_joint1..3; grasp frames
/// "a_hand", "b_hand" at the tips of the third links.
pinocchio::Model paperPlanarArms(const PlanarPaperParameters& p);

/// The whole system, planar task space (k = 3), reference configuration q0.
SystemModel paperPlanarSystem(const PlanarPaperParameters& p = PlanarPaperParameters::paper());

}  // namespace bimanual
