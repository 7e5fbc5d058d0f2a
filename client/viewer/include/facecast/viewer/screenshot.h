// Reading back what was drawn and writing it as PNG (atomically: temporary file + rename).
#pragma once

#include <cstdint>
#include <filesystem>
#include <vector>

#include "facecast/shared/status.h"

namespace facecast::viewer {

struct RgbImage {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgb;  // Top row first, 3 bytes per pixel.
  const std::uint8_t* At(int x, int y) const {
    return &rgb[(static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                 static_cast<std::size_t>(x)) *
                3];
  }
};

// The current read framebuffer (the back buffer of the window, before the swap). Needs a current
// context.
RgbImage ReadFramebuffer(int width, int height);
Status WritePng(const std::filesystem::path& path, const RgbImage& image);
Result<RgbImage> ReadPng(const std::filesystem::path& path);

}  // namespace facecast::viewer
