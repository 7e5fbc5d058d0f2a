// TrackerOptions registers its fields (shared/options.h): `track`'s flags set them, lengths typed
// in millimetres land in metres, and --help's defaults are the struct's own.
#include <gtest/gtest.h>

#include "facecast/capture/face/tracker.h"
#include "facecast/shared/flags.h"

namespace facecast::capture::face {
namespace {

TEST(TrackerOptionsRegister, FlagsSetFieldsInTheirUnits) {
  TrackerOptions o;
  OptionTable table;
  o.Register(&table);
  for (auto [key, value] : {std::pair{"samples", "400"},
                            {"iterations", "5"},
                            {"depth-sigma", "2"},
                            {"robust-scale", "0"},
                            {"max-depth-gap", "6"},
                            {"landmark-sigma", "4"},
                            {"prior-sigma", "0.3"},
                            {"pose-memory", "0"},
                            {"rim-margin-mm", "3"},
                            {"lock-icp-distance", "12"},
                            {"lost-confidence", "0.5"},
                            {"correctives", "48"},
                            {"corrective-prior", "10"},
                            {"sample-normals", "exact"}})
    ASSERT_TRUE(table.Set(key, value).ok()) << key;
  EXPECT_EQ(o.max_samples, 400);
  EXPECT_EQ(o.gauss_newton_iterations, 5);
  EXPECT_DOUBLE_EQ(o.depth_sigma_m, 0.002);
  EXPECT_DOUBLE_EQ(o.robust_scale_m, 0.0);
  EXPECT_DOUBLE_EQ(o.max_depth_gap_m, 0.006);
  EXPECT_DOUBLE_EQ(o.landmark_sigma_px, 4.0);
  EXPECT_DOUBLE_EQ(o.prior_sigma, 0.3);
  EXPECT_EQ(o.pose_memory_frames, 0);
  EXPECT_DOUBLE_EQ(o.rim_margin_m, 0.003);
  EXPECT_DOUBLE_EQ(o.lock_icp_distance_m, 0.012);
  EXPECT_DOUBLE_EQ(o.lost_confidence, 0.5);
  EXPECT_EQ(o.correctives.basis_size, 48);
  EXPECT_DOUBLE_EQ(o.correctives.prior_frames, 10.0);
  EXPECT_EQ(o.sample_normals, "exact");
  std::string why;
  EXPECT_TRUE(o.IsValid(&why)) << why;
  EXPECT_FALSE(table.Set("samples", "many").ok());
  o.correctives.gain = 0.0;  // A step that never moves is refused, naming the field.
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("gain"), std::string::npos) << why;
  o.correctives.gain = 1.0;
  o.sample_normals = "curved";  // Not a normal model: refused, naming the field and the value.
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("sample_normals"), std::string::npos) << why;
  EXPECT_NE(why.find("curved"), std::string::npos) << why;
}

TEST(TrackerOptionsRegister, HelpShowsTheStructDefaults) {
  TrackerOptions o;
  FlagParser flags("track", "[options]", "");
  o.Register(&flags);
  const std::string help = flags.Help();
  const TrackerOptions d;
  for (const std::string& want : {"(default " + std::to_string(d.max_samples) + ")",
                                  "(default " + std::to_string(d.gauss_newton_iterations) + ")",
                                  std::string("--depth-sigma MM"), std::string("(default 2.5)"),
                                  std::string("(default 0.35)")})
    EXPECT_NE(help.find(want), std::string::npos) << want << "\n" << help;
}

}  // namespace
}  // namespace facecast::capture::face
