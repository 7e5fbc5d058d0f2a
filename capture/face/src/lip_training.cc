// Synthetic training data for the lip regressor (lip_regressor.h).
#include <opencv2/imgproc.hpp>
#include <random>

#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/lip_regressor.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/capture/face/tracker.h"
#include "facecast/shared/log.h"

namespace facecast::capture::face {
namespace {

// A per-image appearance (see LipDataOptions::vary_appearance): skin, lips, texture.
void VaryAppearance(const FaceModel& generic, std::mt19937_64& rng, FaceModel* avatar) {
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const Eigen::Vector3f dark(0.22f, 0.13f, 0.09f), light(0.97f, 0.82f, 0.72f);
  Eigen::Vector3f skin = dark + u(rng) * (light - dark);
  skin = skin.cwiseProduct(
      Eigen::Vector3f(0.92f + 0.16f * u(rng), 0.92f + 0.16f * u(rng), 0.9f + 0.2f * u(rng)));
  // Lip albedo relative to the skin: pale (near skin) ... natural ... red lipstick ... dark.
  Eigen::Vector3f lip;
  const float kind = u(rng);
  if (kind < 0.25f) {
    lip = skin.cwiseProduct(Eigen::Vector3f(0.95f, 0.8f + 0.1f * u(rng), 0.82f + 0.1f * u(rng)));
  } else if (kind < 0.65f) {
    lip = skin.cwiseProduct(
        Eigen::Vector3f(0.75f + 0.2f * u(rng), 0.45f + 0.2f * u(rng), 0.5f + 0.2f * u(rng)));
  } else if (kind < 0.85f) {
    lip = Eigen::Vector3f(0.45f + 0.3f * u(rng), 0.03f + 0.05f * u(rng), 0.05f + 0.08f * u(rng));
  } else {
    lip = skin * (0.35f + 0.25f * u(rng));
  }
  avatar->neutral.colors = VertexColors(generic, skin.cwiseMin(1.0f), lip.cwiseMin(1.0f));
  // Texture: smooth multiplicative blotches (a few random plane waves) and freckles.
  const float amplitude = 0.15f * u(rng);
  const float freckles = 0.02f * u(rng);
  Eigen::Vector3f waves[4];
  float phase[4];
  for (int i = 0; i < 4; ++i) {
    waves[i] = Eigen::Vector3f(u(rng) - 0.5f, u(rng) - 0.5f, u(rng) - 0.5f).normalized() *
               (100.0f + 500.0f * u(rng));  // Radians per metre: 1-6 cm blotches.
    phase[i] = 6.2831853f * u(rng);
  }
  for (std::size_t v = 0; v < avatar->neutral.colors.size(); ++v) {
    if (avatar->parts[v] == VertexPart::kMouthInterior) continue;
    const Eigen::Vector3f& p = generic.neutral.positions[v];
    float t = 0.0f;
    for (int i = 0; i < 4; ++i) t += std::sin(waves[i].dot(p) + phase[i]) * 0.25f;
    float gain = 1.0f + amplitude * t;
    if (u(rng) < freckles) gain *= 0.6f;
    avatar->neutral.colors[v] = (avatar->neutral.colors[v] * gain).cwiseMin(1.0f);
  }
}

// A shaded, skin-coloured blob over most of the landmarks (a hand, a microphone).
void Occlude(const std::vector<Eigen::Vector2f>& landmarks, std::mt19937_64& rng, cv::Mat* bgr) {
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  Eigen::Vector2f lo = landmarks[0], hi = landmarks[0];
  for (const auto& p : landmarks) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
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

}  // namespace

std::vector<LipTrainingSample> RenderLipTrainingSamples(const FaceModel& generic,
                                                        const LipDataOptions& o) {
  std::vector<LipTrainingSample> samples;
  std::mt19937_64 rng(o.first_identity * 31 + 7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> g(0.0, 1.0);
  const int jaw = *ChannelIndex("jawOpen"), close = *ChannelIndex("mouthClose");
  for (int i = 0; i < o.images; ++i) {
    FaceModel avatar = MakeAvatar(generic, o.first_identity + static_cast<std::uint64_t>(i));
    SyntheticCameraOptions camera_options;
    camera_options.seed = o.first_identity * 7919 + static_cast<std::uint64_t>(i);
    if (o.vary_appearance) {
      VaryAppearance(generic, rng, &avatar);
      camera_options.light_variation = 0.1 + 0.7 * u(rng);
      camera_options.image_noise = 1.0 + 4.0 * u(rng);
    }
    SyntheticCamera camera(avatar, camera_options);
    std::array<float, kChannelCount> w{};
    for (int c = kFirstLowerChannel; c < kChannelCount; ++c)
      w[c] = u(rng) < 0.3 ? static_cast<float>(u(rng)) : 0.0f;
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
    if (occluded) Occlude(camera.landmarks(), rng, &frame.color);
    const Eigen::Isometry3f pose = camera.CameraFromModel();
    const CameraIntrinsics& k = camera.intrinsics();
    for (int s = 0; s < o.starts_per_image; ++s) {
      LipTrainingSample sample;
      sample.color = frame.color;
      sample.truth = camera.landmarks();
      std::array<float, kChannelCount> start_w = w;
      for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
        start_w[c] = static_cast<float>(std::clamp(w[c] + o.weight_noise * g(rng), 0.0, 1.0));
      }
      for (std::int32_t v : avatar.landmarks) {
        Eigen::Vector3f p = avatar.neutral.positions[v];
        for (int c = kFirstLowerChannel; c < kChannelCount; ++c)
          p += start_w[c] * avatar.expressions[c][v];
        p = pose * p;
        sample.start.emplace_back(
            static_cast<float>(k.fx * p.x() / p.z() + k.cx + o.pixel_noise * g(rng)),
            static_cast<float>(k.fy * p.y() / p.z() + k.cy + o.pixel_noise * g(rng)));
      }
      sample.verifier_only = sample.lips_hidden = occluded;
      if (u(rng) < o.far_start_fraction) {
        const double angle = 6.283185307 * u(rng), offset = 8.0 + 8.0 * u(rng);
        const Eigen::Vector2f shift(static_cast<float>(offset * std::cos(angle)),
                                    static_cast<float>(offset * std::sin(angle)));
        for (auto& p : sample.start) p += shift;
        sample.verifier_only = true;
      }
      samples.push_back(std::move(sample));
    }
    if ((i + 1) % 100 == 0) FACECAST_LOG_INFO("lip training data: %d/%d images", i + 1, o.images);
  }
  return samples;
}

}  // namespace facecast::capture::face
