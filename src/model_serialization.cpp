// Exchange of pinocchio::Model with Pinocchio's Python package through its Boost text archive
// (`model.saveToString()` / `model.loadFromString(s)` in Python). The only translation unit that
// includes Pinocchio's serialization headers.
//
// A corrupted archive (one number changed, e.g. nq 6 -> 5) can make Boost's deserialisation
// abort (`malloc(): invalid size`) or hang, or build a model whose sizes disagree and that crashes
// the first algorithm run on it. No check in this process can catch an abort inside the
// deserialisation itself, so on POSIX the archive is first read in a forked child process, which
// also runs the model checks, the algorithms of a step once (CRBA, RNEA, joint Jacobians) and
// the controller's section-II terms at the neutral configuration; a child that dies by a signal, exits abnormally or runs longer than
// kProbeSeconds means a corrupted archive, reported as a ModelFileError. Only then does this
// process deserialise, and the model is checked again (validateRobotModel) before use.
// Cost: one fork and one extra deserialisation per construction from an archive (about a
// millisecond for a small robot plus the fork of the caller's address space, a few ms for a large
// Python process); never in a control step.
#include "bimanual/controller.hpp"
#include "bimanual/errors.hpp"
#include "bimanual/system_model.hpp"
#include "bimanual/validation.hpp"

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>

#if defined(__unix__) || defined(__APPLE__)
#include <csignal>
#include <cstring>
#include <ctime>
#include <sys/wait.h>
#include <unistd.h>
#define BIMANUAL_PROBE_ARCHIVE 1
#endif

#include <string>

namespace bimanual {

namespace {

const char* kArchiveExpected =
    "robot: expected a pinocchio.Model text archive (model.saveToString()), could not read it: ";

/// Reads the archive, checks the model, runs a step's algorithms once and then the controller's
/// section-II terms with the given frames and object: what the child does.
void readAndExercise(const std::string& archive, const std::string& frame_a,
                     const std::string& frame_b, TaskSpace space, const ObjectModel& object) {
  pinocchio::Model model;
  model.loadFromString(archive);
  validateRobotModel(model, "robot");
  pinocchio::Data data(model);
  const Eigen::VectorXd q = pinocchio::neutral(model);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(model.nv);
  pinocchio::crba(model, data, q);
  pinocchio::rnea(model, data, q, zero, zero);
  pinocchio::computeJointJacobians(model, data, q);
  pinocchio::updateFramePlacements(model, data);
  const SystemModel system(model, frame_a, frame_b, space, object);
  Controller controller(system);
  controller.computeTerms(system.referenceConfiguration(), Eigen::VectorXd::Zero(system.nv()));
}

#ifdef BIMANUAL_PROBE_ARCHIVE
/// Longest time the child may take to read and exercise an archive [s]: a robot of a few hundred
/// joints takes milliseconds; far longer means a corrupted size that makes the reader loop.
constexpr double kProbeSeconds = 10.0;

/// Empty if the archive can be read in a child process without a crash, else why not.
std::string probeInChild(const std::string& archive, const std::string& frame_a,
                         const std::string& frame_b, TaskSpace space, const ObjectModel& object) {
  const pid_t pid = fork();
  if (pid < 0) return "";  // cannot fork: rely on the checks in this process
  if (pid == 0) {
    // The default action for the signals of a crash: a handler inherited from the caller (e.g.
    // Python's faulthandler) would print its report for a crash that is expected here and
    // reported by the parent as an error.
    for (int sig : {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT}) std::signal(sig, SIG_DFL);
    int code = 0;
    try {
      readAndExercise(archive, frame_a, frame_b, space, object);
    } catch (...) {
      code = 3;  // a clean exception: this process will throw it with its message
    }
    _exit(code);
  }
  timespec start{};
  clock_gettime(CLOCK_MONOTONIC, &start);
  int status = 0;
  for (;;) {
    const pid_t done = waitpid(pid, &status, WNOHANG);
    if (done == pid) break;
    if (done < 0) return "";  // e.g. SIGCHLD ignored by the caller: nothing to learn
    timespec now{};
    clock_gettime(CLOCK_MONOTONIC, &now);
    if (static_cast<double>(now.tv_sec - start.tv_sec) +
            1e-9 * static_cast<double>(now.tv_nsec - start.tv_nsec) > kProbeSeconds) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      return "reading it did not finish within " + std::to_string(int(kProbeSeconds)) +
             " s (a corrupted size?)";
    }
    const timespec pause{0, 200000};  // 0.2 ms
    nanosleep(&pause, nullptr);
  }
  if (WIFSIGNALED(status))
    return std::string("reading it crashed a probe process (signal ") +
           std::to_string(WTERMSIG(status)) + ", " + strsignal(WTERMSIG(status)) +
           "): a corrupted or truncated archive";
  if (WIFEXITED(status) && WEXITSTATUS(status) != 0 && WEXITSTATUS(status) != 3)
    return "reading it ended a probe process with exit status " +
           std::to_string(WEXITSTATUS(status)) + ": a corrupted archive";
  return "";
}
#endif

}  // namespace

SystemModel SystemModel::fromSerializedRobot(const std::string& archive,
                                             const std::string& frame_a,
                                             const std::string& frame_b, TaskSpace space,
                                             const ObjectModel& object) {
  if (archive.empty()) throw ModelFileError(std::string(kArchiveExpected) + "got an empty text");
#ifdef BIMANUAL_PROBE_ARCHIVE
  const std::string crash = probeInChild(archive, frame_a, frame_b, space, object);
  if (!crash.empty()) throw ModelFileError(kArchiveExpected + crash);
#endif
  pinocchio::Model robot;
  try {
    robot.loadFromString(archive);
  } catch (const std::exception& e) {
    throw ModelFileError(kArchiveExpected + std::string(e.what()));
  }
  return SystemModel(robot, frame_a, frame_b, space, object);
}

std::string SystemModel::serializedRobot() const { return robot_->saveToString(); }

}  // namespace bimanual
