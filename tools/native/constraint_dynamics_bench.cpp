#include <pinocchio/multibody.hpp>

#include <pinocchio/serialization.hpp>
#include <pinocchio/algorithm/constrained-dynamics.hpp>
#include <pinocchio/constraints.hpp>
#include <fstream>
#include <iostream>
#include <chrono>
#include <ctime>
#include <cstdlib>
using namespace pinocchio;
// tools/bench_native.py writes PREFIX.model.bin (pin.Model.saveToBinary), PREFIX.cons.txt (the
// closures, the proximal settings, q, v, tau) and PREFIX.acc.txt (Python's acceleration), then
// runs: constraint_dynamics_bench PREFIX N. Prints the CPU time of one call [us] (std::clock,
// best of 3 batches of N) and the largest difference from Python's acceleration.
int main(int argc, char** argv) {
  if (argc != 3) { std::cerr << "usage: constraint_dynamics_bench PREFIX N\n"; return 2; }
  std::string name = argv[1];
  const int n = std::atoi(argv[2]);
  Model model; model.loadFromBinary(name + ".model.bin");
  std::ifstream f(name + ".cons.txt");
  int nc; double acc, mu; int maxit; f >> nc >> acc >> mu >> maxit;
  PINOCCHIO_STD_VECTOR_WITH_EIGEN_ALLOCATOR(RigidConstraintModel) cms;
  for (int i = 0; i < nc; ++i) {
    double t, j1, j2; f >> t >> j1 >> j2;
    Eigen::Matrix3d R1, R2; Eigen::Vector3d p1, p2;
    for (int k = 0; k < 9; ++k) f >> R1(k / 3, k % 3);
    for (int k = 0; k < 3; ++k) f >> p1(k);
    for (int k = 0; k < 9; ++k) f >> R2(k / 3, k % 3);
    for (int k = 0; k < 3; ++k) f >> p2(k);
    double kp, kd; f >> kp >> kd;
    RigidConstraintModel cm(t == 6 ? CONTACT_6D : CONTACT_3D, model, (JointIndex)j1, SE3(R1, p1), (JointIndex)j2, SE3(R2, p2), LOCAL);
    cm.m_baumgarte_parameters.Kp = kp; cm.m_baumgarte_parameters.Kd = kd;
    cms.push_back(cm);
  }
  Eigen::VectorXd q(model.nq), v(model.nv), tau(model.nv);
  for (int k = 0; k < model.nq; ++k) f >> q(k);
  for (int k = 0; k < model.nv; ++k) f >> v(k);
  for (int k = 0; k < model.nv; ++k) f >> tau(k);
  Data data(model);
  PINOCCHIO_STD_VECTOR_WITH_EIGEN_ALLOCATOR(RigidConstraintData) cds;
  for (auto& cm : cms) cds.push_back(RigidConstraintData(cm));
  initConstraintDynamics(model, data, cms, cds);
  ProximalSettings prox(acc, mu, maxit);
  Eigen::VectorXd a = constraintDynamics(model, data, q, v, tau, cms, cds, prox);
  std::ifstream fa(name + ".acc.txt"); double maxd = 0, maxa = 0;
  for (int k = 0; k < model.nv; ++k) { double x; fa >> x; maxd = std::max(maxd, std::abs(x - a(k))); maxa = std::max(maxa, std::abs(x)); }
  double best = 1e300, sum = 0;
  for (int batch = 0; batch < 3; ++batch) {
    std::clock_t c0 = std::clock();
    for (int i = 0; i < n; ++i) { a = constraintDynamics(model, data, q, v, tau, cms, cds, prox); sum += a(0); }
    best = std::min(best, 1e6 * double(std::clock() - c0) / CLOCKS_PER_SEC / n);
  }
  std::cout.precision(17);
  std::cout << "us_per_call " << best << "\nmax_abs_diff " << maxd << "\nmax_abs_acc " << maxa
            << "\nchecksum " << sum << "\n";
  return 0;
}
