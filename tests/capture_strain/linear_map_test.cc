#include "facecast/capture/strain/linear_map.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <random>

#include "test_util.h"

namespace facecast::capture::strain {
namespace {

struct Data {
  MapMatrix t;
  FaceVector c;
  std::vector<InputVector> u;
  std::vector<FaceVector> x;
};

Data Make(std::size_t n, double noise, std::uint64_t seed) {
  std::mt19937_64 rng(testing::Seed(seed));
  std::normal_distribution<double> normal;
  Data d;
  d.t = MapMatrix::NullaryExpr([&] { return normal(rng); });
  d.c = FaceVector::NullaryExpr([&] { return normal(rng); });
  for (std::size_t i = 0; i < n; ++i) {
    InputVector u = InputVector::NullaryExpr([&] { return normal(rng); });
    d.u.push_back(u);
    d.x.push_back(d.t * u + d.c + noise * FaceVector::NullaryExpr([&] { return normal(rng); }));
  }
  return d;
}

TEST(LinearMap, RecoversKnownMapExactlyOnNoiselessData) {
  Data d = Make(400, 0.0, 11);
  auto fit = FitLinearMap(d.u, d.x, {});
  ASSERT_TRUE(fit.ok()) << fit.message();
  EXPECT_LT((fit->t - d.t).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_LT((fit->c - d.c).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_LT(fit->train_rmse, 1e-11);
  EXPECT_EQ(fit->rank, kInputCount + 1);
}

TEST(LinearMap, RidgeMatchesNormalEquations) {
  Data d = Make(300, 0.3, 12);
  LinearFitOptions options;
  options.ridge = 0.05;
  auto fit = FitLinearMap(d.u, d.x, options);
  ASSERT_TRUE(fit.ok()) << fit.message();
  // Independent reference: (ZᵀZ + N·λ·D)·θ = ZᵀX with Z = [u 1] and D = diag(1,…,1,0).
  const int p = kInputCount + 1;
  Eigen::MatrixXd ztz = Eigen::MatrixXd::Zero(p, p);
  Eigen::MatrixXd ztx = Eigen::MatrixXd::Zero(p, kChannelCount);
  for (std::size_t i = 0; i < d.u.size(); ++i) {
    Eigen::VectorXd z(p);
    z << d.u[i], 1.0;
    ztz += z * z.transpose();
    ztx += z * d.x[i].transpose();
  }
  for (int j = 0; j < kInputCount; ++j) ztz(j, j) += d.u.size() * options.ridge;
  const Eigen::MatrixXd theta = ztz.ldlt().solve(ztx);
  EXPECT_LT((fit->t - theta.topRows(kInputCount).transpose()).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((fit->c - theta.row(kInputCount).transpose()).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(LinearMap, CrossValidationPrefersSmallRidgeOnCleanDataAndLargeOnFewNoisyFrames) {
  LinearFitOptions options;
  options.ridge_candidates = {0.0, 1e-3, 1e-1, 10.0};
  Data clean = Make(1000, 0.01, 13);
  auto fit = FitLinearMap(clean.u, clean.x, options);
  ASSERT_TRUE(fit.ok()) << fit.message();
  EXPECT_LE(fit->ridge, 1e-3);
  ASSERT_EQ(fit->cv_mse.size(), 4u);
  EXPECT_LT(fit->cv_mse[0], fit->cv_mse[3]);
  // Few frames, signal weak against noise: shrinkage wins.
  Data noisy = Make(200, 20.0, 14);
  auto shrunk = FitLinearMap(noisy.u, noisy.x, options);
  ASSERT_TRUE(shrunk.ok()) << shrunk.message();
  EXPECT_GE(shrunk->ridge, 1e-1);
}

TEST(LinearMap, UnusedInputsStayZero) {
  Data d = Make(300, 0.0, 15);
  LinearFitOptions options;
  options.use_lower = false;
  auto fit = FitLinearMap(d.u, d.x, options);
  ASSERT_TRUE(fit.ok()) << fit.message();
  EXPECT_EQ(fit->t.rightCols<kLowerChannelCount>().cwiseAbs().maxCoeff(), 0.0);
  EXPECT_GT(fit->t.leftCols<kGaugeCount>().cwiseAbs().maxCoeff(), 0.0);
}

TEST(LinearMap, BadInputsAreRejected) {
  Data d = Make(20, 0.0, 16);
  auto few = FitLinearMap(d.u, d.x, {});
  ASSERT_FALSE(few.ok());
  EXPECT_NE(few.message().find("too few"), std::string::npos) << few.message();
  Data e = Make(100, 0.0, 17);
  e.u[5](3) = std::nan("");
  auto nan = FitLinearMap(e.u, e.x, {});
  ASSERT_FALSE(nan.ok());
  EXPECT_NE(nan.message().find("frame 5"), std::string::npos) << nan.message();
  LinearFitOptions bad;
  bad.ridge = -1;
  EXPECT_FALSE(FitLinearMap(e.u, e.x, bad).ok());
}

}  // namespace
}  // namespace facecast::capture::strain
