// The procedural face: a deformed ellipsoid grid with a slit lip line and a mouth pouch, analytic
// expression fields per channel and analytic identity fields, orthogonalised. See face_generator.h.
#include "facecast/capture/face/face_generator.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <utility>

#include "facecast/capture/face/personalize.h"
#include "facecast/shared/status.h"

namespace facecast::capture::face {
namespace {

using Eigen::Vector3d;
using Eigen::Vector3f;

constexpr double kPi = std::numbers::pi;
// Ellipsoid semi-axes (metres): half width, half height, half depth.
constexpr double kAx = 0.075;
constexpr double kAy = 0.110;
constexpr double kAz = 0.095;
constexpr double kTargetMouthY = -0.045;  // The lip line is put on the grid row nearest to this.
constexpr int kCornerColumns = 15;        // Columns from the centre to each mouth corner.

double Smoothstep(double edge0, double edge1, double x) {
  double t = std::clamp((x - edge0) / (edge1 - edge0), 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

double Gauss(double x, double y, double cx, double cy, double sx, double sy) {
  double dx = (x - cx) / sx;
  double dy = (y - cy) / sy;
  return std::exp(-0.5 * (dx * dx + dy * dy));
}

double Gauss1(double x, double c, double s) {
  double d = (x - c) / s;
  return std::exp(-0.5 * d * d);
}

// Grid warps: more columns towards the face (longitude 0), more rows around the mouth.
double ColumnLongitude(int j, int columns) {
  double t = static_cast<double>(j) / columns;
  constexpr double k = 0.6;
  return 2.0 * kPi * (t + k * std::sin(2.0 * kPi * t) / (2.0 * kPi)) - kPi;
}

double RowLatitude(int i, int rows) {  // i in [1, rows]; i = 0 and rows + 1 are the poles.
  double t = static_cast<double>(i) / (rows + 1);
  constexpr double k = 0.55;
  constexpr double c = 0.36;
  auto warp = [&](double s) { return s - k * std::sin(2.0 * kPi * (s - c)) / (2.0 * kPi); };
  return -kPi / 2.0 + kPi * (warp(t) - warp(0.0)) / (warp(1.0) - warp(0.0));
}

Vector3d EllipsoidPoint(double lon, double lat) {
  return {kAx * std::cos(lat) * std::sin(lon), kAy * std::sin(lat),
          kAz * std::cos(lat) * std::cos(lon)};
}

Vector3d EllipsoidNormal(const Vector3d& p) {
  return Vector3d(p.x() / (kAx * kAx), p.y() / (kAy * kAy), p.z() / (kAz * kAz)).normalized();
}

int MouthRow(int rows) {
  int best = 1;
  for (int i = 1; i <= rows; ++i) {
    if (std::abs(kAy * std::sin(RowLatitude(i, rows)) - kTargetMouthY) <
        std::abs(kAy * std::sin(RowLatitude(best, rows)) - kTargetMouthY)) {
      best = i;
    }
  }
  return best;
}

struct Geometry {
  double ym = 0.0;  // Lip line height.
  double xc = 0.0;  // Mouth corner |x|.
  double zf = 0.0;  // Depth of the lip line at the centre (the front of the lips).
};

double Relief(const Geometry& g, double x, double y, double front);

Geometry MakeGeometry(const FaceGeneratorOptions& o) {
  int row = MouthRow(o.rows);
  double lat = RowLatitude(row, o.rows);
  Geometry g;
  g.ym = kAy * std::sin(lat);
  g.xc = EllipsoidPoint(ColumnLongitude(o.columns / 2 + kCornerColumns, o.columns), lat).x();
  const Vector3d e = EllipsoidPoint(0.0, lat);
  g.zf = e.z() + Relief(g, 0.0, e.y(), 1.0);
  return g;
}

// 1 across the lips, 0 beyond the corners.
double LipSpan(const Geometry& g, double x) {
  return Smoothstep(g.xc + 0.002, g.xc - 0.010, std::abs(x));
}

// Outward relief of the neutral face over the ellipsoid (metres), as a function of the base point.
double Relief(const Geometry& g, double x, double y, double front) {
  double ym = g.ym;
  double r = 0.0;
  r += 0.012 * Gauss(x, y, 0.0, ym + 0.005, 0.028, 0.022);      // Muzzle.
  r += 0.006 * Gauss(x, y, 0.0, 0.010, 0.007, 0.020);           // Nose bridge.
  r += 0.018 * Gauss(x, y, 0.0, ym + 0.030, 0.010, 0.009);      // Nose tip.
  r += 0.005 * (Gauss(x, y, 0.011, ym + 0.024, 0.006, 0.005) +  // Nostrils.
                Gauss(x, y, -0.011, ym + 0.024, 0.006, 0.005));
  for (double side : {-1.0, 1.0}) {
    r -= 0.010 * Gauss(x, y, side * 0.032, 0.022, 0.013, 0.009);  // Eye sockets.
    r += 0.007 * Gauss(x, y, side * 0.032, 0.021, 0.008, 0.006);  // Eyeballs.
    r += 0.005 * Gauss(x, y, side * 0.030, 0.038, 0.022, 0.006);  // Brow ridge.
    r += 0.005 * Gauss(x, y, side * 0.045, 0.000, 0.015, 0.015);  // Cheekbones.
  }
  r += 0.007 * Gauss(x, y, 0.0, ym - 0.040, 0.016, 0.012);  // Chin.
  r -= 0.002 * Gauss(x, y, 0.0, ym - 0.017, 0.015, 0.004);  // Below the lip.
  double span = LipSpan(g, x);
  r += 0.0045 * span * Gauss1(y, ym + 0.0055, 0.0045);  // Upper lip.
  r += 0.0050 * span * Gauss1(y, ym - 0.0070, 0.0050);  // Lower lip.
  return r * front;
}

// Everything the expression and identity fields need to know about one vertex.
struct Tag {
  Vector3d base = Vector3d::Zero();     // The mean face position.
  Vector3d normal = Vector3d::UnitZ();  // Ellipsoid normal at the base point.
  VertexPart part = VertexPart::kSkin;
  int side = 0;        // +1 upper lip side, -1 lower lip side, 0 neither (skin away from the slit).
  double depth = 0.0;  // For the mouth interior: 0 at the lip line ... 1 at the back of the pouch.
  Vector3d anchor =
      Vector3d::Zero();  // Lip-line point a mouth-interior vertex hangs from (= base otherwise).
};

// ---- Expression fields ------------------------------------------------------------------------

// The lower-face fields follow what ARKit's blendshapes mean (Apple's
// ARFaceAnchor.BlendShapeLocation reference: which part moves, which way, how far at full weight)
// in FACS terms: the jaw is a rotation about a hinge far behind the mouth (the temporomandibular
// joint) that the lower lip over-follows; the lip channels move the lip red *and* the skin around
// it (orbicularis oris, mentalis, depressors), so their fields reach 1-3 cm from the lip line, not
// the lip edge alone. Extents across the face are in units of the mouth's half-width, heights in
// metres.

// The jaw: angle at full weight (15 degrees) and the hinge's height above and distance behind
// the front of the lips. The condyle glides forward as the jaw opens, so the effective centre of
// the rotation lies above the joint itself: the chin goes down more than back.
constexpr double kJawAngle = 0.26;
constexpr double kHingeUp = 0.075;
constexpr double kHingeBack = 0.118;

// How much a vertex follows the jaw: 1 on the lower lip and chin, 0 on the upper lip and above;
// beside the mouth the skin between the two stretches over a band that widens towards the
// cheeks.
double JawWeight(const Geometry& g, const Tag& t) {
  const Vector3d& p = t.anchor;
  double s;
  if (t.side < 0) {
    s = 1.0;
  } else if (t.side > 0) {
    s = 0.0;
  } else {
    double h = 0.003 + std::max(0.0, std::abs(p.x()) - 0.8 * g.xc);
    s = Smoothstep(g.ym + h, g.ym - h, p.y());
  }
  if (t.part == VertexPart::kMouthInterior && t.side == 0) s = 0.5;  // Back wall.
  // The jaw is the lower front of the head: nothing behind the ears or below the neck moves.
  s *= Smoothstep(-0.035, 0.0, p.z());
  s *= Smoothstep(g.ym + 0.045, g.ym + 0.01, p.y());
  return s;
}

// Where `base` goes when the jaw turns by `angle` about its hinge.
Vector3d JawRotation(const Geometry& g, const Vector3d& base, double angle) {
  const Vector3d pivot(0.0, g.ym + kHingeUp, g.zf - kHingeBack);
  Vector3d q = base - pivot;
  Vector3d r(q.x(), q.y() * std::cos(angle) - q.z() * std::sin(angle),
             q.y() * std::sin(angle) + q.z() * std::cos(angle));
  return r - q;
}

// Where a vertex is relative to the lip line: its distance above it (upper side) or below it
// (lower side), -1 when it is not on that side, and the share of the lips' motion it takes (the
// mouth's inside less with depth, the pouch's back wall some of both lips').
struct LipSide {
  double above = -1.0;
  double below = -1.0;
  double share = 1.0;
};

LipSide SideOf(const Geometry& g, const Tag& t) {
  LipSide s;
  if (t.part == VertexPart::kMouthInterior) {
    s.share = 1.0 - 0.6 * t.depth;
    if (t.side >= 0) s.above = 0.0;
    if (t.side <= 0) s.below = 0.0;
    if (t.side == 0) s.share *= 0.5;
    return s;
  }
  if (t.side > 0) {
    s.above = 0.0;
  } else if (t.side < 0) {
    s.below = 0.0;
  } else if (t.anchor.y() >= g.ym) {
    s.above = t.anchor.y() - g.ym;
  } else {
    s.below = g.ym - t.anchor.y();
  }
  return s;
}

// 1 from the lip line to `full` above (below) it, falling to 0 at `zero`.
double UpperBand(const LipSide& s, double full, double zero) {
  return s.above < 0.0 ? 0.0 : s.share * Smoothstep(zero, full, s.above);
}
double LowerBand(const LipSide& s, double full, double zero) {
  return s.below < 0.0 ? 0.0 : s.share * Smoothstep(zero, full, s.below);
}

// A Gaussian whose width differs on either side of its centre.
double Gauss2(double x, double c, double s_below, double s_above) {
  return Gauss1(x, c, x < c ? s_below : s_above);
}

// The lower face in front of the ears and below the nose: every lower-face field but the jaw's
// is confined to it.
double LowerFaceMask(const Geometry& g, const Vector3d& p) {
  if (p.z() < 0.0) return 0.0;
  return Smoothstep(g.ym + 0.045, g.ym + 0.030, p.y()) * Smoothstep(0.068, 0.050, std::abs(p.x())) *
         Smoothstep(0.0, 0.03, p.z());
}

double HalfWeight(const Tag& t, int side) { return Smoothstep(-0.002, 0.010, side * t.anchor.x()); }

Vector3d JawOpenDelta(const Geometry& g, const Tag& t) {
  double w = JawWeight(g, t);
  if (w == 0.0) return Vector3d::Zero();
  return JawRotation(g, t.base, kJawAngle * w);
}

Vector3d LowerFaceDelta(std::string_view name, int side, const Geometry& g, const Tag& t) {
  auto is = [&](std::string_view n) { return name == n; };
  if (is("jawOpen")) return JawOpenDelta(g, t);
  const Vector3d& p = t.anchor;
  const double mask = LowerFaceMask(g, p);
  if (mask == 0.0) return Vector3d::Zero();
  const LipSide s = SideOf(g, t);
  const double sx = side;
  const double xc = g.xc;
  const double X = p.x() / xc;  // Across the mouth: 0 at the middle, +-1 at the corners.
  const double ax = std::abs(X);
  const double dy = p.y() - g.ym;  // Height above the lip line.
  const double half = side != 0 ? HalfWeight(t, side) : 1.0;
  const double open = std::max(0.0, 1.0 - X * X);  // Lip parting: most at the middle.

  if (is("mouthClose")) {
    // ARKit: the lips close against an open jaw. The lower lip rises two thirds of the jaw's
    // opening, the upper lip comes down the other third; the skin around them follows.
    Vector3d d = -0.75 * LowerBand(s, 0.0, 0.045) * Gauss1(X, 0.0, 0.65) * JawOpenDelta(g, t);
    const double upper = 0.36 * UpperBand(s, 0.003, 0.027) * Smoothstep(1.6, 0.4, ax);
    if (upper > 0.0) d += upper * JawRotation(g, t.base, kJawAngle);
    return mask * d;
  }
  if (is("mouthFunnel") || is("mouthPucker")) {
    // Both: the lips and the skin around them pushed forward, the corners drawn towards the
    // middle. Funnel also parts the lips (an open "O"); pucker keeps them together (a kiss).
    const bool funnel = is("mouthFunnel");
    const double forward = funnel ? Smoothstep(2.2, 1.2, ax) * Gauss1(dy, 0.0, 0.009)
                                  : Smoothstep(2.2, 0.8, ax) * Gauss1(dy, 0.0, 0.010);
    const double chin =
        Smoothstep(2.2, 0.8, ax) * Smoothstep(0.008, 0.018, -dy) * Smoothstep(0.045, 0.030, -dy);
    const double inward =
        -std::clamp(X, -1.0, 1.0) * Smoothstep(1.8, 1.0, ax) * Gauss1(dy, 0.0, 0.012);
    // The cheeks beside the mouth are drawn forward and up with it (buccinator).
    const double cheek = Smoothstep(0.7, 1.5, ax) * Gauss2(dy, 0.0, 0.03, 0.025);
    Vector3d d(
        0.0, (funnel ? 0.0035 : 0.001) * cheek,
        (funnel ? 0.0085 : 0.008) * forward + 0.0025 * chin + (funnel ? 0.005 : 0.002) * cheek);
    d.x() = (funnel ? 0.005 : 0.0055) * inward;
    if (funnel) {
      d.y() += open * (0.005 * UpperBand(s, 0.006, 0.016) - 0.0075 * LowerBand(s, 0.003, 0.018));
    } else {
      d.y() += open * (0.0035 * UpperBand(s, 0.004, 0.014) - 0.0013 * LowerBand(s, 0.004, 0.012));
    }
    return mask * d;
  }
  if (is("mouthLeft") || is("mouthRight")) {
    // The whole mouth slides sideways around the face: what lies ahead of it turns back, what
    // trails comes forward, the leading corner rises a little.
    const double u = X * sx;  // + on the side the mouth moves towards.
    const double w = Gauss2(u, -0.3, 0.9, 1.45) * Gauss2(dy, 0.0, 0.018, 0.017) * mask;
    if (w == 0.0) return Vector3d::Zero();
    const double lead = Gauss1(u, 1.15, 0.4) * Gauss1(dy, 0.004, 0.009);
    return {sx * 0.0102 * w, 0.0065 * lead * mask,
            -0.0045 * std::tanh((u + 0.3) / 0.5) * Gauss2(dy, 0.0, 0.018, 0.017) * mask};
  }
  const double toward = sx * p.x() / xc;  // Across, + on this channel's side.
  if (name.starts_with("mouthSmile")) {
    // The corner pulled up, out and back (zygomaticus), the lower lip lifted with it.
    const double w = half * Gauss2(toward, 1.0, 0.45, 0.7) * Gauss1(dy, 0.002, 0.010);
    const double lift = half * Gauss1(toward, 0.6, 0.6) * Gauss1(dy, -0.004, 0.014);
    return mask * Vector3d(sx * 0.0072 * w, 0.0072 * w + 0.0028 * lift, -0.0088 * w);
  }
  if (name.starts_with("mouthFrown")) {
    // The corner and the upper lip beside it pulled down and back (depressor anguli oris).
    const double w = half * Gauss1(toward, 1.0, 0.45) * Gauss1(dy, 0.005, 0.010);
    return mask * Vector3d(sx * 0.0022 * w, -0.0045 * w, -0.004 * w);
  }
  if (name.starts_with("mouthStretch")) {
    // The corner pulled out, back and down (risorius, platysma) over the side of the chin.
    const double w = half * Gauss2(toward, 1.1, 0.8, 0.6) * Gauss2(dy, -0.004, 0.018, 0.009);
    const double corner = half * Gauss1(toward, 1.0, 0.4) * Gauss1(dy, 0.001, 0.007);
    return mask * Vector3d(sx * 0.0058 * w, -0.0045 * corner, -0.0085 * w);
  }
  if (name.starts_with("mouthUpperUp")) {
    // The upper lip raised (levator labii superioris), most half-way to the corner.
    const double w = half * Gauss1(toward, 0.55, 0.6) * UpperBand(s, 0.012, 0.026);
    return mask * Vector3d(sx * 0.0015 * w, 0.006 * w, -0.003 * w);
  }
  if (name.starts_with("mouthLowerDown")) {
    // The lower lip pulled down (depressor labii inferioris), the skin below with it.
    const double w = half * Gauss1(toward, 0.55, 0.6) * LowerBand(s, 0.0, 0.034);
    return mask * Vector3d(0.0, -0.0063 * w, -0.0013 * w);
  }
  if (name.starts_with("mouthPress")) {
    // The lower lip pressed up against the upper one from below the corner (mentalis side).
    const double w = half * Gauss2(toward, 0.85, 0.55, 1.0) * Gauss2(dy, -0.012, 0.016, 0.012);
    return mask * Vector3d(sx * 0.0018 * w, 0.0085 * w, 0.006 * w);
  }
  if (is("mouthRollLower")) {
    // The lower lip rolls in over the teeth: its edge goes back, the skin below rises into its
    // place and bulges forward.
    const double w = Gauss1(X, 0.0, 0.75) * LowerBand(s, 0.022, 0.038);
    const double b = std::max(s.below, 0.0);
    return mask * w *
           Vector3d(-0.002 * std::clamp(X, -1.0, 1.0), 0.0075,
                    0.003 * Smoothstep(0.003, 0.010, b) - 0.0044 * Smoothstep(0.006, 0.0, b));
  }
  if (is("mouthRollUpper")) {
    // The upper lip rolls in: it comes down, its edge goes back.
    const double w = Gauss1(X, 0.0, 0.7) * UpperBand(s, 0.014, 0.026);
    const double a = std::max(s.above, 0.0);
    return mask * w * Vector3d(0.0, -0.007, -0.0068 * Smoothstep(0.015, 0.0, a));
  }
  FACECAST_CHECK(false && "every lower-face channel has an expression");
  return Vector3d::Zero();
}

// Confines a field to a Gaussian patch; values below a threshold are exactly zero so that the
// region of every channel is a closed, testable set.
double Patch(const Vector3d& p, double cx, double cy, double sx, double sy) {
  if (p.z() < 0.0) return 0.0;
  double w = Gauss(p.x(), p.y(), cx, cy, sx, sy);
  return w < 1e-3 ? 0.0 : (w - 1e-3) / (1.0 - 1e-3);
}

Vector3d ExpressionDelta(int channel, const Geometry& g, const Tag& t) {
  const std::string_view name = kChannels[channel].name;
  const Vector3d& p = t.anchor;
  auto is = [&](std::string_view n) { return name == n; };
  int side = 0;
  if (name.ends_with("Left")) side = +1;
  if (name.ends_with("Right")) side = -1;
  const double sx = side;

  // Upper face.
  if (is("browInnerUp")) {
    double w = Patch(p, 0.0, 0.040, 0.016, 0.012);
    return {0.0, 0.006 * w, 0.001 * w};
  }
  if (name.starts_with("browDown")) {
    double w = Patch(p, sx * 0.028, 0.038, 0.014, 0.010) * HalfWeight(t, side);
    return {-sx * 0.002 * w, -0.005 * w, 0.0015 * w};
  }
  if (name.starts_with("browOuterUp")) {
    double w = Patch(p, sx * 0.048, 0.038, 0.013, 0.011) * HalfWeight(t, side);
    return {0.0, 0.006 * w, 0.0};
  }
  if (name.starts_with("cheekSquint")) {
    double w = Patch(p, sx * 0.036, 0.000, 0.013, 0.009) * HalfWeight(t, side);
    return {0.0, 0.004 * w, 0.002 * w};
  }
  if (is("cheekPuff")) {
    // Both cheeks, kept clear of the lip corners.
    double w = std::max(Patch(p, 0.045, g.ym + 0.012, 0.014, 0.016),
                        Patch(p, -0.045, g.ym + 0.012, 0.014, 0.016)) *
               Smoothstep(g.xc + 0.002, g.xc + 0.010, std::abs(p.x()));
    return 0.009 * w * t.normal;
  }
  return LowerFaceDelta(name, side, g, t);
}

// ---- Identity fields --------------------------------------------------------------------------

Vector3d IdentityField(int k, const Geometry& g, const Tag& t) {
  const Vector3d& p = t.base;
  const Vector3d& n = t.normal;
  double front = Smoothstep(0.2, 0.7, n.z());
  double x = t.anchor.x(), y = t.anchor.y();
  switch (k) {
    case 0:
      return {0.08 * p.x(), 0.0, 0.0};  // Width.
    case 1:
      return {0.0, 0.07 * std::min(p.y(), 0.0), 0.0};  // Lower face.
    case 2:
      return {0.0, 0.0, 0.05 * p.z()};  // Depth.
    case 3:
      return 0.35 *
             (0.018 * Gauss(x, y, 0.0, g.ym + 0.03, 0.010, 0.009) +  // Nose.
              0.006 * Gauss(x, y, 0.0, 0.010, 0.007, 0.020)) *
             front * n;
    case 4:
      return {0.12 * p.x() * Smoothstep(g.ym + 0.02, g.ym - 0.03, p.y()) * front, 0.0,
              0.0};  // Jaw.
    case 5:
      return 0.5 * 0.007 * Gauss(x, y, 0.0, g.ym - 0.040, 0.016, 0.012) * front * n;  // Chin.
    case 6:
      return 0.004 *
             (Gauss(x, y, 0.045, -0.01, 0.016, 0.016) +  // Cheeks.
              Gauss(x, y, -0.045, -0.01, 0.016, 0.016)) *
             front * n;
    case 7: {  // Lips.
      double span = LipSpan(g, x);
      double thick =
          0.0018 * span * (Gauss1(y, g.ym + 0.0055, 0.0045) + Gauss1(y, g.ym - 0.007, 0.005));
      return thick * front * n;
    }
    case 8:
      return {0.15 * x * Gauss(x, y, 0.0, g.ym, 0.03, 0.012) * front, 0.0, 0.0};  // Mouth width.
    case 9:
      return -0.003 *
             (Gauss(x, y, 0.032, 0.022, 0.013, 0.009) +  // Eye depth.
              Gauss(x, y, -0.032, 0.022, 0.013, 0.009)) *
             front * n;
    default:
      FACECAST_CHECK(false && "identity component in range");
  }
  return Vector3d::Zero();
}

// ---- Mesh -------------------------------------------------------------------------------------

struct Built {
  FaceMesh mesh;
  std::vector<Tag> tags;
};

Built BuildMesh(const FaceGeneratorOptions& o, const Geometry& g) {
  const int cols = o.columns;
  const int rows = o.rows;
  const int mouth_row = MouthRow(rows);
  const int c0 = cols / 2 - kCornerColumns;
  const int c1 = cols / 2 + kCornerColumns;
  Built b;
  auto add = [&](const Vector3d& base, const Vector3d& normal, Eigen::Vector2f uv, Tag tag) {
    tag.base = base;
    tag.normal = normal;
    if (tag.part != VertexPart::kMouthInterior) tag.anchor = base;
    b.tags.push_back(tag);
    b.mesh.uvs.push_back(uv);
    return static_cast<std::uint32_t>(b.tags.size() - 1);
  };
  auto surface = [&](double lon, double lat) {
    Vector3d e = EllipsoidPoint(lon, lat);
    Vector3d n = EllipsoidNormal(e);
    double front = Smoothstep(0.15, 0.6, n.z());
    // Relief along +Z (not the normal) keeps x and y of every point as on the ellipsoid, so the lip
    // line stays at one height and the region fields below can work in (x, y).
    return std::pair<Vector3d, Vector3d>(e + Relief(g, e.x(), e.y(), front) * Vector3d::UnitZ(), n);
  };
  // grid[i][j], i = 0..rows-1 for latitude rows 1..rows.
  std::vector<std::vector<std::uint32_t>> grid(rows, std::vector<std::uint32_t>(cols));
  std::vector<std::uint32_t> lower_copy(cols, 0);
  for (int i = 0; i < rows; ++i) {
    double lat = RowLatitude(i + 1, rows);
    for (int j = 0; j < cols; ++j) {
      double lon = ColumnLongitude(j, cols);
      auto [p, n] = surface(lon, lat);
      Eigen::Vector2f uv(static_cast<float>(j) / cols,
                         1.0f - static_cast<float>(i + 1) / (rows + 1));
      Tag tag;
      bool slit = (i + 1 == mouth_row) && j > c0 && j < c1;
      if (slit) {
        tag.part = VertexPart::kUpperLip;
        tag.side = +1;
      }
      grid[i][j] = add(p, n, uv, tag);
      if (slit) {
        tag.part = VertexPart::kLowerLip;
        tag.side = -1;
        lower_copy[j] = add(p, n, uv, tag);
      }
    }
  }
  const std::uint32_t south = add({0.0, -kAy, 0.0}, {0.0, -1.0, 0.0}, {0.5f, 1.0f}, Tag{});
  const std::uint32_t north = add({0.0, kAy, 0.0}, {0.0, 1.0, 0.0}, {0.5f, 0.0f}, Tag{});

  std::vector<std::uint32_t>& ix = b.mesh.indices;
  auto tri = [&](std::uint32_t a, std::uint32_t bb, std::uint32_t c) {
    ix.insert(ix.end(), {a, bb, c});
  };
  const int mr = mouth_row - 1;  // Grid index of the lip line.
  for (int i = 0; i + 1 < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      int jn = (j + 1) % cols;
      std::uint32_t a = grid[i][j], bq = grid[i][jn], c = grid[i + 1][jn], d = grid[i + 1][j];
      if (i + 1 == mr) {  // The band below the lip line hangs from the lower copies.
        if (j > c0 && j < c1) d = lower_copy[j];
        if (jn > c0 && jn < c1) c = lower_copy[jn];
      }
      tri(a, bq, c);
      tri(a, c, d);
    }
  }
  for (int j = 0; j < cols; ++j) {
    int jn = (j + 1) % cols;
    tri(south, grid[0][jn], grid[0][j]);
    tri(north, grid[rows - 1][j], grid[rows - 1][jn]);
  }

  // The mouth pouch: from each lip-line vertex, two rings into the mouth and a shared back wall;
  // at the corners upper and lower rings are the same vertices, so the pouch is closed.
  const double lat = RowLatitude(mouth_row, rows);
  std::vector<std::array<std::uint32_t, 4>> upper(cols), lower(cols);  // [0] lip line .. [3] back.
  for (int j = c0; j <= c1; ++j) {
    Vector3d anchor = b.tags[grid[mr][j]].base;
    Vector3d n = EllipsoidNormal(EllipsoidPoint(ColumnLongitude(j, cols), lat));
    double open = std::max(0.0, 1.0 - std::pow(anchor.x() / g.xc, 2));
    bool corner = (j == c0 || j == c1);
    Eigen::Vector2f uv = b.mesh.uvs[grid[mr][j]];
    auto inner = [&](double depth_m, double lift_m, int side, double depth01) {
      Tag tag;
      tag.part = VertexPart::kMouthInterior;
      tag.side = side;
      tag.depth = depth01;
      tag.anchor = anchor;
      Vector3d pos = anchor - depth_m * n + Vector3d(0.0, lift_m * side * open, 0.0);
      return add(pos, -n, uv, tag);
    };
    upper[j][0] = grid[mr][j];
    lower[j][0] = corner ? grid[mr][j] : lower_copy[j];
    upper[j][1] = inner(0.004, 0.003, +1, 0.25);
    lower[j][1] = corner ? upper[j][1] : inner(0.004, 0.003, -1, 0.25);
    upper[j][2] = inner(0.012, 0.006, +1, 0.6);
    lower[j][2] = corner ? upper[j][2] : inner(0.012, 0.006, -1, 0.6);
    upper[j][3] = inner(0.022, 0.0, 0, 1.0);
    lower[j][3] = upper[j][3];
  }
  for (int j = c0; j < c1; ++j) {
    for (int r = 0; r < 3; ++r) {
      tri(upper[j + 1][r], upper[j][r], upper[j][r + 1]);
      tri(upper[j + 1][r], upper[j][r + 1], upper[j + 1][r + 1]);
      if (r == 2) continue;  // The back wall row is shared: only the upper strips reach it twice.
      tri(lower[j][r], lower[j + 1][r], lower[j + 1][r + 1]);
      tri(lower[j][r], lower[j + 1][r + 1], lower[j][r + 1]);
    }
    tri(lower[j][2], lower[j + 1][2], lower[j + 1][3]);
    tri(lower[j][2], lower[j + 1][3], lower[j][3]);
  }
  // Drop triangles made degenerate by the shared corner rings.
  std::vector<std::uint32_t> kept;
  kept.reserve(ix.size());
  for (std::size_t k = 0; k < ix.size(); k += 3) {
    if (ix[k] == ix[k + 1] || ix[k + 1] == ix[k + 2] || ix[k] == ix[k + 2]) continue;
    kept.insert(kept.end(), {ix[k], ix[k + 1], ix[k + 2]});
  }
  ix = std::move(kept);

  for (const Tag& t : b.tags) b.mesh.positions.push_back(t.base.cast<float>());
  return b;
}

// The lip landmarks (order documented in face_generator.h): the vertex nearest to each target point
// among the vertices of the right part.
std::vector<std::int32_t> PickLandmarks(const Geometry& g, const std::vector<Tag>& tags) {
  struct Target {
    double x, y;
    VertexPart part;
  };
  std::vector<Target> targets;
  targets.push_back({g.xc, g.ym, VertexPart::kSkin});
  targets.push_back({-g.xc, g.ym, VertexPart::kSkin});
  for (double f : {-0.6, -0.3, 0.0, 0.3, 0.6})
    targets.push_back({f * g.xc, g.ym + 0.0085, VertexPart::kSkin});
  for (double f : {-0.6, -0.3, 0.0, 0.3, 0.6})
    targets.push_back({f * g.xc, g.ym - 0.0105, VertexPart::kSkin});
  for (double f : {-0.5, 0.0, 0.5}) targets.push_back({f * g.xc, g.ym, VertexPart::kUpperLip});
  for (double f : {-0.5, 0.0, 0.5}) targets.push_back({f * g.xc, g.ym, VertexPart::kLowerLip});
  std::vector<std::int32_t> out;
  for (const Target& t : targets) {
    int best = -1;
    double best_d = 1e9;
    for (std::size_t v = 0; v < tags.size(); ++v) {
      const Tag& tag = tags[v];
      if (tag.part != t.part || tag.base.z() < 0.0) continue;
      double d = std::hypot(tag.base.x() - t.x, tag.base.y() - t.y);
      if (d < best_d) {
        best_d = d;
        best = static_cast<int>(v);
      }
    }
    FACECAST_CHECK(best >= 0);
    out.push_back(best);
  }
  return out;
}

}  // namespace

bool FaceGeneratorOptions::IsValid(std::string* why) const {
  if (columns < 2 * kCornerColumns + 8 || columns % 2 != 0) {
    *why = "columns must be even and at least " + std::to_string(2 * kCornerColumns + 8);
    return false;
  }
  if (rows < 24) {
    *why = "rows must be at least 24";
    return false;
  }
  return true;
}

MouthGeometry GeneratedMouth(const FaceGeneratorOptions& options) {
  Geometry g = MakeGeometry(options);
  MouthGeometry m;
  m.line_y = static_cast<float>(g.ym);
  m.corner_x = static_cast<float>(g.xc);
  Vector3d e = EllipsoidPoint(0.0, RowLatitude(MouthRow(options.rows), options.rows));
  m.front_z = static_cast<float>(e.z() + Relief(g, 0.0, e.y(), 1.0));
  return m;
}

Eigen::Vector3f JawOpenDisplacement(const Eigen::Vector3f& point,
                                    const FaceGeneratorOptions& options) {
  return JawRotation(MakeGeometry(options), point.cast<double>(), kJawAngle).cast<float>();
}

FaceModel GenerateFaceModel(const FaceGeneratorOptions& options) {
  std::string why;
  FACECAST_CHECK(options.IsValid(&why));
  const Geometry g = MakeGeometry(options);
  Built built = BuildMesh(options, g);
  FaceModel model;
  model.neutral = std::move(built.mesh);
  const std::size_t n = built.tags.size();
  for (const Tag& t : built.tags) model.parts.push_back(t.part);

  for (int c = 0; c < kChannelCount; ++c) {
    model.expressions[c].resize(n);
    for (std::size_t v = 0; v < n; ++v) {
      model.expressions[c][v] = ExpressionDelta(c, g, built.tags[v]).cast<float>();
    }
    model.has_expression[c] = true;
  }

  // Identity: analytic fields, orthogonalised (modified Gram-Schmidt, in double) and ordered by
  // decreasing norm, each keeping the norm it had before orthogonalisation.
  std::vector<Eigen::VectorXd> fields(kIdentityComponentCount, Eigen::VectorXd(3 * n));
  std::vector<double> norms(kIdentityComponentCount);
  for (int k = 0; k < kIdentityComponentCount; ++k) {
    for (std::size_t v = 0; v < n; ++v)
      fields[k].segment<3>(3 * v) = IdentityField(k, g, built.tags[v]);
    norms[k] = fields[k].norm();
  }
  std::vector<int> order(kIdentityComponentCount);
  for (int k = 0; k < kIdentityComponentCount; ++k) order[k] = k;
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return norms[a] > norms[b]; });
  std::vector<Eigen::VectorXd> basis;
  for (int k : order) {
    Eigen::VectorXd f = fields[k];
    for (const Eigen::VectorXd& e : basis) f -= e.dot(f) * e;
    basis.push_back(f.normalized());
    std::vector<Vector3f> comp(n);
    for (std::size_t v = 0; v < n; ++v)
      comp[v] = (basis.back().segment<3>(3 * v) * norms[k]).cast<float>();
    model.identity.push_back(std::move(comp));
  }

  model.landmarks = PickLandmarks(g, built.tags);
  ComputeNormals(model.neutral.positions, model.neutral.indices, &model.neutral.normals);
  model.neutral.colors = VertexColors(model, SkinTone(0));
  return model;
}

FaceModel MakeAvatar(const FaceModel& generic, std::uint64_t identity, bool transfer_expressions) {
  FaceModel avatar = WithIdentity(
      generic, IdentityCoefficients(identity, static_cast<int>(generic.identity.size())));
  avatar.neutral.colors = VertexColors(generic, SkinTone(identity));
  if (transfer_expressions && identity != 0) {
    std::vector<std::vector<Eigen::Vector3f>> deltas(generic.expressions.begin(),
                                                     generic.expressions.end());
    auto transferred = TransferDeformations(generic.neutral.positions, deltas,
                                            avatar.neutral.positions, generic.neutral.indices);
    for (int c = 0; c < kChannelCount; ++c) avatar.expressions[c] = std::move(transferred[c]);
  }
  return avatar;
}

std::vector<double> IdentityCoefficients(std::uint64_t identity, int count) {
  std::vector<double> a(count, 0.0);
  if (identity == 0) return a;
  std::uint64_t state = identity * 0x9E3779B97F4A7C15ull;
  auto next = [&]() {  // SplitMix64.
    std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  };
  auto uniform = [&]() { return (static_cast<double>(next() >> 11) + 0.5) * 0x1.0p-53; };
  for (int k = 0; k < count; k += 2) {
    double r = std::sqrt(-2.0 * std::log(uniform()));
    double theta = 2.0 * kPi * uniform();
    a[k] = std::clamp(r * std::cos(theta), -2.5, 2.5);
    if (k + 1 < count) a[k + 1] = std::clamp(r * std::sin(theta), -2.5, 2.5);
  }
  return a;
}

Eigen::Vector3f SkinTone(std::uint64_t identity) {
  static constexpr float kPalette[][3] = {
      {0.80f, 0.60f, 0.50f}, {0.90f, 0.70f, 0.60f}, {0.45f, 0.30f, 0.22f},
      {0.70f, 0.50f, 0.36f}, {0.62f, 0.42f, 0.32f}, {0.95f, 0.78f, 0.68f},
  };
  const auto& c = kPalette[identity % (sizeof(kPalette) / sizeof(kPalette[0]))];
  return {c[0], c[1], c[2]};
}

std::vector<Eigen::Vector3f> VertexColors(const FaceModel& model, const Eigen::Vector3f& skin) {
  return VertexColors(model, skin, skin.cwiseProduct(Vector3f(0.85f, 0.52f, 0.55f)));
}

std::vector<Eigen::Vector3f> VertexColors(const FaceModel& model, const Eigen::Vector3f& skin,
                                          const Eigen::Vector3f& lip) {
  const Vector3f mouth(0.05f, 0.012f, 0.012f);
  const Vector3f brow = skin * 0.45f;
  const Vector3f iris(0.18f, 0.12f, 0.08f);
  const Vector3f sclera(0.85f, 0.84f, 0.80f);
  std::vector<Vector3f> colors(model.neutral.positions.size(), skin);
  MouthGeometry m = GeneratedMouth();
  for (std::size_t v = 0; v < colors.size(); ++v) {
    const Vector3f& p = model.neutral.positions[v];
    const VertexPart part = v < model.parts.size() ? model.parts[v] : VertexPart::kSkin;
    if (part == VertexPart::kMouthInterior) {
      colors[v] = mouth;
      continue;
    }
    if (p.z() < 0.0f) continue;
    // Lip red: inside the lip outline (an ellipse-ish band around the lip line).
    double span = Smoothstep(m.corner_x + 0.001, m.corner_x - 0.006, std::abs(p.x()));
    double dy = p.y() - m.line_y;
    double height = dy > 0 ? 0.0085 : 0.0105;
    double redness = span * Smoothstep(height, height * 0.6, std::abs(dy));
    if (part == VertexPart::kUpperLip || part == VertexPart::kLowerLip) redness = span;
    Vector3f c = skin + static_cast<float>(redness) * (lip - skin);
    for (float side : {-1.0f, 1.0f}) {
      float ex = p.x() - side * 0.032f, ey = p.y() - 0.021f;
      float r = std::sqrt(ex * ex + ey * ey);
      if (r < 0.0045f)
        c = iris;
      else if (r < 0.0085f && std::abs(ey) < 0.005f)
        c = sclera;
      double bw = Gauss(p.x(), p.y(), side * 0.030, 0.041, 0.016, 0.004);
      if (std::abs(p.x()) > 0.008 && bw > 0.4) c = brow;
    }
    colors[v] = c;
  }
  return colors;
}

}  // namespace facecast::capture::face
