// RGB-D frames and camera intrinsics, as the synthetic camera writes them, recorded sequences store
// them and the tracker reads them. File formats: capture/face/README.md.
#pragma once

#include <filesystem>
#include <opencv2/core.hpp>
#include <string>

#include "facecast/shared/status.h"

namespace facecast::capture::face {

// Pinhole intrinsics in pixels; pixel centres at integer coordinates, (0, 0) the top-left pixel.
// Camera frame: x right, y down, z forward (OpenCV), metres.
struct CameraIntrinsics {
  int width = 320;
  int height = 240;
  double fx = 300.0;
  double fy = 300.0;
  double cx = 159.5;
  double cy = 119.5;
  double depth_unit_m = 0.001;  // One step of the 16-bit depth image (millimetres).
  bool IsValid(std::string* why) const;
};

Status SaveIntrinsics(const CameraIntrinsics& intrinsics, const std::filesystem::path& path);
Result<CameraIntrinsics> LoadIntrinsics(const std::filesystem::path& path);

struct RgbdFrame {
  cv::Mat depth;  // CV_16UC1, in intrinsics.depth_unit_m steps; 0 = no measurement.
  cv::Mat color;  // CV_8UC3, BGR (OpenCV order), same size and viewpoint as depth.
  double time_s = 0.0;
};

}  // namespace facecast::capture::face
