// Participant labels as triangles (stb_easy_font's built-in bitmap-free font), GPU-free so that the
// per-frame label path can be tested for allocations. Coordinates are pixels, origin top-left.
#pragma once

#include <span>
#include <string_view>
#include <vector>

namespace facecast::viewer {

struct LabelVertex {
  float x;
  float y;
};

class LabelBuilder {
 public:
  static constexpr int kMaxChars = 96;  // Longer text is cut.
  LabelBuilder();
  // Appends the triangles of `text` (top-left at x, y; glyphs `scale` times the font's 7-px height)
  // to out[offset...]; returns the new vertex count (never past out.size()). Allocates nothing.
  int Build(std::string_view text, float x, float y, float scale, std::span<LabelVertex> out,
            int offset);
  // Width and height in pixels of `text` at `scale`.
  static float Width(std::string_view text, float scale);
  static float Height(float scale) { return 8.0f * scale; }

 private:
  std::vector<char> quads_;  // stb_easy_font's quad output, sized once.
};

}  // namespace facecast::viewer
