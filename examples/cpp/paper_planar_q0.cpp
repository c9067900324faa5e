// Torques and contact forces of the paper's planar system at q0, holding the object still.
#include <bimanual/bimanual.hpp>

#include <iostream>

int main() {
  const bimanual::SystemModel system = bimanual::paperPlanarSystem();
  bimanual::Controller controller(system);
  const Eigen::VectorXd q0 = system.referenceConfiguration();
  const Eigen::VectorXd v = Eigen::VectorXd::Zero(system.nv());
  const auto reference = bimanual::ObjectReference::planar(
      {0.0, 0.9, 0.0}, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
  const Eigen::VectorXd tau = controller.step(q0, v, reference);
  const Eigen::IOFormat row(6, 0, ", ", ", ", "", "", "[", "]");
  std::cout << "tau      [N m] = " << tau.transpose().format(row) << "\n"
            << "lambda_a [N, N, N m] = " << controller.lambdaA().transpose().format(row) << "\n"
            << "lambda_b [N, N, N m] = " << controller.lambdaB().transpose().format(row) << "\n";
  return 0;
}
