#include "facecast/capture/strain/evaluation.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

#include "facecast/capture/strain/pipeline.h"
#include "facecast/capture/strain/simulator.h"

namespace facecast::capture::strain {
namespace {

// Squared errors per channel, and |error| of the upper channels, over frames.
struct ErrorAccumulator {
  explicit ErrorAccumulator(std::string n) : name(std::move(n)) {}
  std::string name;
  std::array<double, kChannelCount> sum{};
  std::size_t frames = 0;
  std::vector<double> abs_upper;

  void Add(const std::vector<FaceVector>& mapped, const Recording& truth) {
    for (std::size_t i = 0; i < mapped.size(); ++i) {
      const FaceVector e = mapped[i] - truth.face[i];
      for (int c = 0; c < kChannelCount; ++c) sum[c] += e(c) * e(c);
      for (int c = 0; c < kUpperChannelCount; ++c) abs_upper.push_back(std::abs(e(c)));
    }
    frames += mapped.size();
  }
  ConditionResult Result() const {
    ConditionResult r;
    r.name = name;
    double upper = 0, lower = 0;
    for (int c = 0; c < kChannelCount; ++c) {
      r.rmse[c] = std::sqrt(sum[c] / frames);
      (c < kFirstLowerChannel ? upper : lower) += sum[c];
    }
    r.upper_rmse = std::sqrt(upper / (frames * kUpperChannelCount));
    r.lower_rmse = std::sqrt(lower / (frames * kLowerChannelCount));
    r.all_rmse = std::sqrt((upper + lower) / (frames * kChannelCount));
    std::vector<double> sorted = abs_upper;
    std::sort(sorted.begin(), sorted.end());
    if (!sorted.empty()) {
      r.median_abs_upper = sorted[sorted.size() / 2];
      r.p90_abs_upper = sorted[sorted.size() * 9 / 10];
    }
    return r;
  }
};

SimulatedHeadset Headset(const EvaluationOptions& options, int subject, int wearing) {
  SimulatorOptions o;
  o.seed = options.seed;
  o.subject = subject;
  o.wearing = wearing;
  o.rate_hz = options.rate_hz;
  return SimulatedHeadset(o);
}

// A seed for performance `what` of `subject` at `wearing`.
std::uint64_t Take(const EvaluationOptions& options, int subject, int wearing, int what) {
  return TakeSeed(options.seed, subject, wearing, what);
}

std::vector<InputVector> GpInputs(const Recording& rec, const UserModel& model,
                                  const AffineTransform& transform) {
  std::vector<InputVector> u(rec.size());
  for (std::size_t i = 0; i < rec.size(); ++i) {
    u[i] << transform.Apply(model.normalisation.Normalise(rec.volts[i])), rec.lower[i];
  }
  return u;
}

}  // namespace

bool EvaluationOptions::IsValid(std::string* why) const {
  if (!(rate_hz >= 10 && rate_hz <= 1000)) {
    *why = "rate must be in [10, 1000] Hz";
  } else if (!(train_seconds >= 10)) {
    *why = "training needs at least 10 s";
  } else if (!(test_seconds >= 2)) {
    *why = "testing needs at least 2 s";
  } else if (wearings < 1 || wearings > 50) {
    *why = "wearings must be in [1, 50]";
  } else {
    return gp.IsValid(why) && calibration.IsValid(why);
  }
  return false;
}

Result<EvaluationReport> Evaluate(const EvaluationOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return Status::Error("evaluation options: " + why);
  auto say = [&](const std::string& line) {
    if (options.progress) options.progress(line);
  };
  const double rate = options.rate_hz;
  EvaluationReport report;

  // Training sessions of A and B (wearing 0), each with its end-of-training sequence.
  const SimulatedHeadset a0 = Headset(options, 0, 0);
  const SimulatedHeadset b0 = Headset(options, 1, 0);
  say("simulating training sessions of subjects A and B");
  const Recording train_a =
      a0.Record(FreePerformance(options.train_seconds, rate, Take(options, 0, 0, 1)), 1);
  const Recording ref_a = a0.Record(ExpressionSequence(rate, Take(options, 0, 0, 2)), 2);
  const Recording same_a =
      a0.Record(FreePerformance(options.test_seconds, rate, Take(options, 0, 0, 3)), 3);
  const Recording train_b =
      b0.Record(FreePerformance(options.train_seconds, rate, Take(options, 1, 0, 1)), 1);
  const Recording ref_b = b0.Record(ExpressionSequence(rate, Take(options, 1, 0, 2)), 2);

  say("training subject A (least squares + GMM)");
  auto model_a = TrainUserModel(train_a, ref_a, {});
  if (!model_a.ok()) return model_a.status();
  say("training subject B (least squares + GMM)");
  auto model_b = TrainUserModel(train_b, ref_b, {});
  if (!model_b.ok()) return model_b.status();
  TrainOptions strain_only, rgbd_only;
  strain_only.linear.use_lower = false;
  rgbd_only.linear.use_strain = false;
  say("training the strain-only and RGB-D-only maps of A");
  auto model_strain = TrainUserModel(train_a, ref_a, strain_only);
  if (!model_strain.ok()) return model_strain.status();
  auto model_rgbd = TrainUserModel(train_a, ref_a, rgbd_only);
  if (!model_rgbd.ok()) return model_rgbd.status();
  say("fitting the Gaussian-process baseline of A (" + std::to_string(options.gp.max_points) +
      " frames)");
  auto z_train = NormalisedSignals(train_a, model_a->model.normalisation);
  if (!z_train.ok()) return z_train.status();
  std::vector<InputVector> gp_train(train_a.size());
  for (std::size_t i = 0; i < train_a.size(); ++i) gp_train[i] << (*z_train)[i], train_a.lower[i];
  auto gp = GaussianProcess::Fit(gp_train, train_a.face, options.gp);
  if (!gp.ok()) return gp.status();

  ErrorAccumulator same{"A model, training wearing"};
  ErrorAccumulator a_cal{"A model + A calibration"}, a_raw{"A model, no calibration"};
  ErrorAccumulator b_cal{"B model + A calibration"}, b_raw{"B model, no calibration"};
  ErrorAccumulator linear{"linear (A + calibration)"}, gp_errors{"GP (A + calibration)"};
  ErrorAccumulator m_strain{"strain only"}, m_rgbd{"RGB-D only"}, m_both{"strain + RGB-D"};
  same.Add(MapRecording(OnlineMapper(model_a->model), same_a), same_a);
  double calibration_ms = 0;
  int calibrations = 0;
  for (int w = 1; w <= options.wearings; ++w) {
    say("wearing " + std::to_string(w) + "/" + std::to_string(options.wearings) +
        ": simulating, calibrating and mapping");
    const SimulatedHeadset aw = Headset(options, 0, w);
    const Recording seq = aw.Record(ExpressionSequence(rate, Take(options, 0, w, 2)), 2);
    const Recording test =
        aw.Record(FreePerformance(options.test_seconds, rate, Take(options, 0, w, 3)), 3);
    const auto t0 = std::chrono::steady_clock::now();
    auto cal_a = CalibrateWearing(model_a->model, seq, options.calibration);
    calibration_ms +=
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    ++calibrations;
    if (!cal_a.ok()) return cal_a.status();
    auto cal_b = CalibrateWearing(model_b->model, seq, options.calibration);
    if (!cal_b.ok()) return cal_b.status();
    auto cal_strain = CalibrateWearing(model_strain->model, seq, options.calibration);
    if (!cal_strain.ok()) return cal_strain.status();
    char note[256];
    for (auto [who, cal] : {std::pair{"A", &*cal_a}, std::pair{"B", &*cal_b}}) {
      std::snprintf(note, sizeof note,
                    "wearing %d, model %s: %s transform from the %s start, log-likelihood %.2f -> "
                    "%.2f per frame in %d iterations (%s)",
                    w, who, TransformFormName(cal->details.form),
                    StartPointName(cal->details.start), cal->details.uncalibrated_log_likelihood,
                    cal->details.log_likelihood, cal->details.iterations,
                    TerminationName(cal->details.termination));
      report.notes.push_back(note);
    }
    const auto mapped_a_cal = MapRecording(OnlineMapper(model_a->model, &cal_a->calibration), test);
    const auto mapped_a_raw = MapRecording(OnlineMapper(model_a->model), test);
    const auto mapped_b_cal = MapRecording(OnlineMapper(model_b->model, &cal_b->calibration), test);
    const auto mapped_b_raw = MapRecording(OnlineMapper(model_b->model), test);
    a_cal.Add(mapped_a_cal, test);
    a_raw.Add(mapped_a_raw, test);
    b_cal.Add(mapped_b_cal, test);
    b_raw.Add(mapped_b_raw, test);
    linear.Add(mapped_a_cal, test);
    m_both.Add(mapped_a_cal, test);
    m_strain.Add(MapRecording(OnlineMapper(model_strain->model, &cal_strain->calibration), test),
                 test);
    m_rgbd.Add(MapRecording(OnlineMapper(model_rgbd->model), test), test);
    const auto gp_inputs = GpInputs(test, model_a->model, cal_a->calibration.transform);
    std::vector<FaceVector> gp_mapped(test.size());
    for (std::size_t i = 0; i < test.size(); ++i) {
      gp_mapped[i] = gp->Predict(gp_inputs[i]).cwiseMax(0.0).cwiseMin(1.0);
    }
    gp_errors.Add(gp_mapped, test);
    if (w == 1) {
      report.trace_channel = 0;  // browInnerUp: the first upper-face channel.
      report.trace_time_s = test.time_s;
      report.trace_names = {a_cal.name, a_raw.name, b_cal.name, b_raw.name};
      report.trace.assign(4, {});
      for (std::size_t i = 0; i < test.size(); ++i) {
        report.trace_truth.push_back(test.face[i](report.trace_channel));
        report.trace[0].push_back(mapped_a_cal[i](report.trace_channel));
        report.trace[1].push_back(mapped_a_raw[i](report.trace_channel));
        report.trace[2].push_back(mapped_b_cal[i](report.trace_channel));
        report.trace[3].push_back(mapped_b_raw[i](report.trace_channel));
      }
    }
  }
  report.calibration = {same.Result(), a_cal.Result(), a_raw.Result(), b_cal.Result(),
                        b_raw.Result()};
  report.regression = {linear.Result(), gp_errors.Result()};
  report.modalities = {m_strain.Result(), m_rgbd.Result(), m_both.Result()};
  report.linear_abs_errors = linear.abs_upper;
  report.gp_abs_errors = gp_errors.abs_upper;
  report.calibration_ms = calibration_ms / calibrations;
  char note[160];
  std::snprintf(note, sizeof note, "GP: %d frames, length scale %.3g, noise variance %.3g",
                gp->points(), gp->length_scale(), gp->noise_variance());
  report.notes.push_back(note);
  return report;
}

std::string FormatReport(const EvaluationReport& report) {
  std::string out;
  char line[512];
  auto table = [&](const char* title, const std::vector<ConditionResult>& rows, bool channels) {
    out.append("\n### ").append(title).append(
        "\n\n| condition | upper RMSE | lower RMSE | all RMSE | median abs (upper) | "
        "p90 abs (upper) |");
    if (channels) {
      for (int c = 0; c < kUpperChannelCount; ++c)
        out.append(" ").append(kChannels[c].name).append(" |");
    }
    out += "\n|---|---|---|---|---|---|";
    if (channels) {
      for (int c = 0; c < kUpperChannelCount; ++c) out += "---|";
    }
    out += "\n";
    for (const auto& r : rows) {
      std::snprintf(line, sizeof line, "| %s | %.4f | %.4f | %.4f | %.4f | %.4f |", r.name.c_str(),
                    r.upper_rmse, r.lower_rmse, r.all_rmse, r.median_abs_upper, r.p90_abs_upper);
      out += line;
      if (channels) {
        for (int c = 0; c < kUpperChannelCount; ++c) {
          std::snprintf(line, sizeof line, " %.4f |", r.rmse[c]);
          out += line;
        }
      }
      out += "\n";
    }
  };
  table("1. Calibration (Figure 12): RMSE against ground truth, weight units", report.calibration,
        true);
  table("2. Linear regression vs Gaussian process (Figure 13)", report.regression, false);
  table("3. Modalities (Figure 11)", report.modalities, false);
  out += "\nNotes:\n";
  for (const auto& n : report.notes) out.append("- ").append(n).append("\n");
  std::snprintf(line, sizeof line, "- one calibration took %.1f ms on average\n",
                report.calibration_ms);
  out += line;
  return out;
}

}  // namespace facecast::capture::strain
