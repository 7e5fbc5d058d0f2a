// The avatar-only parts of a generated face (avatar_parts.h): eyes and lids, brows, teeth, tongue,
// hair and shoulders, all procedural. Parts that lie on the skin (brows, hair) are placed on the
// avatar's own surface and take the skin's expression deltas where they sit, so they move exactly
// as the face under them; parts inside the head (eyes, teeth, tongue) are built in the mean face
// and moved with the identity, and move by their own rules (rotations about the eye, the jaw's).
#include "facecast/capture/face/avatar_parts.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <initializer_list>
#include <limits>
#include <numbers>

#include "facecast/capture/face/face_generator.h"
#include "facecast/shared/status.h"

namespace facecast::capture::face {
namespace {

using Eigen::Vector3f;
constexpr float kPi = std::numbers::pi_v<float>;
constexpr float kDeg = kPi / 180.0f;

float Smoothstep(float edge0, float edge1, float x) {
  const float t = std::clamp((x - edge0) / (edge1 - edge0), 0.0f, 1.0f);
  return t * t * (3.0f - 2.0f * t);
}

// Piecewise-linear through (x, y) pairs sorted by x, constant beyond the ends.
template <std::size_t N>
float Table(const std::array<std::array<float, 2>, N>& points, float x) {
  if (x <= points[0][0]) return points[0][1];
  for (std::size_t i = 1; i < N; ++i) {
    if (x <= points[i][0]) {
      const float t = (x - points[i - 1][0]) / (points[i][0] - points[i - 1][0]);
      return points[i - 1][1] + t * (points[i][1] - points[i - 1][1]);
    }
  }
  return points[N - 1][1];
}

// Small per-identity palettes (linear RGB).
Vector3f Pick(std::uint64_t identity, std::initializer_list<Vector3f> palette, std::uint64_t salt) {
  const std::size_t i =
      static_cast<std::size_t>((identity * 2654435761ull + salt) % palette.size());
  return *(palette.begin() + static_cast<std::ptrdiff_t>(i));
}
Vector3f HairColour(std::uint64_t identity) {
  return Pick(identity,
              {{0.10f, 0.055f, 0.030f},
               {0.030f, 0.024f, 0.022f},
               {0.28f, 0.095f, 0.040f},
               {0.55f, 0.38f, 0.18f},
               {0.17f, 0.095f, 0.050f}},
              1);
}
Vector3f IrisColour(std::uint64_t identity) {
  return Pick(
      identity,
      {{0.16f, 0.08f, 0.03f}, {0.10f, 0.22f, 0.42f}, {0.12f, 0.25f, 0.10f}, {0.30f, 0.17f, 0.06f}},
      7);
}
Vector3f ShirtColour(std::uint64_t identity) {
  return Pick(identity,
              {{0.04f, 0.26f, 0.30f},
               {0.34f, 0.05f, 0.08f},
               {0.05f, 0.09f, 0.26f},
               {0.24f, 0.27f, 0.09f},
               {0.52f, 0.36f, 0.06f}},
              3);
}

// Appends vertices and triangles; a triangle is wound so that its normal agrees with `outward`.
struct Builder {
  AvatarPart* part;
  std::uint32_t Add(const Vector3f& p, const Vector3f& colour) {
    part->positions.push_back(p);
    part->colors.push_back(colour.cwiseMax(0.0f).cwiseMin(1.0f));
    return static_cast<std::uint32_t>(part->positions.size() - 1);
  }
  void Tri(std::uint32_t a, std::uint32_t b, std::uint32_t c, const Vector3f& outward) {
    if (a == b || b == c || a == c) return;
    const Vector3f& pa = part->positions[a];
    const Vector3f n = (part->positions[b] - pa).cross(part->positions[c] - pa);
    if (n.dot(outward) < 0.0f) std::swap(b, c);
    part->indices.insert(part->indices.end(), {a, b, c});
  }
  // A grid of rows x cols vertices (index r * cols + c from `first`), quads wound outward.
  template <typename Outward>
  void Grid(std::uint32_t first, int rows, int cols, bool wrap, Outward outward) {
    for (int r = 0; r + 1 < rows; ++r) {
      for (int c = 0; c + (wrap ? 0 : 1) < cols; ++c) {
        const int cn = (c + 1) % cols;
        const auto at = [&](int rr, int cc) {
          return first + static_cast<std::uint32_t>(rr * cols + cc);
        };
        const std::uint32_t a = at(r, c), b = at(r, cn), d = at(r + 1, c), e = at(r + 1, cn);
        const Vector3f mid = 0.25f * (part->positions[a] + part->positions[b] + part->positions[d] +
                                      part->positions[e]);
        Tri(a, b, e, outward(mid));
        Tri(a, e, d, outward(mid));
      }
    }
  }
};

// A target named `name` with per-vertex deltas, kept only if it moves something.
void AddTarget(AvatarPart* part, std::string name, std::vector<Vector3f> deltas) {
  bool moves = false;
  for (const Vector3f& d : deltas) moves = moves || !d.isZero(0.0f);
  if (!moves) return;
  part->target_names.push_back(std::move(name));
  part->targets.push_back(std::move(deltas));
}

void Finish(AvatarPart* part) { ComputeNormals(part->positions, part->indices, &part->normals); }

// The identity's displacement near `point` of the mean face: what the avatar's nearest vertex
// moved by (the parts inside the head move with the face around them).
Vector3f IdentityOffset(const FaceModel& generic, const FaceModel& avatar, const Vector3f& point) {
  std::size_t best = 0;
  float best_d = std::numeric_limits<float>::max();
  for (std::size_t v = 0; v < generic.neutral.positions.size(); ++v) {
    const float d = (generic.neutral.positions[v] - point).squaredNorm();
    if (d < best_d) best_d = d, best = v;
  }
  return avatar.neutral.positions[best] - generic.neutral.positions[best];
}

// Where a ray along -Z through (x, y) first meets the front of the mean face: the triangle and
// barycentric weights, so that a point on the skin can be carried to any identity and expression.
struct SurfacePoint {
  std::array<std::uint32_t, 3> v{};
  Vector3f w = Vector3f::Zero();
  bool hit = false;
};
SurfacePoint HitFront(const FaceModel& generic, float x, float y) {
  SurfacePoint best;
  float best_z = -1.0f;
  const auto& p = generic.neutral.positions;
  const auto& ix = generic.neutral.indices;
  for (std::size_t t = 0; t + 2 < ix.size(); t += 3) {
    const Vector3f &a = p[ix[t]], &b = p[ix[t + 1]], &c = p[ix[t + 2]];
    if (a.z() < 0.0f) continue;
    const float d = (b.x() - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (b.y() - a.y());
    if (std::abs(d) < 1e-12f) continue;
    const float wb = ((x - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (y - a.y())) / d;
    const float wc = ((b.x() - a.x()) * (y - a.y()) - (x - a.x()) * (b.y() - a.y())) / d;
    const float wa = 1.0f - wb - wc;
    if (wa < -1e-5f || wb < -1e-5f || wc < -1e-5f) continue;
    const float z = wa * a.z() + wb * b.z() + wc * c.z();
    if (z > best_z) {
      best_z = z;
      best.v = {ix[t], ix[t + 1], ix[t + 2]};
      best.w = Vector3f(wa, wb, wc);
      best.hit = true;
    }
  }
  FACECAST_CHECK(best.hit);
  return best;
}
template <typename Get>
Vector3f Blend(const SurfacePoint& s, Get get) {
  return s.w[0] * get(s.v[0]) + s.w[1] * get(s.v[1]) + s.w[2] * get(s.v[2]);
}

// The skin's expression deltas carried onto part vertices that sit on the skin.
void FollowSkin(const FaceModel& avatar, const std::vector<SurfacePoint>& at, AvatarPart* part) {
  for (int c = 0; c < kChannelCount; ++c) {
    if (!avatar.has_expression[static_cast<std::size_t>(c)]) continue;
    const auto& e = avatar.expressions[static_cast<std::size_t>(c)];
    std::vector<Vector3f> d(at.size());
    for (std::size_t i = 0; i < at.size(); ++i)
      d[i] = Blend(at[i], [&](std::uint32_t v) { return e[v]; });
    AddTarget(part, std::string(kChannels[static_cast<std::size_t>(c)].name), std::move(d));
  }
}

// ---- Eyes and lids ---------------------------------------------------------------------------

constexpr float kEyeX = 0.032f;  // The face generator's eye sockets (face_generator.cc, Relief).
constexpr float kEyeY = 0.021f;
constexpr float kEyeRadius = 0.0120f;
constexpr float kEyeProtrusion = 0.0020f;  // Front of the eye in front of the socket's skin.
constexpr float kLidGap = 0.0012f;         // Lid shell above the eye.
constexpr float kLidEdgeGap = 0.0006f;     // The lid's rounded margin.

struct Eye {
  Vector3f centre;
  int side;  // +1 left (+x), -1 right.
};

std::array<Eye, 2> PlaceEyes(const FaceModel& generic, const FaceModel& avatar) {
  std::array<Eye, 2> eyes{};
  for (int i = 0; i < 2; ++i) {
    const int side = i == 0 ? 1 : -1;
    const SurfacePoint s = HitFront(generic, side * kEyeX, kEyeY);
    const float skin_z =
        Blend(s, [&](std::uint32_t v) { return generic.neutral.positions[v]; }).z();
    const Vector3f centre(side * kEyeX, kEyeY, skin_z + kEyeProtrusion - kEyeRadius);
    eyes[static_cast<std::size_t>(i)] = {centre + IdentityOffset(generic, avatar, centre), side};
  }
  return eyes;
}

// Rotations of a point about an eye's centre: up (+) about x, out (+, away from the nose) about y.
Vector3f Turned(const Vector3f& p, const Eye& eye, float up, float out) {
  const Eigen::Matrix3f r = (Eigen::AngleAxisf(eye.side * out, Vector3f::UnitY()) *
                             Eigen::AngleAxisf(-up, Vector3f::UnitX()))
                                .toRotationMatrix();
  return eye.centre + r * (p - eye.centre) - p;
}

AvatarPart MakeEyes(const std::array<Eye, 2>& eyes, const Vector3f& iris) {
  AvatarPart part;
  part.name = "eyes";
  part.roughness = 0.25f;
  Builder b{&part};
  // Polar angle from the gaze direction; rows closer at the iris so its edges stay sharp.
  static constexpr std::array<float, 19> kPolar = {0.0f,  0.09f, 0.15f, 0.17f, 0.24f, 0.32f, 0.38f,
                                                   0.41f, 0.43f, 0.46f, 0.6f,  0.8f,  1.05f, 1.35f,
                                                   1.7f,  2.1f,  2.5f,  2.85f, kPi};
  constexpr int kAround = 28;
  const Vector3f sclera(0.86f, 0.85f, 0.82f), pupil(0.015f, 0.015f, 0.02f);
  std::array<std::uint32_t, 2> first{};
  for (int e = 0; e < 2; ++e) {
    const Eye& eye = eyes[static_cast<std::size_t>(e)];
    first[static_cast<std::size_t>(e)] = static_cast<std::uint32_t>(part.positions.size());
    for (float t : kPolar) {
      Vector3f colour = sclera;
      if (t < 0.16f)
        colour = pupil;
      else if (t < 0.42f)
        colour = iris * (t > 0.37f ? 0.55f : (t < 0.2f ? 0.7f : 1.0f));  // Darker rim and collar.
      else if (t > 1.2f)
        colour = sclera * 0.8f;  // Towards the back, in the socket's shade.
      for (int a = 0; a < kAround; ++a) {
        const float az = 2.0f * kPi * static_cast<float>(a) / kAround;
        const Vector3f d(std::sin(t) * std::cos(az), std::sin(t) * std::sin(az), std::cos(t));
        b.Add(eye.centre + kEyeRadius * d, colour);
      }
    }
    b.Grid(first[static_cast<std::size_t>(e)], static_cast<int>(kPolar.size()), kAround, true,
           [&](const Vector3f& m) { return Vector3f(m - eye.centre); });
  }
  Finish(&part);
  const std::size_t n = part.positions.size();
  const std::size_t per_eye = n / 2;
  // eyeLook*: each turns one eye (up/down 25 degrees, in/out 30).
  struct Look {
    const char* name;
    float up, out;
  };
  static constexpr Look kLooks[] = {{"eyeLookUp", 25.0f, 0.0f},
                                    {"eyeLookDown", -25.0f, 0.0f},
                                    {"eyeLookIn", 0.0f, -30.0f},
                                    {"eyeLookOut", 0.0f, 30.0f}};
  for (const Look& look : kLooks) {
    for (int e = 0; e < 2; ++e) {
      const Eye& eye = eyes[static_cast<std::size_t>(e)];
      std::vector<Vector3f> d(n, Vector3f::Zero());
      for (std::size_t v = per_eye * static_cast<std::size_t>(e);
           v < per_eye * static_cast<std::size_t>(e + 1); ++v)
        d[v] = Turned(part.positions[v], eye, look.up * kDeg, look.out * kDeg);
      AddTarget(&part, std::string(look.name) + (eye.side > 0 ? "Left" : "Right"), std::move(d));
    }
  }
  return part;
}

// One lid shell per eye and side: directions (sin phi, cos phi sin e, cos phi cos e) about the eye
// centre, phi across, e the elevation from the gaze; the open edge follows an almond,
// e = +-E * Almond(phi), and each target moves the edge by an angle times Almond(phi), fading to 0
// at the far end of the shell (rows keep their phi: the motion is a rotation about the eye's x).
float Almond(float phi) {
  const float q = phi / (62.0f * kDeg);
  return q * q >= 1.0f ? 0.0f : std::pow(1.0f - q * q, 0.7f);
}

AvatarPart MakeLids(const std::array<Eye, 2>& eyes, const Vector3f& skin, const Vector3f& lash) {
  AvatarPart part;
  part.name = "eyelids";
  part.roughness = 0.6f;
  Builder b{&part};
  constexpr int kAcross = 29;
  constexpr float kPhiMax = 100.0f * kDeg;
  constexpr float kFar = 115.0f * kDeg;
  static constexpr std::array<float, 10> kRow = {0.0f,  0.02f, 0.06f, 0.12f, 0.2f,
                                                 0.32f, 0.48f, 0.66f, 0.84f, 1.0f};
  constexpr float kUpperEdge = 27.0f * kDeg, kLowerEdge = 27.0f * kDeg, kClosed = -7.0f * kDeg;
  struct Shell {
    int eye;
    bool upper;
    std::uint32_t first;
  };
  std::vector<Shell> shells;
  // Per vertex: its shell, its phi and elevation, its row fraction.
  struct Where {
    int shell;
    float phi, e, s, radius;
  };
  std::vector<Where> where;
  for (int e = 0; e < 2; ++e) {
    const Eye& eye = eyes[static_cast<std::size_t>(e)];
    for (bool upper : {true, false}) {
      shells.push_back({e, upper, static_cast<std::uint32_t>(part.positions.size())});
      for (std::size_t r = 0; r < kRow.size(); ++r) {
        const float s = kRow[r];
        for (int c = 0; c < kAcross; ++c) {
          const float phi = -kPhiMax + 2.0f * kPhiMax * static_cast<float>(c) / (kAcross - 1);
          const float edge = upper ? kUpperEdge * Almond(phi) : -kLowerEdge * Almond(phi);
          const float far = upper ? kFar : -kFar;
          const float elevation = edge + s * (far - edge);
          const float radius = kEyeRadius + (r == 0 ? kLidEdgeGap : kLidGap);
          const Vector3f d(std::sin(phi), std::cos(phi) * std::sin(elevation),
                           std::cos(phi) * std::cos(elevation));
          const Vector3f colour = r <= 1 ? (upper ? lash : skin * 0.8f) : skin;
          b.Add(eye.centre + radius * d, colour);
          where.push_back({static_cast<int>(shells.size() - 1), phi, elevation, s, radius});
        }
      }
      b.Grid(shells.back().first, static_cast<int>(kRow.size()), kAcross, false,
             [&](const Vector3f& m) { return Vector3f(m - eye.centre); });
    }
  }
  Finish(&part);
  const std::size_t n = part.positions.size();
  // A target: per side, the edge of the upper and lower lid moved by these angles (+ = up).
  auto target = [&](const std::string& name, int side, float upper_deg, float lower_deg) {
    std::vector<Vector3f> d(n, Vector3f::Zero());
    for (std::size_t v = 0; v < n; ++v) {
      const Where& w = where[v];
      const Shell& shell = shells[static_cast<std::size_t>(w.shell)];
      const Eye& eye = eyes[static_cast<std::size_t>(shell.eye)];
      if (eye.side != side) continue;
      const float angle =
          (shell.upper ? upper_deg : lower_deg) * kDeg * Almond(w.phi) * (1.0f - w.s);
      if (angle == 0.0f) continue;
      const float e = w.e + angle;
      const Vector3f moved =
          eye.centre + w.radius * Vector3f(std::sin(w.phi), std::cos(w.phi) * std::sin(e),
                                           std::cos(w.phi) * std::cos(e));
      d[v] = moved - part.positions[v];
    }
    AddTarget(&part, name, std::move(d));
  };
  for (int side : {1, -1}) {
    const std::string lr = side > 0 ? "Left" : "Right";
    // Closed: both edges meet a little below the middle of the eye.
    target("eyeBlink" + lr, side, (kClosed - kUpperEdge) / kDeg, (kClosed + kLowerEdge) / kDeg);
    target("eyeLookUp" + lr, side, 8.0f, 5.0f);
    target("eyeLookDown" + lr, side, -12.0f, -4.0f);
    target("eyeWide" + lr, side, 11.0f, -3.0f);
    target("eyeSquint" + lr, side, -5.0f, 13.0f);
    target("cheekSquint" + lr, side, -2.0f, 10.0f);
    target("browDown" + lr, side, -7.0f, 0.0f);
  }
  return part;
}

// ---- Brows and hair ---------------------------------------------------------------------------

AvatarPart MakeBrows(const FaceModel& generic, const FaceModel& avatar, const Vector3f& hair) {
  AvatarPart part;
  part.name = "brows";
  part.roughness = 0.85f;
  Builder b{&part};
  constexpr int kAlong = 16, kAcross = 5;
  std::vector<SurfacePoint> at;
  for (int side : {1, -1}) {
    const std::uint32_t first = static_cast<std::uint32_t>(part.positions.size());
    for (int i = 0; i < kAlong; ++i) {
      const float u = static_cast<float>(i) / (kAlong - 1);  // 0 by the nose ... 1 outside.
      const float x = side * (0.011f + 0.041f * u);
      const float y = 0.0385f + 0.0065f * std::sin(kPi * std::pow(u, 0.75f)) - 0.004f * u;
      const float h = 0.0060f * (1.0f - u) + 0.0022f * u;  // Thicker by the nose.
      for (int j = 0; j < kAcross; ++j) {
        const float v = -1.0f + 2.0f * static_cast<float>(j) / (kAcross - 1);
        const SurfacePoint s = HitFront(generic, x, y + 0.5f * v * h * (1.0f - 0.15f * u));
        const Vector3f p = Blend(s, [&](std::uint32_t k) { return avatar.neutral.positions[k]; });
        const Vector3f nrm =
            Blend(s, [&](std::uint32_t k) { return avatar.neutral.normals[k]; }).normalized();
        const float end = std::min(1.0f, std::min(u, 1.0f - u) * 8.0f + 0.25f);
        const float lift = 0.0003f + 0.0011f * (1.0f - v * v) * end;
        b.Add(p + lift * nrm, hair * (0.8f + 0.35f * std::abs(v)));
        at.push_back(s);
      }
    }
    b.Grid(first, kAlong, kAcross, false, [](const Vector3f& m) { return Vector3f(m); });
  }
  Finish(&part);
  FollowSkin(avatar, at, &part);
  return part;
}

// The hairline (mean face, metres) by longitude about the vertical axis, 0 = the middle of the
// forehead, pi = the nape.
float Hairline(float longitude) {
  static constexpr std::array<std::array<float, 2>, 8> kLine = {{{0.0f, 0.066f},
                                                                 {0.5f, 0.062f},
                                                                 {0.9f, 0.050f},
                                                                 {1.15f, 0.014f},
                                                                 {1.35f, 0.006f},
                                                                 {1.6f, 0.020f},
                                                                 {2.2f, -0.020f},
                                                                 {kPi, -0.052f}}};
  return Table(kLine, std::abs(longitude));
}

AvatarPart MakeHair(const FaceModel& generic, const FaceModel& avatar, const Vector3f& hair) {
  AvatarPart part;
  part.name = "hair";
  part.roughness = 0.8f;
  Builder b{&part};
  const auto& gp = generic.neutral.positions;
  const std::size_t n = gp.size();
  std::vector<std::int64_t> copy(n, -1);
  std::vector<SurfacePoint> at;
  for (std::size_t v = 0; v < n; ++v) {
    if (generic.parts[v] != VertexPart::kSkin) continue;
    const float longitude = std::atan2(gp[v].x(), gp[v].z());
    // Over the forehead the edge falls in locks (a fringe), elsewhere it is a smooth line.
    const float fringe =
        std::max(0.0f, std::cos(longitude)) * (0.0015f + 0.0035f * std::cos(14.0f * longitude));
    const float above = gp[v].y() - Hairline(longitude) + fringe;
    // A band of vertices below the hairline takes part too, sunk under the skin: the cap's edge is
    // where it comes out of the skin, a smooth line across the grid's triangles.
    if (above < -0.012f) continue;
    // Thicker away from the hairline, with ridges along the head like combed strands.
    const float strands = 0.5f + 0.5f * std::sin(26.0f * longitude + 40.0f * gp[v].y());
    const float body = Smoothstep(0.0f, 0.03f, above);
    const float thickness = above < 0.0f ? -0.0025f + 0.0035f * Smoothstep(-0.012f, 0.0f, above)
                                         : 0.0010f + 0.0075f * body + 0.0012f * strands * body;
    copy[v] = b.Add(avatar.neutral.positions[v] + thickness * avatar.neutral.normals[v],
                    hair * (0.7f + 0.45f * strands));
    SurfacePoint s;
    s.v = {static_cast<std::uint32_t>(v), static_cast<std::uint32_t>(v),
           static_cast<std::uint32_t>(v)};
    s.w = Vector3f(1.0f, 0.0f, 0.0f);
    s.hit = true;
    at.push_back(s);
  }
  const auto& ix = generic.neutral.indices;
  for (std::size_t t = 0; t + 2 < ix.size(); t += 3) {
    if (copy[ix[t]] < 0 || copy[ix[t + 1]] < 0 || copy[ix[t + 2]] < 0) continue;
    part.indices.insert(part.indices.end(), {static_cast<std::uint32_t>(copy[ix[t]]),
                                             static_cast<std::uint32_t>(copy[ix[t + 1]]),
                                             static_cast<std::uint32_t>(copy[ix[t + 2]])});
  }
  Finish(&part);
  FollowSkin(avatar, at, &part);
  return part;
}

// ---- Teeth and tongue -------------------------------------------------------------------------

// The lip line's depth across the mouth, from the mean face's upper-lip vertices.
float LipLineZ(const FaceModel& generic, float x) {
  float best = std::numeric_limits<float>::max(), z = 0.0f;
  for (std::size_t v = 0; v < generic.parts.size(); ++v) {
    if (generic.parts[v] != VertexPart::kUpperLip) continue;
    const float d = std::abs(generic.neutral.positions[v].x() - x);
    if (d < best) best = d, z = generic.neutral.positions[v].z();
  }
  return z;
}

// A row of teeth: a curved slab behind the lips, `count` teeth across, from the biting edge at
// `edge_y` to `root_y` (hidden in the gum), front `depth` behind the lip line, `thickness` deep.
void AddTeethRow(const FaceModel& generic, float edge_y, float root_y, float depth, float thickness,
                 float half_width, int count, Builder* b,
                 std::vector<std::uint32_t>* row_vertices) {
  const Vector3f ivory(0.88f, 0.86f, 0.78f), gap(0.45f, 0.40f, 0.34f);
  static constexpr std::array<float, 4> kInTooth = {0.0f, 0.18f, 0.5f, 0.82f};
  const int cols = count * static_cast<int>(kInTooth.size()) + 1;
  constexpr int kRows = 4;
  const float down = edge_y < root_y ? 1.0f : -1.0f;  // Towards the biting edge.
  const std::uint32_t first = static_cast<std::uint32_t>(b->part->positions.size());
  // Front surface then back surface, each kRows x cols, row 0 at the biting edge.
  for (int face = 0; face < 2; ++face) {
    for (int r = 0; r < kRows; ++r) {
      for (int c = 0; c < cols; ++c) {
        const int tooth = std::min(c / static_cast<int>(kInTooth.size()), count - 1);
        const float f =
            c == cols - 1
                ? 1.0f
                : kInTooth[static_cast<std::size_t>(c % static_cast<int>(kInTooth.size()))];
        const float x = -half_width + 2.0f * half_width * (static_cast<float>(tooth) + f) / count;
        const bool is_gap = f == 0.0f || f == 1.0f;
        const float rt = static_cast<float>(r) / (kRows - 1);
        // The biting edge is scalloped: each tooth's corners a little shorter.
        const float scallop = r == 0 ? 0.0006f * (1.0f - std::sin(kPi * f)) : 0.0f;
        const float y = edge_y + rt * (root_y - edge_y) + down * scallop;
        const float z = LipLineZ(generic, x) - depth - (face == 1 ? thickness : 0.0f) -
                        (r == 0 && face == 1 ? -0.4f * thickness : 0.0f);
        const std::uint32_t v = b->Add(Vector3f(x, y, z), is_gap ? gap : ivory);
        if (row_vertices) row_vertices->push_back(v);
      }
    }
  }
  const auto at = [&](int face, int r, int c) {
    return first + static_cast<std::uint32_t>((face * kRows + r) * cols + c);
  };
  const Vector3f forward = Vector3f::UnitZ();
  for (int face = 0; face < 2; ++face) {
    for (int r = 0; r + 1 < kRows; ++r) {
      for (int c = 0; c + 1 < cols; ++c) {
        const Vector3f out = face == 0 ? forward : Vector3f(-forward);
        b->Tri(at(face, r, c), at(face, r, c + 1), at(face, r + 1, c + 1), out);
        b->Tri(at(face, r, c), at(face, r + 1, c + 1), at(face, r + 1, c), out);
      }
    }
  }
  // The biting edge and the two ends close the slab.
  const Vector3f edge_out(0.0f, -down, 0.0f);
  for (int c = 0; c + 1 < cols; ++c) {
    b->Tri(at(0, 0, c), at(0, 0, c + 1), at(1, 0, c + 1), edge_out);
    b->Tri(at(0, 0, c), at(1, 0, c + 1), at(1, 0, c), edge_out);
  }
  for (int r = 0; r + 1 < kRows; ++r) {
    for (int c : {0, cols - 1}) {
      const Vector3f side(c == 0 ? -1.0f : 1.0f, 0.0f, 0.0f);
      b->Tri(at(0, r, c), at(1, r, c), at(1, r + 1, c), side);
      b->Tri(at(0, r, c), at(1, r + 1, c), at(0, r + 1, c), side);
    }
  }
}

// A part inside the mouth, built on the generated face: moved with the avatar's mouth (its
// identity's offset there), its normals, and `jaw` as its jawOpen target.
void FinishMouthPart(const FaceModel& generic, const FaceModel& avatar, const MouthGeometry& m,
                     std::vector<Vector3f> jaw, AvatarPart* part) {
  const Vector3f offset = IdentityOffset(generic, avatar, Vector3f(0.0f, m.line_y, m.front_z));
  for (Vector3f& p : part->positions) p += offset;
  Finish(part);
  AddTarget(part, "jawOpen", std::move(jaw));
}

AvatarPart MakeTeeth(const FaceModel& generic, const FaceModel& avatar) {
  AvatarPart part;
  part.name = "teeth";
  part.roughness = 0.3f;
  Builder b{&part};
  const MouthGeometry m = GeneratedMouth();
  AddTeethRow(generic, m.line_y + 0.0006f, m.line_y + 0.0090f, 0.0045f, 0.0025f, 0.86f * m.corner_x,
              10, &b, nullptr);
  std::vector<std::uint32_t> lower;
  AddTeethRow(generic, m.line_y - 0.0009f, m.line_y - 0.0085f, 0.0060f, 0.0022f, 0.74f * m.corner_x,
              10, &b, &lower);
  std::vector<Vector3f> jaw(part.positions.size(), Vector3f::Zero());
  for (std::uint32_t v : lower) jaw[v] = JawOpenDisplacement(part.positions[v]);
  FinishMouthPart(generic, avatar, m, std::move(jaw), &part);
  return part;
}

AvatarPart MakeTongue(const FaceModel& generic, const FaceModel& avatar) {
  AvatarPart part;
  part.name = "tongue";
  part.roughness = 0.45f;
  Builder b{&part};
  const MouthGeometry m = GeneratedMouth();
  const Vector3f centre(0.0f, m.line_y - 0.0058f, m.front_z - 0.0195f);
  const Vector3f semi(0.0150f, 0.0040f, 0.0100f);
  constexpr int kRows = 12, kAround = 24;
  const Vector3f pink(0.62f, 0.20f, 0.22f);
  const std::uint32_t first = static_cast<std::uint32_t>(part.positions.size());
  for (int r = 0; r <= kRows; ++r) {
    const float t = kPi * static_cast<float>(r) / kRows;
    for (int a = 0; a < kAround; ++a) {
      const float az = 2.0f * kPi * static_cast<float>(a) / kAround;
      const Vector3f d(std::sin(t) * std::cos(az), std::cos(t), std::sin(t) * std::sin(az));
      // A groove down the middle of the upper side.
      const float groove =
          std::cos(t) > 0.0f ? 0.75f + 0.25f * std::min(1.0f, std::abs(d.x()) * 4.0f) : 0.8f;
      b.Add(centre + semi.cwiseProduct(d), pink * groove);
    }
  }
  b.Grid(first, kRows + 1, kAround, true, [&](const Vector3f& p) { return Vector3f(p - centre); });
  std::vector<Vector3f> jaw(part.positions.size());
  for (std::size_t v = 0; v < jaw.size(); ++v)
    jaw[v] = 0.8f * JawOpenDisplacement(part.positions[v]);
  FinishMouthPart(generic, avatar, m, std::move(jaw), &part);
  return part;
}

// ---- Neck and shoulders -----------------------------------------------------------------------

AvatarPart MakeBody(const Vector3f& skin, const Vector3f& shirt) {
  AvatarPart part;
  part.name = "body";
  part.roughness = 0.9f;
  Builder b{&part};
  // Rows from inside the head down to the chest; two rows at the neckline make its edge sharp.
  static constexpr float kNeckline = -0.150f;
  static constexpr std::array<float, 18> kY = {
      -0.030f, -0.060f, -0.090f, -0.110f, -0.125f, -0.137f, -0.145f, kNeckline, kNeckline,
      -0.158f, -0.167f, -0.177f, -0.188f, -0.200f, -0.215f, -0.232f, -0.246f,   -0.253f};
  // Half width, half depth by height: the neck, the slope of the shoulders, the top of the chest
  // (rounded in at the bottom, where the picture ends).
  static constexpr std::array<std::array<float, 2>, 8> kWidth = {{{-0.253f, 0.0f},
                                                                  {-0.246f, 0.135f},
                                                                  {-0.232f, 0.152f},
                                                                  {-0.200f, 0.156f},
                                                                  {-0.177f, 0.138f},
                                                                  {-0.158f, 0.104f},
                                                                  {-0.137f, 0.060f},
                                                                  {-0.125f, 0.050f}}};
  static constexpr std::array<std::array<float, 2>, 7> kDepth = {{{-0.253f, 0.0f},
                                                                  {-0.246f, 0.068f},
                                                                  {-0.225f, 0.078f},
                                                                  {-0.200f, 0.076f},
                                                                  {-0.160f, 0.064f},
                                                                  {-0.137f, 0.050f},
                                                                  {-0.125f, 0.046f}}};
  constexpr int kAround = 48;
  const std::uint32_t first = 0;
  for (std::size_t r = 0; r < kY.size(); ++r) {
    const float y = kY[r];
    const float a = Table(kWidth, y);
    const float bz = Table(kDepth, y);
    const float chest = Smoothstep(-0.130f, -0.200f, y);
    const float zc = -0.012f - 0.016f * chest;
    const float power = 2.0f + 1.4f * chest;  // Round neck, squarer chest.
    const bool skin_row = r < 8;              // Down to the first neckline row.
    for (int c = 0; c < kAround; ++c) {
      const float th = 2.0f * kPi * static_cast<float>(c) / kAround;
      const float co = std::cos(th), si = std::sin(th);
      const float x = a * std::copysign(std::pow(std::abs(co), 2.0f / power), co);
      const float z = zc + bz * std::copysign(std::pow(std::abs(si), 2.0f / power), si);
      b.Add(Vector3f(x, y, z), skin_row ? skin : shirt * (0.85f + 0.15f * chest));
      part.head_share.push_back(Smoothstep(-0.160f, -0.070f, y));
    }
  }
  b.Grid(first, static_cast<int>(kY.size()), kAround, true, [](const Vector3f& m) {
    return Vector3f(m.x(), m.y() < -0.248f ? -1.0f : 0.0f, m.z() + 0.02f);
  });
  Finish(&part);
  return part;
}

}  // namespace

std::vector<AvatarPart> BuildAvatarParts(const FaceModel& generic, const FaceModel& avatar,
                                         const AvatarPartsOptions& options) {
  FACECAST_CHECK(generic.neutral.positions.size() == avatar.neutral.positions.size());
  FACECAST_CHECK(generic.parts.size() == generic.neutral.positions.size());
  const Vector3f hair = HairColour(options.identity);
  const std::array<Eye, 2> eyes = PlaceEyes(generic, avatar);
  std::vector<AvatarPart> parts;
  parts.push_back(MakeEyes(eyes, IrisColour(options.identity)));
  parts.push_back(MakeLids(eyes, options.skin, hair * 0.6f));
  parts.push_back(MakeBrows(generic, avatar, hair));
  parts.push_back(MakeTeeth(generic, avatar));
  parts.push_back(MakeTongue(generic, avatar));
  parts.push_back(MakeHair(generic, avatar, hair));
  parts.push_back(MakeBody(options.skin, ShirtColour(options.identity)));
  return parts;
}

}  // namespace facecast::capture::face
