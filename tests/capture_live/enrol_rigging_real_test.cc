// Example-based rigging from the enrolment on a real scanned ARKit head (facecap,
// FACECAST_ASSETS_REF; skipped without it): enrol's face path (enrol_rigging_measure.h) with the
// head's own targets performing the script in front of the outside camera, then a Live Link take
// through the headset tracked with the unrigged face, the rigged one and the true rig. Labelled
// slow (about 30 s of CPU; over a minute on this loaded machine).
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>

#include "enrol_rigging_measure.h"
#include "facecast/shared/arkit_curves.h"

namespace facecast::capture::live {
namespace {

namespace fs = std::filesystem;
using rigging_test::EnrolmentRig;
using rigging_test::Weights;

// A real scanned ARKit head we did not make (facecap, FACECAST_ASSETS_REF), its own targets
// performing the script in front of the outside camera; the held-out performance is a Live Link
// take (facial.csv, 10 s at 30 fps after 1 s of neutral) through the headset.
TEST(EnrolRigging, ARealHeadRiggedFromTheOutsideCamera) {
  const char* ref = std::getenv("FACECAST_ASSETS_REF");
  const fs::path base = ref ? fs::path(ref) : fs::path();
  const fs::path head = base / "gltf/facecap/facecap_plain.glb";
  const fs::path take = base / "curves/livelinkface/facial.csv";
  if (!ref || !fs::exists(head) || !fs::exists(take)) GTEST_SKIP() << head << " absent";
  auto rig = face::LoadFaceModelAny(head);
  ASSERT_TRUE(rig.ok()) << rig.message();
  auto curves = LoadArkitCurves(take);
  ASSERT_TRUE(curves.ok()) << curves.message();
  std::vector<Weights> performance(30, Weights{});
  for (int f = 0; f < 300; ++f) {
    Weights w{};
    curves->Sample(f / 30.0, &w);
    performance.push_back(w);
  }
  const EnrolmentRig m = rigging_test::MeasureEnrolmentRig(*rig, 21, performance, 23);
  ASSERT_TRUE(m.ok);
  rigging_test::Print("facecap_plain (a real head)", m);
  EXPECT_LT(m.residual_after, m.residual_before);
  EXPECT_LT(m.rigged.rmse, m.unrigged.rmse - 0.01);
  // The neutral reads higher rigged (as through the headset: capture/face/README.md), but bounded.
  EXPECT_LT(m.rigged.neutral_max, 0.2);
  // The head moved between each rest and its hold (2.19 mm here), and the holds' poses follow it
  // (0.645 mm from the renderer's; with the rest's pose held, 2.11 mm: capture/live/README.md,
  // "The rests").
  EXPECT_GT(m.rest_to_hold_mm, 1.0);
  EXPECT_LT(m.hold_pose_mm, 1.0);
}

}  // namespace
}  // namespace facecast::capture::live
