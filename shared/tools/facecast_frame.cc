// facecast-frame: encodes a frame described in words into its wire payload (hex) and decodes a
// payload back into words, so that an engine's own codec can be checked against ours.
//
//   facecast-frame encode participant=7 sequence=1 time_us=1000 jawOpen=0.5 position=0,1.6,0
//   facecast-frame decode 0d07000000...
#include <charconv>
#include <cstdio>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include "facecast/shared/frame_codec.h"

namespace {

constexpr const char* kHelp =
    "Usage: facecast-frame encode [KEY=VALUE ...]\n"
    "       facecast-frame decode HEX\n\n"
    "Encodes a frame into its FramePayload bytes (printed as hex), or decodes hex back into the "
    "same\n"
    "KEY=VALUE words. Keys: participant, sequence, time_us (whole numbers), position=X,Y,Z "
    "(metres),\n"
    "rotation=W,X,Y,Z (normalised), confidence (0..1), flags (whole number, FrameFlag bits), and "
    "any\n"
    "of the 28 channel names in any ARKit spelling (weights, 0..1; unnamed channels are 0).\n"
    "See shared/PROTOCOL.md, \"Frame payload\".\n";

bool ParseNumbers(std::string_view text, float* out, int count) {
  for (int i = 0; i < count; ++i) {
    std::size_t comma = text.find(',');
    std::string_view part = text.substr(0, comma);
    auto [end, error] = std::from_chars(part.data(), part.data() + part.size(), out[i]);
    if (error != std::errc() || end != part.data() + part.size()) return false;
    if ((comma == std::string_view::npos) != (i == count - 1)) return false;
    text.remove_prefix(comma == std::string_view::npos ? text.size() : comma + 1);
  }
  return true;
}

template <typename T>
bool ParseWhole(std::string_view text, T* out) {
  auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), *out);
  return error == std::errc() && end == text.data() + text.size();
}

int Encode(int argc, char** argv) {
  facecast::Frame frame;
  for (int i = 2; i < argc; ++i) {
    std::string_view word = argv[i];
    std::size_t eq = word.find('=');
    if (eq == std::string_view::npos) {
      std::fprintf(stderr, "facecast-frame: expected KEY=VALUE, got '%s'\n", argv[i]);
      return 2;
    }
    std::string_view key = word.substr(0, eq), value = word.substr(eq + 1);
    bool ok = false;
    unsigned flags = 0;
    if (key == "participant")
      ok = ParseWhole(value, &frame.participant_id);
    else if (key == "sequence")
      ok = ParseWhole(value, &frame.sequence);
    else if (key == "time_us")
      ok = ParseWhole(value, &frame.capture_time_us);
    else if (key == "position")
      ok = ParseNumbers(value, frame.head.position_m.data(), 3);
    else if (key == "rotation")
      ok = ParseNumbers(value, frame.head.rotation_wxyz.data(), 4);
    else if (key == "confidence")
      ok = ParseNumbers(value, &frame.confidence, 1);
    else if (key == "flags") {
      ok = ParseWhole(value, &flags) && flags < 256;
      frame.flags = static_cast<std::uint8_t>(flags);
    } else if (auto channel = facecast::FindChannel(key)) {
      ok = ParseNumbers(value, &frame.weights[*channel], 1);
    } else {
      std::fprintf(stderr, "facecast-frame: unknown key '%.*s'\n", static_cast<int>(key.size()),
                   key.data());
      return 2;
    }
    if (!ok) {
      std::fprintf(stderr, "facecast-frame: bad value for '%.*s': '%.*s'\n",
                   static_cast<int>(key.size()), key.data(), static_cast<int>(value.size()),
                   value.data());
      return 2;
    }
  }
  std::uint8_t payload[facecast::kMaxFramePayloadBytes];
  std::size_t size = facecast::EncodeFrame(frame, payload);
  for (std::size_t i = 0; i < size; ++i) std::printf("%02x", payload[i]);
  std::printf("\n");
  return 0;
}

int Decode(const char* hex) {
  std::vector<std::uint8_t> bytes;
  std::size_t length = std::strlen(hex);
  if (length % 2 != 0) {
    std::fprintf(stderr, "facecast-frame: odd number of hex digits\n");
    return 2;
  }
  for (std::size_t i = 0; i < length; i += 2) {
    unsigned byte = 0;
    auto [end, error] = std::from_chars(hex + i, hex + i + 2, byte, 16);
    if (error != std::errc() || end != hex + i + 2) {
      std::fprintf(stderr, "facecast-frame: not a hex digit at offset %zu\n", i);
      return 2;
    }
    bytes.push_back(static_cast<std::uint8_t>(byte));
  }
  facecast::Frame frame;
  facecast::DecodeError error = facecast::DecodeFrame(bytes, &frame);
  if (error != facecast::DecodeError::kNone) {
    std::fprintf(stderr, "facecast-frame: rejected: %.*s\n",
                 static_cast<int>(facecast::ToString(error).size()),
                 facecast::ToString(error).data());
    return 1;
  }
  std::printf(
      "participant=%u sequence=%u time_us=%llu position=%.3f,%.3f,%.3f "
      "rotation=%.4f,%.4f,%.4f,%.4f confidence=%.3f flags=%u",
      frame.participant_id, frame.sequence, static_cast<unsigned long long>(frame.capture_time_us),
      frame.head.position_m[0], frame.head.position_m[1], frame.head.position_m[2],
      frame.head.rotation_wxyz[0], frame.head.rotation_wxyz[1], frame.head.rotation_wxyz[2],
      frame.head.rotation_wxyz[3], frame.confidence, frame.flags);
  for (int i = 0; i < facecast::kChannelCount; ++i) {
    if (frame.weights[i] == 0) continue;
    std::printf(" %.*s=%.4f", static_cast<int>(facecast::kChannels[i].name.size()),
                facecast::kChannels[i].name.data(), frame.weights[i]);
  }
  std::printf("\n");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string command = argc > 1 ? argv[1] : "";
  if (command == "--help" || command == "-h") {
    std::fputs(kHelp, stdout);
    return 0;
  }
  if (command == "encode") return Encode(argc, argv);
  if (command == "decode" && argc == 3) return Decode(argv[2]);
  std::fputs(kHelp, stderr);
  return 2;
}
