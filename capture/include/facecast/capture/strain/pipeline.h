// The three jobs of the upper-face capture, from recordings to results:
//   TrainUserModel     once per person: linear map by least squares + GMM of the expression
//   sequence; CalibrateWearing   each time the headset goes on: CMLLR of the same sequence against
//   that GMM; OnlineMapper       per strain sample: x = clamp(T·[H·z + h; b] + c, 0, 1).
#pragma once

#include <span>
#include <vector>

#include "facecast/capture/strain/calibration.h"
#include "facecast/capture/strain/gmm.h"
#include "facecast/capture/strain/linear_map.h"
#include "facecast/capture/strain/model.h"
#include "facecast/capture/strain/recording.h"
#include "facecast/capture/strain/types.h"
#include "facecast/shared/status.h"

namespace facecast::capture::strain {

// The recording's gauge signals, normalised. Errors name the file line and gauge: a reading at the
// ADC rail (a disconnected gauge or broken lead).
Result<std::vector<GaugeVector>> NormalisedSignals(const Recording& recording,
                                                   const SignalNormalisation& normalisation);

struct TrainOptions {
  SignalUnit unit = SignalUnit::kStrain;
  BridgeConfig bridge;
  LinearFitOptions linear;
  GmmFitOptions gmm;
};

struct TrainResult {
  UserModel model;
  LinearFitResult linear;
  GmmFitResult gmm;
};

// `training` needs x.* (and b.* unless linear.use_lower is false); `reference` is the
// end-of-training expression sequence (only its gauges are used).
Result<TrainResult> TrainUserModel(const Recording& training, const Recording& reference,
                                   const TrainOptions& options);

struct WearingResult {
  WearingCalibration calibration;
  CalibrationResult details;
};

Result<WearingResult> CalibrateWearing(const UserModel& model, const Recording& sequence,
                                       const CalibrationOptions& options);

// The real-time mapping, with the normalisation, calibration and T folded together at construction:
// per sample, eight bridge-to-signal conversions and two small fixed-size products. Map() allocates
// nothing and is const, so one mapper may serve several threads.
class OnlineMapper {
 public:
  explicit OnlineMapper(const UserModel& model, const WearingCalibration* calibration = nullptr);
  void Map(const GaugeVector& volts, const LowerVector& lower, FaceVector* out) const;

 private:
  SignalNormalisation normalisation_;
  Eigen::Matrix<double, kChannelCount, kGaugeCount> strain_map_;  // T_s·H·diag(1/scale)
  Eigen::Matrix<double, kChannelCount, kLowerChannelCount> lower_map_;
  FaceVector offset_;
};

// Maps every row; a recording without b.* is mapped with a neutral lower face (zeros).
std::vector<FaceVector> MapRecording(const OnlineMapper& mapper, const Recording& recording);

}  // namespace facecast::capture::strain
