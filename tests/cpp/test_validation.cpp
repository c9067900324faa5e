// Physical validity and consistency at construction (issue 9, item 1): link masses and inertias,
// the object's inertia (triangle inequality), locked joints, M positive definite, corrupted
// archives.
#include <bimanual/bimanual.hpp>
#include <bimanual/validation.hpp>

#include <gtest/gtest.h>

#include <pinocchio/multibody.hpp>

#include <string>

using namespace bimanual;

namespace {

std::string link(const std::string& name, const std::string& mass = "1",
                 const std::string& ixx = "0.1") {
  return "<link name=\"" + name + "\"><inertial><origin xyz=\"0.1 0 0\"/><mass value=\"" + mass +
         "\"/><inertia ixx=\"" + ixx +
         "\" ixy=\"0\" ixz=\"0\" iyy=\"" + ixx + "\" iyz=\"0\" izz=\"" + ixx +
         "\"/></inertial></link>";
}

std::string joint(const std::string& name, const std::string& parent, const std::string& child) {
  return "<joint name=\"" + name + "\" type=\"revolute\"><parent link=\"" + parent +
         "\"/><child link=\"" + child +
         "\"/><origin xyz=\"0.2 0 0\"/><axis xyz=\"0 0 1\"/><limit lower=\"-3\" upper=\"3\" "
         "effort=\"10\" velocity=\"10\"/></joint>";
}

std::string chain(const std::string& l2_mass = "1", const std::string& l2_ixx = "0.1",
                  const std::string& l3_mass = "1", const std::string& l3_ixx = "0.1") {
  return "<robot name=\"chain\"><link name=\"base\"/>" + link("l1") + link("l2", l2_mass, l2_ixx) +
         link("l3", l3_mass, l3_ixx) + joint("j1", "base", "l1") + joint("j2", "l1", "l2") +
         joint("j3", "l2", "l3") + "</robot>";
}

ObjectModel object() {
  return ObjectModel::planar(1.0, 0.1, Eigen::Vector3d(0.1, 0, 0), Eigen::Vector3d(-0.1, 0, 3.14));
}

/// The message of the exception `E` that `f` throws ("" if none).
template <class E, class F>
std::string messageOf(F f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  return "";
}

SystemModel fromXml(const std::string& xml, const std::vector<std::string>& locked = {}) {
  return SystemModel::fromUrdfString(xml, "l2", "l3", TaskSpace::Planar, object(), locked);
}

}  // namespace

TEST(Validation, AValidChainLoads) { EXPECT_EQ(fromXml(chain()).nv(), 3); }

TEST(Validation, UnreadableMassesNameTheLink) {
  for (const std::string mass : {"nan", "heavy", "inf"}) {
    const std::string msg = messageOf<ModelFileError>([&] { fromXml(chain(mass)); });
    EXPECT_EQ(msg, "urdf: link 'l2': expected a finite number for <inertial> <mass value>, got '" +
                       mass + "'");
  }
}

TEST(Validation, NegativeMassOrInertiaNameTheLink) {
  EXPECT_EQ(messageOf<ModelFileError>([] { fromXml(chain("-1")); }),
            "urdf: link 'l2': expected a mass finite and >= 0 [kg], got -1");
  // A rigid body's inertia is checked on the model's moving bodies (fixed links merged).
  EXPECT_NE(messageOf<ModelFileError>([] { fromXml(chain("1", "-0.1")); })
                .find("robot: link 'l2' (joint 'j2'): expected a positive semidefinite "
                      "rotational inertia"),
            std::string::npos);
}

TEST(Validation, BuiltModelInertiasAreChecked) {
  pinocchio::Model model = fromXml(chain()).robot();
  model.inertias[2] = pinocchio::Inertia(-2.0, Eigen::Vector3d::Zero(),
                                         0.1 * Eigen::Matrix3d::Identity());
  EXPECT_EQ(messageOf<ModelFileError>([&] { validateRobotModel(model, "robot"); }),
            "robot: link 'l2' (joint 'j2'): expected a mass finite and >= 0 [kg], got -2");
  model.inertias[2] = pinocchio::Inertia(std::nan(""), Eigen::Vector3d::Zero(),
                                         0.1 * Eigen::Matrix3d::Identity());
  EXPECT_THROW(SystemModel(model, "l2", "l3", TaskSpace::Planar, object()), ModelFileError);
}

TEST(Validation, InconsistentModelsAreRejected) {
  const pinocchio::Model model = fromXml(chain()).robot();
  pinocchio::Model bad = model;
  bad.nq = 2;
  EXPECT_THROW(validateRobotModel(bad, "robot"), ModelFileError);
  bad = model;
  bad.names.pop_back();
  EXPECT_THROW(validateRobotModel(bad, "robot"), ModelFileError);
  bad = model;
  bad.frames.back().parentJoint = 42;
  EXPECT_NE(messageOf<ModelFileError>([&] { validateRobotModel(bad, "robot"); })
                .find("expected a parent joint index < njoints = 4, got 42"),
            std::string::npos);
}

TEST(Validation, MassMatrixPositiveDefiniteAtConstruction) {
  EXPECT_EQ(fromXml(chain("0", "0")).nv(), 3);  // a massless link moved with the next one
  const std::string msg = messageOf<InvalidArgument>([] { fromXml(chain("1", "0.1", "0", "0")); });
  EXPECT_NE(msg.find("robot: expected a joint-space inertia M positive definite at the neutral "
                     "configuration, got smallest diagonal entry M[2, 2] = 0 (joint 'j3')"),
            std::string::npos)
      << msg;
}

TEST(Validation, LockedJoints) {
  EXPECT_NE(messageOf<InvalidArgument>([] { fromXml(chain(), {"universe"}); })
                .find("locked_joints: expected names of the model's joints, got 'universe'"),
            std::string::npos);
  EXPECT_EQ(messageOf<InvalidArgument>([] { fromXml(chain(), {"j1", "j1"}); }),
            "locked_joints: expected each joint once, got 'j1' twice");
  EXPECT_NE(messageOf<InvalidArgument>([] { fromXml(chain(), {"j9"}); })
                .find("locked_joints: unknown joint 'j9'"),
            std::string::npos);
}

TEST(Validation, ObjectInertiaTriangleInequality) {
  ObjectModel o = object();
  o.inertia = Eigen::Vector3d(1.0, 1.0, 3.0).asDiagonal();
  EXPECT_EQ(messageOf<InvalidArgument>([&] { o.validate(); }),
            "object.inertia: expected principal moments satisfying the triangle inequality "
            "I3 <= I1 + I2 (a rigid body), got I1 = 1, I2 = 1, I3 = 3 [kg m^2]");
  o.inertia = Eigen::Vector3d(1.0, 1.0, 2.0).asDiagonal();  // a thin plate: the limit
  EXPECT_NO_THROW(o.validate());
  o.mass = 0.0;
  EXPECT_THROW(o.validate(), InvalidArgument);
}

TEST(Validation, CorruptedArchiveIsAModelFileError) {
  const SystemModel paper = paperPlanarSystem(PlanarPaperParameters::paper());
  const std::string archive = paper.serializedRobot();
  // Token 5 of the archive is nq (6): 5 aborts inside Boost's reader without the probe.
  std::vector<std::string> tokens;
  std::size_t start = 0;
  for (std::size_t i = 0; i <= archive.size(); ++i)
    if (i == archive.size() || archive[i] == ' ') {
      tokens.push_back(archive.substr(start, i - start));
      start = i + 1;
    }
  ASSERT_EQ(tokens[5], "6");
  tokens[5] = "5";
  std::string edited;
  for (std::size_t i = 0; i < tokens.size(); ++i) edited += (i ? " " : "") + tokens[i];
  const std::string msg = messageOf<ModelFileError>([&] {
    SystemModel::fromSerializedRobot(edited, "a_hand", "b_hand", TaskSpace::Planar,
                                     paper.object());
  });
  EXPECT_EQ(msg.rfind("robot: ", 0), 0u) << msg;  // the reader's crash or the model check
  EXPECT_THROW(SystemModel::fromSerializedRobot(archive.substr(0, archive.size() / 2), "a_hand",
                                                "b_hand", TaskSpace::Planar, paper.object()),
               ModelFileError);
  EXPECT_EQ(SystemModel::fromSerializedRobot(archive, "a_hand", "b_hand", TaskSpace::Planar,
                                             paper.object())
                .nv(),
            6);
}
