// Joint-side estimators: the generalised-momentum observer [DeLuca 2005] against a plant simulated
// here with Pinocchio's ABA under a known constant wrench at the grasp frames (an integrator that
// shares nothing with the observer: ABA + RK4 at a tenth of the period), and the encoder Kalman
// filter against exact polynomials, Monte Carlo noise and its own Riccati equation.
//
// Bounds of the observer. With the torque held over each period, the residual obeys
//   r_{k+1} = r_k + K dt (tau_ext_bar - r_k) + K e_k,   |e_k| <= dt^3 / 12 max |phi_ddot|
// (joint_estimation.hpp), so the reference y = FirstOrderFilter fed with the trapezoid mean of
// the sampled tau_ext differs from r by O(dt^2): about 1e-6 relative at dt = 1e-3 for the
// motions below, checked against 1e-4, and the error falls ~4x when dt halves (checked > 3x).
#include "test_helpers.hpp"

#include <bimanual/joint_estimation.hpp>

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>

#include <Eigen/Cholesky>
#include <Eigen/SVD>

#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <regex>

namespace bimanual::testing {
namespace {

// --- the plant: arms alone, a constant wrench at each grasp frame --------------------------------

/// The arms of `s` under the torque tau (S^T tau on the joints), damping D v and a constant
/// lambda = [lambda_a; lambda_b] (world axes at the grasp points, task rows), integrated by RK4.
class Plant {
 public:
  Plant(const SystemModel& s, const Eigen::VectorXd& lambda)
      : s_(s), data_(s.robot()), lambda_(lambda), fext_(s.robot().joints.size(),
                                                          pinocchio::Force::Zero()) {}

  /// The 6-vector wrench of hand i (zeros outside the task rows).
  Eigen::Matrix<double, 6, 1> handWrench(int hand) const {
    Eigen::Matrix<double, 6, 1> w = Eigen::Matrix<double, 6, 1>::Zero();
    for (int i = 0; i < s_.k(); ++i) w[spatialRow(s_.taskSpace(), i)] = lambda_[hand * s_.k() + i];
    return w;
  }

  /// Joint acceleration at (q, v) under tau.
  Eigen::VectorXd acceleration(const Eigen::VectorXd& q, const Eigen::VectorXd& v,
                               const Eigen::VectorXd& tau) {
    const pinocchio::Model& model = s_.robot();
    pinocchio::forwardKinematics(model, data_, q);
    for (auto& f : fext_) f.setZero();
    const pinocchio::FrameIndex frames[2] = {s_.frameA(), s_.frameB()};
    for (int hand = 0; hand < 2; ++hand) {
      const pinocchio::Frame& frame = model.frames[frames[hand]];
      const pinocchio::SE3 oMf = data_.oMi[frame.parentJoint] * frame.placement;
      const Eigen::Matrix<double, 6, 1> w = handWrench(hand);
      // World-aligned at the frame origin -> frame axes -> the parent joint's frame.
      const pinocchio::Force f_local(oMf.rotation().transpose() * w.head<3>(),
                                     oMf.rotation().transpose() * w.tail<3>());
      fext_[frame.parentJoint] += frame.placement.act(f_local);
    }
    Eigen::VectorXd tau_joint = s_.actuation().transpose() * tau;
    tau_joint.array() -= s_.damping().array() * v.array();
    return pinocchio::aba(model, data_, q, v, tau_joint, fext_);
  }

  /// One period dt under the held tau, `substeps` RK4 steps.
  void step(Eigen::VectorXd& q, Eigen::VectorXd& v, const Eigen::VectorXd& tau, double dt,
            int substeps = 10) {
    const pinocchio::Model& model = s_.robot();
    const double h = dt / substeps;
    for (int i = 0; i < substeps; ++i) {
      const Eigen::VectorXd k1v = v, k1a = acceleration(q, v, tau);
      const Eigen::VectorXd q2 = pinocchio::integrate(model, q, 0.5 * h * k1v);
      const Eigen::VectorXd k2v = v + 0.5 * h * k1a, k2a = acceleration(q2, k2v, tau);
      const Eigen::VectorXd q3 = pinocchio::integrate(model, q, 0.5 * h * k2v);
      const Eigen::VectorXd k3v = v + 0.5 * h * k2a, k3a = acceleration(q3, k3v, tau);
      const Eigen::VectorXd q4 = pinocchio::integrate(model, q, h * k3v);
      const Eigen::VectorXd k4v = v + h * k3a, k4a = acceleration(q4, k4v, tau);
      q = pinocchio::integrate(model, q, h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v));
      v += h / 6.0 * (k1a + 2 * k2a + 2 * k3a + k4a);
    }
  }

  /// tau_ext = J^T lambda at q, J from computeFrameJacobian (not the observer's route).
  Eigen::VectorXd externalTorque(const Eigen::VectorXd& q) {
    return jacobian(q).transpose() * lambda_;
  }

  /// (2k, nv) [J_a; J_b] at q, world-aligned, task rows.
  Eigen::MatrixXd jacobian(const Eigen::VectorXd& q) {
    const int k = s_.k(), nv = s_.nv();
    Eigen::MatrixXd J(2 * k, nv);
    const pinocchio::FrameIndex frames[2] = {s_.frameA(), s_.frameB()};
    for (int hand = 0; hand < 2; ++hand) {
      pinocchio::Data::Matrix6x J6 = pinocchio::Data::Matrix6x::Zero(6, nv);
      pinocchio::computeFrameJacobian(s_.robot(), data_, q, frames[hand],
                                      pinocchio::LOCAL_WORLD_ALIGNED, J6);
      for (int i = 0; i < k; ++i) J.row(hand * k + i) = J6.row(spatialRow(s_.taskSpace(), i));
    }
    return J;
  }

  Eigen::VectorXd gravity(const Eigen::VectorXd& q) {
    return pinocchio::computeGeneralizedGravity(s_.robot(), data_, q);
  }

  Eigen::MatrixXd inertia(const Eigen::VectorXd& q) {
    pinocchio::crba(s_.robot(), data_, q);
    Eigen::MatrixXd M = data_.M;
    M.triangularView<Eigen::StrictlyLower>() = M.transpose().triangularView<Eigen::StrictlyLower>();
    return M;
  }

 private:
  const SystemModel& s_;
  pinocchio::Data data_;
  Eigen::VectorXd lambda_;
  std::vector<pinocchio::Force> fext_;
};

/// A wrench of up to `force` [N] and force / 10 [N m] per hand (seeded). The planar arms' links
/// are light (smallest eigenvalue of M 0.006 kg m^2): 0.5 N keeps them near the reference.
Eigen::VectorXd someWrench(const SystemModel& s, unsigned seed, double force = 0.5) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::VectorXd lambda(2 * s.k());
  for (int i = 0; i < lambda.size(); ++i) {
    const bool moment = s.taskSpace() == TaskSpace::Planar ? (i % 3 == 2) : (i % 6 >= 3);
    lambda[i] = (moment ? 0.1 * force : force) * u(rng);
  }
  return lambda;
}

struct ObserverRun {
  double max_filter_error = 0;   ///< max |r - y|, y the filtered sampled tau_ext
  double max_tau_ext = 0;        ///< max |tau_ext|
  double max_lambda_route = 0;   ///< max |lambda_hat - pinv(J^T) r|, relative to |lambda_hat|
  double tau_ext_rate = 0;       ///< max |d tau_ext / dt| over the last period
  Eigen::VectorXd r, tau_ext, lambda_hat;  ///< at the end
};

/// The arms track q0 + A sin(w t) by a computed-torque PD g + M (kp e - kd v) (10 rad/s per joint,
/// critically damped; computed at the samples, held), with
/// the wrench lambda; the observer (gain K, period dt) and the reference filter run alongside.
/// After `move_time` the reference stops at its last value (hold).
ObserverRun runObserver(const SystemModel& s, const Eigen::VectorXd& q0,
                        const Eigen::VectorXd& lambda, double K, double dt, double move_time,
                        double hold_time, double amplitude = 0.2) {
  const int nv = s.nv();
  Plant plant(s, lambda);
  MomentumObserver obs(s, K, dt);
  FirstOrderFilter reference(K, dt, nv);
  Eigen::VectorXd q = q0, v = Eigen::VectorXd::Zero(nv);
  obs.reset(q, v);
  Eigen::VectorXd tau_ext_prev = plant.externalTorque(q);
  const double kp = 100.0, kd = 20.0, w = 2.0;
  const int steps = static_cast<int>(std::lround((move_time + hold_time) / dt));
  ObserverRun run;
  for (int n = 0; n < steps; ++n) {
    const double t = std::min(n * dt, move_time);
    Eigen::VectorXd q_ref = q0;
    for (int j = 0; j < nv; ++j) q_ref[j] += amplitude * std::sin(w * t + j);
    const Eigen::VectorXd tau = plant.gravity(q) + plant.inertia(q) * (kp * (q_ref - q) - kd * v);
    plant.step(q, v, tau, dt);
    obs.update(q, v, tau);
    const Eigen::VectorXd tau_ext = plant.externalTorque(q);
    reference.update(0.5 * (tau_ext_prev + tau_ext));
    run.tau_ext_rate = (tau_ext - tau_ext_prev).cwiseAbs().maxCoeff() / dt;
    tau_ext_prev = tau_ext;
    run.max_filter_error =
        std::max(run.max_filter_error, (obs.residual() - reference.value()).cwiseAbs().maxCoeff());
    run.max_tau_ext = std::max(run.max_tau_ext, tau_ext.cwiseAbs().maxCoeff());
    if (n % 50 == 0 && obs.lambdaIdentifiable()) {
      // Least squares of J^T lambda = r by the SVD of the test's own J.
      const Eigen::MatrixXd J = plant.jacobian(q);
      const Eigen::VectorXd ls =
          J.transpose().jacobiSvd(Eigen::ComputeThinU | Eigen::ComputeThinV).solve(obs.residual());
      run.max_lambda_route =
          std::max(run.max_lambda_route, (obs.lambdaEstimate() - ls).cwiseAbs().maxCoeff() /
                                             std::max(1.0, ls.cwiseAbs().maxCoeff()));
    }
  }
  run.r = obs.residual();
  run.tau_ext = plant.externalTorque(q);
  run.lambda_hat = obs.lambdaEstimate();
  return run;
}

// The test's wrench -> joint torque (fext through ABA) agrees with J^T lambda: rnea with and
// without fext differ by J^T lambda. Checks the plant before it checks the observer.
TEST(MomentumObserver, PlantWrenchIsJacobianTranspose) {
  const Case c = planarPaperCase();
  const Eigen::VectorXd lambda = someWrench(c.system, 3);
  Plant plant(c.system, lambda);
  const Eigen::VectorXd v = Eigen::VectorXd::LinSpaced(c.system.nv(), -0.5, 0.7);
  const Eigen::VectorXd tau = Eigen::VectorXd::LinSpaced(c.system.nv(), 1.0, -2.0);
  Plant free_plant(c.system, Eigen::VectorXd::Zero(lambda.size()));
  // M (a_ext - a_free) = J^T lambda.
  pinocchio::Data data(c.system.robot());
  pinocchio::crba(c.system.robot(), data, c.q);
  Eigen::MatrixXd M = data.M;
  M.triangularView<Eigen::StrictlyLower>() = M.transpose().triangularView<Eigen::StrictlyLower>();
  const Eigen::VectorXd diff =
      M * (plant.acceleration(c.q, v, tau) - free_plant.acceleration(c.q, v, tau));
  expectClose(diff, plant.externalTorque(c.q), 1e-10, "M (a_ext - a_free) vs J^T lambda");
}

TEST(MomentumObserver, PlanarResidualIsTheFilteredExternalTorqueWhileMoving) {
  const Case c = planarPaperCase();
  const Eigen::VectorXd lambda = someWrench(c.system, 7);
  const ObserverRun coarse = runObserver(c.system, c.q, lambda, 50.0, 1e-3, 2.0, 0.0);
  ASSERT_GT(coarse.max_tau_ext, 0.1);
  EXPECT_LT(coarse.max_filter_error, 1e-4 * coarse.max_tau_ext)
      << "max |r - y| = " << coarse.max_filter_error;
  EXPECT_LT(coarse.max_lambda_route, 1e-10);
  // Second order in dt: halving dt divides the error by about 4.
  const ObserverRun fine = runObserver(c.system, c.q, lambda, 50.0, 0.5e-3, 2.0, 0.0);
  EXPECT_GT(coarse.max_filter_error / fine.max_filter_error, 3.0)
      << coarse.max_filter_error << " at dt = 1e-3, " << fine.max_filter_error << " at 5e-4";
}

TEST(MomentumObserver, PlanarConvergesToExternalTorqueAndWrenchAtRest) {
  Case c = planarPaperCase();
  SystemModel s = c.system;
  s.setDamping(Eigen::VectorXd::Constant(s.nv(), 0.3));
  const Eigen::VectorXd lambda = someWrench(s, 11);
  // Move for 1 s, then hold: r -> tau_ext, lambda_hat -> lambda once the arms settle. What the
  // arms still move leaves the filter's lag |d tau_ext / dt| / K.
  const ObserverRun run = runObserver(s, c.q, lambda, 50.0, 1e-3, 1.0, 4.0);
  expectClose(run.r, run.tau_ext, 2.0 * run.tau_ext_rate / 50.0 + 1e-9, "r vs tau_ext at rest");
  EXPECT_LT(run.tau_ext_rate / 50.0, 1e-4 * lambda.cwiseAbs().maxCoeff()) << "settled";
  expectClose(run.lambda_hat, lambda, 1e-5 * lambda.cwiseAbs().maxCoeff(),
              "lambda_hat vs lambda at rest");
}

TEST(MomentumObserver, PlanarZeroExternalForceLeavesResidualNearZero) {
  const Case c = planarPaperCase();
  SystemModel s = c.system;
  s.setDamping(Eigen::VectorXd::Constant(s.nv(), 0.2));
  const ObserverRun run =
      runObserver(s, c.q, Eigen::VectorXd::Zero(2 * s.k()), 50.0, 1e-3, 2.0, 0.0, 0.4);
  EXPECT_EQ(run.max_tau_ext, 0.0);
  // The quadrature error alone: O(dt^2 phi_ddot) against torques of tens of N m.
  EXPECT_LT(run.max_filter_error, 1e-4) << "max |r| = " << run.max_filter_error;
}

// With the controller cancelling the wrench (tau = g - J^T lambda... applied from step n0 on) the
// arms stay at rest, tau_ext is a step, and r follows 1 - (1 - K dt)^n exactly: time constant 1/K.
TEST(MomentumObserver, StepResponseHasTimeConstantOneOverK) {
  const Case c = planarPaperCase();
  const SystemModel& s = c.system;
  const Eigen::VectorXd lambda = someWrench(s, 5);
  const double K = 40.0, dt = 1e-3;
  Plant loaded(s, lambda), free_plant(s, Eigen::VectorXd::Zero(lambda.size()));
  MomentumObserver obs(s, K, dt);
  Eigen::VectorXd q = c.q, v = Eigen::VectorXd::Zero(s.nv());
  obs.reset(q, v);
  const Eigen::VectorXd g = loaded.gravity(q), tau_ext = loaded.externalTorque(q);
  const int n0 = 100, tau_steps = static_cast<int>(std::lround(1.0 / (K * dt)));
  for (int n = 0; n < n0 + 5 * tau_steps; ++n) {
    const bool on = n >= n0;
    const Eigen::VectorXd tau = on ? Eigen::VectorXd(g - tau_ext) : g;
    (on ? loaded : free_plant).step(q, v, tau, dt);
    obs.update(q, v, tau);
    const int m = n - n0 + 1;  // periods with the wrench
    const double expected = on ? 1.0 - std::pow(1.0 - K * dt, m) : 0.0;
    ASSERT_LT((obs.residual() - expected * tau_ext).cwiseAbs().maxCoeff(),
              1e-9 * tau_ext.cwiseAbs().maxCoeff())
        << "step " << n;
    if (m == tau_steps) {  // t = 1/K after the step: 1 - (1 - K dt)^(1/(K dt)) ~ 1 - 1/e
      EXPECT_NEAR(expected, 1.0 - std::exp(-1.0), K * dt);
    }
  }
  EXPECT_LT(v.cwiseAbs().maxCoeff(), 1e-9) << "the arms stayed at rest";
}

TEST(MomentumObserver, BaxterResidualAndWrench) {
  BIMANUAL_REQUIRE_BAXTER();
  SystemModel s = baxterArms();
  s.setDamping(Eigen::VectorXd::Constant(s.nv(), 0.5));
  const Eigen::VectorXd q0 = baxterNominalConfiguration(s);
  const Eigen::VectorXd lambda = someWrench(s, 13, 5.0);
  ASSERT_EQ(s.nv(), 14);
  ASSERT_EQ(lambda.size(), 12);
  const ObserverRun moving = runObserver(s, q0, lambda, 50.0, 1e-3, 1.0, 0.0, 0.1);
  EXPECT_LT(moving.max_filter_error, 1e-4 * moving.max_tau_ext)
      << "max |r - y| = " << moving.max_filter_error << ", max |tau_ext| = " << moving.max_tau_ext;
  EXPECT_LT(moving.max_lambda_route, 1e-9);
  const ObserverRun rest = runObserver(s, q0, lambda, 50.0, 1e-3, 0.5, 3.0, 0.1);
  expectClose(rest.r, rest.tau_ext, 1e-5 * rest.tau_ext.cwiseAbs().maxCoeff(), "r at rest");
  expectClose(rest.lambda_hat, lambda, 1e-3 * lambda.cwiseAbs().maxCoeff(), "lambda at rest");
}

// The residual's noise: the observer is told tau + n (white, std sigma) while the arms, at rest,
// feel tau: r_{k+1} = (1 - K dt) r_k - K dt n_k, whose variance is stationaryResidualVariance.
TEST(MomentumObserver, StationaryVarianceMonteCarlo) {
  const Case c = planarPaperCase();
  const SystemModel& s = c.system;
  const double K = 100.0, dt = 1e-3, sigma = 0.5;
  Plant plant(s, Eigen::VectorXd::Zero(2 * s.k()));
  MomentumObserver obs(s, K, dt);
  const Eigen::VectorXd v = Eigen::VectorXd::Zero(s.nv()), g = plant.gravity(c.q);
  obs.reset(c.q, v);
  std::mt19937 rng(42);
  std::normal_distribution<double> noise(0.0, sigma);
  Eigen::VectorXd sum_sq = Eigen::VectorXd::Zero(s.nv()), tau(s.nv());
  const int burn_in = 1000, samples = 100000;
  for (int n = 0; n < burn_in + samples; ++n) {
    for (int j = 0; j < s.nv(); ++j) tau[j] = g[j] + noise(rng);
    obs.update(c.q, v, tau);
    if (n >= burn_in) sum_sq += obs.residual().cwiseAbs2();
  }
  const Eigen::VectorXd predicted =
      stationaryResidualVariance(Eigen::VectorXd::Constant(s.nv(), K), dt, sigma);
  EXPECT_NEAR(predicted[0], K * dt * sigma * sigma / (2.0 - K * dt), 1e-15);
  // About 1000 independent samples per joint (correlation time 1 / (K dt) = 10 periods): the
  // variance is within ~5 % (1 sigma), checked at 15 %.
  for (int j = 0; j < s.nv(); ++j)
    EXPECT_NEAR(sum_sq[j] / samples / predicted[j], 1.0, 0.15) << "joint " << j;
}

TEST(MomentumObserver, LambdaCovarianceIsTheMappedCovariance) {
  const Case c = planarPaperCase();
  MomentumObserver obs(c.system, 20.0, 1e-3);
  obs.reset(c.q, Eigen::VectorXd::Zero(c.system.nv()));
  ASSERT_TRUE(obs.lambdaIdentifiable());
  Plant plant(c.system, Eigen::VectorXd::Zero(6));
  const Eigen::MatrixXd J = plant.jacobian(c.q);
  const Eigen::MatrixXd pinv = J.transpose().completeOrthogonalDecomposition().pseudoInverse();
  expectClose(obs.lambdaMap(), pinv, 1e-10 * pinv.cwiseAbs().maxCoeff(), "(J^T)^+");
  const Eigen::MatrixXd Sigma = randomSpd(c.system.nv(), 9);
  expectClose(obs.lambdaCovariance(Sigma), pinv * Sigma * pinv.transpose(),
              1e-10 * (pinv * Sigma * pinv.transpose()).cwiseAbs().maxCoeff(), "covariance");
}

// nv = 6 < 2k = 12: the planar arms with the spatial task space cannot tell lambda from r.
TEST(MomentumObserver, UnidentifiableWrenchIsReportedNotNaN) {
  const Case c = planarPaperCase();
  const SystemModel spatial(c.system.robot(), c.system.frameNameA(), c.system.frameNameB(),
                            TaskSpace::Spatial, c.system.object());
  MomentumObserver obs(spatial, 20.0, 1e-3);
  obs.reset(c.q, Eigen::VectorXd::Zero(6));
  Plant plant(spatial, Eigen::VectorXd::Zero(12));
  obs.update(c.q, Eigen::VectorXd::Zero(6), plant.gravity(c.q));
  EXPECT_FALSE(obs.lambdaIdentifiable());
  EXPECT_TRUE(obs.lambdaEstimate().allFinite());
  EXPECT_EQ(obs.lambdaEstimate().size(), 12);
  EXPECT_TRUE(obs.residual().allFinite());
  Eigen::MatrixXd out(12, 12);
  EXPECT_FALSE(obs.lambdaCovariance(Eigen::MatrixXd::Identity(6, 6), out));
  EXPECT_EQ(out.cwiseAbs().maxCoeff(), 0.0);
  expectThrowMatching<SingularConfiguration>(
      [&] { obs.lambdaCovariance(Eigen::MatrixXd::Identity(6, 6)); },
      R"(rank 6 < 2k = 12)", "covariance when not identifiable");
}

TEST(MomentumObserver, BadArguments) {
  const Case c = planarPaperCase();
  const SystemModel& s = c.system;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  expectThrowMatching<InvalidArgument>([&] { MomentumObserver(s, -1.0, 1e-3); },
                                       R"(^gains: expected finite gains K > 0 .*got -1 at index 0)",
                                       "negative gain");
  expectThrowMatching<InvalidArgument>([&] { MomentumObserver(s, 2000.0, 1e-3); },
                                       R"(^gains: expected K < 1 / period = 1e\+03 .*K period < 1.*stable.*got K = 2e\+03)",
                                       "K dt >= 1");
  expectThrowMatching<InvalidArgument>(
      [&] { MomentumObserver(s, Eigen::VectorXd::Ones(5), 1e-3); },
      R"(^gains: expected a vector of size 6 \(model\.nv, one gain per joint\), got size 5$)",
      "gains of size 5");
  expectThrowMatching<InvalidArgument>([&] { MomentumObserver(s, 10.0, 0.0); },
                                       R"(^period: expected a finite sampling period > 0 \[s\], got 0$)",
                                       "zero period");
  expectThrowMatching<InvalidArgument>([&] { MomentumObserver(s, 10.0, nan); },
                                       R"(^period: .*got nan$)", "NaN period");
  MomentumObserver obs(s, 10.0, 1e-3);
  const Eigen::VectorXd z = Eigen::VectorXd::Zero(6);
  expectThrowMatching<CallOrderError>([&] { obs.update(c.q, z, z); }, R"(call reset\(q, v\) first)",
                                      "update before reset");
  expectThrowMatching<InvalidArgument>([&] { obs.reset(Eigen::VectorXd::Zero(5), z); },
                                       R"(^q: expected a vector of size 6 \(model\.nq\), got size 5$)",
                                       "q of size 5");
  obs.reset(c.q, z);
  Eigen::VectorXd bad = z;
  bad[2] = nan;
  expectThrowMatching<InvalidArgument>([&] { obs.update(c.q, bad, z); },
                                       R"(^v: expected finite values, got nan at index 2$)",
                                       "NaN in v");
  expectThrowMatching<InvalidArgument>([&] { obs.update(c.q, z, Eigen::VectorXd::Zero(7)); },
                                       R"(^tau: expected a vector of size 6 \(system\.nu\(\))",
                                       "tau of size 7");
  EXPECT_TRUE(obs.residual().isZero()) << "a refused update changes nothing";
  expectThrowMatching<InvalidArgument>(
      [&] { obs.lambdaCovariance(Eigen::MatrixXd::Identity(5, 5)); },
      R"(^Sigma: expected a 6x6 matrix, got 5x5$)", "Sigma 5x5");
  expectThrowMatching<InvalidArgument>(
      [&] { stationaryResidualVariance(Eigen::VectorXd::Ones(2), 1e-3, -1.0); },
      R"(^sigma: expected a finite value >= 0)", "negative sigma");
}

TEST(FirstOrderFilter, StepResponseAndBadArguments) {
  FirstOrderFilter f(Eigen::Vector2d(10.0, 50.0), 1e-3);
  const Eigen::Vector2d u(1.0, -2.0);
  for (int n = 1; n <= 100; ++n) {
    f.update(u);
    for (int i = 0; i < 2; ++i)
      ASSERT_NEAR(f.value()[i], u[i] * (1.0 - std::pow(1.0 - f.gains()[i] * 1e-3, n)), 1e-14);
  }
  f.reset(Eigen::Vector2d(3.0, 4.0));
  EXPECT_EQ(f.value(), Eigen::Vector2d(3.0, 4.0));
  expectThrowMatching<InvalidArgument>([&] { f.update(Eigen::Vector3d::Zero()); },
                                       R"(^u: expected a vector of size 2)", "u of size 3");
  expectThrowMatching<InvalidArgument>([&] { FirstOrderFilter(10.0, 1e-3, 0); },
                                       R"(^size: expected at least 1 entry, got 0$)", "size 0");
  expectThrowMatching<InvalidArgument>([&] { FirstOrderFilter(1e4, 1e-3, 2); },
                                       R"(^gains: expected K < 1 / period)", "K dt = 10");
}

// --- JointStateEstimator -------------------------------------------------------------------------

EncoderModel encoder(double noise, double resolution, double jerk_density) {
  EncoderModel e;
  e.noise = noise;
  e.resolution = resolution;
  e.jerk_density = jerk_density;
  return e;
}

// The fixed point: P_prior = F P F^T + Q, L = P_prior H^T / (P_prior_00 + R), P = (I - L H) P_prior.
TEST(JointStateEstimator, GainSolvesTheRiccatiEquation) {
  for (const double rho_scale : {1e-12, 1e-6, 1.0, 1e3}) {
    const double dt = 1e-3, sigma = 1e-3;
    const double s_j = rho_scale * sigma * sigma / std::pow(dt, 5);
    const JointStateEstimator est(3, dt, encoder(sigma, 0.0, s_j));
    Eigen::Matrix3d F, Q;
    F << 1, dt, dt * dt / 2, 0, 1, dt, 0, 0, 1;
    Q << std::pow(dt, 5) / 20, std::pow(dt, 4) / 8, std::pow(dt, 3) / 6, std::pow(dt, 4) / 8,
        std::pow(dt, 3) / 3, dt * dt / 2, std::pow(dt, 3) / 6, dt * dt / 2, dt;
    Q *= s_j;
    const Eigen::Matrix3d P = est.steadyStateCovariance();
    const Eigen::Matrix3d prior = F * P * F.transpose() + Q;
    const Eigen::Vector3d L = prior.col(0) / (prior(0, 0) + sigma * sigma);
    SCOPED_TRACE("rho = " + std::to_string(rho_scale));
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(L[i] / est.gain()[i], 1.0, 1e-8) << "L[" << i << "]";
    Eigen::Matrix3d post = prior - L * prior.row(0);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        EXPECT_NEAR(post(i, j), P(i, j), 1e-8 * std::sqrt(P(i, i) * P(j, j))) << i << "," << j;
  }
}

TEST(JointStateEstimator, QuadraticTrajectoryIsTrackedExactly) {
  const double dt = 1e-3;
  JointStateEstimator est(3, dt, encoder(1e-4, 0.0, 1e2));
  const Eigen::Vector3d a0(0.3, -1.0, 2.0), b(0.5, 1.5, -0.2), c(-0.4, 0.25, 1.0);
  est.reset(a0);
  for (int n = 1; n <= 3000; ++n) {
    const double t = n * dt;
    est.update(a0 + b * t + c * t * t);
  }
  const double t = 3000 * dt;
  expectClose(est.q(), a0 + b * t + c * t * t, 1e-12, "q");
  expectClose(est.v(), b + 2 * c * t, 1e-9, "v");
  expectClose(est.a(), 2 * c, 1e-9, "a");
}

TEST(JointStateEstimator, ConstantJerkLeavesTheDocumentedLag) {
  const double dt = 1e-3, j = 3.0;
  JointStateEstimator est(1, dt, encoder(1e-4, 0.0, 1e3));
  est.reset(Eigen::VectorXd::Zero(1));
  const int steps = 4000;
  for (int n = 1; n <= steps; ++n) {
    const double t = n * dt;
    est.update(Eigen::VectorXd::Constant(1, j * t * t * t / 6.0));
  }
  const double t = steps * dt;
  const Eigen::Vector3d truth(j * t * t * t / 6.0, j * t * t / 2.0, j * t);
  const Eigen::Vector3d error = truth - Eigen::Vector3d(est.q()[0], est.v()[0], est.a()[0]);
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(error[i], est.jerkLag()[i] * j, 1e-7 * std::abs(est.jerkLag()[i] * j) + 1e-12)
        << "entry " << i;
  // The continuous Butterworth limit: q lags by j / omega_c^3.
  const double wc = est.butterworthCutoff();
  ASSERT_LT(wc * dt, 0.3);
  EXPECT_NEAR(est.jerkLag()[0] * wc * wc * wc, 1.0, 0.25);
}

// bandwidth() is the -3 dB point of the filter: a sinusoid there comes out at 1/sqrt(2); for
// omega_c dt << 1 it approaches 2.831 omega_c, omega_c = (s_j / (R dt))^(1/6), where the
// continuous limit (2 w s^2 + 2 w^2 s + w^3) / (s^3 + 2 w s^2 + 2 w^2 s + w^3) falls to -3 dB.
TEST(JointStateEstimator, BandwidthIsTheHalfPowerFrequency) {
  const double dt = 1e-3;
  JointStateEstimator est(1, dt, encoder(1e-3, 0.0, 1e1));
  const double w = est.bandwidth(), wc = est.butterworthCutoff();
  ASSERT_LT(wc * dt, 0.1);
  // x^2 = y, y^3 - 8 y^2 - 1 = 0: (1 + 4 x^4) / (1 + x^6) = 1/2.
  double y = 8.0;
  for (int i = 0; i < 50; ++i) y -= (y * y * y - 8 * y * y - 1) / (3 * y * y - 16 * y);
  EXPECT_NEAR(w / (std::sqrt(y) * wc), 1.0, 0.05) << "bandwidth " << w << ", omega_c " << wc;
  est.reset(Eigen::VectorXd::Zero(1));
  const int periods = 40;
  const int steps = static_cast<int>(periods * 2 * M_PI / (w * dt));
  double peak = 0.0;
  for (int n = 1; n <= steps; ++n) {
    est.update(Eigen::VectorXd::Constant(1, std::sin(w * n * dt)));
    if (n > steps / 2) peak = std::max(peak, std::abs(est.q()[0]));
  }
  EXPECT_NEAR(peak, std::sqrt(0.5), 0.01);
}

/// RMS of the errors (q, v, a) of the estimator fed `reading(t)` of the truth q(t) = quadratic.
Eigen::Vector3d quadraticErrorRms(JointStateEstimator& est, int steps,
                                  const std::function<double(double, int)>& reading,
                                  Eigen::Vector3d* max_abs = nullptr) {
  const int nv = est.size();
  const double dt = est.period();
  auto truth = [&](double t, int j) {
    const double b = 0.7 + 0.1 * j, c = -0.3 + 0.05 * j;
    return Eigen::Vector3d(0.1 * j + b * t + c * t * t, b + 2 * c * t, 2 * c);
  };
  Eigen::VectorXd q0(nv), z(nv);
  for (int j = 0; j < nv; ++j) q0[j] = truth(0.0, j)[0];
  est.reset(q0, Eigen::VectorXd::Zero(nv), Eigen::VectorXd::Zero(nv));
  Eigen::Vector3d sum_sq = Eigen::Vector3d::Zero();
  if (max_abs) max_abs->setZero();
  const int burn_in = 5000;
  for (int n = 1; n <= burn_in + steps; ++n) {
    const double t = n * dt;
    for (int j = 0; j < nv; ++j) z[j] = reading(t, j);
    est.update(z);
    if (n <= burn_in) continue;
    for (int j = 0; j < nv; ++j) {
      const Eigen::Vector3d e = truth(t, j) - Eigen::Vector3d(est.q()[j], est.v()[j], est.a()[j]);
      sum_sq += e.cwiseAbs2();
      if (max_abs) *max_abs = max_abs->cwiseMax(e.cwiseAbs());
    }
  }
  return (sum_sq / (static_cast<double>(steps) * nv)).cwiseSqrt();
}

TEST(JointStateEstimator, NoiseErrorsMatchTheStationaryStd) {
  const double dt = 1e-3, sigma = 2e-4;
  JointStateEstimator est(4, dt, encoder(sigma, 0.0, 1e2));
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, sigma);
  auto reading = [&](double t, int j) {
    const double b = 0.7 + 0.1 * j, c = -0.3 + 0.05 * j;
    return 0.1 * j + b * t + c * t * t + noise(rng);
  };
  Eigen::Vector3d max_abs;
  const Eigen::Vector3d rms = quadraticErrorRms(est, 100000, reading, &max_abs);
  const Eigen::Vector3d predicted = est.stationaryStd();
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(rms[i] / predicted[i], 1.0, 0.1) << "entry " << i;  // Monte Carlo, ~2 % (1 sigma)
    EXPECT_LT(rms[i], 3.0 * predicted[i]);
    EXPECT_LT(max_abs[i], 6.0 * predicted[i]) << "no error beyond 6 std in 4e5 samples";
    // The reading noise alone is below the model's steady-state std (which adds the jerk).
    EXPECT_LT(predicted[i], est.steadyStateStd()[i]);
  }
}

TEST(JointStateEstimator, QuantisationErrorsWithinThreeStationaryStd) {
  const double dt = 1e-3, delta = 2 * M_PI / 4096 / 16;  // a 16-bit encoder [rad]
  JointStateEstimator est(4, dt, encoder(0.0, delta, 1e2));
  EXPECT_NEAR(est.measurementVariance(), delta * delta / 12.0, 1e-25);
  auto reading = [&](double t, int j) {
    const double b = 0.7 + 0.1 * j, c = -0.3 + 0.05 * j;
    return delta * std::round((0.1 * j + b * t + c * t * t) / delta);
  };
  const Eigen::Vector3d rms = quadraticErrorRms(est, 50000, reading);
  for (int i = 0; i < 3; ++i) {
    EXPECT_LT(rms[i], 3.0 * est.stationaryStd()[i]) << "entry " << i;
    EXPECT_GT(rms[i], est.stationaryStd()[i] / 3.0) << "entry " << i;
  }
}

// The model's own signal: white jerk of density s_j (sampled exactly, w ~ N(0, s_j Q1)) and
// reading noise: the error covariance is the Riccati solution P.
TEST(JointStateEstimator, ModelSignalErrorsMatchTheSteadyStateCovariance) {
  const double dt = 1e-3, sigma = 1e-4, s_j = 1e2;
  const int nv = 4;
  JointStateEstimator est(nv, dt, encoder(sigma, 0.0, s_j));
  Eigen::Matrix3d F, Q;
  F << 1, dt, dt * dt / 2, 0, 1, dt, 0, 0, 1;
  Q << std::pow(dt, 5) / 20, std::pow(dt, 4) / 8, std::pow(dt, 3) / 6, std::pow(dt, 4) / 8,
      std::pow(dt, 3) / 3, dt * dt / 2, std::pow(dt, 3) / 6, dt * dt / 2, dt;
  Q *= s_j;
  const Eigen::Matrix3d Lq = Q.llt().matrixL();
  std::mt19937 rng(99);
  std::normal_distribution<double> n01(0.0, 1.0);
  std::vector<Eigen::Vector3d> x(nv, Eigen::Vector3d::Zero());
  est.reset(Eigen::VectorXd::Zero(nv));
  Eigen::VectorXd z(nv);
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  const int burn_in = 5000, steps = 100000;
  for (int n = 1; n <= burn_in + steps; ++n) {
    for (int j = 0; j < nv; ++j) {
      x[j] = F * x[j] + Lq * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
      z[j] = x[j][0] + sigma * n01(rng);
    }
    est.update(z);
    if (n <= burn_in) continue;
    for (int j = 0; j < nv; ++j) {
      const Eigen::Vector3d e = x[j] - Eigen::Vector3d(est.q()[j], est.v()[j], est.a()[j]);
      sum += e * e.transpose();
    }
  }
  const Eigen::Matrix3d cov = sum / (static_cast<double>(steps) * nv);
  const Eigen::Matrix3d P = est.steadyStateCovariance();
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(cov(i, i) / P(i, i), 1.0, 0.1) << "entry " << i;
}

TEST(JointStateEstimator, BadArguments) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  expectThrowMatching<InvalidArgument>([&] { JointStateEstimator(3, 1e-3, encoder(0, 0, 1)); },
                                       R"(^noise, resolution: expected a measurement variance)",
                                       "no reading noise");
  expectThrowMatching<InvalidArgument>([&] { JointStateEstimator(3, 1e-3, encoder(-1, 0, 1)); },
                                       R"(^noise: expected a finite value >= 0 .*got -1$)",
                                       "negative noise");
  expectThrowMatching<InvalidArgument>([&] { JointStateEstimator(3, 1e-3, encoder(0, nan, 1)); },
                                       R"(^resolution: expected a finite value >= 0 .*got nan$)",
                                       "NaN resolution");
  expectThrowMatching<InvalidArgument>([&] { JointStateEstimator(3, 1e-3, encoder(1e-3, 0, 0)); },
                                       R"(^jerk_density: expected a finite spectral density s_j > 0)",
                                       "zero jerk density");
  expectThrowMatching<InvalidArgument>([&] { JointStateEstimator(0, 1e-3, encoder(1e-3, 0, 1)); },
                                       R"(^nv: expected at least 1 joint, got 0$)", "nv 0");
  expectThrowMatching<InvalidArgument>([&] { JointStateEstimator(2, -1.0, encoder(1e-3, 0, 1)); },
                                       R"(^period: expected a finite sampling period > 0)",
                                       "negative period");
  JointStateEstimator est(2, 1e-3, encoder(1e-3, 0, 1));
  expectThrowMatching<CallOrderError>([&] { est.update(Eigen::Vector2d::Zero()); },
                                      R"(call reset\(q\) first)", "update before reset");
  est.reset(Eigen::Vector2d::Zero());
  expectThrowMatching<InvalidArgument>(
      [&] { est.update(Eigen::Vector3d::Zero()); },
      R"(^q_measured: expected a vector of size 2 \(the estimator's number of joints\), got size 3$)",
      "reading of size 3");
  expectThrowMatching<InvalidArgument>([&] { est.update(Eigen::Vector2d(0.0, nan)); },
                                       R"(^q_measured: expected finite values, got nan at index 1$)",
                                       "NaN reading");
}

}  // namespace
}  // namespace bimanual::testing
