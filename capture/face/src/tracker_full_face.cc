// The tracker's full-face mode (TrackerOptions::full_face; enrolment, where the camera stands
// outside the headset and sees the whole face): the same bounded Gauss-Newton fit as Track(), over
// all 28 channels at once, on surface samples of everything any channel moves. Kept apart from the
// lower-face path so that the head-mounted tracker's per-frame code stays the 20-channel one.
#include <algorithm>
#include <cmath>

#include "facecast/capture/face/tracker.h"
#include "facecast/shared/frame.h"
#include "tracker_fit.h"

namespace facecast::capture::face {

void FaceTracker::SelectFullFaceSamples(const std::vector<char>& usable,
                                        const std::vector<Eigen::Vector2f>& pixel) {
  const FaceMesh& mesh = model_.neutral;
  const int n = mesh.vertex_count();
  std::vector<char> moved(n, 0);
  for (int v = 0; v < n; ++v) {
    float most = 0.0f;
    for (int c = 0; c < kChannelCount; ++c) most = std::max(most, model_.expressions[c][v].norm());
    moved[v] = most >= 2e-4f;
  }
  std::vector<int> triangles;
  std::vector<double> area;
  const double total =
      tracker_fit::MovedTriangles(mesh, usable, moved, pixel, &triangles, &area, nullptr);
  auto make = [&](const std::uint32_t* i, const Eigen::Vector3f& b) {
    return tracker_fit::MakeSample<kChannelCount, FullSample>(model_, normal_rates_, 0,
                                                              camera_from_model_, i, b);
  };
  // As SelectSamples: each triangle's share of max_samples by projected area, on the R2 sequence.
  tracker_fit::PlaceByArea(mesh, triangles, area, total, options_.max_samples, make,
                           &full_samples_);
  tracker_fit::PlaceOnLandmarks(landmark_vertices_, make, &full_landmark_samples_);
}

void FaceTracker::TrackFullFace(const RgbdFrame& frame,
                                const std::vector<Eigen::Vector2f>* landmarks, TrackResult* out) {
  using Vec = BoxQpVector<kChannelCount>;
  full_x_.tail<kTrackedCount>() = x_;  // x_ is the lower face's state (Reset, LockPose zero it).
  const Vec previous = full_x_;
  const bool use_landmarks = landmarks != nullptr &&
                             landmarks->size() == full_landmark_samples_.size() &&
                             !full_landmark_samples_.empty();
  const bool depth_ok = frame.depth.type() == CV_16UC1 && frame.depth.cols == k_.width &&
                        frame.depth.rows == k_.height;
  // A channel the model has no expression for carries no information: held at 0. No activation
  // cost here: enrolment's figures (capture/face/README.md) were measured without it.
  // "exact" normals are the head-mounted path's reference; here the linear model stands in.
  const tracker_fit::NormalModel normals =
      normal_model_ == static_cast<int>(tracker_fit::NormalModel::kNeutral)
          ? tracker_fit::NormalModel::kNeutral
          : tracker_fit::NormalModel::kLinear;
  Vec upper = Vec::Ones();
  for (int c = 0; c < kChannelCount; ++c)
    if (!model_.has_expression[c]) upper[c] = 0.0;
  const tracker_fit::FitTotals totals =
      tracker_fit::FitWeights<kChannelCount, tracker_fit::PixelRounding::kFloor>(
          frame, depth_ok, k_, options_, rim_y_, full_samples_, normals, nullptr,
          [](const Eigen::Matrix<float, kChannelCount, 1>&) {}, full_landmark_samples_, landmarks,
          use_landmarks, previous, upper, /*activation_cost=*/0.0, &full_x_);
  out->qp_iterations = totals.qp_iterations;
  const double sum_r2 = totals.sum_r2, sum_l2 = totals.sum_l2;
  const int associated = totals.associated;
  if (associated == 0) full_x_ = previous;  // No usable depth: hold the weights.
  x_ = full_x_.tail<kTrackedCount>();
  if (locked_ && depth_ok && associated > 0 && options_.pose_memory_frames > 0) RefinePose(frame);
  const double rms = associated > 0 ? std::sqrt(sum_r2 / associated) : 0.0;
  out->x = x_;
  for (int c = 0; c < kChannelCount; ++c) out->weights[c] = static_cast<float>(full_x_[c]);
  out->rms_residual_m = rms;
  out->landmark_rms_px = use_landmarks ? std::sqrt(sum_l2 / full_landmark_samples_.size()) : 0.0;
  out->associated = associated;
  const double fraction =
      full_samples_.empty() ? 0.0 : static_cast<double>(associated) / full_samples_.size();
  const double quality = std::exp(-rms / (3.0 * options_.depth_sigma_m));
  out->confidence = associated > 0 ? std::clamp(fraction * (0.5 + 0.5 * quality), 0.0, 1.0) : 0.0;
  out->flags = use_landmarks ? 0 : static_cast<std::uint8_t>(kLipsNotFound);
  if (locked_) out->confidence *= 0.5 + 0.5 * lock_.confidence;
  if ((locked_ && lock_.unsure) || out->confidence < options_.lost_confidence)
    out->flags |= kLowerFaceLost;
}

}  // namespace facecast::capture::face
