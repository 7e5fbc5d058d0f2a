#include "lip_line_fit.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "facecast/capture/face/lip_regressor.h"

namespace facecast::capture::face {
namespace {

Eigen::Vector2d Project(const CameraIntrinsics& k, const Eigen::Vector3d& p) {
  return {k.fx * p.x() / p.z() + k.cx, k.fy * p.y() / p.z() + k.cy};
}

bool Seen(const Eigen::Vector2f& pixel) {
  return std::isfinite(pixel.x()) && std::isfinite(pixel.y());
}

float Median(std::vector<float>* values) {
  const std::size_t n = values->size();
  std::nth_element(values->begin(), values->begin() + n / 2, values->end());
  float m = (*values)[n / 2];
  if (n % 2 == 0) m = 0.5f * (m + *std::max_element(values->begin(), values->begin() + n / 2));
  return m;
}

}  // namespace

int FindNeutralLips(const NeutralLips& lips, const FaceModel& model,
                    const std::vector<Eigen::Vector3f>& positions,
                    const Eigen::Isometry3d& camera_from_model, LipLineTargets* out) {
  out->k = lips.k;
  out->pixels.clear();
  const int l = static_cast<int>(model.landmarks.size());
  if (lips.regressor == nullptr || lips.frames == nullptr || l == 0 ||
      lips.regressor->landmark_count() != l)
    return 0;
  std::vector<Eigen::Vector2f> start(l), first, result;
  for (int j = 0; j < l; ++j) {
    const Eigen::Vector3d p = camera_from_model * positions[model.landmarks[j]].cast<double>();
    if (p.z() <= 0.0) return 0;
    start[j] = Project(lips.k, p).cast<float>();
  }
  // A neutral face has no previous frame to start from: the full cascade from the model's
  // projection, twice (its second descent starts nearer than any far start).
  std::vector<std::vector<float>> x(l), y(l);
  int used = 0;
  for (const RgbdFrame& f : *lips.frames) {
    if (f.color.empty()) continue;
    lips.regressor->Predict(f.color, start, &first);
    if (lips.regressor->Predict(f.color, first, &result) < kMinLipConfidence) continue;
    for (int j = 0; j < l; ++j) {
      x[j].push_back(result[j].x());
      y[j].push_back(result[j].y());
    }
    ++used;
  }
  if (used < std::max(1, lips.min_frames)) return used;
  out->pixels.resize(l);
  out->depth_m.assign(l, std::numeric_limits<float>::quiet_NaN());
  std::vector<float> z;
  for (int j = 0; j < l; ++j) {
    out->pixels[j] = Eigen::Vector2f(Median(&x[j]), Median(&y[j]));
    // The depth there: the median over the frames and the 3 x 3 pixels around it.
    const int u = static_cast<int>(std::lround(out->pixels[j].x()));
    const int v = static_cast<int>(std::lround(out->pixels[j].y()));
    z.clear();
    for (const RgbdFrame& f : *lips.frames) {
      if (f.depth.empty()) continue;
      for (int dv = -1; dv <= 1; ++dv) {
        for (int du = -1; du <= 1; ++du) {
          if (u + du < 0 || v + dv < 0 || u + du >= f.depth.cols || v + dv >= f.depth.rows)
            continue;
          const std::uint16_t d = f.depth.at<std::uint16_t>(v + dv, u + du);
          if (d > 0) z.push_back(static_cast<float>(d * lips.k.depth_unit_m));
        }
      }
    }
    if (!z.empty()) out->depth_m[j] = Median(&z);
  }
  return used;
}

double LipLineDistancePx(const LipLineTargets& targets, const std::vector<std::int32_t>& landmarks,
                         const std::vector<Eigen::Vector3f>& positions,
                         const Eigen::Isometry3d& camera_from_model) {
  double sum = 0.0;
  int n = 0;
  for (std::size_t j = 0; j < targets.pixels.size() && j < landmarks.size(); ++j) {
    if (!Seen(targets.pixels[j])) continue;
    const Eigen::Vector3d p = camera_from_model * positions[landmarks[j]].cast<double>();
    if (p.z() <= 0.0) continue;
    sum += (Project(targets.k, p) - targets.pixels[j].cast<double>()).norm();
    ++n;
  }
  return n > 0 ? sum / n : 0.0;
}

void AddLipLineTerms(const LipLineTargets& targets, const std::vector<std::int32_t>& landmarks,
                     const std::vector<Eigen::Vector3f>& shape,
                     const std::vector<Eigen::Vector3f>& current,
                     const Eigen::Isometry3d& camera_from_model, double weight, double deadband_px,
                     double depth_deadband_m, double depth_reach_m,
                     std::vector<std::pair<int, Eigen::Matrix3d>>* blocks,
                     std::vector<Eigen::Vector3d>* b) {
  const CameraIntrinsics& k = targets.k;
  const Eigen::Matrix3d r = camera_from_model.linear();
  for (std::size_t j = 0; j < targets.pixels.size() && j < landmarks.size(); ++j) {
    if (!Seen(targets.pixels[j])) continue;
    const int v = landmarks[j];
    const Eigen::Vector3d p = camera_from_model * current[v].cast<double>();
    if (p.z() <= 0.0) continue;
    const Eigen::Vector3d d_current = (current[v] - shape[v]).cast<double>();
    // weight |J (d - d_c) + r|^2 per row: normal equations J^T J d = J^T (J d_c - r).
    Eigen::Matrix3d block = Eigen::Matrix3d::Zero();
    Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
    auto add = [&](const Eigen::Matrix<double, 1, 3>& row, double residual) {
      block += weight * row.transpose() * row;
      rhs += weight * row.transpose() * (row.dot(d_current) - residual);
    };
    // Across the ray: the projection's Jacobian in the camera frame, each row scaled by z / f
    // (image-plane metres at the vertex's depth, on the depth terms' scale at any distance).
    Eigen::Vector2d offset = Project(k, p) - targets.pixels[j].cast<double>();
    // Within `deadband_px` of its target the image tells nothing the regressor's own error would
    // not (depth decides there); beyond it, only the excess pulls (the deadband loss, reweighted).
    const double px = offset.norm();
    if (px > deadband_px) {
      offset *= 1.0 - deadband_px / px;
      Eigen::Matrix<double, 2, 3> jp;
      jp << 1.0, 0.0, -p.x() / p.z(), 0.0, 1.0, -p.y() / p.z();
      const Eigen::Matrix<double, 2, 3> jd = jp * r;
      add(jd.row(0), offset.x() * p.z() / k.fx);
      add(jd.row(1), offset.y() * p.z() / k.fy);
    }
    // Along it: the face's depth at the pixel, the same way.
    if (j < targets.depth_m.size() && std::isfinite(targets.depth_m[j])) {
      double dz = p.z() - targets.depth_m[j];
      if (std::abs(dz) > depth_deadband_m && std::abs(dz) < depth_reach_m) {
        dz -= std::copysign(depth_deadband_m, dz);
        add(r.row(2), dz);
      }
    }
    if (block.isZero(0.0)) continue;
    blocks->emplace_back(v, block);
    (*b)[v] += rhs;
  }
}

}  // namespace facecast::capture::face
