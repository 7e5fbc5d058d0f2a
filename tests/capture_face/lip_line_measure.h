// Where the personalised mouth is against the real one (issue 9 points 1 and 3): b0's lip
// landmark vertices (the mouth's corners 0-1, the lip line 12-17, the outer contour 2-11) against
// the person's true ones, both in the camera frame at personalisation's own neutral (the personal
// model through its fitted pose, the person through the renderer's pose), in mm.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <vector>

#include "facecast/capture/face/personalize.h"
#include "facecast/capture/face/rgbd.h"

namespace facecast::capture::face::lip_line_test {

struct LipLineOffset {
  double corners_mm = 0.0;      // Mean 3D distance over the corners (landmarks 0, 1) ...
  double line_mm = 0.0;         // ... over the lip line (12-17) ...
  double outer_mm = 0.0;        // ... over the outer contour (2-11) ...
  double mouth_mm = 0.0;        // ... and over the corners and the lip line together (8).
  double mouth_up_mm = 0.0;     // The mean offset of those 8 along camera -y (up in the image).
  double mouth_depth_mm = 0.0;  // Their mean offset along the camera z (+: deeper) ...
  double mouth_px = 0.0;        // ... and their mean image distance (px), with `k`.
};

// `truth` holds the person's 18 landmark points in the camera frame of the personalisation wearing.
inline LipLineOffset MeasureLipLineOffset(const PersonalFace& face,
                                          const std::vector<Eigen::Vector3f>& truth,
                                          const CameraIntrinsics& k) {
  LipLineOffset o;
  const FaceModel& m = face.model;
  if (m.landmarks.size() != 18 || truth.size() != 18) return o;
  Eigen::Vector3d mean_mouth = Eigen::Vector3d::Zero();
  for (int j = 0; j < 18; ++j) {
    const Eigen::Vector3f p = face.camera_from_model * m.neutral.positions[m.landmarks[j]];
    const Eigen::Vector3d e = (p - truth[j]).cast<double>() * 1000.0;

    const bool corner = j < 2, line = j >= 12, outer = !corner && !line;
    if (corner) o.corners_mm += e.norm() / 2.0;
    if (line) o.line_mm += e.norm() / 6.0;
    if (outer) o.outer_mm += e.norm() / 10.0;
    if (corner || line) {
      o.mouth_mm += e.norm() / 8.0;
      mean_mouth += e / 8.0;
      o.mouth_depth_mm += e.z() / 8.0;
      const Eigen::Vector2d a(k.fx * p.x() / p.z(), k.fy * p.y() / p.z());
      const Eigen::Vector2d t(k.fx * truth[j].x() / truth[j].z(),
                              k.fy * truth[j].y() / truth[j].z());
      o.mouth_px += (a - t).norm() / 8.0;
    }
  }
  o.mouth_up_mm = -mean_mouth.y();
  return o;
}

inline void PrintLipLineOffset(const char* what, const LipLineOffset& o) {
  std::printf(
      "%s: b0's lip landmarks against the truth: corners %.2f mm, lip line %.2f mm, outer contour "
      "%.2f mm; corners and lip line %.2f mm (%.2f mm above, %.2f mm in depth; %.2f px in the "
      "image)\n",
      what, o.corners_mm, o.line_mm, o.outer_mm, o.mouth_mm, o.mouth_up_mm, o.mouth_depth_mm,
      o.mouth_px);
}

}  // namespace facecast::capture::face::lip_line_test
