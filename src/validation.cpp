#include "bimanual/validation.hpp"

#include "bimanual/errors.hpp"
#include "bimanual/status.hpp"

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/multibody.hpp>

#include <boost/property_tree/ptree.hpp>
#include <boost/property_tree/xml_parser.hpp>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <set>
#include <sstream>
#include <vector>

namespace bimanual {

namespace {

/// Eigenvalues (ascending) of a symmetric 3x3 matrix.
Eigen::Vector3d principalMoments(const Eigen::Matrix3d& I) {
  return Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(I, Eigen::EigenvaluesOnly).eigenvalues();
}

double asymmetry(const Eigen::Matrix3d& I) {
  return (I - I.transpose()).cwiseAbs().maxCoeff();
}

std::string matrixText(const Eigen::Matrix3d& I) {
  std::ostringstream s;
  s << "[";
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) s << (r || c ? (c ? ", " : "; ") : "") << detail::fmt(I(r, c));
  s << "]";
  return s.str();
}

/// "link 'l1' (joint 'j1')": the first body frame attached to joint `j`, and the joint.
std::string linkOf(const pinocchio::Model& model, pinocchio::JointIndex j) {
  std::string link;
  for (const auto& f : model.frames)
    if (f.type == pinocchio::BODY && f.parentJoint == j) {
      link = f.name;
      break;
    }
  const std::string joint = j < model.names.size() ? model.names[j] : std::to_string(j);
  return (link.empty() ? std::string("link") : "link '" + link + "'") + " (joint '" + joint +
         "')";
}

void checkPlacementFinite(const pinocchio::SE3& M, const std::string& what) {
  if (!M.translation().allFinite() || !M.rotation().allFinite())
    throw ModelFileError(what + ": expected a finite placement, got a non-finite entry");
  const double orth = (M.rotation().transpose() * M.rotation() - Eigen::Matrix3d::Identity())
                          .cwiseAbs()
                          .maxCoeff();
  if (orth > 1e-6)
    throw ModelFileError(what + ": expected a rotation in its placement, got max |R^T R - I| = " +
                         detail::fmt(orth));
}

/// How far a link's rotational inertia may miss positive semidefiniteness and the triangle
/// inequality: 1 % of its own largest principal moment (inertias printed with a few digits), or
/// 0.25 % of the robot's largest link inertia, whichever is larger. The URDFs of TIAGo, PR2,
/// ANYmal and Alex carry errors below the second in tiny links (an antenna of 1 mg, a sensor
/// mount), which leave M positive definite (checked at construction); a wrong inertia of an arm
/// link (Baxter's wrist with ixx = -0.002 kg m^2, an elbow with izz = 0.5) is rejected.
constexpr double kLinkInertiaOwnTolerance = 1e-2;
constexpr double kLinkInertiaRobotTolerance = 2.5e-3;
/// robot_scale for checkLinkInertia that skips the rigid-body tests (positive semidefinite,
/// triangle inequality): a URDF's text links, see validateUrdfInertials.
constexpr double kNoRigidBodyTest = std::numeric_limits<double>::infinity();

/// The largest |principal moment| of a set of rotational inertias (finite ones), at least 1e-12.
double inertiaScale(const std::vector<Eigen::Matrix3d>& inertias) {
  double scale = 1e-12;
  for (const auto& I : inertias)
    if (I.allFinite()) scale = std::max(scale, principalMoments(0.5 * (I + I.transpose())).cwiseAbs().maxCoeff());
  return scale;
}

/// A link inertia: mass finite, >= 0 and bounded, lever finite and bounded, rotational inertia
/// finite, bounded, symmetric, and positive semidefinite and a rigid body's (I3 <= I1 + I2) to
/// the tolerance above (`robot_scale`: inertiaScale of all the robot's links).
void checkLinkInertia(double mass, const Eigen::Vector3d& lever, const Eigen::Matrix3d& I,
                      const std::string& who, double robot_scale) {
  if (!(std::isfinite(mass) && mass >= 0))
    throw ModelFileError(who + ": expected a mass finite and >= 0 [kg], got " + detail::fmt(mass));
  if (mass > kInputBound)
    throw ModelFileError(who + ": expected a mass <= " + detail::fmt(kInputBound) +
                         " [kg] (larger values overflow the dynamics), got " + detail::fmt(mass));
  if (!lever.allFinite())
    throw ModelFileError(who + ": expected a finite centre of mass, got a non-finite entry");
  if (lever.cwiseAbs().maxCoeff() > kInputBound)
    throw ModelFileError(who + ": expected a centre of mass within " + detail::fmt(kInputBound) +
                         " m, got " + detail::fmt(lever.cwiseAbs().maxCoeff()));
  if (!I.allFinite())
    throw ModelFileError(who + ": expected a finite rotational inertia, got " + matrixText(I));
  if (I.cwiseAbs().maxCoeff() > kInputBound)
    throw ModelFileError(who + ": expected a rotational inertia <= " + detail::fmt(kInputBound) +
                         " [kg m^2], got " + matrixText(I));
  const double scale = std::max(1.0, I.cwiseAbs().maxCoeff());
  if (asymmetry(I) > 1e-9 * scale)
    throw ModelFileError(who + ": expected a symmetric rotational inertia, got " + matrixText(I));
  if (std::isinf(robot_scale)) return;
  const Eigen::Vector3d l = principalMoments(0.5 * (I + I.transpose()));
  const double tolerance = std::max(kLinkInertiaOwnTolerance * l.cwiseAbs().maxCoeff(),
                                    kLinkInertiaRobotTolerance * robot_scale);
  if (l[0] < -tolerance)
    throw ModelFileError(who + ": expected a positive semidefinite rotational inertia, got "
                         "smallest principal moment " + detail::fmt(l[0]) + " of " +
                         matrixText(I) + " (tolerance " + detail::fmt(tolerance) + " kg m^2)");
  // A rigid body's principal moments satisfy I3 <= I1 + I2 (equality for a flat body).
  if (l[2] > l[0] + l[1] + tolerance)
    throw ModelFileError(who + ": expected principal moments satisfying the triangle inequality "
                         "I3 <= I1 + I2 (a rigid body), got I1 = " + detail::fmt(l[0]) +
                         ", I2 = " + detail::fmt(l[1]) + ", I3 = " + detail::fmt(l[2]) +
                         " [kg m^2] (tolerance " + detail::fmt(tolerance) + ")");
}

/// A URDF attribute as a number: the whole text, finite or not.
bool parseNumber(const std::string& text, double& out) {
  // A decimal number only, as urdfdom reads it: strtod also takes hexadecimal ("0x1p-4"),
  // "inf" and "nan", which urdfdom refuses and then drops the whole <inertial>.
  if (text.find_first_not_of("0123456789+-.eE \t\n") != std::string::npos) return false;
  const char* begin = text.c_str();
  while (*begin == ' ' || *begin == '\t' || *begin == '\n') ++begin;
  char* end = nullptr;
  errno = 0;
  out = std::strtod(begin, &end);
  if (end == begin) return false;
  while (*end == ' ' || *end == '\t' || *end == '\n') ++end;
  return *end == '\0';
}

}  // namespace

void validateObjectInertia(const Eigen::Matrix3d& inertia, const char* name) {
  detail::checkWeight(inertia, 3, name);  // finite, symmetric, positive definite
  const Eigen::Vector3d l = principalMoments(inertia);
  if (l[2] > (l[0] + l[1]) * (1.0 + 1e-9))
    throw InvalidArgument(std::string(name) +
                          ": expected principal moments satisfying the triangle inequality "
                          "I3 <= I1 + I2 (a rigid body), got I1 = " +
                          detail::fmt(l[0]) + ", I2 = " + detail::fmt(l[1]) +
                          ", I3 = " + detail::fmt(l[2]) + " [kg m^2]");
}

void validateRobotModel(const pinocchio::Model& model, const std::string& source) {
  const auto nj = static_cast<std::size_t>(model.njoints);
  auto fail = [&](const std::string& what) { throw ModelFileError(source + ": " + what); };
  if (model.njoints < 1) fail("expected a model with at least the universe joint, got none");
  auto sized = [&](std::size_t size, const char* what) {
    if (size != nj)
      fail(std::string("expected ") + what + " of njoints = " + std::to_string(nj) +
           " entries, got " + std::to_string(size) + " (an inconsistent model)");
  };
  sized(model.joints.size(), "joints");
  sized(model.names.size(), "names");
  sized(model.parents.size(), "parents");
  sized(model.jointPlacements.size(), "joint placements");
  sized(model.inertias.size(), "inertias");
  sized(model.idx_qs.size(), "idx_qs");
  sized(model.nqs.size(), "nqs");
  sized(model.idx_vs.size(), "idx_vs");
  sized(model.nvs.size(), "nvs");
  sized(model.idx_vExtendeds.size(), "idx_vExtendeds");
  sized(model.nvExtendeds.size(), "nvExtendeds");
  sized(model.supports.size(), "supports");
  if (model.nq < 0 || model.nv < 0) fail("expected nq, nv >= 0, got negative sizes");
  if (model.parents[0] != 0)
    fail("expected the universe joint's parent index 0, got " + std::to_string(model.parents[0]) +
         " (an inconsistent model)");
  int nq = 0, nv = 0, nv_extended = 0;
  for (std::size_t j = 1; j < nj; ++j) {
    const auto& jm = model.joints[j];
    const std::string who = "joint '" + model.names[j] + "'";
    if (model.parents[j] >= j)
      fail(who + ": expected a parent joint before it, got parent index " +
           std::to_string(model.parents[j]));
    if (jm.nq() < 0 || jm.nv() < 0 || jm.idx_q() < 0 || jm.idx_v() < 0 ||
        jm.idx_q() + jm.nq() > model.nq || jm.idx_v() + jm.nv() > model.nv ||
        model.idx_qs[j] != jm.idx_q() || model.nqs[j] != jm.nq() ||
        model.idx_vs[j] != jm.idx_v() || model.nvs[j] != jm.nv())
      fail(who + ": expected its configuration rows [" + std::to_string(jm.idx_q()) + ", " +
           std::to_string(jm.idx_q() + jm.nq()) + ") within nq = " + std::to_string(model.nq) +
           " and velocity rows [" + std::to_string(jm.idx_v()) + ", " +
           std::to_string(jm.idx_v() + jm.nv()) + ") within nv = " + std::to_string(model.nv) +
           " and equal to the model's idx_qs, nqs, idx_vs, nvs entries, got " +
           std::to_string(model.idx_qs[j]) + ", " + std::to_string(model.nqs[j]) + ", " +
           std::to_string(model.idx_vs[j]) + ", " + std::to_string(model.nvs[j]) +
           " (an inconsistent model)");
    if (jm.nvExtended() < 0 || jm.idx_vExtended() < 0 ||
        jm.idx_vExtended() + jm.nvExtended() > model.nvExtended ||
        model.idx_vExtendeds[j] != jm.idx_vExtended() ||
        model.nvExtendeds[j] != jm.nvExtended())
      fail(who + ": expected its extended velocity rows [" + std::to_string(jm.idx_vExtended()) +
           ", " + std::to_string(jm.idx_vExtended() + jm.nvExtended()) + ") within nvExtended = " +
           std::to_string(model.nvExtended) +
           " and equal to the model's idx_vExtendeds, nvExtendeds entries, got " +
           std::to_string(model.idx_vExtendeds[j]) + ", " + std::to_string(model.nvExtendeds[j]) +
           " (an inconsistent model)");
    // supports[j]: the joints from the universe to j along the parents (Pinocchio's loader and
    // several algorithms index with it)
    const auto& support = model.supports[j];
    bool chain = !support.empty() && support.size() <= j + 1 && support.back() == j;
    for (std::size_t i = support.size(); chain && i-- > 1;)
      chain = support[i - 1] == model.parents[support[i]];
    if (chain) chain = support.front() == 0;
    if (!chain)
      fail(who + ": expected supports[" + std::to_string(j) +
           "] to be the chain of parent joints from the universe to it (an inconsistent model)");
    nq += jm.nq();
    nv += jm.nv();
    nv_extended += jm.nvExtended();
    checkPlacementFinite(model.jointPlacements[j], source + ": " + who);
  }
  if (nq != model.nq || nv != model.nv)
    fail("expected nq = " + std::to_string(model.nq) + " and nv = " + std::to_string(model.nv) +
         " to be the sums of the joints' sizes, got " + std::to_string(nq) + " and " +
         std::to_string(nv) + " (an inconsistent model)");
  if (nv_extended != model.nvExtended)
    fail("expected nvExtended = " + std::to_string(model.nvExtended) +
         " to be the sum of the joints' extended sizes, got " + std::to_string(nv_extended) +
         " (an inconsistent model)");
  auto vector_sized = [&](Eigen::Index size, Eigen::Index n, const char* what) {
    if (size != n)
      fail(std::string("expected ") + what + " of size " + std::to_string(n) + ", got " +
           std::to_string(size) + " (an inconsistent model)");
  };
  vector_sized(model.armature.size(), model.nv, "armature");
  vector_sized(model.damping.size(), model.nv, "damping");
  vector_sized(model.lowerPositionLimit.size(), model.nq, "lowerPositionLimit");
  vector_sized(model.upperPositionLimit.size(), model.nq, "upperPositionLimit");
  if (!model.armature.allFinite() || (model.armature.array() < 0).any())
    fail("expected armature entries finite and >= 0");
  if (!model.gravity.linear().allFinite() || !model.gravity.angular().allFinite())
    fail("expected a finite gravity");
  if (model.nframes != static_cast<int>(model.frames.size()))
    fail("expected nframes = " + std::to_string(model.nframes) + " frames, got " +
         std::to_string(model.frames.size()) + " (an inconsistent model)");
  for (const auto& f : model.frames) {
    if (f.parentJoint >= nj)
      fail("frame '" + f.name + "': expected a parent joint index < njoints = " +
           std::to_string(nj) + ", got " + std::to_string(f.parentJoint));
    if (f.parentFrame >= model.frames.size())
      fail("frame '" + f.name + "': expected a parent frame index < nframes, got " +
           std::to_string(f.parentFrame));
    checkPlacementFinite(f.placement, source + ": frame '" + f.name + "'");
  }
  std::vector<Eigen::Matrix3d> rotational;
  for (std::size_t j = 1; j < nj; ++j) rotational.push_back(model.inertias[j].inertia().matrix());
  const double scale = inertiaScale(rotational);
  for (std::size_t j = 1; j < nj; ++j) {
    const auto& Y = model.inertias[j];
    checkLinkInertia(Y.mass(), Y.lever(), Y.inertia().matrix(), source + ": " + linkOf(model, j),
                     scale);
  }
}

void validateUrdfInertials(const std::string& xml, const std::string& source) {
  namespace pt = boost::property_tree;
  pt::ptree tree;
  try {
    std::istringstream in(xml);
    pt::read_xml(in, tree);
  } catch (const std::exception&) {
    return;  // not XML: the URDF parser says why
  }
  const auto robot = tree.get_child_optional("robot");
  if (!robot) return;
  struct Inertial {
    std::string who;
    double mass;
    Eigen::Vector3d lever;
    Eigen::Matrix3d I;
  };
  std::vector<Inertial> links;
  for (const auto& [tag, link] : *robot) {
    if (tag != "link") continue;
    const std::string name = link.get<std::string>("<xmlattr>.name", "");
    const auto inertial = link.get_child_optional("inertial");
    if (!inertial) continue;
    const std::string who = source + ": link '" + name + "'";
    auto number = [&](const std::string& path, const char* what, double fallback) {
      const auto text = inertial->get_optional<std::string>(path);
      if (!text) return fallback;
      double x = 0.0;
      if (!parseNumber(*text, x) || !std::isfinite(x))
        throw ModelFileError(who + ": expected a finite number for <inertial> " + what +
                             ", got '" + *text + "'");
      return x;
    };
    const double mass = number("mass.<xmlattr>.value", "<mass value>", 0.0);
    Eigen::Matrix3d I;
    const double ixx = number("inertia.<xmlattr>.ixx", "<inertia ixx>", 0.0);
    const double iyy = number("inertia.<xmlattr>.iyy", "<inertia iyy>", 0.0);
    const double izz = number("inertia.<xmlattr>.izz", "<inertia izz>", 0.0);
    const double ixy = number("inertia.<xmlattr>.ixy", "<inertia ixy>", 0.0);
    const double ixz = number("inertia.<xmlattr>.ixz", "<inertia ixz>", 0.0);
    const double iyz = number("inertia.<xmlattr>.iyz", "<inertia iyz>", 0.0);
    I << ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz;
    // <origin xyz="..."> of the centre of mass: three numbers (urdfdom reads "nan" as 0).
    Eigen::Vector3d lever = Eigen::Vector3d::Zero();
    if (const auto xyz = inertial->get_optional<std::string>("origin.<xmlattr>.xyz")) {
      std::istringstream in(*xyz);
      std::vector<std::string> words;
      for (std::string word; in >> word;) words.push_back(word);
      bool ok = words.size() == 3;  // urdfdom drops the whole <inertial> for anything else
      for (std::size_t i = 0; ok && i < 3; ++i)
        ok = parseNumber(words[i], lever[static_cast<Eigen::Index>(i)]) &&
             std::isfinite(lever[static_cast<Eigen::Index>(i)]);
      if (!ok)
        throw ModelFileError(who + ": expected three finite numbers for <inertial> <origin "
                             "xyz>, got '" + *xyz + "'");
    }
    links.push_back({who, mass, lever, I});
  }
  // The text's links before Pinocchio merges those on fixed joints: only what the parsers
  // would read wrongly (mass, finiteness, bounds). Whether each inertia is a rigid body's is
  // checked on the model's moving bodies (validateRobotModel), where a link fixed to the world
  // or merged into its parent no longer counts on its own.
  for (const auto& l : links) checkLinkInertia(l.mass, l.lever, l.I, l.who, kNoRigidBodyTest);
}

void validateLockedJoints(const pinocchio::Model& model, const std::vector<std::string>& names) {
  std::set<std::string> seen;
  for (const auto& name : names) {
    if (name == "universe" || name == model.names[0])
      throw InvalidArgument("locked_joints: expected names of the model's joints, got '" + name +
                            "' (the fixed world frame, not a joint)");
    if (!model.existJointName(name)) {
      std::ostringstream msg;
      msg << "locked_joints: unknown joint '" << name << "'; the model's joints are:";
      for (std::size_t j = 1; j < model.names.size(); ++j) msg << " " << model.names[j];
      throw InvalidArgument(msg.str());
    }
    if (!seen.insert(name).second)
      throw InvalidArgument("locked_joints: expected each joint once, got '" + name + "' twice");
  }
}

void validateMassMatrixAt(const pinocchio::Model& model, const Eigen::VectorXd& q,
                          const char* where) {
  if (model.nv == 0) return;
  pinocchio::Data data(model);
  pinocchio::crba(model, data, q);
  Eigen::MatrixXd M = data.M.selfadjointView<Eigen::Upper>();
  const Eigen::LLT<Eigen::MatrixXd> llt(M);
  if (M.allFinite() && llt.info() == Eigen::Success) return;
  Eigen::Index i = 0;
  const double d = M.diagonal().minCoeff(&i);
  std::string joint = "?";
  for (std::size_t j = 1; j < model.joints.size(); ++j)
    if (model.idx_vs[j] <= i && i < model.idx_vs[j] + model.nvs[j]) joint = model.names[j];
  throw InvalidArgument(std::string("robot: expected a joint-space inertia M positive definite ") +
                        where + ", got smallest diagonal entry M[" + std::to_string(i) + ", " +
                        std::to_string(i) + "] = " + detail::fmt(d) + " (joint '" + joint +
                        "'): a joint that moves no mass; check the links' masses and inertias");
}

}  // namespace bimanual
