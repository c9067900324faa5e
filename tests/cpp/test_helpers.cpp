#include "test_helpers.hpp"

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>

#ifndef BIMANUAL_BAXTER_URDF
#define BIMANUAL_BAXTER_URDF ""
#endif

namespace bimanual::testing {

void expectClose(const Eigen::Ref<const Eigen::MatrixXd>& a,
                 const Eigen::Ref<const Eigen::MatrixXd>& b, double tol, const std::string& name) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) {
    ADD_FAILURE() << name << ": shapes differ, " << a.rows() << "x" << a.cols() << " vs "
                  << b.rows() << "x" << b.cols();
    return;
  }
  const double err = a.size() == 0 ? 0.0 : (a - b).cwiseAbs().maxCoeff();
  // BIMANUAL_TEST_REPORT=1 prints every comparison: the measured errors for a report.
  static const bool report = std::getenv("BIMANUAL_TEST_REPORT") != nullptr;
  if (report) std::printf("[close] %s | err %.3e | tol %.3e\n", name.c_str(), err, tol);
  if (!(err <= tol)) {  // also fails on NaN
    const Eigen::IOFormat fmt(Eigen::FullPrecision, 0, ", ", "\n", "[", "]");
    std::ostringstream msg;
    msg << name << ": max |a - b| = " << err << " > tol = " << tol << "\n a =\n";
    if (a.cols() == 1)
      msg << a.transpose().format(fmt) << "\n b =\n" << b.transpose().format(fmt);
    else
      msg << a.format(fmt) << "\n b =\n" << b.format(fmt);
    ADD_FAILURE() << msg.str();
  }
}

double fdTolerance(double eps, double scale) {
  return 1e4 * (eps * eps + 1e-16 / eps) * std::max(1.0, scale);
}

// --- the planar system ----------------------------------------------------------------------------

Case planarPaperCase() {
  SystemModel s = paperPlanarSystem(PlanarPaperParameters::paper());
  Eigen::VectorXd q = s.referenceConfiguration();
  return {"planar paper q0", std::move(s), std::move(q)};
}

std::vector<Case> planarCases() {
  std::vector<Case> cases;
  cases.push_back(planarPaperCase());
  {
    SystemModel s = paperPlanarSystem(PlanarPaperParameters::authors());
    Eigen::VectorXd q = s.referenceConfiguration();
    cases.push_back({"planar authors q0", std::move(s), std::move(q)});
  }
  std::mt19937 rng(4242);
  std::uniform_real_distribution<double> u(-0.15, 0.15);
  const PlanarPaperParameters p = PlanarPaperParameters::paper();
  for (int i = 0; i < 2; ++i) {
    SystemModel s = paperPlanarSystem(p);
    Eigen::VectorXd q = s.referenceConfiguration();
    for (Eigen::Index j = 0; j < q.size(); ++j) q[j] += u(rng);
    const auto [T_a, T_b] = s.handPoses(q);
    const Eigen::Vector3d mid = 0.5 * (T_a.topRightCorner<3, 1>() + T_b.topRightCorner<3, 1>());
    const Eigen::Matrix4d T_o = planarPose(mid.x(), mid.y() + 0.05, 0.2 * u(rng));
    s.setObject(ObjectModel::fromPoses(p.object_mass, p.object_izz * Eigen::Matrix3d::Identity(),
                                       T_o, T_a, T_b));
    s.setReferenceConfiguration(q);
    cases.push_back({"planar random " + std::to_string(i), std::move(s), std::move(q)});
  }
  return cases;
}

// --- Baxter ---------------------------------------------------------------------------------------

bool baxterAvailable() {
  const std::string path = baxterUrdfPath();
  return !path.empty() && std::filesystem::is_regular_file(path);
}
std::string baxterUrdfPath() { return BIMANUAL_BAXTER_URDF; }

SystemModel baxterArms() {
  const std::vector<std::string> locked{"head_pan", "l_gripper_l_finger_joint",
                                        "l_gripper_r_finger_joint", "r_gripper_l_finger_joint",
                                        "r_gripper_r_finger_joint"};
  return SystemModel::fromUrdfFile(baxterUrdfPath(), "right_gripper", "left_gripper",
                                   TaskSpace::Spatial, ObjectModel{}, locked);
}

Eigen::VectorXd baxterNominalConfiguration(const SystemModel& baxter) {
  const std::vector<std::pair<std::string, double>> posture{
      {"right_s0", 0.55},  {"right_s1", -0.55}, {"right_e0", 0.35}, {"right_e1", 1.25},
      {"right_w0", -0.25}, {"right_w1", 0.85},  {"right_w2", 0.15}, {"left_s0", -0.55},
      {"left_s1", -0.55},  {"left_e0", -0.35},  {"left_e1", 1.25},  {"left_w0", 0.25},
      {"left_w1", 0.85},   {"left_w2", -0.15}};
  const std::vector<std::string> names = baxter.jointNames();
  EXPECT_EQ(names.size(), posture.size());
  Eigen::VectorXd q = Eigen::VectorXd::Constant(baxter.nq(), std::nan(""));
  for (const auto& [name, value] : posture) {
    const auto it = std::find(names.begin(), names.end(), name);
    EXPECT_NE(it, names.end()) << "joint " << name;
    if (it != names.end()) q[it - names.begin()] = value;
  }
  return q;
}

SystemModel baxterSystemAt(const Eigen::VectorXd& q) {
  const double m = 2.0, a = 0.3, b = 0.2, c = 0.2;  // [kg], box edges [m]
  const Eigen::Matrix3d inertia =
      Eigen::Vector3d(m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12)
          .asDiagonal();
  SystemModel s = baxterArms();
  const auto [T_a, T_b] = s.handPoses(q);
  Eigen::Matrix4d T_o = Eigen::Matrix4d::Identity();
  T_o.topRightCorner<3, 1>() = 0.5 * (T_a.topRightCorner<3, 1>() + T_b.topRightCorner<3, 1>());
  s.setObject(ObjectModel::fromPoses(m, inertia, T_o, T_a, T_b));
  s.setReferenceConfiguration(q);
  return s;
}

std::vector<Case> baxterCases(int n_random, unsigned seed) {
  std::vector<Case> cases;
  const Eigen::VectorXd q_nom = baxterNominalConfiguration(baxterArms());
  cases.push_back({"baxter nominal", baxterSystemAt(q_nom), q_nom});
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  for (int i = 0; i < n_random; ++i) {
    Eigen::VectorXd q = q_nom;
    for (Eigen::Index j = 0; j < q.size(); ++j) q[j] += u(rng);
    cases.push_back({"baxter random " + std::to_string(i), baxterSystemAt(q), q});
  }
  return cases;
}

// --- TALOS ----------------------------------------------------------------------------------------

bool talosAvailable() {
  const std::string path = BIMANUAL_TALOS_URDF;
  return !path.empty() && std::filesystem::is_regular_file(path);
}

namespace {
SystemModel talosArms() {
  std::vector<std::string> locked;
  for (const char* side : {"left", "right"})
    for (int i = 1; i <= 6; ++i)
      locked.push_back(std::string("leg_") + side + "_" + std::to_string(i) + "_joint");
  for (const char* j : {"head_1_joint", "head_2_joint", "gripper_left_joint", "gripper_right_joint"})
    locked.push_back(j);
  return SystemModel::fromUrdfFile(BIMANUAL_TALOS_URDF, "gripper_right_base_link",
                                   "gripper_left_base_link", TaskSpace::Spatial, ObjectModel{},
                                   locked);
}
}  // namespace

SystemModel talosSystemAt(const Eigen::VectorXd& q) {
  const double m = 2.0, a = 0.3, b = 0.6, c = 0.2;  // [kg], box edges [m]
  const Eigen::Matrix3d inertia =
      Eigen::Vector3d(m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12)
          .asDiagonal();
  SystemModel s = talosArms();
  const auto [T_a, T_b] = s.handPoses(q);
  Eigen::Matrix4d T_o = Eigen::Matrix4d::Identity();
  T_o.topRightCorner<3, 1>() = 0.5 * (T_a.topRightCorner<3, 1>() + T_b.topRightCorner<3, 1>());
  s.setObject(ObjectModel::fromPoses(m, inertia, T_o, T_a, T_b));
  s.setReferenceConfiguration(q);
  return s;
}

std::vector<Case> talosCases(int n_random, unsigned seed) {
  Eigen::VectorXd q_hold(16);
  q_hold << 0.0, 0.1, -0.2, 0.25, 0.2, -1.6, 0.3, -0.2, 0.1, 0.2, -0.25, -0.2, -1.6, -0.3, -0.2,
      -0.1;
  std::vector<Case> cases;
  cases.push_back({"talos hold", talosSystemAt(q_hold), q_hold});
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-0.2, 0.2);
  for (int i = 0; i < n_random; ++i) {
    Eigen::VectorXd q = q_hold;
    for (Eigen::Index j = 0; j < q.size(); ++j) q[j] += u(rng);
    cases.push_back({"talos random " + std::to_string(i), talosSystemAt(q), q});
  }
  return cases;
}

// --- states ---------------------------------------------------------------------------------------

Eigen::MatrixXd randomSpd(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::MatrixXd A(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) A(i, j) = u(rng);
  return A * A.transpose() / n + 0.5 * Eigen::MatrixXd::Identity(n, n);
}

Eigen::MatrixXd nullSpaceBasis(const Eigen::Ref<const Eigen::MatrixXd>& A) {
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  const Eigen::Index rank = svd.rank();
  return svd.matrixV().rightCols(A.cols() - rank);
}

void computeKinematics(const SystemModel& s, Workspace& ws, const Eigen::VectorXd& q,
                       const Eigen::VectorXd& v) {
  computeRobotTerms(s, ws.robot, q, v);
  computeGraspMap(s, ws.robot, ws.grasp);
  computeGraspJacobian(s, ws.robot, ws.grasp, ws.grasp_jacobian);
  computeCombinedDynamics(s, ws.robot, ws.grasp, ws.grasp_jacobian, ws.dynamics);
}

Eigen::VectorXd consistentVelocity(const SystemModel& s, const Eigen::VectorXd& q, unsigned seed,
                                   double scale) {
  Workspace ws(s);
  computeKinematics(s, ws, q, Eigen::VectorXd::Zero(s.nv()));
  const Eigen::MatrixXd N = nullSpaceBasis(ws.grasp_jacobian.J_g);  // (nv, nv - k)
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01;
  Eigen::VectorXd z(N.cols());
  for (Eigen::Index i = 0; i < z.size(); ++i) z[i] = scale * n01(rng);
  return N * z;
}

Eigen::Matrix4d objectPose(const GraspMap& g) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = g.R_o;
  T.topRightCorner<3, 1>() = g.p_o;
  return T;
}

namespace {
Eigen::Matrix4d currentObjectPose(const SystemModel& s, const Eigen::VectorXd& q) {
  Workspace ws(s);
  computeKinematics(s, ws, q, Eigen::VectorXd::Zero(s.nv()));
  return objectPose(ws.grasp);
}
}  // namespace

ObjectReference offsetReference(const SystemModel& s, const Eigen::VectorXd& q) {
  const Eigen::Matrix4d T = currentObjectPose(s, q);
  if (s.taskSpace() == TaskSpace::Planar) {
    const double theta = std::atan2(T(1, 0), T(0, 0));
    return ObjectReference::planar({T(0, 3) + 0.02, T(1, 3) - 0.015, theta + 0.05},
                                   {0.1, -0.05, 0.2}, {0.3, 0.1, -0.4});
  }
  Eigen::Matrix4d T_des = T;
  T_des.topRightCorner<3, 1>() += Eigen::Vector3d(0.02, -0.015, 0.01);
  T_des.topLeftCorner<3, 3>() = rotationExp({0.03, -0.02, 0.04}) * T.topLeftCorner<3, 3>();
  Eigen::Matrix<double, 6, 1> vel, acc;
  vel << 0.1, -0.05, 0.02, 0.1, 0.05, -0.08;
  acc << 0.3, 0.1, -0.2, -0.2, 0.15, 0.1;
  return ObjectReference::spatial(T_des, vel, acc);
}

ObjectReference holdReference(const SystemModel& s, const Eigen::VectorXd& q) {
  const Eigen::Matrix4d T = currentObjectPose(s, q);
  if (s.taskSpace() == TaskSpace::Planar)
    return ObjectReference::planar({T(0, 3), T(1, 3), std::atan2(T(1, 0), T(0, 0))},
                                   Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
  return ObjectReference::spatial(T, Eigen::Matrix<double, 6, 1>::Zero(),
                                  Eigen::Matrix<double, 6, 1>::Zero());
}

Scenario makeScenario(const Case& c, unsigned seed) {
  return {c.q, consistentVelocity(c.system, c.q, seed), offsetReference(c.system, c.q)};
}

std::unique_ptr<Controller> steppedController(const Case& c, const Scenario& sc,
                                              ControllerSettings settings) {
  auto controller = std::make_unique<Controller>(c.system, settings);
  controller->step(sc.q, sc.v, sc.reference);
  return controller;
}

// --- geometry -------------------------------------------------------------------------------------

Eigen::Matrix<double, 6, 1> poseDifference(const Eigen::Matrix4d& plus,
                                           const Eigen::Matrix4d& minus) {
  Eigen::Matrix<double, 6, 1> d;
  d.head<3>() = plus.topRightCorner<3, 1>() - minus.topRightCorner<3, 1>();
  const Eigen::AngleAxisd aa(Eigen::Matrix3d(plus.topLeftCorner<3, 3>() *
                                             minus.topLeftCorner<3, 3>().transpose()));
  d.tail<3>() = aa.angle() * aa.axis();
  return d;
}

Eigen::VectorXd taskRows(TaskSpace space, const Eigen::Matrix<double, 6, 1>& x) {
  if (space == TaskSpace::Spatial) return x;
  return Eigen::Vector3d(x[0], x[1], x[5]);
}

Eigen::MatrixXd leverMatrix(TaskSpace space, const Eigen::Vector3d& p) {
  // Column j of the 6x6 map is the velocity of the grasp point for the object twist e_j:
  // linear e_j gives e_j, angular e_j gives e_j (angular) and p x e_j (linear).
  Eigen::Matrix<double, 6, 6> G = Eigen::Matrix<double, 6, 6>::Identity();
  for (int j = 0; j < 3; ++j) G.block<3, 1>(0, 3 + j) = p.cross(Eigen::Vector3d::Unit(j));
  if (space == TaskSpace::Spatial) return G;
  const int rows[3] = {0, 1, 5};
  Eigen::Matrix3d Gp;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) Gp(i, j) = G(rows[i], rows[j]);
  return Gp;
}

Eigen::Matrix3d rotationExp(const Eigen::Vector3d& w) {
  const double angle = w.norm();
  if (angle == 0.0) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

void objectNewtonEuler(const SystemModel& s, const Eigen::Matrix3d& R_o,
                       const Eigen::VectorXd& v_o, Eigen::MatrixXd& M_o, Eigen::VectorXd& h_o) {
  const ObjectModel& obj = s.object();
  const Eigen::Vector3d g = s.gravity();
  const Eigen::Matrix3d I_world = R_o * obj.inertia * R_o.transpose();
  if (s.taskSpace() == TaskSpace::Planar) {
    // Planar: rotation about z keeps I_zz; no gyroscopic moment about z.
    M_o = Eigen::Vector3d(obj.mass, obj.mass, I_world(2, 2)).asDiagonal();
    h_o = Eigen::Vector3d(-obj.mass * g.x(), -obj.mass * g.y(), 0.0);
    return;
  }
  M_o = Eigen::MatrixXd::Zero(6, 6);
  M_o.topLeftCorner<3, 3>() = obj.mass * Eigen::Matrix3d::Identity();
  M_o.bottomRightCorner<3, 3>() = I_world;
  const Eigen::Vector3d w = v_o.tail<3>();
  h_o.resize(6);
  h_o << -obj.mass * g, w.cross(I_world * w);
}

ClosedChainSolution solveClosedChain(const SystemModel& s, const Workspace& ws,
                                     const Eigen::VectorXd& v, const Eigen::VectorXd& tau) {
  const TaskSpace space = s.taskSpace();
  const int nv = s.nv(), k = s.k();
  const RobotTerms& r = ws.robot;
  const Eigen::Vector3d p_o = ws.grasp.p_o;
  const Eigen::MatrixXd G_oa = leverMatrix(space, p_o - r.p_a);
  const Eigen::MatrixXd G_ob = leverMatrix(space, p_o - r.p_b);
  const Eigen::VectorXd v_b = r.J_b * v, v_a = r.J_a * v;
  const Eigen::VectorXd v_o = G_ob.lu().solve(v_b);
  // Gdot_oi v_o = d/dt(p_o - p_i) x w_o (linear rows).
  Eigen::Vector3d pdot_o = Eigen::Vector3d::Zero(), pdot_a = pdot_o, pdot_b = pdot_o;
  const int nlin = space == TaskSpace::Planar ? 2 : 3;
  for (int i = 0; i < nlin; ++i) {
    pdot_o[i] = v_o[i];
    pdot_a[i] = v_a[i];
    pdot_b[i] = v_b[i];
  }
  const Eigen::MatrixXd I_k = Eigen::MatrixXd::Identity(k, k);
  const Eigen::MatrixXd Gdot_oa = leverMatrix(space, pdot_o - pdot_a) - I_k;
  const Eigen::MatrixXd Gdot_ob = leverMatrix(space, pdot_o - pdot_b) - I_k;
  Eigen::MatrixXd M_o;
  Eigen::VectorXd h_o;
  objectNewtonEuler(s, ws.grasp.R_o, v_o, M_o, h_o);

  Eigen::MatrixXd G_o(2 * k, k), Gdot_o(2 * k, k), J(2 * k, nv);
  G_o << G_oa, G_ob;
  Gdot_o << Gdot_oa, Gdot_ob;
  J << r.J_a, r.J_b;
  Eigen::VectorXd Jdot_v(2 * k);
  Jdot_v << r.Jdot_a_v, r.Jdot_b_v;

  const int n = nv + k + 2 * k;
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd rhs(n);
  K.block(0, 0, nv, nv) = r.M;
  K.block(0, nv + k, nv, 2 * k) = -J.transpose();
  rhs.head(nv) = s.actuation().transpose() * tau - r.h;
  K.block(nv, nv, k, k) = M_o;
  K.block(nv, nv + k, k, 2 * k) = G_o.transpose();
  rhs.segment(nv, k) = -h_o;
  K.block(nv + k, 0, 2 * k, nv) = J;
  K.block(nv + k, nv, 2 * k, k) = -G_o;
  rhs.tail(2 * k) = -Jdot_v + Gdot_o * v_o;

  const Eigen::FullPivLU<Eigen::MatrixXd> lu(K);
  ClosedChainSolution sol;
  sol.invertible = lu.isInvertible();
  const Eigen::VectorXd x = lu.solve(rhs);
  sol.residual = (K * x - rhs).cwiseAbs().maxCoeff();
  sol.a = x.head(nv);
  sol.vdot_o = x.segment(nv, k);
  sol.lambda = x.tail(2 * k);
  return sol;
}

}  // namespace bimanual::testing
