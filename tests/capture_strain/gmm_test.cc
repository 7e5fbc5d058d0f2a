#include "facecast/capture/strain/gmm.h"

#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cmath>
#include <random>

#include "test_util.h"

namespace facecast::capture::strain {
namespace {

using testing::RandomGmm;
using testing::Sample;

TEST(Gmm, DensityMatchesClosedForm) {
  std::mt19937_64 rng(testing::Seed(21));
  Gmm gmm = RandomGmm(3, 2.0, &rng);
  const GaugeVector x = Sample(gmm, 1, &rng)[0];
  double p = 0;
  for (const auto& c : gmm.components()) {
    const GaugeVector d = x - c.mean;
    p += c.weight * std::exp(-0.5 * d.dot(c.covariance.inverse() * d)) /
         std::sqrt(std::pow(2 * M_PI, kGaugeCount) * c.covariance.determinant());
  }
  EXPECT_NEAR(gmm.LogLikelihood(x), std::log(p), 1e-10);
  std::vector<double> gamma(3);
  EXPECT_NEAR(gmm.Posteriors(x, gamma.data()), std::log(p), 1e-10);
  EXPECT_NEAR(gamma[0] + gamma[1] + gamma[2], 1.0, 1e-12);
}

TEST(Gmm, EmRecoversKnownMixtureAndNeverDecreasesLikelihood) {
  std::mt19937_64 rng(testing::Seed(22));
  Gmm truth = RandomGmm(4, 4.0, &rng);
  const auto data = Sample(truth, 8000, &rng);
  GmmFitOptions options;
  options.components = 4;
  options.restarts = 3;
  options.seed = 5;
  auto fit = FitGmm(data, options);
  ASSERT_TRUE(fit.ok()) << fit.message();
  for (std::size_t i = 1; i < fit->history.size(); ++i) {
    EXPECT_GE(fit->history[i], fit->history[i - 1] - 1e-12) << "iteration " << i;
  }
  EXPECT_EQ(fit->termination, Termination::kConverged);
  for (const auto& t : truth.components()) {
    int best = 0;
    for (int m = 1; m < fit->gmm.size(); ++m) {
      if ((fit->gmm.component(m).mean - t.mean).norm() <
          (fit->gmm.component(best).mean - t.mean).norm()) {
        best = m;
      }
    }
    const auto& f = fit->gmm.component(best);
    EXPECT_NEAR(f.weight, t.weight, 0.02);
    EXPECT_LT((f.mean - t.mean).norm(), 0.2);
    EXPECT_LT((f.covariance - t.covariance).norm() / t.covariance.norm(), 0.15);
  }
  // The fitted likelihood is at least the truth's (it is the maximiser on this sample).
  double truth_ll = 0;
  for (const auto& x : data) truth_ll += truth.LogLikelihood(x);
  EXPECT_GE(fit->log_likelihood, truth_ll / data.size() - 1e-9);
}

TEST(Gmm, AccumulatorUpdateReportsNonNegativeChangeAndMergeEqualsOnePass) {
  std::mt19937_64 rng(testing::Seed(23));
  Gmm truth = RandomGmm(8, 1.0, &rng);
  const auto data = Sample(truth, 2000, &rng);
  // The start must satisfy the floor (EM maximises over the floored set).
  std::vector<GmmComponent> start = RandomGmm(8, 1.0, &rng).components();
  for (auto& c : start) c.covariance += 0.25 * GaugeMatrix::Identity();
  Gmm gmm = Gmm::Create(start).value();
  GmmUpdateOptions update;
  update.variance_floor = 0.2;  // High enough to bind: floors must not break monotonicity.
  double previous = -INFINITY;
  int floored = 0;
  for (int it = 0; it < 30; ++it) {
    GmmAccumulator all(8), first(8), second(8);
    for (std::size_t i = 0; i < data.size(); ++i) {
      all.Accumulate(gmm, data[i]);
      (i < 700 ? first : second).Accumulate(gmm, data[i]);
    }
    first.Merge(second);
    EXPECT_NEAR(first.log_likelihood(), all.log_likelihood(), 1e-6);
    EXPECT_NEAR((first.second(3) - all.second(3)).norm(), 0.0, 1e-8);
    EXPECT_GE(all.log_likelihood(), previous - 1e-9) << "iteration " << it;
    previous = all.log_likelihood();
    auto result = UpdateGmm(all, update, &gmm);
    ASSERT_TRUE(result.ok()) << result.message();
    EXPECT_GE(result->auxiliary_change, -1e-9);
    floored += result->floored_eigenvalues;
  }
  EXPECT_GT(floored, 0);
}

TEST(Gmm, RejectsBadInput) {
  std::vector<GaugeVector> few(20, GaugeVector::Ones());
  auto short_fit = FitGmm(few, {});
  ASSERT_FALSE(short_fit.ok());
  EXPECT_NE(short_fit.message().find("too few"), std::string::npos);
  std::vector<GaugeVector> constant(200, GaugeVector::Ones());
  EXPECT_FALSE(FitGmm(constant, {}).ok());
  std::mt19937_64 rng(24);
  auto data = Sample(RandomGmm(2, 1, &rng), 200, &rng);
  data[17](2) = NAN;
  auto nan = FitGmm(data, {});
  ASSERT_FALSE(nan.ok());
  EXPECT_NE(nan.message().find("frame 17"), std::string::npos) << nan.message();
  GmmComponent bad;
  bad.weight = 1.0;
  bad.covariance(0, 0) = -1;
  EXPECT_FALSE(Gmm::Create({bad}).ok());
}

}  // namespace
}  // namespace facecast::capture::strain
