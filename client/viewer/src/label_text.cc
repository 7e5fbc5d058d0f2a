#include "facecast/viewer/label_text.h"

#include <stb/stb_easy_font.h>

#include <algorithm>
#include <array>
#include <cstring>

namespace facecast::viewer {
namespace {

// stb_easy_font writes 4 vertices of 16 bytes (x, y, z, rgba) per quad.
constexpr std::size_t kQuadBytes = 64;
constexpr std::size_t kMaxQuads = LabelBuilder::kMaxChars * 24;

struct Text {
  std::array<char, LabelBuilder::kMaxChars + 1> chars{};
  explicit Text(std::string_view text) {
    const std::size_t n = std::min(text.size(), static_cast<std::size_t>(LabelBuilder::kMaxChars));
    std::memcpy(chars.data(), text.data(), n);
    chars[n] = '\0';
  }
};

}  // namespace

LabelBuilder::LabelBuilder() : quads_(kMaxQuads * kQuadBytes) {}

int LabelBuilder::Build(std::string_view text, float x, float y, float scale,
                        std::span<LabelVertex> out, int offset) {
  Text t(text);
  const int quads = stb_easy_font_print(0.0f, 0.0f, t.chars.data(), nullptr, quads_.data(),
                                        static_cast<int>(quads_.size()));
  int count = offset;
  for (int q = 0; q < quads; ++q) {
    if (static_cast<std::size_t>(count) + 6 > out.size()) break;
    std::array<LabelVertex, 4> corners;
    for (int k = 0; k < 4; ++k) {
      float xy[2];
      std::memcpy(xy,
                  quads_.data() + static_cast<std::size_t>(q) * kQuadBytes +
                      static_cast<std::size_t>(k) * 16,
                  sizeof xy);
      corners[static_cast<std::size_t>(k)] = {x + xy[0] * scale, y + xy[1] * scale};
    }
    for (int k : {0, 1, 2, 0, 2, 3})
      out[static_cast<std::size_t>(count++)] = corners[static_cast<std::size_t>(k)];
  }
  return count;
}

float LabelBuilder::Width(std::string_view text, float scale) {
  Text t(text);
  return static_cast<float>(stb_easy_font_width(t.chars.data())) * scale;
}

}  // namespace facecast::viewer
