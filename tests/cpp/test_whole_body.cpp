// WholeBodyController: N grasps of one object, world contacts, a floating base.
//
// Every result is checked against a route that does not share the controller's formulation:
//  - an independent forward dynamics written here from Pinocchio's own M, h, frame Jacobians and
//    classical accelerations, with the object as a body of its own (its Newton-Euler equation),
//    every grasp welded to it and every world contact held still: the controller's torque must
//    produce its a_des and its forces;
//  - the dense KKT system of the torque optimum, min 1/2 tau^T W tau + b_tau^T tau subject to
//    S^T tau + J_c^T lambda = M_hat a + h_hat;
//  - with two grasps and no world contact, the two-grasp Controller on the paper's route.
// The systems: the paper's planar system and Baxter (two grasps), TALOS on a free flyer standing on
// its soles with a box in both grippers, three planar 3-link arms around one object. The step
// allocates no heap memory (this executable links the allocation counter).
#include "alloc_counter.hpp"
#include "test_helpers.hpp"

#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/parsers/urdf.hpp>

#include <Eigen/LU>

#include <cmath>
#include <filesystem>
#include <iomanip>
#include <limits>
#include <random>
#include <regex>
#include <sstream>

#ifndef BIMANUAL_TEST_TALOS_URDF
#define BIMANUAL_TEST_TALOS_URDF ""
#endif

namespace bimanual::testing {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double maxAbs(const Eigen::Ref<const Eigen::MatrixXd>& x) {
  return x.size() == 0 ? 0.0 : x.cwiseAbs().maxCoeff();
}

// --- systems -----------------------------------------------------------------------------------

/// URDF text of three planar 3-link arms (revolute about z, links 0.5 m and 1 kg, 0.05 m wide)
/// whose bases sit on a circle of radius 1.2 m at 90, 210 and 330 degrees, each facing the centre;
/// a fixed tip frame armI_tip at the end of each arm. The layout of python's
/// bimanual.contact_systems.three_arm_planar_system.
std::string threeArmUrdf() {
  const double length = 0.5, mass = 1.0, width = 0.05;
  const double izz = mass * (length * length + width * width) / 12.0;
  const double ixx = mass * (2 * width * width) / 12.0;
  std::ostringstream u;
  u << std::setprecision(17);
  u << "<robot name=\"three_arms\"><link name=\"world\"/>";
  for (int arm = 0; arm < 3; ++arm) {
    const double t = (90.0 + 120.0 * arm) * M_PI / 180.0;
    const double x = 1.2 * std::cos(t), y = 1.2 * std::sin(t), yaw = t + M_PI;
    std::string parent = "world";
    for (int i = 0; i < 3; ++i) {
      const std::string link = "arm" + std::to_string(arm) + "_link" + std::to_string(i + 1);
      u << "<joint name=\"arm" << arm << "_joint" << i + 1 << "\" type=\"revolute\"><parent link=\""
        << parent << "\"/><child link=\"" << link << "\"/>";
      if (i == 0)
        u << "<origin xyz=\"" << x << " " << y << " 0\" rpy=\"0 0 " << yaw << "\"/>";
      else
        u << "<origin xyz=\"" << length << " 0 0\" rpy=\"0 0 0\"/>";
      u << "<axis xyz=\"0 0 1\"/><limit lower=\"-6.3\" upper=\"6.3\" effort=\"1000\" "
           "velocity=\"100\"/></joint>";
      u << "<link name=\"" << link << "\"><inertial><origin xyz=\"" << length / 2
        << " 0 0\"/><mass value=\"" << mass << "\"/><inertia ixx=\"" << ixx << "\" iyy=\"" << izz
        << "\" izz=\"" << izz << "\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial></link>";
      parent = link;
    }
    u << "<joint name=\"arm" << arm << "_tip_joint\" type=\"fixed\"><parent link=\"" << parent
      << "\"/><child link=\"arm" << arm << "_tip\"/><origin xyz=\"" << length
      << " 0 0\"/></joint><link name=\"arm" << arm << "_tip\"/>";
  }
  u << "</robot>";
  return u.str();
}

Eigen::Matrix4d framePose(const SystemModel& s, const Eigen::VectorXd& q,
                          const std::string& frame) {
  const pinocchio::Model& model = s.robot();
  pinocchio::Data data(model);
  pinocchio::framesForwardKinematics(model, data, q);
  return data.oMf[model.getFrameId(frame)].toHomogeneousMatrix();
}

/// Three planar arms holding one object (1 kg, I_zz 0.05) at the centroid of the tips: grasps
/// arm0_tip (a), arm1_tip (b), arm2_tip (a further grasp of type `third`). Unlike the python
/// system, gravity acts in the plane (-y, arms in a vertical plane), so that every force is
/// loaded.
Case threeArmCase(ContactType third = ContactType::Rigid) {
  SystemModel s = SystemModel::fromUrdfString(threeArmUrdf(), "arm0_tip", "arm1_tip",
                                              TaskSpace::Planar, ObjectModel{});
  Eigen::VectorXd q(9);
  q << 0.5, -0.8, -0.5, 0.55, -0.9, -0.45, 0.45, -0.7, -0.5;
  const Eigen::Matrix4d T0 = framePose(s, q, "arm0_tip"), T1 = framePose(s, q, "arm1_tip"),
                        T2 = framePose(s, q, "arm2_tip");
  Eigen::Matrix4d T_o = Eigen::Matrix4d::Identity();
  T_o.block<2, 1>(0, 3) =
      (T0.block<2, 1>(0, 3) + T1.block<2, 1>(0, 3) + T2.block<2, 1>(0, 3)) / 3.0;
  s.setObject(ObjectModel::fromPoses(1.0, 0.05 * Eigen::Matrix3d::Identity(), T_o, T0, T1));
  s.addGrasp("arm2_tip", inverseRigid(T_o) * T2, third);
  s.setGravity(Eigen::Vector3d(0.0, -9.81, 0.0));
  s.setReferenceConfiguration(q);
  return {std::string("three arms, third grasp ") + toString(third), std::move(s), q};
}

std::string talosUrdfPath() { return BIMANUAL_TEST_TALOS_URDF; }

/// TALOS (talos_reduced.urdf, every joint free) on a free-flyer root joint, parsed once.
const pinocchio::Model& talosFreeFlyerModel() {
  static const pinocchio::Model model = [] {
    pinocchio::Model m;
    pinocchio::urdf::buildModel(talosUrdfPath(), pinocchio::JointModelFreeFlyer(), m);
    return m;
  }();
  return model;
}

void setJoint(const pinocchio::Model& model, Eigen::VectorXd& q, const std::string& name,
              double value) {
  ASSERT_TRUE(model.existJointName(name)) << name;
  q[model.joints[model.getJointId(name)].idx_q()] = value;
}

/// TALOS standing: the base 1.01927 m up (the SRDF's half-sitting), the legs half-sitting, torso
/// and arms in the bench's holding posture; a 2 kg box 0.3 x 0.6 x 0.2 m in both grippers (CoM
/// midway, world-aligned); the soles left_sole_link, right_sole_link as surface contacts
/// (mu 0.7, half-lengths 0.1 x 0.065 m); S = [0 I]. `swap_hands`: grasp a is the left gripper.
Case talosStanding(bool swap_hands = false) {
  const pinocchio::Model& model = talosFreeFlyerModel();
  Eigen::VectorXd q = pinocchio::neutral(model);
  q[2] = 1.01927;
  const std::pair<const char*, double> posture[] = {
      {"leg_left_3_joint", -0.411354},  {"leg_left_4_joint", 0.859395},
      {"leg_left_5_joint", -0.448041},  {"leg_left_6_joint", -0.001708},
      {"leg_right_3_joint", -0.411354}, {"leg_right_4_joint", 0.859395},
      {"leg_right_5_joint", -0.448041}, {"leg_right_6_joint", -0.001708},
      {"torso_1_joint", 0.0},           {"torso_2_joint", 0.1},
      {"arm_left_1_joint", -0.2},       {"arm_left_2_joint", 0.25},
      {"arm_left_3_joint", 0.2},        {"arm_left_4_joint", -1.6},
      {"arm_left_5_joint", 0.3},        {"arm_left_6_joint", -0.2},
      {"arm_left_7_joint", 0.1},        {"arm_right_1_joint", 0.2},
      {"arm_right_2_joint", -0.25},     {"arm_right_3_joint", -0.2},
      {"arm_right_4_joint", -1.6},      {"arm_right_5_joint", -0.3},
      {"arm_right_6_joint", -0.2},      {"arm_right_7_joint", -0.1}};
  for (const auto& [name, value] : posture) setJoint(model, q, name, value);
  const std::string right = "gripper_right_base_link", left = "gripper_left_base_link";
  const std::string& a = swap_hands ? left : right;
  const std::string& b = swap_hands ? right : left;
  SystemModel s(model, a, b, TaskSpace::Spatial, ObjectModel{});
  const auto [T_a, T_b] = s.handPoses(q);
  const double m = 2.0, ex = 0.3, ey = 0.6, ez = 0.2;
  const Eigen::Matrix3d inertia = Eigen::Vector3d(m * (ey * ey + ez * ez) / 12,
                                                  m * (ex * ex + ez * ez) / 12,
                                                  m * (ex * ex + ey * ey) / 12)
                                      .asDiagonal();
  Eigen::Matrix4d T_o = Eigen::Matrix4d::Identity();
  T_o.topRightCorner<3, 1>() = 0.5 * (T_a.topRightCorner<3, 1>() + T_b.topRightCorner<3, 1>());
  s.setObject(ObjectModel::fromPoses(m, inertia, T_o, T_a, T_b));
  for (const char* sole : {"left_sole_link", "right_sole_link"}) {
    WorldContactSpec c;
    c.frame = sole;
    c.type = ContactType::Surface;
    c.friction = 0.7;
    c.half_length_x = 0.1;
    c.half_length_y = 0.065;
    s.addWorldContact(c);
  }
  Eigen::MatrixXd S = Eigen::MatrixXd::Zero(s.nv() - 6, s.nv());
  S.rightCols(s.nv() - 6).setIdentity();
  s.setActuation(S);
  s.setReferenceConfiguration(q);
  return {swap_hands ? "talos standing, hands swapped" : "talos standing", std::move(s), q};
}

bool talosFound() {
  return !talosUrdfPath().empty() && std::filesystem::is_regular_file(talosUrdfPath());
}

#define REQUIRE_TALOS_FREE_FLYER()                                                       \
  BIMANUAL_REQUIRE_TALOS();                                                               \
  if (!talosFound())                                                                      \
  GTEST_SKIP() << "the TALOS URDF was not passed to this test (BIMANUAL_TEST_TALOS_URDF)"

// --- references and states ---------------------------------------------------------------------

/// The object's pose at q (through grasp a) as a reference with velocity `vel` and acceleration
/// `acc` (k-vectors), the position moved by `offset`.
ObjectReference objectReference(const SystemModel& s, const Eigen::VectorXd& q,
                                const Eigen::Vector3d& offset, const Eigen::VectorXd& vel,
                                const Eigen::VectorXd& acc) {
  const Eigen::Matrix4d T_o = s.handPoses(q).first * inverseRigid(s.object().grasp_a);
  if (s.taskSpace() == TaskSpace::Planar)
    return ObjectReference::planar(
        {T_o(0, 3) + offset.x(), T_o(1, 3) + offset.y(), std::atan2(T_o(1, 0), T_o(0, 0))},
        vel, acc);
  Eigen::Matrix4d T = T_o;
  T.topRightCorner<3, 1>() += offset;
  return ObjectReference::spatial(T, vel, acc);
}

WholeBodyReference holdAt(const SystemModel& s, const Eigen::VectorXd& q) {
  WholeBodyReference r;
  r.object = objectReference(s, q, Eigen::Vector3d::Zero(), Eigen::VectorXd::Zero(s.k()),
                             Eigen::VectorXd::Zero(s.k()));
  return r;
}

/// A moving target: offset pose, nonzero reference velocity and acceleration (seeded).
WholeBodyReference movingTarget(const SystemModel& s, const Eigen::VectorXd& q, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01;
  Eigen::VectorXd vel(s.k()), acc(s.k());
  for (int i = 0; i < s.k(); ++i) {
    vel[i] = 0.1 * n01(rng);
    acc[i] = n01(rng);
  }
  WholeBodyReference r;
  r.object = objectReference(s, q, Eigen::Vector3d(0.02, -0.01, 0.03), vel, acc);
  return r;
}

/// v = P^T z: a velocity in null(J_c) (the rows of the projector of the last step span it).
Eigen::VectorXd consistentVelocity(const WholeBodyController& wb, unsigned seed,
                                   double scale = 0.3) {
  const Eigen::MatrixXd& P = wb.workspace().projector.P;
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01;
  Eigen::VectorXd z(P.rows());
  for (Eigen::Index i = 0; i < z.size(); ++i) z[i] = scale * n01(rng);
  return P.transpose() * z;
}

// --- the independent routes --------------------------------------------------------------------

/// The rows of a 6-vector (linear first) that a contact of `type` constrains in `space`.
std::vector<int> contactRows(TaskSpace space, ContactType type) {
  if (space == TaskSpace::Planar) return type == ContactType::Point ? std::vector<int>{0, 1}
                                                                    : std::vector<int>{0, 1, 5};
  return type == ContactType::Point ? std::vector<int>{0, 1, 2}
                                    : std::vector<int>{0, 1, 2, 3, 4, 5};
}

Eigen::MatrixXd selectRows(const Eigen::MatrixXd& x, const std::vector<int>& rows) {
  Eigen::MatrixXd out(rows.size(), x.cols());
  for (std::size_t i = 0; i < rows.size(); ++i) out.row(i) = x.row(rows[i]);
  return out;
}

/// Forward dynamics of the whole body and the object as two bodies, from Pinocchio's M (crba),
/// h (nonLinearEffects plus damping), the frames' Jacobians (LOCAL_WORLD_ALIGNED) and classical
/// accelerations, and the object's Newton-Euler equation written in the test. Unknowns
/// (a, vdot_o, lambda_i for every grasp, f_j for every world contact):
///   M a + h = S^T tau + sum_i J_i^T lambda_i + sum_j J_j^T f_j
///   M_o vdot_o + h_o = -sum_i G_oi^T lambda_i
///   J_i a + Jdot_i v = G_oi vdot_o + Gdot_oi v_o   (the rows of grasp i's type)
///   J_j a + Jdot_j v = 0                           (the rows of contact j's type)
struct ForwardSolution {
  Eigen::VectorXd a, vdot_o;
  std::vector<Eigen::VectorXd> grasp, world;  ///< each of its contact's rows
  Eigen::MatrixXd M_o;
  Eigen::VectorXd h_o;
  std::vector<Eigen::MatrixXd> G_o;  ///< (k, k) G_oi per grasp
  double residual = 0;
  bool invertible = false;
};

ForwardSolution forwardDynamics(const SystemModel& s, const Eigen::VectorXd& q,
                                const Eigen::VectorXd& v, const Eigen::VectorXd& tau) {
  const pinocchio::Model& model = s.robot();
  pinocchio::Data data(model);
  const TaskSpace space = s.taskSpace();
  const int nv = s.nv(), k = s.k();
  const std::vector<int> task = contactRows(space, ContactType::Rigid);

  pinocchio::crba(model, data, q);
  Eigen::MatrixXd M = data.M;
  M.triangularView<Eigen::StrictlyLower>() = M.transpose().triangularView<Eigen::StrictlyLower>();
  const Eigen::VectorXd h =
      pinocchio::nonLinearEffects(model, data, q, v) + s.damping().cwiseProduct(v);
  pinocchio::computeJointJacobians(model, data, q);
  pinocchio::forwardKinematics(model, data, q, v, Eigen::VectorXd::Zero(nv));
  pinocchio::updateFramePlacements(model, data);

  struct FrameData {
    Eigen::MatrixXd J;  // (6, nv)
    Eigen::Matrix<double, 6, 1> vel, acc;
    Eigen::Vector3d p;
  };
  auto frameData = [&](pinocchio::FrameIndex fid) {
    FrameData f;
    f.J.setZero(6, nv);
    pinocchio::getFrameJacobian(model, data, fid, pinocchio::LOCAL_WORLD_ALIGNED, f.J);
    f.vel = pinocchio::getFrameVelocity(model, data, fid, pinocchio::LOCAL_WORLD_ALIGNED)
                .toVector();
    f.acc = pinocchio::getFrameClassicalAcceleration(model, data, fid,
                                                     pinocchio::LOCAL_WORLD_ALIGNED)
                .toVector();
    f.p = data.oMf[fid].translation();
    return f;
  };

  // The object's pose and twist from grasp b: T_o = T_b grasp_b^-1, w_o = w_b,
  // v_o = v_b + w x (p_o - p_b).
  const FrameData fb = frameData(s.frameB());
  const Eigen::Matrix4d T_o =
      data.oMf[s.frameB()].toHomogeneousMatrix() * inverseRigid(s.object().grasp_b);
  const Eigen::Vector3d p_o = T_o.topRightCorner<3, 1>();
  const Eigen::Vector3d w = fb.vel.tail<3>();
  Eigen::Matrix<double, 6, 1> v_o6;
  v_o6 << fb.vel.head<3>() + w.cross(p_o - fb.p), w;
  const Eigen::VectorXd v_o = selectRows(v_o6, task);

  ForwardSolution sol;
  objectNewtonEuler(s, T_o.topLeftCorner<3, 3>(), v_o, sol.M_o, sol.h_o);

  struct Row {
    Eigen::MatrixXd J, G;  // (rows, nv), (rows, k): G zero for a world contact
    Eigen::VectorXd rhs;   // -Jdot v + Gdot v_o (rows)
  };
  std::vector<Row> grasps, world;
  std::vector<pinocchio::FrameIndex> grasp_frames{s.frameA(), s.frameB()};
  std::vector<ContactType> grasp_types{ContactType::Rigid, ContactType::Rigid};
  for (const GraspSpec& g : s.extraGrasps()) {
    grasp_frames.push_back(model.getFrameId(g.frame));
    grasp_types.push_back(g.type);
  }
  const Eigen::MatrixXd I_k = Eigen::MatrixXd::Identity(k, k);
  const Eigen::Vector3d pdot_o = v_o6.head<3>();
  for (std::size_t i = 0; i < grasp_frames.size(); ++i) {
    const FrameData f = frameData(grasp_frames[i]);
    const std::vector<int> rows = contactRows(space, grasp_types[i]);
    const Eigen::MatrixXd G_oi = leverMatrix(space, p_o - f.p);
    const Eigen::MatrixXd Gdot_oi = leverMatrix(space, pdot_o - f.vel.head<3>()) - I_k;
    sol.G_o.push_back(G_oi);
    // G_oi and its rate in task coordinates: their rows are the first entries of `rows`
    // (planar (x, y, theta) -> (0, 1[, 2]), spatial the same indices).
    Row r;
    r.J = selectRows(f.J, rows);
    r.G = G_oi.topRows(rows.size());
    r.rhs = -selectRows(f.acc, rows) + (Gdot_oi * v_o).head(rows.size());
    grasps.push_back(r);
  }
  for (const WorldContactSpec& c : s.worldContacts()) {
    const FrameData f = frameData(model.getFrameId(c.frame));
    const std::vector<int> rows = contactRows(space, c.type);
    Row r;
    r.J = selectRows(f.J, rows);
    r.G = Eigen::MatrixXd::Zero(rows.size(), k);
    r.rhs = -selectRows(f.acc, rows);
    world.push_back(r);
  }

  int n_f = 0;
  for (const Row& r : grasps) n_f += static_cast<int>(r.J.rows());
  for (const Row& r : world) n_f += static_cast<int>(r.J.rows());
  const int n = nv + k + n_f;
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(n);
  K.topLeftCorner(nv, nv) = M;
  rhs.head(nv) = s.actuation().transpose() * tau - h;
  K.block(nv, nv, k, k) = sol.M_o;
  rhs.segment(nv, k) = -sol.h_o;
  int col = nv + k;
  for (const Row& r : grasps) {
    const int m = static_cast<int>(r.J.rows());
    K.block(0, col, nv, m) = -r.J.transpose();
    K.block(nv, col, k, m) = r.G.transpose();  // the object feels -G_oi^T lambda_i
    K.block(col, 0, m, nv) = r.J;
    K.block(col, nv, m, k) = -r.G;
    rhs.segment(col, m) = r.rhs;
    col += m;
  }
  for (const Row& r : world) {
    const int m = static_cast<int>(r.J.rows());
    K.block(0, col, nv, m) = -r.J.transpose();
    K.block(col, 0, m, nv) = r.J;
    rhs.segment(col, m) = r.rhs;
    col += m;
  }
  const Eigen::FullPivLU<Eigen::MatrixXd> lu(K);
  sol.invertible = lu.isInvertible();
  const Eigen::VectorXd x = lu.solve(rhs);
  sol.residual = maxAbs(K * x - rhs);
  sol.a = x.head(nv);
  sol.vdot_o = x.segment(nv, k);
  col = nv + k;
  for (const Row& r : grasps) {
    sol.grasp.push_back(x.segment(col, r.J.rows()));
    col += static_cast<int>(r.J.rows());
  }
  for (const Row& r : world) {
    sol.world.push_back(x.segment(col, r.J.rows()));
    col += static_cast<int>(r.J.rows());
  }
  return sol;
}

/// The controller's tau realises its a_des with its forces: the forward dynamics above, to `tol`
/// relative to the scale of each quantity.
void expectForwardDynamicsAgree(const WholeBodyController& wb, const Eigen::VectorXd& q,
                                const Eigen::VectorXd& v, double tol) {
  const SystemModel& s = wb.system();
  const ForwardSolution fd = forwardDynamics(s, q, v, wb.tau());
  ASSERT_TRUE(fd.invertible);
  EXPECT_LE(fd.residual, 1e-9 * (1 + maxAbs(fd.a)));
  expectClose(wb.aDes(), fd.a, tol * (1 + maxAbs(fd.a)), "a_des vs forward dynamics");
  double scale = 1;
  for (const auto& f : fd.grasp) scale = std::max(scale, 1 + maxAbs(f));
  for (const auto& f : fd.world) scale = std::max(scale, 1 + maxAbs(f));
  for (std::size_t i = 0; i < fd.grasp.size(); ++i)
    expectClose(wb.graspForces().col(i).head(fd.grasp[i].size()), fd.grasp[i], tol * scale,
                "grasp force " + std::to_string(i) + " vs forward dynamics");
  for (std::size_t j = 0; j < fd.world.size(); ++j)
    expectClose(wb.contactForce(static_cast<int>(j)), fd.world[j], tol * scale,
                "world contact force " + std::to_string(j) + " vs forward dynamics");
}

/// The dense KKT system of min 1/2 tau^T W tau + b^T tau s.t. S^T tau + J_c^T lambda = M_hat a +
/// h_hat, at the controller's last state and a_des: its tau and lambda_c must be the step's.
void expectDenseKktOptimum(const WholeBodyController& wb, double tol) {
  const SystemModel& s = wb.system();
  const WholeBodyWorkspace& ws = wb.workspace();
  const Eigen::MatrixXd& S = s.actuation();
  const Eigen::MatrixXd& J = ws.J_c;
  const int nu = s.nu(), nc = static_cast<int>(J.rows()), nv = s.nv();
  const Eigen::VectorXd b = ws.dynamics.M_hat * wb.aDes() + ws.dynamics.h_hat;
  const int n = nu + nc + nv;
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(n, n);
  K.topLeftCorner(nu, nu) = wb.settings().W_tau;
  K.block(0, nu + nc, nu, nv) = -S;
  K.block(nu, nu + nc, nc, nv) = -J;
  K.block(nu + nc, 0, nv, nu) = S.transpose();
  K.block(nu + nc, nu, nv, nc) = J.transpose();
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(n);
  rhs.head(nu) = -wb.settings().b_tau;
  rhs.tail(nv) = b;
  const Eigen::FullPivLU<Eigen::MatrixXd> lu(K);
  ASSERT_TRUE(lu.isInvertible());
  const Eigen::VectorXd x = lu.solve(rhs);
  expectClose(wb.tau(), x.head(nu), tol * (1 + maxAbs(x.head(nu))), "tau vs dense KKT");
  expectClose(wb.constraintForces(), x.segment(nu, nc), tol * (1 + maxAbs(x.segment(nu, nc))),
              "lambda_c vs dense KKT");
  // Residual of the dynamics with the constraint forces, and of the constraints.
  const Eigen::VectorXd res =
      b - S.transpose() * wb.tau() - J.transpose() * wb.constraintForces();
  EXPECT_LE(maxAbs(res), tol * (1 + maxAbs(b))) << "M_hat a + h_hat - S^T tau - J_c^T lambda_c";
  const Eigen::VectorXd closure = J * wb.aDes() + ws.Jdot_c_v;
  EXPECT_LE(maxAbs(closure), tol * (1 + maxAbs(ws.Jdot_c_v))) << "J_c a_des + Jdot_c v";
  EXPECT_LE(wb.closureResidual(), tol * (1 + maxAbs(ws.Jdot_c_v)));
}

/// The object's Newton-Euler equation with every grasp force (graspForces, b from eq. 2):
/// M_o vdot_o + h_o = -sum_i G_oi^T lambda_i, with the object's terms of the forward dynamics.
void expectObjectNewtonEuler(const WholeBodyController& wb, const Eigen::VectorXd& q,
                             const Eigen::VectorXd& v, double tol) {
  const SystemModel& s = wb.system();
  const ForwardSolution fd = forwardDynamics(s, q, v, wb.tau());
  const WholeBodyWorkspace& ws = wb.workspace();
  const Eigen::VectorXd vdot_o =
      ws.grasp_jacobian.J_ob * wb.aDes() + ws.grasp_jacobian.Jdot_ob_v;
  expectClose(vdot_o, fd.vdot_o, tol * (1 + maxAbs(fd.vdot_o)), "vdot_o vs forward dynamics");
  Eigen::VectorXd lhs = fd.M_o * vdot_o + fd.h_o, wrench = Eigen::VectorXd::Zero(s.k());
  for (int i = 0; i < s.graspCount(); ++i)
    wrench -= fd.G_o[i].transpose() * wb.graspForces().col(i);
  expectClose(lhs, wrench, tol * (1 + maxAbs(lhs) + maxAbs(wb.graspForces())),
              "object Newton-Euler: M_o vdot_o + h_o = -sum G_oi^T lambda_i");
}

// --- 1. two grasps, no world contact: the two-grasp Controller ---------------------------------

void checkTwoGraspsEqualController(const Case& c) {
  SCOPED_TRACE(c.name);
  const SystemModel& s = c.system;
  const int k = s.k();
  EXPECT_EQ(s.constraintDimension(), k);
  EXPECT_FALSE(s.hasContactList());
  EXPECT_FALSE(s.hasFloatingBase());
  for (unsigned seed : {1u, 2u}) {
    const Scenario sc = makeScenario(c, seed);
    WholeBodyReference ref;
    ref.object = sc.reference;

    ControllerSettings paper_settings;
    paper_settings.route = Route::Paper;
    Controller paper(s, paper_settings);
    ASSERT_EQ(paper.tryStep(sc.q, sc.v, sc.reference), Status::Ok) << describe(paper.lastReport());
    const Eigen::VectorXd tau_p = paper.tau(), lambda_p = paper.lambda(), a_p = paper.aDes();

    WholeBodyController wb(s);
    ASSERT_EQ(wb.tryStep(sc.q, sc.v, ref), Status::Ok) << describe(wb.lastReport());
    const Eigen::VectorXd tau_w = wb.tau(), a_w = wb.aDes();
    Eigen::VectorXd lambda_w(2 * k);
    lambda_w << wb.graspForces().col(0), wb.graspForces().col(1);
    EXPECT_EQ(wb.constraintForces().size(), k);
    expectClose(wb.constraintForces(), wb.graspForces().col(0), 0.0, "lambda_c = lambda_a");

    // The Controller's a_des through the WholeBodyController's eq. (10), (12), (2).
    ASSERT_EQ(wb.tryTorque(a_p), Status::Ok) << describe(wb.lastReport());
    expectClose(wb.tau(), tau_p, 1e-10 * (1 + maxAbs(tau_p)), "tau at the Controller's a_des");
    Eigen::VectorXd lambda(2 * k);
    lambda << wb.graspForces().col(0), wb.graspForces().col(1);
    expectClose(lambda, lambda_p, 1e-10 * (1 + maxAbs(lambda_p)),
                "[lambda_a; lambda_b] at the Controller's a_des");
    expectClose(wb.aDes(), a_p, 0.0, "tryTorque keeps the caller's a");

    // The WholeBodyController's a_des (with its posture task) through the Controller.
    paper.computeTorque(a_w);
    expectClose(tau_w, paper.tau(), 1e-10 * (1 + maxAbs(tau_w)), "tau at the whole-body a_des");
    expectClose(lambda_w, paper.lambda(), 1e-10 * (1 + maxAbs(lambda_w)),
                "lambda at the whole-body a_des");

    // Without a posture task both take the minimum-norm acceleration of eq. (21): the same step.
    WholeBodySettings no_posture;
    no_posture.posture_kp = 0.0;
    no_posture.posture_kd = 0.0;
    WholeBodyController bare(s, no_posture);
    ASSERT_EQ(bare.tryStep(sc.q, sc.v, ref), Status::Ok) << describe(bare.lastReport());
    expectClose(bare.aDes(), a_p, 1e-10 * (1 + maxAbs(a_p)), "a_des without posture");
    expectClose(bare.tau(), tau_p, 1e-10 * (1 + maxAbs(tau_p)), "tau without posture");
    lambda << bare.graspForces().col(0), bare.graspForces().col(1);
    expectClose(lambda, lambda_p, 1e-10 * (1 + maxAbs(lambda_p)), "lambda without posture");
  }
}

TEST(WholeBodyTwoGrasps, EqualsTheControllerOnThePapersRoutePlanar) {
  for (const Case& c : planarCases()) checkTwoGraspsEqualController(c);
}

TEST(WholeBodyTwoGrasps, EqualsTheControllerOnThePapersRouteBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases(1)) checkTwoGraspsEqualController(c);
}

TEST(WholeBodyTwoGrasps, TorqueRealisesTheAccelerationPlanarAndBaxter) {
  std::vector<Case> cases = planarCases();
  if (baxterAvailable())
    for (Case& c : baxterCases(1)) cases.push_back(std::move(c));
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    WholeBodyController wb(c.system);
    const Scenario sc = makeScenario(c, 3);
    WholeBodyReference ref;
    ref.object = sc.reference;
    ASSERT_EQ(wb.tryStep(sc.q, sc.v, ref), Status::Ok) << describe(wb.lastReport());
    expectForwardDynamicsAgree(wb, sc.q, sc.v, 1e-8);
    expectDenseKktOptimum(wb, 1e-9);
    expectObjectNewtonEuler(wb, sc.q, sc.v, 1e-9);
  }
}

// --- 2. floating base: TALOS standing ----------------------------------------------------------

/// A first step at rest (for P), then a consistent velocity at the same q.
Eigen::VectorXd talosMoving(WholeBodyController& wb, const Case& c, unsigned seed) {
  const SystemModel& s = c.system;
  EXPECT_EQ(wb.tryStep(c.q, Eigen::VectorXd::Zero(s.nv()), holdAt(s, c.q)), Status::Ok)
      << describe(wb.lastReport());
  return consistentVelocity(wb, seed);
}

Eigen::Vector3d centerOfMass(const SystemModel& s, const Eigen::VectorXd& q) {
  pinocchio::Data data(s.robot());
  return pinocchio::centerOfMass(s.robot(), data, q);
}

TEST(WholeBodyTalos, SystemHasAFloatingBaseAndTwoSoles) {
  REQUIRE_TALOS_FREE_FLYER();
  const Case c = talosStanding();
  const SystemModel& s = c.system;
  EXPECT_TRUE(s.hasFloatingBase());
  EXPECT_TRUE(s.hasContactList());
  EXPECT_EQ(s.nq(), s.nv() + 1);
  EXPECT_EQ(s.nu(), s.nv() - 6);
  EXPECT_EQ(s.graspCount(), 2);
  ASSERT_EQ(s.worldContacts().size(), 2u);
  EXPECT_EQ(s.constraintDimension(), 6 + 6 + 6);
  WholeBodyController wb(s);
  EXPECT_EQ(wb.contactOffset(0), 6);
  EXPECT_EQ(wb.contactOffset(1), 12);
  // The fixed-base Controller takes no floating base with feet.
  EXPECT_THROW(Controller{s}, InvalidArgument);
}

TEST(WholeBodyTalos, StepIsTheDenseKktOptimumAndPinocchiosDynamics) {
  REQUIRE_TALOS_FREE_FLYER();
  const Case c = talosStanding();
  const SystemModel& s = c.system;
  for (unsigned seed : {0u, 1u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    WholeBodyController wb(s);
    const Eigen::VectorXd v = talosMoving(wb, c, seed);
    WholeBodyReference ref = movingTarget(s, c.q, seed);
    ref.com_task = true;
    ref.com = centerOfMass(s, c.q) + Eigen::Vector3d(0.01, 0.02, 0.0);
    ref.com_velocity = Eigen::Vector3d(0.0, 0.01, 0.0);
    ASSERT_EQ(wb.tryStep(c.q, v, ref), Status::Ok) << describe(wb.lastReport());
    // (a) the dense KKT of the torque optimum, and (b) the residuals of dynamics and constraints.
    expectDenseKktOptimum(wb, 1e-9);
    // The base is not actuated: the base rows of the dynamics hold with the contact forces alone.
    const WholeBodyWorkspace& ws = wb.workspace();
    const Eigen::VectorXd base = (ws.dynamics.M_hat * wb.aDes() + ws.dynamics.h_hat -
                                  ws.J_c.transpose() * wb.constraintForces())
                                     .head(6);
    EXPECT_LE(maxAbs(base), 1e-9 * (1 + maxAbs(ws.dynamics.h_hat)));
    // The torque produces a_des and the forces in a forward dynamics built apart.
    expectForwardDynamicsAgree(wb, c.q, v, 1e-8);
    expectObjectNewtonEuler(wb, c.q, v, 1e-9);
  }
}

TEST(WholeBodyTalos, WeightedTorqueCostIsTheDenseKktOptimum) {
  REQUIRE_TALOS_FREE_FLYER();
  const Case c = talosStanding();
  const SystemModel& s = c.system;
  WholeBodySettings settings;
  settings.W_tau = randomSpd(s.nu(), 5);
  settings.b_tau = Eigen::VectorXd::LinSpaced(s.nu(), -2.0, 3.0);
  WholeBodyController wb(s, settings);
  const Eigen::VectorXd v = talosMoving(wb, c, 4);
  ASSERT_EQ(wb.tryStep(c.q, v, movingTarget(s, c.q, 4)), Status::Ok)
      << describe(wb.lastReport());
  expectDenseKktOptimum(wb, 1e-9);
  expectForwardDynamicsAgree(wb, c.q, v, 1e-8);
}

TEST(WholeBodyTalos, AtRestTheSolesCarryTheWeight) {
  REQUIRE_TALOS_FREE_FLYER();
  const Case c = talosStanding();
  const SystemModel& s = c.system;
  WholeBodyController wb(s);
  ASSERT_EQ(wb.tryStep(c.q, Eigen::VectorXd::Zero(s.nv()), holdAt(s, c.q)), Status::Ok)
      << describe(wb.lastReport());
  // On target, at rest, at the posture reference: no motion is asked.
  EXPECT_LT(maxAbs(wb.aDes()), 1e-9);
  double mass = s.object().mass;
  for (const pinocchio::Inertia& I : s.robot().inertias) mass += I.mass();
  const double g = -s.gravity().z();
  ASSERT_GT(g, 9.0);
  const Eigen::VectorXd f0 = wb.contactForce(0), f1 = wb.contactForce(1);
  ASSERT_EQ(f0.size(), 6);
  const double fz = f0[2] + f1[2];
  EXPECT_NEAR(fz, mass * g, 1e-9 * mass * g) << "vertical forces vs the total weight";
  EXPECT_NEAR(f0[0] + f1[0], 0.0, 1e-9 * mass * g) << "no horizontal force at rest";
  EXPECT_NEAR(f0[1] + f1[1], 0.0, 1e-9 * mass * g);
  // Standing still inside both soles and cones.
  EXPECT_GT(wb.contactMargin().margin, 0.0) << wb.contactMargin().condition;
  EXPECT_GE(wb.contactMargin().contact, 0);
  // The box's weight goes through the grippers: the object's equation at rest.
  expectObjectNewtonEuler(wb, c.q, Eigen::VectorXd::Zero(s.nv()), 1e-9);
}

TEST(WholeBodyTalos, CenterOfMassTaskIsMet) {
  REQUIRE_TALOS_FREE_FLYER();
  const Case c = talosStanding();
  const SystemModel& s = c.system;
  WholeBodyController wb(s);
  pinocchio::Data data(s.robot());
  const Eigen::Vector3d com = pinocchio::centerOfMass(s.robot(), data, c.q);
  WholeBodyReference ref = holdAt(s, c.q);
  ref.object.position += Eigen::Vector3d(0.0, 0.0, 0.05);
  ref.com_task = true;
  ref.com = com + Eigen::Vector3d(0.02, 0.0, 0.0);
  ASSERT_EQ(wb.tryStep(c.q, Eigen::VectorXd::Zero(s.nv()), ref), Status::Ok)
      << describe(wb.lastReport());
  EXPECT_LT(wb.closureResidual(), 1e-10);
  pinocchio::centerOfMass(s.robot(), data, c.q, Eigen::VectorXd::Zero(s.nv()), wb.aDes());
  expectClose(data.acom[0], Eigen::Vector3d(100.0 * 0.02, 0.0, 0.0), 1e-8,
              "CoM acceleration = com_kp (c_des - c)");
  // The object's acceleration is eq. (21)'s a_o: 100 * 0.05 up.
  const WholeBodyWorkspace& ws = wb.workspace();
  const Eigen::VectorXd vdot_o = ws.grasp_jacobian.J_ob * wb.aDes() + ws.grasp_jacobian.Jdot_ob_v;
  Eigen::VectorXd expected = Eigen::VectorXd::Zero(6);
  expected[2] = 100.0 * 0.05;
  expectClose(vdot_o, expected, 1e-8, "object acceleration");
}

TEST(WholeBodyTalos, GraspOrderDoesNotChangeTheStep) {
  REQUIRE_TALOS_FREE_FLYER();
  const Case c = talosStanding(false), swapped = talosStanding(true);
  WholeBodyController wb(c.system), wb_swapped(swapped.system);
  const Eigen::VectorXd v = talosMoving(wb, c, 9);
  ASSERT_EQ(wb_swapped.tryStep(c.q, Eigen::VectorXd::Zero(c.system.nv()), holdAt(swapped.system, c.q)),
            Status::Ok);
  WholeBodyReference ref = movingTarget(c.system, c.q, 9);
  ref.com_task = true;
  ref.com = centerOfMass(c.system, c.q) + Eigen::Vector3d(0, 0.01, 0);
  ASSERT_EQ(wb.tryStep(c.q, v, ref), Status::Ok) << describe(wb.lastReport());
  ASSERT_EQ(wb_swapped.tryStep(c.q, v, ref), Status::Ok) << describe(wb_swapped.lastReport());
  const double tol = 1e-9;
  expectClose(wb_swapped.aDes(), wb.aDes(), tol * (1 + maxAbs(wb.aDes())), "a_des, hands swapped");
  expectClose(wb_swapped.tau(), wb.tau(), tol * (1 + maxAbs(wb.tau())), "tau, hands swapped");
  const double f = 1 + maxAbs(wb.graspForces());
  expectClose(wb_swapped.graspForces().col(0), wb.graspForces().col(1), tol * f, "left gripper");
  expectClose(wb_swapped.graspForces().col(1), wb.graspForces().col(0), tol * f, "right gripper");
  for (int j = 0; j < 2; ++j)
    expectClose(wb_swapped.contactForce(j), wb.contactForce(j), tol * f, "sole " + std::to_string(j));
}

// --- 3. three grasps ---------------------------------------------------------------------------

class WholeBodyThreeArms : public ::testing::TestWithParam<ContactType> {};

TEST_P(WholeBodyThreeArms, ConstraintsOptimumAndObjectEquation) {
  const ContactType third = GetParam();
  const Case c = threeArmCase(third);
  const SystemModel& s = c.system;
  ASSERT_EQ(s.graspCount(), 3);
  EXPECT_EQ(s.constraintDimension(), 3 + contactDimension(TaskSpace::Planar, third));
  WholeBodySettings settings;
  settings.posture_kp = 5.0;
  settings.posture_kd = 1.0;
  WholeBodyController wb(s, settings);
  ASSERT_EQ(wb.tryStep(c.q, Eigen::VectorXd::Zero(s.nv()), holdAt(s, c.q)), Status::Ok)
      << describe(wb.lastReport());
  // At rest, on target, at the posture: nothing moves, the arms carry the object's weight.
  EXPECT_LT(maxAbs(wb.aDes()), 1e-10);
  Eigen::Vector2d total = Eigen::Vector2d::Zero();
  for (int i = 0; i < 3; ++i) total += wb.graspForces().col(i).head<2>();
  // The object's weight (m g, -y) pulls each hand down: sum of the forces on the hands.
  expectClose(total, Eigen::Vector2d(0.0, -9.81), 1e-10, "sum of grasp forces at rest");
  expectObjectNewtonEuler(wb, c.q, Eigen::VectorXd::Zero(s.nv()), 1e-10);

  for (unsigned seed : {7u, 8u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    const Eigen::VectorXd v = consistentVelocity(wb, seed, 0.5);
    ASSERT_EQ(wb.tryStep(c.q, v, movingTarget(s, c.q, seed)), Status::Ok)
        << describe(wb.lastReport());
    expectDenseKktOptimum(wb, 1e-9);
    expectObjectNewtonEuler(wb, c.q, v, 1e-9);
    expectForwardDynamicsAgree(wb, c.q, v, 1e-8);
    // A point grasp transmits no moment: its moment row is zero.
    if (third == ContactType::Point) EXPECT_EQ(wb.graspForces()(2, 2), 0.0);
    // The next step's velocity is consistent with this one's P (the same q).
  }
}

INSTANTIATE_TEST_SUITE_P(ThirdGrasp, WholeBodyThreeArms,
                         ::testing::Values(ContactType::Rigid, ContactType::Point),
                         [](const ::testing::TestParamInfo<ContactType>& info) {
                           return std::string(toString(info.param));
                         });

/// Three arms and a point contact of arm 0's elbow with the world: one degree of freedom is
/// left, the object's task (3 rows) cannot be met in full, level 2 is relaxed.
Case threeArmsWithElbowContact() {
  Case c = threeArmCase(ContactType::Rigid);
  WorldContactSpec elbow;
  elbow.frame = "arm0_link3";
  elbow.type = ContactType::Point;
  c.system.addWorldContact(elbow);
  c.name += ", elbow on the world";
  return c;
}

TEST(WholeBodyThreeArmsRelaxed, RankDeficientObjectTaskIsRelaxedContactsKept) {
  const Case c = threeArmsWithElbowContact();
  const SystemModel& s = c.system;
  ASSERT_EQ(s.constraintDimension(), 3 + 3 + 2);
  WholeBodyController wb(s);
  ASSERT_EQ(wb.tryStep(c.q, Eigen::VectorXd::Zero(s.nv()), holdAt(s, c.q)), Status::Relaxed)
      << describe(wb.lastReport());
  const Eigen::VectorXd v = consistentVelocity(wb, 3, 0.5);
  EXPECT_EQ(wb.tryStep(c.q, v, movingTarget(s, c.q, 3)), Status::Relaxed);
  EXPECT_EQ(wb.lastReport().check, Check::TaskRank);
  EXPECT_TRUE(wb.lastReport().ok());
  EXPECT_TRUE(wb.tau().allFinite());
  // Level 1 is never relaxed: the grasps stay closed and the elbow still.
  expectDenseKktOptimum(wb, 1e-9);
  expectForwardDynamicsAgree(wb, c.q, v, 1e-8);
  expectObjectNewtonEuler(wb, c.q, v, 1e-9);
}

// --- 4. errors and statuses --------------------------------------------------------------------

TEST(WholeBodyErrors, ContactListErrors) {
  SystemModel s = paperPlanarSystem(PlanarPaperParameters::paper());
  const std::vector<std::string> frames = s.frameNames();
  // A frame of the robot that is not a grasp: the last body frame that is neither a nor b.
  std::string other;
  for (auto it = frames.rbegin(); it != frames.rend(); ++it)
    if (*it != s.frameNameA() && *it != s.frameNameB() && *it != "universe") {
      other = *it;
      break;
    }
  ASSERT_FALSE(other.empty());

  expectThrowMatching<UnknownFrame>([&] { s.addGrasp("nope", Eigen::Matrix4d::Identity()); },
                                    "grasp.frame: unknown frame 'nope'; the model's frames are:",
                                    "addGrasp, unknown frame");
  WorldContactSpec unknown;
  unknown.frame = "nowhere";
  expectThrowMatching<UnknownFrame>([&] { s.addWorldContact(unknown); },
                                    "contact.frame: unknown frame 'nowhere'",
                                    "addWorldContact, unknown frame");
  WorldContactSpec on_a;
  on_a.frame = s.frameNameA();
  expectThrowMatching<InvalidArgument>([&] { s.addWorldContact(on_a); }, "already",
                                       "addWorldContact on grasp a");
  expectThrowMatching<InvalidArgument>(
      [&] { s.addGrasp(s.frameNameB(), Eigen::Matrix4d::Identity()); }, "grasp.frame.*already",
      "addGrasp on grasp b");
  expectThrowMatching<InvalidArgument>(
      [&] { s.addGrasp(other, Eigen::Matrix4d::Constant(kNaN)); }, "grasp.placement",
      "addGrasp, placement not rigid");
  for (double mu : {-1.0, 0.0, kNaN, std::numeric_limits<double>::infinity()}) {
    for (ContactType type : {ContactType::Surface, ContactType::Point}) {
      WorldContactSpec bad;
      bad.frame = other;
      bad.type = type;
      bad.friction = mu;
      expectThrowMatching<InvalidArgument>([&] { s.addWorldContact(bad); }, "contact.friction",
                                           std::string("friction ") + std::to_string(mu) + ", " +
                                               toString(type));
    }
  }
  WorldContactSpec flat;
  flat.frame = other;
  flat.half_length_y = 0.0;
  expectThrowMatching<InvalidArgument>([&] { s.addWorldContact(flat); }, "contact.half_length_y",
                                       "sole of zero width");
  // Nothing was added by the calls that threw.
  EXPECT_EQ(s.constraintDimension(), s.k());
  EXPECT_FALSE(s.hasContactList());

  // A rigid contact has no friction to check; once added its frame is taken.
  WorldContactSpec weld;
  weld.frame = other;
  weld.type = ContactType::Rigid;
  weld.friction = -1.0;
  s.addWorldContact(weld);
  EXPECT_EQ(s.constraintDimension(), 2 * s.k());
  EXPECT_TRUE(s.hasContactList());
  expectThrowMatching<InvalidArgument>([&] { s.addWorldContact(weld); }, "already",
                                       "the same world contact twice");
  expectThrowMatching<InvalidArgument>([&] { s.addGrasp(other, Eigen::Matrix4d::Identity()); },
                                       "already", "a grasp on a world contact's frame");
  // The two-grasp Controller refuses a system with a contact list, naming the other controller.
  expectThrowMatching<InvalidArgument>([&] { Controller ctl(s); }, "WholeBodyController",
                                       "Controller with a contact list");
  const Case three = threeArmCase();
  expectThrowMatching<InvalidArgument>([&] { Controller ctl(three.system); },
                                       "3 grasps and 0 world contacts.*WholeBodyController",
                                       "Controller with three grasps");
}

TEST(WholeBodyErrors, SettingsAndSizes) {
  const Case c = threeArmCase();
  WholeBodySettings bad_gain;
  bad_gain.posture_kp = -1.0;
  expectThrowMatching<InvalidArgument>([&] { WholeBodyController wb(c.system, bad_gain); },
                                       "posture_kp", "negative posture gain");
  WholeBodySettings bad_damping;
  bad_damping.task_damping = 0.0;
  expectThrowMatching<InvalidArgument>([&] { WholeBodyController wb(c.system, bad_damping); },
                                       "task_damping", "zero task damping");
  WholeBodySettings bad_w;
  bad_w.W_tau = -Eigen::MatrixXd::Identity(9, 9);
  expectThrowMatching<InvalidArgument>([&] { WholeBodyController wb(c.system, bad_w); }, "W_tau",
                                       "negative definite W_tau");
  // Too few actuators: 9 joints, 6 constrained directions, 3 free; 2 actuators cannot reach them.
  SystemModel under = c.system;
  under.setActuation(Eigen::MatrixXd::Identity(9, 9).topRows(2));
  expectThrowMatching<InvalidArgument>([&] { WholeBodyController wb(under); },
                                       "S: expected at least nv - n_c = 3 actuators.*got nu = 2",
                                       "too few actuators");
  // More constrained directions than degrees of freedom.
  SystemModel over = c.system;
  for (const char* f : {"arm0_link3", "arm1_link3", "arm2_link3"}) {
    WorldContactSpec w;
    w.frame = f;
    w.type = ContactType::Point;
    over.addWorldContact(w);
  }
  expectThrowMatching<InvalidArgument>([&] { WholeBodyController wb(over); }, "n_c = 12",
                                       "n_c > nv");
}

TEST(WholeBodyErrors, StepStatuses) {
  const Case c = threeArmCase();
  const SystemModel& s = c.system;
  WholeBodyController wb(s);
  // tryTorque needs the terms of a step.
  EXPECT_EQ(wb.tryTorque(Eigen::VectorXd::Zero(9)), Status::InvalidInput);
  EXPECT_STREQ(wb.lastReport().what, "tryTorque");
  EXPECT_TRUE(wb.tau().array().isNaN().all());

  const WholeBodyReference ref = holdAt(s, c.q);
  EXPECT_EQ(wb.tryStep(c.q.head(8), Eigen::VectorXd::Zero(9), ref), Status::InvalidInput);
  EXPECT_STREQ(wb.lastReport().what, "q");
  EXPECT_TRUE(wb.tau().array().isNaN().all());
  EXPECT_TRUE(wb.constraintForces().array().isNaN().all());
  EXPECT_TRUE(wb.graspForces().array().isNaN().all());
  EXPECT_TRUE(wb.aDes().array().isNaN().all());
  expectThrowMatching<InvalidArgument>([&] { wb.step(c.q.head(8), Eigen::VectorXd::Zero(9), ref); },
                                       "q: expected", "step with a short q");
  Eigen::VectorXd v_nan = Eigen::VectorXd::Zero(9);
  v_nan[4] = kNaN;
  EXPECT_EQ(wb.tryStep(c.q, v_nan, ref), Status::InvalidInput);
  EXPECT_STREQ(wb.lastReport().what, "v");
  // A CoM task needs the spatial task space.
  WholeBodyReference com = ref;
  com.com_task = true;
  EXPECT_EQ(wb.tryStep(c.q, Eigen::VectorXd::Zero(9), com), Status::InvalidInput);
  EXPECT_STREQ(wb.lastReport().what, "reference.com_task");
  // A good step after the failures, then tryTorque with a wrong size.
  ASSERT_EQ(wb.tryStep(c.q, Eigen::VectorXd::Zero(9), ref), Status::Ok);
  EXPECT_TRUE(wb.tau().allFinite());
  EXPECT_EQ(wb.tryTorque(Eigen::VectorXd::Zero(8)), Status::InvalidInput);
  EXPECT_STREQ(wb.lastReport().what, "a");
  EXPECT_THROW(wb.contactOffset(0), InvalidArgument);  // no world contact here
}

TEST(WholeBodyErrors, DependentConstraintsAreSingular) {
  // A point contact at the elbow's joint of arm 0 (arm0_link2: its origin moves with joint 1
  // alone) adds two rows of rank one: J_c is rank deficient.
  Case c = threeArmCase();
  WorldContactSpec elbow;
  elbow.frame = "arm0_link2";
  elbow.type = ContactType::Point;
  c.system.addWorldContact(elbow);
  WholeBodyController wb(c.system);
  EXPECT_EQ(wb.tryStep(c.q, Eigen::VectorXd::Zero(9), holdAt(c.system, c.q)), Status::Singular);
  EXPECT_EQ(wb.lastReport().check, Check::ConstraintRank);
  EXPECT_EQ(wb.lastReport().expected, 8);
  EXPECT_LT(wb.lastReport().received, 8);
  EXPECT_TRUE(wb.tau().array().isNaN().all());
  expectThrowMatching<SingularConfiguration>(
      [&] { wb.step(c.q, Eigen::VectorXd::Zero(9), holdAt(c.system, c.q)); }, "J_c",
      "step with dependent constraints");
}

TEST(WholeBodyErrors, NonUnitBaseQuaternion) {
  REQUIRE_TALOS_FREE_FLYER();
  const Case c = talosStanding();
  const SystemModel& s = c.system;
  WholeBodyController wb(s);
  const WholeBodyReference ref = holdAt(s, c.q);
  ASSERT_EQ(wb.tryStep(c.q, Eigen::VectorXd::Zero(s.nv()), ref), Status::Ok);
  Eigen::VectorXd q_bad = c.q;
  q_bad.segment<4>(3) *= 2.0;
  EXPECT_EQ(wb.tryStep(q_bad, Eigen::VectorXd::Zero(s.nv()), ref), Status::InvalidInput);
  EXPECT_NE(std::string(wb.lastReport().what).find("quaternion"), std::string::npos)
      << wb.lastReport().what;
  EXPECT_EQ(wb.lastReport().check, Check::NotRotation);
  EXPECT_NEAR(wb.lastReport().value, 1.0, 1e-12);
  EXPECT_TRUE(wb.tau().array().isNaN().all());
  EXPECT_TRUE(wb.constraintForces().array().isNaN().all());
  EXPECT_TRUE(wb.aDes().array().isNaN().all());
  expectThrowMatching<InvalidArgument>(
      [&] { wb.step(q_bad, Eigen::VectorXd::Zero(s.nv()), ref); }, "quaternion",
      "step with a non-unit quaternion");
  // Too few actuators on the floating base: 6 for 38 - 18 = 20 free directions.
  SystemModel few = s;
  few.setActuation(Eigen::MatrixXd::Identity(s.nv(), s.nv()).bottomRows(6));
  expectThrowMatching<InvalidArgument>([&] { WholeBodyController w(few); },
                                       "S: expected at least nv - n_c = 20", "6 actuators");
}

// --- 5. real time ------------------------------------------------------------------------------

/// Heap allocations and frees of f().
template <typename F>
long countAllocations(F&& f) {
  alloc_counter::start();
  f();
  alloc_counter::stop();
  return alloc_counter::allocations() + alloc_counter::frees();
}

TEST(WholeBodyAllocations, CounterSeesAnAllocation) {
  const long n = countAllocations([] {
    Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(64, 0.0, 1.0);
    EXPECT_GT(x.sum(), 0.0);
  });
  EXPECT_GE(n, 2);
}

/// After a warm-up step, steps at other states (and tryTorque, and a failing step) allocate
/// nothing.
void checkNoAllocation(const Case& c, const WholeBodyReference& ref_moving,
                       const WholeBodyReference& ref_com, const Eigen::VectorXd& q_bad,
                       WholeBodySettings settings = {}) {
  SCOPED_TRACE(c.name);
  const SystemModel& s = c.system;
  WholeBodyController wb(s, settings);
  const Eigen::VectorXd v0 = Eigen::VectorXd::Zero(s.nv());
  const WholeBodyReference hold = holdAt(s, c.q);
  const Status expected = wb.tryStep(c.q, v0, hold);  // warm-up
  ASSERT_TRUE(succeeded(expected)) << describe(wb.lastReport());
  const Eigen::VectorXd v = consistentVelocity(wb, 5);
  const Eigen::VectorXd q2 = pinocchio::integrate(s.robot(), c.q, 1e-3 * v);
  const Eigen::VectorXd a = wb.aDes();
  Status st1 = Status::Ok, st2 = Status::Ok, st3 = Status::Ok, st4 = Status::Ok;
  const long n = countAllocations([&] {
    st1 = wb.tryStep(q2, v, ref_moving);
    st2 = wb.tryStep(c.q, v, ref_com);
    st3 = wb.tryStep(c.q, v0, hold);
    st4 = wb.tryTorque(a);
  });
  EXPECT_EQ(n, 0) << "heap allocations + frees in WholeBodyController::tryStep / tryTorque";
  EXPECT_EQ(st1, expected);
  EXPECT_EQ(st2, expected);
  EXPECT_EQ(st3, expected);
  EXPECT_EQ(st4, Status::Ok);
  EXPECT_TRUE(wb.tau().allFinite());
  // A failing step allocates nothing either.
  Status bad = Status::Ok;
  const long n_bad = countAllocations([&] { bad = wb.tryStep(q_bad, v0, hold); });
  EXPECT_EQ(bad, Status::InvalidInput);
  EXPECT_EQ(n_bad, 0) << "heap allocations + frees in a failing tryStep";
}

TEST(WholeBodyAllocations, TwoGraspsPlanar) {
  const Case c = planarPaperCase();
  const WholeBodyReference moving = movingTarget(c.system, c.q, 1);
  Eigen::VectorXd q_bad = c.q;
  q_bad[0] = kNaN;
  checkNoAllocation(c, moving, moving, q_bad);
}

TEST(WholeBodyAllocations, ThreeArms) {
  for (ContactType third : {ContactType::Rigid, ContactType::Point}) {
    const Case c = threeArmCase(third);
    const WholeBodyReference moving = movingTarget(c.system, c.q, 1);
    Eigen::VectorXd q_bad = c.q;
    q_bad[0] = kNaN;
    WholeBodySettings settings;
    settings.W_tau = randomSpd(9, 3);
    settings.b_tau = Eigen::VectorXd::LinSpaced(9, -1.0, 1.0);
    checkNoAllocation(c, moving, moving, q_bad, settings);
  }
}

TEST(WholeBodyAllocations, RelaxedLevelTwo) {
  const Case c = threeArmsWithElbowContact();
  const WholeBodyReference moving = movingTarget(c.system, c.q, 1);
  Eigen::VectorXd q_bad = c.q;
  q_bad[0] = kNaN;
  checkNoAllocation(c, moving, moving, q_bad);
}

TEST(WholeBodyAllocations, TalosStandingWithAndWithoutCenterOfMassTask) {
  REQUIRE_TALOS_FREE_FLYER();
  const Case c = talosStanding();
  const WholeBodyReference moving = movingTarget(c.system, c.q, 2);
  WholeBodyReference com = moving;
  com.com_task = true;
  com.com = centerOfMass(c.system, c.q) + Eigen::Vector3d(0.01, 0, 0);
  Eigen::VectorXd q_bad = c.q;
  q_bad.segment<4>(3) *= 2.0;
  // The steps switch the CoM task on and off: the level-2 sizes change between steps.
  checkNoAllocation(c, moving, com, q_bad);
}

}  // namespace
}  // namespace bimanual::testing
