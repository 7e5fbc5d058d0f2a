// The pieces the head-mounted tracker (20 lower-face channels) and its full-face mode (all 28)
// share: placing surface samples on the mesh, and the per-frame bounded Gauss-Newton fit of the
// weights. Templated on the channel count so that each path keeps fixed-size Eigen types (no
// allocation per frame, the same code the compiler unrolls for either size). A sample type S has
// `Eigen::Matrix<float, 3, N> c` (the channels' displacements, camera frame), `Eigen::Vector3f p0`
// (the neutral point), `Eigen::Vector3f n` (its normal) and `Eigen::Matrix<float, 3, N> dn` (the
// normal's change per unit weight of each channel, NormalRates).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <vector>

#include "facecast/capture/face/box_qp.h"
#include "facecast/capture/face/face_model.h"
#include "facecast/capture/face/rgbd.h"
#include "facecast/capture/face/tracker.h"
#include "facecast/shared/frame.h"

namespace facecast::capture::face::tracker_fit {

// The triangles whose three vertices are usable and at least one moved, with their projected areas
// (pixels^2); the rest of the usable ones go to *rigid when it is given. Returns the total area.
inline double MovedTriangles(const FaceMesh& mesh, const std::vector<char>& usable,
                             const std::vector<char>& moved,
                             const std::vector<Eigen::Vector2f>& pixel, std::vector<int>* triangles,
                             std::vector<double>* area, std::vector<int>* rigid) {
  double total = 0.0;
  for (int t = 0; t < mesh.triangle_count(); ++t) {
    const std::uint32_t* i = &mesh.indices[3 * static_cast<std::size_t>(t)];
    if (!usable[i[0]] || !usable[i[1]] || !usable[i[2]]) continue;
    if (!moved[i[0]] && !moved[i[1]] && !moved[i[2]]) {
      if (rigid != nullptr) rigid->push_back(t);
      continue;
    }
    const Eigen::Vector2f e1 = pixel[i[1]] - pixel[i[0]], e2 = pixel[i[2]] - pixel[i[0]];
    const double a = 0.5 * std::abs(e1.x() * e2.y() - e1.y() * e2.x());
    triangles->push_back(t);
    area->push_back(a);
    total += a;
  }
  return total;
}

using NormalRate = Eigen::Matrix<float, 3, kChannelCount>;

// Each vertex's unit normal (ComputeNormals': the area-weighted sum m of the adjacent faces' cross
// products, normalised), how it changes per unit weight of every channel, model frame: the secant
// n(b0 + B_c) - n(b0) of each channel alone, so that a channel at full weight turns the normal
// exactly as its target does (a derivative at 0 would reach only atan of a large turn) and
// normalize(n + sum_c x_c rate_c) halves a single channel's turn at x_c = 0.5.
inline void NormalRates(const FaceModel& model, std::vector<NormalRate>* out) {
  const FaceMesh& mesh = model.neutral;
  const std::size_t n = mesh.positions.size();
  out->assign(n, NormalRate::Zero());
  std::vector<Eigen::Vector3f> base, moved, posed(n);
  ComputeNormals(mesh.positions, mesh.indices, &base);
  for (int c = 0; c < kChannelCount; ++c) {
    if (!model.has_expression[c]) continue;
    for (std::size_t v = 0; v < n; ++v) posed[v] = mesh.positions[v] + model.expressions[c][v];
    ComputeNormals(posed, mesh.indices, &moved);
    for (std::size_t v = 0; v < n; ++v) (*out)[v].col(c) = moved[v] - base[v];
  }
}

// A sample at barycentric b of the triangle (vertex indices i), channels first_channel ..
// first_channel + N - 1, posed by camera_from_model; `rates` (NormalRates) give its normal's change
// with the weights, scaled so that normalize(n + dn x) is the normalised interpolation of the
// vertices' normalize(n_v + rate_v x).
template <int N, class S>
S MakeSample(const FaceModel& model, const std::vector<NormalRate>& rates, int first_channel,
             const Eigen::Isometry3f& camera_from_model, const std::uint32_t* i,
             const Eigen::Vector3f& b) {
  const FaceMesh& mesh = model.neutral;
  const Eigen::Matrix3f r = camera_from_model.linear();
  S s;
  for (int c = 0; c < N; ++c) {
    const auto& e = model.expressions[first_channel + c];
    s.c.col(c) = r * (b[0] * e[i[0]] + b[1] * e[i[1]] + b[2] * e[i[2]]);
  }
  s.p0 = camera_from_model *
         Eigen::Vector3f(b[0] * mesh.positions[i[0]] + b[1] * mesh.positions[i[1]] +
                         b[2] * mesh.positions[i[2]]);
  const Eigen::Vector3f m =
      b[0] * mesh.normals[i[0]] + b[1] * mesh.normals[i[1]] + b[2] * mesh.normals[i[2]];
  const float length = m.norm();
  s.n = r * (m / length);
  s.dn = r *
         (b[0] * rates[i[0]].template middleCols<N>(first_channel) +
          b[1] * rates[i[1]].template middleCols<N>(first_channel) +
          b[2] * rates[i[2]].template middleCols<N>(first_channel)) /
         length;
  return s;
}

// How the depth term's normals follow the weights (TrackerOptions::sample_normals).
enum class NormalModel {
  kNeutral,  // The neutral's normal at every weight.
  kLinear,   // normalize(n + dn x) at the step's weights.
  kExact,    // The posed mesh's normals, recomputed every step (`exact`, filled by begin_step).
};

// One sample's normal at weights xf for the model; `exact` holds the posed mesh's per sample.
template <class S, class VecF>
Eigen::Vector3f SampleNormal(NormalModel model, const S& s, const VecF& xf,
                             const Eigen::Vector3f* exact, std::size_t i) {
  switch (model) {
    case NormalModel::kLinear:
      return (s.n + s.dn * xf).normalized();
    case NormalModel::kExact:
      return exact[i];
    case NormalModel::kNeutral:
      break;
  }
  return s.n;
}

// Per triangle its share of max_samples by projected area (the carry keeps the total exact),
// placed on the R2 low-discrepancy sequence folded into the triangle: deterministic and even.
// make(i, barycentric) builds one sample.
template <class S, class Make>
void PlaceByArea(const FaceMesh& mesh, const std::vector<int>& triangles,
                 const std::vector<double>& area, double total, int max_samples, Make make,
                 std::vector<S>* out) {
  out->clear();
  const double per_pixel = total > 0.0 ? max_samples / total : 0.0;
  double carry = 0.0;
  std::uint32_t sequence = 0;
  for (std::size_t k = 0; k < triangles.size(); ++k) {
    carry += area[k] * per_pixel;
    const std::uint32_t* i = &mesh.indices[3 * static_cast<std::size_t>(triangles[k])];
    while (carry >= 1.0 && static_cast<int>(out->size()) < max_samples) {
      carry -= 1.0;
      ++sequence;
      double u = std::fmod(0.5 + sequence * 0.7548776662466927, 1.0);
      double w = std::fmod(0.5 + sequence * 0.5698402909980532, 1.0);
      if (u + w > 1.0) u = 1.0 - u, w = 1.0 - w;
      out->push_back(make(i, Eigen::Vector3f(static_cast<float>(1.0 - u - w), static_cast<float>(u),
                                             static_cast<float>(w))));
    }
  }
}

// One sample per landmark vertex (for the landmark term).
template <class S, class Make>
void PlaceOnLandmarks(const std::vector<int>& vertices, Make make, std::vector<S>* out) {
  out->clear();
  for (int v : vertices) {
    const std::uint32_t idx[3] = {static_cast<std::uint32_t>(v), static_cast<std::uint32_t>(v),
                                  static_cast<std::uint32_t>(v)};
    out->push_back(make(idx, Eigen::Vector3f(1.0f, 0.0f, 0.0f)));
  }
}

// The weight 1 / sd^2 of one depth sample's squared residual when `samples` are placed: the term
// as a whole weighs depth_equivalent_samples samples at depth_sigma_m whatever --samples is
// (TrackerOptions).
inline double DepthSampleWeight(const TrackerOptions& options, std::size_t samples) {
  if (samples == 0) return 0.0;
  return options.depth_equivalent_samples /
         (static_cast<double>(samples) * options.depth_sigma_m * options.depth_sigma_m);
}

struct FitTotals {
  double sum_r2 = 0.0;  // Squared depth residuals of the last step's associated samples.
  double sum_l2 = 0.0;  // Squared landmark residuals (px^2) of the last step.
  int associated = 0;   // Samples with a depth partner in the last step.
  int qp_iterations = 0;
};

// How a projected point becomes a pixel: the lower-face path truncates (rounds towards zero, so a
// point up to a pixel left of / above the image still lands on column / row 0), the full-face path
// floors. Kept apart so that neither path's figures move.
enum class PixelRounding { kTruncate, kFloor };

// How a model point meets the depth image: the pixel it projects to (kRounding), that pixel's depth
// back-projected, and the rejections (no depth, above the headset's rim, farther than
// max_depth_gap_m); then the point-to-plane residual and its Geman-McClure weight (1 when not
// robust). One piece for the fit and for the residuals it leaves, so that both associate alike.
template <PixelRounding kRounding>
class DepthAssociation {
 public:
  DepthAssociation(const RgbdFrame& frame, const CameraIntrinsics& k, const TrackerOptions& options,
                   float rim_y)
      : frame_(frame),
        k_(k),
        rim_y_(rim_y),
        unit_(static_cast<float>(k.depth_unit_m)),
        fx_(static_cast<float>(k.fx)),
        fy_(static_cast<float>(k.fy)),
        cx_(static_cast<float>(k.cx)),
        cy_(static_cast<float>(k.cy)),
        gap2_(static_cast<float>(options.max_depth_gap_m * options.max_depth_gap_m)),
        robust_(options.robust_scale_m > 0.0),
        inv_robust2_(
            robust_ ? static_cast<float>(1.0 / (options.robust_scale_m * options.robust_scale_m))
                    : 0.0f) {}

  // False when model point p (camera frame) has no depth partner; else its residual along normal n
  // and the weight.
  bool Residual(const Eigen::Vector3f& p, const Eigen::Vector3f& n, float* r, float* w) const {
    if (p.z() <= 0.0f) return false;
    const int u = Pixel(fx_ * p.x() / p.z() + cx_);
    const int v = Pixel(fy_ * p.y() / p.z() + cy_);
    if (u < 0 || v < 0 || u >= k_.width || v >= k_.height) return false;
    const std::uint16_t raw = frame_.depth.ptr<std::uint16_t>(v)[u];
    if (raw == 0) return false;
    const float z = raw * unit_;
    const Eigen::Vector3f q((u - cx_) / fx_ * z, (v - cy_) / fy_ * z, z);
    if (q.y() < rim_y_ || (p - q).squaredNorm() > gap2_) return false;
    *r = n.dot(p - q);
    // Geman-McClure weight: a sample that lands across a depth edge (lip, chin, nose side) or on
    // the headset is an outlier, not evidence for an expression.
    const float g = 1.0f + *r * *r * inv_robust2_;
    *w = robust_ ? 1.0f / (g * g) : 1.0f;
    return true;
  }

 private:
  static int Pixel(float value) {
    if constexpr (kRounding == PixelRounding::kFloor)
      return static_cast<int>(std::floor(value + 0.5f));
    else
      return static_cast<int>(value + 0.5f);
  }

  const RgbdFrame& frame_;
  const CameraIntrinsics& k_;
  float rim_y_, unit_, fx_, fy_, cx_, cy_, gap2_;
  bool robust_;
  float inv_robust2_;
};

// The weights' bounded Gauss-Newton fit for one frame: options.gauss_newton_iterations steps, each
// the normal equations of the robust point-to-plane depth term (samples), the landmark term
// (landmark_samples against *landmarks when use_landmarks), the temporal term (towards previous)
// and the prior (towards 0), plus `activation_cost` per unit of every weight (an L1 prior, linear
// on x >= 0), solved as a box QP in [0, upper]. *x is the start and the result.
template <int N, PixelRounding kRounding, class S, class BeginStep>
FitTotals FitWeights(const RgbdFrame& frame, bool depth_ok, const CameraIntrinsics& k,
                     const TrackerOptions& options, float rim_y, const std::vector<S>& samples,
                     NormalModel normals, const Eigen::Vector3f* exact, BeginStep begin_step,
                     const std::vector<S>& landmark_samples,
                     const std::vector<Eigen::Vector2f>* landmarks, bool use_landmarks,
                     const BoxQpVector<N>& previous, const BoxQpVector<N>& upper,
                     double activation_cost, BoxQpVector<N>* x) {
  using Mat = BoxQpMatrix<N>;
  using Vec = BoxQpVector<N>;
  using MatF = Eigen::Matrix<float, N, N>;
  using VecF = Eigen::Matrix<float, N, 1>;
  const double wd = DepthSampleWeight(options, samples.size());
  const double wl = 1.0 / (options.landmark_sigma_px * options.landmark_sigma_px);
  const bool landmark_robust = options.landmark_robust_px > 0.0;
  const float inv_landmark_robust2 =
      landmark_robust
          ? static_cast<float>(1.0 / (options.landmark_robust_px * options.landmark_robust_px))
          : 0.0f;
  const double wt = 1.0 / (options.temporal_sigma * options.temporal_sigma);
  const double wp = 1.0 / (options.prior_sigma * options.prior_sigma);
  const float fx = static_cast<float>(k.fx), fy = static_cast<float>(k.fy),
              cx = static_cast<float>(k.cx), cy = static_cast<float>(k.cy);
  const DepthAssociation<kRounding> association(frame, k, options, rim_y);
  FitTotals totals;
  for (int step = 0; step < options.gauss_newton_iterations; ++step) {
    // Normal equations of the linearised problem, accumulated in float per sample (lower triangle).
    MatF af = MatF::Zero();
    VecF bf = VecF::Zero();
    const VecF xf = x->template cast<float>();
    totals.sum_r2 = 0.0;
    totals.associated = 0;
    if (depth_ok) {
      begin_step(xf);
      for (std::size_t i = 0; i < samples.size(); ++i) {
        const S& s = samples[i];
        const Eigen::Vector3f n = SampleNormal(normals, s, xf, exact, i);
        float r = 0.0f, w = 0.0f;
        if (!association.Residual(s.p0 + s.c * xf, n, &r, &w)) continue;
        const VecF j = s.c.transpose() * n;
        af.template selfadjointView<Eigen::Lower>().rankUpdate(j, w);
        bf += w * j * (j.dot(xf) - r);  // The linear residual r + j.(x' - x) = j.x' - (j.x - r).
        totals.sum_r2 += static_cast<double>(r) * r;
        ++totals.associated;
      }
    }
    Mat a = af.template cast<double>() * wd;
    Vec b = bf.template cast<double>() * wd;
    totals.sum_l2 = 0.0;
    if (use_landmarks) {
      MatF al = MatF::Zero();
      VecF bl = VecF::Zero();
      for (std::size_t i = 0; i < landmark_samples.size(); ++i) {
        const S& s = landmark_samples[i];
        const Eigen::Vector3f p = s.p0 + s.c * xf;
        if (p.z() <= 0.0f) continue;
        const float iz = 1.0f / p.z();
        Eigen::Matrix<float, 2, 3> jp;
        jp << fx * iz, 0.0f, -fx * p.x() * iz * iz, 0.0f, fy * iz, -fy * p.y() * iz * iz;
        const Eigen::Matrix<float, 2, N> j = jp * s.c;
        const Eigen::Vector2f e =
            Eigen::Vector2f(fx * p.x() * iz + cx, fy * p.y() * iz + cy) - (*landmarks)[i];
        // Geman-McClure on the landmark's distance (IRLS, renewed every step like the depth's).
        const float g = 1.0f + e.squaredNorm() * inv_landmark_robust2;
        const float w = landmark_robust ? 1.0f / (g * g) : 1.0f;
        al.template selfadjointView<Eigen::Lower>().rankUpdate(j.transpose(), w);
        bl += w * (j.transpose() * (j * xf - e));
        totals.sum_l2 += e.squaredNorm();
      }
      a += al.template cast<double>() * wl;
      b += bl.template cast<double>() * wl;
    }
    a = a.template selfadjointView<Eigen::Lower>();
    a.diagonal().array() += wt + wp;
    b += wt * previous;
    b.array() -= activation_cost;
    Vec solved = *x;
    const BoxQpSummary summary =
        SolveBoxQpActiveSet<N>(a, b, Vec::Zero(), upper, &solved, options.qp);
    totals.qp_iterations += summary.iterations;
    *x = solved;
  }
  return totals;
}

// Each sample's point-to-plane residual at weights x (metres) and its weight in the fit's depth
// term (Geman-McClure, as FitWeights; 0 when it has no depth partner), with FitWeights'
// association. Returns the samples associated.
template <int N, PixelRounding kRounding, class S>
int SampleResiduals(const RgbdFrame& frame, const CameraIntrinsics& k,
                    const TrackerOptions& options, float rim_y, const std::vector<S>& samples,
                    NormalModel normals, const Eigen::Vector3f* exact, const BoxQpVector<N>& x,
                    float* residual, float* weight) {
  const DepthAssociation<kRounding> association(frame, k, options, rim_y);
  const Eigen::Matrix<float, N, 1> xf = x.template cast<float>();
  int associated = 0;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const S& s = samples[i];
    residual[i] = 0.0f;
    weight[i] = 0.0f;
    const Eigen::Vector3f n = SampleNormal(normals, s, xf, exact, i);
    if (!association.Residual(s.p0 + s.c * xf, n, &residual[i], &weight[i])) continue;
    ++associated;
  }
  return associated;
}

}  // namespace facecast::capture::face::tracker_fit
