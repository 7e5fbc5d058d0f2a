#include "facecast/capture/strain/model.h"

#include <gtest/gtest.h>

#include <cinttypes>
#include <filesystem>
#include <random>

#include "facecast/capture/strain/pipeline.h"
#include "facecast/shared/files.h"
#include "test_util.h"

namespace facecast::capture::strain {
namespace {

UserModel RandomModel(std::uint64_t seed) {
  std::mt19937_64 rng(testing::Seed(seed));
  std::normal_distribution<double> normal;
  UserModel m;
  m.normalisation.mean = GaugeVector::NullaryExpr([&] { return 1e-4 * normal(rng); });
  m.normalisation.scale = GaugeVector::NullaryExpr([&] { return 1e-4 * (2 + normal(rng) * 0.1); });
  m.t = MapMatrix::NullaryExpr([&] { return normal(rng); });
  m.c = FaceVector::NullaryExpr([&] { return normal(rng); });
  m.ridge = 1e-3;
  m.gmm = testing::RandomGmm(8, 1.0, &rng);
  return m;
}

// Replaces the body's first line and re-signs the file, as a newer or foreign writer would.
std::string Resign(std::string text, const std::string& from, const std::string& to) {
  text.replace(text.find(from), from.size(), to);
  text.resize(text.rfind("checksum "));
  char line[40];
  std::snprintf(line, sizeof line, "checksum %016" PRIx64 "\n", TextChecksum(text));
  return text + line;
}

TEST(ModelFile, RoundTripIsExact) {
  const UserModel m = RandomModel(41);
  auto back = ParseUserModel(FormatUserModel(m), "m.model");
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_EQ(back->t, m.t);
  EXPECT_EQ(back->c, m.c);
  EXPECT_EQ(back->normalisation.mean, m.normalisation.mean);
  EXPECT_EQ(back->normalisation.scale, m.normalisation.scale);
  EXPECT_EQ(back->ridge, m.ridge);
  ASSERT_EQ(back->gmm.size(), m.gmm.size());
  for (int i = 0; i < m.gmm.size(); ++i) {
    EXPECT_EQ(back->gmm.component(i).weight, m.gmm.component(i).weight);
    EXPECT_EQ(back->gmm.component(i).mean, m.gmm.component(i).mean);
    EXPECT_EQ(back->gmm.component(i).covariance, m.gmm.component(i).covariance);
  }
  EXPECT_EQ(ModelChecksum(*back), ModelChecksum(m));
}

TEST(ModelFile, SavedAtomicallyAndLoaded) {
  const auto dir = std::filesystem::temp_directory_path() / "facecast_strain_model_test";
  std::filesystem::create_directories(dir);
  const UserModel m = RandomModel(42);
  ASSERT_TRUE(SaveUserModel(dir / "u.model", m).ok());
  auto back = LoadUserModel(dir / "u.model");
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_EQ(back->t, m.t);
  auto missing = LoadUserModel(dir / "absent.model");
  EXPECT_FALSE(missing.ok());
  std::filesystem::remove_all(dir);
}

TEST(ModelFile, CorruptTruncatedAndMismatchedFilesAreRejected) {
  const std::string text = FormatUserModel(RandomModel(43));
  std::string corrupt = text;
  corrupt[text.find("row ") + 5] ^= 1;  // One digit changed.
  auto c = ParseUserModel(corrupt, "m.model");
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.message().find("checksum mismatch"), std::string::npos) << c.message();

  auto t = ParseUserModel(text.substr(0, text.size() / 2), "m.model");
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.message().find("m.model"), std::string::npos) << t.message();

  auto v =
      ParseUserModel(Resign(text, "facecast-strain-model 1", "facecast-strain-model 2"), "m.model");
  ASSERT_FALSE(v.ok());
  EXPECT_NE(v.message().find("m.model:1: format version 2"), std::string::npos) << v.message();

  auto s = ParseUserModel(Resign(text, "schema 1 1", "schema 1 2"), "m.model");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("schema"), std::string::npos) << s.message();

  auto w = ParseUserModel(Resign(text, "\nridge ", "\nridges "), "m.model");
  ASSERT_FALSE(w.ok());
  EXPECT_NE(w.message().find("m.model:7: expected 'ridge', got 'ridges'"), std::string::npos)
      << w.message();

  auto cal = ParseCalibration(text, "m.model");  // A model is not a calibration.
  ASSERT_FALSE(cal.ok());
  EXPECT_NE(cal.message().find("facecast-strain-calibration"), std::string::npos) << cal.message();
}

TEST(CalibrationFile, RoundTripAndModelMatch) {
  const UserModel m = RandomModel(44);
  WearingCalibration cal;
  cal.transform.matrix = GaugeMatrix::Identity() * 1.25;
  cal.transform.matrix(2, 5) = 0.125;
  cal.transform.bias = GaugeVector::LinSpaced(-1, 1);
  cal.form = TransformForm::kDiagonal;
  cal.start = StartPoint::kMomentMatched;
  cal.frames = 2100;
  cal.log_likelihood = -3.5;
  cal.uncalibrated_log_likelihood = -40.25;
  cal.model_checksum = ModelChecksum(m);
  auto back = ParseCalibration(FormatCalibration(cal), "w.calib");
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_EQ(back->transform.matrix, cal.transform.matrix);
  EXPECT_EQ(back->transform.bias, cal.transform.bias);
  EXPECT_EQ(back->form, cal.form);
  EXPECT_EQ(back->start, cal.start);
  EXPECT_EQ(back->frames, cal.frames);
  EXPECT_EQ(back->model_checksum, cal.model_checksum);
  EXPECT_TRUE(CheckCalibrationMatches(m, *back, "w.calib").ok());
  auto other = CheckCalibrationMatches(RandomModel(45), *back, "w.calib");
  ASSERT_FALSE(other.ok());
  EXPECT_NE(other.message().find("made for model"), std::string::npos);
}

TEST(OnlineMapper, MatchesTheDefiningFormulaAndClamps) {
  const UserModel m = RandomModel(46);
  WearingCalibration cal;
  std::mt19937_64 rng(47);
  std::normal_distribution<double> normal;
  cal.transform.matrix =
      GaugeMatrix::Identity() + 0.1 * GaugeMatrix::NullaryExpr([&] { return normal(rng); });
  cal.transform.bias = GaugeVector::NullaryExpr([&] { return 0.3 * normal(rng); });
  OnlineMapper mapper(m, &cal);
  int clamped = 0;
  for (int i = 0; i < 50; ++i) {
    GaugeVector volts;
    for (int g = 0; g < kGaugeCount; ++g) {
      volts(g) = StrainToVoltage(m.normalisation.mean(g) + m.normalisation.scale(g) * normal(rng),
                                 m.normalisation.bridge);
    }
    const LowerVector b = LowerVector::NullaryExpr([&] { return 0.5 + 0.2 * normal(rng); });
    FaceVector x;
    mapper.Map(volts, b, &x);
    // x = clamp(T·[H·z + h; b] + c, 0, 1), z the normalised strain.
    InputVector u;
    u << cal.transform.Apply(m.normalisation.Normalise(volts)), b;
    const FaceVector expected = (m.t * u + m.c).cwiseMax(0.0).cwiseMin(1.0);
    EXPECT_LT((x - expected).cwiseAbs().maxCoeff(), 1e-9);
    clamped +=
        static_cast<int>((expected.array() == 0.0).count() + (expected.array() == 1.0).count());
  }
  EXPECT_GT(clamped, 0);
}

}  // namespace
}  // namespace facecast::capture::strain
