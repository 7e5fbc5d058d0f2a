// 2D lip landmarks from the colour image: a supervised-descent regressor (Xiong & De la Torre 2013,
// "SDM"). From a start shape s_0 (the model's landmarks projected at the previous frame's weights),
// each stage k updates s_{k+1} = s_k + R_k phi(s_k) + r_k, where phi(s) concatenates a HOG-style
// descriptor around each landmark (grey-level gradients, `cells` x `cells` cells of `cell_px`
// pixels, 8 unsigned orientation bins with linear binning, each landmark's descriptor
// L2-normalised) and R_k, r_k are learned by ridge regression on the project's own synthetic
// renders.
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
};

struct LipTrainingOptions {
  LipFeatureOptions features;
  int stages = 4;
  double ridge = 10.0;  // Ridge penalty on R_k, in units of 1e-3 x the number of samples.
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
  void Predict(const cv::Mat& bgr, const std::vector<Eigen::Vector2f>& start,
               std::vector<Eigen::Vector2f>* out);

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
  Eigen::VectorXf phi_;    // Scratch: D.
  Eigen::VectorXf delta_;  // Scratch: 2L.
};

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
struct LipDataOptions {
  int images = 400;
  std::uint64_t first_identity = 1000;
  int starts_per_image = 3;
  double weight_noise = 0.15;
  double pixel_noise = 1.0;
  double jitter_mm = 1.0;
  double jitter_deg = 1.0;
};
std::vector<LipTrainingSample> RenderLipTrainingSamples(const FaceModel& generic,
                                                        const LipDataOptions& options);

}  // namespace facecast::capture::face
