#include "bimanual/system_model.hpp"

#include "bimanual/errors.hpp"
#include "bimanual/validation.hpp"

#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/multibody.hpp>

#include <algorithm>
#include <cctype>
#include <sstream>
#include <utility>
#include <vector>

namespace bimanual {

namespace {
constexpr std::size_t kFramesListed = 60;   ///< a model with more frames gets the closest names
constexpr std::size_t kClosestListed = 10;
constexpr std::size_t kLongestRanked = 256;  ///< longer unknown names get the whole list

/// Levenshtein distance of two names, case-insensitive.
std::size_t editDistance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t above = row[j];
      const bool same = std::tolower(static_cast<unsigned char>(a[i - 1])) ==
                        std::tolower(static_cast<unsigned char>(b[j - 1]));
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (same ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

pinocchio::FrameIndex findFrame(const pinocchio::Model& model, const std::string& name,
                                const char* argument) {
  if (!model.existFrame(name)) {
    for (const auto& f : model.frames)
      if (f.name == name)  // there, but of no known type: the model is inconsistent
        throw ModelFileError(std::string("robot: ") + argument + " '" + name +
                             "' has frame type " + std::to_string(static_cast<int>(f.type)) +
                             ", not a joint, body, fixed-joint, operational or sensor frame "
                             "(an inconsistent model or archive)");
    std::ostringstream msg;
    const std::string shown = name.size() <= 80 ? "'" + name + "'"
                                                : "'" + name.substr(0, 60) + "...' (" +
                                                      std::to_string(name.size()) + " characters)";
    msg << argument << ": unknown frame " << shown << "; ";
    if (model.frames.size() <= kFramesListed || name.size() > kLongestRanked) {
      // (a name longer than any frame's is not ranked: its distances cost |name| per frame)
      msg << "the model's frames are:";
      for (const auto& f : model.frames) msg << " " << f.name;
    } else {  // a humanoid has over a hundred: the closest names, not a wall of text
      // names that contain the given one first (right_hand: right_hand_link), then by distance
      std::vector<std::pair<std::size_t, std::string>> ranked;
      for (const auto& f : model.frames) {
        const bool contains = f.name.find(name) != std::string::npos;
        ranked.emplace_back(editDistance(name, f.name) + (contains ? 0 : 1000), f.name);
      }
      std::stable_sort(ranked.begin(), ranked.end(),
                       [](const auto& x, const auto& y) { return x.first < y.first; });
      msg << "the closest of the model's " << model.frames.size() << " frames are:";
      for (std::size_t i = 0; i < kClosestListed; ++i) msg << " " << ranked[i].second;
      msg << " (SystemModel.frame_names lists them all)";
    }
    throw UnknownFrame(msg.str());
  }
  return model.getFrameId(name);
}
}  // namespace

SystemModel::SystemModel(const pinocchio::Model& robot, const std::string& frame_a,
                         const std::string& frame_b, TaskSpace space, const ObjectModel& object)
    : robot_((validateRobotModel(robot, "robot"), std::make_unique<pinocchio::Model>(robot))),
      frame_a_(frame_a),
      frame_b_(frame_b),
      space_(space),
      object_(object) {
  fid_a_ = findFrame(*robot_, frame_a, "frame_a");
  fid_b_ = findFrame(*robot_, frame_b, "frame_b");
  if (fid_a_ == fid_b_)
    throw InvalidArgument("frame_b: expected a frame other than frame_a, got '" + frame_b + "' twice");
  if (robot_->nv < k())
    throw InvalidArgument("robot: expected at least k = " + std::to_string(k()) +
                          " degrees of freedom, got nv = " + std::to_string(robot_->nv));
  object_.validate();
  damping_ = Eigen::VectorXd::Zero(robot_->nv);
  S_ = Eigen::MatrixXd::Identity(robot_->nv, robot_->nv);
  q_reference_ = pinocchio::neutral(*robot_);
  validateMassMatrixAt(*robot_, q_reference_, "at the neutral configuration");
}

SystemModel::SystemModel(const SystemModel& other)
    : robot_(std::make_unique<pinocchio::Model>(*other.robot_)),
      frame_a_(other.frame_a_),
      frame_b_(other.frame_b_),
      fid_a_(other.fid_a_),
      fid_b_(other.fid_b_),
      space_(other.space_),
      object_(other.object_),
      damping_(other.damping_),
      S_(other.S_),
      q_reference_(other.q_reference_),
      grasps_(other.grasps_),
      contacts_(other.contacts_) {}

SystemModel& SystemModel::operator=(const SystemModel& other) {
  if (this != &other) *this = SystemModel(other);
  return *this;
}
SystemModel::SystemModel(SystemModel&&) noexcept = default;
SystemModel& SystemModel::operator=(SystemModel&&) noexcept = default;
SystemModel::~SystemModel() = default;

int SystemModel::nq() const { return robot_->nq; }
int SystemModel::nv() const { return robot_->nv; }

std::vector<std::string> SystemModel::frameNames() const {
  std::vector<std::string> names;
  for (const auto& f : robot_->frames) names.push_back(f.name);
  return names;
}

std::vector<std::string> SystemModel::jointNames() const {
  return {robot_->names.begin() + 1, robot_->names.end()};  // without "universe"
}

void SystemModel::setObject(const ObjectModel& object) {
  object.validate();
  object_ = object;
}

void SystemModel::setDamping(const Eigen::VectorXd& d) {
  detail::checkVector(d, nv(), "damping", "model.nv");
  if ((d.array() < 0).any())
    throw InvalidArgument("damping: expected non-negative entries, got min " +
                          detail::fmt(d.minCoeff()));
  damping_ = d;
}

void SystemModel::setActuation(const Eigen::MatrixXd& S) {
  if (S.cols() != nv() || S.rows() < 1) {
    std::ostringstream msg;
    msg << "S: expected an actuation matrix with nv = " << nv() << " columns, got " << S.rows()
        << "x" << S.cols();
    throw InvalidArgument(msg.str());
  }
  detail::checkMatrix(S, S.rows(), nv(), "S");
  S_ = S;
}

Eigen::Vector3d SystemModel::gravity() const { return robot_->gravity.linear(); }

void SystemModel::setGravity(const Eigen::Vector3d& g) {
  detail::checkVector(g, 3, "gravity", "3-D linear acceleration");
  robot_->gravity.linear(g);
}

Eigen::VectorXd SystemModel::neutralConfiguration() const { return pinocchio::neutral(*robot_); }

void SystemModel::setReferenceConfiguration(const Eigen::VectorXd& q) {
  detail::checkVector(q, nq(), "reference_configuration", "model.nq");
  q_reference_ = q;
}

const char* toString(ContactType type) {
  switch (type) {
    case ContactType::Rigid: return "rigid";
    case ContactType::Surface: return "surface";
    case ContactType::Point: return "point";
  }
  return "unknown";
}

pinocchio::FrameIndex SystemModel::checkedContactFrame(const std::string& frame,
                                                       const char* argument) const {
  const pinocchio::FrameIndex fid = findFrame(*robot_, frame, argument);
  std::vector<std::string> used{frame_a_, frame_b_};
  for (const auto& g : grasps_) used.push_back(g.frame);
  for (const auto& c : contacts_) used.push_back(c.frame);
  for (const auto& name : used)
    if (name == frame)
      throw InvalidArgument(std::string(argument) + ": expected a frame not yet in contact, got '" +
                            frame + "', which already is");
  return fid;
}

void SystemModel::addGrasp(const std::string& frame, const Eigen::Matrix4d& placement_in_object,
                           ContactType type) {
  GraspSpec spec;
  spec.frame_id = checkedContactFrame(frame, "grasp.frame");
  detail::checkRigidTransform(placement_in_object, "grasp.placement");
  spec.frame = frame;
  spec.placement = placement_in_object;
  spec.type = type;
  grasps_.push_back(spec);
}

void SystemModel::addWorldContact(const WorldContactSpec& spec) {
  WorldContactSpec c = spec;
  c.frame_id = checkedContactFrame(spec.frame, "contact.frame");
  if (c.type != ContactType::Rigid) detail::checkPositive(c.friction, "contact.friction");
  if (c.type == ContactType::Surface) {
    detail::checkPositive(c.half_length_x, "contact.half_length_x");
    detail::checkPositive(c.half_length_y, "contact.half_length_y");
  }
  contacts_.push_back(c);
}

int SystemModel::constraintDimension() const {
  int rows = k();
  for (const auto& g : grasps_) rows += contactDimension(space_, g.type);
  for (const auto& c : contacts_) rows += contactDimension(space_, c.type);
  return rows;
}

bool SystemModel::hasFloatingBase() const {
  // By the joint's type, not its shortname(): a step asks, and a std::string allocates.
  return robot_->njoints > 1 &&
         boost::get<pinocchio::JointModelFreeFlyer>(&robot_->joints[1].toVariant()) != nullptr;
}

std::pair<Eigen::Matrix4d, Eigen::Matrix4d> SystemModel::handPoses(const Eigen::VectorXd& q) const {
  detail::checkVector(q, nq(), "q", "model.nq");
  pinocchio::Data data(*robot_);
  pinocchio::forwardKinematics(*robot_, data, Eigen::Ref<const Eigen::VectorXd>(q));
  return {pinocchio::updateFramePlacement(*robot_, data, fid_a_).toHomogeneousMatrix(),
          pinocchio::updateFramePlacement(*robot_, data, fid_b_).toHomogeneousMatrix()};
}

}  // namespace bimanual
