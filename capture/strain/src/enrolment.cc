#include "facecast/capture/strain/enrolment.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "facecast/shared/channels.h"

namespace facecast::capture::strain {

namespace {

// Upper-face coverage is what matters for training the strain map: every upper channel is driven,
// alone and in blends, and left and right separately (the calibration lesson: symmetric poses
// only leave the left-right differences unobserved). The winks alone do not separate brow-down
// from squint per side (left + right wink = frown / 2 + squint); the half smiles do. The jaw and
// mouth are in many blends; the camera tracks the lower face in any case.
constexpr std::array<EnrolmentExpression, kEnrolmentExpressionCount> kExpressions = {{
    {"neutral", "AU0", "relax the whole face, eyes open", {}},
    {"brows up",
     "AU1+AU2",
     "raise both eyebrows as high as they go",
     {{{"browInnerUp", 1.0}, {"browOuterUpLeft", 1.0}, {"browOuterUpRight", 1.0}}}},
    {"inner brows up",
     "AU1",
     "lift only the inner ends of the brows (a worried look)",
     {{{"browInnerUp", 1.0}}}},
    {"left brow up", "AU2 left", "raise only your left eyebrow", {{{"browOuterUpLeft", 1.0}}}},
    {"right brow up", "AU2 right", "raise only your right eyebrow", {{{"browOuterUpRight", 1.0}}}},
    {"frown",
     "AU4",
     "pull the brows down and together",
     {{{"browDownLeft", 1.0}, {"browDownRight", 1.0}}}},
    {"squint",
     "AU6+AU7",
     "narrow both eyes, lifting the cheeks",
     {{{"cheekSquintLeft", 1.0}, {"cheekSquintRight", 1.0}}}},
    {"smile",
     "AU6+AU12",
     "smile broadly, with the eyes too",
     {{{"cheekSquintLeft", 0.7},
       {"cheekSquintRight", 0.7},
       {"mouthSmileLeft", 1.0},
       {"mouthSmileRight", 1.0}}}},
    {"left wink",
     "AU6+AU7+AU46 left",
     "wink with the left eye",
     {{{"cheekSquintLeft", 1.0}, {"browDownLeft", 0.5}, {"mouthSmileLeft", 0.3}}}},
    {"right wink",
     "AU6+AU7+AU46 right",
     "wink with the right eye",
     {{{"cheekSquintRight", 1.0}, {"browDownRight", 0.5}, {"mouthSmileRight", 0.3}}}},
    {"cheek puff",
     "AU34",
     "blow both cheeks out, lips closed",
     {{{"cheekPuff", 1.0}, {"mouthClose", 0.3}}}},
    {"left smile",
     "AU6+AU12 left",
     "smile with the left side of the face only",
     {{{"cheekSquintLeft", 0.7}, {"mouthSmileLeft", 1.0}}}},
    {"right smile",
     "AU6+AU12 right",
     "smile with the right side of the face only",
     {{{"cheekSquintRight", 0.7}, {"mouthSmileRight", 1.0}}}},
    {"surprise",
     "AU1+AU2+AU26",
     "look surprised: brows up, jaw dropped",
     {{{"browInnerUp", 1.0},
       {"browOuterUpLeft", 0.9},
       {"browOuterUpRight", 0.9},
       {"jawOpen", 0.6}}}},
    {"sadness",
     "AU1+AU4+AU15",
     "look sad: inner brows up, mouth corners down",
     {{{"browInnerUp", 0.8},
       {"browDownLeft", 0.4},
       {"browDownRight", 0.4},
       {"mouthFrownLeft", 0.8},
       {"mouthFrownRight", 0.8}}}},
    {"anger",
     "AU4+AU5+AU24",
     "look angry: brows down, lips pressed",
     {{{"browDownLeft", 1.0},
       {"browDownRight", 1.0},
       {"mouthPressLeft", 0.7},
       {"mouthPressRight", 0.7}}}},
    {"disgust",
     "AU9+AU10",
     "wrinkle the nose, lift the upper lip",
     {{{"mouthUpperUpLeft", 0.8},
       {"mouthUpperUpRight", 0.8},
       {"cheekSquintLeft", 0.4},
       {"cheekSquintRight", 0.4},
       {"browDownLeft", 0.3},
       {"browDownRight", 0.3}}}},
    {"fear",
     "AU1+AU2+AU20",
     "look afraid: brows up, lips stretched sideways",
     {{{"browInnerUp", 0.9},
       {"browOuterUpLeft", 0.5},
       {"browOuterUpRight", 0.5},
       {"mouthStretchLeft", 0.8},
       {"mouthStretchRight", 0.8},
       {"mouthLowerDownLeft", 0.5},
       {"mouthLowerDownRight", 0.5}}}},
    {"pucker",
     "AU18+AU22",
     "push the lips forward as for a kiss",
     {{{"mouthPucker", 1.0}, {"mouthFunnel", 0.4}}}},
    {"lips in",
     "AU28",
     "roll both lips in over the teeth",
     {{{"mouthRollLower", 1.0}, {"mouthRollUpper", 1.0}}}},
}};

double Smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3.0 - 2.0 * x);
}

}  // namespace

FaceVector EnrolmentExpression::Vector() const {
  FaceVector v = FaceVector::Zero();
  for (const auto& [channel, weight] : targets) {
    if (channel.empty()) continue;
    const auto index = ChannelIndex(channel);
    if (index) v(*index) = weight;
  }
  return v;
}

const std::array<EnrolmentExpression, kEnrolmentExpressionCount>& EnrolmentExpressions() {
  return kExpressions;
}

bool EnrolmentTiming::IsValid(std::string* why) const {
  if (!(countdown_s >= 0 && countdown_s <= 60)) {
    *why = "the countdown must be in [0, 60] s";
    return false;
  }
  if (!(hold_s >= 0.5 && hold_s <= 60)) {
    *why = "the hold must be in [0.5, 60] s";
    return false;
  }
  if (!(rest_s >= 0 && rest_s <= 60)) {
    *why = "the rest must be in [0, 60] s";
    return false;
  }
  return true;
}

std::vector<EnrolmentStep> EnrolmentSchedule(const EnrolmentTiming& timing) {
  std::vector<EnrolmentStep> steps;
  steps.reserve(kEnrolmentExpressionCount);
  double t = 0;
  for (int e = 0; e < kEnrolmentExpressionCount; ++e) {
    EnrolmentStep step;
    step.expression = e;
    step.countdown_start_s = t;
    step.hold_start_s = t + timing.countdown_s;
    step.hold_end_s = step.hold_start_s + timing.hold_s;
    step.end_s = step.hold_end_s + timing.rest_s;
    t = step.end_s;
    steps.push_back(step);
  }
  return steps;
}

EnrolmentPrompt EnrolmentPromptAt(std::span<const EnrolmentStep> schedule, double t_s) {
  EnrolmentPrompt prompt;
  for (std::size_t i = 0; i < schedule.size(); ++i) {
    const EnrolmentStep& s = schedule[i];
    if (t_s >= s.end_s) continue;
    prompt.step = static_cast<int>(i);
    if (t_s < s.hold_start_s) {
      prompt.phase = EnrolmentPhase::kCountdown;
      prompt.seconds_left = s.hold_start_s - t_s;
    } else if (t_s < s.hold_end_s) {
      prompt.phase = EnrolmentPhase::kHold;
      prompt.seconds_left = s.hold_end_s - t_s;
    } else {
      prompt.phase = EnrolmentPhase::kRest;
      prompt.seconds_left = s.end_s - t_s;
    }
    return prompt;
  }
  return prompt;
}

std::size_t FormatEnrolmentPrompt(std::span<const EnrolmentStep> schedule,
                                  const EnrolmentPrompt& prompt, std::span<char> out) {
  if (out.empty()) return 0;
  int n = 0;
  if (prompt.phase == EnrolmentPhase::kDone || prompt.step < 0 ||
      prompt.step >= static_cast<int>(schedule.size())) {
    n = std::snprintf(out.data(), out.size(), "done: all %zu expressions recorded",
                      schedule.size());
  } else {
    const EnrolmentExpression& e = kExpressions[static_cast<std::size_t>(
        schedule[static_cast<std::size_t>(prompt.step)].expression)];
    const int number = prompt.step + 1;
    const int total = static_cast<int>(schedule.size());
    switch (prompt.phase) {
      case EnrolmentPhase::kCountdown:
        n = std::snprintf(out.data(), out.size(), "[%2d/%d] next: %.*s (%.*s) in %d - %.*s", number,
                          total, static_cast<int>(e.name.size()), e.name.data(),
                          static_cast<int>(e.facs.size()), e.facs.data(),
                          static_cast<int>(std::ceil(prompt.seconds_left)),
                          static_cast<int>(e.prompt.size()), e.prompt.data());
        break;
      case EnrolmentPhase::kHold:
        n = std::snprintf(out.data(), out.size(), "[%2d/%d] HOLD %.*s  %.1f s", number, total,
                          static_cast<int>(e.name.size()), e.name.data(), prompt.seconds_left);
        break;
      case EnrolmentPhase::kRest:
        n = std::snprintf(out.data(), out.size(), "[%2d/%d] relax", number, total);
        break;
      case EnrolmentPhase::kDone:
        break;
    }
  }
  if (n < 0) return 0;
  return std::min(static_cast<std::size_t>(n), out.size() - 1);
}

Performance EnrolmentPerformance(std::span<const EnrolmentStep> schedule, double rate_hz,
                                 double ramp_s) {
  Performance performance;
  if (schedule.empty() || !(rate_hz > 0)) return performance;
  const double end = schedule.back().end_s;
  const auto frames = static_cast<std::size_t>(std::floor(end * rate_hz)) + 1;
  performance.time_s.reserve(frames);
  performance.face.reserve(frames);
  std::size_t step = 0;
  for (std::size_t k = 0; k < frames; ++k) {
    const double t = static_cast<double>(k) / rate_hz;
    while (step + 1 < schedule.size() && t >= schedule[step].end_s) ++step;
    const EnrolmentStep& s = schedule[step];
    // Ease in after the hold starts, out after it ends: the hold's plateau is what training uses.
    const double in =
        ramp_s > 0 ? Smoothstep((t - s.hold_start_s) / ramp_s) : (t >= s.hold_start_s ? 1.0 : 0.0);
    const double out =
        ramp_s > 0 ? 1.0 - Smoothstep((t - s.hold_end_s) / ramp_s) : (t < s.hold_end_s ? 1.0 : 0.0);
    const double level = t < s.hold_start_s ? 0.0 : std::min(in, out);
    performance.time_s.push_back(t);
    performance.face.push_back(level *
                               kExpressions[static_cast<std::size_t>(s.expression)].Vector());
  }
  return performance;
}

}  // namespace facecast::capture::strain
