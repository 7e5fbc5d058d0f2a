// Fixed-size vectors of the upper-face capture: eight gauges, twenty lower-face channels, 28
// outputs.
#pragma once

#include <Eigen/Core>

#include "facecast/shared/channels.h"

namespace facecast::capture::strain {

// Strain gauges on the headset's foam liner (hardware, not schema: there happen to be as many
// gauges as upper-face channels, but a gauge is not a channel).
inline constexpr int kGaugeCount = 8;
// Inputs of the per-user linear map: the gauges' signals followed by the tracked lower face.
inline constexpr int kInputCount = kGaugeCount + kLowerChannelCount;

using GaugeVector = Eigen::Matrix<double, kGaugeCount, 1>;
using GaugeMatrix = Eigen::Matrix<double, kGaugeCount, kGaugeCount>;
using LowerVector = Eigen::Matrix<double, kLowerChannelCount, 1>;
using FaceVector = Eigen::Matrix<double, kChannelCount, 1>;
using InputVector = Eigen::Matrix<double, kInputCount, 1>;
using MapMatrix = Eigen::Matrix<double, kChannelCount, kInputCount>;

// How far an EM-style loop got and why it stopped.
enum class Termination {
  kConverged,      // The objective's per-frame change fell below the tolerance.
  kMaxIterations,  // The iteration budget ran out first.
};
const char* TerminationName(Termination termination);

}  // namespace facecast::capture::strain
