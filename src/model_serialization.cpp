// Exchange of pinocchio::Model with Pinocchio's Python package through its Boost text archive
// (`model.saveToString()` / `model.loadFromString(s)` in Python). The only translation unit that
// includes Pinocchio's serialization headers.
//
// A corrupted archive (one number changed, e.g. nq 6 -> 5) can make Boost's deserialisation
// abort (`malloc(): invalid size`) or hang, or build a model whose sizes disagree and that crashes
// the first algorithm run on it. Worse, Pinocchio's loader itself indexes with the archive's
// numbers once it has read them (it rebuilds each joint's sparsity pattern from supports, nvs and
// idx_vs), so an index edited out of range writes outside a buffer *during* the read, before any
// check can run: the heap of the reading process is corrupt even when the read returns and the
// model checks then refuse the model. No check in this process can undo that, so on POSIX the
// archive is first read in a forked child process, which also runs the model checks, the
// algorithms of a step once (CRBA, RNEA, joint Jacobians) and the controller's section-II terms
// at the neutral configuration. The child's verdict comes back through a pipe: a child that
// refused the model sends its exception (kind and message), which this process throws without
// ever reading the archive; a child that dies by a signal, exits abnormally or runs longer than
// kProbeSeconds means a corrupted archive, reported as a ModelFileError. Only an archive the child
// read, checked and exercised cleanly is deserialised here, and the model is checked again
// (validateRobotModel) before use.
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
#include <cerrno>
#include <csignal>
#include <cstring>
#include <ctime>
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>
#define BIMANUAL_PROBE_ARCHIVE 1
#endif

#include <string>

namespace bimanual {

namespace {

const char* kArchiveExpected =
    "robot: expected a pinocchio.Model text archive (model.saveToString()), could not read it: ";

/// Reads the archive, checks the model, runs a step's algorithms once, builds the system and then
/// runs the controller's section-II terms with the given frames and object: what the child does.
/// Throws what this process would throw when building the system; a controller that refuses
/// the reference configuration (e.g. singular there) is not the archive's fault and is left to
/// the caller's first step.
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
  try {
    Controller controller(system);
    controller.computeTerms(system.referenceConfiguration(), Eigen::VectorXd::Zero(system.nv()));
  } catch (const InvalidArgument&) {
  } catch (const SingularConfiguration&) {
  }
}

#ifdef BIMANUAL_PROBE_ARCHIVE
/// Longest time the child may take to read and exercise an archive [s]: a robot of a few hundred
/// joints takes milliseconds; far longer means a corrupted size that makes the reader loop.
constexpr double kProbeSeconds = 10.0;

/// Longest message the child sends back [bytes]; a model check's message is a few hundred.
constexpr std::size_t kProbeMessageMax = 8192;

/// What the child found: the kind of exception it caught (its first byte on the pipe).
enum class ProbeVerdict : char {
  Clean = 'o',
  InvalidArgument = 'a',
  UnknownFrame = 'f',
  ModelFile = 'm',
  Singular = 's',
  Other = 'x',
};

/// Writes all of `text` to `fd` (the child's end of the pipe), ignoring failures: the parent
/// treats a missing verdict as a corrupted archive.
void writeAll(int fd, const char* text, std::size_t size) {
  while (size > 0) {
    const ssize_t n = write(fd, text, size);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return;
    text += n;
    size -= static_cast<std::size_t>(n);
  }
}

/// The child's side: read and exercise the archive, send the verdict, exit without running any
/// destructor or atexit handler of the caller's process.
[[noreturn]] void runProbeChild(int fd, const std::string& archive, const std::string& frame_a,
                                const std::string& frame_b, TaskSpace space,
                                const ObjectModel& object) {
  // The default action for the signals of a crash: a handler inherited from the caller (e.g.
  // Python's faulthandler) would print its report for a crash that is expected here and
  // reported by the parent as an error.
  for (int sig : {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT}) std::signal(sig, SIG_DFL);
  ProbeVerdict verdict = ProbeVerdict::Clean;
  std::string message;
  try {
    readAndExercise(archive, frame_a, frame_b, space, object);
  } catch (const UnknownFrame& e) {
    verdict = ProbeVerdict::UnknownFrame, message = e.what();
  } catch (const ModelFileError& e) {
    verdict = ProbeVerdict::ModelFile, message = e.what();
  } catch (const InvalidArgument& e) {
    verdict = ProbeVerdict::InvalidArgument, message = e.what();
  } catch (const SingularConfiguration& e) {
    verdict = ProbeVerdict::Singular, message = e.what();
  } catch (const std::exception& e) {
    verdict = ProbeVerdict::Other, message = e.what();
  } catch (...) {
    verdict = ProbeVerdict::Other, message = "an unknown exception";
  }
  if (message.size() > kProbeMessageMax) message.resize(kProbeMessageMax);
  const char kind = static_cast<char>(verdict);
  writeAll(fd, &kind, 1);
  writeAll(fd, message.data(), message.size());
  close(fd);
  _exit(0);
}

/// Reads what is available on the non-blocking `fd` into `out` (up to a bound); false at the
/// end of the stream.
bool drain(int fd, std::string& out) {
  char buffer[4096];
  for (;;) {
    const ssize_t n = read(fd, buffer, sizeof buffer);
    if (n > 0) {
      if (out.size() < kProbeMessageMax + 1)
        out.append(buffer, static_cast<std::size_t>(n));
      continue;
    }
    if (n == 0) return false;
    if (errno == EINTR) continue;
    return true;  // EAGAIN: nothing more for now
  }
}

/// The outcome of the probe.
struct ProbeResult {
  bool forked = false;   ///< false: no child could be started; rely on the checks here
  std::string crash;     ///< non-empty: the child crashed, hung or said nothing
  ProbeVerdict verdict = ProbeVerdict::Clean;
  std::string message;   ///< the child's exception message, if it refused the model
};

/// Reads and exercises the archive in a child process and reports what happened there.
ProbeResult probeInChild(const std::string& archive, const std::string& frame_a,
                         const std::string& frame_b, TaskSpace space, const ObjectModel& object) {
  ProbeResult result;
  int fds[2];
  if (pipe(fds) != 0) return result;
  for (int fd : fds) fcntl(fd, F_SETFD, fcntl(fd, F_GETFD) | FD_CLOEXEC);  // not into exec'd programs
  const pid_t pid = fork();
  if (pid < 0) {
    close(fds[0]);
    close(fds[1]);
    return result;  // cannot fork: rely on the checks in this process
  }
  if (pid == 0) {
    close(fds[0]);
    runProbeChild(fds[1], archive, frame_a, frame_b, space, object);
  }
  result.forked = true;
  close(fds[1]);
  fcntl(fds[0], F_SETFL, fcntl(fds[0], F_GETFL) | O_NONBLOCK);
  std::string received;
  timespec start{};
  clock_gettime(CLOCK_MONOTONIC, &start);
  // The pipe reaches its end when the child exits (by a signal too): wait for that, bounded.
  while (drain(fds[0], received)) {
    timespec now{};
    clock_gettime(CLOCK_MONOTONIC, &now);
    if (static_cast<double>(now.tv_sec - start.tv_sec) +
            1e-9 * static_cast<double>(now.tv_nsec - start.tv_nsec) > kProbeSeconds) {
      kill(pid, SIGKILL);
      waitpid(pid, nullptr, 0);
      close(fds[0]);
      result.crash = "reading it did not finish within " + std::to_string(int(kProbeSeconds)) +
                     " s (a corrupted size?)";
      return result;
    }
    const timespec pause{0, 200000};  // 0.2 ms
    nanosleep(&pause, nullptr);
  }
  close(fds[0]);
  int status = 0;
  // -1 if the caller ignores SIGCHLD (no status is kept); the verdict on the pipe still counts
  if (waitpid(pid, &status, 0) != pid) status = 0;
  if (WIFSIGNALED(status)) {
    result.crash = std::string("reading it crashed a probe process (signal ") +
                   std::to_string(WTERMSIG(status)) + ", " + strsignal(WTERMSIG(status)) +
                   "): a corrupted or truncated archive";
  } else if (WIFEXITED(status) && WEXITSTATUS(status) != 0) {
    result.crash = "reading it ended a probe process with exit status " +
                   std::to_string(WEXITSTATUS(status)) + ": a corrupted archive";
  } else if (received.empty()) {
    result.crash = "a probe process that read it ended without a verdict: a corrupted archive";
  } else {
    result.verdict = static_cast<ProbeVerdict>(received[0]);
    result.message = received.substr(1);
  }
  return result;
}

/// Throws the exception the child caught, with its message.
[[noreturn]] void rethrowVerdict(const ProbeResult& probe) {
  switch (probe.verdict) {
    case ProbeVerdict::UnknownFrame: throw UnknownFrame(probe.message);
    case ProbeVerdict::InvalidArgument: throw InvalidArgument(probe.message);
    case ProbeVerdict::Singular: throw SingularConfiguration(probe.message);
    case ProbeVerdict::ModelFile: throw ModelFileError(probe.message);
    default: throw ModelFileError(std::string(kArchiveExpected) + probe.message);
  }
}
#endif

}  // namespace

SystemModel SystemModel::fromSerializedRobot(const std::string& archive,
                                             const std::string& frame_a,
                                             const std::string& frame_b, TaskSpace space,
                                             const ObjectModel& object) {
  if (archive.empty()) throw ModelFileError(std::string(kArchiveExpected) + "got an empty text");
#ifdef BIMANUAL_PROBE_ARCHIVE
  const ProbeResult probe = probeInChild(archive, frame_a, frame_b, space, object);
  if (!probe.crash.empty()) throw ModelFileError(kArchiveExpected + probe.crash);
  if (probe.forked && probe.verdict != ProbeVerdict::Clean) rethrowVerdict(probe);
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
