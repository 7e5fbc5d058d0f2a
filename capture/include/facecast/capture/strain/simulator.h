// The simulated headset: a synthetic participant whose recordings have exactly the format the real
// acquisition path produces (bridge volts at 100 Hz, plus the camera's lower face and the ground
// truth).
//
// The chain, per sample (all of it seeded and deterministic; the same seed gives the same bytes):
//   face weights x(t) ∈ [0,1]^28          a Performance: scripted expression sequence, a free
//                                         performance, or recorded ARKit curves
//   subject strain   ε_f = S·x_upper + X·x_lower,  ε_f += k⊙ε_f²/ε0      (per subject: which gauge
//                                         feels which channel, cross-talk from jaw and cheeks, a
//                                         mild non-linearity)
//   wearing          ε = G·C·ε_f + o + drift(t)                             (per wearing: gains,
//                                         cross-talk between neighbouring gauges, offsets as large
//                                         as the signal; slow baseline drift)
//   bridge           v = Vex·(−(GF·ε/4)/(1+GF·ε/2)) + noise, quantised to the 24-bit ADC
//   camera           b = clamp(x_lower + tracking noise, 0, 1)
#pragma once

#include <cstdint>
#include <vector>

#include "facecast/capture/strain/bridge.h"
#include "facecast/capture/strain/recording.h"
#include "facecast/capture/strain/types.h"
#include "facecast/shared/arkit_curves.h"

namespace facecast::capture::strain {

struct Performance {
  std::vector<double> time_s;
  std::vector<FaceVector> face;  // Ground-truth weights, kChannels order.
};

// The end-of-training / calibration sequence: neutral, smile, surprise, sadness, anger, puff, left
// and right brow raise, left and right wink, neutral — each held about 2 s with smooth transitions
// (about 28 s), intensities and timing jittered per take by `seed`. The asymmetric poses are there
// so that every gauge direction moves: a sequence of symmetric expressions leaves the left-right
// differences unobserved and the full calibration transform undetermined along them.
Performance ExpressionSequence(double rate_hz, std::uint64_t seed);
// A free performance: random blends of the expressions, independent brow/cheek movements and
// speech-like jaw and mouth motion, for `duration_s`.
Performance FreePerformance(double duration_s, double rate_hz, std::uint64_t seed);
// Recorded ARKit curves resampled at `rate_hz` (channels the file lacks stay at 0).
Performance CurvePerformance(const ArkitCurves& curves, double rate_hz);

// The seed of one take of a participant (what: 1 free performance, 2 expression sequence, 3 test
// performance), so that the CLI and the evaluation perform the same takes for the same seed.
std::uint64_t TakeSeed(std::uint64_t seed, int subject, int wearing, int what);

struct SimulatorOptions {
  int subject = 0;
  int wearing = 0;
  std::uint64_t seed = 1;
  double rate_hz = 100;
  BridgeConfig bridge;
  double adc_noise_v = 1e-6;        // White noise at the ADC input, volts rms.
  double drift_microstrain = 15;    // Amplitude scale of the slow baseline drift.
  double offset_microstrain = 500;  // Per-wearing offsets drawn from ±this.
  double camera_noise = 0.02;       // RGB-D tracking noise on b, in weight units (rms).
  bool IsValid(std::string* why) const;
};

class SimulatedHeadset {
 public:
  explicit SimulatedHeadset(const SimulatorOptions& options);

  // The recording of a performance: t, s0..s7 (volts), b.* and x.*; `take` seeds the noise and
  // the drift phase so that two takes at one wearing differ only there.
  Recording Record(const Performance& performance, std::uint64_t take) const;
  // The noiseless, drift-free strain the gauges see for weights x (for tests).
  GaugeVector Strain(const FaceVector& x) const;

  const SimulatorOptions& options() const { return options_; }
  // The wearing's placement, strain = placement·(rest + face strain) + offset (drift aside): the
  // ground truth a calibration should undo (tests and the evaluation compare against it).
  const GaugeMatrix& placement() const { return placement_; }
  const GaugeVector& offset() const { return offset_; }

 private:
  SimulatorOptions options_;
  GaugeMatrix sensitivity_;                                           // S, strain per weight.
  Eigen::Matrix<double, kGaugeCount, kLowerChannelCount> crosstalk_;  // X
  GaugeVector nonlinearity_;                                          // k
  GaugeVector rest_;                                                  // Strain at rest.
  GaugeMatrix placement_;                                             // G·C
  GaugeVector offset_;                                                // o
};

}  // namespace facecast::capture::strain
