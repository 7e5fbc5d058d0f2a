// The simulated headset and the whole pipeline on it: training, calibration, mapping.
#include "facecast/capture/strain/simulator.h"

#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "facecast/capture/strain/pipeline.h"
#include "facecast/shared/arkit_curves.h"

namespace facecast::capture::strain {
namespace {

double UpperRmse(const std::vector<FaceVector>& mapped, const Recording& truth) {
  double sum = 0;
  for (std::size_t i = 0; i < mapped.size(); ++i) {
    sum += (mapped[i].head<kUpperChannelCount>() - truth.face[i].head<kUpperChannelCount>())
               .squaredNorm();
  }
  return std::sqrt(sum / (mapped.size() * kUpperChannelCount));
}

SimulatorOptions Options(int subject, int wearing) {
  SimulatorOptions o;
  o.subject = subject;
  o.wearing = wearing;
  o.seed = 7;
  return o;
}

TEST(Simulator, DeterministicPerSeedAndDifferentPerWearing) {
  const Performance p = ExpressionSequence(100, 3);
  EXPECT_NEAR(p.time_s.back(), 28, 3);
  const std::string a = FormatRecording(SimulatedHeadset(Options(0, 0)).Record(p, 1));
  const std::string b = FormatRecording(SimulatedHeadset(Options(0, 0)).Record(p, 1));
  const std::string c = FormatRecording(SimulatedHeadset(Options(0, 1)).Record(p, 1));
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  EXPECT_EQ(FormatRecording(SimulatedHeadset(Options(0, 0)).Record(FreePerformance(5, 100, 9), 2)),
            FormatRecording(SimulatedHeadset(Options(0, 0)).Record(FreePerformance(5, 100, 9), 2)));
}

TEST(Simulator, VoltsFollowTheBridgeOfTheModelledStrain) {
  SimulatorOptions o = Options(1, 2);
  o.adc_noise_v = 0;
  o.drift_microstrain = 0;
  SimulatedHeadset headset(o);
  const Performance p = FreePerformance(3, 100, 4);
  const Recording rec = headset.Record(p, 0);
  ASSERT_EQ(rec.size(), p.time_s.size());
  ASSERT_TRUE(rec.has_face() && rec.has_lower());
  for (std::size_t i = 0; i < rec.size(); i += 17) {
    const GaugeVector strain = headset.Strain(p.face[i]);
    for (int g = 0; g < kGaugeCount; ++g) {
      // Quantised to the 24-bit ADC: within half a step of the exact bridge output.
      EXPECT_LE(std::abs(rec.volts[i](g) - StrainToVoltage(strain(g), o.bridge)),
                0.5 * o.bridge.lsb_v() + 1e-18);
    }
  }
  // Strain is in the range a foam liner produces (hundreds of microstrain, never the rail).
  for (const auto& v : rec.volts) EXPECT_LT(v.cwiseAbs().maxCoeff(), 0.2 * o.bridge.full_scale_v());
}

TEST(Simulator, CalibrationLowersMappingErrorAtANewWearing) {
  const SimulatedHeadset train_wearing(Options(0, 0));
  const SimulatedHeadset new_wearing(Options(0, 1));
  const Recording train = train_wearing.Record(FreePerformance(120, 100, 1), 1);
  const Recording reference = train_wearing.Record(ExpressionSequence(100, 2), 2);
  const Recording same_test = train_wearing.Record(FreePerformance(40, 100, 3), 3);
  const Recording sequence = new_wearing.Record(ExpressionSequence(100, 4), 4);
  const Recording test = new_wearing.Record(FreePerformance(40, 100, 5), 5);
  auto trained = TrainUserModel(train, reference, {});
  ASSERT_TRUE(trained.ok()) << trained.message();
  auto calibrated = CalibrateWearing(trained->model, sequence, {});
  ASSERT_TRUE(calibrated.ok()) << calibrated.message();
  const double same = UpperRmse(MapRecording(OnlineMapper(trained->model), same_test), same_test);
  const double raw = UpperRmse(MapRecording(OnlineMapper(trained->model), test), test);
  const double cal =
      UpperRmse(MapRecording(OnlineMapper(trained->model, &calibrated->calibration), test), test);
  std::printf(
      "upper-face RMSE: same wearing %.4f, new wearing uncalibrated %.4f, calibrated %.4f "
      "(%s from %s)\n",
      same, raw, cal, TransformFormName(calibrated->calibration.form),
      StartPointName(calibrated->calibration.start));
  EXPECT_LT(cal, 0.6 * raw);
  EXPECT_LT(cal, 2.0 * same + 0.02);
  EXPECT_GT(calibrated->details.log_likelihood, calibrated->details.uncalibrated_log_likelihood);
}

// The calibration against the simulator's own ground truth: the placement change between the
// training wearing and a new one, ε₀ = P₀·P₁⁻¹·(ε₁ − o₁) + o₀, in the model's normalised space.
TEST(Simulator, CalibrationApproachesTheTruePlacementChange) {
  const SimulatedHeadset w0(Options(0, 0));
  const SimulatedHeadset w1(Options(0, 2));
  const Recording train = w0.Record(FreePerformance(120, 100, 11), 1);
  const Recording reference = w0.Record(ExpressionSequence(100, 12), 2);
  const Recording sequence = w1.Record(ExpressionSequence(100, 13), 3);
  const Recording test = w1.Record(FreePerformance(40, 100, 14), 4);
  auto trained = TrainUserModel(train, reference, {});
  ASSERT_TRUE(trained.ok()) << trained.message();
  const UserModel& model = trained->model;
  const GaugeMatrix a = w0.placement() * w1.placement().inverse();
  const GaugeVector b = w0.offset() - a * w1.offset();
  const GaugeVector mean = model.normalisation.mean, scale = model.normalisation.scale;
  WearingCalibration truth;
  truth.transform.matrix = scale.cwiseInverse().asDiagonal() * a * scale.asDiagonal();
  truth.transform.bias = scale.cwiseInverse().asDiagonal() * (a * mean + b - mean);
  auto found = CalibrateWearing(model, sequence, {});
  ASSERT_TRUE(found.ok()) << found.message();
  const double rmse_truth = UpperRmse(MapRecording(OnlineMapper(model, &truth), test), test);
  const double rmse_found =
      UpperRmse(MapRecording(OnlineMapper(model, &found->calibration), test), test);
  const double rmse_raw = UpperRmse(MapRecording(OnlineMapper(model), test), test);
  std::printf(
      "upper-face RMSE: true transform %.4f, calibrated %.4f, uncalibrated %.4f; "
      "|H − H_true| = %.3f\n",
      rmse_truth, rmse_found, rmse_raw,
      (found->calibration.transform.matrix - truth.transform.matrix).norm());
  EXPECT_LT(rmse_found, 1.5 * rmse_truth);
  EXPECT_LT(rmse_truth, 0.4 * rmse_raw);
  EXPECT_LT((found->calibration.transform.matrix - truth.transform.matrix).norm(),
            0.5 * truth.transform.matrix.norm());
}

TEST(Simulator, DisconnectedGaugeIsRejected) {
  const SimulatedHeadset headset(Options(0, 0));
  Recording rec = headset.Record(ExpressionSequence(100, 2), 2);
  Recording train = headset.Record(FreePerformance(30, 100, 1), 1);
  auto trained = TrainUserModel(train, rec, {});
  ASSERT_TRUE(trained.ok()) << trained.message();
  rec.source = "cal.csv";
  for (std::size_t i = 500; i < rec.size(); ++i)
    rec.volts[i](5) = -headset.options().bridge.full_scale_v();
  auto cal = CalibrateWearing(trained->model, rec, {});
  ASSERT_FALSE(cal.ok());
  EXPECT_NE(cal.message().find("cal.csv: row 501: column 's5'"), std::string::npos)
      << cal.message();
  EXPECT_NE(cal.message().find("disconnected"), std::string::npos) << cal.message();
}

TEST(Simulator, PerformsRecordedArkitCurves) {
  const char* assets = std::getenv("FACECAST_ASSETS_REF");
  if (!assets || !std::filesystem::exists(assets)) GTEST_SKIP() << "FACECAST_ASSETS_REF absent";
  const auto path = std::filesystem::path(assets) / "curves/livelinkface/facial.csv";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " absent";
  auto curves = LoadArkitCurves(path);
  ASSERT_TRUE(curves.ok()) << curves.message();
  const Performance p = CurvePerformance(*curves, 100);
  ASSERT_GT(p.time_s.size(), 100u);
  EXPECT_NEAR(p.time_s.back(), curves->duration_s(), 0.01);
  double brow_motion = 0;
  for (const auto& x : p.face) {
    EXPECT_GE(x.minCoeff(), 0.0);
    EXPECT_LE(x.maxCoeff(), 1.0);
    brow_motion = std::max(brow_motion, x.head<kUpperChannelCount>().maxCoeff());
  }
  EXPECT_GT(brow_motion, 0.05);
  const Recording rec = SimulatedHeadset(Options(0, 0)).Record(p, 0);
  EXPECT_EQ(rec.size(), p.time_s.size());
}

}  // namespace
}  // namespace facecast::capture::strain
