#include "facecast/capture/face/tracker.h"

#include <algorithm>
#include <cmath>

#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/shared/log.h"

namespace facecast::capture::face {

bool TrackerOptions::IsValid(std::string* why) const {
  if (max_samples < 20 || max_samples > 100000) {
    *why = "max_samples must be in [20, 100000]";
    return false;
  }
  if (gauss_newton_iterations < 1 || gauss_newton_iterations > 50) {
    *why = "gauss_newton_iterations must be in [1, 50]";
    return false;
  }
  if (!(max_depth_gap_m > 0) || !(depth_sigma_m > 0) || !(landmark_sigma_px > 0) ||
      !(temporal_sigma > 0) || !(prior_sigma > 0)) {
    *why = "gaps and sigmas must be positive";
    return false;
  }
  if (lock_icp_iterations < 0 || !(lock_icp_distance_m > 0)) {
    *why = "lock_icp_iterations >= 0 and lock_icp_distance_m > 0";
    return false;
  }
  return true;
}

Eigen::Isometry3f NominalCameraFromModel(const FaceModel& model, double distance_m) {
  const Eigen::Vector3f centre =
      MouthCentre(model) + Eigen::Vector3f(0.0f, 0.0f, static_cast<float>(distance_m));
  Eigen::Matrix3f r;
  r << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  Eigen::Isometry3f t = Eigen::Isometry3f::Identity();
  t.linear() = r;
  t.translation() = -r * centre;
  return t;
}

Result<std::unique_ptr<FaceTracker>> FaceTracker::Create(const FaceModel& model,
                                                         const CameraIntrinsics& intrinsics,
                                                         const Eigen::Isometry3f& guess,
                                                         const TrackerOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return Status::Error("tracker options: " + why);
  if (!intrinsics.IsValid(&why)) return Status::Error("intrinsics: " + why);
  FACECAST_RETURN_IF_ERROR(ValidateFaceModel(model));
  int lower = 0;
  for (int c = 0; c < kTrackedCount; ++c) lower += model.has_expression[kFirstLowerChannel + c];
  if (lower == 0) return Status::Error("face model has none of the lower-face expressions");
  std::unique_ptr<FaceTracker> t(new FaceTracker());
  t->model_ = model;
  t->k_ = intrinsics;
  t->options_ = options;
  t->camera_from_model_ = guess;
  t->landmark_vertices_.assign(model.landmarks.begin(), model.landmarks.end());
  t->SelectSamples();
  if (t->samples_.size() < 20)
    return Status::Error("fewer than 20 model vertices are visible from the camera pose");
  return t;
}

void FaceTracker::SelectSamples() {
  const FaceMesh& mesh = model_.neutral;
  const int n = mesh.vertex_count();
  const Eigen::Matrix3f r = camera_from_model_.linear();
  std::vector<int> candidates;
  for (int v = 0; v < n; ++v) {
    if (model_.parts[v] == VertexPart::kMouthInterior) continue;
    float moved = 0.0f;
    for (int c = 0; c < kTrackedCount; ++c)
      moved = std::max(moved, model_.expressions[kFirstLowerChannel + c][v].norm());
    if (moved < 2e-4f) continue;  // Only vertices the lower-face channels move carry information.
    const Eigen::Vector3f p = camera_from_model_ * mesh.positions[v];
    const Eigen::Vector3f nrm = r * mesh.normals[v];
    if (p.z() < 0.03f || nrm.dot(p.normalized()) > -0.3f)
      continue;  // Behind, or not facing the camera.
    const double u = k_.fx * p.x() / p.z() + k_.cx, w = k_.fy * p.y() / p.z() + k_.cy;
    if (u < 2 || w < 2 || u > k_.width - 3 || w > k_.height - 3) continue;
    candidates.push_back(v);
  }
  // An even subset, deterministic.
  sample_vertices_.clear();
  const int want = std::min<int>(options_.max_samples, static_cast<int>(candidates.size()));
  for (int i = 0; i < want; ++i)
    sample_vertices_.push_back(candidates[static_cast<std::size_t>(i) * candidates.size() / want]);
  auto make = [&](int v) {
    Sample s;
    for (int c = 0; c < kTrackedCount; ++c)
      s.c.col(c) = r * model_.expressions[kFirstLowerChannel + c][v];
    s.p0 = camera_from_model_ * mesh.positions[v];
    s.n = r * mesh.normals[v];
    return s;
  };
  samples_.clear();
  for (int v : sample_vertices_) samples_.push_back(make(v));
  landmark_samples_.clear();
  for (int v : landmark_vertices_) landmark_samples_.push_back(make(v));
}

IcpResult FaceTracker::LockPose(const RgbdFrame& frame) {
  // Target: the model at the current weights (model frame, front-facing vertices), source: the
  // depth points, brought into the model frame by the current pose.
  const FaceMesh& mesh = model_.neutral;
  std::vector<Eigen::Vector3f> shape = mesh.positions;
  for (int c = 0; c < kTrackedCount; ++c) {
    if (x_[c] == 0.0) continue;
    for (int v = 0; v < mesh.vertex_count(); ++v)
      shape[v] += static_cast<float>(x_[c]) * model_.expressions[kFirstLowerChannel + c][v];
  }
  std::vector<Eigen::Vector3f> normals;
  ComputeNormals(shape, mesh.indices, &normals);
  std::vector<Eigen::Vector3d> points, nrm;
  for (int v = 0; v < mesh.vertex_count(); ++v) {
    if (model_.parts[v] == VertexPart::kMouthInterior || normals[v].z() < 0.0f) continue;
    points.push_back(shape[v].cast<double>());
    nrm.push_back(normals[v].cast<double>());
  }
  PointToPlaneIcp icp(std::move(points), std::move(nrm), options_.lock_icp_distance_m);
  std::vector<Eigen::Vector3d> source;
  for (int y = 0; y < frame.depth.rows; y += 2) {
    const std::uint16_t* d = frame.depth.ptr<std::uint16_t>(y);
    for (int x = 0; x < frame.depth.cols; x += 2) {
      if (d[x] == 0) continue;
      const double z = d[x] * k_.depth_unit_m;
      source.emplace_back((x - k_.cx) / k_.fx * z, (y - k_.cy) / k_.fy * z, z);
    }
  }
  IcpOptions o;
  o.max_iterations = std::max(1, options_.lock_icp_iterations);
  o.max_correspondence_distance_m = options_.lock_icp_distance_m;
  IcpResult result = options_.lock_icp_iterations == 0
                         ? IcpResult{}
                         : icp.Align(source, camera_from_model_.inverse().cast<double>(), o);
  if (options_.lock_icp_iterations > 0 &&
      result.termination != IcpTermination::kNoCorrespondences) {
    camera_from_model_ = result.transformation.inverse().cast<float>();
    SelectSamples();
  }
  return result;
}

void FaceTracker::Reset() { x_.setZero(); }

void FaceTracker::ProjectLandmarks(const TrackedWeights& x,
                                   std::vector<Eigen::Vector2f>* out) const {
  out->resize(landmark_samples_.size());
  const Eigen::Matrix<float, kTrackedCount, 1> xf = x.cast<float>();
  for (std::size_t j = 0; j < landmark_samples_.size(); ++j) {
    const Eigen::Vector3f p = landmark_samples_[j].p0 + landmark_samples_[j].c * xf;
    (*out)[j] = Eigen::Vector2f(static_cast<float>(k_.fx * p.x() / p.z() + k_.cx),
                                static_cast<float>(k_.fy * p.y() / p.z() + k_.cy));
  }
}

void FaceTracker::Track(const RgbdFrame& frame, const std::vector<Eigen::Vector2f>* landmarks,
                        TrackResult* out) {
  using Mat = BoxQpMatrix<kTrackedCount>;
  using Vec = BoxQpVector<kTrackedCount>;
  const TrackedWeights previous = x_;
  const double wd = 1.0 / (options_.depth_sigma_m * options_.depth_sigma_m);
  const double wl = 1.0 / (options_.landmark_sigma_px * options_.landmark_sigma_px);
  const double wt = 1.0 / (options_.temporal_sigma * options_.temporal_sigma);
  const double wp = 1.0 / (options_.prior_sigma * options_.prior_sigma);
  const bool use_landmarks = landmarks != nullptr &&
                             landmarks->size() == landmark_samples_.size() &&
                             !landmark_samples_.empty();
  const bool depth_ok = frame.depth.type() == CV_16UC1 && frame.depth.cols == k_.width &&
                        frame.depth.rows == k_.height;
  const float unit = static_cast<float>(k_.depth_unit_m);
  const float fx = static_cast<float>(k_.fx), fy = static_cast<float>(k_.fy),
              cx = static_cast<float>(k_.cx), cy = static_cast<float>(k_.cy);
  const float gap2 = static_cast<float>(options_.max_depth_gap_m * options_.max_depth_gap_m);
  out->qp_iterations = 0;
  double sum_r2 = 0.0, sum_l2 = 0.0;
  int associated = 0;
  for (int step = 0; step < options_.gauss_newton_iterations; ++step) {
    // Normal equations of the linearised problem, accumulated in float per sample (lower triangle).
    Eigen::Matrix<float, kTrackedCount, kTrackedCount> af =
        Eigen::Matrix<float, kTrackedCount, kTrackedCount>::Zero();
    Eigen::Matrix<float, kTrackedCount, 1> bf = Eigen::Matrix<float, kTrackedCount, 1>::Zero();
    const Eigen::Matrix<float, kTrackedCount, 1> xf = x_.cast<float>();
    sum_r2 = 0.0;
    associated = 0;
    if (depth_ok) {
      for (const Sample& s : samples_) {
        const Eigen::Vector3f p = s.p0 + s.c * xf;
        if (p.z() <= 0.0f) continue;
        const int u = static_cast<int>(fx * p.x() / p.z() + cx + 0.5f);
        const int v = static_cast<int>(fy * p.y() / p.z() + cy + 0.5f);
        if (u < 0 || v < 0 || u >= k_.width || v >= k_.height) continue;
        const std::uint16_t raw = frame.depth.ptr<std::uint16_t>(v)[u];
        if (raw == 0) continue;
        const float z = raw * unit;
        const Eigen::Vector3f q((u - cx) / fx * z, (v - cy) / fy * z, z);
        if ((p - q).squaredNorm() > gap2) continue;
        const float r = s.n.dot(p - q);
        const Eigen::Matrix<float, kTrackedCount, 1> j = s.c.transpose() * s.n;
        af.selfadjointView<Eigen::Lower>().rankUpdate(j);
        bf += j * (j.dot(xf) - r);  // The linear residual r + j.(x' - x) = j.x' - (j.x - r).
        sum_r2 += static_cast<double>(r) * r;
        ++associated;
      }
    }
    Mat a = af.cast<double>() * wd;
    Vec b = bf.cast<double>() * wd;
    sum_l2 = 0.0;
    if (use_landmarks) {
      Eigen::Matrix<float, kTrackedCount, kTrackedCount> al =
          Eigen::Matrix<float, kTrackedCount, kTrackedCount>::Zero();
      Eigen::Matrix<float, kTrackedCount, 1> bl = Eigen::Matrix<float, kTrackedCount, 1>::Zero();
      for (std::size_t i = 0; i < landmark_samples_.size(); ++i) {
        const Sample& s = landmark_samples_[i];
        const Eigen::Vector3f p = s.p0 + s.c * xf;
        if (p.z() <= 0.0f) continue;
        const float iz = 1.0f / p.z();
        Eigen::Matrix<float, 2, 3> jp;
        jp << fx * iz, 0.0f, -fx * p.x() * iz * iz, 0.0f, fy * iz, -fy * p.y() * iz * iz;
        const Eigen::Matrix<float, 2, kTrackedCount> j = jp * s.c;
        const Eigen::Vector2f e =
            Eigen::Vector2f(fx * p.x() * iz + cx, fy * p.y() * iz + cy) - (*landmarks)[i];
        al.selfadjointView<Eigen::Lower>().rankUpdate(j.transpose());
        bl += j.transpose() * (j * xf - e);
        sum_l2 += e.squaredNorm();
      }
      a += al.cast<double>() * wl;
      b += bl.cast<double>() * wl;
    }
    a = a.selfadjointView<Eigen::Lower>();
    a.diagonal().array() += wt + wp;
    b += wt * previous;
    Vec x = x_;
    const BoxQpSummary summary =
        SolveBoxQpActiveSet<kTrackedCount>(a, b, Vec::Zero(), Vec::Ones(), &x, options_.qp);
    out->qp_iterations += summary.iterations;
    x_ = x;
  }
  const double rms = associated > 0 ? std::sqrt(sum_r2 / associated) : 0.0;
  out->x = x_;
  out->weights.fill(0.0f);
  for (int c = 0; c < kTrackedCount; ++c)
    out->weights[kFirstLowerChannel + c] = static_cast<float>(x_[c]);
  out->rms_residual_m = rms;
  out->landmark_rms_px = use_landmarks ? std::sqrt(sum_l2 / landmark_samples_.size()) : 0.0;
  out->associated = associated;
  const double fraction =
      samples_.empty() ? 0.0 : static_cast<double>(associated) / samples_.size();
  const double quality = std::exp(-rms / (3.0 * options_.depth_sigma_m));
  out->confidence = std::clamp(fraction * (0.5 + 0.5 * quality), 0.0, 1.0);
  out->flags = use_landmarks ? 0 : kLipsNotFound;
  if (associated == 0) {
    x_ = previous;
    out->x = previous;
    out->confidence = 0.0;
  }
}

}  // namespace facecast::capture::face
