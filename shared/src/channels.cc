#include "facecast/shared/channels.h"

#include <cctype>
#include <string>

namespace facecast {
namespace {

// Every ARKit blendshape name, plus the head and eye angles that Live Link Face writes beside them.
constexpr std::string_view kArkitNames[] = {
    "eyeBlinkLeft",
    "eyeLookDownLeft",
    "eyeLookInLeft",
    "eyeLookOutLeft",
    "eyeLookUpLeft",
    "eyeSquintLeft",
    "eyeWideLeft",
    "eyeBlinkRight",
    "eyeLookDownRight",
    "eyeLookInRight",
    "eyeLookOutRight",
    "eyeLookUpRight",
    "eyeSquintRight",
    "eyeWideRight",
    "jawForward",
    "jawLeft",
    "jawRight",
    "jawOpen",
    "mouthClose",
    "mouthFunnel",
    "mouthPucker",
    "mouthLeft",
    "mouthRight",
    "mouthSmileLeft",
    "mouthSmileRight",
    "mouthFrownLeft",
    "mouthFrownRight",
    "mouthDimpleLeft",
    "mouthDimpleRight",
    "mouthStretchLeft",
    "mouthStretchRight",
    "mouthRollLower",
    "mouthRollUpper",
    "mouthShrugLower",
    "mouthShrugUpper",
    "mouthPressLeft",
    "mouthPressRight",
    "mouthLowerDownLeft",
    "mouthLowerDownRight",
    "mouthUpperUpLeft",
    "mouthUpperUpRight",
    "browDownLeft",
    "browDownRight",
    "browInnerUp",
    "browOuterUpLeft",
    "browOuterUpRight",
    "cheekPuff",
    "cheekSquintLeft",
    "cheekSquintRight",
    "noseSneerLeft",
    "noseSneerRight",
    "tongueOut",
    "headYaw",
    "headPitch",
    "headRoll",
    "leftEyeYaw",
    "leftEyePitch",
    "leftEyeRoll",
    "rightEyeYaw",
    "rightEyePitch",
    "rightEyeRoll",
};

bool EqualsIgnoreCase(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(a[i])) !=
        std::tolower(static_cast<unsigned char>(b[i]))) {
      return false;
    }
  }
  return true;
}

// "browDown_L" -> "browDownLeft"; "mouthSmile_R" -> "mouthSmileRight"; other names unchanged.
std::string ExpandSideSuffix(std::string_view name) {
  std::string out(name);
  if (out.size() > 2 && out[out.size() - 2] == '_') {
    char side = static_cast<char>(std::tolower(static_cast<unsigned char>(out.back())));
    if (side == 'l' || side == 'r') {
      out.resize(out.size() - 2);
      out += side == 'l' ? "Left" : "Right";
    }
  }
  return out;
}

template <typename Match>
auto FindSpelling(std::string_view spelling, Match match) -> decltype(match(std::string())) {
  // Try the name whole, then with each prefix removed that a mesh name or namespace may add:
  // "Face.browDown_L", "head:browDownLeft", "Mesh|jawOpen", "face_jawOpen".
  std::string_view candidate = spelling;
  while (true) {
    if (auto found = match(ExpandSideSuffix(candidate))) return found;
    std::size_t cut = candidate.find_first_of(".:|/_");
    if (cut == std::string_view::npos || cut + 1 >= candidate.size()) return {};
    // "_L"/"_R" is a side suffix, not a prefix separator.
    if (candidate[cut] == '_' && cut + 2 == candidate.size()) return {};
    candidate.remove_prefix(cut + 1);
  }
}

}  // namespace

std::optional<int> FindChannel(std::string_view spelling) {
  return FindSpelling(spelling, [](const std::string& name) -> std::optional<int> {
    for (int i = 0; i < kChannelCount; ++i) {
      if (EqualsIgnoreCase(kChannels[i].name, name)) return i;
    }
    return std::nullopt;
  });
}

std::optional<std::string_view> CanonicalArkitName(std::string_view spelling) {
  return FindSpelling(spelling, [](const std::string& name) -> std::optional<std::string_view> {
    for (std::string_view arkit : kArkitNames) {
      if (EqualsIgnoreCase(arkit, name)) return arkit;
    }
    return std::nullopt;
  });
}

}  // namespace facecast
