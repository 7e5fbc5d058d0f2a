// Procedural blinks and eye saccades for the eye sources of retarget.h, since the headset does not
// capture the eyes. Deterministic for a seed; Update() allocates nothing.
//
// Blinks: intervals drawn uniformly from [min_blink_interval_s, max_blink_interval_s]; each blink
// closes over 40 % of blink_duration_s and opens over the rest (eyeBlinkLeft/Right reach 1).
// Saccades: every [min_fixation_s, max_fixation_s] the gaze jumps to a new point, uniform in
// +-amplitude on each axis (in eyeLook weight units), approached with time constant saccade_tau_s.
#pragma once

#include <cstdint>
#include <random>
#include <string>

#include "facecast/viewer/retarget.h"

namespace facecast::viewer {

struct ProceduralEyesOptions {
  bool blinks = true;
  bool saccades = true;
  double min_blink_interval_s = 2.0;
  double max_blink_interval_s = 6.0;
  double blink_duration_s = 0.15;
  double min_fixation_s = 0.4;
  double max_fixation_s = 2.0;
  double amplitude = 0.5;  // Largest eyeLook weight a saccade reaches, in (0, 1].
  double saccade_tau_s = 0.02;
  std::uint32_t seed = 1;
  bool IsValid(std::string* why) const;
};

class ProceduralEyes {
 public:
  explicit ProceduralEyes(const ProceduralEyesOptions& options);
  // Advances by dt seconds (>= 0) and writes the eye sources of `sources` (channels untouched).
  void Update(double dt, SourceWeights* sources);
  int blink_count() const { return blinks_; }      // Blinks started so far.
  int saccade_count() const { return saccades_; }  // Gaze jumps so far.
  double gaze_yaw() const { return yaw_; }         // + = the avatar looks to its left.
  double gaze_pitch() const { return pitch_; }     // + = up.

 private:
  double Uniform(double lo, double hi) {
    return std::uniform_real_distribution<double>(lo, hi)(rng_);
  }
  ProceduralEyesOptions options_;
  std::mt19937 rng_;
  double next_blink_ = 0.0;
  double blink_phase_ = -1.0;  // < 0: not blinking; else seconds into the blink.
  double next_saccade_ = 0.0;
  double target_yaw_ = 0.0, target_pitch_ = 0.0, yaw_ = 0.0, pitch_ = 0.0;
  int blinks_ = 0;
  int saccades_ = 0;
};

}  // namespace facecast::viewer
