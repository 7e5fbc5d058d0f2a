// The lips on a real head's personal model (../shared/assets-ref facecap; skipped without it):
// the model exactly as the example-rigging tests build it (personalised through the headset,
// rigged from the simulated enrolment), its landmark vertices as personalisation leaves them, the
// committed regressor's lips at TrackerOptions' 6 px. On these models the regressor's landmarks
// land 4-7 px from the true ones (the model's landmarks move unlike the person's, and the regressor
// starts from them), so least squares lets them drag the weights: facial.csv's RMSE rises over
// depth alone's, and on plain's wearing 25 the neutral reads 0.136 against 0.066. The robust
// landmark term (TrackerOptions::landmark_robust_px) keeps them at depth alone's figures.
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
  const Head h = BuildHead(file, seed);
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
  Run(h, FacialTake(), seed, regressor->get(), &v);
  for (const Variant& x : v) Print(file, x);
  const LipsScore &depth = v[0].score, &squares = v[1].score, &robust = v[2].score;
  // Measured (RMSE / correlation / neutral; depth alone -> least squares -> robust): plain 25
  // 0.0546 / 0.714 / 0.066 -> 0.0602 / 0.723 / 0.136 -> 0.0541 / 0.725 / 0.076; mit 35 0.0529 /
  // 0.668 / 0.047 -> 0.0625 / 0.682 / 0.042 -> 0.0531 / 0.671 / 0.046 (two more wearings in
  // capture/face/README.md).
  EXPECT_GT(squares.all.rmse, depth.all.rmse + 0.004) << "the harm this guards against";
  EXPECT_LT(robust.all.rmse, depth.all.rmse + 0.002);
  EXPECT_LT(robust.all.rmse, squares.all.rmse - 0.003);
  EXPECT_GT(robust.all.correlation, depth.all.correlation - 0.02);
  EXPECT_LT(robust.neutral_max, depth.neutral_max + 0.02);
  // The true rig (its own landmarks, which the regressor finds to 1-2.5 px from its starts) loses
  // nothing to it: measured 0.0266 -> 0.0266 / 0.0256 -> 0.0251.
  EXPECT_LT(v[5].score.all.rmse, v[4].score.all.rmse + 0.001);
}

TEST(LipsFitReal, FacecapPlainTheRobustTermKeepsTheLipsFromDraggingThePersonalModel) {
  CheckRobustLips("facecap_plain.glb", 25);
}
TEST(LipsFitReal, FacecapGenericMitTheRobustTermKeepsTheLipsFromDraggingThePersonalModel) {
  CheckRobustLips("facecap_head_generic_mit.glb", 35);
}

}  // namespace
}  // namespace facecast::capture::face::lipsfit
