// bimanual_bench: the per-control-step cost of the analytic controller of [Shahbazi] against the
// same problem solved as a dense KKT system and as a ProxSuite dense QP (issue 5).
//
//   bimanual_bench --workload FILE [--workload FILE ...] --out FILE.json [--tau-dir DIR]
//                  [--repeats N] [--methods m1,m2,...]
//
// A workload (written by the Python package bimanual.bench) is a robot (Pinocchio text archive),
// the grasp frames, the object, and a sequence of constraint-consistent states (q, v) along a
// smooth motion, each with an object reference. Every method is timed per control step, from the
// same (q, v, reference) to tau, the Pinocchio terms included, over `repeats` passes through the
// sequence (consecutive states: warm starts follow the motion; the passes of the methods
// alternate, so that a changing machine load is spread over all of them). Each step is timed on
// its own (steady_clock, ~20 ns per read), and split after the shared Pinocchio terms (M, h, hand
// Jacobians, Jdot v: computeRobotTerms) into "solve" time; for the analytic controller that is the
// library's own split point, Controller::computeRobotTerms then Controller::stepFromRobotTerms.
// Heap allocations are counted over the timed passes (tests/cpp/alloc_counter.cpp). Each method's
// tau is compared with the analytic controller's on every state.
//
// Methods (rows of the JSON):
//   pinocchio_terms_cpp   computeRobotTerms alone: the unavoidable cost.
//   bimanual_cpp          Controller::step (public API) on its default route (the structured
//                         k x k route of structured_route.hpp when S is square and invertible);
//                         solve = Controller::stepFromRobotTerms, timed after
//                         Controller::computeRobotTerms on a second controller (tau checked
//                         identical).
//   bimanual_paper_route_cpp  the same with ControllerSettings::route = Route::Paper: the paper's
//                         projector route of eqs. (10)-(12), (15), the reference.
//   kkt_cpp               QP in x = (a, tau, lambda): arms' dynamics M a + h = S^T tau + J^T lambda
//                         (nv rows), object's dynamics M_o (J_ob a + Jdot_ob v) + h_o = -G_o^T lambda
//                         (k rows), and the motion a = a_des of eq. (21) (nv rows), under the same
//                         cost (1/2 tau^T W tau + b^T tau, or 1/2 lambda^T W_lambda lambda), solved
//                         as one dense KKT system with Eigen's PartialPivLU.
//   kkt_reduced_cpp       the same problem with a = a_des substituted: x = (tau, lambda).
//   proxsuite_cpp         the (a, tau, lambda) QP with ProxSuite's dense solver, warm-started from
//                         the previous step's solution.
//   bimanual_whole_body_cpp  WholeBodyController::tryStep, the only method of a floating-base
//                         workload (format 2: world contacts and a CoM reference per state).
// The bimanual rows carry the route that ran ("route"), an analytic flop count of their solve
// ("solve_flops", see solveFlops) and the achieved rate ("solve_gflops" = solve_flops / solve
// time), and the ratios of the targets of the k x k route (issue 10): "step_over_terms" (whole
// step / Pinocchio terms), "proxsuite_solve_over_solve", "kkt_solve_over_solve" and
// "kkt_reduced_solve_over_solve" (their solve time / ours, same cost).
// The grasp constraint J_g a + Jdot_g v = 0 is not repeated as rows: a_des satisfies it by
// construction (eq. 21), and the repeated rows would make the equality matrix rank-deficient.
#include <bimanual/bimanual.hpp>

#include <pinocchio/config.hpp>

#include <Eigen/LU>

#ifdef BIMANUAL_BENCH_HAVE_PROXSUITE
#include <proxsuite/config.hpp>
#include <proxsuite/proxqp/dense/dense.hpp>
#endif

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "alloc_counter.hpp"

namespace {

using namespace bimanual;
using Clock = std::chrono::steady_clock;
using Eigen::MatrixXd;
using Eigen::VectorXd;

// --- workload file ------------------------------------------------------------------------------

struct State {
  VectorXd q, v;
  ObjectReference reference;
  /// Format 2 (a floating base on world contacts): the object's and the CoM's reference.
  WholeBodyReference whole_body;
};

struct Workload {
  std::string name;
  std::unique_ptr<SystemModel> system;
  MatrixXd Kp, Kd;
  std::vector<State> states;
  bool whole_body = false;  ///< format 2: timed with WholeBodyController only
};

ContactType contactTypeNamed(const std::string& name, const std::string& path) {
  if (name == "rigid") return ContactType::Rigid;
  if (name == "surface") return ContactType::Surface;
  if (name == "point") return ContactType::Point;
  throw std::runtime_error("workload " + path + ": unknown contact type '" + name + "'");
}

/// Whitespace-separated tokens with keys, written by the Python side (bimanual.bench).
class Reader {
 public:
  explicit Reader(const std::string& path) : path_(path), in_(path) {
    if (!in_) throw std::runtime_error("workload: cannot open " + path);
  }
  std::string word() {
    std::string s;
    if (!(in_ >> s)) throw std::runtime_error("workload " + path_ + ": unexpected end of file");
    return s;
  }
  void expect(const std::string& key) {
    const std::string s = word();
    if (s != key)
      throw std::runtime_error("workload " + path_ + ": expected key '" + key + "', got '" + s +
                               "'");
  }
  double number() {
    const std::string s = word();
    try {
      return std::stod(s);
    } catch (const std::exception&) {
      throw std::runtime_error("workload " + path_ + ": expected a number, got '" + s + "'");
    }
  }
  int integer() { return static_cast<int>(number()); }
  VectorXd vector(int n) {
    VectorXd x(n);
    for (int i = 0; i < n; ++i) x[i] = number();
    return x;
  }
  /// Row-major.
  MatrixXd matrix(int rows, int cols) {
    MatrixXd X(rows, cols);
    for (int i = 0; i < rows; ++i)
      for (int j = 0; j < cols; ++j) X(i, j) = number();
    return X;
  }

 private:
  std::string path_;
  std::ifstream in_;
};

std::string readFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("workload: cannot open robot archive " + path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

Workload readWorkload(const std::string& path) {
  Reader r(path);
  r.expect("bimanual-bench-workload");
  const int version = r.integer();
  if (version != 1 && version != 2)
    throw std::runtime_error("workload " + path + ": unknown format version");
  Workload w;
  w.whole_body = version == 2;
  r.expect("name");
  w.name = r.word();
  r.expect("robot_archive");
  const std::string archive = readFile(r.word());
  r.expect("frames");
  const std::string frame_a = r.word(), frame_b = r.word();
  r.expect("task_space");
  const std::string space_name = r.word();
  const TaskSpace space = space_name == "planar" ? TaskSpace::Planar : TaskSpace::Spatial;
  const int k = taskDimension(space);
  r.expect("sizes");
  const int nq = r.integer(), nv = r.integer(), nu = r.integer();
  ObjectModel object;
  r.expect("object_mass");
  object.mass = r.number();
  r.expect("object_inertia");
  object.inertia = r.matrix(3, 3);
  r.expect("grasp_a");
  object.grasp_a = r.matrix(4, 4);
  r.expect("grasp_b");
  object.grasp_b = r.matrix(4, 4);
  w.system = std::make_unique<SystemModel>(
      SystemModel::fromSerializedRobot(archive, frame_a, frame_b, space, object));
  SystemModel& s = *w.system;
  if (s.nq() != nq || s.nv() != nv)
    throw std::runtime_error("workload " + path + ": sizes do not match the robot archive");
  r.expect("gravity");
  s.setGravity(r.vector(3));
  r.expect("damping");
  s.setDamping(r.vector(nv));
  r.expect("actuation");
  s.setActuation(r.matrix(nu, nv));
  r.expect("reference_configuration");
  s.setReferenceConfiguration(r.vector(nq));
  r.expect("kp");
  w.Kp = r.matrix(k, k);
  r.expect("kd");
  w.Kd = r.matrix(k, k);
  if (w.whole_body) {  // format 2: the world contacts (frame type friction half_x half_y)
    r.expect("world_contacts");
    const int n_contacts = r.integer();
    for (int i = 0; i < n_contacts; ++i) {
      WorldContactSpec c;
      c.frame = r.word();
      c.type = contactTypeNamed(r.word(), path);
      c.friction = r.number();
      c.half_length_x = r.number();
      c.half_length_y = r.number();
      s.addWorldContact(c);
    }
  }
  r.expect("states");
  const int n_states = r.integer();
  w.states.reserve(n_states);
  for (int i = 0; i < n_states; ++i) {
    State st;
    st.q = r.vector(nq);
    st.v = r.vector(nv);
    st.reference.position = r.vector(3);
    st.reference.rotation = r.matrix(3, 3);
    st.reference.velocity = r.vector(k);
    st.reference.acceleration = r.vector(k);
    if (w.whole_body) {  // com, its velocity and acceleration
      st.whole_body.object = st.reference;
      st.whole_body.com_task = true;
      st.whole_body.com = r.vector(3);
      st.whole_body.com_velocity = r.vector(3);
      st.whole_body.com_acceleration = r.vector(3);
    }
    w.states.push_back(std::move(st));
  }
  r.expect("end");
  return w;
}

// --- timing -------------------------------------------------------------------------------------

enum class Cost { None, Torque, ContactForce };

const char* costName(Cost c) {
  return c == Cost::Torque ? "torque" : c == Cost::ContactForce ? "contact_force" : "";
}

struct Row {
  std::string method;
  Cost cost = Cost::None;
  std::vector<double> whole_ns, solve_ns;
  long allocations = 0;
  long steps = 0;
  MatrixXd tau;  ///< (states, nu) from the last pass
  bool has_tau = true, has_solve = true;
  std::string note, skipped;
  std::string route;  ///< "structured" or "paper" for the bimanual rows, else empty
  std::map<std::string, double> extra;
  VectorXd bound;  ///< limits_binding_cpp: its torque bounds (written to --tau-dir for TSID)
};

double quantile(std::vector<double> x, double p) {
  if (x.empty()) return std::nan("");
  std::sort(x.begin(), x.end());
  const double pos = p * (x.size() - 1);
  const std::size_t i = static_cast<std::size_t>(pos);
  const double f = pos - i;
  return i + 1 < x.size() ? x[i] * (1 - f) + x[i + 1] * f : x[i];
}

double nsSince(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::nano>(b - a).count();
}

/// A method: one control step from (q, v, reference) to tau, with its own preallocated buffers.
struct Method {
  virtual ~Method() = default;
  /// Writes tau and sets `split` to the time right after the shared Pinocchio terms.
  virtual const VectorXd& step(const State& state, Clock::time_point& split) = 0;
  /// Notes and extra numbers, after the timing.
  virtual void finish() {}
  Row row;
};

/// Times every method on every state: for each repeat, each method in turn makes one pass through
/// the states (after a warm-up pass per method). Alternating the passes spreads a changing machine
/// load (other processes on a shared machine) over all methods, while each pass runs in the steady
/// state of its own method (its caches, its warm start). Heap allocations are counted around each
/// call, outside the timed interval.
void timeInterleaved(const Workload& w, int repeats, std::vector<std::unique_ptr<Method>>& methods) {
  const int n = static_cast<int>(w.states.size());
  const int nu = w.system->nu();
  for (auto& m : methods) {
    m->row.tau.setZero(n, nu);
    m->row.whole_ns.assign(static_cast<std::size_t>(repeats) * n, 0.0);
    m->row.solve_ns.assign(static_cast<std::size_t>(repeats) * n, 0.0);
  }
  Clock::time_point split;
  for (auto& m : methods)
    for (int i = 0; i < n; ++i) m->step(w.states[i], split);  // warm-up: caches, solver state
  alloc_counter::start();
  for (int r = 0; r < repeats; ++r) {
    for (auto& m : methods) {
      Row& row = m->row;
      for (int i = 0; i < n; ++i) {
        const std::size_t s = static_cast<std::size_t>(r) * n + i;
        const long a0 = alloc_counter::allocations();
        const Clock::time_point t0 = Clock::now();
        split = t0;
        const VectorXd& tau = m->step(w.states[i], split);
        const Clock::time_point t2 = Clock::now();
        row.allocations += alloc_counter::allocations() - a0;
        row.whole_ns[s] = nsSince(t0, t2);
        row.solve_ns[s] = nsSince(split, t2);
        ++row.steps;
        if (r + 1 == repeats && tau.size() == nu) row.tau.row(i) = tau.transpose();
      }
    }
  }
  alloc_counter::stop();
  for (auto& m : methods) m->finish();
}

// --- the problem as a QP ------------------------------------------------------------------------

/// The quantities every method needs after the shared terms: the grasp (eqs. 2-7), the object's
/// inertia and bias, and a_des of eq. (21). Preallocated.
struct QpTerms {
  explicit QpTerms(const SystemModel& s)
      : robot(s), grasp(s), grasp_jacobian(s), task(s.nv(), s.k()),
        M_o(s.k(), s.k()), h_o(s.k()), vdot_o_drift(s.k()) {}
  RobotTerms robot;
  GraspMap grasp;
  GraspJacobian grasp_jacobian;
  ObjectTask task;
  MatrixXd M_o;
  VectorXd h_o, vdot_o_drift;
};

void computeQpTerms(const SystemModel& s, const State& st, const ObjectTaskGains& gains,
                    double tol, QpTerms& t, Clock::time_point& split) {
  computeRobotTerms(s, t.robot, st.q, st.v);
  split = Clock::now();
  computeGraspMap(s, t.robot, t.grasp);
  computeGraspJacobian(s, t.robot, t.grasp, t.grasp_jacobian);
  objectDynamics(s, s.object(), t.grasp.R_o, t.grasp.v_o, t.M_o, t.h_o);
  computeObjectTask(s, t.grasp, t.grasp_jacobian, st.reference, gains, st.q, st.v, tol, t.task);
}

/// Dense QP min 1/2 x^T H x + g^T x s.t. A x = b, in x = (a, tau, lambda) (full) or
/// x = (tau, lambda) with a = a_des substituted (reduced).
struct QpMatrices {
  QpMatrices(const SystemModel& s, Cost cost, bool reduced, const MatrixXd& W_tau,
             const VectorXd& b_tau, const MatrixXd& W_lambda)
      : nv(s.nv()), nu(s.nu()), k(s.k()), reduced(reduced) {
    off_tau = reduced ? 0 : nv;
    off_lambda = off_tau + nu;
    n_x = off_lambda + 2 * k;
    n_eq = nv + k + (reduced ? 0 : nv);
    H.setZero(n_x, n_x);
    g.setZero(n_x);
    A.setZero(n_eq, n_x);
    b.setZero(n_eq);
    if (cost == Cost::Torque) {
      H.block(off_tau, off_tau, nu, nu) = W_tau;
      g.segment(off_tau, nu) = b_tau;
    } else {
      H.block(off_lambda, off_lambda, 2 * k, 2 * k) = W_lambda;
    }
    // Constant blocks: -S^T on tau in the arms' dynamics; I on a in a = a_des.
    A.block(0, off_tau, nv, nu) = -s.actuation().transpose();
    if (!reduced) A.block(nv + k, 0, nv, nv).setIdentity();
    scratch_k.setZero(k);
    scratch_k2.setZero(k);
    scratch_nv.setZero(nv);
  }

  /// Fills the state-dependent blocks. Allocates nothing.
  void update(const QpTerms& t) {
    const RobotTerms& r = t.robot;
    const GraspMap& gm = t.grasp;
    const GraspJacobian& gj = t.grasp_jacobian;
    const VectorXd& a_des = t.task.a_des;
    A.block(0, off_lambda, nv, 2 * k) = -r.J.transpose();
    A.block(nv, off_lambda, k, 2 * k) = gm.G_o.transpose();
    // Object: M_o (J_ob a + Jdot_ob v) + h_o + G_o^T lambda = 0.
    scratch_k = t.h_o;
    scratch_k.noalias() += t.M_o * gj.Jdot_ob_v;
    if (reduced) {
      scratch_nv = r.h;
      scratch_nv.noalias() += r.M * a_des;
      b.head(nv) = -scratch_nv;
      scratch_k2.noalias() = gj.J_ob * a_des;
      scratch_k.noalias() += t.M_o * scratch_k2;
      b.segment(nv, k) = -scratch_k;
    } else {
      A.block(0, 0, nv, nv) = r.M;
      A.block(nv, 0, k, nv).noalias() = t.M_o * gj.J_ob;
      b.head(nv) = -r.h;
      b.segment(nv, k) = -scratch_k;
      b.tail(nv) = a_des;
    }
  }

  int nv, nu, k;
  bool reduced;
  int off_tau = 0, off_lambda = 0, n_x = 0, n_eq = 0;
  MatrixXd H, A;
  VectorXd g, b, scratch_k, scratch_k2, scratch_nv;
};

/// Dense KKT [[H, A^T], [A, 0]] [x; y] = [-g; b] with PartialPivLU.
struct KktSolver {
  explicit KktSolver(const QpMatrices& qp)
      : n(qp.n_x + qp.n_eq), K(MatrixXd::Zero(n, n)), rhs(VectorXd::Zero(n)),
        sol(VectorXd::Zero(n)), lu(n) {
    K.topLeftCorner(qp.n_x, qp.n_x) = qp.H;
    rhs.head(qp.n_x) = -qp.g;
  }
  void solve(const QpMatrices& qp) {
    K.bottomLeftCorner(qp.n_eq, qp.n_x) = qp.A;
    K.topRightCorner(qp.n_x, qp.n_eq) = qp.A.transpose();
    rhs.tail(qp.n_eq) = qp.b;
    lu.compute(K);
    sol = lu.solve(rhs);
  }
  int n;
  MatrixXd K;
  VectorXd rhs, sol;
  Eigen::PartialPivLU<MatrixXd> lu;
};

// --- methods ------------------------------------------------------------------------------------

ControllerSettings settingsFor(const Workload& w, Cost cost) {
  ControllerSettings s;
  s.cost = cost == Cost::ContactForce ? CostKind::ContactForce : CostKind::Torque;
  s.gains.Kp = w.Kp;
  s.gains.Kd = w.Kd;
  return s;
}

/// M, h, J_a, J_b, Jdot_i v alone.
struct TermsMethod : Method {
  explicit TermsMethod(const Workload& w) : s(*w.system), terms(s) {
    row.method = "pinocchio_terms_cpp";
    row.has_tau = row.has_solve = false;
    row.note = "M, h, J_a, J_b, Jdot_a v, Jdot_b v (bimanual::computeRobotTerms over Pinocchio)";
  }
  const VectorXd& step(const State& st, Clock::time_point& split) override {
    computeRobotTerms(s, terms, st.q, st.v);
    split = Clock::now();
    return none;
  }
  const SystemModel& s;
  RobotTerms terms;
  VectorXd none;
};

/// Analytic flop count of the solve (everything after the Pinocchio terms) of one step, leading
/// terms of each stage with n = nv, m = nv - k, for S = I, W = I, W_lambda = I (the bench's
/// settings); a multiply-add counts 2, a Householder QR of an r x c matrix 2 r c^2 - 2 c^3 / 3,
/// applying c reflectors of length ~r to a vector 4 r c, forming the r x r Q of c reflectors
/// 4 r^2 c, a triangular solve of order c with p right-hand sides c^2 p.
///   both routes:   J_g = J_a - G_ab J_b, J_ob = G_ob^-1 J_b       4 n k^2
///                  QR of K^T (n x 2k), eq. (21)                    8 n k^2 - 16 k^3 / 3
///                  closure J_g a + Jdot_g v                        2 n k
///                  split of eq. (16)                               13 k^3 / 3 + 10 k^2
///   structured:    a_des = Q [R^-T rhs; 0]                         8 n k + 4 k^2
///                  b = M a + h + J_ob^T (M_o (J_ob a + ...) + h_o) 2 n^2 + 4 n k + 2 k^2
///                  torque cost: Q_g^T (b - tau0), R_g^-1, J_g^T     6 n k + k^2
///                  contact cost: QR of [I; -G_ab^T] (2k x k),       10 k^3 / 3 + 8 k^2 + 2 n k
///                                 Q^T f, R^-1, J_g^T lambda_a
///                  lambda_b of eq. (2)                             4 k^2
///   paper's route: M_hat = M + J_ob^T M_o J_ob, h_hat              2 n^2 k + 2 n k^2 + 2 n k
///                  projector: QR of J_g^T, Q_hat (n x n)           2 n k^2 + 4 n^2 k
///                  a_des with Q (n x n) formed                      8 n^2 k + 4 n k
///                  W^-1 A^T, QR of L^-1 A^T, A W^-1 A^T            2 n^2 m + 2 n m^2 + 2 n m^2
///                  tau of eq. (10)                                 4 n^2 + 6 n m + 2 m^2
///                  lambda of eqs. (12), (2)                        2 n^2 + 2 n k + k^2 + 6 k^2
///                  contact cost: QR of J^T, Q (n x n), C,          8 n k^2 + 8 n^2 k + 4 n k^2
///                  W_c = C^T C, alpha A^T A, Cholesky of W, b_tau  + 4 n^2 k + 2 n^2 m + n^3/3
///                                                                  + 4 n^2
double solveFlops(int n, int k, Cost cost, Route route) {
  const double N = n, K = k, m = n - k;
  double f = 4 * N * K * K + 8 * N * K * K - 16 * K * K * K / 3 + 2 * N * K +
             13 * K * K * K / 3 + 10 * K * K;
  if (route == Route::Structured) {
    f += 8 * N * K + 4 * K * K + 2 * N * N + 4 * N * K + 2 * K * K + 4 * K * K;
    f += cost == Cost::Torque ? 6 * N * K + K * K : 10 * K * K * K / 3 + 8 * K * K + 2 * N * K;
  } else {
    f += 2 * N * N * K + 2 * N * K * K + 2 * N * K + 2 * N * K * K + 4 * N * N * K +
         8 * N * N * K + 4 * N * K + 2 * N * N * m + 4 * N * m * m + 4 * N * N + 6 * N * m +
         2 * m * m + 2 * N * N + 2 * N * K + 7 * K * K;
    if (cost == Cost::ContactForce)
      f += 12 * N * K * K + 12 * N * N * K + 2 * N * N * m + N * N * N / 3 + 4 * N * N;
  }
  return f;
}

/// Controller::step, the public API, on the given route.
struct ControllerMethod : Method {
  ControllerMethod(const Workload& w, Cost cost, Route route)
      : controller(*w.system, routeSettings(w, cost, route)) {
    row.method = route == Route::Paper ? "bimanual_paper_route_cpp" : "bimanual_cpp";
    row.cost = cost;
    row.route = controller.activeRoute() == Route::Paper ? "paper" : "structured";
    row.note = std::string("Controller::step (terms, eq. 21, eq. 10, eqs. 12, 2, 16) on the ") +
               (controller.activeRoute() == Route::Paper
                    ? "paper's route (projector P, eqs. 10-12, 15)"
                    : "structured route (k x k least squares, one QR of K^T)") +
               "; solve_us = Controller::stepFromRobotTerms, timed after "
               "Controller::computeRobotTerms";
    row.extra["solve_flops"] =
        solveFlops(w.system->nv(), w.system->k(), cost, controller.activeRoute());
  }
  static ControllerSettings routeSettings(const Workload& w, Cost cost, Route route) {
    ControllerSettings s = settingsFor(w, cost);
    s.route = route;
    return s;
  }
  const VectorXd& step(const State& st, Clock::time_point&) override {
    return controller.step(st.q, st.v, st.reference);
  }
  Controller controller;
};

/// WholeBodyController::tryStep on a floating base with world contacts (format 2): eq. (10) with
/// S = [0 I] on the stacked constraints J_c, the tasks in priority (contacts; object and CoM;
/// posture). The class keeps its terms private: solve_us is not split.
struct WholeBodyMethod : Method {
  explicit WholeBodyMethod(const Workload& w) : controller(*w.system, settingsFor(w)) {
    row.method = "bimanual_whole_body_cpp";
    row.cost = Cost::Torque;
    row.route = "paper";
    row.has_solve = false;
    row.note = "WholeBodyController::tryStep (terms, the tasks' a_des by priority, eq. 10 with "
               "S = [0 I] on the stacked grasp and world-contact constraints, eqs. 12 and 2), "
               "then tau(); solve_us: not split (the terms are private)";
  }
  static WholeBodySettings settingsFor(const Workload& w) {
    WholeBodySettings s;  // the Python binding's defaults, the object gains of the workload
    s.Kp = w.Kp;
    s.Kd = w.Kd;
    return s;
  }
  const VectorXd& step(const State& st, Clock::time_point&) override {
    if (!succeeded(controller.tryStep(st.q, st.v, st.whole_body))) ++failures;
    return controller.tau();
  }
  void finish() override { row.extra["not_solved"] = double(failures); }
  WholeBodyController controller;
  long failures = 0;
};

/// The validation of a step (Controller::tryCheckInputs, tryCheckClosure) timed alone: a whole
/// step first, then the checks after `split`, so that solve_ns is their time. Its row is folded
/// into bimanual_cpp's (checks_us, checks_over_step).
struct ChecksMethod : Method {
  ChecksMethod(const Workload& w, Cost cost)
      : controller(*w.system, ControllerMethod::routeSettings(w, cost, Route::Structured)) {
    row.method = "checks";
    row.cost = cost;
  }
  const VectorXd& step(const State& st, Clock::time_point& split) override {
    controller.step(st.q, st.v, st.reference);
    split = Clock::now();
    StepReport report;
    if (!(controller.tryCheckInputs(st.q, st.v, st.reference, report) &&
          controller.tryCheckClosure(report)))
      ++failures;
    return controller.tau();
  }
  Controller controller;
  long failures = 0;
};

/// The same step through the library's split point: Controller::computeRobotTerms (the Pinocchio
/// terms), then Controller::stepFromRobotTerms (everything after them), timed apart. Its tau is
/// checked against Controller::step's.
struct SplitMethod : Method {
  SplitMethod(const Workload& w, Cost cost, Route route)
      : controller(*w.system, ControllerMethod::routeSettings(w, cost, route)) {
    row.method = "split";
    row.cost = cost;
  }
  const VectorXd& step(const State& st, Clock::time_point& split) override {
    controller.computeRobotTerms(st.q, st.v);
    split = Clock::now();
    return controller.stepFromRobotTerms(st.reference);
  }
  Controller controller;
};

/// The (a, tau, lambda) or (tau, lambda) QP as one dense KKT system.
struct KktMethod : Method {
  KktMethod(const Workload& w, Cost cost, bool reduced)
      : s(*w.system), settings(settingsFor(w, cost)), terms(s),
        qp(s, cost, reduced, MatrixXd::Identity(s.nu(), s.nu()), VectorXd::Zero(s.nu()),
           MatrixXd::Identity(2 * s.k(), 2 * s.k())),
        kkt(qp), tau(s.nu()) {
    row.method = reduced ? "kkt_reduced_cpp" : "kkt_cpp";
    row.cost = cost;
    std::ostringstream note;
    note << "dense KKT (" << kkt.n << " x " << kkt.n << ", Eigen PartialPivLU) of the QP in "
         << (reduced ? "(tau, lambda) with a = a_des substituted" : "(a, tau, lambda)") << ": "
         << qp.n_x << " variables, " << qp.n_eq << " equalities";
    row.note = note.str();
    row.extra["n_variables"] = qp.n_x;
    row.extra["n_equalities"] = qp.n_eq;
  }
  const VectorXd& step(const State& st, Clock::time_point& split) override {
    computeQpTerms(s, st, settings.gains, settings.rank_tolerance, terms, split);
    qp.update(terms);
    kkt.solve(qp);
    tau = kkt.sol.segment(qp.off_tau, qp.nu);
    return tau;
  }
  const SystemModel& s;
  ControllerSettings settings;
  QpTerms terms;
  QpMatrices qp;
  KktSolver kkt;
  VectorXd tau;
};

#ifdef BIMANUAL_BENCH_HAVE_PROXSUITE
/// The (a, tau, lambda) QP with ProxSuite's dense solver, warm-started from the previous step.
struct ProxsuiteMethod : Method {
  /// `bound` (optional): |tau_i| <= bound_i as inequality rows (proxsuite_limits_cpp).
  ProxsuiteMethod(const Workload& w, Cost cost, const VectorXd* bound = nullptr)
      : s(*w.system), settings(settingsFor(w, cost)), terms(s),
        qp(s, cost, false, MatrixXd::Identity(s.nu(), s.nu()), VectorXd::Zero(s.nu()),
           MatrixXd::Identity(2 * s.k(), 2 * s.k())),
        n_in(bound ? s.nu() : 0), C(MatrixXd::Zero(n_in, qp.n_x)),
        l(bound ? VectorXd(-*bound) : VectorXd()), u(bound ? *bound : VectorXd()),
        solver(qp.n_x, qp.n_eq, n_in), tau(s.nu()) {
    namespace pq = proxsuite::proxqp;
    row.method = bound ? "proxsuite_limits_cpp" : "proxsuite_cpp";
    row.cost = cost;
    if (bound) C.middleCols(qp.off_tau, s.nu()).setIdentity();
    solver.settings.eps_abs = 1e-10;
    solver.settings.eps_rel = 0.0;
    solver.settings.verbose = false;
    solver.settings.initial_guess = pq::InitialGuessStatus::WARM_START_WITH_PREVIOUS_RESULT;
  }
  const VectorXd& step(const State& st, Clock::time_point& split) override {
    namespace pq = proxsuite::proxqp;
    computeQpTerms(s, st, settings.gains, settings.rank_tolerance, terms, split);
    qp.update(terms);
    if (!initialized) {
      if (n_in > 0)
        solver.init(qp.H, qp.g, qp.A, qp.b, C, l, u);
      else
        solver.init(qp.H, qp.g, qp.A, qp.b, proxsuite::nullopt, proxsuite::nullopt,
                    proxsuite::nullopt);
      initialized = true;
    } else if (n_in > 0) {
      solver.update(qp.H, qp.g, qp.A, qp.b, C, l, u);
    } else {
      solver.update(qp.H, qp.g, qp.A, qp.b, proxsuite::nullopt, proxsuite::nullopt,
                    proxsuite::nullopt);
    }
    solver.solve();
    if (solver.results.info.status != pq::QPSolverOutput::PROXQP_SOLVED) ++not_solved;
    iterations += solver.results.info.iter;
    ++solves;
    tau = solver.results.x.segment(qp.off_tau, qp.nu);
    return tau;
  }
  void finish() override {
    const double mean_iter = solves ? double(iterations) / solves : 0.0;
    std::ostringstream note;
    note << "ProxSuite " << PROXSUITE_VERSION << " dense QP in (a, tau, lambda): " << qp.n_x
         << " variables, " << qp.n_eq << " equalities";
    if (n_in > 0) note << ", " << n_in << " inequalities (the torque bounds of limits_binding_cpp)";
    note << "; eps_abs 1e-10, warm start from the previous step; mean " << mean_iter
         << " iterations";
    row.note = note.str();
    row.extra["mean_iterations"] = mean_iter;
    row.extra["not_solved"] = double(not_solved);
  }
  const SystemModel& s;
  ControllerSettings settings;
  QpTerms terms;
  QpMatrices qp;
  int n_in;
  MatrixXd C;
  VectorXd l, u;
  proxsuite::proxqp::dense::QP<double> solver;
  VectorXd tau;
  bool initialized = false;
  long not_solved = 0, iterations = 0, solves = 0;
};
#endif

/// The controller with torque limits (force_limits.hpp), torque cost: bounds far from the
/// solution (limits_slack_cpp: the analytic step plus the check of the limits), or just below
/// the largest |tau_i| the controller without limits asks over the workload's states
/// (limits_binding_cpp, bindingBounds: a bound binds, the QP over the k internal forces). The
/// statuses it reached are in its extras.
struct LimitsMethod : Method {
  LimitsMethod(const Workload& w, const VectorXd& bound, bool binding)
      : controller(*w.system, limitSettings(w, bound)) {
    row.method = binding ? "limits_binding_cpp" : "limits_slack_cpp";
    row.cost = Cost::Torque;
    row.note = binding ? "Controller::step with |tau_i| <= f max_states |tau_i| of the "
                         "controller without limits, f (bound_fraction_of_largest) the smallest "
                         "of 0.97, 0.98, 0.99, 0.995, 0.999 (else 1) that leaves every state feasible (a bound "
                         "binds: the QP over z, eiquadprog)"
                       : "Controller::step with torque limits that never bind (the analytic "
                         "step plus the check of the limits)";
  }
  static ControllerSettings limitSettings(const Workload& w, const VectorXd& bound) {
    ControllerSettings s = settingsFor(w, Cost::Torque);
    s.limits.tau_max = bound;
    s.limits.tau_min = -bound;
    return s;
  }
  const VectorXd& step(const State& st, Clock::time_point& split) override {
    controller.computeRobotTerms(st.q, st.v);
    split = Clock::now();
    controller.stepFromRobotTerms(st.reference);
    const Status status = controller.lastReport().status;
    ++steps;
    if (status == Status::Constrained) ++constrained;
    if (status == Status::Relaxed) ++relaxed;
    qp_iterations += controller.limitReport().qp_iterations;
    return controller.tau();
  }
  void finish() override {
    const double n = steps ? double(steps) : 1.0;
    row.extra["constrained_fraction"] = constrained / n;
    row.extra["relaxed_fraction"] = relaxed / n;
    row.extra["qp_iterations_per_step"] = qp_iterations / n;
  }
  Controller controller;
  long steps = 0, constrained = 0, relaxed = 0, qp_iterations = 0;
};

/// The largest |tau_i| over the workload's states of the controller without limits.
VectorXd largestTorques(const Workload& w) {
  Controller c(*w.system, settingsFor(w, Cost::Torque));
  VectorXd m = VectorXd::Zero(w.system->nu());
  for (const State& st : w.states) m = m.cwiseMax(c.step(st.q, st.v, st.reference).cwiseAbs());
  return m;
}

/// Bounds that bind on some states and leave every state feasible at its a_des (so that the QP
/// over (a, tau, lambda) with a = a_des has a solution to compare with): the smallest fraction
/// f in {0.97, 0.98, 0.99, 0.995, 0.999} (else 1) of the largest |tau_i| at which no state needs the relaxation.
VectorXd bindingBounds(const Workload& w, const VectorXd& largest) {
  for (double f : {0.97, 0.98, 0.99, 0.995, 0.999}) {
    const VectorXd bound = f * largest;
    ControllerSettings s = LimitsMethod::limitSettings(w, bound);
    s.limits.relax = false;
    Controller c(*w.system, s);
    bool feasible = true;
    for (const State& st : w.states)
      if (c.tryStep(st.q, st.v, st.reference) == Status::Infeasible) {
        feasible = false;
        break;
      }
    if (feasible) return bound;
  }
  return largest;  // the unlimited solution itself meets it everywhere
}


/// Every requested method of a workload, passes interleaved; the split route's solve times go into
/// the bimanual_cpp rows (JSON keys decomposed_*: the split route's whole step).
std::vector<Row> runWorkload(const Workload& w, int repeats,
                             const std::function<bool(const std::string&)>& wants) {
  std::vector<std::unique_ptr<Method>> methods;
  std::vector<Row> skipped;
  if (w.whole_body) {  // a floating base on world contacts: the two-grasp methods do not apply
    methods.push_back(std::make_unique<WholeBodyMethod>(w));
    timeInterleaved(w, repeats, methods);
    return {std::move(methods.front()->row)};
  }
  if (wants("pinocchio_terms_cpp")) methods.push_back(std::make_unique<TermsMethod>(w));
  for (Cost cost : {Cost::Torque, Cost::ContactForce}) {
    methods.push_back(std::make_unique<ControllerMethod>(w, cost, Route::Structured));  // reference
    methods.push_back(std::make_unique<SplitMethod>(w, cost, Route::Structured));
    methods.push_back(std::make_unique<ChecksMethod>(w, cost));
    if (wants("bimanual_paper_route_cpp")) {
      methods.push_back(std::make_unique<ControllerMethod>(w, cost, Route::Paper));
      methods.push_back(std::make_unique<SplitMethod>(w, cost, Route::Paper));
    }
    if (wants("kkt_cpp")) methods.push_back(std::make_unique<KktMethod>(w, cost, false));
    if (wants("kkt_reduced_cpp")) methods.push_back(std::make_unique<KktMethod>(w, cost, true));
    if (wants("proxsuite_cpp")) {
#ifdef BIMANUAL_BENCH_HAVE_PROXSUITE
      methods.push_back(std::make_unique<ProxsuiteMethod>(w, cost));
#else
      Row row;
      row.method = "proxsuite_cpp";
      row.cost = cost;
      row.skipped = "ProxSuite headers were not found when the benchmark was built";
      skipped.push_back(row);
#endif
    }
  }
  if (wants("limits_cpp")) {
    const VectorXd largest = largestTorques(w);
    methods.push_back(std::make_unique<LimitsMethod>(w, 1e3 * (largest.array() + 1.0).matrix(),
                                                     false));
    const VectorXd bound = bindingBounds(w, largest);
    methods.push_back(std::make_unique<LimitsMethod>(w, bound, true));
    methods.back()->row.bound = bound;
    methods.back()->row.extra["bound_fraction_of_largest"] = (bound.array() / largest.array()).maxCoeff();
#ifdef BIMANUAL_BENCH_HAVE_PROXSUITE
    if (wants("proxsuite_cpp"))
      methods.push_back(std::make_unique<ProxsuiteMethod>(w, Cost::Torque, &bound));
#endif
  }
  timeInterleaved(w, repeats, methods);
  std::vector<Row> rows;
  for (std::size_t i = 0; i < methods.size(); ++i) {
    Row& row = methods[i]->row;
    if (row.method == "checks") {  // folded into the bimanual_cpp row two before
      Row& api = rows.back();
      const double checks_ns = quantile(row.solve_ns, 0.5);
      api.extra["checks_us"] = checks_ns * 1e-3;
      api.extra["checks_over_step"] = checks_ns / quantile(api.whole_ns, 0.5);
      api.extra["checks_failed"] = double(static_cast<ChecksMethod&>(*methods[i]).failures);
      continue;
    }
    if (row.method == "split") {
      Row& api = rows.back();  // the ControllerMethod just before
      api.solve_ns = row.solve_ns;
      const double solve_ns = quantile(row.solve_ns, 0.5);
      api.extra["solve_gflops"] = api.extra["solve_flops"] / solve_ns;  // flop / ns = GFLOP/s
      api.extra["decomposed_median_us"] = quantile(row.whole_ns, 0.5) * 1e-3;
      api.extra["decomposed_allocations_per_step"] =
          row.steps ? double(row.allocations) / row.steps : 0.0;
      api.extra["decomposed_tau_max_abs_diff"] = (row.tau - api.tau).cwiseAbs().maxCoeff();
      continue;
    }
    rows.push_back(std::move(row));
  }
  for (Row& r : skipped) rows.push_back(std::move(r));
  // The target ratios of the k x k route, from this run's medians.
  const auto median = [&](const std::string& method, Cost cost, bool solve) {
    for (const Row& r : rows)
      if (r.method == method && r.cost == cost && r.skipped.empty())
        return quantile(solve ? r.solve_ns : r.whole_ns, 0.5);
    return std::nan("");
  };
  for (Row& r : rows) {
    if (r.method != "bimanual_cpp" && r.method != "bimanual_paper_route_cpp") continue;
    const double solve = quantile(r.solve_ns, 0.5);
    r.extra["step_over_terms"] =
        quantile(r.whole_ns, 0.5) / median("pinocchio_terms_cpp", Cost::None, false);
    r.extra["proxsuite_solve_over_solve"] = median("proxsuite_cpp", r.cost, true) / solve;
    r.extra["kkt_solve_over_solve"] = median("kkt_cpp", r.cost, true) / solve;
    r.extra["kkt_reduced_solve_over_solve"] = median("kkt_reduced_cpp", r.cost, true) / solve;
  }
  return rows;
}

// --- JSON ---------------------------------------------------------------------------------------

std::string jsonString(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (c == '\n') {
      out += "\\n";
    } else {
      out += c;
    }
  }
  return out + "\"";
}

std::string jsonNumber(double x) {
  if (!std::isfinite(x)) return "null";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

void writeRow(std::ostream& o, const Row& row, const Row* reference) {
  o << "{\"method\": " << jsonString(row.method) << ", \"cost\": "
    << (row.cost == Cost::None ? std::string("null") : jsonString(costName(row.cost)));
  if (!row.skipped.empty()) {
    o << ", \"skipped\": " << jsonString(row.skipped) << "}";
    return;
  }
  const bool has_solve = row.has_solve;
  if (!row.route.empty()) o << ", \"route\": " << jsonString(row.route);
  o << ", \"median_us\": " << jsonNumber(quantile(row.whole_ns, 0.5) * 1e-3)
    << ", \"p10_us\": " << jsonNumber(quantile(row.whole_ns, 0.1) * 1e-3)
    << ", \"p90_us\": " << jsonNumber(quantile(row.whole_ns, 0.9) * 1e-3) << ", \"solve_us\": "
    << (has_solve ? jsonNumber(quantile(row.solve_ns, 0.5) * 1e-3) : std::string("null"))
    << ", \"solve_p10_us\": "
    << (has_solve ? jsonNumber(quantile(row.solve_ns, 0.1) * 1e-3) : std::string("null"))
    << ", \"solve_p90_us\": "
    << (has_solve ? jsonNumber(quantile(row.solve_ns, 0.9) * 1e-3) : std::string("null"))
    << ", \"samples\": " << row.whole_ns.size() << ", \"allocations\": " << row.allocations
    << ", \"steps\": " << row.steps;
  if (reference && row.has_tau && reference->tau.size() == row.tau.size()) {
    double abs_diff = 0, rel_diff = 0;
    for (int i = 0; i < row.tau.rows(); ++i) {
      const double d = (row.tau.row(i) - reference->tau.row(i)).cwiseAbs().maxCoeff();
      const double scale = std::max(1.0, reference->tau.row(i).cwiseAbs().maxCoeff());
      abs_diff = std::max(abs_diff, d);
      rel_diff = std::max(rel_diff, d / scale);
    }
    o << ", \"tau_max_abs_diff\": " << jsonNumber(abs_diff)
      << ", \"tau_max_scaled_diff\": " << jsonNumber(rel_diff);
  }
  for (const auto& [key, value] : row.extra) o << ", " << jsonString(key) << ": " << jsonNumber(value);
  o << ", \"note\": " << jsonString(row.note) << "}";
}

void writeTau(const std::string& path, const MatrixXd& tau) {
  std::ofstream o(path);
  o.precision(17);
  for (int i = 0; i < tau.rows(); ++i) {
    for (int j = 0; j < tau.cols(); ++j) o << (j ? " " : "") << tau(i, j);
    o << "\n";
  }
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, sep))
    if (!item.empty()) out.push_back(item);
  return out;
}

int usage(const char* argv0) {
  std::cerr << "usage: " << argv0
            << " --workload FILE [--workload FILE ...] --out FILE.json [--tau-dir DIR] "
               "[--repeats N] [--methods pinocchio_terms_cpp,bimanual_cpp,"
               "bimanual_paper_route_cpp,kkt_cpp,kkt_reduced_cpp,proxsuite_cpp]\n";
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> workload_paths;
  std::string out_path, tau_dir;
  int repeats = 10;
  std::vector<std::string> methods = {"pinocchio_terms_cpp", "bimanual_cpp",
                                      "bimanual_paper_route_cpp", "kkt_cpp", "kkt_reduced_cpp",
                                      "proxsuite_cpp", "limits_cpp"};
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 >= argc) return usage(argv[0]);
    if (a == "--workload") workload_paths.push_back(argv[++i]);
    else if (a == "--out") out_path = argv[++i];
    else if (a == "--tau-dir") tau_dir = argv[++i];
    else if (a == "--repeats") repeats = std::max(1, std::atoi(argv[++i]));
    else if (a == "--methods") methods = split(argv[++i], ',');
    else return usage(argv[0]);
  }
  if (workload_paths.empty() || out_path.empty()) return usage(argv[0]);
  const auto wants = [&](const std::string& m) {
    return std::find(methods.begin(), methods.end(), m) != methods.end();
  };

  std::ostringstream o;
  o << "{\"compiler\": " << jsonString(BIMANUAL_BENCH_COMPILER)
    << ", \"build_type\": " << jsonString(BIMANUAL_BENCH_BUILD_TYPE)
    << ", \"pinocchio\": " << jsonString(PINOCCHIO_VERSION) << ", \"eigen\": \""
    << EIGEN_WORLD_VERSION << "." << EIGEN_MAJOR_VERSION << "." << EIGEN_MINOR_VERSION << "\""
#ifdef BIMANUAL_BENCH_HAVE_PROXSUITE
    << ", \"proxsuite\": " << jsonString(PROXSUITE_VERSION)
#else
    << ", \"proxsuite\": null"
#endif
    << ", \"repeats\": " << repeats << ", \"workloads\": [";
  try {
    for (std::size_t wi = 0; wi < workload_paths.size(); ++wi) {
      const Workload w = readWorkload(workload_paths[wi]);
      std::vector<Row> rows = runWorkload(w, repeats, wants);
      std::map<Cost, std::size_t> ours;  // the reference of each cost: our step
      for (std::size_t ri = 0; ri < rows.size(); ++ri)
        if (rows[ri].method == "bimanual_cpp" || rows[ri].method == "bimanual_whole_body_cpp")
          ours[rows[ri].cost] = ri;
      if (!tau_dir.empty()) {
        for (const auto& [cost, ri] : ours)
          writeTau(tau_dir + "/" + w.name + "_" + costName(cost) + ".txt", rows[ri].tau);
        for (const Row& row : rows)  // the bounds that bind, for the same limits in TSID
          if (row.method == "limits_binding_cpp")
            writeTau(tau_dir + "/" + w.name + "_limits_bound.txt", row.bound.transpose());
      }
      o << (wi ? ", " : "") << "{\"name\": " << jsonString(w.name)
        << ", \"n\": " << w.system->nv() << ", \"k\": " << w.system->k()
        << ", \"nu\": " << w.system->nu() << ", \"states\": " << w.states.size()
        << ", \"rows\": [";
      for (std::size_t ri = 0; ri < rows.size(); ++ri) {
        const Row& row = rows[ri];
        // the limits rows that bind are compared with the QP of the same limits, not with the
        // unlimited step
        const Row* reference =
            row.cost == Cost::None || !ours.count(row.cost) ? nullptr : &rows[ours[row.cost]];
        if (row.method == "limits_binding_cpp")
          for (const Row& other : rows)
            if (other.method == "proxsuite_limits_cpp") reference = &other;
        if (row.method == "proxsuite_limits_cpp")
          for (const Row& other : rows)
            if (other.method == "limits_binding_cpp") reference = &other;
        o << (ri ? ", " : "");
        writeRow(o, row, reference);
      }
      o << "]}";
      std::cerr << "bimanual_bench: " << w.name << " (n = " << w.system->nv() << ") done\n";
    }
  } catch (const std::exception& e) {
    std::cerr << "bimanual_bench: " << e.what() << "\n";
    return 1;
  }
  o << "]}\n";
  std::ofstream out(out_path);
  out << o.str();
  return out ? 0 : 1;
}
