#include "facecast/capture/face/personalize.h"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <string_view>

#include "closest_point.h"
#include "facecast/capture/face/head_frame.h"
#include "facecast/capture/face/lip_regressor.h"
#include "facecast/capture/face/tracker.h"
#include "facecast/shared/binary_io.h"
#include "facecast/shared/files.h"
#include "facecast/shared/log.h"
#include "lip_line_fit.h"
#include "mesh_smoothness.h"

namespace facecast::capture::face {
namespace {

constexpr BinaryFormat kFormat{std::string_view("FCUSER\0\0", 8), 1, "FACE.model"};
constexpr std::uint32_t kMaxIdentity = 1000;

}  // namespace

Status SavePersonalFace(const PersonalFace& face, const std::filesystem::path& path) {
  Result<std::string> model = EncodeFaceModel(face.model);
  if (!model.ok()) return model.status();
  BinaryWriter w(kFormat);
  const Eigen::Matrix4d pose = face.camera_from_model.matrix().cast<double>();
  w.PodArray(pose.data(), 16);  // Column-major.
  w.Pod<double>(face.icp_fitness);
  w.Pod<double>(face.icp_inlier_rmse_m);
  w.Pod<std::uint32_t>(static_cast<std::uint32_t>(face.identity.size()));
  w.PodArray(face.identity.data(), face.identity.size());
  w.Pod<std::uint64_t>(model->size());
  w.Bytes(*model);
  return WriteFileAtomically(path, std::move(w).Finish());
}

Result<PersonalFace> LoadPersonalFace(const std::filesystem::path& path) {
  Result<std::string> bytes = ReadFile(path);
  if (!bytes.ok()) return bytes.status();
  const std::string where = path.string();
  Result<BinaryReader> opened = OpenBinary(*bytes, kFormat, where);
  if (!opened.ok()) return opened.status();
  BinaryReader& r = *opened;
  PersonalFace face;
  Eigen::Matrix4d pose;
  FACECAST_RETURN_IF_ERROR(r.PodArray(pose.data(), 16, "pose"));
  if (!pose.allFinite() || std::abs(pose.topLeftCorner<3, 3>().determinant() - 1.0) > 1e-3) {
    return r.Error("pose is not a rotation");
  }
  face.camera_from_model.matrix() = pose.cast<float>();
  std::uint32_t k = 0;
  FACECAST_RETURN_IF_ERROR(r.Pod(&face.icp_fitness, "ICP fitness"));
  FACECAST_RETURN_IF_ERROR(r.Pod(&face.icp_inlier_rmse_m, "ICP inlier RMSE"));
  FACECAST_RETURN_IF_ERROR(r.Pod(&k, "identity count"));
  if (k > kMaxIdentity)
    return r.Error("identity count " + std::to_string(k) + " is over " +
                   std::to_string(kMaxIdentity));
  face.identity.resize(k);
  FACECAST_RETURN_IF_ERROR(r.PodArray(face.identity.data(), k, "identity"));
  std::uint64_t length = 0;
  FACECAST_RETURN_IF_ERROR(r.Pod(&length, "embedded model length"));
  if (length != r.remaining()) return r.Error("embedded model length does not match the file");
  std::string_view embedded;
  FACECAST_RETURN_IF_ERROR(r.View(length, &embedded, "embedded model"));
  Result<FaceModel> model = DecodeFaceModel(embedded, where + " (embedded model)");
  if (!model.ok()) return model.status();
  face.model = std::move(*model);
  return face;
}

Result<PersonalFace> LoadAnyFace(const std::filesystem::path& path) {
  Result<std::string> head = ReadFile(path);
  if (!head.ok()) return head.status();
  if (std::string_view(*head).substr(0, kFormat.magic.size()) == kFormat.magic)
    return LoadPersonalFace(path);
  Result<FaceModel> model = LoadFaceModelAny(path);
  if (!model.ok()) return model.status();
  PersonalFace face;
  face.model = std::move(*model);
  face.camera_from_model = NominalCameraFromModel(face.model);
  return face;
}

bool PersonalizeOptions::IsValid(std::string* why) const {
  if (rounds < 1 || rounds > 50) {
    *why = "rounds must be in [1, 50]";
    return false;
  }
  if (!(depth_sigma_m > 0)) {
    *why = "depth_sigma_m must be positive";
    return false;
  }
  if (!(scale_prior_sd > 0)) {
    *why = "scale_prior_sd must be positive";
    return false;
  }
  if (!(identity_limit_sd >= 0)) {
    *why = "identity_limit_sd must be 0 (none) or positive";
    return false;
  }
  if (!refine.IsValid(why)) return false;
  return icp.IsValid(why);
}

bool RefineOptions::IsValid(std::string* why) const {
  if (rounds < 0 || rounds > 50) {
    *why = "refine rounds must be in [0, 50]";
    return false;
  }
  if (!(smoothness_first > 0) || !(smoothness_last > 0) || !(anchor > 0)) {
    *why = "refine smoothness and anchor weights must be positive";
    return false;
  }
  if (!(max_distance_m > 0)) {
    *why = "refine max_distance_m must be positive";
    return false;
  }
  if (!(lip_weight >= 0) || !(lip_deadband_px >= 0) || !(lip_depth_deadband_m >= 0) ||
      !(lip_depth_reach_m >= 0)) {
    *why = "refine lip_weight, lip_deadband_px and the lip depth bounds must not be negative";
    return false;
  }
  return true;
}

double MedianDepthNoise(const std::vector<RgbdFrame>& frames, const CameraIntrinsics& k,
                        int stride) {
  const int n = static_cast<int>(frames.size());
  if (n < 2) return 0.0;
  double sum_variance = 0.0;
  int pixels = 0;
  for (int y = 0; y < k.height; y += stride) {
    for (int x = 0; x < k.width; x += stride) {
      double s = 0.0, s2 = 0.0;
      bool complete = true;
      for (const RgbdFrame& f : frames) {
        const std::uint16_t d = f.depth.at<std::uint16_t>(y, x);
        if (d == 0) {
          complete = false;
          break;
        }
        const double z = d * k.depth_unit_m;
        s += z;
        s2 += z * z;
      }
      if (!complete) continue;
      sum_variance += std::max(0.0, (s2 - s * s / n) / (n - 1));
      ++pixels;
    }
  }
  if (pixels == 0) return 0.0;
  return std::sqrt(sum_variance / pixels) * 1.2533 / std::sqrt(static_cast<double>(n));
}

std::vector<Eigen::Vector3d> DepthPoints(const std::vector<RgbdFrame>& frames,
                                         const CameraIntrinsics& k, int stride) {
  std::vector<Eigen::Vector3d> points;
  std::vector<std::uint16_t> values;
  if (frames.empty()) return points;
  for (int y = 0; y < k.height; y += stride) {
    for (int x = 0; x < k.width; x += stride) {
      values.clear();
      for (const RgbdFrame& f : frames) {
        const std::uint16_t d = f.depth.at<std::uint16_t>(y, x);
        if (d != 0) values.push_back(d);
      }
      if (values.size() * 2 < frames.size() || values.empty()) continue;  // Mostly holes: skip.
      std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
      const double z = values[values.size() / 2] * k.depth_unit_m;
      points.emplace_back((x - k.cx) / k.fx * z, (y - k.cy) / k.fy * z, z);
    }
  }
  return points;
}

std::optional<double> HeadsetRimFromDepth(const std::vector<Eigen::Vector3d>& points) {
  // 0.5 mm bins of camera y from 20 cm above the camera axis to the axis (the mouth is near y = 0,
  // the rim a few cm above it), counted in 1 mm windows.
  constexpr double kBin = 0.0005, kTop = -0.2;
  constexpr int kBins = 400;
  std::array<int, kBins> count{};
  for (const Eigen::Vector3d& p : points) {
    const int b = static_cast<int>(std::floor((p.y() - kTop) / kBin));
    if (b >= 0 && b < kBins) ++count[b];
  }
  std::vector<int> window;
  window.reserve(kBins);
  int best = -1, best_count = 0;
  for (int b = 0; b + 1 < kBins; ++b) {
    const int c = count[b] + count[b + 1];
    if (c > 0) window.push_back(c);
    if (c > best_count) best_count = c, best = b;
  }
  if (best < 0 || window.empty()) return std::nullopt;
  std::nth_element(window.begin(), window.begin() + window.size() / 2, window.end());
  const int median = window[window.size() / 2];
  if (best_count < 400 || best_count < 6 * median) return std::nullopt;
  return kTop + (best + 2) * kBin;  // The band's lower edge (larger y = lower down).
}

namespace {

// Front-facing, non-interior vertices of `positions` with normals, for ICP targets.
void FrontTargets(const FaceModel& m, const std::vector<Eigen::Vector3f>& positions,
                  std::vector<Eigen::Vector3d>* points, std::vector<Eigen::Vector3d>* normals,
                  std::vector<int>* vertex) {
  std::vector<Eigen::Vector3f> n;
  ComputeNormals(positions, m.neutral.indices, &n);
  points->clear();
  normals->clear();
  vertex->clear();
  for (int v = 0; v < static_cast<int>(positions.size()); ++v) {
    if (m.parts[v] == VertexPart::kMouthInterior || n[v].z() < 0.0f) continue;
    points->push_back(positions[v].cast<double>());
    normals->push_back(n[v].cast<double>());
    vertex->push_back(v);
  }
}

// The mesh's surface near a point: the nearest front-facing vertex (FrontTargets, a grid), then
// the closest point on the triangles around it. Point-to-plane against the vertex alone is biased
// by the mesh's own spacing where the surface curves (lips, nostrils); against the triangle it is
// not.
class SurfaceProjector {
 public:
  SurfaceProjector(const FaceModel& m, const std::vector<Eigen::Vector3f>& positions,
                   double max_distance)
      : positions_(positions), indices_(m.neutral.indices), max_distance_(max_distance) {
    std::vector<Eigen::Vector3d> points, normals;
    FrontTargets(m, positions, &points, &normals, &vertex_);
    nearest_ =
        std::make_unique<PointToPlaneIcp>(std::move(points), std::move(normals), max_distance);
    triangles_.resize(positions.size());
    const int nt = static_cast<int>(indices_.size() / 3);
    for (int t = 0; t < nt; ++t) {
      bool interior = false;
      for (int e = 0; e < 3; ++e)
        interior = interior || m.parts[indices_[3 * t + e]] == VertexPart::kMouthInterior;
      if (interior) continue;
      for (int e = 0; e < 3; ++e) triangles_[indices_[3 * t + e]].push_back(t);
    }
  }
  struct Hit {
    std::array<int, 3> vertex{};
    Eigen::Vector3d weight = Eigen::Vector3d::Zero();
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // Of the triangle, unit.
    double residual = 0.0;                             // normal . (surface point - p).
  };
  bool Project(const Eigen::Vector3d& p, Hit* hit) const {
    const int t0 = nearest_->Nearest(p, max_distance_);
    if (t0 < 0) return false;
    double best = std::numeric_limits<double>::infinity();
    for (int t : triangles_[vertex_[t0]]) {
      const int i0 = static_cast<int>(indices_[3 * t]), i1 = static_cast<int>(indices_[3 * t + 1]),
                i2 = static_cast<int>(indices_[3 * t + 2]);
      const Eigen::Vector3d a = positions_[i0].cast<double>(), b = positions_[i1].cast<double>(),
                            c = positions_[i2].cast<double>();
      const Eigen::Vector3d n = (b - a).cross(c - a);
      if (n.squaredNorm() < 1e-20) continue;
      const Eigen::Vector3d w = ClosestBarycentric(p, a, b, c);
      const Eigen::Vector3d q = w[0] * a + w[1] * b + w[2] * c;
      const double d2 = (q - p).squaredNorm();
      if (d2 >= best) continue;
      best = d2;
      hit->vertex = {i0, i1, i2};
      hit->weight = w;
      hit->normal = n.normalized();
      hit->residual = hit->normal.dot(q - p);
    }
    return best < max_distance_ * max_distance_;
  }

 private:
  const std::vector<Eigen::Vector3f>& positions_;
  const std::vector<std::uint32_t>& indices_;
  double max_distance_;
  std::vector<int> vertex_;
  std::unique_ptr<PointToPlaneIcp> nearest_;
  std::vector<std::vector<int>> triangles_;
};

// RMS point-to-plane distance of the depth points `q` (model frame) to the surface of
// `positions` (SurfaceProjector), within `max_distance`; `count` the matches.
double PointToPlaneRms(const FaceModel& m, const std::vector<Eigen::Vector3f>& positions,
                       const std::vector<Eigen::Vector3d>& q, double max_distance, int* count,
                       double* robust_sigma = nullptr) {
  const SurfaceProjector surface(m, positions, max_distance);
  double sum = 0.0;
  *count = 0;
  std::vector<double> magnitude;
  SurfaceProjector::Hit hit;
  for (const Eigen::Vector3d& p : q) {
    if (!surface.Project(p, &hit)) continue;
    sum += hit.residual * hit.residual;
    ++*count;
    if (robust_sigma != nullptr) magnitude.push_back(std::abs(hit.residual));
  }
  if (robust_sigma != nullptr) {
    // median |r| / 0.6745: the sigma of the bulk, blind to a few outliers (unlike the RMS).
    *robust_sigma = 0.0;
    if (!magnitude.empty()) {
      std::nth_element(magnitude.begin(), magnitude.begin() + magnitude.size() / 2,
                       magnitude.end());
      *robust_sigma = magnitude[magnitude.size() / 2] / 0.6745;
    }
  }
  return *count > 0 ? std::sqrt(sum / *count) : 0.0;
}

// 0 within `half_width` of the mouth's centre, 1 beyond twice that, smooth in between.
double LipAnchorRamp(const Eigen::Vector3f& p, const Eigen::Vector3f& mouth, float half_width) {
  if (!(half_width > 0.0f)) return 1.0;
  const double t = std::clamp(((p - mouth).norm() - half_width) / half_width, 0.0f, 1.0f);
  return t * t * (3.0 - 2.0 * t);
}

}  // namespace

NeutralRefinement RefineNeutral(const FaceModel& model, const std::vector<Eigen::Vector3f>& shape,
                                const Eigen::Isometry3d& model_from_camera,
                                const std::vector<Eigen::Vector3d>& depth_points,
                                const RefineOptions& options, const LipLineTargets* lips) {
  const int nv = static_cast<int>(shape.size());
  FACECAST_CHECK(nv == model.neutral.vertex_count());
  NeutralRefinement out;
  out.positions = shape;
  std::vector<Eigen::Vector3d> q;
  q.reserve(depth_points.size());
  for (const Eigen::Vector3d& p : depth_points) q.push_back(model_from_camera * p);
  int count = 0;
  out.rmse_before_m =
      PointToPlaneRms(model, shape, q, options.max_distance_m, &count, &out.robust_before_m);
  out.robust_after_m = out.robust_before_m;
  out.rmse_after_m = out.rmse_before_m;
  out.correspondences = count;
  const bool lip_line =
      lips != nullptr && !lips->pixels.empty() && lips->pixels.size() == model.landmarks.size();
  const Eigen::Isometry3d camera_from_model = model_from_camera.inverse();
  if (lip_line) {
    out.lip_before_px = LipLineDistancePx(*lips, model.landmarks, shape, camera_from_model);
    out.lip_after_px = out.lip_before_px;
  }
  if (options.rounds == 0 || nv == 0) return out;
  Eigen::Vector3f mouth = Eigen::Vector3f::Zero();
  float half_width = 0.0f;
  std::vector<Eigen::Vector3f> shape_normals;
  if (lip_line) {
    ComputeNormals(shape, model.neutral.indices, &shape_normals);
    const Eigen::Vector3f& a = shape[model.landmarks[0]];
    const Eigen::Vector3f& c = shape[model.landmarks[1]];
    mouth = 0.5f * (a + c);
    half_width = 0.5f * (a - c).norm();
  }

  // The regulariser is ||L d||^2 per coordinate; the twins (the lip line's two copies of one point
  // of the generic neutral) move together, or the refinement would open the mouth where only one
  // copy sees depth.
  const MeshSmoothness mesh = BuildMeshSmoothness(model.neutral.positions, model.neutral.indices);
  const std::vector<std::vector<int>>& neighbours = mesh.neighbours;
  std::vector<Eigen::Triplet<double>> triplets;

  std::vector<char> seen(nv, 0);
  std::vector<Eigen::Vector3d> b(nv);
  struct Term {
    std::array<int, 3> vertex;
    Eigen::Vector3d weight;
    Eigen::Vector3d normal;
  };
  std::vector<Term> terms;
  std::vector<std::pair<int, Eigen::Matrix3d>> lip_blocks;
  // The unknowns: the vertices that see depth in the first round and kFreeRings rings around them;
  // the rest keep d = 0 and are the boundary condition of the smoothness term (which keeps the
  // system small: a few thousand vertices instead of the whole head).
  constexpr int kFreeRings = 4;
  std::vector<int> free_index(nv, -1), free_vertices;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver;
  for (int round = 0; round < options.rounds; ++round) {
    const double f = options.rounds > 1 ? static_cast<double>(round) / (options.rounds - 1) : 1.0;
    const double lambda =
        options.smoothness_first * std::pow(options.smoothness_last / options.smoothness_first, f);
    const SurfaceProjector surface(model, out.positions, options.max_distance_m);
    std::fill(seen.begin(), seen.end(), 0);
    std::fill(b.begin(), b.end(), Eigen::Vector3d::Zero());
    terms.clear();
    // Residual n^T (sum_i w_i (x_i + d_i) - q) on the closest triangle, x the unrefined shape: the
    // normal equations in d directly, so the regulariser always measures the whole displacement
    // from the identity fit.
    SurfaceProjector::Hit hit;
    for (const Eigen::Vector3d& p : q) {
      if (!surface.Project(p, &hit)) continue;
      Eigen::Vector3d x = Eigen::Vector3d::Zero();
      for (int i = 0; i < 3; ++i) x += hit.weight[i] * shape[hit.vertex[i]].cast<double>();
      const double c = hit.normal.dot(p - x);
      for (int i = 0; i < 3; ++i) {
        b[hit.vertex[i]] += hit.weight[i] * c * hit.normal;
        if (hit.weight[i] > 0.0) seen[hit.vertex[i]] = 1;
      }
      terms.push_back({hit.vertex, hit.weight, hit.normal});
    }
    lip_blocks.clear();
    if (lip_line) {
      AddLipLineTerms(*lips, model.landmarks, shape, out.positions, camera_from_model,
                      options.lip_weight, options.lip_deadband_px, options.lip_depth_deadband_m,
                      options.lip_depth_reach_m, &lip_blocks, &b);
    }
    if (round == 0) {
      std::vector<char> in(nv, 0);
      for (int v = 0; v < nv; ++v) in[v] = seen[v];
      for (int ring = 0; ring < kFreeRings; ++ring) {
        std::vector<char> grown = in;
        for (int v = 0; v < nv; ++v) {
          if (!in[v]) continue;
          // With the lip-line term the mouth's inside is free too: it follows the lips (no depth
          // sees it) instead of holding them where they were.
          for (int u : neighbours[v]) {
            if (lip_line || model.parts[u] != VertexPart::kMouthInterior) grown[u] = 1;
          }
        }
        in.swap(grown);
      }
      for (int v = 0; v < nv; ++v) {
        if (!in[v]) continue;
        free_index[v] = static_cast<int>(free_vertices.size());
        free_vertices.push_back(v);
      }
      if (free_vertices.empty()) return out;
    }
    const int nf = static_cast<int>(free_vertices.size());
    // Point-to-plane lets the surface slide along itself for free, and the smoothness term prefers
    // a translation of the whole free region to a local one: with the lip line pulling, sliding
    // along the surface (d less its part along the shape's normal) is stiff (lip_anchor) beyond
    // the mouth, from one half-width of the mouth off its centre to twice that, so that the pull
    // moves the mouth and not the whole lower face along itself (a 1.5 mm pull slid the chin 2-4 mm
    // with the weak anchor alone; a stiff anchor everywhere held the lip line's other vertices to
    // a third of the landmarks' motion). Along the normal the depth decides, as without the lips.
    triplets.clear();
    out.vertices_seen = 0;
    for (int i = 0; i < nf; ++i) {
      const int v = free_vertices[i];
      if (seen[v]) ++out.vertices_seen;
      Eigen::Matrix3d anchor = options.anchor * Eigen::Matrix3d::Identity();
      if (lip_line) {
        const Eigen::Vector3d n = shape_normals[v].cast<double>();
        anchor += (options.lip_anchor * LipAnchorRamp(shape[v], mouth, half_width)) *
                  (Eigen::Matrix3d::Identity() - n * n.transpose());
      }
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
          if (anchor(r, c) != 0.0) triplets.emplace_back(3 * i + r, 3 * i + c, anchor(r, c));
        }
      }
    }
    for (const Term& t : terms) {
      const Eigen::Matrix3d nn = t.normal * t.normal.transpose();
      for (int i = 0; i < 3; ++i) {
        const int fi = free_index[t.vertex[i]];
        if (fi < 0) continue;
        for (int j = 0; j < 3; ++j) {
          const int fj = free_index[t.vertex[j]];
          if (fj < 0) continue;
          const double w = t.weight[i] * t.weight[j];
          if (w == 0.0) continue;
          for (int r = 0; r < 3; ++r) {
            for (int c = 0; c < 3; ++c) triplets.emplace_back(3 * fi + r, 3 * fj + c, w * nn(r, c));
          }
        }
      }
    }
    for (const auto& [v, block] : lip_blocks) {
      const int fv = free_index[v];
      if (fv < 0) continue;
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) triplets.emplace_back(3 * fv + r, 3 * fv + c, block(r, c));
      }
    }
    AddBilaplacianTerms(mesh.bilaplacian, free_index, lambda, &triplets);
    AddTwinTies(mesh.twins, free_index, &triplets);
    Eigen::SparseMatrix<double> k(3 * nf, 3 * nf);
    k.setFromTriplets(triplets.begin(), triplets.end());
    Eigen::VectorXd rhs(3 * nf);
    for (int i = 0; i < nf; ++i) rhs.segment<3>(3 * i) = b[free_vertices[i]];
    solver.compute(k);  // The data term's pattern changes with the correspondences.
    FACECAST_CHECK(solver.info() == Eigen::Success);
    const Eigen::VectorXd d = solver.solve(rhs);
    for (int i = 0; i < nf; ++i) {
      const int v = free_vertices[i];
      out.positions[v] = shape[v] + d.segment<3>(3 * i).cast<float>();
    }
    out.rmse_after_m = PointToPlaneRms(model, out.positions, q, options.max_distance_m, &count,
                                       &out.robust_after_m);
    out.correspondences = count;
    if (lip_line)
      out.lip_after_px =
          LipLineDistancePx(*lips, model.landmarks, out.positions, camera_from_model);
    FACECAST_LOG_INFO(
        "personalize: refinement round %d (smoothness %.3g, %d free vertices): %.3f mm over %d "
        "points",
        round + 1, lambda, nf, 1000.0 * out.rmse_after_m, count);
  }
  return out;
}

Result<PersonalizeResult> Personalize(const FaceModel& generic,
                                      const std::vector<Eigen::Vector3d>& depth_points,
                                      const PersonalizeOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return Status::Error("personalize options: " + why);
  FACECAST_RETURN_IF_ERROR(ValidateFaceModel(generic));
  PersonalizeResult result;
  // The headset's inside, seen above its rim, is no face: every fit below would bend the face
  // towards it (the rigid ICP from the nominal pose locks 10-20 mm off, and the refinement then
  // hides that in b0).
  std::vector<Eigen::Vector3d> kept;
  const std::vector<Eigen::Vector3d>* points_in = &depth_points;
  const std::optional<double> rim =
      options.rim_margin_m >= 0.0 ? HeadsetRimFromDepth(depth_points) : std::nullopt;
  if (rim) {
    result.rim_from_depth = true;
    result.rim_y_m = *rim;
    const double rim_y = *rim + options.rim_margin_m;
    kept.reserve(depth_points.size());
    for (const Eigen::Vector3d& p : depth_points) {
      if (p.y() >= rim_y) kept.push_back(p);
    }
    result.above_rim_points = static_cast<int>(depth_points.size() - kept.size());
    points_in = &kept;
  }
  const std::vector<Eigen::Vector3d>& depth = *points_in;
  if (depth.size() < 100)
    return Status::Error("too few depth points below the headset's rim (" +
                         std::to_string(depth.size()) + " of " + std::to_string(depth.size()) +
                         ")");
  if (options.fit_identity && generic.identity.empty())
    return Status::Error("the face model has no identity basis to fit");
  const int kc = options.fit_identity ? static_cast<int>(generic.identity.size()) : 0;
  Eigen::VectorXd a = Eigen::VectorXd::Zero(kc);
  Eigen::Isometry3d model_from_camera = NominalCameraFromModel(generic).inverse().cast<double>();
  std::vector<Eigen::Vector3f> shape = generic.neutral.positions;
  std::vector<Eigen::Vector3d> points, normals;
  std::vector<int> vertex;
  // Rigid alignment of the mean face first (ICP from the nominal headset pose) ...
  FrontTargets(generic, shape, &points, &normals, &vertex);
  {
    PointToPlaneIcp icp(points, normals, options.icp.max_correspondence_distance_m);
    result.icp = icp.Align(depth, model_from_camera, options.icp);
  }
  if (result.icp.termination == IcpTermination::kNoCorrespondences) {
    return Status::Error(
        "ICP found no overlap between the face model and the depth data (fitness " +
        std::to_string(result.icp.fitness) + ")");
  }
  model_from_camera = result.icp.transformation;
  FACECAST_LOG_INFO("personalize: ICP fitness %.3f, inlier RMSE %.2f mm after %d iterations",
                    result.icp.fitness, result.icp.inlier_rmse * 1000.0, result.icp.iterations);
  // ... then pose and identity together (the global shape components - width, length, depth -
  // trade off against the pose, so fitting them in turn converges slowly) and, with fit_scale, a
  // global scale. The shape is c + s (mean - c) + U b, c the generic mouth centre (where the camera
  // looks, so that s trades little against the translation); a = b / s are the identity
  // coefficients of the face before it is scaled, b0 = c + s (mean + U a - c). Linear in (s, b),
  // so the valley where s and the size components trade against each other is straight (with s
  // multiplying U a instead, Gauss-Newton crept along it for 40 rounds). Residuals
  // n^T (shape - exp(w, t) T q), unknowns (b, s, w, t), priors ||b / s||^2 (s held per round) and
  // ((s - 1) / scale_prior_sd)^2, correspondences renewed per round.
  const double w = 1.0 / (options.depth_sigma_m * options.depth_sigma_m);
  const bool fit_scale = kc > 0 && options.fit_scale;
  const Eigen::Vector3d centre = MouthCentre(generic).cast<double>();
  double scale = 1.0;
  Eigen::VectorXd b = Eigen::VectorXd::Zero(kc);
  auto shape_of = [&](const Eigen::VectorXd& coefficients, double s) {
    std::vector<Eigen::Vector3f> out(generic.neutral.positions.size());
    for (std::size_t v = 0; v < out.size(); ++v) {
      Eigen::Vector3d p = centre + s * (generic.neutral.positions[v].cast<double>() - centre);
      for (int c = 0; c < kc; ++c) p += coefficients[c] * generic.identity[c][v].cast<double>();
      out[v] = p.cast<float>();
    }
    return out;
  };
  // The data term of a state, with its own correspondences: sum of w r^2, a depth point with no
  // surface within the correspondence distance costing that distance squared (truncated, so that a
  // step cannot look good by losing points).
  const double reach = options.icp.max_correspondence_distance_m;
  struct Targets {
    std::vector<Eigen::Vector3d> points, normals;
    std::vector<int> vertex;
    std::unique_ptr<PointToPlaneIcp> nearest;
  };
  auto targets_of = [&](const std::vector<Eigen::Vector3f>& of) {
    Targets t;
    FrontTargets(generic, of, &t.points, &t.normals, &t.vertex);
    t.nearest = std::make_unique<PointToPlaneIcp>(t.points, t.normals, reach);
    return t;
  };
  auto data_cost = [&](const Targets& t, const Eigen::Isometry3d& pose) {
    double cost = 0.0;
    for (const Eigen::Vector3d& p : depth) {
      const Eigen::Vector3d q = pose * p;
      const int i = t.nearest->Nearest(q, reach);
      const double r = i < 0 ? reach : std::min(reach, std::abs(t.normals[i].dot(t.points[i] - q)));
      cost += w * r * r;
    }
    return cost;
  };
  const double scale_prior =
      fit_scale ? 1.0 / (options.scale_prior_sd * options.scale_prior_sd) : 0.0;
  auto prior_cost = [&](const Eigen::VectorXd& coefficients, double s) {
    return coefficients.squaredNorm() / (s * s) + scale_prior * (s - 1.0) * (s - 1.0);
  };
  // With the scale, Levenberg-Marquardt: the Gauss-Newton step (damping 0) is taken when it lowers
  // the cost, otherwise the damping grows until a step does; undamped, the scale ran off from
  // facecap_plain's poor rigid start (3.2 mm): 1.18, 1.6, 3.3 in three rounds. Without it, every
  // Gauss-Newton step is taken, as before the scale existed: damping alone, with the same
  // coefficients to 0.01, moved facecap_plain's tracked correlation 0.862 -> 0.842 (its margin
  // over 0.85 is that thin).
  if (kc > 0) {
    const int kb = kc, ks = fit_scale ? 1 : 0;
    const bool with_scale = fit_scale;
    const int unknowns = kb + ks + 6;
    Targets current = targets_of(shape);
    double current_cost =
        with_scale ? data_cost(current, model_from_camera) + prior_cost(b, scale) : 0.0;
    double damping = 0.0;
    for (int round = 0; round < options.rounds; ++round) {
      Eigen::MatrixXd jtj = Eigen::MatrixXd::Zero(unknowns, unknowns);
      Eigen::VectorXd jtr = Eigen::VectorXd::Zero(unknowns);
      // The prior 1/2 ||b / s||^2 with s held, and 1/2 prior (s - 1)^2.
      jtj.topLeftCorner(kb, kb).diagonal().setConstant(1.0 / (scale * scale));
      jtr.head(kb) = b.head(kb) / (scale * scale);
      if (with_scale) {
        jtj(kb, kb) = scale_prior;
        jtr[kb] = scale_prior * (scale - 1.0);
      }
      Eigen::VectorXd j(unknowns);
      double sum = 0.0;
      int count = 0;
      for (const Eigen::Vector3d& p : depth) {
        const Eigen::Vector3d q = model_from_camera * p;
        const int t = current.nearest->Nearest(q, reach);
        if (t < 0) continue;
        const int v = current.vertex[t];
        const Eigen::Vector3d& n = current.normals[t];
        for (int c = 0; c < kb; ++c) j[c] = n.dot(generic.identity[c][v].cast<double>());
        if (with_scale) j[kb] = n.dot(generic.neutral.positions[v].cast<double>() - centre);
        j.segment<3>(kb + ks) = -q.cross(n);
        j.segment<3>(kb + ks + 3) = -n;
        const double r = n.dot(current.points[t] - q);
        jtj.noalias() += w * j * j.transpose();
        jtr.noalias() += w * j * r;
        sum += r * r;
        ++count;
      }
      if (count < unknowns) return Status::Error("too few correspondences for the identity fit");
      result.fit_rmse_m.push_back(std::sqrt(sum / count));
      bool accepted = false;
      for (int attempt = 0; attempt < 8 && !accepted; ++attempt) {
        Eigen::MatrixXd damped = jtj;
        damped.diagonal() += damping * jtj.diagonal();
        Eigen::VectorXd step = damped.ldlt().solve(-jtr);
        // identity_limit_sd: a coefficient the step takes past the limit is held at it and the
        // others solved again (an active set; a plain clamp leaves the pose's step inconsistent).
        if (options.identity_limit_sd > 0.0) {
          const double limit = options.identity_limit_sd * scale;
          std::vector<char> held(kb, 0);
          for (int pass = 0; pass < kb; ++pass) {
            bool added = false;
            for (int c = 0; c < kb; ++c) {
              if (!held[c] && std::abs(b[c] + step[c]) > limit + 1e-12) held[c] = 1, added = true;
            }
            if (!added) break;
            Eigen::MatrixXd a_held = damped;
            Eigen::VectorXd r_held = -jtr;
            for (int c = 0; c < kb; ++c) {
              if (!held[c]) continue;
              const double fixed = std::clamp(b[c] + step[c], -limit, limit) - b[c];
              r_held -= a_held.col(c) * fixed;
              a_held.row(c).setZero();
              a_held.col(c).setZero();
              a_held(c, c) = 1.0;
              r_held[c] = fixed;
            }
            step = a_held.ldlt().solve(r_held);
          }
        }
        Eigen::VectorXd b_try = b;
        b_try.head(kb) += step.head(kb);
        const double scale_try = with_scale ? std::max(0.5, scale + step[kb]) : scale;
        Eigen::Isometry3d update = Eigen::Isometry3d::Identity();
        const Eigen::Vector3d omega = step.segment<3>(kb + ks);
        if (omega.norm() > 0.0)
          update.linear() = Eigen::AngleAxisd(omega.norm(), omega.normalized()).toRotationMatrix();
        update.translation() = step.segment<3>(kb + ks + 3);
        const Eigen::Isometry3d pose_try = update * model_from_camera;
        // Without the scale, b = a and the shape is IdentityShape's, as it always was.
        std::vector<Eigen::Vector3f> shape_try =
            with_scale ? shape_of(b_try, scale_try)
                       : IdentityShape(generic, std::vector<double>(b_try.data(),
                                                                    b_try.data() + b_try.size()));
        Targets try_targets = targets_of(shape_try);
        const double cost =
            with_scale ? data_cost(try_targets, pose_try) + prior_cost(b_try, scale_try) : 0.0;
        if (!with_scale || cost <= current_cost) {
          accepted = true;
          b = b_try;
          scale = scale_try;
          model_from_camera = pose_try;
          shape = std::move(shape_try);
          current = std::move(try_targets);
          current_cost = cost;
          damping = damping < 4e-4 ? 0.0 : damping / 4.0;
        } else {
          damping = damping == 0.0 ? 1e-3 : damping * 8.0;
        }
      }
      FACECAST_LOG_INFO(
          "personalize: round %d: point-to-plane RMSE %.3f mm over %d points, scale %.4f%s",
          round + 1, 1000.0 * result.fit_rmse_m.back(), count, scale,
          accepted ? "" : " (no step lowers the cost: converged)");
      if (!accepted) break;
    }
  }
  result.scale = scale;
  a = b / scale;
  if (kc > 0) {
    FrontTargets(generic, shape, &points, &normals, &vertex);
    PointToPlaneIcp icp(points, normals, options.icp.max_correspondence_distance_m);
    IcpOptions last = options.icp;
    last.max_iterations = 1;
    result.icp = icp.Align(depth, model_from_camera, last);  // Fitness and RMSE of the final model.
    result.icp.transformation = model_from_camera;
  }

  {
    // Where the lips are in the neutral images (PersonalizeOptions::lips), from b0 as the identity
    // fit leaves it: the refinement's lip-line term.
    LipLineTargets lips;
    result.lip_frames =
        FindNeutralLips(options.lips, generic, shape, model_from_camera.inverse(), &lips);
    NeutralRefinement refined =
        RefineNeutral(generic, shape, model_from_camera, depth, options.refine, &lips);
    result.lip_before_px = refined.lip_before_px;
    result.lip_after_px = refined.lip_after_px;
    if (lips.pixels.empty()) result.lip_frames = 0;
    result.identity_residual_m = refined.rmse_before_m;
    result.neutral_residual_m = refined.rmse_after_m;
    result.identity_robust_residual_m = refined.robust_before_m;
    result.neutral_robust_residual_m = refined.robust_after_m;
    result.refined_vertices = options.refine.rounds > 0 ? refined.vertices_seen : 0;
    shape = std::move(refined.positions);
  }

  PersonalFace& face = result.face;
  face.identity.assign(a.data(), a.data() + kc);
  face.model = generic;
  face.model.identity.clear();
  face.model.neutral.positions = shape;
  ComputeNormals(face.model.neutral.positions, face.model.neutral.indices,
                 &face.model.neutral.normals);
  // The rim found in the depth is the face's rim from now on (render, track): the body is fixed
  // to its camera, so its camera y holds at every wearing.
  if (result.rim_from_depth) face.model.headset_rim_up_m = static_cast<float>(-result.rim_y_m);
  face.camera_from_model = model_from_camera.inverse().cast<float>();
  face.icp_fitness = result.icp.fitness;
  face.icp_inlier_rmse_m = result.icp.inlier_rmse;
  if (kc > 0 && options.transfer_expressions) {
    std::vector<std::vector<Eigen::Vector3f>> deltas(generic.expressions.begin(),
                                                     generic.expressions.end());
    std::vector<std::vector<Eigen::Vector3f>> transferred =
        TransferDeformations(generic.neutral.positions, deltas, shape, generic.neutral.indices);
    for (int c = 0; c < kChannelCount; ++c) {
      if (generic.has_expression[c]) face.model.expressions[c] = std::move(transferred[c]);
    }
  }
  return result;
}

LandmarkAdaptation AdaptLandmarks(LipRegressor& regressor, const std::vector<RgbdFrame>& frames,
                                  const CameraIntrinsics& k, PersonalFace* face, double max_px) {
  LandmarkAdaptation out;
  FaceModel& m = face->model;
  const int l = static_cast<int>(m.landmarks.size());
  if (l == 0 || regressor.landmark_count() != l || frames.empty()) return out;
  const Eigen::Isometry3f pose = face->camera_from_model;
  std::vector<Eigen::Vector2f> pixel(m.neutral.vertex_count());
  std::vector<char> front(m.neutral.vertex_count(), 0);
  for (int v = 0; v < m.neutral.vertex_count(); ++v) {
    const Eigen::Vector3f p = pose * m.neutral.positions[v];
    const Eigen::Vector3f n = pose.linear() * m.neutral.normals[v];
    if (p.z() <= 0.0f) continue;
    pixel[v] = Eigen::Vector2f(static_cast<float>(k.fx * p.x() / p.z() + k.cx),
                               static_cast<float>(k.fy * p.y() / p.z() + k.cy));
    front[v] = m.parts[v] != VertexPart::kMouthInterior && -n.dot(p.normalized()) > 0.2f;
  }
  // The regressed neutral landmarks, averaged over the frames that found the lips; each frame
  // starts at the model's projection and runs the descent twice (a neutral face has no previous
  // frame to start from).
  std::vector<Eigen::Vector2f> start(l), result(l), mean(l, Eigen::Vector2f::Zero());
  for (int j = 0; j < l; ++j) start[j] = pixel[m.landmarks[j]];
  for (const RgbdFrame& f : frames) {
    if (f.color.empty()) continue;
    regressor.Predict(f.color, start, &result);
    const std::vector<Eigen::Vector2f> first = result;
    if (regressor.Predict(f.color, first, &result) < kMinLipConfidence) continue;
    for (int j = 0; j < l; ++j) mean[j] += result[j];
    ++out.frames_used;
  }
  if (out.frames_used == 0) return out;
  for (int j = 0; j < l; ++j) {
    mean[j] /= static_cast<float>(out.frames_used);
    const int original = m.landmarks[j];
    out.mean_offset_px += (mean[j] - pixel[original]).norm() / l;
    int best = original;
    float best_d = (mean[j] - pixel[original]).norm();
    for (int v = 0; v < m.neutral.vertex_count(); ++v) {
      if (!front[v] || m.parts[v] != m.parts[original]) continue;
      const float d = (mean[j] - pixel[v]).norm();
      if (d < best_d) {
        best_d = d;
        best = v;
      }
    }
    if (best_d > max_px) best = original;
    if (best != original) ++out.moved;
    m.landmarks[j] = best;
    out.mean_residual_px += (mean[j] - pixel[best]).norm() / l;
  }
  return out;
}

std::vector<std::vector<Eigen::Vector3f>> TransferDeformations(
    const std::vector<Eigen::Vector3f>& source_neutral,
    const std::vector<std::vector<Eigen::Vector3f>>& source_deltas,
    const std::vector<Eigen::Vector3f>& target_neutral, const std::vector<std::uint32_t>& indices) {
  FACECAST_CHECK(source_neutral.size() == target_neutral.size());
  const int nv = static_cast<int>(source_neutral.size());
  // Edge matrix [v2-v1, v3-v1, v4-v1] with v4 = v1 + n / sqrt(|n|), n = (v2-v1) x (v3-v1).
  auto edges = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
    const Eigen::Vector3d e1 = b - a, e2 = c - a, n = e1.cross(e2);
    Eigen::Matrix3d m;
    m.col(0) = e1;
    m.col(1) = e2;
    m.col(2) = n / std::sqrt(n.norm());
    return m;
  };
  auto fourth = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
    const Eigen::Vector3d n = (b - a).cross(c - a);
    return Eigen::Vector3d(a + n / std::sqrt(n.norm()));
  };
  struct Tri {
    int v[4];
    Eigen::Matrix<double, 4, 3> d;  // X (3 x 4 unknowns) * d = target deformation gradient.
    Eigen::Matrix3d source_inverse;
  };
  std::vector<Tri> tris;
  const int nt = static_cast<int>(indices.size() / 3);
  for (int t = 0; t < nt; ++t) {
    const int i0 = static_cast<int>(indices[3 * t]), i1 = static_cast<int>(indices[3 * t + 1]),
              i2 = static_cast<int>(indices[3 * t + 2]);
    const Eigen::Vector3d s0 = source_neutral[i0].cast<double>(),
                          s1 = source_neutral[i1].cast<double>(),
                          s2 = source_neutral[i2].cast<double>();
    const Eigen::Vector3d t0 = target_neutral[i0].cast<double>(),
                          t1 = target_neutral[i1].cast<double>(),
                          t2 = target_neutral[i2].cast<double>();
    const double area_s = (s1 - s0).cross(s2 - s0).norm(), area_t = (t1 - t0).cross(t2 - t0).norm();
    if (area_s < 1e-12 || area_t < 1e-12) continue;
    Tri tri;
    tri.v[0] = i0;
    tri.v[1] = i1;
    tri.v[2] = i2;
    tri.v[3] = nv + static_cast<int>(tris.size());
    Eigen::Matrix<double, 4, 3> e;
    e << -1, -1, -1, 1, 0, 0, 0, 1, 0, 0, 0, 1;
    tri.d = e * edges(t0, t1, t2).inverse();
    tri.source_inverse = edges(s0, s1, s2).inverse();
    tris.push_back(tri);
  }
  const int unknowns = nv + static_cast<int>(tris.size());
  // K = sum_j P_j^T d_j d_j^T P_j + eps I  (one matrix for all channels and coordinates).
  const double eps = 1e-6;
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(tris.size() * 16 + unknowns);
  for (const Tri& t : tris) {
    const Eigen::Matrix4d dd = t.d * t.d.transpose();
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c < 4; ++c) triplets.emplace_back(t.v[r], t.v[c], dd(r, c));
    }
  }
  for (int i = 0; i < unknowns; ++i) triplets.emplace_back(i, i, eps);
  Eigen::SparseMatrix<double> k(unknowns, unknowns);
  k.setFromTriplets(triplets.begin(), triplets.end());
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(k);
  FACECAST_CHECK(solver.info() == Eigen::Success);

  std::vector<std::vector<Eigen::Vector3f>> out(source_deltas.size());
  Eigen::MatrixXd rhs(unknowns, 3);
  for (std::size_t e = 0; e < source_deltas.size(); ++e) {
    const std::vector<Eigen::Vector3f>& delta = source_deltas[e];
    if (delta.empty()) continue;
    FACECAST_CHECK(static_cast<int>(delta.size()) == nv);
    bool moves = false;
    for (const auto& d : delta) moves = moves || !d.isZero(0.0f);
    out[e].assign(nv, Eigen::Vector3f::Zero());
    if (!moves) continue;
    // The tiny pull towards target + source delta (and its fourth vertices) fixes the null space.
    rhs.setZero();
    for (int v = 0; v < nv; ++v)
      rhs.row(v) = eps * (target_neutral[v] + delta[v]).cast<double>().transpose();
    for (const Tri& t : tris) {
      const Eigen::Vector3d s0 = (source_neutral[t.v[0]] + delta[t.v[0]]).cast<double>();
      const Eigen::Vector3d s1 = (source_neutral[t.v[1]] + delta[t.v[1]]).cast<double>();
      const Eigen::Vector3d s2 = (source_neutral[t.v[2]] + delta[t.v[2]]).cast<double>();
      const Eigen::Matrix3d gradient =
          edges(s0, s1, s2) * t.source_inverse;  // Source deformation gradient.
      // Row r of X (coordinate r of the 4 vertices) times d should be row r of the gradient:
      // the normal equations add d * gradient^T to the rows of the 4 unknowns.
      const Eigen::Matrix<double, 4, 3> contribution = t.d * gradient.transpose();
      for (int r = 0; r < 4; ++r) rhs.row(t.v[r]) += contribution.row(r);
      const Eigen::Vector3d t0 = (target_neutral[t.v[0]] + delta[t.v[0]]).cast<double>();
      const Eigen::Vector3d t1 = (target_neutral[t.v[1]] + delta[t.v[1]]).cast<double>();
      const Eigen::Vector3d t2 = (target_neutral[t.v[2]] + delta[t.v[2]]).cast<double>();
      rhs.row(t.v[3]) += eps * fourth(t0, t1, t2).transpose();
    }
    const Eigen::MatrixXd x = solver.solve(rhs);
    // The energy does not see translations; choose the one that keeps the vertices the source does
    // not move where they are (when there are any).
    Eigen::Vector3d shift = Eigen::Vector3d::Zero();
    int still = 0;
    for (int v = 0; v < nv; ++v) {
      if (!delta[v].isZero(0.0f)) continue;
      shift += x.row(v).transpose() - target_neutral[v].cast<double>();
      ++still;
    }
    if (still > 0) shift /= still;
    for (int v = 0; v < nv; ++v)
      out[e][v] = (x.row(v).transpose() - target_neutral[v].cast<double>() - shift).cast<float>();
  }
  return out;
}

}  // namespace facecast::capture::face
