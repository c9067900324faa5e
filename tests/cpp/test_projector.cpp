// The projector of [Shahbazi] eq. (11), P_QR = S_u Q_hat^T from J_g^T = Q_hat [R_hat; 0], and the
// claim of section III-A (footnote) that the torque (10) does not depend on the projector:
// P_QR, P_J = I - J_g^+ J_g and P_M (dynamically consistent) give the same tau.
#include "test_helpers.hpp"

namespace bimanual::testing {
namespace {

void checkProjector(const Case& c) {
  SCOPED_TRACE(c.name);
  const SystemModel& s = c.system;
  const int k = s.k(), nv = s.nv();
  const auto ctl = steppedController(c, makeScenario(c));
  const Workspace& ws = ctl->workspace();
  const Projector& p = ws.projector;
  const Eigen::MatrixXd& J_g = ws.grasp_jacobian.J_g;
  ASSERT_EQ(p.P.rows(), nv - k);
  ASSERT_EQ(p.P.cols(), nv);
  expectClose(p.P * J_g.transpose(), Eigen::MatrixXd::Zero(nv - k, k), 1e-12, "P J_g^T");
  expectClose(p.P * p.P.transpose(), Eigen::MatrixXd::Identity(nv - k, nv - k), 1e-12, "P P^T");
  expectClose(p.Q_hat.transpose() * p.Q_hat, Eigen::MatrixXd::Identity(nv, nv), 1e-12,
              "Q_hat orthogonal");
  Eigen::MatrixXd R0 = Eigen::MatrixXd::Zero(nv, k);
  R0.topRows(k) = p.R_hat;
  expectClose(p.Q_hat * R0, J_g.transpose(), 1e-12, "J_g^T = Q_hat [R_hat; 0]");
  expectClose(p.R_hat.triangularView<Eigen::StrictlyLower>().toDenseMatrix(),
              Eigen::MatrixXd::Zero(k, k), 0.0, "R_hat upper triangular");
  EXPECT_GT(p.min_abs_diag_R, 1e-3);
  // The footnote's alternatives also annihilate J_g^T.
  expectClose(projectorPseudoInverse(J_g) * J_g.transpose(), Eigen::MatrixXd::Zero(nv, k), 1e-12,
              "P_J J_g^T");
  expectClose(projectorDynamicallyConsistent(J_g, ws.dynamics.M_hat) * J_g.transpose(),
              Eigen::MatrixXd::Zero(nv, k), 1e-11, "P_M J_g^T");
}

// tau(P) for P in {P_QR, P_J, P_M} through the reference weighted inverse, against the
// controller's real-time tau, with the controller's own W and tau0.
void checkTorqueInvariance(const Case& c, const ControllerSettings& settings, const char* what) {
  SCOPED_TRACE(c.name + ", " + what);
  const SystemModel& s = c.system;
  const auto ctl = steppedController(c, makeScenario(c), settings);
  const Workspace& ws = ctl->workspace();
  const Eigen::MatrixXd& J_g = ws.grasp_jacobian.J_g;
  const Eigen::MatrixXd& W = ctl->weight();
  const Eigen::VectorXd& tau0 = ctl->tau0();
  const Eigen::VectorXd& tau = ctl->tau();
  const Eigen::MatrixXd& S = s.actuation();
  const CombinedDynamics& cd = ws.dynamics;
  const double tol = 1e-10;
  const Eigen::VectorXd tau_qr =
      torqueWithProjector(ws.projector.P, S, cd.M_hat, cd.h_hat, ctl->aDes(), W, tau0);
  const Eigen::VectorXd tau_j = torqueWithProjector(projectorPseudoInverse(J_g), S, cd.M_hat,
                                                    cd.h_hat, ctl->aDes(), W, tau0);
  const Eigen::VectorXd tau_m =
      torqueWithProjector(projectorDynamicallyConsistent(J_g, cd.M_hat), S, cd.M_hat, cd.h_hat,
                          ctl->aDes(), W, tau0);
  expectClose(tau_qr, tau, tol, "tau(P_QR) vs controller");
  expectClose(tau_j, tau, tol, "tau(P_J) vs controller");
  expectClose(tau_m, tau, tol, "tau(P_M) vs controller");
  EXPECT_GT(tau.norm(), 1e-3);
}

std::vector<std::pair<ControllerSettings, const char*>> settingsVariants(const SystemModel& s) {
  std::vector<std::pair<ControllerSettings, const char*>> out;
  ControllerSettings torque;
  out.emplace_back(torque, "torque cost, W = I");
  ControllerSettings weighted;
  weighted.W_tau = randomSpd(s.nu(), 3);
  weighted.b_tau = Eigen::VectorXd::LinSpaced(s.nu(), -2.0, 3.0);
  out.emplace_back(weighted, "torque cost, random W and b");
  ControllerSettings contact;
  contact.cost = CostKind::ContactForce;
  out.emplace_back(contact, "contact-force cost, W_lambda = I");
  ControllerSettings contact_w = contact;
  contact_w.W_lambda = randomSpd(2 * s.k(), 5);
  out.emplace_back(contact_w, "contact-force cost, random W_lambda");
  return out;
}

TEST(Projector, OrthonormalAndAnnihilatesConstraintPlanar) {
  for (const Case& c : planarCases()) checkProjector(c);
}

TEST(Projector, OrthonormalAndAnnihilatesConstraintBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases()) checkProjector(c);
}

TEST(Projector, TorqueDoesNotDependOnProjectorPlanar) {
  for (const Case& c : planarCases())
    for (const auto& [settings, what] : settingsVariants(c.system))
      checkTorqueInvariance(c, settings, what);
}

TEST(Projector, TorqueDoesNotDependOnProjectorBaxter) {
  BIMANUAL_REQUIRE_BAXTER();
  for (const Case& c : baxterCases())
    for (const auto& [settings, what] : settingsVariants(c.system))
      checkTorqueInvariance(c, settings, what);
}

}  // namespace
}  // namespace bimanual::testing
