// A small z-buffer triangle rasteriser (CPU, deterministic): depth and Gouraud-shaded colour of a
// mesh through a pinhole camera, with per-pixel normals for the synthetic camera's grazing-angle
// holes. Private to facecast_capture_face.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

namespace facecast::capture::face {

struct Pinhole {
  int width = 320;
  int height = 240;
  double fx = 300.0, fy = 300.0, cx = 159.5, cy = 119.5;
};

struct RasterOutput {
  cv::Mat depth_m;   // CV_32F, metres along the optical axis, 0 where nothing was hit.
  cv::Mat color;     // CV_32FC3, linear RGB in [0, 1] (background 0).
  cv::Mat normal_z;  // CV_32F, |n . viewing ray| in [0, 1] (1 = facing the camera).
  cv::Mat triangle;  // CV_32S, the triangle index hit, -1 for background.
};

// Renders camera-frame positions (OpenCV convention: x right, y down, z forward; metres) with
// per-vertex camera-frame normals and per-vertex shaded colours. Triangles facing away are culled.
// With `uvs` and `texture` (CV_32FC3, glTF UV convention: (0,0) the top left, wrapping), the
// interpolated colour is multiplied per pixel by the texture at the interpolated uv (nearest).
void Rasterize(const Pinhole& camera, const std::vector<Eigen::Vector3f>& positions,
               const std::vector<Eigen::Vector3f>& normals,
               const std::vector<Eigen::Vector3f>& colors,
               const std::vector<std::uint32_t>& indices, RasterOutput* out,
               const std::vector<Eigen::Vector2f>* uvs = nullptr, const cv::Mat* texture = nullptr);

}  // namespace facecast::capture::face
