// Depth a person can look at: the 16-bit depth PNGs stay millimetres for the tools, and --preview
// writes this colour-mapped copy beside them.
#pragma once

#include <opencv2/core.hpp>

namespace facecast::capture::face {

// `depth` (CV_16UC1, `unit_m` per step, 0 = no measurement) as CV_8UC3: the depth image at its own
// size, pixel for pixel, near red to far blue (OpenCV's TURBO map) over this frame's 1st to 99th
// percentile, no measurement black; to its right a colour bar labelled in millimetres.
cv::Mat DepthPreview(const cv::Mat& depth, double unit_m);

}  // namespace facecast::capture::face
