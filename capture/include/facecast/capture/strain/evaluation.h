// The evaluation of the paper's results section, on simulated subjects A (subject 0) and B
// (subject 1); the numbers are explained in capture/strain/README.md.
//   1. Calibration (Figure 12): A's model at its training wearing; at new wearings of A, A's model
//      with and without A's calibration, and B's model with and without calibration on A's
//      sequence.
//   2. Regression (Figure 13): the linear map against exact GP regression, both on calibrated
//   signals.
//   3. Modalities (Figure 11): strain only, RGB-D only, both.
// RMSE is in blendshape-weight units (weights are in [0, 1]), over every frame of the test
// performances of all new wearings.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "facecast/capture/strain/calibration.h"
#include "facecast/capture/strain/gaussian_process.h"
#include "facecast/shared/channels.h"
#include "facecast/shared/status.h"

namespace facecast::capture::strain {

struct EvaluationOptions {
  std::uint64_t seed = 1;
  double rate_hz = 100;
  double train_seconds = 120;  // Per-user training performance.
  double test_seconds = 60;    // Test performance per wearing.
  int wearings = 3;            // New wearings of subject A (wearing 1..N).
  GpOptions gp;
  CalibrationOptions calibration;
  std::function<void(const std::string&)> progress;  // Called with one line per step.
  bool IsValid(std::string* why) const;
};

struct ConditionResult {
  std::string name;
  std::array<double, kChannelCount> rmse{};  // Per channel.
  double upper_rmse = 0;                     // Over the 8 upper-face channels.
  double lower_rmse = 0;                     // Over the 20 lower-face channels.
  double all_rmse = 0;
  double median_abs_upper = 0;  // Of |error| over upper channels and frames.
  double p90_abs_upper = 0;
};

struct EvaluationReport {
  std::vector<ConditionResult> calibration;  // same wearing, A+cal, A, B+cal, B
  std::vector<ConditionResult> regression;   // linear, GP
  std::vector<ConditionResult> modalities;   // strain, RGB-D, both
  // Figure 12: browInnerUp over the first test performance (wearing 1).
  int trace_channel = 0;
  std::vector<double> trace_time_s;
  std::vector<double> trace_truth;
  std::vector<std::vector<double>> trace;  // One per calibration condition except "same wearing".
  std::vector<std::string> trace_names;
  // Figure 13: |error| over upper channels and frames.
  std::vector<double> linear_abs_errors;
  std::vector<double> gp_abs_errors;
  std::vector<std::string> notes;  // Forms, starts and likelihoods of the calibrations.
  double calibration_ms = 0;       // Mean wall time of one calibration.
};

Result<EvaluationReport> Evaluate(const EvaluationOptions& options);

// Markdown tables of the report (what `facecast-capture evaluate` prints and saves).
std::string FormatReport(const EvaluationReport& report);

}  // namespace facecast::capture::strain
