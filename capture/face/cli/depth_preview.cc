#include "depth_preview.h"

#include <algorithm>
#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

namespace facecast::capture::face {

cv::Mat DepthPreview(const cv::Mat& depth, double unit_m) {
  constexpr int kBar = 70;  // colour bar and its labels, right of the image
  const int rows = std::max(depth.rows, 120);
  cv::Mat out(rows, depth.cols + kBar, CV_8UC3, cv::Scalar::all(0));
  std::vector<std::uint16_t> valid;
  valid.reserve(depth.total());
  for (int y = 0; y < depth.rows; ++y) {
    const auto* row = depth.ptr<std::uint16_t>(y);
    for (int x = 0; x < depth.cols; ++x) {
      if (row[x] != 0) valid.push_back(row[x]);
    }
  }
  double near = 0.0, far = 1.0;
  if (!valid.empty()) {
    auto at = [&](double q) {
      auto it = valid.begin() + static_cast<std::ptrdiff_t>(q * (valid.size() - 1));
      std::nth_element(valid.begin(), it, valid.end());
      return static_cast<double>(*it);
    };
    near = at(0.01);
    far = at(0.99);
    if (!(far > near)) far = near + 1.0;
  }
  // Index 255 is near: TURBO's red end; 0 is far, its blue end.
  cv::Mat lut(1, 256, CV_8UC1);
  for (int i = 0; i < 256; ++i) lut.at<std::uint8_t>(0, i) = static_cast<std::uint8_t>(i);
  cv::Mat palette;
  cv::applyColorMap(lut, palette, cv::COLORMAP_TURBO);
  auto colour = [&](double d) {
    const double u = std::clamp((far - d) / (far - near), 0.0, 1.0);
    return palette.at<cv::Vec3b>(0, static_cast<int>(u * 255.0 + 0.5));
  };
  for (int y = 0; y < depth.rows; ++y) {
    const auto* row = depth.ptr<std::uint16_t>(y);
    auto* dst = out.ptr<cv::Vec3b>(y);
    for (int x = 0; x < depth.cols; ++x) {
      if (row[x] != 0) dst[x] = colour(row[x]);
    }
  }
  // The bar: near at the top, far at the bottom, labelled in mm.
  const int x0 = depth.cols + 8, top = 14, bottom = rows - 14;
  for (int y = top; y <= bottom; ++y) {
    const double d = near + (far - near) * (y - top) / std::max(1, bottom - top);
    cv::line(out, {x0, y}, {x0 + 12, y}, cv::Scalar(colour(d)), 1);
  }
  auto label = [&](double steps, int y) {
    char text[32];
    std::snprintf(text, sizeof text, "%.0f", steps * unit_m * 1000.0);
    cv::putText(out, text, {x0 + 16, y}, cv::FONT_HERSHEY_SIMPLEX, 0.35, cv::Scalar::all(255), 1);
  };
  label(near, top + 8);
  label((near + far) / 2, (top + bottom) / 2 + 4);
  label(far, bottom);
  cv::putText(out, "mm", {x0 + 16, top + 24}, cv::FONT_HERSHEY_SIMPLEX, 0.35, cv::Scalar::all(255),
              1);
  return out;
}

}  // namespace facecast::capture::face
