#include "facecast/capture/strain/pipeline.h"

#include <cmath>
#include <string>

#include "facecast/shared/log.h"

namespace facecast::capture::strain {
namespace {

std::vector<InputVector> Inputs(const std::vector<GaugeVector>& z, const Recording& recording) {
  std::vector<InputVector> u(z.size());
  for (std::size_t i = 0; i < z.size(); ++i) {
    u[i].head<kGaugeCount>() = z[i];
    u[i].tail<kLowerChannelCount>() =
        recording.has_lower() ? recording.lower[i] : LowerVector::Zero();
  }
  return u;
}

}  // namespace

Result<std::vector<GaugeVector>> NormalisedSignals(const Recording& recording,
                                                   const SignalNormalisation& normalisation) {
  std::vector<GaugeVector> z(recording.size());
  for (std::size_t i = 0; i < recording.size(); ++i) {
    const GaugeVector& v = recording.volts[i];
    for (int g = 0; g < kGaugeCount; ++g) {
      if (!std::isfinite(v(g))) {
        return Status::Error(recording.Where(i) + ": column 's" + std::to_string(g) +
                             "': not a finite number");
      }
      if (AtRail(v(g), normalisation.bridge)) {
        return Status::Error(recording.Where(i) + ": column 's" + std::to_string(g) +
                             "': " + std::to_string(v(g)) + " V is at the ADC rail (±" +
                             std::to_string(normalisation.bridge.full_scale_v()) +
                             " V): disconnected gauge or broken lead?");
      }
    }
    z[i] = normalisation.Normalise(v);
  }
  return z;
}

Result<TrainResult> TrainUserModel(const Recording& training, const Recording& reference,
                                   const TrainOptions& options) {
  if (!training.has_face()) {
    return Status::Error(training.source +
                         ": has no x.<name> columns: training needs the tracked full face");
  }
  if (options.linear.use_lower && !training.has_lower()) {
    return Status::Error(training.source +
                         ": has no b.<name> columns: training needs the tracked lower face");
  }
  TrainResult result;
  SignalNormalisation& n = result.model.normalisation;
  n.unit = options.unit;
  n.bridge = options.bridge;
  // The normalisation comes from the training session itself: zero mean, unit spread per gauge.
  SignalNormalisation raw = n;
  auto raw_signals = NormalisedSignals(training, raw);
  if (!raw_signals.ok()) return raw_signals.status();
  if (training.size() < 2) return Status::Error(training.source + ": too few rows to train");
  GaugeVector mean = GaugeVector::Zero();
  for (const auto& s : *raw_signals) mean += s;
  mean /= static_cast<double>(training.size());
  GaugeVector var = GaugeVector::Zero();
  for (const auto& s : *raw_signals) var += (s - mean).cwiseAbs2();
  var /= static_cast<double>(training.size());
  for (int g = 0; g < kGaugeCount; ++g) {
    if (!(var(g) > 0) || std::sqrt(var(g)) < 1e-9 * (std::abs(mean(g)) + 1e-300)) {
      return Status::Error(training.source + ": column 's" + std::to_string(g) +
                           "' is constant over the training session (stuck or disconnected "
                           "gauge?)");
    }
  }
  n.mean = mean;
  n.scale = var.cwiseSqrt();

  auto z = NormalisedSignals(training, n);
  if (!z.ok()) return z.status();
  std::vector<InputVector> u = Inputs(*z, training);
  auto linear = FitLinearMap(u, training.face, options.linear);
  if (!linear.ok()) return Status::Error(training.source + ": " + linear.message());
  result.linear = std::move(linear).value();
  result.model.t = result.linear.t;
  result.model.c = result.linear.c;
  result.model.ridge = result.linear.ridge;

  auto ref = NormalisedSignals(reference, n);
  if (!ref.ok()) return ref.status();
  auto gmm = FitGmm(*ref, options.gmm);
  if (!gmm.ok()) return Status::Error(reference.source + ": " + gmm.message());
  result.gmm = std::move(gmm).value();
  result.model.gmm = result.gmm.gmm;
  return result;
}

Result<WearingResult> CalibrateWearing(const UserModel& model, const Recording& sequence,
                                       const CalibrationOptions& options) {
  auto z = NormalisedSignals(sequence, model.normalisation);
  if (!z.ok()) return z.status();
  auto details = Calibrate(model.gmm, *z, options);
  if (!details.ok()) return Status::Error(sequence.source + ": " + details.message());
  WearingResult result;
  result.details = std::move(details).value();
  WearingCalibration& c = result.calibration;
  c.transform = result.details.transform;
  c.form = result.details.form;
  c.start = result.details.start;
  c.log_likelihood = result.details.log_likelihood;
  c.uncalibrated_log_likelihood = result.details.uncalibrated_log_likelihood;
  c.frames = result.details.frames;
  c.model_checksum = ModelChecksum(model);
  return result;
}

OnlineMapper::OnlineMapper(const UserModel& model, const WearingCalibration* calibration)
    : normalisation_(model.normalisation) {
  const AffineTransform identity;
  const AffineTransform& t = calibration ? calibration->transform : identity;
  // ẑ = H·(s − mean)/scale + h  ⇒  x = T_s·H·diag(1/scale)·s + T_b·b + c + T_s·(h − H·mean/scale)
  const GaugeVector inv_scale = normalisation_.scale.cwiseInverse();
  const GaugeMatrix h_eff = t.matrix * inv_scale.asDiagonal();
  const auto t_s = model.t.leftCols<kGaugeCount>();
  strain_map_ = t_s * h_eff;
  lower_map_ = model.t.rightCols<kLowerChannelCount>();
  offset_ = model.c + t_s * (t.bias - h_eff * normalisation_.mean);
}

void OnlineMapper::Map(const GaugeVector& volts, const LowerVector& lower, FaceVector* out) const {
  GaugeVector s;
  for (int g = 0; g < kGaugeCount; ++g) {
    s(g) = VoltageToSignal(volts(g), normalisation_.unit, normalisation_.bridge);
  }
  out->noalias() = strain_map_ * s;
  out->noalias() += lower_map_ * lower;
  *out += offset_;
  *out = out->cwiseMax(0.0).cwiseMin(1.0);
}

std::vector<FaceVector> MapRecording(const OnlineMapper& mapper, const Recording& recording) {
  std::vector<FaceVector> out(recording.size());
  const LowerVector neutral = LowerVector::Zero();
  for (std::size_t i = 0; i < recording.size(); ++i) {
    mapper.Map(recording.volts[i], recording.has_lower() ? recording.lower[i] : neutral, &out[i]);
  }
  return out;
}

}  // namespace facecast::capture::strain
