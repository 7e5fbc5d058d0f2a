#include "facecast/shared/channels.h"

#include <gtest/gtest.h>

#include <set>
#include <string>

namespace facecast {
namespace {

TEST(Channels, OrderRegionsAndNamesAreTheSchema) {
  ASSERT_EQ(kChannelCount, 28);
  std::set<std::string_view> names;
  for (int i = 0; i < kChannelCount; ++i) {
    EXPECT_EQ(kChannels[i].region, i < kFirstLowerChannel ? Region::kUpperFace : Region::kLowerFace)
        << kChannels[i].name;
    EXPECT_FALSE(kChannels[i].facs.empty());
    names.insert(kChannels[i].name);
    EXPECT_EQ(ChannelIndex(kChannels[i].name), i);
  }
  EXPECT_EQ(names.size(), 28u) << "channel names must be unique";
  EXPECT_EQ(kChannels[5].name, "cheekSquintLeft");
  EXPECT_EQ(kChannels[27].name, "mouthRollUpper");
  EXPECT_FALSE(ChannelIndex("eyeBlinkLeft").has_value());
}

TEST(Channels, FindsCommonArkitSpellings) {
  const int brow_down_left = *ChannelIndex("browDownLeft");
  for (const char* spelling : {"browDownLeft", "browDown_L", "BrowDownLeft", "browdownleft",
                               "BROWDOWN_l", "Face.browDown_L", "head_mesh:browDownLeft",
                               "blendShape1.browDownLeft", "Mesh|BrowDownLeft", "x.browDownLeft"}) {
    EXPECT_EQ(FindChannel(spelling), brow_down_left) << spelling;
  }
  EXPECT_EQ(FindChannel("mouthSmile_R"), ChannelIndex("mouthSmileRight"));
  EXPECT_EQ(FindChannel("JawOpen"), ChannelIndex("jawOpen"));
  EXPECT_EQ(FindChannel("cheekPuff"), ChannelIndex("cheekPuff"));
}

TEST(Channels, RejectsNamesThatAreNotChannels) {
  for (const char* spelling : {"", "eyeBlinkLeft", "eyeBlink_L", "browDown", "browDown_X",
                               "tongueOut", "_L", "jawOpenX", "Face."}) {
    EXPECT_FALSE(FindChannel(spelling).has_value()) << spelling;
  }
}

TEST(Channels, CanonicalArkitNameCoversAllArkitNames) {
  EXPECT_EQ(CanonicalArkitName("eyeBlink_L"), "eyeBlinkLeft");
  EXPECT_EQ(CanonicalArkitName("EyeBlinkLeft"), "eyeBlinkLeft");
  EXPECT_EQ(CanonicalArkitName("HeadYaw"), "headYaw");
  EXPECT_EQ(CanonicalArkitName("Face.tongueOut"), "tongueOut");
  EXPECT_FALSE(CanonicalArkitName("smile").has_value());
  for (const auto& channel : kChannels) {
    EXPECT_EQ(CanonicalArkitName(channel.name), channel.name);
  }
}

}  // namespace
}  // namespace facecast
