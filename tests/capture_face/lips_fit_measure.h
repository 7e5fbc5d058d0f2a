// What the lips add to tracking a real person's personal model (issue 9, points 3 / 5): the
// personal model exactly as example_rigging_measure.h builds it (personalised through the headset,
// example-rigged from the simulated enrolment) and the true rig, tracking the same renders of a
// facecap head (../shared/assets-ref) with several landmark sources at once:
// - none (depth alone);
// - oracle: the renders' true landmark pixels (the head's own FindLipLandmarks vertices projected
//   through the true pose, what a `landmarks.csv` of the synthetic camera holds) plus Gaussian
//   noise, so that what the lips *could* add is measured apart from the regressor;
// - the lip regressor (FindLips), the real path.
// The models' landmark vertices: as personalisation leaves them (the generic face's), re-picked
// where the regressor finds the lips in the personalisation frames (AdaptLandmarks, what
// `personalize` does), or the oracle correspondence (the personal vertex nearest the head's own
// landmark point at the personalisation's neutral, through the true pose).
#pragma once

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "example_rigging_measure.h"
#include "face_test_util.h"
#include "facecast/capture/face/lip_landmarks.h"
#include "facecast/capture/face/lip_regressor.h"

namespace facecast::capture::face::lipsfit {

namespace fs = std::filesystem;
using rigging_test::Weights;

// The heads' mouth corners move mostly along the surface (frown: down, stretch: sideways), which
// point-to-plane depth hardly sees and an image does.
inline bool IsCornerChannel(int c) {
  const std::string_view n = kChannels[c].name;
  return n == "mouthFrownLeft" || n == "mouthFrownRight" || n == "mouthStretchLeft" ||
         n == "mouthStretchRight";
}

struct GroupScore {
  double rmse = 0.0, correlation = 0.0;
  int moving = 0;
};
struct LipsScore {
  LowerFaceScore all;
  GroupScore corners, rest;
  double neutral_max = 0.0;
  int neutral_channel = kFirstLowerChannel;
};

inline GroupScore ScoreGroup(const std::vector<Weights>& truth, const std::vector<Weights>& est,
                             bool corners, double moving_sd = 0.01) {
  GroupScore g;
  const double n = static_cast<double>(truth.size());
  double sq = 0.0;
  int channels = 0;
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    if (IsCornerChannel(c) != corners) continue;
    ++channels;
    double mt = 0.0, me = 0.0;
    for (std::size_t f = 0; f < truth.size(); ++f) {
      sq += std::pow(est[f][c] - truth[f][c], 2) / n;
      mt += truth[f][c] / n;
      me += est[f][c] / n;
    }
    double vt = 0.0, ve = 0.0, cov = 0.0;
    for (std::size_t f = 0; f < truth.size(); ++f) {
      vt += std::pow(truth[f][c] - mt, 2);
      ve += std::pow(est[f][c] - me, 2);
      cov += (truth[f][c] - mt) * (est[f][c] - me);
    }
    if (std::sqrt(vt / n) > moving_sd && ve > 0.0) {
      g.correlation += cov / std::sqrt(vt * ve);
      ++g.moving;
    }
  }
  g.rmse = channels > 0 ? std::sqrt(sq / channels) : 0.0;
  if (g.moving > 0) g.correlation /= g.moving;
  return g;
}

// One tracker on the shared renders.
struct Variant {
  std::string name;
  const FaceModel* model = nullptr;
  Eigen::Isometry3f camera_from_model = Eigen::Isometry3f::Identity();
  enum class Lips { kNone, kOracle, kRegressor } lips = Lips::kNone;
  double noise_px = 0.0;   // Oracle: Gaussian noise per coordinate, every frame ...
  double bias_px = 0.0;    // ... plus a per-landmark offset drawn once per take.
  double sigma_px = 6.0;   // TrackerOptions::landmark_sigma_px.
  TrackerOptions options;  // sigma_px is written into it.
  // Subtracted from the landmarks given (and added to the regressor's start): where the model's
  // landmark vertices project on the person's neutral against where the lips are (empty: none).
  std::vector<Eigen::Vector2f> offset;
  std::vector<Weights> still;   // Filled by Run: the neutral's estimates ...
  std::vector<Weights> moving;  // ... and the take's.
  double landmark_px = 0.0;     // Mean error of the landmarks given against the truth.
  int given = 0;                // Frames with landmarks given.
  // The landmarks' error given against the truth, per coordinate over the take's frames with lips:
  // the per-landmark mean's RMS (a bias held over the take), the RMS about that mean, and the
  // frame-to-frame change's RMS / sqrt(2) (what white noise of that sigma gives).
  double bias_rms_px = 0.0, spread_rms_px = 0.0, jitter_rms_px = 0.0;
  LipsScore score;
};

// What a head's renders need: the rig (without landmarks, so the camera aims as every other test
// renders it) and its own landmark vertices, whose projections are the oracle.
struct Head {
  FaceModel rig;
  std::vector<std::int32_t> truth_vertices;
  PersonalFace personal, refined;  // Personalised; and example-rigged (what a user tracks with).
  Eigen::Isometry3f rig_pose = Eigen::Isometry3f::Identity();  // Personalisation wearing, true.
  std::vector<RgbdFrame> neutral_frames;                       // The personalisation's frames.
  CameraIntrinsics k;
  bool ok = false;
};

// Personalised and rigged exactly as rigging_test::MeasureHead does (same seeds; `lip_line` as
// there); with `personal_model` false only the rig and its landmarks (for the true rig alone).
inline Head BuildHead(const char* file, std::uint64_t seed, bool personal_model = true,
                      bool lip_line = false) {
  Head h;
  Result<FaceModel> rig = LoadFaceModelAny(AssetsRef() / "gltf/facecap" / file);
  EXPECT_TRUE(rig.ok()) << rig.message();
  if (!rig.ok()) return h;
  h.rig = *rig;
  Result<LipLandmarks> found = FindLipLandmarks(h.rig);
  EXPECT_TRUE(found.ok()) << found.message();
  if (!found.ok()) return h;
  h.truth_vertices = found->vertices;
  {
    SyntheticCamera camera(h.rig, Headset(seed));
    h.rig_pose = camera.CameraFromModel();
    h.k = camera.intrinsics();
    h.neutral_frames.resize(10);
    for (std::size_t f = 0; f < h.neutral_frames.size(); ++f)
      camera.Render({}, Eigen::Isometry3f::Identity(), f / 30.0, &h.neutral_frames[f]);
  }
  if (!personal_model) {
    h.ok = true;
    return h;
  }
  cv::Mat neutral_depth;
  Result<PersonalizeResult> personal =
      rigging_test::PersonalizeThroughHeadset(h.rig, seed, &neutral_depth, nullptr, lip_line);
  EXPECT_TRUE(personal.ok()) << personal.message();
  if (!personal.ok()) return h;
  h.personal = personal->face;
  std::vector<Weights> performed;
  CameraIntrinsics k;
  std::vector<RiggingExample> examples = rigging_test::Enrol(h.rig, seed + 500, &performed, &k);
  examples.push_back(rigging_test::NeutralExample(neutral_depth));
  h.refined = personal->face;
  Result<ExampleRiggingResult> rigged = RigFromExamples(k, examples, h.refined.camera_from_model,
                                                        ExampleRiggingOptions{}, &h.refined.model);
  EXPECT_TRUE(rigged.ok()) << rigged.message();
  h.ok = rigged.ok();
  return h;
}

// The oracle correspondence: per landmark, the front-facing vertex of `face` (same part as its
// current landmark) nearest the head's own landmark vertex at the personalisation's neutral,
// compared in the camera frame of that wearing (the true pose for the rig, the personalisation's
// for the model).
inline std::vector<std::int32_t> OracleCorrespondence(const Head& h, const PersonalFace& face) {
  const FaceModel& m = face.model;
  std::vector<std::int32_t> out = m.landmarks;
  for (std::size_t j = 0; j < out.size() && j < h.truth_vertices.size(); ++j) {
    const Eigen::Vector3f target = h.rig_pose * h.rig.neutral.positions[h.truth_vertices[j]];
    float best = 1e9f;
    for (int v = 0; v < m.neutral.vertex_count(); ++v) {
      if (m.parts[v] != m.parts[m.landmarks[j]]) continue;
      const Eigen::Vector3f p = face.camera_from_model * m.neutral.positions[v];
      const Eigen::Vector3f n = face.camera_from_model.linear() * m.neutral.normals[v];
      if (-n.dot(p.normalized()) < 0.2f) continue;
      const float d = (p - target).squaredNorm();
      if (d < best) best = d, out[j] = v;
    }
  }
  return out;
}

// The model's landmark vertices projected at its neutral through the personalisation's pose.
inline std::vector<Eigen::Vector2f> ProjectNeutral(const PersonalFace& face,
                                                   const CameraIntrinsics& k) {
  std::vector<Eigen::Vector2f> out;
  for (std::int32_t l : face.model.landmarks) {
    const Eigen::Vector3f p = face.camera_from_model * face.model.neutral.positions[l];
    out.emplace_back(static_cast<float>(k.fx * p.x() / p.z() + k.cx),
                     static_cast<float>(k.fy * p.y() / p.z() + k.cy));
  }
  return out;
}

// Oracle offsets: the head's true landmark pixels in the personalisation's wearing less the model's
// landmarks projected there.
inline std::vector<Eigen::Vector2f> OracleOffsets(const Head& h, const PersonalFace& face) {
  std::vector<Eigen::Vector2f> out = ProjectNeutral(face, h.k);
  for (std::size_t j = 0; j < out.size() && j < h.truth_vertices.size(); ++j) {
    const Eigen::Vector3f p = h.rig_pose * h.rig.neutral.positions[h.truth_vertices[j]];
    out[j] = Eigen::Vector2f(static_cast<float>(h.k.fx * p.x() / p.z() + h.k.cx),
                             static_cast<float>(h.k.fy * p.y() / p.z() + h.k.cy)) -
             out[j];
  }
  return out;
}

// The regressor's offsets: where it finds the lips in the personalisation frames (mean over the
// confident ones, two descents from the model's projection, as AdaptLandmarks) less the model's
// projection.
inline std::vector<Eigen::Vector2f> RegressorOffsets(const Head& h, const PersonalFace& face,
                                                     LipRegressor& regressor) {
  const std::vector<Eigen::Vector2f> start = ProjectNeutral(face, h.k);
  std::vector<Eigen::Vector2f> mean(start.size(), Eigen::Vector2f::Zero()), result, first;
  int used = 0;
  for (const RgbdFrame& f : h.neutral_frames) {
    regressor.Predict(f.color, start, &first);
    if (regressor.Predict(f.color, first, &result) < kMinLipConfidence) continue;
    for (std::size_t j = 0; j < mean.size(); ++j) mean[j] += result[j];
    ++used;
  }
  for (std::size_t j = 0; j < mean.size(); ++j)
    mean[j] = used > 0 ? Eigen::Vector2f(mean[j] / used - start[j]) : Eigen::Vector2f::Zero();
  return mean;
}

// The oracle of correspondence in motion as well as at rest: the personal model with the head's
// own landmark vertices appended (isolated vertices, in no triangle, so the depth term does not
// see them): their neutral positions and every channel's displacements are the rig's, carried into
// the personal model's frame through the personalisation wearing's true pose. The landmark term
// then sees exactly how the real landmarks move; the depth term is the personal model's.
inline PersonalFace WithRigLandmarks(const Head& h, const PersonalFace& face) {
  PersonalFace out = face;
  FaceModel& m = out.model;
  const Eigen::Isometry3f t = face.camera_from_model.inverse() * h.rig_pose;
  m.landmarks.clear();
  for (std::int32_t l : h.truth_vertices) {
    m.landmarks.push_back(m.neutral.vertex_count());
    m.neutral.positions.push_back(t * h.rig.neutral.positions[l]);
    m.neutral.normals.push_back(t.linear() * h.rig.neutral.normals[l]);
    m.neutral.uvs.push_back(Eigen::Vector2f::Zero());
    m.neutral.colors.push_back(m.neutral.colors.front());
    m.parts.push_back(VertexPart::kSkin);
    for (int c = 0; c < kChannelCount; ++c)
      m.expressions[c].push_back(h.rig.has_expression[c]
                                     ? Eigen::Vector3f(t.linear() * h.rig.expressions[c][l])
                                     : Eigen::Vector3f::Zero());
  }
  return out;
}

inline void Score(const std::vector<Weights>& performance, Variant* v) {
  v->score.all = ScoreLowerFace(performance, v->moving, 0.01);
  v->score.corners = ScoreGroup(performance, v->moving, true);
  v->score.rest = ScoreGroup(performance, v->moving, false);
  v->score.neutral_max = 0.0;
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    double mean = 0.0;
    for (const Weights& e : v->still) mean += e[c] / v->still.size();
    if (mean > v->score.neutral_max) v->score.neutral_max = mean, v->score.neutral_channel = c;
  }
}

// Tracks the neutral (30 frames, wearing `seed`) and `performance` (wearing seed + 1) of the head
// with every variant at once, each frame rendered once.
inline void Run(const Head& h, const std::vector<Weights>& performance, std::uint64_t seed,
                LipRegressor* regressor, std::vector<Variant>* variants) {
  for (int pass = 0; pass < 2; ++pass) {
    const std::vector<Weights> neutral(30, Weights{});
    const std::vector<Weights>& weights = pass == 0 ? neutral : performance;
    SyntheticCamera camera(h.rig, Headset(seed + pass));
    std::vector<std::unique_ptr<FaceTracker>> trackers;
    std::vector<std::mt19937_64> rngs;
    std::vector<std::vector<Eigen::Vector2f>> biases;
    for (Variant& v : *variants) {
      v.options.landmark_sigma_px = v.sigma_px;
      auto t = FaceTracker::Create(*v.model, camera.intrinsics(), v.camera_from_model, v.options);
      ASSERT_TRUE(t.ok()) << v.name << ": " << t.message();
      trackers.push_back(std::move(*t));
      rngs.emplace_back(seed * 131 + trackers.size());
      // Drawn only when asked for, so the noise of the other variants stays what it was.
      std::normal_distribution<double> g(0.0, 1.0);
      biases.emplace_back(h.truth_vertices.size(), Eigen::Vector2f::Zero());
      for (std::size_t j = 0; v.bias_px > 0.0 && j < h.truth_vertices.size(); ++j) {
        const double bx = v.bias_px * g(rngs.back()), by = v.bias_px * g(rngs.back());
        biases.back()[j] = Eigen::Vector2f(static_cast<float>(bx), static_cast<float>(by));
      }
      (pass == 0 ? v.still : v.moving).clear();
      if (pass == 1) v.landmark_px = 0.0, v.given = 0;
    }
    RgbdFrame frame;
    std::vector<TrackResult> results(variants->size());
    // Per variant and landmark: the error's sum and sum of squares, and the last frame's error.
    const std::size_t count = h.truth_vertices.size();
    std::vector<std::vector<Eigen::Vector2d>> sum(variants->size(),
                                                  std::vector<Eigen::Vector2d>(count)),
        last(variants->size(), std::vector<Eigen::Vector2d>(count));
    std::vector<double> sq(variants->size(), 0.0), step2(variants->size(), 0.0);
    std::vector<int> steps(variants->size(), 0);
    std::vector<char> had(variants->size(), 0);
    for (auto& v : sum)
      for (auto& e : v) e.setZero();
    std::vector<Eigen::Vector2f> truth, given, start;
    std::normal_distribution<double> gauss(0.0, 1.0);
    for (std::size_t f = 0; f < weights.size(); ++f) {
      camera.Render(weights[f], Eigen::Isometry3f::Identity(), f / 30.0, &frame);
      truth.clear();
      for (std::int32_t l : h.truth_vertices) {
        const Eigen::Vector3f p = camera.CameraFromModel() * camera.vertices()[l];
        truth.emplace_back(static_cast<float>(h.k.fx * p.x() / p.z() + h.k.cx),
                           static_cast<float>(h.k.fy * p.y() / p.z() + h.k.cy));
      }
      for (std::size_t i = 0; i < variants->size(); ++i) {
        Variant& v = (*variants)[i];
        if (f == 0) trackers[i]->LockPose(frame);
        const std::vector<Eigen::Vector2f>* lips = nullptr;
        if (v.lips == Variant::Lips::kOracle) {
          given = truth;
          for (std::size_t j = 0; j < given.size(); ++j)
            given[j] +=
                biases[i][j] + Eigen::Vector2f(static_cast<float>(v.noise_px * gauss(rngs[i])),
                                               static_cast<float>(v.noise_px * gauss(rngs[i])));
          lips = &given;
        } else if (v.lips == Variant::Lips::kRegressor && regressor != nullptr) {
          trackers[i]->ProjectLandmarks(results[i].x, &start);
          for (std::size_t j = 0; j < v.offset.size() && j < start.size(); ++j)
            start[j] += v.offset[j];
          if (regressor->Predict(frame.color, start, &given, LipStart::kTracked) >=
              kMinLipConfidence)
            lips = &given;
        }
        if (lips != nullptr && pass == 1) {
          v.landmark_px += MeanLandmarkError(*lips, truth);
          ++v.given;
          for (std::size_t j = 0; j < count && j < lips->size(); ++j) {
            const Eigen::Vector2d e = ((*lips)[j] - truth[j]).cast<double>();
            sum[i][j] += e;
            sq[i] += e.squaredNorm();
            if (had[i]) step2[i] += (e - last[i][j]).squaredNorm();
            last[i][j] = e;
          }
          steps[i] += had[i] ? 1 : 0;
          had[i] = 1;
        } else if (pass == 1) {
          had[i] = 0;
        }
        if (lips != nullptr && !v.offset.empty()) {
          for (std::size_t j = 0; j < v.offset.size() && j < given.size(); ++j)
            given[j] -= v.offset[j];
        }
        trackers[i]->Track(frame, lips, &results[i]);
        (pass == 0 ? v.still : v.moving).push_back(results[i].weights);
      }
    }
    for (std::size_t i = 0; pass == 1 && i < variants->size(); ++i) {
      Variant& v = (*variants)[i];
      if (v.given == 0 || count == 0) continue;
      double mean2 = 0.0;
      for (const Eigen::Vector2d& s_j : sum[i]) mean2 += (s_j / v.given).squaredNorm();
      // Per coordinate: 2 coordinates per landmark.
      v.bias_rms_px = std::sqrt(mean2 / (2.0 * count));
      v.spread_rms_px =
          std::sqrt(std::max(0.0, sq[i] / (2.0 * count * v.given) - mean2 / (2.0 * count)));
      v.jitter_rms_px = steps[i] > 0 ? std::sqrt(step2[i] / (4.0 * count * steps[i])) : 0.0;
    }
  }
  for (Variant& v : *variants) {
    if (v.given > 0) v.landmark_px /= v.given;
    Score(performance, &v);
  }
}

inline void Print(const char* head, const Variant& v) {
  std::printf(
      "%s | %-34s | %.4f / %.3f | corners %.4f / %.3f (%d) | rest %.4f / %.3f (%d) | neutral %s "
      "%.3f | lips %.2f px in %d (per coordinate: bias %.2f, about it %.2f, frame to frame %.2f)\n",
      head, v.name.c_str(), v.score.all.rmse, v.score.all.correlation, v.score.corners.rmse,
      v.score.corners.correlation, v.score.corners.moving, v.score.rest.rmse,
      v.score.rest.correlation, v.score.rest.moving,
      std::string(kChannels[v.score.neutral_channel].name).c_str(), v.score.neutral_max,
      v.landmark_px, v.given, v.bias_rms_px, v.spread_rms_px, v.jitter_rms_px);
}

inline std::vector<Weights> FacialTake(int frames = 300) {
  return LiveLinkTake("facial.csv", 30.0, frames);
}

}  // namespace facecast::capture::face::lipsfit
