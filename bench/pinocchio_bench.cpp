// Pinocchio baseline for kinfault's per-configuration kernel on `ssrms-5m`.
//
// Header-only Pinocchio (compiled here with -O3 -march=native, single
// thread).  For N random configurations (uniform in +-180 deg):
//   1. computeFrameJacobian(model, data, q, tool, LOCAL_WORLD_ALIGNED, J)
//      (its own forward pass over the joints that support the tool frame)
//   2. the same, then the eigenvalues of J J^T with
//      Eigen::SelfAdjointEigenSolver<Matrix6d>(EigenvaluesOnly), and
//      s = sigma_min, k = sigma_max / sigma_min, w = prod(sigma).
//   3. forwardKinematics + updateFramePlacement (tool position only).
// Prints one JSON line with ns/config (best of --repeats).
//
//   pinocchio_bench [--n N] [--repeats R] [--seed S]
//   pinocchio_bench --check      reads configurations (radians, one per line,
//                                7 numbers) from stdin and prints one JSON
//                                line per configuration: position, sigma.

// Pinocchio 4 layout (pinocchio/multibody.hpp brings Model, Data, joints);
// Pinocchio 3 had pinocchio/multibody/{model,data}.hpp instead.
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace pin = pinocchio;
using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Matrix6x = Eigen::Matrix<double, 6, Eigen::Dynamic>;

static pin::Model build_ssrms_5m(pin::FrameIndex &tool) {
  pin::Model model;
  model.name = "ssrms-5m";
  struct J { double x, y, z; char axis; };
  const J joints[7] = {
      {0.0, 0.0, 0.0, 'x'},  {0.0, 0.0, 0.5, 'z'}, {0.0, -0.5, 0.0, 'y'},
      {5.0, 0.0, 0.0, 'y'},  {5.0, 0.0, 0.0, 'y'}, {0.0, -0.5, 0.0, 'z'},
      {0.0, 0.0, -0.5, 'x'},
  };
  pin::JointIndex parent = 0;
  for (int i = 0; i < 7; ++i) {
    const pin::SE3 placement(Eigen::Matrix3d::Identity(),
                             Eigen::Vector3d(joints[i].x, joints[i].y, joints[i].z));
    const std::string name = "joint" + std::to_string(i + 1);
    switch (joints[i].axis) {
      case 'x': parent = model.addJoint(parent, pin::JointModelRX(), placement, name); break;
      case 'y': parent = model.addJoint(parent, pin::JointModelRY(), placement, name); break;
      default:  parent = model.addJoint(parent, pin::JointModelRZ(), placement, name); break;
    }
    model.lowerPositionLimit[i] = -M_PI;
    model.upperPositionLimit[i] = M_PI;
  }
  tool = model.addFrame(pin::Frame("tool", parent,
                                   pin::SE3(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.6, 0.0, 0.0)),
                                   pin::OP_FRAME));
  return model;
}

// eigenvalues of J J^T -> singular values, descending
static inline Eigen::Matrix<double, 6, 1> sigma_eig(const Matrix6x &J) {
  const Matrix6d jjt = J * J.transpose();
  Eigen::SelfAdjointEigenSolver<Matrix6d> es(jjt, Eigen::EigenvaluesOnly);
  Eigen::Matrix<double, 6, 1> lam = es.eigenvalues();  // ascending
  Eigen::Matrix<double, 6, 1> sig;
  for (int i = 0; i < 6; ++i) sig[i] = std::sqrt(std::max(lam[5 - i], 0.0));
  return sig;
}

using Clock = std::chrono::steady_clock;

int main(int argc, char **argv) {
  long n = 200000;
  int repeats = 3;
  unsigned long seed = 1;
  bool check = false;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--n") && i + 1 < argc) n = std::atol(argv[++i]);
    else if (!std::strcmp(argv[i], "--repeats") && i + 1 < argc) repeats = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--seed") && i + 1 < argc) seed = std::strtoul(argv[++i], nullptr, 10);
    else if (!std::strcmp(argv[i], "--check")) check = true;
    else { std::fprintf(stderr, "usage: %s [--n N] [--repeats R] [--seed S] | --check\n", argv[0]); return 2; }
  }

  pin::FrameIndex tool;
  const pin::Model model = build_ssrms_5m(tool);
  pin::Data data(model);
  Matrix6x J = Matrix6x::Zero(6, model.nv);

  if (check) {
    std::string line;
    std::cout.precision(17);
    while (std::getline(std::cin, line)) {
      std::istringstream is(line);
      Eigen::VectorXd q(model.nq);
      for (int i = 0; i < model.nq; ++i) is >> q[i];
      if (!is) continue;
      J.setZero();
      pin::computeFrameJacobian(model, data, q, tool, pin::LOCAL_WORLD_ALIGNED, J);
      pin::forwardKinematics(model, data, q);
      pin::updateFramePlacement(model, data, tool);
      const Eigen::Vector3d p = data.oMf[tool].translation();
      Eigen::JacobiSVD<Matrix6x> svd(J);
      const Eigen::VectorXd sv = svd.singularValues();
      const Eigen::Matrix<double, 6, 1> se = sigma_eig(J);
      std::cout << "{\"position\":[" << p[0] << "," << p[1] << "," << p[2] << "],\"sigma_svd\":[";
      for (int i = 0; i < 6; ++i) std::cout << (i ? "," : "") << sv[i];
      std::cout << "],\"sigma_eig\":[";
      for (int i = 0; i < 6; ++i) std::cout << (i ? "," : "") << se[i];
      std::cout << "],\"jacobian\":[";
      for (int r = 0; r < 6; ++r)
        for (int c = 0; c < model.nv; ++c) std::cout << ((r || c) ? "," : "") << J(r, c);
      std::cout << "]}\n";
    }
    return 0;
  }

  // configurations, uniform in +-180 deg, drawn before timing
  std::mt19937_64 gen(seed);
  std::uniform_real_distribution<double> uni(-M_PI, M_PI);
  Eigen::MatrixXd Q(model.nq, n);
  for (long c = 0; c < n; ++c)
    for (int i = 0; i < model.nq; ++i) Q(i, c) = uni(gen);

  double best_jac = 1e300, best_all = 1e300, best_pos = 1e300;
  double sink = 0.0, mean_s = 0.0, mean_k = 0.0;
  for (int rep = 0; rep < repeats; ++rep) {
    // 1. Jacobian alone
    auto t0 = Clock::now();
    double acc = 0.0;
    for (long c = 0; c < n; ++c) {
      pin::computeFrameJacobian(model, data, Q.col(c), tool, pin::LOCAL_WORLD_ALIGNED, J);
      acc += J(0, 1);
    }
    auto t1 = Clock::now();
    best_jac = std::min(best_jac, std::chrono::duration<double>(t1 - t0).count());
    sink += acc;

    // 2. Jacobian + eigen-solve + indices
    t0 = Clock::now();
    double ss = 0.0, sk = 0.0, sw = 0.0;
    for (long c = 0; c < n; ++c) {
      pin::computeFrameJacobian(model, data, Q.col(c), tool, pin::LOCAL_WORLD_ALIGNED, J);
      const Eigen::Matrix<double, 6, 1> sig = sigma_eig(J);
      const double s = sig[5];
      const double k = s > 0.0 ? sig[0] / s : std::numeric_limits<double>::infinity();
      ss += s;
      sk += std::min(k, 1000.0);
      sw += sig.prod();
    }
    t1 = Clock::now();
    best_all = std::min(best_all, std::chrono::duration<double>(t1 - t0).count());
    mean_s = ss / n;
    mean_k = sk / n;
    sink += sw;

    // 3. tool position only
    t0 = Clock::now();
    double ap = 0.0;
    for (long c = 0; c < n; ++c) {
      pin::forwardKinematics(model, data, Q.col(c));
      pin::updateFramePlacement(model, data, tool);
      ap += data.oMf[tool].translation()[0];
    }
    t1 = Clock::now();
    best_pos = std::min(best_pos, std::chrono::duration<double>(t1 - t0).count());
    sink += ap;
  }

  std::printf(
      "{\"tool\":\"pinocchio-cpp\",\"pinocchio_version\":\"%s\",\"eigen_version\":\"%d.%d.%d\","
      "\"n\":%ld,\"repeats\":%d,\"threads\":1,"
      "\"ns_per_config\":{\"frame_jacobian\":%.3f,\"frame_jacobian_eig_indices\":%.3f,"
      "\"fk_positions\":%.3f},"
      "\"joint_space_mean_s\":%.10g,\"joint_space_mean_k\":%.10g,\"sink\":%.6g}\n",
      PINOCCHIO_VERSION, EIGEN_WORLD_VERSION, EIGEN_MAJOR_VERSION, EIGEN_MINOR_VERSION, n, repeats,
      best_jac / n * 1e9, best_all / n * 1e9, best_pos / n * 1e9, mean_s, mean_k, sink);
  return 0;
}
