#include "facecast/capture/face/tracker.h"

#include <algorithm>
#include <cmath>

#include "facecast/capture/face/lip_regressor.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/shared/frame.h"
#include "facecast/shared/log.h"
#include "tracker_fit.h"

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
      !(temporal_sigma > 0) || !(prior_sigma > 0) ||
      !(depth_equivalent_samples >= 1.0 && depth_equivalent_samples <= 1e6)) {
    *why = "gaps and sigmas must be positive, depth_equivalent_samples in [1, 1e6]";
    return false;
  }
  if (lock_icp_iterations < 0 || lock_icp_iterations > 1000 || !(lock_icp_distance_m > 0.001) ||
      !(lock_icp_distance_m < 0.1)) {
    *why = "lock_icp_iterations in [0, 1000] and lock_icp_distance_m in (0.001, 0.1)";
    return false;
  }
  if (!(lock_search_mm >= 0 && lock_search_mm <= 30) ||
      !(lock_search_deg >= 0 && lock_search_deg <= 30)) {
    *why = "lock_search_mm and lock_search_deg must be in [0, 30]";
    return false;
  }
  if (!(landmark_robust_px >= 0.0 && landmark_robust_px < 1e4)) {
    *why = "landmark_robust_px must be in [0, 1e4)";
    return false;
  }
  if (!(robust_scale_m >= 0.0 && robust_scale_m < 0.1)) {
    *why = "robust_scale_m must be in [0, 0.1)";
    return false;
  }
  if (pose_memory_frames < 0 || pose_memory_frames > 100000) {
    *why = "pose_memory_frames must be in [0, 100000]";
    return false;
  }
  if (!(activation_cost >= 0.0 && activation_cost < 1e6)) {
    *why = "activation_cost must be in [0, 1e6)";
    return false;
  }
  if (!(temporal_velocity_gain >= 0.0 && temporal_velocity_gain <= 1.0)) {
    *why = "temporal_velocity_gain must be in [0, 1]";
    return false;
  }
  if (!(output_min_cutoff_hz >= 0.0 && output_min_cutoff_hz < 1e4) ||
      !(output_beta >= 0.0 && output_beta < 1e6) || !(output_speed_cutoff_hz > 0.0)) {
    *why = "output_min_cutoff_hz in [0, 1e4), output_beta >= 0, output_speed_cutoff_hz > 0";
    return false;
  }
  if (!(lost_confidence >= 0 && lost_confidence <= 1)) {
    *why = "lost_confidence must be in [0, 1]";
    return false;
  }
  if (sample_normals != "neutral" && sample_normals != "linear" && sample_normals != "exact") {
    *why = "sample_normals must be neutral, linear or exact, not '" + sample_normals + "'";
    return false;
  }
  return correctives.IsValid(why);
}

Eigen::Isometry3f NominalCameraFromModel(const FaceModel& model, double distance_m) {
  return NominalCameraFromHead(FindHeadFrame(model), distance_m);
}

Eigen::Isometry3f NominalCameraFromHead(const HeadFrame& head, double distance_m,
                                        const Eigen::Isometry3f& seat) {
  // Camera on the head's forward axis in front of the mouth, looking back; x = left, y = down.
  Eigen::Isometry3f head_from_camera = Eigen::Isometry3f::Identity();
  head_from_camera.linear() = Eigen::Vector3f(1.0f, -1.0f, -1.0f).asDiagonal();
  head_from_camera.translation() = Eigen::Vector3f(0.0f, 0.0f, static_cast<float>(distance_m));
  return (head.model_from_head * seat * head_from_camera).inverse();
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
  int upper = 0;
  for (int c = 0; c < kUpperChannelCount; ++c) upper += model.has_expression[c];
  if (options.full_face && upper == 0)
    return Status::Error(
        "full-face tracking: the face model has none of the upper-face expressions");
  std::unique_ptr<FaceTracker> t(new FaceTracker());
  t->model_ = model;
  t->k_ = intrinsics;
  t->options_ = options;
  OneEuroOptions output;
  output.min_cutoff_hz = options.output_min_cutoff_hz;
  output.beta = options.output_beta;
  output.speed_cutoff_hz = options.output_speed_cutoff_hz;
  t->output_filter_ = OneEuroFilter<kTrackedCount>(output);
  t->camera_from_model_ = guess;
  t->landmark_vertices_.assign(model.landmarks.begin(), model.landmarks.end());
  t->head_ = FindHeadFrame(model);
  t->normal_model_ =
      static_cast<int>(options.sample_normals == "linear"  ? tracker_fit::NormalModel::kLinear
                       : options.sample_normals == "exact" ? tracker_fit::NormalModel::kExact
                                                           : tracker_fit::NormalModel::kNeutral);
  tracker_fit::NormalRates(model, &t->normal_rates_);
  // The headset's rim is a plane of its own camera; a camera outside the headset (full-face mode)
  // sees no headset and the whole face.
  if (options.rim_margin_m >= 0.0 && !options.full_face)
    t->rim_y_ = static_cast<float>(-t->head_.rim_up_m + options.rim_margin_m);
  t->SelectSamples();
  if (t->samples_.size() < 20)
    return Status::Error(
        "fewer than 20 model surface points the lower-face channels move are visible from the "
        "camera pose");
  return t;
}

void FaceTracker::SelectSamples() {
  // Samples are points on the surface, not vertices, spread by projected area: a low-polygon rig
  // (facecap: 2694 vertices, under 900 of them in view and moved) then still uses the depth map's
  // density, which is what holds a neutral at 0.
  const FaceMesh& mesh = model_.neutral;
  const int n = mesh.vertex_count();
  const Eigen::Matrix3f r = camera_from_model_.linear();
  std::vector<char> usable(n, 0), moved(n, 0);
  std::vector<Eigen::Vector2f> pixel(n);
  for (int v = 0; v < n; ++v) {
    if (model_.parts[v] == VertexPart::kMouthInterior) continue;
    float most = 0.0f;
    for (int c = 0; c < kTrackedCount; ++c)
      most = std::max(most, model_.expressions[kFirstLowerChannel + c][v].norm());
    for (int c = 0; options_.full_face && c < kUpperChannelCount; ++c)
      most = std::max(most, model_.expressions[c][v].norm());  // Brows and cheeks are not rigid.
    moved[v] = most >= 2e-4f;  // Only what the lower-face channels move carries information.
    const Eigen::Vector3f p = camera_from_model_ * mesh.positions[v];
    const Eigen::Vector3f nrm = r * mesh.normals[v];
    if (p.z() < 0.03f || nrm.dot(p.normalized()) > -0.3f || p.y() < rim_y_)
      continue;  // Behind, not facing the camera, or hidden by the headset body.
    const double u = k_.fx * p.x() / p.z() + k_.cx, w = k_.fy * p.y() / p.z() + k_.cy;
    if (u < 2 || w < 2 || u > k_.width - 3 || w > k_.height - 3) continue;
    usable[v] = 1;
    pixel[v] = Eigen::Vector2f(static_cast<float>(u), static_cast<float>(w));
  }
  std::vector<int> triangles, rigid_triangles;
  std::vector<double> area;
  const double total =
      tracker_fit::MovedTriangles(mesh, usable, moved, pixel, &triangles, &area, &rigid_triangles);
  auto make = [&](const std::uint32_t* i, const Eigen::Vector3f& b) {
    return tracker_fit::MakeSample<kTrackedCount, Sample>(model_, normal_rates_, kFirstLowerChannel,
                                                          camera_from_model_, i, b);
  };
  sample_points_.clear();
  auto make_recorded = [&](const std::uint32_t* i, const Eigen::Vector3f& b) {
    sample_points_.push_back(SurfacePoint{{i[0], i[1], i[2]}, b});
    return make(i, b);
  };
  tracker_fit::PlaceByArea(mesh, triangles, area, total, options_.max_samples, make_recorded,
                           &samples_);
  // Points the expressions do not move (nose, cheeks), at their centroids, for the pose refinement.
  rigid_samples_.clear();
  const int rigid_want =
      std::min<int>(options_.max_samples / 2, static_cast<int>(rigid_triangles.size()));
  for (int k = 0; k < rigid_want; ++k) {
    const int t =
        rigid_triangles[static_cast<std::size_t>(k) * rigid_triangles.size() / rigid_want];
    rigid_samples_.push_back(make(&mesh.indices[3 * static_cast<std::size_t>(t)],
                                  Eigen::Vector3f::Constant(1.0f / 3.0f)));
  }
  tracker_fit::PlaceOnLandmarks(landmark_vertices_, make, &landmark_samples_);
  if (options_.full_face) SelectFullFaceSamples(usable, pixel);
  // "exact" normals: the vertices the samples interpolate, the triangles around them and theirs.
  exact_vertices_.clear();
  exact_triangles_.clear();
  exact_posed_.clear();
  exact_normals_.assign(samples_.size(), Eigen::Vector3f::UnitZ());
  if (normal_model_ != static_cast<int>(tracker_fit::NormalModel::kExact)) return;
  posed_positions_ = mesh.positions;
  posed_normals_.assign(mesh.positions.size(), Eigen::Vector3f::Zero());
  std::vector<char> used(n, 0), posed(n, 0);
  for (const SurfacePoint& p : sample_points_)
    for (std::uint32_t v : p.vertices) used[v] = 1;
  for (int t = 0; t < mesh.triangle_count(); ++t) {
    const std::uint32_t* i = &mesh.indices[3 * static_cast<std::size_t>(t)];
    if (!used[i[0]] && !used[i[1]] && !used[i[2]]) continue;
    exact_triangles_.push_back(static_cast<std::uint32_t>(t));
    for (int k = 0; k < 3; ++k) posed[i[k]] = 1;
  }
  for (int v = 0; v < n; ++v) {
    if (used[v]) exact_vertices_.push_back(static_cast<std::uint32_t>(v));
    if (posed[v]) exact_posed_.push_back(static_cast<std::uint32_t>(v));
  }
}

void FaceTracker::UpdateExactNormals(const Eigen::Matrix<float, kTrackedCount, 1>& x) {
  const FaceMesh& mesh = model_.neutral;
  for (std::uint32_t v : exact_posed_) {
    Eigen::Vector3f p = mesh.positions[v];
    for (int c = 0; c < kTrackedCount; ++c)
      if (x[c] != 0.0f) p += x[c] * model_.expressions[kFirstLowerChannel + c][v];
    posed_positions_[v] = p;
    posed_normals_[v].setZero();
  }
  for (std::uint32_t t : exact_triangles_) {
    const std::uint32_t* i = &mesh.indices[3 * static_cast<std::size_t>(t)];
    const Eigen::Vector3f& a = posed_positions_[i[0]];
    const Eigen::Vector3f m = (posed_positions_[i[1]] - a).cross(posed_positions_[i[2]] - a);
    for (int k = 0; k < 3; ++k) posed_normals_[i[k]] += m;
  }
  for (std::uint32_t v : exact_vertices_) posed_normals_[v].normalize();
  const Eigen::Matrix3f r = camera_from_model_.linear();
  for (std::size_t s = 0; s < sample_points_.size() && s < exact_normals_.size(); ++s) {
    const SurfacePoint& p = sample_points_[s];
    exact_normals_[s] = r * (p.barycentric[0] * posed_normals_[p.vertices[0]] +
                             p.barycentric[1] * posed_normals_[p.vertices[1]] +
                             p.barycentric[2] * posed_normals_[p.vertices[2]])
                                .normalized();
  }
}

namespace {

constexpr double kInlierM = 0.003;  // |point-to-plane residual| of an inlier; truncates the cost.

// Model vertices (model frame) with their normals, for the pose fit.
struct PosePoints {
  std::vector<Eigen::Vector3f> p, n;
};

struct PoseFit {
  Eigen::Isometry3f camera_from_model = Eigen::Isometry3f::Identity();
  double cost = 0.0;         // Mean over the points of min(r^2, kInlierM^2); misses count in full.
  double inlier_rmse = 0.0;  // RMS residual of the inliers.
  double fitness = 0.0;      // Inliers / points that land on depth.
  int iterations = 0;
};

// Robust point-to-plane ICP of the pose with projective association: each model point, posed,
// projects into the depth map; the pixel's back-projected point is its partner when nearer than the
// gate (shrinking geometrically from gate0 to gate1), and Geman-McClure weights (scale c) take
// the rest of the outliers (the headset's underside, holes' edges, an expression the shape lacks).
PoseFit FitPose(const PosePoints& pts, const RgbdFrame& frame, const CameraIntrinsics& k,
                float rim_y, const Eigen::Isometry3f& start, int iterations, double gate0,
                double gate1, double c) {
  const float fx = static_cast<float>(k.fx), fy = static_cast<float>(k.fy),
              cx = static_cast<float>(k.cx), cy = static_cast<float>(k.cy);
  const float unit = static_cast<float>(k.depth_unit_m);
  PoseFit fit;
  fit.camera_from_model = start;
  auto partner = [&](const Eigen::Vector3f& p, Eigen::Vector3f* q) {
    if (p.z() <= 0.01f) return false;
    // Truncation, as the weights' fit rounds (tracker_fit.h, kTruncate): a point up to a pixel
    // left of / above the image lands on column / row 0. Kept so that the figures do not move.
    // NOLINTBEGIN(bugprone-incorrect-roundings)
    const int u = static_cast<int>(fx * p.x() / p.z() + cx + 0.5f);
    const int v = static_cast<int>(fy * p.y() / p.z() + cy + 0.5f);
    // NOLINTEND(bugprone-incorrect-roundings)
    if (u < 0 || v < 0 || u >= k.width || v >= k.height) return false;
    const std::uint16_t raw = frame.depth.ptr<std::uint16_t>(v)[u];
    if (raw == 0) return false;
    const float z = raw * unit;
    *q = Eigen::Vector3f((u - cx) / fx * z, (v - cy) / fy * z, z);
    return q->y() >= rim_y;  // Above the rim is the headset's inside.
  };
  for (int it = 0; it < iterations; ++it) {
    const double gate =
        iterations > 1 ? gate0 * std::pow(gate1 / gate0, it / (iterations - 1.0)) : gate1;
    const Eigen::Matrix3f r = fit.camera_from_model.linear();
    Eigen::Matrix<double, 6, 6> jtj = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> jtr = Eigen::Matrix<double, 6, 1>::Zero();
    int used = 0;
    for (std::size_t i = 0; i < pts.p.size(); ++i) {
      const Eigen::Vector3f p = fit.camera_from_model * pts.p[i];
      Eigen::Vector3f q;
      if (!partner(p, &q)) continue;
      const Eigen::Vector3f d = p - q;
      if (d.squaredNorm() > gate * gate) continue;
      const Eigen::Vector3f n = r * pts.n[i];
      const double res = n.dot(d);
      const double s = 1.0 + (res / c) * (res / c);
      const double w = 1.0 / (s * s);
      Eigen::Matrix<double, 6, 1> j;
      j.head<3>() = p.cross(n).cast<double>();
      j.tail<3>() = n.cast<double>();
      jtj.selfadjointView<Eigen::Lower>().rankUpdate(j, w);
      jtr += w * res * j;
      ++used;
    }
    if (used < 12) break;
    jtj = jtj.selfadjointView<Eigen::Lower>();
    jtj.diagonal().array() += 1e-9 + 1e-6 * jtj.diagonal().array();
    const Eigen::Matrix<double, 6, 1> delta = jtj.ldlt().solve(-jtr);
    Eigen::Isometry3f step = Eigen::Isometry3f::Identity();
    const double angle = delta.head<3>().norm();
    if (angle > 0.0)
      step.linear() =
          Eigen::AngleAxisf(static_cast<float>(angle), (delta.head<3>() / angle).cast<float>())
              .toRotationMatrix();
    step.translation() = delta.tail<3>().cast<float>();
    fit.camera_from_model = step * fit.camera_from_model;
    ++fit.iterations;
    if (angle < 1e-5 && delta.tail<3>().norm() < 1e-6) break;
  }
  // Score: truncated squared residual over every point (a point without a partner costs in full).
  double cost = 0.0, inlier2 = 0.0;
  int inliers = 0, landed = 0;
  const Eigen::Matrix3f r = fit.camera_from_model.linear();
  for (std::size_t i = 0; i < pts.p.size(); ++i) {
    const Eigen::Vector3f p = fit.camera_from_model * pts.p[i];
    Eigen::Vector3f q;
    double e2 = kInlierM * kInlierM;
    // A partner well in front of the point is something hiding it (the headset body): not a misfit.
    if (partner(p, &q) && q.z() > p.z() - 0.01f) {
      ++landed;
      const Eigen::Vector3f d = p - q;
      if (d.squaredNorm() <= 4.0 * kInlierM * kInlierM) {
        const double res = (r * pts.n[i]).dot(d);
        if (std::abs(res) < kInlierM) e2 = res * res, inlier2 += e2, ++inliers;
      }
    }
    cost += e2;
  }
  fit.cost = pts.p.empty() ? 0.0 : cost / pts.p.size();
  fit.inlier_rmse = inliers > 0 ? std::sqrt(inlier2 / inliers) : 0.0;
  fit.fitness = landed > 0 ? static_cast<double>(inliers) / landed : 0.0;
  return fit;
}

// Translation (m) and rotation (rad) between two poses.
std::pair<float, float> PoseDistance(const Eigen::Isometry3f& a, const Eigen::Isometry3f& b,
                                     const Eigen::Vector3f& centre_model) {
  const Eigen::Isometry3f e = a * b.inverse();
  // Distance measured where it matters: at the mouth centre.
  const float t = ((a * centre_model) - (b * centre_model)).norm();
  return {t, Eigen::AngleAxisf(e.linear()).angle()};
}

}  // namespace

IcpResult FaceTracker::LockPose(const RgbdFrame& frame) {
  IcpResult result;
  lock_ = LockSummary{};
  if (options_.lock_icp_iterations == 0) {
    // The caller's pose is taken as given (and trusted).
    lock_.confidence = 1.0;
    lock_.unsure = false;
    result.transformation = camera_from_model_.inverse().cast<double>();
    return result;
  }
  if (frame.depth.type() != CV_16UC1 || frame.depth.cols != k_.width ||
      frame.depth.rows != k_.height) {
    result.termination = IcpTermination::kNoCorrespondences;
    result.transformation = camera_from_model_.inverse().cast<double>();
    return result;
  }
  correctives_ = OnlineCorrectives();  // They live at the samples, which the lock places anew.
  const FaceMesh& mesh = model_.neutral;
  // The model's current shape; the points a camera near the guess can see.
  auto shape_points = [&](const Eigen::Isometry3f& pose, int max_points) {
    std::vector<Eigen::Vector3f> shape = mesh.positions;
    for (int c = 0; c < kTrackedCount; ++c) {
      if (x_[c] == 0.0) continue;
      for (int v = 0; v < mesh.vertex_count(); ++v)
        shape[v] += static_cast<float>(x_[c]) * model_.expressions[kFirstLowerChannel + c][v];
    }
    std::vector<Eigen::Vector3f> normals;
    ComputeNormals(shape, mesh.indices, &normals);
    const Eigen::Vector3f eye = pose.inverse().translation();
    std::vector<int> visible;
    for (int v = 0; v < mesh.vertex_count(); ++v) {
      if (model_.parts[v] == VertexPart::kMouthInterior || model_.parts[v] == VertexPart::kEye)
        continue;
      const Eigen::Vector3f to_eye = eye - shape[v];
      if (normals[v].dot(to_eye) < 0.3f * to_eye.norm()) continue;
      const Eigen::Vector3f p = pose * shape[v];
      const double u = k_.fx * p.x() / p.z() + k_.cx, w = k_.fy * p.y() / p.z() + k_.cy;
      if (p.z() < 0.03f || p.y() < rim_y_ || u < 0 || w < 0 || u > k_.width - 1 ||
          w > k_.height - 1)
        continue;
      visible.push_back(v);
    }
    PosePoints pts;
    const int want = std::min<int>(max_points, static_cast<int>(visible.size()));
    for (int i = 0; i < want; ++i) {
      const int v = visible[static_cast<std::size_t>(i) * visible.size() / want];
      pts.p.push_back(shape[v]);
      pts.n.push_back(normals[v]);
    }
    return pts;
  };
  const Eigen::Isometry3f guess = camera_from_model_;
  const Eigen::Vector3f centre = head_.model_from_head.translation();
  const int fine_iterations = options_.lock_icp_iterations;
  const double gate0 = options_.lock_icp_distance_m;

  // 1. Coarse search over seats: 3^6 head-frame offsets, a few robust steps each on few points.
  std::vector<PoseFit> candidates;
  const PosePoints coarse = shape_points(guess, 400);
  const double mm = options_.lock_search_mm * 0.001;
  const double rad = options_.lock_search_deg * 3.14159265358979323846 / 180.0;
  const int steps = (mm > 0.0 || rad > 0.0) ? 3 : 1;
  for (int code = 0; code < steps * steps * steps * steps * steps * steps; ++code) {
    int rest = code;
    double o[6];
    for (double& value : o) {
      value = steps == 1 ? 0.0 : (rest % 3) - 1.0;
      rest /= steps;
    }
    Eigen::Isometry3f seat = Eigen::Isometry3f::Identity();
    seat.linear() = (Eigen::AngleAxisf(static_cast<float>(o[3] * rad), Eigen::Vector3f::UnitX()) *
                     Eigen::AngleAxisf(static_cast<float>(o[4] * rad), Eigen::Vector3f::UnitY()) *
                     Eigen::AngleAxisf(static_cast<float>(o[5] * rad), Eigen::Vector3f::UnitZ()))
                        .toRotationMatrix();
    seat.translation() =
        Eigen::Vector3f(static_cast<float>(o[0] * mm), static_cast<float>(o[1] * mm),
                        static_cast<float>(o[2] * mm));
    // The headset moved by `seat` on the head: camera_from_model = guess * head * seat^-1 *
    // head^-1.
    const Eigen::Isometry3f start =
        guess * head_.model_from_head * seat.inverse() * head_.model_from_head.inverse();
    candidates.push_back(FitPose(coarse, frame, k_, rim_y_, start, 8, 2.0 * gate0, gate0, 0.004));
  }
  lock_.starts = static_cast<int>(candidates.size());
  std::sort(candidates.begin(), candidates.end(),
            [](const PoseFit& a, const PoseFit& b) { return a.cost < b.cost; });
  // 2. Refine the best few distinct candidates with every visible vertex.
  const PosePoints fine = shape_points(guess, 3000);
  std::vector<PoseFit> refined;
  for (const PoseFit& c : candidates) {
    bool distinct = true;
    for (const PoseFit& r : refined) {
      const auto [t, a] = PoseDistance(c.camera_from_model, r.camera_from_model, centre);
      distinct = distinct && (t > 0.002f || a > 0.035f);
    }
    if (!distinct) continue;
    refined.push_back(FitPose(fine, frame, k_, rim_y_, c.camera_from_model, fine_iterations, gate0,
                              0.3 * gate0, 0.002));
    if (refined.size() >= 6) break;
  }
  std::sort(refined.begin(), refined.end(),
            [](const PoseFit& a, const PoseFit& b) { return a.cost < b.cost; });
  PoseFit best = refined.front();
  // 3. Alternate weights and pose: an expression on the first frame must not bend the pose.
  camera_from_model_ = best.camera_from_model;
  SelectSamples();
  for (int round = 0; round < 2; ++round) {
    TrackResult scratch;
    x_.setZero();
    Track(frame, nullptr, &scratch);
    const PosePoints deformed = shape_points(camera_from_model_, 3000);
    best = FitPose(deformed, frame, k_, rim_y_, camera_from_model_, fine_iterations, 0.5 * gate0,
                   0.3 * gate0, 0.002);
    camera_from_model_ = best.camera_from_model;
    SelectSamples();
  }
  // 4. How sure: the inlier RMSE, and the margin to the best distinct runner-up.
  lock_.inlier_rmse = best.inlier_rmse;
  lock_.fitness = best.fitness;
  lock_.cost = best.cost;
  for (std::size_t i = 1; i < refined.size(); ++i) {
    const auto [t, a] = PoseDistance(refined[i].camera_from_model, best.camera_from_model, centre);
    if (t > 0.002f || a > 0.035f) {
      lock_.runner_up_cost = refined[i].cost;
      break;
    }
  }
  // A right lock leaves the sensor's noise (0.4-0.7 mm here) and nearly every landed point an
  // inlier; a wrong one, or a surface that is not this face, leaves more.
  const double q_rmse = std::clamp((0.0015 - best.inlier_rmse) / 0.0007, 0.0, 1.0);
  const double q_fit = std::clamp((best.fitness - 0.6) / 0.3, 0.0, 1.0);
  const double q_margin =
      lock_.runner_up_cost > 0.0
          ? std::clamp((lock_.runner_up_cost - best.cost) / (0.15 * best.cost + 1e-12), 0.0, 1.0)
          : 1.0;
  lock_.confidence = q_rmse * q_fit * q_margin;
  lock_.unsure = lock_.confidence < 0.5;
  locked_ = true;
  pose_information_.setZero();
  velocity_.setZero();  // The alternation's fits are not motion.
  output_filter_.Reset();
  SetUpCorrectives();
  FACECAST_LOG_INFO(
      "pose lock: %d starts, inlier RMSE %.2f mm, fitness %.2f, cost %.3g (runner-up %.3g), "
      "confidence %.2f",
      lock_.starts, best.inlier_rmse * 1000.0, best.fitness, best.cost, lock_.runner_up_cost,
      lock_.confidence);
  result.transformation = camera_from_model_.inverse().cast<double>();
  result.fitness = best.fitness;
  result.inlier_rmse = best.inlier_rmse;
  result.iterations = best.iterations;
  result.correspondences = static_cast<int>(best.fitness * fine.p.size());
  result.termination = IcpTermination::kConverged;
  return result;
}

void FaceTracker::SetUpCorrectives() {
  const CorrectivesOptions& o = options_.correctives;
  if (o.basis_size == 0 || options_.full_face || samples_.empty()) return;
  const FaceMesh& mesh = model_.neutral;
  std::vector<int> region;
  for (const SurfacePoint& p : sample_points_)
    for (std::uint32_t v : p.vertices) region.push_back(static_cast<int>(v));
  std::sort(region.begin(), region.end());
  region.erase(std::unique(region.begin(), region.end()), region.end());
  Result<Eigen::MatrixXd> modes =
      LowLaplacianModes(mesh.vertex_count(), mesh.indices, region, o.basis_size);
  if (!modes.ok()) {
    FACECAST_LOG_WARNING("correctives off: %s", modes.message().c_str());
    return;
  }
  const int n = static_cast<int>(samples_.size());
  Eigen::MatrixXf basis(n, modes->cols());
  // What the tracker explains already: every channel along the normal and the pose's six motions
  // (n . (w x p + t) = w . (p x n) + t . n), in the camera frame of the lock.
  Eigen::MatrixXf keep(n, kTrackedCount + 6);
  for (int i = 0; i < n; ++i) {
    const SurfacePoint& p = sample_points_[i];
    basis.row(i) = (p.barycentric[0] * modes->row(p.vertices[0]) +
                    p.barycentric[1] * modes->row(p.vertices[1]) +
                    p.barycentric[2] * modes->row(p.vertices[2]))
                       .cast<float>();
    const Sample& s = samples_[i];
    keep.row(i).head<kTrackedCount>() = (s.c.transpose() * s.n).transpose();
    keep.row(i).segment<3>(kTrackedCount) = s.p0.cross(s.n).transpose();
    keep.row(i).tail<3>() = s.n.transpose();
  }
  const Status status = correctives_.Reset(
      basis, o.apart_from_expressions ? keep : Eigen::MatrixXf(keep.rightCols(6)), o);
  if (!status.ok()) {
    FACECAST_LOG_WARNING("correctives off: %s", status.message().c_str());
    return;
  }
  corrective_residual_.assign(samples_.size(), 0.0f);
  corrective_weight_.assign(samples_.size(), 0.0f);
  corrective_delta_ = Eigen::MatrixXd::Zero(correctives_.fields(), kCorrectiveColumns);
  corrective_frames_ = 0;
  FACECAST_LOG_INFO(
      "correctives: %d smooth fields apart from the expressions over %d samples (%zu "
      "vertices)",
      correctives_.fields(), n, region.size());
}

void FaceTracker::LearnCorrectives(const RgbdFrame& frame, const TrackResult& result) {
  // Only frames the tracker is sure of teach (a wrong lock or a lost face would be learnt as
  // shape).
  if (!locked_ || lock_.unsure || (result.flags & kLowerFaceLost) != 0 || result.associated == 0 ||
      result.confidence < options_.correctives.min_confidence ||
      correctives_.samples() != static_cast<int>(samples_.size()))
    return;
  const auto model = static_cast<tracker_fit::NormalModel>(normal_model_);
  if (model == tracker_fit::NormalModel::kExact) UpdateExactNormals(x_.cast<float>());
  tracker_fit::SampleResiduals<kTrackedCount, tracker_fit::PixelRounding::kTruncate>(
      frame, k_, options_, rim_y_, samples_, model, exact_normals_.data(), x_,
      corrective_residual_.data(), corrective_weight_.data());
  CorrectiveZ z;
  z[0] = 1.0;
  z.tail<kTrackedCount>() = x_;
  correctives_.Observe(corrective_residual_.data(), corrective_weight_.data(), z);
  if (++corrective_frames_ < options_.correctives.update_frames) return;
  corrective_frames_ = 0;
  correctives_.Update(&corrective_delta_);
  // The samples (camera frame) move along their normals by the change: b0's, and each channel's
  // per unit weight.
  for (int i = 0; i < static_cast<int>(samples_.size()); ++i) {
    Sample& s = samples_[i];
    s.p0 += correctives_.At(i, corrective_delta_, 0) * s.n;
    for (int c = 0; c < kTrackedCount; ++c)
      s.c.col(c) += correctives_.At(i, corrective_delta_, 1 + c) * s.n;
  }
}

void FaceTracker::Reset() {
  x_.setZero();
  full_x_.setZero();
  velocity_.setZero();
  output_filter_.Reset();
}

const std::vector<Eigen::Vector2f>* FindLips(const FaceTracker& tracker, LipRegressor& lips,
                                             const RgbdFrame& frame, const TrackedWeights& last,
                                             std::vector<Eigen::Vector2f>* start,
                                             std::vector<Eigen::Vector2f>* marks) {
  tracker.ProjectLandmarks(last, start);
  // The tracker's start is the previous frame's: the regressor's near cascade, where it has one.
  return lips.Predict(frame.color, *start, marks, LipStart::kTracked) >= kMinLipConfidence
             ? marks
             : nullptr;
}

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

void FaceTracker::RefinePose(const RgbdFrame& frame, const TrackedWeights* previous) {
  // The headset is fixed to the head: its pose is one constant, estimated from every frame so far
  // (recursive Gauss-Newton, information forgotten over pose_memory_frames so a slipped headset is
  // followed), with the weights just fitted and robust (Geman-McClure, 2 mm) association.
  //
  // With `previous` (the lower-face path) the step is joint with the weights: the weights inside
  // their bounds are marginalised out of this frame's linearised problem (depth, temporal and prior
  // terms and the activation cost), so the pose moves by what they cannot explain and accumulates
  // the Schur complement as its information. Stepping the pose with the weights held (block
  // coordinate descent) ratchets against the bounds: a pose error a channel can absorb at x > 0 is
  // absorbed and never corrected, one it would need x < 0 for is corrected, so the pose drifts to
  // where the still channels read above 0 (0.1 mm and 0.1 degrees on facecap_plain, mouthLowerDown
  // 0.05-0.07 on a neutral; capture/face/README.md).
  const float fx = static_cast<float>(k_.fx), fy = static_cast<float>(k_.fy),
              cx = static_cast<float>(k_.cx), cy = static_cast<float>(k_.cy);
  const float unit = static_cast<float>(k_.depth_unit_m);
  const float gap2 = static_cast<float>(options_.max_depth_gap_m * options_.max_depth_gap_m);
  const Eigen::Matrix<float, kTrackedCount, 1> xf = x_.cast<float>();
  Eigen::Matrix<double, 6, 6> h = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
  // Joint terms with the weights (lower-face path): pose-weight cross information and the weights'
  // own information and gradient.
  Eigen::Matrix<double, 6, kTrackedCount> hdx = Eigen::Matrix<double, 6, kTrackedCount>::Zero();
  BoxQpMatrix<kTrackedCount> hxx = BoxQpMatrix<kTrackedCount>::Zero();
  TrackedWeights gx = TrackedWeights::Zero();
  constexpr double kScale = 0.002;
  auto add = [&](const Eigen::Vector3f& p, const Eigen::Vector3f& n,
                 const Eigen::Matrix<float, 3, kTrackedCount>* c) {
    if (p.z() <= 0.0f) return;
    // NOLINTBEGIN(bugprone-incorrect-roundings): truncation, as above.
    const int u = static_cast<int>(fx * p.x() / p.z() + cx + 0.5f);
    const int v = static_cast<int>(fy * p.y() / p.z() + cy + 0.5f);
    // NOLINTEND(bugprone-incorrect-roundings)
    if (u < 0 || v < 0 || u >= k_.width || v >= k_.height) return;
    const std::uint16_t raw = frame.depth.ptr<std::uint16_t>(v)[u];
    if (raw == 0) return;
    const float z = raw * unit;
    const Eigen::Vector3f hit((u - cx) / fx * z, (v - cy) / fy * z, z);
    if (hit.y() < rim_y_) return;  // The headset's inside.
    const Eigen::Vector3f d = p - hit;
    if (d.squaredNorm() > gap2) return;
    const double r = n.dot(d);
    const double q = 1.0 + (r / kScale) * (r / kScale);
    const double w = 1.0 / (q * q);
    Eigen::Matrix<double, 6, 1> j;
    j.head<3>() = p.cross(n).cast<double>();
    j.tail<3>() = n.cast<double>();
    h.selfadjointView<Eigen::Lower>().rankUpdate(j, w);
    g += w * r * j;
    if (c != nullptr) {
      const TrackedWeights jx = (c->transpose() * n).cast<double>();
      hdx.noalias() += w * j * jx.transpose();
      hxx.selfadjointView<Eigen::Lower>().rankUpdate(jx, w);
      gx += w * r * jx;
    }
  };
  const bool joint = previous != nullptr;
  if (options_.full_face) {
    const Eigen::Matrix<float, kChannelCount, 1> all = full_x_.cast<float>();
    const bool turn = normal_model_ != static_cast<int>(tracker_fit::NormalModel::kNeutral);
    for (const FullSample& s : full_samples_)
      add(s.p0 + s.c * all, turn ? (s.n + s.dn * all).normalized() : s.n, nullptr);
  } else {
    const auto model = static_cast<tracker_fit::NormalModel>(normal_model_);
    if (model == tracker_fit::NormalModel::kExact) UpdateExactNormals(xf);
    for (std::size_t i = 0; i < samples_.size(); ++i) {
      const Sample& s = samples_[i];
      const Eigen::Vector3f n = tracker_fit::SampleNormal(model, s, xf, exact_normals_.data(), i);
      add(s.p0 + s.c * xf, n, joint ? &s.c : nullptr);
    }
  }
  for (const Sample& s : rigid_samples_) add(s.p0, s.n, nullptr);
  if (joint) {
    // Marginalise the weights that are free (inside their bounds) out of this frame's joint
    // problem: the pose then sees only what the weights cannot explain, and its information is
    // the Schur complement (what this frame says about the pose whatever the free weights are).
    // The depth samples' variance (1 / their weight in the fit), the rigid points' too.
    const double sd2 = 1.0 / tracker_fit::DepthSampleWeight(options_, samples_.size());
    const double wt = 1.0 / (options_.temporal_sigma * options_.temporal_sigma);
    const double wp = 1.0 / (options_.prior_sigma * options_.prior_sigma);
    hxx = hxx.selfadjointView<Eigen::Lower>();
    for (int a = 0; a < kTrackedCount; ++a) {
      const bool free = x_[a] > 1e-6 && x_[a] < 1.0 - 1e-6;
      if (!free) {
        hxx.row(a).setZero();
        hxx.col(a).setZero();
        hxx(a, a) = 1.0;
        hdx.col(a).setZero();
        gx[a] = 0.0;
        continue;
      }
      hxx(a, a) += (wt + wp) * sd2;
      gx[a] += (wp * x_[a] + wt * (x_[a] - (*previous)[a]) + options_.activation_cost) * sd2;
    }
    const Eigen::LLT<BoxQpMatrix<kTrackedCount>> llt(hxx);
    const Eigen::Matrix<double, kTrackedCount, 6> hxd_solved = llt.solve(hdx.transpose());
    h.noalias() -= hdx * hxd_solved;
    g.noalias() -= hxd_solved.transpose() * gx;
  }
  h = h.selfadjointView<Eigen::Lower>();
  pose_information_ *= 1.0 - 1.0 / options_.pose_memory_frames;
  pose_information_ += h;
  Eigen::Matrix<double, 6, 6> a = pose_information_;
  a.diagonal().array() += 1e-9 + 1e-6 * a.diagonal().array();
  const Eigen::Matrix<double, 6, 1> delta = a.ldlt().solve(-g);
  if (!delta.allFinite()) return;
  const double angle = delta.head<3>().norm();
  Eigen::Isometry3f step = Eigen::Isometry3f::Identity();
  if (angle > 0.0)
    step.linear() =
        Eigen::AngleAxisf(static_cast<float>(angle), (delta.head<3>() / angle).cast<float>())
            .toRotationMatrix();
  step.translation() = delta.tail<3>().cast<float>();
  camera_from_model_ = step * camera_from_model_;
  const Eigen::Matrix3f r = step.linear();
  auto move = [&](std::vector<Sample>* samples) {
    for (Sample& s : *samples) {
      s.p0 = step * s.p0;
      s.n = r * s.n;
      s.c = r * s.c;
      s.dn = r * s.dn;
    }
  };
  move(&samples_);
  move(&rigid_samples_);
  move(&landmark_samples_);
  for (std::vector<FullSample>* full : {&full_samples_, &full_landmark_samples_}) {
    for (FullSample& s : *full) {
      s.p0 = step * s.p0;
      s.n = r * s.n;
      s.c = r * s.c;
      s.dn = r * s.dn;
    }
  }
}

void FaceTracker::Track(const RgbdFrame& frame, const std::vector<Eigen::Vector2f>* landmarks,
                        TrackResult* out) {
  if (options_.full_face) return TrackFullFace(frame, landmarks, out);
  const TrackedWeights previous = x_;
  // The temporal prior's centre: the last weights, moved on by their velocity.
  const TrackedWeights predicted = (previous + velocity_).cwiseMax(0.0).cwiseMin(1.0);
  const bool use_landmarks = landmarks != nullptr &&
                             landmarks->size() == landmark_samples_.size() &&
                             !landmark_samples_.empty();
  const bool depth_ok = frame.depth.type() == CV_16UC1 && frame.depth.cols == k_.width &&
                        frame.depth.rows == k_.height;
  const tracker_fit::FitTotals totals =
      tracker_fit::FitWeights<kTrackedCount, tracker_fit::PixelRounding::kTruncate>(
          frame, depth_ok, k_, options_, rim_y_, samples_,
          static_cast<tracker_fit::NormalModel>(normal_model_), exact_normals_.data(),
          [this](const Eigen::Matrix<float, kTrackedCount, 1>& xf) {
            if (normal_model_ == static_cast<int>(tracker_fit::NormalModel::kExact))
              UpdateExactNormals(xf);
          },
          landmark_samples_, landmarks, use_landmarks, predicted, TrackedWeights::Ones(),
          options_.activation_cost, &x_);
  out->qp_iterations = totals.qp_iterations;
  const double sum_r2 = totals.sum_r2, sum_l2 = totals.sum_l2;
  const int associated = totals.associated;
  if (locked_ && depth_ok && associated > 0 && options_.pose_memory_frames > 0)
    RefinePose(frame, &predicted);
  const double rms = associated > 0 ? std::sqrt(sum_r2 / associated) : 0.0;
  if (associated == 0) {
    x_ = previous;  // Nothing seen: hold, and let the motion die out.
    velocity_ *= 1.0 - options_.temporal_velocity_gain;
  } else {
    const double h = options_.temporal_velocity_gain;
    velocity_ = (1.0 - h) * velocity_ + h * (x_ - previous);
  }
  const TrackedWeights& shown =
      options_.output_min_cutoff_hz > 0.0 ? output_filter_.Filter(x_, frame.time_s) : x_;
  out->x = x_;
  out->weights.fill(0.0f);
  for (int c = 0; c < kTrackedCount; ++c)
    out->weights[kFirstLowerChannel + c] = static_cast<float>(shown[c]);
  out->rms_residual_m = rms;
  out->landmark_rms_px = use_landmarks ? std::sqrt(sum_l2 / landmark_samples_.size()) : 0.0;
  out->associated = associated;
  const double fraction =
      samples_.empty() ? 0.0 : static_cast<double>(associated) / samples_.size();
  const double quality = std::exp(-rms / (3.0 * options_.depth_sigma_m));
  out->confidence = std::clamp(fraction * (0.5 + 0.5 * quality), 0.0, 1.0);
  out->flags = use_landmarks ? 0 : static_cast<std::uint8_t>(kLipsNotFound);
  if (associated == 0) out->confidence = 0.0;
  if (locked_) out->confidence *= 0.5 + 0.5 * lock_.confidence;
  if ((locked_ && lock_.unsure) || out->confidence < options_.lost_confidence)
    out->flags |= kLowerFaceLost;
  if (correctives_.active()) LearnCorrectives(frame, *out);
}

}  // namespace facecast::capture::face
