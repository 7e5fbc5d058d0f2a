// The channel schema: the single source of truth for the 28 FACS-semantic blendshape channels.
//
// Every module takes channel names, indices, regions and counts from this table; none spells its
// own. Names are ARKit-compatible. Indices are stable within a schema version and are the order in
// which weights travel on the wire (shared/PROTOCOL.md). A later schema (say, with eye channels)
// gets a new SchemaId and travels beside this one.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace facecast {

enum class Region : std::uint8_t {
  kUpperFace,  // Driven by the eight strain gauges on the headset's foam liner.
  kLowerFace,  // Tracked by the head-mounted RGB-D camera.
};

struct ChannelInfo {
  std::string_view name;  // ARKit spelling, e.g. "browInnerUp".
  Region region;
  std::string_view facs;  // One line: the FACS action unit(s) and what moves.
};

struct SchemaId {
  std::uint16_t id;
  std::uint16_t version;
  friend constexpr bool operator==(SchemaId, SchemaId) = default;
};

// facecast.face28, version 1.
inline constexpr SchemaId kFace28Schema{1, 1};

inline constexpr int kUpperChannelCount = 8;
inline constexpr int kLowerChannelCount = 20;
inline constexpr int kChannelCount = kUpperChannelCount + kLowerChannelCount;
// The upper-face channels come first: [0, 8) upper, [8, 28) lower.
inline constexpr int kFirstLowerChannel = kUpperChannelCount;

inline constexpr std::array<ChannelInfo, kChannelCount> kChannels{{
    {"browInnerUp", Region::kUpperFace, "AU1 inner brow raiser: inner brows lift together"},
    {"browDownLeft", Region::kUpperFace, "AU4 brow lowerer: left brow pulled down and in"},
    {"browDownRight", Region::kUpperFace, "AU4 brow lowerer: right brow pulled down and in"},
    {"browOuterUpLeft", Region::kUpperFace, "AU2 outer brow raiser: left outer brow lifts"},
    {"browOuterUpRight", Region::kUpperFace, "AU2 outer brow raiser: right outer brow lifts"},
    {"cheekSquintLeft", Region::kUpperFace, "AU6 cheek raiser: left cheek lifts, eye narrows"},
    {"cheekSquintRight", Region::kUpperFace, "AU6 cheek raiser: right cheek lifts, eye narrows"},
    {"cheekPuff", Region::kUpperFace, "AU34 puff: both cheeks blown outward"},
    {"jawOpen", Region::kLowerFace, "AU26/27 jaw drop: the jaw opens"},
    {"mouthClose", Region::kLowerFace, "AU24-like: lips held closed while the jaw opens"},
    {"mouthFunnel", Region::kLowerFace, "AU22 lip funneler: lips flare into a funnel"},
    {"mouthPucker", Region::kLowerFace, "AU18 lip pucker: lips pushed forward, narrowed"},
    {"mouthLeft", Region::kLowerFace, "Mouth shifted to the left (both lips together)"},
    {"mouthRight", Region::kLowerFace, "Mouth shifted to the right (both lips together)"},
    {"mouthSmileLeft", Region::kLowerFace, "AU12 lip corner puller: left corner up and back"},
    {"mouthSmileRight", Region::kLowerFace, "AU12 lip corner puller: right corner up and back"},
    {"mouthFrownLeft", Region::kLowerFace, "AU15 lip corner depressor: left corner down"},
    {"mouthFrownRight", Region::kLowerFace, "AU15 lip corner depressor: right corner down"},
    {"mouthStretchLeft", Region::kLowerFace, "AU20 lip stretcher: left corner pulled sideways"},
    {"mouthStretchRight", Region::kLowerFace, "AU20 lip stretcher: right corner pulled sideways"},
    {"mouthUpperUpLeft", Region::kLowerFace, "AU10 upper lip raiser: left upper lip lifts"},
    {"mouthUpperUpRight", Region::kLowerFace, "AU10 upper lip raiser: right upper lip lifts"},
    {"mouthLowerDownLeft", Region::kLowerFace, "AU16 lower lip depressor: left lower lip drops"},
    {"mouthLowerDownRight", Region::kLowerFace, "AU16 lower lip depressor: right lower lip drops"},
    {"mouthPressLeft", Region::kLowerFace, "AU24 lip pressor: left half of the lips pressed"},
    {"mouthPressRight", Region::kLowerFace, "AU24 lip pressor: right half of the lips pressed"},
    {"mouthRollLower", Region::kLowerFace, "AU28 lip suck: lower lip rolls in over the teeth"},
    {"mouthRollUpper", Region::kLowerFace, "AU28 lip suck: upper lip rolls in over the teeth"},
}};

// The index of a channel by its exact ARKit name, or nullopt.
constexpr std::optional<int> ChannelIndex(std::string_view name) {
  for (int i = 0; i < kChannelCount; ++i) {
    if (kChannels[i].name == name) return i;
  }
  return std::nullopt;
}

// The index of a channel written in any common ARKit spelling: "browDownLeft", "browDown_L",
// "BrowDownLeft", "browdownleft", with or without a mesh-name prefix such as "Face.browDown_L",
// "head_mesh:browDownLeft" or "blendShape1.browDownLeft". Case-insensitive. Nullopt when the name
// is not one of the 28 channels (eyeBlinkLeft, for instance, is a valid ARKit name but not ours:
// use CanonicalArkitName to tell the two apart).
std::optional<int> FindChannel(std::string_view spelling);

// The canonical ARKit spelling of any ARKit name (all 52 of them, plus the head and eye angles Live
// Link Face writes), written in any of the spellings above; nullopt when it is not an ARKit name.
std::optional<std::string_view> CanonicalArkitName(std::string_view spelling);

static_assert(ChannelIndex("browInnerUp") == 0);
static_assert(ChannelIndex("jawOpen") == kFirstLowerChannel);
static_assert(ChannelIndex("mouthRollUpper") == kChannelCount - 1);

}  // namespace facecast
