#include "facecast/viewer/procedural_eyes.h"

#include <algorithm>
#include <cmath>

#include "facecast/shared/status.h"

namespace facecast::viewer {

bool ProceduralEyesOptions::IsValid(std::string* why) const {
  auto fail = [why](const char* text) {
    if (why) *why = text;
    return false;
  };
  if (!(min_blink_interval_s > 0 && max_blink_interval_s >= min_blink_interval_s))
    return fail("blink interval must be 0 < min <= max");
  if (!(blink_duration_s > 0 && blink_duration_s < min_blink_interval_s))
    return fail("blink duration must be in (0, min interval)");
  if (!(min_fixation_s > 0 && max_fixation_s >= min_fixation_s))
    return fail("fixation must be 0 < min <= max");
  if (!(amplitude > 0 && amplitude <= 1)) return fail("amplitude must be in (0, 1]");
  if (!(saccade_tau_s > 0)) return fail("saccade_tau_s must be > 0");
  return true;
}

ProceduralEyes::ProceduralEyes(const ProceduralEyesOptions& options)
    : options_(options), rng_(options.seed) {
  std::string why;
  FACECAST_CHECK(options_.IsValid(&why));
  next_blink_ = Uniform(options_.min_blink_interval_s, options_.max_blink_interval_s);
  next_saccade_ = Uniform(options_.min_fixation_s, options_.max_fixation_s);
}

void ProceduralEyes::Update(double dt, SourceWeights* sources) {
  FACECAST_CHECK(dt >= 0.0);
  auto& s = *sources;
  auto set = [&s](int eye_source, double value) {
    s[static_cast<std::size_t>(kFirstEyeSource + eye_source)] =
        static_cast<float>(std::clamp(value, 0.0, 1.0));
  };
  // Blink.
  double blink = 0.0;
  if (options_.blinks) {
    if (blink_phase_ >= 0.0) blink_phase_ += dt;
    next_blink_ -= dt;
    if (blink_phase_ < 0.0 && next_blink_ <= 0.0) {
      blink_phase_ = -next_blink_;
      ++blinks_;
      next_blink_ += Uniform(options_.min_blink_interval_s, options_.max_blink_interval_s);
    }
    if (blink_phase_ >= options_.blink_duration_s) blink_phase_ = -1.0;
    if (blink_phase_ >= 0.0) {
      const double close = 0.4 * options_.blink_duration_s;
      blink = blink_phase_ < close
                  ? blink_phase_ / close
                  : 1.0 - (blink_phase_ - close) / (options_.blink_duration_s - close);
    }
  }
  set(kEyeBlinkLeft, blink);
  set(kEyeBlinkRight, blink);
  // Saccades.
  if (options_.saccades) {
    next_saccade_ -= dt;
    if (next_saccade_ <= 0.0) {
      target_yaw_ = Uniform(-options_.amplitude, options_.amplitude);
      target_pitch_ = Uniform(-options_.amplitude, options_.amplitude);
      next_saccade_ += Uniform(options_.min_fixation_s, options_.max_fixation_s);
      ++saccades_;
    }
    const double k = 1.0 - std::exp(-dt / options_.saccade_tau_s);
    yaw_ += k * (target_yaw_ - yaw_);
    pitch_ += k * (target_pitch_ - pitch_);
  }
  // The avatar looking to its left: the left eye looks out, the right eye in.
  set(kEyeLookOutLeft, yaw_);
  set(kEyeLookInRight, yaw_);
  set(kEyeLookInLeft, -yaw_);
  set(kEyeLookOutRight, -yaw_);
  set(kEyeLookUpLeft, pitch_);
  set(kEyeLookUpRight, pitch_);
  set(kEyeLookDownLeft, -pitch_);
  set(kEyeLookDownRight, -pitch_);
}

}  // namespace facecast::viewer
