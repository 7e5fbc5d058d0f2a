// The lips on a real head's personal model (../shared/assets-ref facecap; skipped without it):
// the model exactly as the example-rigging tests build it (personalised through the headset, b0's
// lip line where the regressor finds the lips, rigged from the simulated enrolment), its landmark
// vertices as personalisation leaves them, the
// committed regressor's lips at TrackerOptions' 6 px, least squares (the default) and the robust
// landmark term (TrackerOptions::landmark_robust_px): neither may make the model track worse than
// depth alone, the true rig with its own landmarks loses nothing, and depth alone does not depend
// on which vertices are the landmarks.
#include <gtest/gtest.h>

#include "lips_fit_measure.h"

namespace facecast::capture::face::lipsfit {
namespace {

void CheckRobustLips(const char* file, std::uint64_t seed) {
  if (!rigging_test::HaveAssets(file, "facial.csv"))
    GTEST_SKIP() << "FACECAST_ASSETS_REF or " << file << " absent";
  const fs::path sdm = fs::path(FACECAST_TEST_SOURCE_DIR) / "assets/face/facecast_lips.sdm";
  Result<std::unique_ptr<LipRegressor>> regressor = LipRegressor::Load(sdm);
  ASSERT_TRUE(regressor.ok()) << regressor.message();
  const Head h = BuildHead(file, seed, /*personal_model=*/true, /*lip_line=*/true);
  ASSERT_TRUE(h.ok);
  PersonalFace truth;
  truth.model = h.rig;
  truth.model.landmarks = h.truth_vertices;
  truth.camera_from_model = NominalCameraFromModel(h.rig);
  std::vector<Variant> v;
  for (const PersonalFace* face : std::vector<const PersonalFace*>{&h.refined, &truth}) {
    for (int lips = 0; lips < 3; ++lips) {
      Variant x;
      x.model = &face->model;
      x.camera_from_model = face->camera_from_model;
      x.lips = lips == 0 ? Variant::Lips::kNone : Variant::Lips::kRegressor;
      x.options.landmark_robust_px = lips == 2 ? 4.0 : 0.0;
      x.name = std::string(face == &truth ? "true rig" : "personal") + (lips == 0 ? " depth alone"
                                                                        : lips == 1
                                                                            ? " lips, least squares"
                                                                            : " lips, robust 4 px");
      v.push_back(x);
    }
  }
  // The landmark vertices re-picked where the regressor finds the lips in the personalisation
  // frames (AdaptLandmarks, what `personalize` does): depth alone must not see the difference.
  PersonalFace adapted = h.refined;
  const LandmarkAdaptation repicked = AdaptLandmarks(**regressor, h.neutral_frames, h.k, &adapted);
  Variant depth_adapted = v[0];
  depth_adapted.model = &adapted.model;
  depth_adapted.name = "personal depth alone, adapted";
  v.push_back(depth_adapted);
  // Where the model's landmarks are at rest against the head's own (personalisation's wearing).
  auto rest_px = [&](const PersonalFace& face) {
    double sum = 0.0;
    const std::vector<Eigen::Vector2f> o = OracleOffsets(h, face);
    for (const Eigen::Vector2f& e : o) sum += e.norm() / o.size();
    return sum;
  };
  std::printf(
      "%s: the landmarks at rest %.2f px from the head's own as personalised, %.2f rigged\n", file,
      rest_px(h.personal), rest_px(h.refined));
  Run(h, FacialTake(), seed, regressor->get(), &v);
  for (const Variant& x : v) Print(file, x);
  const LipsScore &depth = v[0].score, &squares = v[1].score, &robust = v[2].score;
  // Measured (RMSE / correlation / neutral; depth alone -> least squares -> robust), plain 25 /
  // mit 35, b0's lip line from the lips: 0.0481 / 0.867 / 0.024 -> 0.0472 / 0.875 / 0.023 ->
  // 0.0472 / 0.870 / 0.024; 0.0376 / 0.923 / 0.037 -> 0.0375 / 0.918 / 0.037 -> 0.0375 / 0.919 /
  // 0.037; the lips land 3.70 / 6.92 px from the true landmarks (bias 2.98 / 5.46 per coordinate;
  // the landmarks at rest 3.03 / 6.68 px off as personalised). b0 to depth alone (merged main
  // before): 0.0441 / 0.877 / 0.039 -> 0.0449 / 0.880 / 0.036 -> 0.0447 / 0.879 / 0.038; 0.0342 /
  // 0.900 / 0.035 -> 0.0350 / 0.907 / 0.027 -> 0.0348 / 0.903 / 0.028, the lips 7.02 / 8.66 px off
  // (bias 5.13 / 6.66). Earlier: 0.0387 / 0.885 / 0.032 -> 0.0397 / 0.886 / 0.031 -> 0.0394 / 0.890
  // / 0.033; 0.0355 / 0.891 / 0.031 -> 0.0365 / 0.903 / 0.025 -> 0.0366 / 0.903 / 0.025 (with the
  // lips' motion centroid as the rigs' head-frame origin, before: 0.0465 / 0.893 / 0.026 -> 0.0468
  // / 0.892 / 0.030 -> 0.0468 / 0.886 / 0.027; 0.0501 / 0.903 / 0.034 -> 0.0508 / 0.905 / 0.034 ->
  // 0.0506 / 0.904 / 0.034). The lips land 7-10 px from the true landmarks on the personal model
  // (mostly a held bias; 3.7-6.9 px with the lip line), yet neither term drags it any more: before
  // the examples' poses were locked on their rests and the regressor had its near cascade, least
  // squares cost plain 25 RMSE 0.0546 -> 0.0602 and its neutral 0.066 -> 0.136, which the robust
  // term kept at 0.0541 / 0.076 (capture/face/README.md, "What the lips could add"). So both are
  // held to the same bound against depth alone: the production path (least squares, the default)
  // must not make a real person's personal model worse.
  for (const LipsScore* lips : {&squares, &robust}) {
    EXPECT_LT(lips->all.rmse, depth.all.rmse + 0.002);
    EXPECT_GT(lips->all.correlation, depth.all.correlation - 0.02);
    EXPECT_LT(lips->neutral_max, depth.neutral_max + 0.02);
  }
  // The true rig (its own landmarks, which the regressor finds to 1-2.5 px from its starts) loses
  // nothing to the robust term: RMSE with least squares -> robust, measured 0.0275 -> 0.0276 /
  // 0.0251 -> 0.0254 (0.0265 -> 0.0265 / 0.0250 -> 0.0255 before the origin moved).
  EXPECT_LT(v[5].score.all.rmse, v[4].score.all.rmse + 0.001);
  // Depth alone is the same, frame by frame, whichever vertices are the landmarks (the head
  // frame's origin is the mouth's corners in the mesh, not the landmark corners: before, mit 15
  // read correlation 0.876 as personalised and 0.883 adapted, and the neutral 0.031 / 0.017).
  std::printf("%s: AdaptLandmarks moved %d of 18 landmark vertices\n", file, repicked.moved);
  EXPECT_GT(repicked.moved, 0);
  EXPECT_TRUE(v[6].still == v[0].still) << "the neutral";
  EXPECT_TRUE(v[6].moving == v[0].moving) << "the take";
}

TEST(LipsFitReal, FacecapPlainTheLipsDoNotDragThePersonalModel) {
  CheckRobustLips("facecap_plain.glb", 25);
}
TEST(LipsFitReal, FacecapGenericMitTheLipsDoNotDragThePersonalModel) {
  CheckRobustLips("facecap_head_generic_mit.glb", 35);
}

}  // namespace
}  // namespace facecast::capture::face::lipsfit
