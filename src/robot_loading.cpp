// SystemModel from URDF: the only translation unit that includes Pinocchio's URDF parser.
#include "bimanual/errors.hpp"
#include "bimanual/system_model.hpp"
#include "bimanual/validation.hpp"

#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/model.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/parsers/urdf.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>

namespace bimanual {

namespace {
pinocchio::Model lockJoints(const pinocchio::Model& full, const std::vector<std::string>& locked,
                            const Eigen::VectorXd& q_locked) {
  if (locked.empty()) return full;
  validateLockedJoints(full, locked);
  std::vector<pinocchio::JointIndex> ids;
  for (const auto& name : locked) ids.push_back(full.getJointId(name));
  Eigen::VectorXd q = q_locked.size() == 0 ? pinocchio::neutral(full) : q_locked;
  detail::checkVector(q, full.nq, "q_locked", "nq of the full URDF model");
  return pinocchio::buildReducedModel(full, ids, q);
}

SystemModel fromParsed(const pinocchio::Model& full, const std::string& frame_a,
                       const std::string& frame_b, TaskSpace space, const ObjectModel& object,
                       const std::vector<std::string>& locked, const Eigen::VectorXd& q_locked) {
  return SystemModel(lockJoints(full, locked, q_locked), frame_a, frame_b, space, object);
}
}  // namespace

SystemModel SystemModel::fromUrdfFile(const std::string& path, const std::string& frame_a,
                                      const std::string& frame_b, TaskSpace space,
                                      const ObjectModel& object,
                                      const std::vector<std::string>& locked_joints,
                                      const Eigen::VectorXd& q_locked) {
  if (!std::filesystem::is_regular_file(path))
    throw ModelFileError("urdf: expected the path of an existing URDF file, got '" + path +
                         "' (no such file)");
  {
    std::ifstream in(path);
    std::ostringstream text;
    text << in.rdbuf();
    validateUrdfInertials(text.str(), "urdf '" + path + "'");
  }
  pinocchio::Model full;
  try {
    pinocchio::urdf::buildModel(path, full);
  } catch (const std::exception& e) {
    throw ModelFileError("urdf: could not parse '" + path + "': " + e.what());
  }
  return fromParsed(full, frame_a, frame_b, space, object, locked_joints, q_locked);
}

SystemModel SystemModel::fromUrdfString(const std::string& xml, const std::string& frame_a,
                                        const std::string& frame_b, TaskSpace space,
                                        const ObjectModel& object,
                                        const std::vector<std::string>& locked_joints,
                                        const Eigen::VectorXd& q_locked) {
  validateUrdfInertials(xml, "urdf");
  pinocchio::Model full;
  try {
    pinocchio::urdf::buildModelFromXML(xml, full);
  } catch (const std::exception& e) {
    throw ModelFileError(std::string("urdf: could not parse the URDF text: ") + e.what());
  }
  return fromParsed(full, frame_a, frame_b, space, object, locked_joints, q_locked);
}

}  // namespace bimanual
