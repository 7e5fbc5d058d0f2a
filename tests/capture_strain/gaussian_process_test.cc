#include "facecast/capture/strain/gaussian_process.h"

#include <gtest/gtest.h>

#include <Eigen/LU>
#include <random>

#include "facecast/capture/strain/linear_map.h"
#include "test_util.h"

namespace facecast::capture::strain {
namespace {

struct Data {
  std::vector<InputVector> u;
  std::vector<FaceVector> x;
};

// A smooth non-linear function of the first inputs.
Data Make(std::size_t n, std::mt19937_64* rng) {
  std::normal_distribution<double> normal;
  Data d;
  for (std::size_t i = 0; i < n; ++i) {
    InputVector u = InputVector::Zero();
    for (int k = 0; k < 3; ++k) u(k) = normal(*rng);
    FaceVector x;
    for (int c = 0; c < kChannelCount; ++c) {
      x(c) = std::sin(u(0) + 0.1 * c) + 0.3 * u(1) * u(1) - 0.2 * u(2);
    }
    d.u.push_back(u);
    d.x.push_back(x);
  }
  return d;
}

TEST(GaussianProcess, PredictionMatchesTheClosedFormPosteriorMean) {
  std::mt19937_64 rng(testing::Seed(51));
  const Data d = Make(30, &rng);
  GpOptions options;
  options.max_points = 30;
  options.length_scale_factors = {1.0};
  options.noise_variances = {1e-2};
  auto gp = GaussianProcess::Fit(d.u, d.x, options);
  ASSERT_TRUE(gp.ok()) << gp.message();
  // Reference: m(u*) = ȳ + k*ᵀ (K + σn² I)⁻¹ (Y − ȳ), with the kernel's parameters, by LU.
  Eigen::MatrixXd y(30, kChannelCount);
  for (int i = 0; i < 30; ++i) y.row(i) = d.x[i].transpose();
  const Eigen::RowVectorXd mean = y.colwise().mean();
  y.rowwise() -= mean;
  const double signal = y.array().square().mean();
  const double ell = gp->length_scale();
  auto k = [&](const InputVector& a, const InputVector& b) {
    return signal * std::exp(-(a - b).squaredNorm() / (2 * ell * ell));
  };
  Eigen::MatrixXd kmat(30, 30);
  for (int i = 0; i < 30; ++i) {
    for (int j = 0; j < 30; ++j) kmat(i, j) = k(d.u[i], d.u[j]) + (i == j ? 1e-2 : 0.0);
  }
  const Eigen::MatrixXd alpha = kmat.fullPivLu().solve(y);
  const Data probe = Make(5, &rng);
  for (const auto& u : probe.u) {
    Eigen::RowVectorXd ks(30);
    for (int i = 0; i < 30; ++i) ks(i) = k(u, d.u[i]);
    const Eigen::RowVectorXd expected = ks * alpha + mean;
    EXPECT_LT((gp->Predict(u).transpose() - expected).cwiseAbs().maxCoeff(), 1e-9);
  }
}

TEST(GaussianProcess, BeatsLinearRegressionOnANonLinearFunction) {
  std::mt19937_64 rng(testing::Seed(52));
  const Data train = Make(600, &rng);
  const Data test = Make(200, &rng);
  GpOptions options;
  options.max_points = 400;
  auto gp = GaussianProcess::Fit(train.u, train.x, options);
  ASSERT_TRUE(gp.ok()) << gp.message();
  EXPECT_EQ(gp->points(), 400);
  auto linear = FitLinearMap(train.u, train.x, {});
  ASSERT_TRUE(linear.ok());
  double gp_se = 0, linear_se = 0;
  for (std::size_t i = 0; i < test.u.size(); ++i) {
    gp_se += (gp->Predict(test.u[i]) - test.x[i]).squaredNorm();
    linear_se += (linear->t * test.u[i] + linear->c - test.x[i]).squaredNorm();
  }
  EXPECT_LT(gp_se, 0.1 * linear_se);
}

TEST(GaussianProcess, RejectsBadOptions) {
  std::mt19937_64 rng(53);
  const Data d = Make(50, &rng);
  GpOptions options;
  options.noise_variances = {};
  EXPECT_FALSE(GaussianProcess::Fit(d.u, d.x, options).ok());
  EXPECT_FALSE(GaussianProcess::Fit(std::span(d.u.data(), 5), std::span(d.x.data(), 5), {}).ok());
}

}  // namespace
}  // namespace facecast::capture::strain
