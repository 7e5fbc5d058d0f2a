// The synthetic head-mounted RGB-D camera: renders depth (mm) and colour of a blendshape face model
// through a pinhole camera in front of the mouth, with depth noise (growing with z^2), 1 mm
// quantisation, holes at grazing angles and random drop-outs, and lighting that varies per sequence
// and drifts per frame. Deterministic for a given seed.
//
// Geometry: the camera sits `distance_m` in front of the mouth centre on the head's own forward
// axis (FindHeadFrame, head_frame.h: found from the rig's targets, not assumed) and looks back at
// it (camera x = the subject's left, y = down). With `hmd`, the headset body is modelled: a box
// fixed to the camera whose lower face (the rim) sits about mid-nose, so everything above it is
// hidden (and its underside shows in the depth where it is not too grazing), as a real headset
// hides the upper face. `seat_mm` / `seat_deg` move the headset (camera and body together) on the
// head by a random rigid offset drawn once per camera from the seed (uniform per axis), as every
// wearing seats it differently; CameraFromModel() includes it.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <random>
#include <vector>

#include "facecast/capture/face/face_model.h"
#include "facecast/capture/face/head_frame.h"
#include "facecast/capture/face/rgbd.h"
#include "facecast/shared/channels.h"

namespace facecast::capture::face {

struct SyntheticCameraOptions {
  CameraIntrinsics intrinsics;
  double distance_m = 0.15;  // Camera centre to the mouth centre.
  double depth_noise_mm =
      0.6;                   // Depth noise sigma at 15 cm (scales with (z / 0.15 m)^2); 0 = none.
  double grazing_cos = 0.2;  // Pixels whose |normal . ray| is below this are holes; 0 = none.
  double dropout = 0.002;    // Probability of a random hole per pixel.
  double light_variation = 0.3;  // Per-sequence light direction/intensity spread; 0 = fixed light.
  double image_noise = 2.0;      // Colour noise sigma in 8-bit steps.
  std::uint64_t seed = 1;
  bool hmd = false;       // Model the headset body's occlusion above its lower rim (mid-nose).
  double seat_mm = 0.0;   // Headset seat offset: translation, uniform in +-seat_mm per axis.
  double seat_deg = 0.0;  // Headset seat offset: rotation, uniform in +-seat_deg per axis.
  // Appearance. The defaults render as the camera always has; the lip regressor's training renders
  // vary them (lip_regressor.h, LipDataOptions::vary_appearance). Shading is per vertex:
  // albedo x (ambient + diffuse max(0, n.l)) x light gain, plus a white Blinn-Phong highlight
  // specular max(0, n.h)^shininess (times the texture where there is one).
  double ambient = 0.35;
  double diffuse = 0.75;
  double specular = 0.0;  // 0 = matte skin.
  double shininess = 30.0;
  // Towards the light in the head frame (x left, y up, z forward); zero = the seeded direction
  // from above-front that light_variation spreads.
  Eigen::Vector3f light_dir_head = Eigen::Vector3f::Zero();
  double gain = 1.0;  // Camera exposure: multiplies the linear radiance before the sRGB curve.
  double saturation = 1.0;  // 1 = as rendered, 0 = grey (a monochrome or infrared-like sensor).
  double blur_px = 0.0;     // Gaussian blur sigma of the colour image in pixels (focus, motion).
  bool IsValid(std::string* why) const;
};

class SyntheticCamera {
 public:
  // `model` is the face to render (identity already applied); its colours are used as albedo.
  SyntheticCamera(const FaceModel& model, const SyntheticCameraOptions& options);
  ~SyntheticCamera();

  // Renders the face with channel weights `weights` (kChannels order, clamped to [0, 1]) and the
  // head displaced by `head_motion` (model frame, applied to the face; identity = at rest).
  void Render(const std::array<float, kChannelCount>& weights, const Eigen::Isometry3f& head_motion,
              double time_s, RgbdFrame* out);

  // Per-pixel albedo texture (linear RGB, CV_32FC3, glTF UV convention: (0,0) = top left) sampled
  // at the model's uvs; multiplies the vertex colours. An empty Mat turns it off.
  void SetTexture(const cv::Mat& linear_rgb);

  // Model frame -> camera frame (OpenCV convention), the rigid pose the tracker must recover
  // (the nominal headset pose composed with the seat offset).
  const Eigen::Isometry3f& CameraFromModel() const { return camera_from_model_; }
  // The seat offset drawn for this camera, in the head frame (identity without seat_mm/seat_deg).
  const Eigen::Isometry3f& SeatOffset() const { return seat_; }
  const HeadFrame& head_frame() const { return head_; }
  const CameraIntrinsics& intrinsics() const { return options_.intrinsics; }
  // Pixel positions of the model's lip landmarks in the last rendered frame.
  const std::vector<Eigen::Vector2f>& landmarks() const { return landmarks_; }
  // The deformed model-frame vertex positions of the last rendered frame.
  const std::vector<Eigen::Vector3f>& vertices() const { return deformed_; }

 private:
  struct Impl;
  FaceModel model_;
  SyntheticCameraOptions options_;
  Eigen::Isometry3f camera_from_model_;
  Eigen::Isometry3f seat_ = Eigen::Isometry3f::Identity();
  Eigen::Isometry3f box_from_camera_ = Eigen::Isometry3f::Identity();
  Eigen::AlignedBox3f hmd_box_;  // The headset body in its own (seated head) frame.
  HeadFrame head_;
  cv::Mat texture_;
  std::mt19937_64 rng_;
  Eigen::Vector3f light_dir_;
  float light_gain_ = 1.0f;
  std::vector<Eigen::Vector3f> deformed_, cam_pos_, cam_nrm_, shaded_;
  std::vector<Eigen::Vector2f> landmarks_;
  std::unique_ptr<Impl> impl_;
};

// A random but plausible performance for tests and training: every channel moves between random
// keyframes (about every 0.4-1 s; a channel is active at a keyframe with probability `activity`)
// with smooth (cosine) interpolation, frames at `fps`. mouthClose never exceeds jawOpen (ARKit
// semantics). Upper-face channels get a third of the amplitude. Deterministic for a seed.
std::vector<std::array<float, kChannelCount>> RandomPerformance(std::uint64_t seed, int frames,
                                                                double fps, double activity = 0.35);

}  // namespace facecast::capture::face
