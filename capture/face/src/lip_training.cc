// Synthetic training data for the lip regressor (lip_regressor.h), and its evaluation.
#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <random>

#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/gltf_avatar.h"
#include "facecast/capture/face/head_frame.h"
#include "facecast/capture/face/landmark_transfer.h"
#include "facecast/capture/face/lip_landmarks.h"
#include "facecast/capture/face/lip_regressor.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/capture/face/tracker.h"
#include "facecast/shared/log.h"

namespace facecast::capture::face {
namespace {

// A skin albedo (linear RGB) across the Fitzpatrick range: six anchors from type I (very fair) to
// VI (deeply pigmented), interpolated at a uniform position, with a hue jitter.
Eigen::Vector3f FitzpatrickSkin(std::mt19937_64& rng) {
  static const Eigen::Vector3f kTypes[6] = {
      {0.97f, 0.80f, 0.72f}, {0.88f, 0.68f, 0.56f}, {0.76f, 0.54f, 0.40f},
      {0.58f, 0.38f, 0.26f}, {0.38f, 0.23f, 0.15f}, {0.20f, 0.12f, 0.08f},
  };
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const float t = 5.0f * u(rng);
  const int i = std::min(4, static_cast<int>(t));
  Eigen::Vector3f skin = kTypes[i] + (t - i) * (kTypes[i + 1] - kTypes[i]);
  return skin.cwiseProduct(
      Eigen::Vector3f(0.92f + 0.16f * u(rng), 0.92f + 0.16f * u(rng), 0.9f + 0.2f * u(rng)));
}

// Lip albedo for a skin: from none at all (the skin's own colour) through pale and natural to
// lipsticks (red, plum, pink, brown) and dark lips.
Eigen::Vector3f LipAlbedo(const Eigen::Vector3f& skin, std::mt19937_64& rng) {
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const float kind = u(rng);
  if (kind < 0.15f) return skin * (0.96f + 0.04f * u(rng));  // No contrast: only the shape shows.
  if (kind < 0.35f)
    return skin.cwiseProduct(Eigen::Vector3f(0.95f, 0.8f + 0.1f * u(rng), 0.82f + 0.1f * u(rng)));
  if (kind < 0.70f)
    return skin.cwiseProduct(
        Eigen::Vector3f(0.75f + 0.2f * u(rng), 0.45f + 0.2f * u(rng), 0.5f + 0.2f * u(rng)));
  if (kind < 0.80f)
    return Eigen::Vector3f(0.45f + 0.3f * u(rng), 0.03f + 0.05f * u(rng), 0.05f + 0.08f * u(rng));
  if (kind < 0.88f) {
    static const Eigen::Vector3f kLipsticks[3] = {
        {0.30f, 0.05f, 0.15f}, {0.80f, 0.30f, 0.45f}, {0.35f, 0.15f, 0.09f}};
    return kLipsticks[std::min(2, static_cast<int>(3.0f * u(rng)))] * (0.8f + 0.4f * u(rng));
  }
  return skin * (0.35f + 0.25f * u(rng));
}

// A per-pixel skin texture over the generated model's uv map (multiplies the vertex colours, about
// 0.4 mm per texel on the face): fine grain, pores, freckles and smooth blotches (redness).
cv::Mat SkinTexture(std::mt19937_64& rng) {
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  constexpr int kCols = 512, kRows = 768;
  cv::RNG cv_rng(rng());
  cv::Mat grain(kRows, kCols, CV_32F);
  cv_rng.fill(grain, cv::RNG::NORMAL, 1.0, 0.06 * u(rng));
  // Pores: a few percent of the texels, slightly darker.
  const float pores = 0.03f * u(rng), pore_depth = 0.05f + 0.1f * u(rng);
  for (int y = 0; y < kRows; ++y) {
    float* g = grain.ptr<float>(y);
    for (int x = 0; x < kCols; ++x) {
      if (cv_rng.uniform(0.0f, 1.0f) < pores) g[x] *= 1.0f - pore_depth;
    }
  }
  // Blotches: smooth, slightly red.
  cv::Mat low(12, 8, CV_32F), blotch;
  cv_rng.fill(low, cv::RNG::NORMAL, 0.0, 1.0);
  cv::resize(low, blotch, grain.size(), 0, 0, cv::INTER_CUBIC);
  const float amplitude = 0.12f * u(rng);
  cv::Mat texture(kRows, kCols, CV_32FC3);
  for (int y = 0; y < kRows; ++y) {
    const float* g = grain.ptr<float>(y);
    const float* b = blotch.ptr<float>(y);
    cv::Vec3f* t = texture.ptr<cv::Vec3f>(y);
    for (int x = 0; x < kCols; ++x) {
      const float s = amplitude * b[x];
      t[x] = g[x] * cv::Vec3f(1.0f + 0.5f * s, 1.0f - 0.5f * s, 1.0f - 0.6f * s);
    }
  }
  // Freckles: brown spots 1-3 texels (0.4-1.2 mm) across, none for most people.
  if (u(rng) < 0.3f) {
    const int count = static_cast<int>(6000.0f * u(rng));
    const float strength = 0.1f + 0.25f * u(rng);
    const cv::Scalar colour(1.0f - 0.9f * strength, 1.0f - 1.1f * strength, 1.0f - 1.4f * strength);
    for (int i = 0; i < count; ++i) {
      const cv::Point c(cv_rng.uniform(0, kCols), cv_rng.uniform(0, kRows));
      const int r = cv_rng.uniform(0, 2);
      cv::Mat roi =
          texture(cv::Rect(c.x - r, c.y - r, 2 * r + 1, 2 * r + 1) & cv::Rect(0, 0, kCols, kRows));
      cv::multiply(roi, colour, roi);
    }
  }
  return texture;
}

// A stubble shadow: below the nose, around the mouth and over the chin, not on the lips; darker
// and bluer in proportion to `strength`, speckled per vertex.
void StubbleShadow(const FaceModel& generic, const HeadFrame& frame, float strength,
                   std::mt19937_64& rng, FaceModel* avatar) {
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const Eigen::Isometry3f head_from_model = frame.model_from_head.inverse();
  auto smooth = [](float a, float b, float x) {
    const float t = std::clamp((x - a) / (b - a), 0.0f, 1.0f);
    return t * t * (3.0f - 2.0f * t);
  };
  for (std::size_t v = 0; v < avatar->neutral.colors.size(); ++v) {
    if (avatar->parts[v] != VertexPart::kSkin) continue;
    const Eigen::Vector3f h = head_from_model * generic.neutral.positions[v];
    const Eigen::Vector3f n = head_from_model.linear() * generic.neutral.normals[v];
    const float below_nose =
        smooth(frame.nose_tip_head.y() - 0.004f, frame.nose_tip_head.y() - 0.012f, h.y());
    const float side = 1.0f - smooth(0.045f, 0.065f, std::abs(h.x()));
    const float front = smooth(-0.1f, 0.3f, n.z());
    const float mask = below_nose * side * front * (0.6f + 0.4f * u(rng));
    const float s = strength * mask;
    avatar->neutral.colors[v] = avatar->neutral.colors[v].cwiseProduct(
        Eigen::Vector3f(1.0f - s, 1.0f - 0.9f * s, 1.0f - 0.7f * s));
  }
}

// Teeth: the generated mouth is a dark pouch, a real one shows teeth behind the lips. The pouch's
// first ring (4 mm behind the lip line) is coloured as teeth, shade varying per vertex, so an open
// mouth shows a light band inside the lips.
void Teeth(const FaceModel& generic, std::mt19937_64& rng, FaceModel* avatar) {
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<Eigen::Vector3f> lips;
  for (int v = 0; v < generic.neutral.vertex_count(); ++v) {
    if (generic.parts[v] == VertexPart::kUpperLip || generic.parts[v] == VertexPart::kLowerLip)
      lips.push_back(generic.neutral.positions[v]);
  }
  const Eigen::Vector3f shade = Eigen::Vector3f(0.80f, 0.76f, 0.66f) * (0.6f + 0.4f * u(rng));
  for (int v = 0; v < generic.neutral.vertex_count(); ++v) {
    if (generic.parts[v] != VertexPart::kMouthInterior) continue;
    float nearest = std::numeric_limits<float>::max();
    for (const auto& p : lips)
      nearest = std::min(nearest, (p - generic.neutral.positions[v]).squaredNorm());
    if (nearest < 0.007f * 0.007f) avatar->neutral.colors[v] = shade * (0.75f + 0.25f * u(rng));
  }
}

// A lip shape beyond the generator's identity fields (LipDataOptions::lip_shape_fraction): the
// mouth wider or narrower, each lip thicker or thinner, the lips pushed out or drawn in, a cupid's
// bow, as factors and offsets of a smooth warp around the mouth. The landmark vertices move with
// the lips they are on, so they keep their meaning (the lip line, the lip colour's edge).
struct LipShape {
  float width = 1.0f;       // Mouth width factor.
  float upper = 1.0f;       // Upper lip height factor (lip line to its outer edge).
  float lower = 1.0f;       // Lower lip height factor.
  float protrude_m = 0.0f;  // The lips forward (+) or back.
  float bow_m = 0.0f;       // Cupid's bow: the upper edge raised beside the middle, dipped at it.
};

LipShape RandomLipShape(std::mt19937_64& rng) {
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  LipShape s;
  s.width = 0.8f + 0.35f * u(rng);
  s.upper = 0.7f + 0.8f * u(rng);
  s.lower = 0.55f + 0.65f * u(rng);
  s.protrude_m = -0.002f + 0.0045f * u(rng);
  s.bow_m = 0.0012f * u(rng);
  return s;
}

// Warps `avatar`'s neutral (positions, then normals) by `shape` around its mouth; its expressions
// stay displacements of the same vertices. `frame` is the generic face's (FindHeadFrame).
void WarpLips(const HeadFrame& frame, const LipShape& shape, FaceModel* avatar) {
  const Eigen::Isometry3f head_from_model = frame.model_from_head.inverse();
  std::vector<Eigen::Vector3f> marks;
  for (std::int32_t v : avatar->landmarks)
    marks.push_back(head_from_model * avatar->neutral.positions[v]);
  const Eigen::Vector3f centre = 0.5f * (marks[0] + marks[1]);
  const float half = std::max(0.005f, 0.5f * std::abs(marks[0].x() - marks[1].x()));
  const float up = std::max(0.002f, marks[4].y() - centre.y());
  const float down = std::max(0.002f, centre.y() - marks[9].y());
  // t * exp(-(t^2 - 1) / 4): 1 at the lip's edge (t = 1), 0 at the line and far beyond it.
  auto edge = [](float t) { return t * std::exp(-0.25f * (t * t - 1.0f)); };
  for (Eigen::Vector3f& p : avatar->neutral.positions) {
    const Eigen::Vector3f h = head_from_model * p;
    const float x = (h.x() - centre.x()) / half, y = h.y() - centre.y();
    const float across = std::exp(-std::pow(x / 1.5f, 4.0f));
    const float side = y >= 0.0f ? up : down;
    Eigen::Vector3f d = Eigen::Vector3f::Zero();
    d.x() = (shape.width - 1.0f) * (h.x() - centre.x()) * std::exp(-std::pow(x / 1.8f, 4.0f)) *
            std::exp(-std::pow(y / 0.03f, 2.0f));
    d.y() = (y >= 0.0f ? shape.upper - 1.0f : 1.0f - shape.lower) * side *
            edge(std::abs(y) / side) * across;
    if (y >= 0.0f) {
      const float ax = std::abs(x);
      const float bow = std::exp(-std::pow((ax - 0.35f) / 0.2f, 2.0f)) -
                        0.6f * std::exp(-std::pow(x / 0.12f, 2.0f));
      d.y() += shape.bow_m * bow * std::exp(-std::pow((y / up - 1.0f) / 0.6f, 2.0f));
    }
    d.z() = shape.protrude_m * std::exp(-std::pow(x / 1.2f, 4.0f)) *
            std::exp(-std::pow(y / (1.5f * side), 2.0f));
    p += frame.model_from_head.linear() * d;
  }
  ComputeNormals(avatar->neutral.positions, avatar->neutral.indices, &avatar->neutral.normals);
}

// The generated person's own appearance for one image (see LipDataOptions::vary_appearance).
cv::Mat VaryAppearance(const FaceModel& generic, const HeadFrame& generic_frame,
                       std::mt19937_64& rng, FaceModel* avatar) {
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const Eigen::Vector3f skin = FitzpatrickSkin(rng);
  const Eigen::Vector3f lip = LipAlbedo(skin, rng);
  avatar->neutral.colors = VertexColors(generic, skin.cwiseMin(1.0f), lip.cwiseMin(1.0f));
  if (u(rng) < 0.25f) StubbleShadow(generic, generic_frame, 0.15f + 0.35f * u(rng), rng, avatar);
  if (u(rng) < 0.5f) Teeth(generic, rng, avatar);
  return SkinTexture(rng);
}

// A textured head's colours tinted towards a random skin tone (strength 0-1).
void TintHead(std::mt19937_64& rng, FaceModel* head) {
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const Eigen::Vector3f skin = FitzpatrickSkin(rng);
  const float a = u(rng);
  const Eigen::Vector3f tint =
      Eigen::Vector3f::Ones() +
      a * (skin / std::max(0.3f, skin.maxCoeff()) * 1.1f - Eigen::Vector3f::Ones());
  for (auto& c : head->neutral.colors) c = c.cwiseProduct(tint).cwiseMin(1.0f);
}

// Lighting and camera for one image (see LipDataOptions::vary_appearance).
void VaryCamera(std::mt19937_64& rng, SyntheticCameraOptions* o) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  o->light_variation = 0.1 + 0.7 * u(rng);
  o->image_noise = 1.0 + 5.0 * u(rng);
  if (u(rng) < 0.7) {
    const double az = (u(rng) - 0.5) * 2.0 * 70.0 * 3.14159265358979 / 180.0;
    const double el = (-30.0 + 100.0 * u(rng)) * 3.14159265358979 / 180.0;
    o->light_dir_head = Eigen::Vector3f(static_cast<float>(std::sin(az) * std::cos(el)),
                                        static_cast<float>(std::sin(el)),
                                        static_cast<float>(std::cos(az) * std::cos(el)));
  }
  o->ambient = 0.1 + 0.5 * u(rng);
  o->diffuse = 0.3 + 0.7 * u(rng);
  if (u(rng) < 0.4) {
    o->specular = 0.05 + 0.45 * u(rng);
    o->shininess = 8.0 + 72.0 * u(rng);
  }
  o->gain = std::exp(std::log(0.55) + (std::log(1.6) - std::log(0.55)) * u(rng));
  if (u(rng) < 0.5) o->blur_px = 0.3 + 0.6 * u(rng);
  o->saturation = u(rng) < 0.2 ? 0.3 * u(rng) : 0.7 + 0.3 * u(rng);
  if (u(rng) < 0.5) {
    o->hmd = true;
    o->seat_mm = 3.0;
    o->seat_deg = 3.0;
  }
}

// The landmarks' bounding box: the smallest and the largest corner.
std::pair<Eigen::Vector2f, Eigen::Vector2f> LandmarkBox(
    const std::vector<Eigen::Vector2f>& landmarks) {
  Eigen::Vector2f lo = landmarks[0], hi = landmarks[0];
  for (const auto& p : landmarks) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  return {lo, hi};
}

// A shaded, skin-coloured blob over most of the landmarks (a hand, a microphone).
void Occlude(const std::vector<Eigen::Vector2f>& landmarks, std::mt19937_64& rng, cv::Mat* bgr) {
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const auto [lo, hi] = LandmarkBox(landmarks);
  const Eigen::Vector2f centre =
      0.5f * (lo + hi) + Eigen::Vector2f(u(rng) - 0.5f, u(rng) - 0.5f) * 0.3f * (hi - lo).norm();
  const cv::Size axes(static_cast<int>(0.6f * (hi.x() - lo.x()) + 10 + 20 * u(rng)),
                      static_cast<int>(0.6f * (hi.y() - lo.y()) + 10 + 20 * u(rng)));
  const cv::Scalar colour(40 + 150 * u(rng), 60 + 150 * u(rng), 80 + 160 * u(rng));
  cv::ellipse(*bgr, cv::Point(static_cast<int>(centre.x()), static_cast<int>(centre.y())), axes,
              360.0 * u(rng), 0, 360, colour, cv::FILLED, cv::LINE_AA);
  // Some shading and noise so it is not a flat patch.
  cv::Mat noise(bgr->size(), CV_8UC3);
  cv::randn(noise, cv::Scalar::all(0), cv::Scalar::all(6));
  cv::Mat mask(bgr->size(), CV_8U, cv::Scalar(0));
  cv::ellipse(mask, cv::Point(static_cast<int>(centre.x()), static_cast<int>(centre.y())), axes, 0,
              0, 360, cv::Scalar(255), cv::FILLED);
  cv::add(*bgr, noise, *bgr, mask);
}

// Two to five parallel bars across the mouth at any angle (fingers, a pen, a microphone's grille):
// an occluder with edges, which a smooth blob does not teach the confidence about.
void OccludeWithBars(const std::vector<Eigen::Vector2f>& landmarks, std::mt19937_64& rng,
                     cv::Mat* bgr) {
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const auto [lo, hi] = LandmarkBox(landmarks);
  const Eigen::Vector2f centre =
      0.5f * (lo + hi) + Eigen::Vector2f(u(rng) - 0.5f, u(rng) - 0.5f) * 0.2f * (hi - lo).norm();
  const float angle = 3.14159265f * u(rng);
  const Eigen::Vector2f along(std::cos(angle), std::sin(angle));
  const Eigen::Vector2f across(-along.y(), along.x());
  const int bars = 2 + static_cast<int>(4.0f * u(rng)) % 4;
  const float width = 0.12f * (hi - lo).norm() * (0.6f + 0.8f * u(rng));
  const float pitch = width * (1.0f + 0.3f * u(rng));
  const float length = 1.2f * (hi - lo).norm();
  const cv::Scalar colour(40 + 150 * u(rng), 60 + 150 * u(rng), 80 + 160 * u(rng));
  const cv::Scalar dark = colour * (0.55 + 0.3 * u(rng));
  auto point = [](const Eigen::Vector2f& p) {
    return cv::Point(static_cast<int>(p.x()), static_cast<int>(p.y()));
  };
  for (int b = 0; b < bars; ++b) {
    const Eigen::Vector2f c = centre + (b - 0.5f * (bars - 1)) * pitch * across;
    const cv::Point a = point(c - 0.5f * length * along), e = point(c + 0.5f * length * along);
    // A darker rim and a lighter core: a rounded bar in the light.
    cv::line(*bgr, a, e, dark, std::max(2, static_cast<int>(width)), cv::LINE_AA);
    cv::line(*bgr, a, e, colour, std::max(1, static_cast<int>(0.6f * width)), cv::LINE_AA);
  }
}

// One image of `subject` (random lower-face weights over the channels it has, head jitter, maybe
// an occluder) and its `starts_per_image` samples.
void RenderSamples(const FaceModel& subject, const cv::Mat& texture,
                   const SyntheticCameraOptions& camera_options, const LipDataOptions& o,
                   std::mt19937_64& rng, std::vector<LipTrainingSample>* samples) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> g(0.0, 1.0);
  const int jaw = *ChannelIndex("jawOpen"), close = *ChannelIndex("mouthClose");
  SyntheticCamera camera(subject, camera_options);
  if (!texture.empty()) camera.SetTexture(texture);
  std::array<float, kChannelCount> w{};
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    const bool active = u(rng) < 0.3;
    const double value = active ? u(rng) : 0.0;
    if (subject.has_expression[c]) w[c] = static_cast<float>(value);
  }
  w[close] = std::min(w[close], w[jaw]);
  const float r = static_cast<float>(o.jitter_deg * 3.14159265358979 / 180.0);
  Eigen::Isometry3f motion = Eigen::Isometry3f::Identity();
  motion.linear() = (Eigen::AngleAxisf(static_cast<float>(r * g(rng)), Eigen::Vector3f::UnitX()) *
                     Eigen::AngleAxisf(static_cast<float>(r * g(rng)), Eigen::Vector3f::UnitY()))
                        .toRotationMatrix();
  motion.translation() =
      static_cast<float>(o.jitter_mm * 0.001) *
      Eigen::Vector3f(static_cast<float>(g(rng)), static_cast<float>(g(rng)), 0.0f);
  RgbdFrame frame;
  camera.Render(w, motion, 0.0, &frame);
  const bool occluded = u(rng) < o.occluded_fraction;
  if (occluded) {
    // Drawn only when asked for, so that the default data stay what they were.
    if (o.barred_occluder_fraction > 0.0 && u(rng) < o.barred_occluder_fraction)
      OccludeWithBars(camera.landmarks(), rng, &frame.color);
    else
      Occlude(camera.landmarks(), rng, &frame.color);
  }
  const Eigen::Isometry3f pose = camera.CameraFromModel();
  const CameraIntrinsics& k = camera.intrinsics();
  for (int s = 0; s < o.starts_per_image; ++s) {
    LipTrainingSample sample;
    sample.color = frame.color;
    sample.truth = camera.landmarks();
    std::array<float, kChannelCount> start_w = w;
    // A near start (drawn only when asked for, so the default data stay what they were): what a
    // tracker following the previous frame gives, its pose locked on the head.
    const bool near = o.near_start_fraction > 0.0 && u(rng) < o.near_start_fraction;
    const double sigma = near ? o.near_weight_noise : o.weight_noise;
    const double pixel_noise = near ? 0.5 * o.pixel_noise : o.pixel_noise;
    const Eigen::Isometry3f start_pose = near ? pose * motion : pose;
    for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
      start_w[c] = static_cast<float>(std::clamp(w[c] + sigma * g(rng), 0.0, 1.0));
    }
    for (std::int32_t v : subject.landmarks) {
      Eigen::Vector3f p = subject.neutral.positions[v];
      for (int c = kFirstLowerChannel; c < kChannelCount; ++c)
        p += start_w[c] * subject.expressions[c][v];
      p = start_pose * p;
      sample.start.emplace_back(
          static_cast<float>(k.fx * p.x() / p.z() + k.cx + pixel_noise * g(rng)),
          static_cast<float>(k.fy * p.y() / p.z() + k.cy + pixel_noise * g(rng)));
    }
    sample.verifier_only = sample.lips_hidden = occluded;
    sample.near_start = near;
    if (u(rng) < o.far_start_fraction) {
      const double angle = 6.283185307 * u(rng), offset = 8.0 + 8.0 * u(rng);
      const Eigen::Vector2f shift(static_cast<float>(offset * std::cos(angle)),
                                  static_cast<float>(offset * std::sin(angle)));
      for (auto& p : sample.start) p += shift;
      sample.verifier_only = true;
      sample.near_start = false;
    }
    samples->push_back(std::move(sample));
  }
}

}  // namespace

std::vector<LipTrainingSample> RenderLipTrainingSamples(const FaceModel& generic,
                                                        const LipDataOptions& o) {
  std::vector<LipTrainingSample> samples;
  std::mt19937_64 rng(o.first_identity * 31 + 7);
  // The generic face's head frame, for the lip warp and the stubble (about 2.6 ms each time: the
  // mesh's lip-line search); it depends on nothing drawn per image.
  const HeadFrame generic_frame = FindHeadFrame(generic);
  for (int i = 0; i < o.images; ++i) {
    FaceModel avatar = MakeAvatar(generic, o.first_identity + static_cast<std::uint64_t>(i));
    // Drawn only when asked for, so that the default data stay what they were.
    if (o.lip_shape_fraction > 0.0) {
      std::uniform_real_distribution<double> v(0.0, 1.0);
      if (v(rng) < o.lip_shape_fraction) WarpLips(generic_frame, RandomLipShape(rng), &avatar);
    }
    if (o.max_expression_scale > 1.0) {
      std::uniform_real_distribution<float> v(0.0f, 1.0f);
      const float k = 1.0f + static_cast<float>(o.max_expression_scale - 1.0) * v(rng);
      for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
        for (auto& d : avatar.expressions[c]) d *= k;
      }
    }
    SyntheticCameraOptions camera_options;
    camera_options.seed = o.first_identity * 7919 + static_cast<std::uint64_t>(i);
    cv::Mat texture;
    std::uniform_real_distribution<double> u(0.0, 1.0);
    if (o.vary_appearance && (o.varied_fraction >= 1.0 || u(rng) < o.varied_fraction)) {
      texture = VaryAppearance(generic, generic_frame, rng, &avatar);
      VaryCamera(rng, &camera_options);
    }
    RenderSamples(avatar, texture, camera_options, o, rng, &samples);
    if ((i + 1) % 100 == 0) FACECAST_LOG_INFO("lip training data: %d/%d images", i + 1, o.images);
  }
  return samples;
}

Result<LipHead> LoadLipHead(const FaceModel& generic, const std::filesystem::path& glb,
                            LipLandmarkDefinition definition) {
  Result<GltfHead> gltf = LoadGltfHead(glb);
  if (!gltf.ok()) return gltf.status();
  LipHead head;
  head.name = glb.filename().string();
  head.texture = std::move(gltf->texture);
  if (definition == LipLandmarkDefinition::kGeometry) {
    Result<LipLandmarks> found = FindLipLandmarks(gltf->model, head.texture);
    if (found.ok()) {
      head.model = std::move(gltf->model);
      head.model.landmarks = std::move(found->vertices);
      head.landmarks_from = "geometry";
      return head;
    }
    FACECAST_LOG_INFO("%s: %s; transferring the generated face's landmarks instead",
                      glb.string().c_str(), found.message().c_str());
  }
  Result<std::vector<std::int32_t>> marks = TransferLipLandmarks(generic, gltf->model);
  if (!marks.ok())
    return Status::Error(glb.string() + ": no lip landmarks for this head: " + marks.message());
  head.model = std::move(gltf->model);
  head.model.landmarks = std::move(*marks);
  head.landmarks_from = "transfer";
  return head;
}

std::vector<LipTrainingSample> RenderLipHeadSamples(const LipHead& head, const LipDataOptions& o) {
  std::vector<LipTrainingSample> samples;
  std::mt19937_64 rng(o.first_identity * 31 + 11);
  for (int i = 0; i < o.images; ++i) {
    SyntheticCameraOptions camera_options;
    camera_options.seed = o.first_identity * 7919 + static_cast<std::uint64_t>(i);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    if (o.vary_appearance && (o.varied_fraction >= 1.0 || u(rng) < o.varied_fraction)) {
      FaceModel tinted = head.model;
      TintHead(rng, &tinted);
      VaryCamera(rng, &camera_options);
      RenderSamples(tinted, head.texture, camera_options, o, rng, &samples);
    } else {
      // As `render --avatar` shows it: through the headset, seated differently every time.
      camera_options.hmd = true;
      camera_options.seat_mm = 3.0;
      camera_options.seat_deg = 3.0;
      RenderSamples(head.model, head.texture, camera_options, o, rng, &samples);
    }
  }
  return samples;
}

double RocAuc(const std::vector<double>& positives, const std::vector<double>& negatives) {
  if (positives.empty() || negatives.empty()) return std::numeric_limits<double>::quiet_NaN();
  // Mann-Whitney U from the ranks of the pooled scores (ties share their mean rank).
  std::vector<std::pair<double, bool>> all;
  all.reserve(positives.size() + negatives.size());
  for (double p : positives) all.emplace_back(p, true);
  for (double n : negatives) all.emplace_back(n, false);
  std::sort(all.begin(), all.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  double rank_sum = 0.0;
  for (std::size_t i = 0; i < all.size();) {
    std::size_t j = i;
    while (j < all.size() && all[j].first == all[i].first) ++j;
    const double mean_rank = 0.5 * static_cast<double>(i + 1 + j);  // Ranks i+1 .. j.
    for (std::size_t k = i; k < j; ++k) rank_sum += all[k].second ? mean_rank : 0.0;
    i = j;
  }
  const double np = static_cast<double>(positives.size());
  const double nn = static_cast<double>(negatives.size());
  return (rank_sum - np * (np + 1.0) / 2.0) / (np * nn);
}

double HeldOffsetPx(const std::vector<std::vector<Eigen::Vector2f>>& residuals) {
  if (residuals.size() < 2) return 0.0;
  const std::size_t l = residuals[0].size();
  if (l == 0) return 0.0;
  std::vector<Eigen::Vector2d> mean[2] = {std::vector<Eigen::Vector2d>(l, Eigen::Vector2d::Zero()),
                                          std::vector<Eigen::Vector2d>(l, Eigen::Vector2d::Zero())};
  double count[2] = {0.0, 0.0};
  for (std::size_t i = 0; i < residuals.size(); ++i) {
    FACECAST_CHECK(residuals[i].size() == l);
    for (std::size_t k = 0; k < l; ++k) mean[i % 2][k] += residuals[i][k].cast<double>();
    ++count[i % 2];
  }
  double dot = 0.0;
  for (std::size_t k = 0; k < l; ++k) dot += (mean[0][k] / count[0]).dot(mean[1][k] / count[1]);
  return std::sqrt(std::max(0.0, dot / static_cast<double>(l)));
}

LipEvaluation EvaluateLipRegressor(LipRegressor& regressor,
                                   const std::vector<LipTrainingSample>& samples,
                                   double good_fit_px) {
  LipEvaluation e;
  e.good_fit_px = good_fit_px;
  std::vector<Eigen::Vector2f> out;
  std::vector<double> errors, good, bad, visible, hidden;
  std::vector<Eigen::Vector2d> signed_error;
  std::vector<std::vector<Eigen::Vector2f>> residuals;  // Per visible sample: result - truth.
  int found = 0, hidden_found = 0;
  double found_sum = 0.0;
  for (const auto& s : samples) {
    // A start as a tracker gives it goes through the near cascade, as FindLips sends it.
    const double c = regressor.Predict(s.color, s.start, &out,
                                       s.near_start ? LipStart::kTracked : LipStart::kUnknown);
    const bool is_found = c >= kMinLipConfidence;
    if (s.lips_hidden) {
      hidden.push_back(c);
      hidden_found += is_found ? 1 : 0;
      continue;
    }
    const double error = MeanLandmarkError(out, s.truth);
    errors.push_back(error);
    residuals.emplace_back(out.size());
    for (std::size_t k = 0; k < out.size(); ++k) residuals.back()[k] = out[k] - s.truth[k];
    signed_error.resize(out.size(), Eigen::Vector2d::Zero());
    for (std::size_t k = 0; k < out.size(); ++k)
      signed_error[k] += (out[k] - s.truth[k]).cast<double>();
    visible.push_back(c);
    (error <= good_fit_px ? good : bad).push_back(c);
    e.start_px += MeanLandmarkError(s.start, s.truth);
    e.confidence += c;
    if (is_found) {
      ++found;
      found_sum += error;
    }
  }
  e.samples = static_cast<int>(errors.size());
  e.hidden = static_cast<int>(hidden.size());
  if (e.samples > 0) {
    for (double x : errors) e.mean_px += x;
    e.mean_px /= e.samples;
    e.start_px /= e.samples;
    e.confidence /= e.samples;
    e.found = static_cast<double>(found) / e.samples;
    e.found_mean_px = found > 0 ? found_sum / found : 0.0;
    std::vector<double> sorted = errors;
    std::sort(sorted.begin(), sorted.end());
    // Nearest-rank 90th percentile.
    const std::size_t rank = static_cast<std::size_t>(std::ceil(0.9 * sorted.size()));
    e.p90_px = sorted[std::max<std::size_t>(rank, 1) - 1];
    for (auto& d : signed_error) d /= e.samples;
    e.bias_px = HeldOffsetPx(residuals);
    for (const auto& r : residuals) {
      for (std::size_t k = 0; k < r.size(); ++k)
        e.debiased_px += (r[k].cast<double>() - signed_error[k]).norm() / (r.size() * e.samples);
    }
  }
  if (e.hidden > 0) e.hidden_found = static_cast<double>(hidden_found) / e.hidden;
  e.fit_auc = RocAuc(good, bad);
  e.hidden_auc = RocAuc(visible, hidden);
  return e;
}

}  // namespace facecast::capture::face
