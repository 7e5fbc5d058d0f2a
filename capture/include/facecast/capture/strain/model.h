// The per-user model and the per-wearing calibration, and their files (formats in
// capture/strain/README.md): line-oriented text, a magic word and a format version on the first
// line, every number written to round-trip exactly, and an FNV-1a checksum of everything above the
// last line, so that a truncated or edited file is rejected rather than half-read. Files are
// written atomically.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

#include "facecast/capture/strain/bridge.h"
#include "facecast/capture/strain/calibration.h"
#include "facecast/capture/strain/gmm.h"
#include "facecast/capture/strain/types.h"
#include "facecast/shared/channels.h"
#include "facecast/shared/status.h"

namespace facecast::capture::strain {

inline constexpr int kModelFormatVersion = 1;
inline constexpr int kCalibrationFormatVersion = 1;

// How bridge volts become the normalised signals the model works in:
// z = (VoltageToSignal(v, unit) − mean) / scale, per gauge.
struct SignalNormalisation {
  SignalUnit unit = SignalUnit::kStrain;
  BridgeConfig bridge;
  GaugeVector mean = GaugeVector::Zero();
  GaugeVector scale = GaugeVector::Ones();

  GaugeVector Normalise(const GaugeVector& volts) const;  // Allocation-free.
};

struct UserModel {
  SchemaId schema = kFace28Schema;
  SignalNormalisation normalisation;
  MapMatrix t = MapMatrix::Zero();  // x = T·[z; b] + c
  FaceVector c = FaceVector::Zero();
  double ridge = 0;
  Gmm gmm;  // Over z, from the end-of-training expression sequence.
};

struct WearingCalibration {
  AffineTransform transform;  // ẑ = H·z + h in normalised signal space.
  TransformForm form = TransformForm::kFull;
  StartPoint start = StartPoint::kIdentity;
  double log_likelihood = 0;  // Per frame, after calibration.
  double uncalibrated_log_likelihood = 0;
  std::uint64_t frames = 0;
  std::uint64_t model_checksum = 0;  // The model it was made for.
};

std::string FormatUserModel(const UserModel& model);
Result<UserModel> ParseUserModel(std::string_view text, const std::string& source);
Status SaveUserModel(const std::filesystem::path& path, const UserModel& model);
Result<UserModel> LoadUserModel(const std::filesystem::path& path);
// The checksum a model file carries (of its formatted text).
std::uint64_t ModelChecksum(const UserModel& model);
// FNV-1a 64 of a file's body (every line above the final `checksum` line, newlines included).
std::uint64_t TextChecksum(std::string_view text);

std::string FormatCalibration(const WearingCalibration& calibration);
Result<WearingCalibration> ParseCalibration(std::string_view text, const std::string& source);
Status SaveCalibration(const std::filesystem::path& path, const WearingCalibration& calibration);
Result<WearingCalibration> LoadCalibration(const std::filesystem::path& path);
// An error when `calibration` was made for another model (its model checksum differs).
Status CheckCalibrationMatches(const UserModel& model, const WearingCalibration& calibration,
                               const std::string& calibration_source);

}  // namespace facecast::capture::strain
