#include "facecast/shared/arkit_curves.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>

namespace facecast {
namespace {

const int kJaw = *ChannelIndex("jawOpen");
const int kBrowL = *ChannelIndex("browDownLeft");

TEST(ArkitCurves, ReadsLiveLinkFaceWithTrackingLostRows) {
  const char* text =
      "Timecode,BlendShapeCount,JawOpen,BrowDownLeft,EyeBlinkLeft,HeadYaw\n"
      "10:00:00:00.000,61,0.2,0.1,0.9,0.0\n"
      "10:00:00:02.000,61,0.4,0.3,0.9,0.0\n"
      "10:00:00:04.000,0\n"
      "10:00:01:00.000,61,1.5,-0.2,0.0,0.0\n";
  CsvTable::Options options;
  options.allow_short_rows = true;
  auto table = CsvTable::Parse(text, "llf.csv", options);
  ASSERT_TRUE(table.ok()) << table.message();
  auto curves = ParseArkitCurves(*table);
  ASSERT_TRUE(curves.ok()) << curves.message();
  ASSERT_EQ(curves->time_s.size(), 4u);
  EXPECT_NEAR(curves->time_s[1], 2.0 / 60.0, 1e-9);
  EXPECT_NEAR(curves->time_s[3], 1.0, 1e-9);
  EXPECT_EQ(curves->tracked, (std::vector<std::uint8_t>{1, 1, 0, 1}));
  EXPECT_FLOAT_EQ(curves->weights[2][kJaw], 0.4f) << "a lost row holds the last tracked weights";
  EXPECT_FLOAT_EQ(curves->weights[3][kJaw], 1.0f) << "clamped to [0,1]";
  EXPECT_FLOAT_EQ(curves->weights[3][kBrowL], 0.0f);
  EXPECT_TRUE(curves->present[kJaw]);
  EXPECT_FALSE(curves->present[*ChannelIndex("cheekPuff")]);

  ChannelWeights w{};
  curves->Sample(1.0 / 60.0, &w);  // Halfway between rows 0 and 1.
  EXPECT_NEAR(w[kJaw], 0.3f, 1e-6);
  curves->Sample(-1.0, &w);
  EXPECT_FLOAT_EQ(w[kJaw], 0.2f);
  curves->Sample(99.0, &w);
  EXPECT_FLOAT_EQ(w[kJaw], 1.0f);
}

TEST(ArkitCurves, ReadsTimeNamesCsvAndRejectsBadInput) {
  auto table =
      CsvTable::Parse("time,jawOpen,browDown_L,tongueOut\n5,0.5,0.25,1\n5.5,0,1,0\n", "fc");
  ASSERT_TRUE(table.ok());
  auto curves = ParseArkitCurves(*table);
  ASSERT_TRUE(curves.ok()) << curves.message();
  EXPECT_DOUBLE_EQ(curves->time_s[1], 0.5);
  EXPECT_FLOAT_EQ(curves->weights[0][kBrowL], 0.25f);

  auto no_time = ParseArkitCurves(*CsvTable::Parse("when,jawOpen\n0,1\n", "a.csv"));
  EXPECT_FALSE(no_time.ok());
  auto no_channel = ParseArkitCurves(*CsvTable::Parse("time,smile\n0,1\n", "b.csv"));
  EXPECT_FALSE(no_channel.ok());
  auto backwards = ParseArkitCurves(*CsvTable::Parse("time,jawOpen\n1,1\n0,1\n", "c.csv"));
  ASSERT_FALSE(backwards.ok());
  EXPECT_EQ(backwards.message(), "c.csv:3: time goes backwards");
  auto bad_cell = ParseArkitCurves(*CsvTable::Parse("time,jawOpen\n0,x\n", "d.csv"));
  ASSERT_FALSE(bad_cell.ok());
  EXPECT_EQ(bad_cell.message(), "d.csv:2: column 'jawOpen': expected a number, got 'x'");
  auto bad_timecode =
      ParseArkitCurves(*CsvTable::Parse("Timecode,JawOpen\n12:00:xx,0.1\n", "e.csv"));
  ASSERT_FALSE(bad_timecode.ok());
  EXPECT_NE(bad_timecode.message().find("e.csv:2: column 'Timecode': expected a timecode"),
            std::string::npos);
}

TEST(ArkitCurves, LoadsTheReferenceRecordings) {
  const char* root = std::getenv("FACECAST_ASSETS_REF");
  if (!root || !std::filesystem::exists(root)) GTEST_SKIP() << "no ../shared/assets-ref";
  std::filesystem::path curves_dir = std::filesystem::path(root) / "curves";
  auto live_link = LoadArkitCurves(curves_dir / "livelinkface/alex_rom_3.csv");
  ASSERT_TRUE(live_link.ok()) << live_link.message();
  EXPECT_EQ(live_link->time_s.size(), 4030u);
  EXPECT_NEAR(live_link->duration_s(), 134.3, 0.2);  // 4030 rows at ~30 Hz
  int present = 0;
  for (bool p : live_link->present) present += p;
  EXPECT_EQ(present, kChannelCount) << "Live Link Face has every one of our 28 channels";
  float max_jaw = 0;
  for (const auto& w : live_link->weights) max_jaw = std::max(max_jaw, w[kJaw]);
  EXPECT_GT(max_jaw, 0.9f) << "a range-of-motion take opens the jaw fully";

  auto face_cap = LoadArkitCurves(curves_dir / "facecap/facecap_weights.csv");
  ASSERT_TRUE(face_cap.ok()) << face_cap.message();
  EXPECT_EQ(face_cap->time_s.size(), 335u);
}

}  // namespace
}  // namespace facecast
