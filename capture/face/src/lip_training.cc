// Synthetic training data for the lip regressor (lip_regressor.h).
#include <random>

#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/lip_regressor.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/capture/face/tracker.h"
#include "facecast/shared/log.h"

namespace facecast::capture::face {

std::vector<LipTrainingSample> RenderLipTrainingSamples(const FaceModel& generic,
                                                        const LipDataOptions& o) {
  std::vector<LipTrainingSample> samples;
  std::mt19937_64 rng(o.first_identity * 31 + 7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> g(0.0, 1.0);
  const int jaw = *ChannelIndex("jawOpen"), close = *ChannelIndex("mouthClose");
  for (int i = 0; i < o.images; ++i) {
    const FaceModel avatar = MakeAvatar(generic, o.first_identity + static_cast<std::uint64_t>(i));
    SyntheticCameraOptions camera_options;
    camera_options.seed = o.first_identity * 7919 + static_cast<std::uint64_t>(i);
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
      samples.push_back(std::move(sample));
    }
    if ((i + 1) % 100 == 0) FACECAST_LOG_INFO("lip training data: %d/%d images", i + 1, o.images);
  }
  return samples;
}

}  // namespace facecast::capture::face
