// Exchange of pinocchio::Model with Pinocchio's Python package through its Boost text archive
// (`model.saveToString()` / `model.loadFromString(s)` in Python). The only translation unit that
// includes Pinocchio's serialization headers.
#include "bimanual/errors.hpp"
#include "bimanual/system_model.hpp"

#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>

namespace bimanual {

SystemModel SystemModel::fromSerializedRobot(const std::string& archive,
                                             const std::string& frame_a,
                                             const std::string& frame_b, TaskSpace space,
                                             const ObjectModel& object) {
  pinocchio::Model robot;
  try {
    robot.loadFromString(archive);
  } catch (const std::exception& e) {
    throw ModelFileError(std::string("robot: expected a pinocchio.Model text archive "
                                     "(model.saveToString()), could not read it: ") +
                         e.what());
  }
  return SystemModel(robot, frame_a, frame_b, space, object);
}

std::string SystemModel::serializedRobot() const { return robot_->saveToString(); }

}  // namespace bimanual
