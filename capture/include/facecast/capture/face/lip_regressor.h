// 2D lip landmarks from the colour image: a supervised-descent regressor (Xiong & De la Torre 2013,
// "SDM"). From a start shape s_0 (the model's landmarks projected at the previous frame's weights),
// each stage k updates s_{k+1} = s_k + R_k phi(s_k) + r_k, where phi(s) concatenates a HOG-style
// descriptor around each landmark (grey-level gradients, `cells` x `cells` cells of `cell_px`
// pixels, 8 unsigned orientation bins with linear binning, each landmark's descriptor
// L2-normalised) and R_k, r_k are learned by ridge regression on the project's own synthetic
// renders. A verifier (ridge regression from the descriptor at the result to the landmark error)
// gives a confidence, so the tracker can fall back to depth alone when the lips are not found.
//
// Predict() allocates nothing once the regressor has run once (scratch is sized at load).
// Thread-safety: one regressor per thread (Predict uses member scratch).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "facecast/shared/status.h"

namespace facecast::capture::face {

// Below this Predict() confidence the lips count as not found: the tracker fits depth alone and
// flags the frame kLipsNotFound.
inline constexpr float kMinLipConfidence = 0.5f;

struct LipFeatureOptions {
  int cells = 2;    // Cells per side of the patch around each landmark.
  int cell_px = 5;  // Cell size in pixels.
  int bins = 8;     // Unsigned orientation bins.
  int dims_per_landmark() const { return cells * cells * bins; }
};

// One training example: an image, its true landmarks and a start shape.
struct LipTrainingSample {
  cv::Mat color;  // BGR, 8-bit.
  std::vector<Eigen::Vector2f> truth;
  std::vector<Eigen::Vector2f> start;
  // Trains only the confidence, not the descent (lips hidden, or the start far off).
  bool verifier_only = false;
  bool lips_hidden = false;  // Counts as a failure (failure_px) for the confidence.
};

struct LipTrainingOptions {
  LipFeatureOptions features;
  int stages = 4;
  double ridge = 10.0;  // Ridge penalty on R_k, in units of 1e-3 x the number of samples.
  // Confidence: predicted mean landmark error <= good_px -> 1, >= bad_px -> 0, linear between.
  double good_px = 3.0;
  double bad_px = 9.0;
  double failure_px = 12.0;  // The error a lips_hidden sample counts as (errors capped at it).
};

class LipRegressor {
 public:
  // Trains on `samples` (all with the same landmark count). Progress on the log.
  static Result<std::unique_ptr<LipRegressor>> Train(const std::vector<LipTrainingSample>& samples,
                                                     const LipTrainingOptions& options);
  static Result<std::unique_ptr<LipRegressor>> Load(const std::filesystem::path& path);
  Status Save(
      const std::filesystem::path& path) const;  // Atomically; format in capture/face/README.md.

  // `start` and `out` hold landmark_count() pixels; `out` may alias nothing else. Allocation-free.
  // Returns the confidence in [0, 1] that `out` is on the lips: a ridge regression from the
  // descriptor at the result to the landmark error, learned on the training samples (including
  // ones whose lips are hidden or whose start is far off), mapped through good_px / bad_px. A
  // version-1 file has no verifier and always returns 1.
  float Predict(const cv::Mat& bgr, const std::vector<Eigen::Vector2f>& start,
                std::vector<Eigen::Vector2f>* out);
  // The verifier's predicted mean landmark error of the last Predict(), pixels (0 without one).
  float predicted_error_px() const { return predicted_error_px_; }
  bool has_verifier() const { return verifier_.size() > 0; }

  int landmark_count() const { return landmarks_; }
  int stage_count() const { return static_cast<int>(stages_.size()); }

  // The descriptor phi(s) (landmark_count() * dims_per_landmark values) of `shape` in `bgr`.
  static void Features(const cv::Mat& bgr, const std::vector<Eigen::Vector2f>& shape,
                       const LipFeatureOptions& options, float* out);

 private:
  LipRegressor() = default;
  struct Stage {
    Eigen::MatrixXf r;       // 2L x D.
    Eigen::VectorXf offset;  // 2L.
  };
  LipFeatureOptions features_;
  int landmarks_ = 0;
  std::vector<Stage> stages_;
  Eigen::VectorXf verifier_;  // D weights + bias (D + 1); empty: no verifier.
  float good_px_ = 2.0f, bad_px_ = 6.0f;
  float predicted_error_px_ = 0.0f;
  Eigen::VectorXf phi_;    // Scratch: D.
  Eigen::VectorXf delta_;  // Scratch: 2L.
};

// The committed regressor: $FACECAST_LIPS, else assets/face/facecast_lips.sdm of the source tree
// the executable was built in (BIN/../../assets/face) or under the working directory; "" if none.
std::string DefaultLipRegressorPath();

// Mean landmark error in pixels of `predicted` against `truth`.
double MeanLandmarkError(const std::vector<Eigen::Vector2f>& predicted,
                         const std::vector<Eigen::Vector2f>& truth);

}  // namespace facecast::capture::face

#include "facecast/capture/face/face_model.h"

namespace facecast::capture::face {

// Training data from the project's own renders: random identity (avatar `first_identity + i` of the
// generated model), random lower-face expression (each channel active with probability 0.3),
// lighting and noise of the synthetic camera, small head jitter. Start shapes are the model's
// landmarks at weights perturbed by `weight_noise` (what the tracker's previous frame gives),
// projected through the nominal pose (which does not know the jitter), plus `pixel_noise`.
//
// With `vary_appearance`, every image also gets its own appearance, wider than the avatars': a skin
// tone anywhere between dark and light with a hue jitter, its own lip colour (pale, natural,
// lipstick red, dark), a multiplicative skin texture (smooth blotches and freckles), light
// variation 0.1-0.8 and image noise 1-5 steps.
// `occluded_fraction` of the images get an occluder (a shaded skin-coloured blob, like a hand or a
// microphone) over most of the mouth and `far_start_fraction` of the start shapes are off by 8-16
// px: samples the descent is not trained on (`verifier_only`; occluded ones `lips_hidden`), from
// which the regressor learns to say when it has not found the lips.
struct LipDataOptions {
  int images = 400;
  std::uint64_t first_identity = 1000;
  int starts_per_image = 3;
  double weight_noise = 0.15;
  double pixel_noise = 1.0;
  double jitter_mm = 1.0;
  double jitter_deg = 1.0;
  bool vary_appearance = false;
  double occluded_fraction = 0.0;
  double far_start_fraction = 0.0;
};
std::vector<LipTrainingSample> RenderLipTrainingSamples(const FaceModel& generic,
                                                        const LipDataOptions& options);

}  // namespace facecast::capture::face
