// What the face tests share: the generic face model, generated once per test binary, and a
// synthetic camera without noise, dropout or lighting changes (for tests that want exact truth).
#pragma once

#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/face_model.h"
#include "facecast/capture/face/synthetic_camera.h"

namespace facecast::capture::face {

inline const FaceModel& Generic() {
  static const FaceModel model = GenerateFaceModel();
  return model;
}

inline SyntheticCameraOptions Clean() {
  SyntheticCameraOptions o;
  o.depth_noise_mm = o.grazing_cos = o.dropout = o.light_variation = o.image_noise = 0.0;
  return o;
}

}  // namespace facecast::capture::face
