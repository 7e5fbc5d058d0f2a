// The measurement behind capture/face/README.md's "What ranks fits on real lips" (issue 9 point
// 3): on held-out renders of our avatars and of the two facecap heads (../shared/assets-ref), each
// in its own appearance and varied, from far and near starts, how well candidate confidences rank a
// fit of the committed regressor (ROC AUC), against the raw error and against the error once each
// landmark's systematic offset is removed (estimated on the other half of the set, so a sample's
// own error never enters its label's offset). The track sets do the same in tracking: a facecap
// head's personal model (as lips_fit_measure.h builds it) and its true rig tracking facial.csv,
// the regressor from the tracker's own starts, with `--gate` the tracking figures of the one
// candidate that ranked there used as a gate. A development tool that prints tables; nothing is
// trained.
//
//   capture_face_lip_confidence_sweep [--images N] [--sets LIST] [--assets DIR] [--gate]
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

#include "face_test_util.h"
#include "facecast/capture/face/lip_landmarks.h"
#include "facecast/capture/face/lip_regressor.h"
#include "facecast/shared/flags.h"
#include "facecast/shared/log.h"
#include "lips_fit_measure.h"
#include "sweep_tool.h"

namespace facecast::capture::face {
namespace {

namespace fs = std::filesystem;
constexpr const char* kTool = "capture_face_lip_confidence_sweep";

struct Set {
  std::string name;
  std::vector<LipTrainingSample> samples;
  bool near = false;
};

// One candidate confidence per visible sample (higher = more confident).
struct Scores {
  std::vector<double> error, debiased;
  std::vector<std::vector<double>> score;  // Per candidate.
  double held_px = 0.0;                    // The systematic part (HeldOffsetPx), px.
  // Tracking only: the same for the start (the model's landmarks at the previous frame's weights).
  double start_px = 0.0, start_debiased_px = 0.0, start_held_px = 0.0;
  std::vector<Eigen::Vector2d> start_offsets;  // Per landmark, the start's mean error (px).
};

const char* kCandidates[] = {
    "confidence (committed)",    "-verifier error", "verifier peak (shift 0.15 size)",
    "-result vs start",          "-edge distance",  "-near re-step",
    "-debiased result vs start",
};
constexpr int kCandidateCount = sizeof(kCandidates) / sizeof(kCandidates[0]);

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// The AUC of `score` for `error` <= threshold against above it.
double Auc(const std::vector<double>& error, const std::vector<double>& score, double threshold) {
  std::vector<double> good, bad;
  for (std::size_t i = 0; i < error.size(); ++i)
    (error[i] <= threshold ? good : bad).push_back(score[i]);
  return RocAuc(good, bad);
}

// Candidates 0-5 of a fit `result` from `start` (Predict's confidence `c` and prediction).
void AddCandidates(LipRegressor& reg, const cv::Mat& color,
                   const std::vector<Eigen::Vector2f>& start,
                   const std::vector<Eigen::Vector2f>& result, LipStart from, float c,
                   float predicted, Scores* out) {
  out->score[0].push_back(c);
  out->score[1].push_back(-predicted);
  // How much worse the verifier finds the shape moved a little each way: a peaked response.
  const float step = 0.15f * LipRegressor::ShapeSize(result);
  const float here = reg.VerifierError(color, result, from, &start);
  double around = 0.0;
  std::vector<Eigen::Vector2f> shifted, again;
  for (const Eigen::Vector2f& d : {Eigen::Vector2f(step, 0), Eigen::Vector2f(-step, 0),
                                   Eigen::Vector2f(0, step), Eigen::Vector2f(0, -step)}) {
    shifted = result;
    for (auto& p : shifted) p += d;
    around += 0.25 * reg.VerifierError(color, shifted, from, &start);
  }
  out->score[2].push_back(around - here);
  out->score[3].push_back(-MeanLandmarkError(result, start));
  float edge[LipRegressor::kEdgeFeatureCount];
  LipRegressor::EdgeFeatures(
      color, result,
      reg.reference_size_px() > 0 ? LipRegressor::ShapeSize(start) / reg.reference_size_px() : 1.0f,
      edge);
  out->score[4].push_back(-(edge[0] + edge[1]));
  reg.Predict(color, result, &again, LipStart::kTracked);
  out->score[5].push_back(-MeanLandmarkError(again, result));
}

Scores Measure(LipRegressor& reg, const Set& set) {
  Scores out;
  out.score.assign(kCandidateCount, {});
  const LipStart from = set.near ? LipStart::kTracked : LipStart::kUnknown;
  std::vector<Eigen::Vector2f> result;
  std::vector<std::vector<Eigen::Vector2f>> residual, start_residual;  // result - truth / - start
  for (const LipTrainingSample& s : set.samples) {
    if (s.lips_hidden) continue;
    const float c = reg.Predict(s.color, s.start, &result, from);
    const float predicted = reg.predicted_error_px();
    residual.emplace_back(result.size());
    start_residual.emplace_back(result.size());
    for (std::size_t k = 0; k < result.size(); ++k) {
      residual.back()[k] = result[k] - s.truth[k];
      start_residual.back()[k] = result[k] - s.start[k];
    }
    out.error.push_back(MeanLandmarkError(result, s.truth));
    AddCandidates(reg, s.color, s.start, result, from, c, predicted, &out);
  }
  // Per landmark offsets from the other half (even / odd samples): the labels' systematic part,
  // and the same for the result's offset from the start (what a running bias removes in tracking).
  const std::size_t n = residual.size(), l = n > 0 ? residual[0].size() : 0;
  std::vector<Eigen::Vector2d> bias[2], start_bias[2];
  int count[2] = {0, 0};
  for (int h = 0; h < 2; ++h) {
    bias[h].assign(l, Eigen::Vector2d::Zero());
    start_bias[h].assign(l, Eigen::Vector2d::Zero());
  }
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t k = 0; k < l; ++k) {
      bias[i % 2][k] += residual[i][k].cast<double>();
      start_bias[i % 2][k] += start_residual[i][k].cast<double>();
    }
    ++count[i % 2];
  }
  out.held_px = HeldOffsetPx(residual);
  for (std::size_t i = 0; i < n; ++i) {
    const int other = 1 - static_cast<int>(i % 2);
    double e = 0.0, d = 0.0;
    for (std::size_t k = 0; k < l; ++k) {
      e += (residual[i][k].cast<double>() - bias[other][k] / std::max(1, count[other])).norm();
      d += (start_residual[i][k].cast<double>() - start_bias[other][k] / std::max(1, count[other]))
               .norm();
    }
    out.debiased.push_back(e / l);
    out.score[6].push_back(-d / l);
  }
  return out;
}

// In tracking: a head's model (the personal one, or the true rig with its own landmark vertices)
// tracking facial.csv through the headset (wearing seed + 1, as lips_fit_measure.h's Run), the
// regressor from the tracker's own start every frame (FindLips' near cascade), its lips given to
// the fit when found. Per frame: the error against the head's true landmark pixels, its held part
// (per landmark the take's mean, from the other frames: even / odd) and the candidates, among
// them the result's offset from the start less a running mean of it over the frames before (what a
// tracker can compute: a held offset between the model's landmark vertices and the lips cancels).
Scores MeasureTracking(LipRegressor& reg, const lipsfit::Head& h, const FaceModel& model,
                       const Eigen::Isometry3f& camera_from_model, std::uint64_t seed,
                       const std::vector<lipsfit::Weights>& performance) {
  Scores out;
  out.score.assign(kCandidateCount, {});
  SyntheticCamera camera(h.rig, Headset(seed + 1));
  auto tracker =
      FaceTracker::Create(model, camera.intrinsics(), camera_from_model, TrackerOptions{});
  if (!tracker.ok()) {
    std::fprintf(stderr, "%s: %s\n", kTool, tracker.message().c_str());
    return out;
  }
  RgbdFrame frame;
  TrackResult r;
  std::vector<Eigen::Vector2f> start, result, truth;
  std::vector<std::vector<Eigen::Vector2f>> residual, start_residual;
  std::vector<Eigen::Vector2d> running;  // Running mean of result - start, per landmark.
  int runs = 0;
  for (std::size_t f = 0; f < performance.size(); ++f) {
    camera.Render(performance[f], Eigen::Isometry3f::Identity(), f / 30.0, &frame);
    if (f == 0) (*tracker)->LockPose(frame);
    (*tracker)->ProjectLandmarks(r.x, &start);
    const float c = reg.Predict(frame.color, start, &result, LipStart::kTracked);
    const float predicted = reg.predicted_error_px();
    truth.clear();
    for (std::int32_t l : h.truth_vertices) {
      const Eigen::Vector3f p = camera.CameraFromModel() * camera.vertices()[l];
      truth.emplace_back(static_cast<float>(h.k.fx * p.x() / p.z() + h.k.cx),
                         static_cast<float>(h.k.fy * p.y() / p.z() + h.k.cy));
    }
    if (running.empty()) running.assign(result.size(), Eigen::Vector2d::Zero());
    double d = 0.0;
    for (std::size_t k = 0; k < result.size(); ++k)
      d += ((result[k] - start[k]).cast<double>() - running[k]).norm() / result.size();
    if (f >= 10) {  // After the pose has settled.
      residual.emplace_back(result.size());
      start_residual.emplace_back(result.size());
      for (std::size_t k = 0; k < result.size(); ++k) {
        residual.back()[k] = result[k] - truth[k];
        start_residual.back()[k] = start[k] - truth[k];
      }
      out.start_px += MeanLandmarkError(start, truth);
      out.error.push_back(MeanLandmarkError(result, truth));
      AddCandidates(reg, frame.color, start, result, LipStart::kTracked, c, predicted, &out);
      out.score[6].push_back(runs > 0 ? -d : 0.0);
    }
    // The running mean over every frame so far (a held offset is what it is after).
    ++runs;
    for (std::size_t k = 0; k < result.size(); ++k)
      running[k] += ((result[k] - start[k]).cast<double>() - running[k]) / runs;
    (*tracker)->Track(frame, c >= kMinLipConfidence ? &result : nullptr, &r);
  }
  const std::size_t n = residual.size(), l = n > 0 ? residual[0].size() : 0;
  std::vector<Eigen::Vector2d> bias[2];
  int count[2] = {0, 0};
  for (int half = 0; half < 2; ++half) bias[half].assign(l, Eigen::Vector2d::Zero());
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t k = 0; k < l; ++k) bias[i % 2][k] += residual[i][k].cast<double>();
    ++count[i % 2];
  }
  out.held_px = HeldOffsetPx(residual);
  for (std::size_t i = 0; i < n; ++i) {
    const int other = 1 - static_cast<int>(i % 2);
    double e = 0.0;
    for (std::size_t k = 0; k < l; ++k)
      e += (residual[i][k].cast<double>() - bias[other][k] / std::max(1, count[other])).norm();
    out.debiased.push_back(e / l);
  }
  std::vector<Eigen::Vector2d> start_bias[2];
  for (int half = 0; half < 2; ++half) start_bias[half].assign(l, Eigen::Vector2d::Zero());
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t k = 0; k < l; ++k) start_bias[i % 2][k] += start_residual[i][k].cast<double>();
  out.start_held_px = HeldOffsetPx(start_residual);
  for (std::size_t i = 0; i < n; ++i) {
    const int other = 1 - static_cast<int>(i % 2);
    for (std::size_t k = 0; k < l; ++k)
      out.start_debiased_px +=
          (start_residual[i][k].cast<double>() - start_bias[other][k] / std::max(1, count[other]))
              .norm() /
          (l * n);
  }
  if (n > 0) out.start_px /= n;
  for (std::size_t k = 0; k < l; ++k)
    out.start_offsets.push_back((start_bias[0][k] + start_bias[1][k]) /
                                static_cast<double>(std::max<std::size_t>(1, n)));
  return out;
}

// The debiased jump as a gate (the candidate that ranked the tracking frames' rare failures): per
// landmark a running mean of result - start over the frames it let through; a frame whose mean
// distance from it, D, exceeds `k` times the running RMS of D is not given to the fit.
class JumpGate {
 public:
  explicit JumpGate(double k) : k_(k) {}
  bool Pass(const std::vector<Eigen::Vector2f>& start, const std::vector<Eigen::Vector2f>& result) {
    if (mean_.empty()) mean_.assign(result.size(), Eigen::Vector2d::Zero());
    double d = 0.0;
    for (std::size_t j = 0; j < result.size(); ++j)
      d += ((result[j] - start[j]).cast<double>() - mean_[j]).norm() / result.size();
    const bool pass = n_ < 10 || d <= k_ * std::sqrt(d2_);
    if (pass) {
      ++n_;
      const double a = 1.0 / std::min(n_, 60);
      for (std::size_t j = 0; j < result.size(); ++j)
        mean_[j] += a * ((result[j] - start[j]).cast<double>() - mean_[j]);
      d2_ += a * (d * d - d2_);
    }
    return pass;
  }

 private:
  double k_;
  int n_ = 0;
  double d2_ = 0.0;
  std::vector<Eigen::Vector2d> mean_;
};

// Depth alone, the lips as FindLips gives them, and the lips through the gate, on the same renders:
// the neutral (30 frames, wearing seed) and the take (wearing seed + 1).
void GateEffect(LipRegressor& reg, const lipsfit::Head& h, const FaceModel& model,
                const Eigen::Isometry3f& camera_from_model, std::uint64_t seed,
                const std::vector<lipsfit::Weights>& performance, const char* name) {
  const char* kWays[] = {"depth alone", "lips (FindLips)", "lips, jump gate k = 3"};
  std::vector<lipsfit::Weights> still[3], moving[3];
  int dropped = 0, found = 0;
  for (int pass = 0; pass < 2; ++pass) {
    const std::vector<lipsfit::Weights> neutral(30, lipsfit::Weights{});
    const std::vector<lipsfit::Weights>& take = pass == 0 ? neutral : performance;
    SyntheticCamera camera(h.rig, Headset(seed + pass));
    std::unique_ptr<FaceTracker> trackers[3];
    for (auto& t : trackers) {
      auto made = FaceTracker::Create(model, camera.intrinsics(), camera_from_model, {});
      if (!made.ok()) {
        std::fprintf(stderr, "%s: %s\n", kTool, made.message().c_str());
        return;
      }
      t = std::move(*made);
    }
    JumpGate gate(3.0);
    TrackResult r[3];
    RgbdFrame frame;
    std::vector<Eigen::Vector2f> start, marks[3];
    for (std::size_t f = 0; f < take.size(); ++f) {
      camera.Render(take[f], Eigen::Isometry3f::Identity(), f / 30.0, &frame);
      for (int i = 0; i < 3; ++i) {
        if (f == 0) trackers[i]->LockPose(frame);
        const std::vector<Eigen::Vector2f>* lips = nullptr;
        if (i > 0) {
          trackers[i]->ProjectLandmarks(r[i].x, &start);
          if (reg.Predict(frame.color, start, &marks[i], LipStart::kTracked) >= kMinLipConfidence)
            lips = &marks[i];
          if (i == 2 && lips != nullptr) {
            ++found;
            if (!gate.Pass(start, marks[i])) lips = nullptr, ++dropped;
          }
        }
        trackers[i]->Track(frame, lips, &r[i]);
        (pass == 0 ? still : moving)[i].push_back(r[i].weights);
      }
    }
  }
  for (int i = 0; i < 3; ++i) {
    const LowerFaceScore score = ScoreLowerFace(performance, moving[i], 0.01);
    double largest = 0.0;
    for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
      double mean = 0.0;
      for (const auto& e : still[i]) mean += e[c] / still[i].size();
      largest = std::max(largest, mean);
    }
    std::printf("  %s | %-22s | facial.csv RMSE %.4f, correlation %.3f | neutral largest %.3f\n",
                name, kWays[i], score.rmse, score.correlation, largest);
  }
  std::printf("  %s | the gate dropped %d of the %d frames (neutral and take) with lips found\n",
              name, dropped, found);
}

void Report(const Set& set, const Scores& s) {
  double mean = 0.0, debiased = 0.0, within = 0.0, within_d = 0.0;
  for (std::size_t i = 0; i < s.error.size(); ++i) {
    mean += s.error[i] / s.error.size();
    debiased += s.debiased[i] / s.error.size();
    within += (s.error[i] <= 4.0 ? 1.0 : 0.0) / s.error.size();
    within_d += (s.debiased[i] <= 4.0 ? 1.0 : 0.0) / s.error.size();
  }
  const double median = Median(s.error), median_d = Median(s.debiased);
  std::printf(
      "\n%s (%s starts): %zu visible, error %.2f px (within 4 px %.0f %%, median %.2f); debiased "
      "%.2f px (within 4 px %.0f %%, median %.2f); held per-landmark offset %.2f px\n",
      set.name.c_str(), set.near ? "near" : "far", s.error.size(), mean, 100 * within, median,
      debiased, 100 * within_d, median_d, s.held_px);
  std::printf("  %-34s | AUC <=4px | <=median | debiased <=4px | <=median\n", "candidate");
  for (int c = 0; c < kCandidateCount; ++c) {
    std::printf("  %-34s | %9.2f | %8.2f | %14.2f | %8.2f\n", kCandidates[c],
                Auc(s.error, s.score[c], 4.0), Auc(s.error, s.score[c], median),
                Auc(s.debiased, s.score[c], 4.0), Auc(s.debiased, s.score[c], median_d));
  }
}

int Main(int argc, char** argv) {
  std::int64_t images = 100;
  std::string assets, sets_list = "avatars,plain,mit";
  bool gate_effect = false;
  facecast::FlagParser flags(
      kTool, "[--images N] [--sets LIST] [--assets DIR]",
      "How well candidate confidences rank the committed lip regressor's fits (ROC AUC) on "
      "held-out renders of our avatars and the facecap heads (each in its own appearance and "
      "varied; far and near starts), against the raw and the debiased error. Prints a table per "
      "set; progress goes to stderr. Skips (exit 0, with a message) when the assets folder is "
      "absent and a facecap set is asked for.");
  flags.AddInt("images", &images, "N", "visible renders per set (default 100)");
  flags.AddString("sets", &sets_list, "LIST",
                  "comma-separated of avatars, plain, mit (held-out renders), track-plain, "
                  "track-mit (a facecap head's personal model and true rig tracking facial.csv; "
                  "a personalisation and a rigging each) (default avatars,plain,mit)");
  flags.AddBool(
      "gate", &gate_effect,
      "track sets: also track with the lips through the jump gate (JumpGate) against "
      "depth alone and the lips ungated: RMSE, correlation, the neutral's largest channel");
  sweep_tool::AddAssetsFlag(&flags, &assets);
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  facecast::SetLogLevel(facecast::LogLevel::kWarning);
  if (images < 4) {
    std::fprintf(stderr, "%s: --images must be at least 4\n", kTool);
    return 2;
  }
  const std::vector<std::string> wanted = sweep_tool::Split(sets_list, ',');
  for (const std::string& w : wanted) {
    if (w != "avatars" && w != "plain" && w != "mit" && w != "track-plain" && w != "track-mit") {
      std::fprintf(stderr,
                   "%s: --sets: '%s' is none of avatars, plain, mit, track-plain, track-mit (see "
                   "--help)\n",
                   kTool, w.c_str());
      return 2;
    }
  }
  const bool need_heads = std::find_if(wanted.begin(), wanted.end(), [](const std::string& w) {
                            return w != "avatars";
                          }) != wanted.end();
  if (need_heads && !sweep_tool::FindAssets(kTool, FACECAST_DEFAULT_ASSETS_REF, &assets)) return 0;
  const fs::path sdm = fs::path(FACECAST_TEST_SOURCE_DIR) / "assets/face/facecast_lips.sdm";
  Result<std::unique_ptr<LipRegressor>> reg = LipRegressor::Load(sdm);
  if (!reg.ok()) {
    std::fprintf(stderr, "%s: %s\n", kTool, reg.message().c_str());
    return 1;
  }
  for (const std::string& w : wanted) {
    if (w.rfind("track-", 0) == 0) {
      const bool plain = w == "track-plain";
      const char* file = plain ? "facecap_plain.glb" : "facecap_head_generic_mit.glb";
      const std::uint64_t seed = plain ? 25 : 35;  // lips_fit_real_test's wearings.
      if (!rigging_test::HaveAssets(file, "facial.csv")) {
        std::fprintf(stderr,
                     "%s: %s/gltf/facecap/%s or curves/livelinkface/facial.csv: no such file\n",
                     kTool, assets.c_str(), file);
        return 1;
      }
      std::fprintf(stderr, "%s: %s: personalising and rigging (wearing %llu)\n", kTool, file,
                   static_cast<unsigned long long>(seed));
      const lipsfit::Head h = lipsfit::BuildHead(file, seed);
      if (!h.ok) return 1;
      const std::vector<lipsfit::Weights> take = lipsfit::FacialTake();
      // The personal model with its landmarks as personalisation leaves them, the same model with
      // its landmarks defined on its own mesh (FindLipLandmarks, as on the true rig), the true rig.
      PersonalFace defined = h.refined;
      Result<LipLandmarks> own = FindLipLandmarks(defined.model);
      if (!own.ok()) {
        std::fprintf(stderr, "%s: %s personal model: %s\n", kTool, file, own.message().c_str());
        return 1;
      }
      defined.model.landmarks = own->vertices;
      // Mesh or pose: the same offset at the personalisation's own pose, the neutral in its wearing
      // (OracleOffsets is the truth less the model; sign flipped to model less truth, as below).
      for (const PersonalFace* face : std::vector<const PersonalFace*>{&h.refined, &defined}) {
        std::printf("\n%s, %s: model less truth at the personalisation's pose (x, y px):", file,
                    face == &h.refined ? "landmarks as personalised" : "landmarks defined on it");
        const std::vector<Eigen::Vector2f> o = lipsfit::OracleOffsets(h, *face);
        for (std::size_t k = 0; k < o.size(); ++k)
          std::printf(" %zu:(%.1f,%.1f)", k, -o[k].x(), -o[k].y());
        // Could the regressor calibrate it? Its offsets on the same frames (the full cascade
        // twice from the model's projection, the confident frames' mean, as AdaptLandmarks).
        const std::vector<Eigen::Vector2f> r = lipsfit::RegressorOffsets(h, *face, **reg);
        double size = 0.0, left = 0.0;
        for (std::size_t k = 0; k < o.size() && k < r.size(); ++k) {
          size += o[k].norm() / o.size();
          left += (o[k] - r[k]).norm() / o.size();
        }
        std::printf(
            "\n  the offset's mean length %.2f px; the regressor's own offsets on those frames "
            "leave %.2f px of it\n",
            size, left);
      }
      FaceModel truth = h.rig;
      truth.landmarks = h.truth_vertices;
      for (int model = 0; model < 3; ++model) {
        Set set;
        set.near = true;
        const bool personal = model < 2;
        set.name = std::string(file) + (model == 0   ? ", tracking, personal model"
                                        : model == 1 ? ", tracking, personal model, landmarks "
                                                       "defined on its mesh"
                                                     : ", tracking, true rig and its landmarks");
        const PersonalFace& face = model == 0 ? h.refined : defined;
        const Scores s =
            personal ? MeasureTracking(**reg, h, face.model, face.camera_from_model, seed, take)
                     : MeasureTracking(**reg, h, truth, NominalCameraFromModel(h.rig), seed, take);
        Report(set, s);
        std::printf(
            "  the start (the model's landmarks at the previous frame's weights): error %.2f px, "
            "debiased %.2f px, held per-landmark offset %.2f px\n",
            s.start_px, s.start_debiased_px, s.start_held_px);
        // Where the held offset is (landmark order of face_generator.h; image y down).
        std::printf("  the start's held offset per landmark (x, y px):");
        for (std::size_t k = 0; k < s.start_offsets.size(); ++k)
          std::printf(" %zu:(%.1f,%.1f)", k, s.start_offsets[k].x(), s.start_offsets[k].y());
        std::printf("\n");
        if (gate_effect) {
          if (personal)
            GateEffect(**reg, h, face.model, face.camera_from_model, seed, take,
                       model == 0 ? "personal" : "personal, defined");
          else
            GateEffect(**reg, h, truth, NominalCameraFromModel(h.rig), seed, take, "true rig");
        }
        std::fflush(stdout);
      }
      continue;
    }
    for (int near = 0; near < 2; ++near) {
      for (int varied = 0; varied < 2; ++varied) {
        LipDataOptions o;
        o.images = static_cast<int>(images);
        o.starts_per_image = 1;
        o.near_start_fraction = near ? 1.0 : 0.0;
        o.vary_appearance = varied != 0;
        Set set;
        set.near = near != 0;
        std::fprintf(stderr, "%s: rendering %s%s, %s starts\n", kTool, w.c_str(),
                     varied ? " varied" : "", near ? "near" : "far");
        if (w == "avatars") {
          o.first_identity = 900000;
          set.name = std::string("our avatars") + (varied ? ", varied" : "");
          set.samples = RenderLipTrainingSamples(Generic(), o);
        } else {
          const char* file = w == "plain" ? "facecap_plain.glb" : "facecap_head_generic_mit.glb";
          Result<LipHead> head = LoadLipHead(Generic(), fs::path(assets) / "gltf/facecap" / file);
          if (!head.ok()) {
            std::fprintf(stderr, "%s: %s\n", kTool, head.message().c_str());
            return 1;
          }
          o.first_identity = varied ? 920000 : 910000;
          set.name = std::string(file) + (varied ? ", varied" : "");
          set.samples = RenderLipHeadSamples(*head, o);
        }
        Report(set, Measure(**reg, set));
        // train-lips' `bias` (the length of each landmark's mean error over the whole set) against
        // the held offset above, on the first 40 renders as the session-6 table had and on all.
        std::vector<LipTrainingSample> first(
            set.samples.begin(),
            set.samples.begin() + std::min<std::size_t>(40, set.samples.size()));
        std::printf("  train-lips' bias: %.2f px on 40 renders, %.2f px on %zu\n",
                    EvaluateLipRegressor(**reg, first).bias_px,
                    EvaluateLipRegressor(**reg, set.samples).bias_px, set.samples.size());
        std::fflush(stdout);
      }
    }
  }
  return 0;
}

}  // namespace
}  // namespace facecast::capture::face

int main(int argc, char** argv) { return facecast::capture::face::Main(argc, argv); }
