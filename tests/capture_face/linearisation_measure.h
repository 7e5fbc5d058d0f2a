// What the linearisation tests share (true_rig_test.cc, true_rig_rom_test.cc): a rig rendered
// through the headset performing a take and tracked with itself (the true rig: no model error) by
// several tracker variants on the same frames, and how far the depth samples' normals turn at the
// tracked weights: the neutral's normal against the posed mesh's, and the tracker's linear model
// of the normal (TrackerOptions::sample_normals "linear") against the posed mesh's.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "face_test_util.h"
#include "facecast/capture/face/face_model.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/capture/face/tracker.h"

namespace facecast::capture::face::linearisation_test {

using Weights = std::array<float, kChannelCount>;

struct NormalTurn {
  // Degrees, over every sample of every measured frame: the neutral's normal against the posed
  // mesh's at the tracked weights, and the linear model's against the posed mesh's.
  double neutral_p50 = 0.0, neutral_p90 = 0.0, neutral_p99 = 0.0, neutral_max = 0.0;
  double linear_p50 = 0.0, linear_p90 = 0.0, linear_p99 = 0.0, linear_max = 0.0;
  double over_10deg = 0.0;  // Fraction of the samples turned more than 10 degrees.
};

struct VariantFigures {
  LowerFaceScore score;     // Channels with truth sd > 0.01.
  double residual_m = 0.0;  // RMS over the frames of each frame's point-to-plane RMS.
  NormalTurn turn;          // Measured on every fourth frame.
  std::vector<Weights> estimates;
  double pose_mm = 0.0, pose_deg = 0.0;  // The tracker's pose error at the end, at the mouth.
};

struct Variant {
  std::string name;
  TrackerOptions options;
};

inline double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}

// The posed mesh's vertex normals at lower-face weights x (ComputeNormals, model frame).
inline void PosedNormals(const FaceModel& rig, const TrackedWeights& x,
                         std::vector<Eigen::Vector3f>* normals) {
  std::vector<Eigen::Vector3f> p = rig.neutral.positions;
  for (int c = 0; c < kTrackedCount; ++c) {
    if (x[c] == 0.0) continue;
    for (std::size_t v = 0; v < p.size(); ++v)
      p[v] += static_cast<float>(x[c]) * rig.expressions[kFirstLowerChannel + c][v];
  }
  ComputeNormals(p, rig.neutral.indices, normals);
}

// The angles (degrees) at the tracker's samples between the posed mesh's normal at x and (a) the
// neutral's, (b) the linear model's: normalize(n0 + sum_c x_c (n(b0 + B_c) - n(b0))), computed here
// from the mesh, independently of the tracker's tables.
inline void MeasureTurn(const FaceModel& rig, const std::vector<Eigen::Vector3f>& base,
                        const std::vector<std::vector<Eigen::Vector3f>>& single,
                        const FaceTracker& tracker, const TrackedWeights& x,
                        std::vector<double>* neutral, std::vector<double>* linear) {
  std::vector<Eigen::Vector3f> posed;
  PosedNormals(rig, x, &posed);
  auto at = [](const std::vector<Eigen::Vector3f>& n, const FaceTracker::SurfacePoint& p) {
    return Eigen::Vector3f(p.barycentric[0] * n[p.vertices[0]] +
                           p.barycentric[1] * n[p.vertices[1]] +
                           p.barycentric[2] * n[p.vertices[2]]);
  };
  for (const FaceTracker::SurfacePoint& p : tracker.sample_points()) {
    const Eigen::Vector3f truth = at(posed, p).normalized();
    const Eigen::Vector3f n0 = at(base, p);
    Eigen::Vector3f lin = n0;
    for (int c = 0; c < kTrackedCount; ++c)
      if (x[c] != 0.0) lin += static_cast<float>(x[c]) * (at(single[c], p) - n0);
    auto angle = [&](const Eigen::Vector3f& a) {
      return std::acos(std::clamp(static_cast<double>(a.normalized().dot(truth)), -1.0, 1.0)) *
             57.29577951308232;
    };
    neutral->push_back(angle(n0));
    linear->push_back(angle(lin));
  }
}

// Renders `weights` of `rig` through the headset (wearing `seed`) and tracks them with the rig
// itself by every variant, depth alone, from the nominal pose.
inline std::vector<VariantFigures> TrackVariants(const FaceModel& rig,
                                                 const std::vector<Weights>& weights,
                                                 std::uint64_t seed,
                                                 const std::vector<Variant>& variants,
                                                 bool measure_turn) {
  std::vector<VariantFigures> out(variants.size());
  SyntheticCamera camera(rig, Headset(seed));
  std::vector<std::unique_ptr<FaceTracker>> trackers;
  for (const Variant& v : variants) {
    auto t = FaceTracker::Create(rig, camera.intrinsics(), NominalCameraFromModel(rig), v.options);
    EXPECT_TRUE(t.ok()) << t.message();
    if (!t.ok()) return {};
    trackers.push_back(std::move(*t));
  }
  std::vector<Eigen::Vector3f> base;
  std::vector<std::vector<Eigen::Vector3f>> single(kTrackedCount);
  if (measure_turn) {
    ComputeNormals(rig.neutral.positions, rig.neutral.indices, &base);
    for (int c = 0; c < kTrackedCount; ++c) {
      TrackedWeights e = TrackedWeights::Zero();
      e[c] = 1.0;
      PosedNormals(rig, e, &single[c]);
    }
  }
  std::vector<std::vector<Weights>> estimates(variants.size());
  std::vector<std::vector<double>> neutral(variants.size()), linear(variants.size());
  RgbdFrame frame;
  TrackResult r;
  for (std::size_t f = 0; f < weights.size(); ++f) {
    camera.Render(weights[f], Eigen::Isometry3f::Identity(), f / 30.0, &frame);
    for (std::size_t i = 0; i < trackers.size(); ++i) {
      if (f == 0) trackers[i]->LockPose(frame);
      trackers[i]->Track(frame, nullptr, &r);
      estimates[i].push_back(r.weights);
      out[i].residual_m += r.rms_residual_m * r.rms_residual_m / weights.size();
      if (measure_turn && f % 4 == 0)
        MeasureTurn(rig, base, single, *trackers[i], r.x, &neutral[i], &linear[i]);
    }
  }
  const Eigen::Vector3f mouth = MouthCentre(rig);
  for (std::size_t i = 0; i < variants.size(); ++i) {
    VariantFigures& fig = out[i];
    const Eigen::Isometry3f& got = trackers[i]->camera_from_model();
    fig.pose_mm = 1000.0 * (got * mouth - camera.CameraFromModel() * mouth).norm();
    fig.pose_deg =
        Eigen::AngleAxisf(got.linear() * camera.CameraFromModel().linear().transpose()).angle() *
        57.29577951308232;
    fig.score = ScoreLowerFace(weights, estimates[i], 0.01);
    fig.estimates = estimates[i];
    fig.residual_m = std::sqrt(fig.residual_m);
    if (!measure_turn) continue;
    NormalTurn& t = fig.turn;
    t.neutral_p50 = Percentile(neutral[i], 0.5);
    t.neutral_p90 = Percentile(neutral[i], 0.9);
    t.neutral_p99 = Percentile(neutral[i], 0.99);
    t.neutral_max = Percentile(neutral[i], 1.0);
    t.linear_p50 = Percentile(linear[i], 0.5);
    t.linear_p90 = Percentile(linear[i], 0.9);
    t.linear_p99 = Percentile(linear[i], 0.99);
    t.linear_max = Percentile(linear[i], 1.0);
    t.over_10deg = neutral[i].empty()
                       ? 0.0
                       : std::count_if(neutral[i].begin(), neutral[i].end(), [](double a) {
                           return a > 10.0;
                         }) / static_cast<double>(neutral[i].size());
  }
  return out;
}

// One line of figures per variant (the ROM test and the normals sweep tool print the same).
inline void PrintVariant(const char* file, std::uint64_t seed, const char* take, const Variant& v,
                         const VariantFigures& fig) {
  std::printf(
      "%s seed %llu %s [%s]: RMSE %.4f, correlation %.3f over %d, residual %.3f mm, pose error "
      "%.2f mm %.2f deg; normals "
      "turned p50/p90/p99/max %.1f/%.1f/%.1f/%.1f deg (%.1f %% over 10), linear model off by "
      "%.2f/%.2f/%.2f/%.1f deg\n",
      file, static_cast<unsigned long long>(seed), take, v.name.c_str(), fig.score.rmse,
      fig.score.correlation, fig.score.moving, 1000.0 * fig.residual_m, fig.pose_mm, fig.pose_deg,
      fig.turn.neutral_p50, fig.turn.neutral_p90, fig.turn.neutral_p99, fig.turn.neutral_max,
      100.0 * fig.turn.over_10deg, fig.turn.linear_p50, fig.turn.linear_p90, fig.turn.linear_p99,
      fig.turn.linear_max);
}

}  // namespace facecast::capture::face::linearisation_test
