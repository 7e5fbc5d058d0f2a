#include "facecast/capture/strain/calibration.h"

#include <gtest/gtest.h>

#include <Eigen/LU>
#include <random>

#include "test_util.h"

namespace facecast::capture::strain {
namespace {

using testing::RandomGmm;
using testing::Sample;

// Signals s whose true calibration is `truth`: H·s + h is distributed as the mixture.
std::vector<GaugeVector> Distort(const std::vector<GaugeVector>& z, const AffineTransform& truth) {
  std::vector<GaugeVector> s;
  const GaugeMatrix inv = truth.matrix.inverse();
  for (const auto& x : z) s.push_back(inv * (x - truth.bias));
  return s;
}

AffineTransform RandomTransform(std::mt19937_64* rng, double spread, double shift) {
  std::normal_distribution<double> normal;
  AffineTransform t;
  t.matrix =
      GaugeMatrix::Identity() + spread * GaugeMatrix::NullaryExpr([&] { return normal(*rng); });
  for (int i = 0; i < kGaugeCount; ++i) t.matrix(i, i) *= std::exp(0.3 * normal(*rng));
  t.bias = shift * GaugeVector::NullaryExpr([&] { return normal(*rng); });
  return t;
}

TEST(Calibration, GradientMatchesFiniteDifferences) {
  std::mt19937_64 rng(testing::Seed(31));
  Gmm gmm = RandomGmm(8, 1.5, &rng);
  const auto s = Sample(gmm, 300, &rng);
  AffineTransform t = RandomTransform(&rng, 0.1, 0.3);
  GaugeMatrix g_matrix;
  GaugeVector g_bias;
  CalibrationObjective(gmm, s, t, &g_matrix, &g_bias);
  const double h = 1e-6;
  for (int i = 0; i < kGaugeCount; ++i) {
    for (int j = 0; j < kGaugeCount; ++j) {
      AffineTransform plus = t, minus = t;
      plus.matrix(i, j) += h;
      minus.matrix(i, j) -= h;
      const double fd = (CalibrationObjective(gmm, s, plus, nullptr, nullptr) -
                         CalibrationObjective(gmm, s, minus, nullptr, nullptr)) /
                        (2 * h);
      EXPECT_NEAR(g_matrix(i, j), fd, 1e-5 * std::max(1.0, std::abs(fd))) << i << "," << j;
    }
    AffineTransform plus = t, minus = t;
    plus.bias(i) += h;
    minus.bias(i) -= h;
    const double fd = (CalibrationObjective(gmm, s, plus, nullptr, nullptr) -
                       CalibrationObjective(gmm, s, minus, nullptr, nullptr)) /
                      (2 * h);
    EXPECT_NEAR(g_bias(i), fd, 1e-5 * std::max(1.0, std::abs(fd))) << i;
  }
}

TEST(Calibration, RecoversKnownFullDistortionWithMonotoneLikelihood) {
  std::mt19937_64 rng(testing::Seed(32));
  Gmm gmm = RandomGmm(8, 2.0, &rng);
  const AffineTransform truth = RandomTransform(&rng, 0.15, 1.0);
  const auto s = Distort(Sample(gmm, 3000, &rng), truth);
  CalibrationOptions options;
  options.form = TransformForm::kFull;
  options.off_diagonal_penalty = 0;  // Plain ML: the truth maximises the expected likelihood.
  auto result = Calibrate(gmm, s, options);
  ASSERT_TRUE(result.ok()) << result.message();
  for (std::size_t i = 1; i < result->history.size(); ++i) {
    EXPECT_GE(result->history[i], result->history[i - 1] - 1e-12) << "iteration " << i;
  }
  EXPECT_GT(result->log_likelihood, result->uncalibrated_log_likelihood);
  EXPECT_LT((result->transform.matrix - truth.matrix).norm() / truth.matrix.norm(), 0.05);
  EXPECT_LT((result->transform.bias - truth.bias).norm(), 0.1 * (1 + truth.bias.norm()));
  EXPECT_EQ(result->starts.size(), 2u);
  // The likelihood at the truth is no better than what was found (up to sampling).
  const double at_truth = CalibrationObjective(gmm, s, truth, nullptr, nullptr) / s.size();
  EXPECT_GE(result->log_likelihood, at_truth - 1e-6);
}

TEST(Calibration, OffDiagonalPenaltyShrinksCrossTermsAndStaysMonotone) {
  std::mt19937_64 rng(testing::Seed(37));
  Gmm gmm = RandomGmm(8, 2.0, &rng);
  const AffineTransform truth = RandomTransform(&rng, 0.15, 1.0);
  const auto s = Distort(Sample(gmm, 1500, &rng), truth);
  auto off_diagonal = [](const GaugeMatrix& h) {
    return std::sqrt(h.squaredNorm() - h.diagonal().squaredNorm());
  };
  CalibrationOptions options;
  options.form = TransformForm::kFull;
  options.off_diagonal_penalty = 0;
  auto ml = Calibrate(gmm, s, options);
  options.off_diagonal_penalty = 100;
  auto map = Calibrate(gmm, s, options);
  ASSERT_TRUE(ml.ok() && map.ok());
  for (std::size_t i = 1; i < map->history.size(); ++i) {
    EXPECT_GE(map->history[i], map->history[i - 1] - 1e-12) << "iteration " << i;
  }
  EXPECT_LT(off_diagonal(map->transform.matrix), 0.5 * off_diagonal(ml->transform.matrix));
  // The penalised objective reported is the likelihood minus the penalty.
  const GaugeMatrix& h = map->transform.matrix;
  const double penalty = 0.5 * 100 * (h.squaredNorm() - h.diagonal().squaredNorm());
  EXPECT_NEAR(map->log_likelihood,
              CalibrationObjective(gmm, s, map->transform, nullptr, nullptr) / s.size() - penalty,
              1e-6);
}

TEST(Calibration, MomentMatchedStartRescuesFarShifts) {
  std::mt19937_64 rng(testing::Seed(33));
  Gmm gmm = RandomGmm(8, 1.0, &rng);
  AffineTransform truth;
  truth.matrix = GaugeMatrix::Identity() * 0.5;  // Signals twice as large...
  truth.bias = GaugeVector::Constant(-6.0);      // ...and shifted by several mixture widths.
  const auto s = Distort(Sample(gmm, 2000, &rng), truth);
  CalibrationOptions options;
  options.form = TransformForm::kFull;
  options.off_diagonal_penalty = 0;
  auto result = Calibrate(gmm, s, options);
  ASSERT_TRUE(result.ok()) << result.message();
  EXPECT_LT((result->transform.matrix - truth.matrix).norm() / truth.matrix.norm(), 0.05);
  ASSERT_EQ(result->starts.size(), 2u);
  EXPECT_GE(result->log_likelihood, result->starts[0].log_likelihood);
  EXPECT_GE(result->log_likelihood, result->starts[1].log_likelihood);
}

TEST(Calibration, UpdateNeverLowersAuxiliary) {
  std::mt19937_64 rng(testing::Seed(34));
  Gmm gmm = RandomGmm(8, 1.5, &rng);
  const auto s = Distort(Sample(gmm, 1000, &rng), RandomTransform(&rng, 0.1, 0.5));
  for (TransformForm form :
       {TransformForm::kFull, TransformForm::kDiagonal, TransformForm::kBiasOnly}) {
    AffineTransform t;
    for (int it = 0; it < 5; ++it) {
      CmllrAccumulator stats(gmm.size());
      for (const auto& x : s) stats.Accumulate(gmm, t, x);
      auto step = UpdateCmllr(stats, gmm, form, &t);
      ASSERT_TRUE(step.ok()) << step.message();
      EXPECT_GE(step->auxiliary_change, 0.0);
    }
    if (form == TransformForm::kBiasOnly) {
      EXPECT_EQ(t.matrix, GaugeMatrix::Identity());
    }
    if (form == TransformForm::kDiagonal) {
      EXPECT_EQ((t.matrix - GaugeMatrix(t.matrix.diagonal().asDiagonal())).norm(), 0.0);
    }
  }
}

TEST(Calibration, RestrictedFormsRecoverTheirDistortionsAndAreChosenByLength) {
  std::mt19937_64 rng(testing::Seed(35));
  Gmm gmm = RandomGmm(8, 2.0, &rng);
  AffineTransform diagonal;
  diagonal.matrix = GaugeVector(0.8, 1.2, 0.9, 1.1, 1.3, 0.7, 1.0, 0.95).asDiagonal();
  diagonal.bias = GaugeVector::LinSpaced(-1, 1);
  const auto s = Distort(Sample(gmm, 3000, &rng), diagonal);
  CalibrationOptions options;
  options.form = TransformForm::kDiagonal;
  auto diag = Calibrate(gmm, s, options);
  ASSERT_TRUE(diag.ok()) << diag.message();
  EXPECT_LT((diag->transform.matrix - diagonal.matrix).norm(), 0.06);
  EXPECT_LT((diag->transform.bias - diagonal.bias).norm(), 0.15);

  AffineTransform shift;
  shift.bias = GaugeVector::LinSpaced(-0.5, 0.7);
  const auto b = Distort(Sample(gmm, 2000, &rng), shift);
  options.form = TransformForm::kBiasOnly;
  auto bias = Calibrate(gmm, b, options);
  ASSERT_TRUE(bias.ok()) << bias.message();
  EXPECT_EQ(bias->transform.matrix, GaugeMatrix::Identity());
  EXPECT_LT((bias->transform.bias - shift.bias).norm(), 0.1);

  CalibrationOptions automatic;
  auto form_of = [&](std::size_t n) {
    auto r = Calibrate(gmm, std::span(s.data(), n), automatic);
    EXPECT_TRUE(r.ok()) << r.message();
    EXPECT_TRUE(r->form_automatic);
    return r->form;
  };
  EXPECT_EQ(form_of(100), TransformForm::kBiasOnly);
  EXPECT_EQ(form_of(300), TransformForm::kDiagonal);
  EXPECT_EQ(form_of(600), TransformForm::kFull);
}

TEST(Calibration, BadSequencesAreClearErrors) {
  std::mt19937_64 rng(testing::Seed(36));
  Gmm gmm = RandomGmm(8, 2.0, &rng);
  auto s = Sample(gmm, 600, &rng);
  CalibrationOptions options;
  auto too_short = Calibrate(gmm, std::span(s.data(), 20), options);
  ASSERT_FALSE(too_short.ok());
  EXPECT_NE(too_short.message().find("too short"), std::string::npos) << too_short.message();
  options.form = TransformForm::kFull;
  auto short_full = Calibrate(gmm, std::span(s.data(), 200), options);
  ASSERT_FALSE(short_full.ok());
  EXPECT_NE(short_full.message().find("full"), std::string::npos) << short_full.message();
  auto constant = s;
  for (auto& x : constant) x(4) = 0.25;
  auto stuck = Calibrate(gmm, constant, {});
  ASSERT_FALSE(stuck.ok());
  EXPECT_NE(stuck.message().find("gauge s4 is constant"), std::string::npos) << stuck.message();
  auto nan = s;
  nan[99](1) = NAN;
  auto bad = Calibrate(gmm, nan, {});
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("frame 99, gauge s1"), std::string::npos) << bad.message();
}

}  // namespace
}  // namespace facecast::capture::strain
