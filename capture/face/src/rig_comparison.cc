#include "facecast/capture/face/rig_comparison.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "closest_point.h"
#include "facecast/capture/face/synthetic_camera.h"

namespace facecast::capture::face {
namespace {

// A point on the rig's surface: triangle corners and weights.
struct SurfacePoint {
  std::array<int, 3> vertex{};
  Eigen::Vector3d weight = Eigen::Vector3d::Zero();
};

// The rig's target c at a point of its surface, in the camera frame.
Eigen::Vector3d RigDelta(const FaceModel& rig, const Eigen::Isometry3d& rig_pose, int c,
                         const SurfacePoint& sp) {
  Eigen::Vector3d d = Eigen::Vector3d::Zero();
  for (int i = 0; i < 3; ++i)
    d += sp.weight[i] * (rig_pose.linear() * rig.expressions[c][sp.vertex[i]].cast<double>());
  return d;
}

// Our vertices the camera sees and their partner on the rig's surface (closest point; at the lip
// line, the one that goes with the jaw), with the squared distance to it.
struct Pairing {
  std::vector<std::pair<int, SurfacePoint>> pairs;
  std::vector<double> distance2;
};
Pairing PairWithRig(const FaceModel& ours, const Eigen::Isometry3d& ours_pose, const FaceModel& rig,
                    const Eigen::Isometry3d& rig_pose, const CameraIntrinsics& k,
                    const RigComparisonOptions& options) {
  // The rig's neutral in the camera frame.
  std::vector<Eigen::Vector3d> rig_points(rig.neutral.positions.size());
  for (std::size_t u = 0; u < rig_points.size(); ++u) {
    rig_points[u] = rig_pose * rig.neutral.positions[u].cast<double>();
  }
  // The rig is far coarser than b0 (facecap: 2694 vertices for the head), so partners are closest
  // points on the rig's triangles, its targets interpolated. At the lip line the upper and the
  // lower lip are the same place; there the partner is the candidate (within 0.5 mm of the closest)
  // whose jawOpen displacement is most like ours: "which lip" is "does it go with the jaw".
  const std::vector<std::uint32_t>& ri = rig.neutral.indices;
  const int jaw = *ChannelIndex("jawOpen");
  const bool disambiguate = rig.has_expression[jaw] && ours.has_expression[jaw];
  auto rig_delta = [&](int c, const SurfacePoint& sp) { return RigDelta(rig, rig_pose, c, sp); };
  // Our vertices the camera sees (front-facing to the ray, in the image, not the mouth's inside)
  // and their partner on the rig.
  Pairing out;
  std::vector<std::pair<double, SurfacePoint>> candidates;
  for (int v = 0; v < ours.neutral.vertex_count(); ++v) {
    if (ours.parts[v] == VertexPart::kMouthInterior) continue;
    const Eigen::Vector3d p = ours_pose * ours.neutral.positions[v].cast<double>();
    const Eigen::Vector3d n = ours_pose.linear() * ours.neutral.normals[v].cast<double>();
    if (p.z() <= 0.0 || -n.dot(p.normalized()) < options.min_view_cos) continue;
    const double x = k.fx * p.x() / p.z() + k.cx, y = k.fy * p.y() / p.z() + k.cy;
    if (x < 0 || y < 0 || x > k.width - 1 || y > k.height - 1) continue;
    candidates.clear();
    double closest = options.max_distance_m;
    for (std::size_t t = 0; t * 3 < ri.size(); ++t) {
      const int i0 = static_cast<int>(ri[3 * t]), i1 = static_cast<int>(ri[3 * t + 1]),
                i2 = static_cast<int>(ri[3 * t + 2]);
      if ((rig_points[i0] - p).squaredNorm() > 0.03 * 0.03) continue;  // Far: skip the work.
      SurfacePoint sp;
      sp.vertex = {i0, i1, i2};
      sp.weight = ClosestBarycentric(p, rig_points[i0], rig_points[i1], rig_points[i2]);
      const Eigen::Vector3d q = sp.weight[0] * rig_points[i0] + sp.weight[1] * rig_points[i1] +
                                sp.weight[2] * rig_points[i2];
      const double d = (p - q).norm();
      if (d > options.max_distance_m) continue;
      closest = std::min(closest, d);
      candidates.emplace_back(d, sp);
    }
    bool found = false;
    SurfacePoint best;
    double best_d2 = 0.0, best_score = 0.0;
    const Eigen::Vector3d our_jaw =
        disambiguate ? Eigen::Vector3d(ours_pose.linear() * ours.expressions[jaw][v].cast<double>())
                     : Eigen::Vector3d::Zero();
    for (const auto& [d, sp] : candidates) {
      if (d > closest + 0.0005) continue;
      const double score = disambiguate ? (rig_delta(jaw, sp) - our_jaw).squaredNorm() : d;
      if (!found || score < best_score) {
        found = true;
        best = sp;
        best_score = score;
        best_d2 = d * d;
      }
    }
    if (!found) continue;
    out.pairs.emplace_back(v, best);
    out.distance2.push_back(best_d2);
  }
  return out;
}

}  // namespace

Result<RigComparison> CompareWithRig(const FaceModel& generic, const FaceModel& rig,
                                     const RigComparisonOptions& options) {
  FACECAST_RETURN_IF_ERROR(ValidateFaceModel(rig));
  if (options.frames < 1) return Status::Error("rig comparison: frames must be positive");
  SyntheticCameraOptions camera_options;
  camera_options.seed = options.seed;
  camera_options.hmd = options.headset;
  SyntheticCamera camera(rig, camera_options);
  std::vector<RgbdFrame> frames(options.frames);
  for (int f = 0; f < options.frames; ++f)
    camera.Render({}, Eigen::Isometry3f::Identity(), f / 30.0, &frames[f]);
  Result<PersonalizeResult> personal =
      Personalize(generic, DepthPoints(frames, camera.intrinsics()), options.personalize);
  if (!personal.ok()) return personal.status();
  Result<RigComparison> out = CompareModelWithRig(
      personal->face.model, personal->face.camera_from_model.cast<double>(), rig,
      camera.CameraFromModel().cast<double>(), camera.intrinsics(), options);
  if (out.ok()) {
    out->neutral_residual_m = personal->neutral_residual_m;
    out->fitted_scale = personal->scale;
    out->personal = std::move(personal->face);
  }
  return out;
}

Result<RigComparison> CompareModelWithRig(const FaceModel& ours, const Eigen::Isometry3d& ours_pose,
                                          const FaceModel& rig, const Eigen::Isometry3d& rig_pose,
                                          const CameraIntrinsics& k,
                                          const RigComparisonOptions& options) {
  FACECAST_RETURN_IF_ERROR(ValidateFaceModel(rig));
  FACECAST_RETURN_IF_ERROR(ValidateFaceModel(ours));
  const Pairing pairing = PairWithRig(ours, ours_pose, rig, rig_pose, k, options);
  const std::vector<std::pair<int, SurfacePoint>>& pairs = pairing.pairs;
  auto rig_delta = [&](int c, const SurfacePoint& sp) { return RigDelta(rig, rig_pose, c, sp); };
  RigComparison out;
  double neutral_sum = 0.0;
  for (double d2 : pairing.distance2) neutral_sum += d2;
  if (pairs.empty()) return Status::Error("rig comparison: no vertex of b0 is near the rig's face");
  out.vertices = static_cast<int>(pairs.size());
  out.neutral_error_rms_m = std::sqrt(neutral_sum / pairs.size());
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    ChannelComparison row;
    row.channel = c;
    row.rig_has = rig.has_expression[c];
    double rig2 = 0.0, ours2 = 0.0, err2 = 0.0, dot = 0.0, nrig2 = 0.0, nours2 = 0.0, nerr2 = 0.0;
    for (const auto& [v, u] : pairs) {
      const Eigen::Vector3d a = ours_pose.linear() * ours.expressions[c][v].cast<double>();
      const Eigen::Vector3d b = rig_delta(c, u);
      const Eigen::Vector3d nv = ours_pose.linear() * ours.neutral.normals[v].cast<double>();
      nours2 += std::pow(nv.dot(a), 2);
      nrig2 += std::pow(nv.dot(b), 2);
      nerr2 += std::pow(nv.dot(a - b), 2);
      ours2 += a.squaredNorm();
      rig2 += b.squaredNorm();
      err2 += (a - b).squaredNorm();
      dot += a.dot(b);
      row.error_max_m = std::max(row.error_max_m, (a - b).norm());
    }
    const double n = static_cast<double>(pairs.size());
    row.rig_rms_m = std::sqrt(rig2 / n);
    row.ours_rms_m = std::sqrt(ours2 / n);
    row.error_rms_m = std::sqrt(err2 / n);
    row.cosine = rig2 > 0 && ours2 > 0 ? dot / std::sqrt(rig2 * ours2) : 0.0;
    row.best_scale = ours2 > 0 ? dot / ours2 : 0.0;
    row.scaled_error_rms_m =
        std::sqrt(std::max(0.0, rig2 - (ours2 > 0 ? dot * dot / ours2 : 0.0)) / n);
    row.normal_rig_rms_m = std::sqrt(nrig2 / n);
    row.normal_ours_rms_m = std::sqrt(nours2 / n);
    row.normal_error_rms_m = std::sqrt(nerr2 / n);
    out.channels.push_back(row);
  }
  return out;
}

Result<FaceModel> CarryRigTargets(const FaceModel& ours, const Eigen::Isometry3d& ours_pose,
                                  const FaceModel& rig, const Eigen::Isometry3d& rig_pose,
                                  const CameraIntrinsics& k, const RigComparisonOptions& options,
                                  int* carried) {
  FACECAST_RETURN_IF_ERROR(ValidateFaceModel(rig));
  FACECAST_RETURN_IF_ERROR(ValidateFaceModel(ours));
  const Pairing pairing = PairWithRig(ours, ours_pose, rig, rig_pose, k, options);
  if (pairing.pairs.empty())
    return Status::Error("rig comparison: no vertex of b0 is near the rig's face");
  FaceModel out = ours;
  const Eigen::Matrix3d to_ours = ours_pose.linear().transpose();
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    if (!rig.has_expression[c]) continue;
    if (!out.has_expression[c]) {
      out.expressions[c].assign(out.neutral.positions.size(), Eigen::Vector3f::Zero());
      out.has_expression[c] = true;
    }
    for (const auto& [v, sp] : pairing.pairs)
      out.expressions[c][v] = (to_ours * RigDelta(rig, rig_pose, c, sp)).cast<float>();
  }
  if (carried != nullptr) *carried = static_cast<int>(pairing.pairs.size());
  return out;
}

std::string FormatRigComparison(const RigComparison& comparison) {
  std::string s;
  char line[160];
  std::snprintf(line, sizeof line,
                "b0: residual %.3f mm against the depth, %.3f mm RMS from the rig's neutral over "
                "%d vertices\n",
                1000 * comparison.neutral_residual_m, 1000 * comparison.neutral_error_rms_m,
                comparison.vertices);
  s += line;
  if (comparison.fitted_scale != 1.0) {
    std::snprintf(line, sizeof line, "fitted scale %.4f\n", comparison.fitted_scale);
    s += line;
  }
  s += "channel               rig mm  ours mm  error mm  max mm  error/rig  cosine  best k  "
       "scaled error/rig\n";
  double sum_ratio = 0.0, sum_cos = 0.0, sum_scaled = 0.0;
  int n = 0;
  for (const ChannelComparison& c : comparison.channels) {
    const double ratio = c.rig_rms_m > 0 ? c.error_rms_m / c.rig_rms_m : 0.0;
    const double scaled = c.rig_rms_m > 0 ? c.scaled_error_rms_m / c.rig_rms_m : 0.0;
    std::snprintf(line, sizeof line, "%-20s %7.2f %8.2f %9.2f %7.2f %10.2f %7.2f %7.2f %17.2f%s\n",
                  std::string(kChannels[c.channel].name).c_str(), 1000 * c.rig_rms_m,
                  1000 * c.ours_rms_m, 1000 * c.error_rms_m, 1000 * c.error_max_m, ratio, c.cosine,
                  c.best_scale, scaled, c.rig_has ? "" : "  (rig has no target)");
    s += line;
    if (c.rig_has && c.rig_rms_m > 0) {
      sum_ratio += ratio;
      sum_cos += c.cosine;
      sum_scaled += c.scaled_error_rms_m / c.rig_rms_m;
      ++n;
    }
  }
  if (n > 0) {
    std::snprintf(line, sizeof line,
                  "mean over %d channels the rig has: error/rig %.2f, cosine %.2f, scaled "
                  "error/rig %.2f\n",
                  n, sum_ratio / n, sum_cos / n, sum_scaled / n);
    s += line;
  }
  return s;
}

}  // namespace facecast::capture::face
