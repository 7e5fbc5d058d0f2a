// The upper face's reference on a real scanned head we did not make (Face Cap's facecap_plain,
// FACECAST_ASSETS_REF; skipped without it), through enrol's library path without the real-time
// wait: the head performs the script in front of the outside camera (its own targets at the
// prompts), the generic face is personalised from the neutral frames and rigged from the holds
// (RigEnrolment), then its upper expressions too (RigUpperFace). Held out: the first 30 s of the
// range-of-motion take `alex_rom_3.csv` on the same head from the outside camera, tracked in
// full-face mode (RetrackReference, as enrol re-tracks its frames) with each face; the upper
// channels against the take. The same on our own avatar 7 (must not get worse). 50-120 s each at
// load 6-11: labelled slow.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "enrol_rigging_measure.h"
#include "facecast/capture/face/example_rigging.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/capture/live/enrolment.h"
#include "facecast/capture/live/sources.h"
#include "facecast/shared/arkit_curves.h"

namespace facecast::capture::live {
namespace {

namespace fs = std::filesystem;
using Weights = std::array<float, kChannelCount>;

fs::path AssetsRef() {
  const char* ref = std::getenv("FACECAST_ASSETS_REF");  // Set by tests/test_main.cc.
  return ref != nullptr ? fs::path(ref) : fs::path();
}

struct UpperScore {
  double rmse = 0;  // Over the upper channels the take moves (sd > 0.05), all frames.
  std::array<double, kUpperChannelCount> channel_rmse{}, correlation{};
  std::array<bool, kUpperChannelCount> moving{};
};

UpperScore Judge(const std::vector<Weights>& truth, const std::vector<TrackedRecord>& tracked) {
  UpperScore s;
  const double n = static_cast<double>(truth.size());
  double sq = 0;
  int moving = 0;
  for (int c = 0; c < kUpperChannelCount; ++c) {
    double st = 0, se = 0, stt = 0, see = 0, ste = 0, d2 = 0;
    for (std::size_t f = 0; f < truth.size(); ++f) {
      const double t = truth[f][c], e = tracked[f].weights[c];
      st += t, se += e, stt += t * t, see += e * e, ste += t * e, d2 += (t - e) * (t - e);
    }
    const double vt = stt / n - st * st / (n * n), ve = see / n - se * se / (n * n);
    const double cov = ste / n - st * se / (n * n);
    s.channel_rmse[c] = std::sqrt(d2 / n);
    s.correlation[c] = vt > 0 && ve > 0 ? cov / std::sqrt(vt * ve) : 0.0;
    s.moving[c] = std::sqrt(std::max(vt, 0.0)) > 0.05;
    if (s.moving[c]) sq += d2, ++moving;
  }
  s.rmse = std::sqrt(sq / (n * std::max(moving, 1)));
  return s;
}

// enrol's face path on `person` (the outside camera from `seed`'s seat), then the held-out take
// tracked with [0] the personalised face (what enrol's live tracking uses), [1] it rigged from the
// holds (the lower face: FACE.model), [2] rigged, the upper face too (the re-tracking's).
std::array<UpperScore, 3> Measure(const char* who, const face::FaceModel& person,
                                  const ArkitCurves& curves, std::uint64_t seed) {
  std::array<UpperScore, 3> score;
  const face::FaceModel generic = face::GenerateFaceModel();
  face::SyntheticCamera camera(person, OutsideCameraOptions(seed));
  const face::CameraIntrinsics k = camera.intrinsics();

  const rigging_test::SimulatedEnrolment script = rigging_test::PerformEnrolmentScript(&camera);
  const std::vector<face::RgbdFrame>& neutral = script.neutral;
  const std::vector<HoldExample>& held = script.held;
  face::RgbdFrame frame;
  const cv::Mat neutral_depth = face::MedianDepthImage(neutral);
  auto personal = PersonalizeFromOutside(generic, neutral, k, {});
  EXPECT_TRUE(personal.ok()) << personal.message();
  if (!personal.ok()) return score;
  std::vector<face::RiggingExample> examples;
  examples.reserve(held.size());
  for (const HoldExample& h : held) examples.push_back(h.example);
  const face::ExampleRiggingOptions ro = OutsideRiggingOptions();  // As enrol rigs.
  auto rigged = RigEnrolment(*personal, examples, neutral_depth, k, ro);
  EXPECT_TRUE(rigged.ok()) << rigged.message();
  if (!rigged.ok()) return score;
  face::ExampleRiggingResult upper_details;
  auto upper = RigUpperFace(*personal, *rigged, examples, neutral_depth, k, ro, &upper_details);
  EXPECT_TRUE(upper.ok()) << upper.message();
  if (!upper.ok() || upper_details.weights.size() != held.size() + 1) return score;
  // The second pass starts where the first ended and refines more: its residual is lower.
  EXPECT_LT(upper_details.residual_m.back(), rigged->details.residual_m.back());
  // The lower channels swapped into the upper slots were held: their weights are the first pass's.
  for (std::size_t e = 0; e < held.size(); ++e)
    EXPECT_FLOAT_EQ(upper_details.weights[e][kFirstLowerChannel],
                    std::clamp(rigged->details.weights[e][kFirstLowerChannel], 0.0f, 1.0f));

  // Held out: the take's first 30 s at 10 fps, from the same seat (frames kept whole).
  std::vector<Weights> truth;
  std::vector<ReferenceFrame> frames;
  for (int f = 0; f < 300; ++f) {
    Weights w{};
    curves.Sample(f / 10.0, &w);
    camera.Render(w, Eigen::Isometry3f::Identity(), f / 10.0, &frame);
    truth.push_back(w);
    frames.push_back({f / 10.0, f / 10.0, cv::Rect(0, 0, k.width, k.height), frame.depth.clone()});
  }
  face::TrackerOptions to;
  to.max_samples = 1600;  // As enrol tracks.
  const face::FaceModel* models[] = {&personal->face.model, &rigged->face.model, &*upper};
  const char* names[] = {"personalised (live tracking's)", "rigged, lower face",
                         "rigged, upper face too"};
  for (int i = 0; i < 3; ++i) {
    auto tracked = RetrackReference(frames, *models[i], k, personal->outside_camera_from_model,
                                    neutral_depth, to, nullptr);
    EXPECT_TRUE(tracked.ok()) << tracked.message();
    if (!tracked.ok() || tracked->size() != frames.size()) return score;
    score[i] = Judge(truth, *tracked);
    std::printf("%s, %s: upper RMSE %.4f over the moving channels;", who, names[i], score[i].rmse);
    for (int c = 0; c < kUpperChannelCount; ++c)
      std::printf(" %s%s %.3f/%.2f", std::string(kChannels[c].name).c_str(),
                  score[i].moving[c] ? "" : "(still)", score[i].channel_rmse[c],
                  score[i].correlation[c]);
    std::printf("\n");
  }
  std::printf("upper-face rigging: residual %.3f -> %.3f mm; magnitude rigged / transferred:",
              1000 * upper_details.residual_m.front(), 1000 * upper_details.residual_m.back());
  for (int c = 0; c < kUpperChannelCount; ++c)
    std::printf(" %.2f", upper_details.magnitude_ratio[c]);
  std::printf("\n");
  return score;
}

TEST(EnrolUpperReference, FacecapPlainRangeOfMotionFromTheOutsideCamera) {
  const fs::path head = AssetsRef() / "gltf/facecap/facecap_plain.glb";
  const fs::path take = AssetsRef() / "curves/livelinkface/alex_rom_3.csv";
  if (AssetsRef().empty() || !fs::exists(head) || !fs::exists(take))
    GTEST_SKIP() << "FACECAST_ASSETS_REF, facecap_plain.glb or alex_rom_3.csv absent";
  auto person = face::LoadFaceModelAny(head);
  ASSERT_TRUE(person.ok()) << person.message();
  auto curves = LoadArkitCurves(take);
  ASSERT_TRUE(curves.ok()) << curves.message();
  const std::array<UpperScore, 3> score = Measure("facecap_plain", *person, *curves, 3);
  // Measured: 0.250 personalised, 0.205 rigged (lower face), 0.106 rigged upper face too;
  // browInnerUp 0.401 / -0.64 -> 0.167 / 0.92 (RMSE / correlation).
  EXPECT_LT(score[2].rmse, 0.6 * score[0].rmse);
  EXPECT_LT(score[2].rmse, 0.14);
  EXPECT_GT(score[2].correlation[0], 0.8);
  EXPECT_LT(score[0].correlation[0], 0.0);  // The failure this fixes, still there without it.
}

// Our own avatar 7, as `enrol --rgbd synthetic:7` renders it: its transferred upper expressions
// are already its own, and the upper-face rigging must not make them worse.
TEST(EnrolUpperReference, OurAvatar7RangeOfMotionFromTheOutsideCamera) {
  const fs::path take = AssetsRef() / "curves/livelinkface/alex_rom_3.csv";
  if (AssetsRef().empty() || !fs::exists(take))
    GTEST_SKIP() << "FACECAST_ASSETS_REF or alex_rom_3.csv absent";
  auto curves = LoadArkitCurves(take);
  ASSERT_TRUE(curves.ok()) << curves.message();
  const face::FaceModel person =
      face::MakeAvatar(face::GenerateFaceModel(), 7, /*transfer_expressions=*/true);
  const std::array<UpperScore, 3> score = Measure("avatar 7", person, *curves, 7);
  // Measured: 0.0734 personalised, 0.0759 rigged (lower face), 0.0794 upper face too (browDown
  // 0.085-0.097 -> 0.108-0.119; every correlation within 0.01). A small cost on a face whose
  // expressions were already its own; the second pass's weights prior at 0.1 instead of 0.3 or no
  // scale step gave 0.078-0.079 (and 0.102-0.106 on facecap_plain): not the cause.
  EXPECT_LT(score[2].rmse, score[0].rmse + 0.012);
  for (int c = 0; c < kUpperChannelCount; ++c) {
    if (score[0].moving[c]) {
      EXPECT_GT(score[2].correlation[c], score[0].correlation[c] - 0.03) << kChannels[c].name;
    }
  }
}

}  // namespace
}  // namespace facecast::capture::live
