// bimanual_terms_bench: the cost of the arms' Pinocchio terms of [Shahbazi] eq. (1) (M, h, the
// hand Jacobians, Jdot v, the hand velocities and placements) by each sequence of Pinocchio
// algorithms that computes them (issue 10, item 3), and which one the library uses.
//
//   bimanual_terms_bench [--robots DIR] [--systems planar,baxter,talos] [--states N]
//                        [--repeats N] [--json FILE]
//
// DIR is example-robot-data's `robots` folder (Python: bimanual.example_robot_data_dir()); without
// it the Baxter and TALOS rows are skipped. Every alternative is the library's own code path:
// bimanual::computeRobotTerms(system, terms, q, v, algorithm) for each bimanual::TermsAlgorithm,
// the default one being what Controller::step runs.
//
// Systems: the paper's planar system (n = 6, k = 3), Baxter's two arms (n = 14, k = 6; head and
// fingers locked, grasp frames right_gripper / left_gripper) and TALOS's torso and arms (n = 16,
// k = 6; legs, head and grippers locked, grasp frames the gripper base links), as the tests and
// `bimanual bench` build them. States: N seeded configurations around the holding posture
// (+- 0.3 rad) with velocities U(-1, 1) rad/s; the terms do not need a closed chain.
//
// Timing: each call on its own (steady_clock), `repeats` passes through the states; in each pass
// every algorithm makes one pass in turn, the order rotating from pass to pass, so that a
// changing machine load is spread over all of them. Each algorithm has its own RobotTerms (its
// own pinocchio::Data), warmed up by one untimed pass. Heap allocations are counted around the
// calls (tests/cpp/alloc_counter.cpp). Each algorithm's terms are compared with those of
// JointJacobians (the former route) on every state: max_scaled_diff is the largest
// |difference| / max(1, |reference|) over M, h, J, Jdot v, hand velocities and placements.
#include <bimanual/bimanual.hpp>

#include <pinocchio/config.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "alloc_counter.hpp"

namespace {

using namespace bimanual;
using Clock = std::chrono::steady_clock;
using Eigen::VectorXd;

// --- systems ------------------------------------------------------------------------------------

struct Bench {
  std::string name;
  std::unique_ptr<SystemModel> system;
  VectorXd q_nominal;   ///< (nq) holding posture
  std::string skipped;  ///< why the system was not timed (empty: timed)
};

VectorXd byJointName(const SystemModel& s,
                     const std::vector<std::pair<std::string, double>>& posture) {
  const std::vector<std::string> names = s.jointNames();
  VectorXd q = s.neutralConfiguration();
  if (static_cast<int>(names.size()) != q.size())
    throw std::runtime_error("joint names do not match the configuration vector");
  for (const auto& [name, value] : posture) {
    const auto it = std::find(names.begin(), names.end(), name);
    if (it == names.end()) throw std::runtime_error("no joint named " + name);
    q[it - names.begin()] = value;
  }
  return q;
}

Bench planar() {
  Bench b{"planar", std::make_unique<SystemModel>(paperPlanarSystem()), VectorXd(), ""};
  b.q_nominal = b.system->referenceConfiguration();
  return b;
}

/// Baxter as tests/cpp/test_helpers.cpp and python/bimanual/systems.py build it.
Bench baxter(const std::filesystem::path& robots) {
  const std::filesystem::path urdf = robots / "baxter_description" / "urdf" / "baxter.urdf";
  Bench b{"baxter", nullptr, VectorXd(), ""};
  if (!std::filesystem::is_regular_file(urdf)) {
    b.skipped = robots.empty() ? "no --robots folder" : "no " + urdf.string();
    return b;
  }
  const std::vector<std::string> locked{"head_pan", "l_gripper_l_finger_joint",
                                        "l_gripper_r_finger_joint", "r_gripper_l_finger_joint",
                                        "r_gripper_r_finger_joint"};
  b.system = std::make_unique<SystemModel>(SystemModel::fromUrdfFile(
      urdf.string(), "right_gripper", "left_gripper", TaskSpace::Spatial, ObjectModel{}, locked));
  b.q_nominal = byJointName(
      *b.system, {{"right_s0", 0.55},  {"right_s1", -0.55}, {"right_e0", 0.35},
                  {"right_e1", 1.25},  {"right_w0", -0.25}, {"right_w1", 0.85},
                  {"right_w2", 0.15},  {"left_s0", -0.55},  {"left_s1", -0.55},
                  {"left_e0", -0.35},  {"left_e1", 1.25},   {"left_w0", 0.25},
                  {"left_w1", 0.85},   {"left_w2", -0.15}});
  return b;
}

/// TALOS as python/bimanual/bench/workloads.py builds it (talos_box_system, TALOS_Q_HOLD).
Bench talos(const std::filesystem::path& robots) {
  const std::filesystem::path urdf = robots / "talos_data" / "robots" / "talos_reduced.urdf";
  Bench b{"talos", nullptr, VectorXd(), ""};
  if (!std::filesystem::is_regular_file(urdf)) {
    b.skipped = robots.empty() ? "no --robots folder" : "no " + urdf.string();
    return b;
  }
  std::vector<std::string> locked;
  for (const char* side : {"left", "right"})
    for (int i = 1; i <= 6; ++i)
      locked.push_back("leg_" + std::string(side) + "_" + std::to_string(i) + "_joint");
  for (const char* j :
       {"head_1_joint", "head_2_joint", "gripper_left_joint", "gripper_right_joint"})
    locked.push_back(j);
  b.system = std::make_unique<SystemModel>(
      SystemModel::fromUrdfFile(urdf.string(), "gripper_right_base_link", "gripper_left_base_link",
                                TaskSpace::Spatial, ObjectModel{}, locked));
  b.q_nominal.resize(16);
  b.q_nominal << 0.0, 0.1, -0.2, 0.25, 0.2, -1.6, 0.3, -0.2, 0.1, 0.2, -0.25, -0.2, -1.6, -0.3,
      -0.2, -0.1;  // torso (2), left arm (7), right arm (7) [rad]
  if (b.system->nq() != b.q_nominal.size())
    throw std::runtime_error("talos: expected nq = 16, got " + std::to_string(b.system->nq()));
  return b;
}

struct State {
  VectorXd q, v;
};

std::vector<State> states(const Bench& b, int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<State> out(n);
  for (State& s : out) {
    s.q = b.q_nominal;
    s.v.resize(b.system->nv());
    for (Eigen::Index i = 0; i < s.q.size(); ++i) s.q[i] += 0.3 * u(rng);
    for (Eigen::Index i = 0; i < s.v.size(); ++i) s.v[i] = u(rng);
  }
  return out;
}

// --- timing -------------------------------------------------------------------------------------

struct Row {
  TermsAlgorithm algorithm;
  std::unique_ptr<RobotTerms> terms;
  std::vector<double> ns;
  long allocations = 0;
  double max_scaled_diff = 0;
};

double quantile(std::vector<double> x, double p) {
  if (x.empty()) return std::nan("");
  std::sort(x.begin(), x.end());
  const double pos = p * (x.size() - 1);
  const std::size_t i = static_cast<std::size_t>(pos);
  const double f = pos - i;
  return i + 1 < x.size() ? x[i] * (1 - f) + x[i + 1] * f : x[i];
}

double scaledDiff(const Eigen::Ref<const Eigen::MatrixXd>& a,
                  const Eigen::Ref<const Eigen::MatrixXd>& reference) {
  const double d = (a - reference).cwiseAbs().maxCoeff();
  return std::isnan(d) ? INFINITY : d / std::max(1.0, reference.cwiseAbs().maxCoeff());
}

/// Largest scaled difference over every output of two RobotTerms.
double termsDiff(const RobotTerms& a, const RobotTerms& r) {
  return std::max({scaledDiff(a.M, r.M), scaledDiff(a.h, r.h), scaledDiff(a.J, r.J),
                   scaledDiff(a.Jdot_a_v, r.Jdot_a_v), scaledDiff(a.Jdot_b_v, r.Jdot_b_v),
                   scaledDiff(a.v_a, r.v_a), scaledDiff(a.v_b, r.v_b), scaledDiff(a.p_a, r.p_a),
                   scaledDiff(a.p_b, r.p_b), scaledDiff(a.R_a, r.R_a), scaledDiff(a.R_b, r.R_b)});
}

std::vector<Row> run(const Bench& b, const std::vector<State>& xs, int repeats) {
  const SystemModel& s = *b.system;
  std::vector<Row> rows;
  for (TermsAlgorithm algorithm : kTermsAlgorithms) {
    Row row{algorithm, std::make_unique<RobotTerms>(s), {}, 0, 0};
    row.ns.reserve(static_cast<std::size_t>(repeats) * xs.size());
    rows.push_back(std::move(row));
  }
  for (Row& row : rows)  // warm-up
    for (const State& x : xs) computeRobotTerms(s, *row.terms, x.q, x.v, row.algorithm);
  const std::size_t m = rows.size();
  alloc_counter::start();
  for (int r = 0; r < repeats; ++r) {
    for (std::size_t j = 0; j < m; ++j) {
      Row& row = rows[(j + r) % m];
      for (const State& x : xs) {
        const long a0 = alloc_counter::allocations();
        const Clock::time_point t0 = Clock::now();
        computeRobotTerms(s, *row.terms, x.q, x.v, row.algorithm);
        const Clock::time_point t1 = Clock::now();
        row.allocations += alloc_counter::allocations() - a0;
        row.ns.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count());
      }
    }
  }
  alloc_counter::stop();
  // Exactness: every algorithm against JointJacobians, state by state (untimed).
  RobotTerms reference(s);
  for (const State& x : xs) {
    computeRobotTerms(s, reference, x.q, x.v, TermsAlgorithm::JointJacobians);
    for (Row& row : rows) {
      computeRobotTerms(s, *row.terms, x.q, x.v, row.algorithm);
      row.max_scaled_diff = std::max(row.max_scaled_diff, termsDiff(*row.terms, reference));
    }
  }
  return rows;
}

// --- output -------------------------------------------------------------------------------------

std::string jsonNumber(double x) {
  if (!std::isfinite(x)) return "null";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

std::string jsonString(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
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
            << " [--robots DIR] [--systems planar,baxter,talos] [--states N] [--repeats N]"
               " [--json FILE]\n"
               "  DIR: example-robot-data's robots folder (for baxter and talos)\n";
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::filesystem::path robots;
  std::vector<std::string> systems{"planar", "baxter", "talos"};
  int n_states = 100, repeats = 50;
  std::string json_path;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      usage(argv[0]);
      return 0;
    }
    if (i + 1 >= argc) return usage(argv[0]);
    if (a == "--robots") robots = argv[++i];
    else if (a == "--systems") systems = split(argv[++i], ',');
    else if (a == "--states") n_states = std::max(1, std::atoi(argv[++i]));
    else if (a == "--repeats") repeats = std::max(1, std::atoi(argv[++i]));
    else if (a == "--json") json_path = argv[++i];
    else return usage(argv[0]);
  }
  for (const std::string& name : systems)
    if (name != "planar" && name != "baxter" && name != "talos") {
      std::cerr << "bimanual_terms_bench: --systems: expected planar, baxter or talos, got '"
                << name << "'\n";
      return 2;
    }
  const std::string used = termsAlgorithmName(kDefaultTermsAlgorithm);

  std::ostringstream js;
  js << "{\"program\": \"bimanual_terms_bench\", \"compiler\": "
     << jsonString(BIMANUAL_BENCH_COMPILER)
     << ", \"build_type\": " << jsonString(BIMANUAL_BENCH_BUILD_TYPE)
     << ", \"pinocchio\": " << jsonString(PINOCCHIO_VERSION) << ", \"eigen\": \""
     << EIGEN_WORLD_VERSION << "." << EIGEN_MAJOR_VERSION << "." << EIGEN_MINOR_VERSION << "\""
     << ", \"states\": " << n_states << ", \"repeats\": " << repeats
     << ", \"reference\": \"joint_jacobians\", \"used\": " << jsonString(used)
     << ", \"systems\": [";
  std::printf("Pinocchio terms of eq. (1) (M, h, J, Jdot v, hand velocities and placements), "
              "Pinocchio %s; %d states x %d repeats per row\n",
              PINOCCHIO_VERSION, n_states, repeats);
  std::printf("%-7s %3s %2s  %-16s %10s %8s %13s %9s %7s  %s\n", "system", "n", "k", "algorithm",
              "median_us", "p90_us", "speedup_vs_ref", "max_diff", "allocs", "used");
  try {
    for (std::size_t si = 0; si < systems.size(); ++si) {
      const std::string& name = systems[si];
      Bench b = name == "planar" ? planar() : name == "baxter" ? baxter(robots) : talos(robots);
      js << (si ? ", " : "") << "{\"name\": " << jsonString(b.name);
      if (!b.skipped.empty()) {
        std::printf("%-7s skipped: %s\n", b.name.c_str(), b.skipped.c_str());
        js << ", \"skipped\": " << jsonString(b.skipped) << "}";
        continue;
      }
      const SystemModel& s = *b.system;
      const std::vector<Row> rows = run(b, states(b, n_states, 20240607u + si), repeats);
      const double ref_median = quantile(rows.front().ns, 0.5);
      std::size_t fastest = 0;
      for (std::size_t i = 0; i < rows.size(); ++i)
        if (quantile(rows[i].ns, 0.5) < quantile(rows[fastest].ns, 0.5)) fastest = i;
      js << ", \"n\": " << s.nv() << ", \"k\": " << s.k()
         << ", \"fastest\": " << jsonString(termsAlgorithmName(rows[fastest].algorithm))
         << ", \"rows\": [";
      for (std::size_t i = 0; i < rows.size(); ++i) {
        const Row& row = rows[i];
        const std::string alg = termsAlgorithmName(row.algorithm);
        const double median = quantile(row.ns, 0.5), p90 = quantile(row.ns, 0.9);
        const bool is_used = row.algorithm == kDefaultTermsAlgorithm;
        std::printf("%-7s %3d %2d  %-16s %10.3f %8.3f %12.2fx %9.1e %7ld  %s\n", b.name.c_str(),
                    s.nv(), s.k(), alg.c_str(), median * 1e-3, p90 * 1e-3, ref_median / median,
                    row.max_scaled_diff, row.allocations, is_used ? "<- library" : "");
        js << (i ? ", " : "") << "{\"algorithm\": " << jsonString(alg)
           << ", \"median_us\": " << jsonNumber(median * 1e-3)
           << ", \"p10_us\": " << jsonNumber(quantile(row.ns, 0.1) * 1e-3)
           << ", \"p90_us\": " << jsonNumber(p90 * 1e-3)
           << ", \"speedup_vs_reference\": " << jsonNumber(ref_median / median)
           << ", \"samples\": " << row.ns.size() << ", \"allocations\": " << row.allocations
           << ", \"max_scaled_diff\": " << jsonNumber(row.max_scaled_diff)
           << ", \"used\": " << (is_used ? "true" : "false") << "}";
      }
      js << "]}";
      std::printf("%-7s fastest %s, library %s\n", b.name.c_str(),
                  termsAlgorithmName(rows[fastest].algorithm), used.c_str());
    }
  } catch (const std::exception& e) {
    std::cerr << "bimanual_terms_bench: " << e.what() << "\n";
    return 1;
  }
  js << "]}\n";
  if (!json_path.empty()) {
    std::ofstream out(json_path);
    out << js.str();
    if (!out) {
      std::cerr << "bimanual_terms_bench: cannot write " << json_path << "\n";
      return 1;
    }
  }
  return 0;
}
