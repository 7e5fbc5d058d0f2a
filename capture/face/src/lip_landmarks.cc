#include "facecast/capture/face/lip_landmarks.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/core.hpp>
#include <utility>

#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/head_frame.h"
#include "lip_line.h"

namespace facecast::capture::face {
namespace {

SurfacePoint Vertex(int v) {
  SurfacePoint s;
  s.vertex = {v, v, v, v};
  s.weight = {1.0f, 0.0f, 0.0f, 0.0f};
  return s;
}

SurfacePoint Between(int a, int b, float u) {
  SurfacePoint s;
  s.vertex = {a, b, a, b};
  s.weight = {1.0f - u, u, 0.0f, 0.0f};
  return s;
}

// `row`'s point at x (rows are ordered by x; clamped to its ends).
SurfacePoint RowAt(const std::vector<Eigen::Vector3f>& h, const std::vector<int>& row, float x) {
  if (x <= h[row.front()].x()) return Vertex(row.front());
  for (std::size_t i = 0; i + 1 < row.size(); ++i) {
    const Eigen::Vector3f& a = h[row[i]];
    const Eigen::Vector3f& b = h[row[i + 1]];
    if (x <= b.x())
      return Between(row[i], row[i + 1], b.x() > a.x() ? (x - a.x()) / (b.x() - a.x()) : 0.0f);
  }
  return Vertex(row.back());
}

// One vertical section x = x0 of the mesh on one side of the lip line (`side` +1 above, -1
// below): the outer profile's points between `from` and `to` metres from the line, ordered by that
// distance, with their albedo (vertex colours times the texture, interpolated).
struct ProfileSample {
  float d = 0.0f;  // Distance from the lip line, towards `side`.
  Eigen::Vector3f p, colour;
  SurfacePoint at;         // On its mesh edge.
  Eigen::Vector3f normal;  // Unit, in the section's plane (x = 0).
};

struct Surface {
  const std::vector<Eigen::Vector3f>& h;  // Positions and normals in the head frame.
  const std::vector<Eigen::Vector3f>& n;
  const FaceMesh& mesh;
  const cv::Mat& texture;  // Linear RGB CV_32FC3 or empty.
};

Eigen::Vector3f Albedo(const Surface& s, int a, int b, float u) {
  const std::size_t nv = s.h.size();
  Eigen::Vector3f c = Eigen::Vector3f::Ones();
  if (s.mesh.colors.size() == nv) c = s.mesh.colors[a] + u * (s.mesh.colors[b] - s.mesh.colors[a]);
  if (!s.texture.empty() && s.mesh.uvs.size() == nv) {
    const Eigen::Vector2f uv = s.mesh.uvs[a] + u * (s.mesh.uvs[b] - s.mesh.uvs[a]);
    const float fu = uv.x() - std::floor(uv.x()), fv = uv.y() - std::floor(uv.y());
    const int tx = std::min(s.texture.cols - 1, static_cast<int>(fu * s.texture.cols));
    const int ty = std::min(s.texture.rows - 1, static_cast<int>(fv * s.texture.rows));
    const cv::Vec3f& t = s.texture.at<cv::Vec3f>(ty, tx);
    c = c.cwiseProduct(Eigen::Vector3f(t[0], t[1], t[2]));
  }
  return c;
}

std::vector<ProfileSample> OuterProfile(const Surface& s, float x0, float y_line, float side,
                                        float from, float to) {
  const std::vector<Eigen::Vector3f>& h = s.h;
  const std::vector<std::uint32_t>& indices = s.mesh.indices;
  struct End {
    Eigen::Vector3f p, normal, colour;
    SurfacePoint at;
  };
  std::vector<std::pair<End, End>> segments;  // The section: one segment per triangle.
  for (std::size_t t = 0; t + 2 < indices.size(); t += 3) {
    End ends[2];
    int k = 0;
    for (int e = 0; e < 3 && k < 2; ++e) {
      const int a = static_cast<int>(indices[t + e]),
                b = static_cast<int>(indices[t + (e + 1) % 3]);
      const float xa = h[a].x() - x0, xb = h[b].x() - x0;
      if ((xa < 0.0f) == (xb < 0.0f)) continue;
      const float u = xa / (xa - xb);
      ends[k].p = h[a] + u * (h[b] - h[a]);
      ends[k].normal = s.n[a] + u * (s.n[b] - s.n[a]);
      ends[k].colour = Albedo(s, a, b, u);
      ends[k].at = Between(a, b, u);
      ++k;
    }
    if (k < 2) continue;
    const float da = side * (ends[0].p.y() - y_line), db = side * (ends[1].p.y() - y_line);
    if (std::max(da, db) < from - 0.003f || std::min(da, db) > to + 0.003f) continue;
    segments.emplace_back(ends[0], ends[1]);
  }
  // Only what no segment passes more than 0.5 mm in front of (the lip's inner side, the gums and
  // the mouth's inside are behind the lips), facing forward.
  auto hidden = [&](const Eigen::Vector3f& p) {
    for (const auto& [a, b] : segments) {
      const float ya = a.p.y(), yb = b.p.y();
      if ((p.y() - ya) * (p.y() - yb) > 0.0f || ya == yb) continue;
      const float u = (p.y() - ya) / (yb - ya);
      if (a.p.z() + u * (b.p.z() - a.p.z()) > p.z() + 0.0005f) return true;
    }
    return false;
  };
  std::vector<ProfileSample> profile;
  for (const auto& [a, b] : segments) {
    for (const End* e : {&a, &b}) {
      const float d = side * (e->p.y() - y_line);
      if (d < from || d > to || e->normal.z() < 0.2f * e->normal.norm() || hidden(e->p)) continue;
      Eigen::Vector3f normal(0.0f, e->normal.y(), e->normal.z());
      if (normal.norm() < 1e-6f) continue;
      profile.push_back({d, e->p, e->colour, e->at, normal.normalized()});
    }
  }
  std::sort(profile.begin(), profile.end(),
            [](const ProfileSample& a, const ProfileSample& b) { return a.d < b.d; });
  // Coincident samples (an edge crossed by both its triangles) once.
  std::vector<ProfileSample> unique;
  for (const ProfileSample& q : profile) {
    if (unique.empty() || q.d - unique.back().d > 1e-5f) unique.push_back(q);
  }
  return unique;
}

// The profile's point (and albedo) at distance d from the lip line, linear between samples.
ProfileSample ProfileAt(const std::vector<ProfileSample>& profile, float d) {
  if (d <= profile.front().d) return profile.front();
  for (std::size_t i = 0; i + 1 < profile.size(); ++i) {
    if (d <= profile[i + 1].d) {
      const float span = profile[i + 1].d - profile[i].d;
      const float u = span > 0.0f ? (d - profile[i].d) / span : 0.0f;
      const SurfacePoint &lo = profile[i].at, &hi = profile[i + 1].at;
      SurfacePoint at;
      at.vertex = {lo.vertex[0], lo.vertex[1], hi.vertex[0], hi.vertex[1]};
      at.weight = {(1.0f - u) * lo.weight[0], (1.0f - u) * lo.weight[1], u * hi.weight[0],
                   u * hi.weight[1]};
      return {d, profile[i].p + u * (profile[i + 1].p - profile[i].p),
              profile[i].colour + u * (profile[i + 1].colour - profile[i].colour), at,
              (profile[i].normal + u * (profile[i + 1].normal - profile[i].normal)).normalized()};
    }
  }
  return profile.back();
}

// Lip colour: the albedo 1-2 mm off the lip line against the skin's at the profile's far end.
// Below this contrast (linear RGB distance) the head shows no lip colour there.
constexpr float kMinLipContrast = 0.04f;
// The colour edge: where the albedo has come this far from the lip's towards the skin's (the
// generator paints its landmark at the outer end of its lip colour ramp).
constexpr float kColourEdgeFraction = 0.8f;

// The generated face's outer contour: this far above and below its lip line (face_generator.cc).
constexpr float kUpperLipHeight = 0.0085f;
constexpr float kLowerLipHeight = 0.0105f;

// The lip colour's edge on the profile, moving outward from the lip line; false when the head
// shows no lip colour in this section.
bool ColourEdge(const std::vector<ProfileSample>& profile, float* d) {
  Eigen::Vector3f lip = Eigen::Vector3f::Zero();
  int k = 0;
  for (const ProfileSample& q : profile) {
    if (q.d > 0.0025f) break;
    lip += q.colour;
    ++k;
  }
  if (k == 0) lip = profile.front().colour, k = 1;
  lip /= static_cast<float>(k);
  const Eigen::Vector3f skin = profile.back().colour;
  const Eigen::Vector3f step = skin - lip;
  if (step.norm() < kMinLipContrast) return false;
  auto fraction = [&](const Eigen::Vector3f& c) {
    return (c - lip).dot(step) / step.squaredNorm();
  };
  for (std::size_t i = 1; i < profile.size(); ++i) {
    const float f0 = fraction(profile[i - 1].colour), f1 = fraction(profile[i].colour);
    if (f1 < kColourEdgeFraction) continue;
    const float u = f1 > f0 ? (kColourEdgeFraction - f0) / (f1 - f0) : 0.0f;
    *d = profile[i - 1].d + std::clamp(u, 0.0f, 1.0f) * (profile[i].d - profile[i - 1].d);
    return true;
  }
  return false;
}

// Without lip colour, the lip's shape. Its most anterior point in the section (labrale superius
// and inferius, as anthropometry defines the lips' outer midpoints), refined by a parabola through
// the best sample and its neighbours so that a coarse mesh gives the point between its rows.
// False when the profile has no forward point of its own (it rises to either end of the search).
bool AnteriorPoint(const std::vector<ProfileSample>& profile, float* apex) {
  std::size_t best = 0;
  for (std::size_t i = 1; i < profile.size(); ++i) {
    if (profile[i].p.z() > profile[best].p.z()) best = i;
  }
  *apex = profile[best].d;
  if (best == 0 || best + 1 >= profile.size()) return false;
  const float d0 = profile[best - 1].d, d1 = profile[best].d, d2 = profile[best + 1].d;
  const float s0 = profile[best - 1].p.z(), s1 = profile[best].p.z(), s2 = profile[best + 1].p.z();
  const float den = (d0 - d1) * (d0 - d2) * (d1 - d2);
  if (std::abs(den) < 1e-15f) return true;
  const float qa = (d2 * (s1 - s0) + d1 * (s0 - s2) + d0 * (s2 - s1)) / den;
  const float qb = (d2 * d2 * (s0 - s1) + d1 * d1 * (s2 - s0) + d0 * d0 * (s1 - s2)) / den;
  if (qa < 0.0f) *apex = std::clamp(-qb / (2.0f * qa), d0, d2);
  return true;
}

// The upper lip's edge is where it stands furthest forward. The lower lip's red runs on over its
// rounded lower edge: there the edge is halfway round it, where the surface's normal has turned
// half the way from its tilt at the most anterior point to its steepest downward tilt beyond (the
// profile's inflection into the labiomental fold).
// False when the lip has no forward point in this section.
bool ShapeEdge(const std::vector<ProfileSample>& profile, float side, float* edge) {
  float apex = 0.0f;
  if (!AnteriorPoint(profile, &apex)) return false;
  *edge = apex;
  if (side > 0.0f) return true;
  const float start = -ProfileAt(profile, apex).normal.y();
  float steepest = start;
  for (const ProfileSample& q : profile) {
    if (q.d > apex) steepest = std::max(steepest, -q.normal.y());
  }
  const float half = 0.5f * (start + steepest);
  float prev_d = apex, prev_t = start;
  for (const ProfileSample& q : profile) {
    if (q.d <= apex) continue;
    const float t = -q.normal.y();
    if (t >= half) {
      const float u = t > prev_t ? (half - prev_t) / (t - prev_t) : 0.0f;
      *edge = prev_d + std::clamp(u, 0.0f, 1.0f) * (q.d - prev_d);
      return true;
    }
    prev_d = q.d;
    prev_t = t;
  }
  return true;
}

}  // namespace

Eigen::Vector3f SurfacePoint::At(const std::vector<Eigen::Vector3f>& positions) const {
  Eigen::Vector3f p = Eigen::Vector3f::Zero();
  for (int i = 0; i < 4; ++i) p += weight[i] * positions[vertex[i]];
  return p;
}

Result<LipLandmarks> FindLipLandmarks(const FaceModel& head, const cv::Mat& texture) {
  const int nv = head.neutral.vertex_count();
  if (nv == 0 || head.neutral.normals.size() != head.neutral.positions.size())
    return Status::Error("lip landmarks: the head has no mesh with normals");
  // The frame never reads landmarks (its origin is the lip line's corners, found as below).
  const HeadFrame frame = FindHeadFrame(head);
  const Eigen::Isometry3f head_from_model = frame.model_from_head.inverse();
  std::vector<Eigen::Vector3f> h(nv), n(nv);
  for (int v = 0; v < nv; ++v) {
    h[v] = head_from_model * head.neutral.positions[v];
    n[v] = head_from_model.linear() * head.neutral.normals[v];
  }
  LipLine line;
  if (!FindLipLine(h, n, head.neutral.positions, head.neutral.indices, &line))
    return Status::Error(
        "lip landmarks: no mouth opening found (neither a boundary loop of the mesh nor a row of "
        "coincident vertex pairs crossing the midline within 3 cm of the mouth centre)");
  const float xl = h[line.left].x(), xr = h[line.right].x();
  const float mid = 0.5f * (xl + xr), half = 0.5f * (xl - xr);
  if (!(half > 0.005f))
    return Status::Error("lip landmarks: the mouth's corners are less than 1 cm apart");

  LipLandmarks out;
  out.from_opening = line.from_opening;
  out.half_width_m = half;
  std::vector<Eigen::Vector3f> points;  // Head frame.
  std::vector<int> snapped;
  std::vector<SurfacePoint> surface_points;
  for (int corner : {line.left, line.right}) {
    surface_points.push_back(Vertex(corner));
    points.push_back(h[corner]);
    snapped.push_back(corner);
  }
  auto line_height = [&](float x) {
    return 0.5f * (RowAt(h, line.upper, x).At(h).y() + RowAt(h, line.lower, x).At(h).y());
  };
  // The outer contour: in each section, the lip colour's edge where the head shows one, else the
  // lip's shape (ShapeEdge), else the generator's spacing; searched from 1 mm off the lip line to
  // 0.8 half-widths (above, at most 60 % of the way to the nose tip).
  const float up_to = std::min(0.8f * half, 0.6f * (frame.nose_tip_head.y() - line_height(mid)));
  const Surface surface{h, n, head.neutral, texture};
  const MouthGeometry generated = GeneratedMouth();
  for (float side : {1.0f, -1.0f}) {
    for (float f : {-0.6f, -0.3f, 0.0f, 0.3f, 0.6f}) {
      const float x = mid + f * half;
      const std::vector<ProfileSample> profile =
          OuterProfile(surface, x, line_height(x), side, 0.001f, side > 0.0f ? up_to : 0.8f * half);
      if (profile.size() < 3)
        return Status::Error(
            "lip landmarks: the section through the lips at x = " + std::to_string(1000.0f * x) +
            " mm finds no lip surface " + (side > 0.0f ? "above" : "below") + " the lip line");
      float d = 0.0f;
      if (ColourEdge(profile, &d)) {
        ++out.outer_from_colour;
      } else if (!ShapeEdge(profile, side, &d)) {
        // Neither colour nor a lip standing forward: the generator's spacing for this mouth.
        d = (side > 0.0f ? kUpperLipHeight : kLowerLipHeight) / generated.corner_x * half;
        ++out.outer_from_spacing;
      }
      surface_points.push_back(ProfileAt(profile, d).at);
      points.push_back(surface_points.back().At(h));
      snapped.push_back(-1);
    }
  }
  for (const std::vector<int>* row : {&line.upper, &line.lower}) {
    for (float f : {-0.5f, 0.0f, 0.5f}) {
      const float x = mid + f * half;
      surface_points.push_back(RowAt(h, *row, x));
      points.push_back(surface_points.back().At(h));
      int best = row->front();
      for (int v : *row) {
        if (std::abs(h[v].x() - x) < std::abs(h[best].x() - x)) best = v;
      }
      snapped.push_back(best);
    }
  }
  // The outer contour's vertices: the nearest forward-facing vertex off the lip line.
  std::vector<char> on_line(nv, 0);
  for (int v : line.upper) on_line[v] = 1;
  for (int v : line.lower) on_line[v] = 1;
  for (std::size_t l = 0; l < points.size(); ++l) {
    if (snapped[l] >= 0) continue;
    float best_d = std::numeric_limits<float>::max();
    for (int v = 0; v < nv; ++v) {
      if (on_line[v] || n[v].z() <= 0.0f) continue;
      if (v < static_cast<int>(head.parts.size()) && head.parts[v] == VertexPart::kMouthInterior)
        continue;
      const float d = (h[v] - points[l]).squaredNorm();
      if (d < best_d) best_d = d, snapped[l] = v;
    }
  }
  for (std::size_t l = 0; l < points.size(); ++l) {
    out.vertices.push_back(snapped[l]);
    out.points.push_back(frame.model_from_head * points[l]);
    out.surface.push_back(surface_points[l]);
  }
  return out;
}

}  // namespace facecast::capture::face
