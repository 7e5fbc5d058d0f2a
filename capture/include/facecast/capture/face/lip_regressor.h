// 2D lip landmarks from the colour image: a supervised-descent regressor (Xiong & De la Torre 2013,
// "SDM"). From a start shape s_0 (the model's landmarks projected at the previous frame's weights),
// each stage k updates s_{k+1} = s_k + R_k phi(s_k) + r_k, where phi(s) concatenates a HOG-style
// descriptor around each landmark (grey-level gradients, `cells` x `cells` cells of `cell_px`
// pixels, 8 unsigned orientation bins with linear binning, each landmark's descriptor
// L2-normalised) and R_k, r_k are learned by ridge regression on the project's own synthetic
// renders. Scale-normalised (format version 3): the patches are sampled (bilinear) at a spacing of
// s x the stage's patch scale pixels and the updates are in units of s, where s is the start
// shape's size (RMS distance from its centroid) over the training starts' mean size, so a mouth
// twice as large in pixels sees the same descriptors and gets twice the step; the patch scale
// falls from coarse (first stage) to fine (last), so the first stages see further. A verifier
// (ridge regression from the descriptor at the result to the landmark error) gives a confidence, so
// the tracker can fall back to depth alone when the lips are not found.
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
  // The start is as a tracker following the previous frame gives it (LipDataOptions'
  // near_start_fraction): what the near cascade is trained on.
  bool near_start = false;
};

struct LipTrainingOptions {
  LipFeatureOptions features;
  int stages = 4;
  // The near cascade (LipStart::kTracked): stages trained on the near-start samples alone
  // (LipTrainingSample::near_start), at patch scale 1, with their own ridge penalty. 0: none.
  int near_stages = 0;
  double near_ridge = 50.0;
  // A verifier of the near cascade's own, trained on each sample's result through the cascade its
  // start calls for (near starts through the near one, the others through the full one). false:
  // the near cascade's results are judged by the full cascade's verifier (capture/face/README.md,
  // "Two cascades, measured").
  bool near_verifier = false;
  // Patch spacing of the first stage, falling geometrically to 1 at the last (coarse to fine).
  double first_patch_scale = 1.0;
  // Descriptors and steps relative to the start shape's size (false: in pixels, as version 2).
  bool normalise_scale = true;
  double ridge = 10.0;  // Ridge penalty on R_k, in units of 1e-3 x the number of samples.
  // Confidence: predicted mean landmark error <= good_px -> 1, >= bad_px -> 0, linear between.
  double good_px = 3.0;
  double bad_px = 9.0;
  double failure_px = 12.0;  // The error a lips_hidden sample counts as (errors capped at it).
  // The edge verifier (version 4): the fit's error predicted from how each landmark sits on the
  // image's edges across the lip outline (EdgeFeatures), not from what the lips look like, so it
  // ranks fits on lips unlike the training renders' too; the descriptor verifier then only says
  // whether there are lips at all. false: the descriptor verifier alone (version 3).
  bool edge_verifier = false;
};

// Where Predict's start shape comes from. kUnknown: anywhere within the training starts' far
// spread (a new face, a lost track): the full cascade, coarse to fine. kTracked: a tracker
// following the previous frame (its pose locked, the landmarks projected at the last weights,
// about a pixel off): the near cascade, trained on that start distribution alone, so that a
// start that is already right stays right (the full cascade's first stages, trained to make
// large steps, move it by their own error). A regressor without a near cascade (files before
// version 4) uses the full cascade for both.
enum class LipStart { kUnknown, kTracked };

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
                std::vector<Eigen::Vector2f>* out, LipStart from = LipStart::kUnknown);
  // The verifier's predicted mean landmark error of the last Predict(), pixels (0 without one).
  float predicted_error_px() const { return predicted_error_px_; }
  // The descriptor verifier's predicted error (px) with the landmarks at `shape`, no descent: the
  // verifier of the cascade `from` calls for (0 without one), its patches scaled by the size of
  // `size_from` (Predict's start; null: `shape` itself), so at Predict's result and start it is
  // Predict's own prediction (without an edge verifier). Lets a caller probe the verifier's
  // response around a result (capture/face/README.md, "What ranks fits on real lips").
  // Allocation-free.
  float VerifierError(const cv::Mat& bgr, const std::vector<Eigen::Vector2f>& shape,
                      LipStart from = LipStart::kUnknown,
                      const std::vector<Eigen::Vector2f>* size_from = nullptr);
  bool has_verifier() const { return verifier_.size() > 0; }
  bool has_edge_verifier() const { return edge_verifier_.size() > 0; }

  int landmark_count() const { return landmarks_; }
  int stage_count() const { return static_cast<int>(stages_.size()); }
  int near_stage_count() const { return static_cast<int>(near_stages_.size()); }

  // The descriptor phi(s) (landmark_count() * dims_per_landmark values) of `shape` in `bgr`.
  static void Features(const cv::Mat& bgr, const std::vector<Eigen::Vector2f>& shape,
                       const LipFeatureOptions& options, float* out);
  // The same, sampled bilinearly every `spacing` pixels (gradients over +-spacing) around each
  // landmark's exact position: the descriptor of the image scaled by 1 / spacing.
  static void ScaledFeatures(const cv::Mat& bgr, const std::vector<Eigen::Vector2f>& shape,
                             const LipFeatureOptions& options, float spacing, float* out);
  // How the 18 lip landmarks `shape` sit on the edges of `bgr` (kEdgeFeatureCount values in
  // [0, 1]): per landmark of the lip outline (2-11) and the lip line (12-17) the vertical
  // grey-level gradient on +-4 samples every `scale` pixels; averaged over each group, the
  // distance of the strongest edge from the landmark (over 4) and the gradient at the landmark
  // over the strongest one. No appearance is learnt from it. Allocation-free.
  static constexpr int kEdgeLandmarks = 18;
  static constexpr int kEdgeFeatureCount = 2;
  static void EdgeFeatures(const cv::Mat& bgr, const std::vector<Eigen::Vector2f>& shape,
                           float scale, float* out);
  // The size the descent normalises by: RMS distance of `shape` from its centroid, pixels.
  static float ShapeSize(const std::vector<Eigen::Vector2f>& shape);
  // The training starts' mean ShapeSize (0: a version-2 file, in pixels).
  float reference_size_px() const { return reference_size_px_; }

 private:
  LipRegressor() = default;
  struct Stage {
    float patch_scale = 1.0f;  // Sample spacing in units of the shape's scale.
    Eigen::MatrixXf r;         // 2L x D.
    Eigen::VectorXf offset;    // 2L.
  };
  // phi at `shape` for a stage of `patch_scale` and a shape of `scale` (version 2: pixels).
  void StageFeatures(const cv::Mat& bgr, const std::vector<Eigen::Vector2f>& shape,
                     float patch_scale, float scale, float* out) const;
  LipFeatureOptions features_;
  int landmarks_ = 0;
  std::vector<Stage> stages_;
  std::vector<Stage> near_stages_;  // LipStart::kTracked's cascade (version 4; may be empty).
  float reference_size_px_ = 0.0f;  // 0: not scale-normalised (version 1 and 2 files).
  Eigen::VectorXf verifier_;        // D weights + bias (D + 1); empty: no verifier.
  float good_px_ = 2.0f, bad_px_ = 6.0f;
  // Edge verifier: kEdgeFeatureCount weights + bias (empty: none). With it the
  // descriptor verifier only vetoes: a predicted error >= hidden_px_ means the lips are hidden.
  Eigen::VectorXf edge_verifier_;
  float hidden_px_ = 0.0f, near_hidden_px_ = 0.0f;
  Eigen::VectorXf near_verifier_;  // The near cascade's verifier (D + 1; empty: verifier_).
  Eigen::VectorXf edge_phi_;       // Scratch.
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

#include <filesystem>
#include <string>

#include "facecast/capture/face/face_model.h"

namespace facecast::capture::face {

// Training data from the project's own renders: random identity (avatar `first_identity + i` of the
// generated model), random lower-face expression (each channel active with probability 0.3),
// lighting and noise of the synthetic camera, small head jitter. Start shapes are the model's
// landmarks at weights perturbed by `weight_noise` (what the tracker's previous frame gives),
// projected through the camera's pose (which does not know the jitter), plus `pixel_noise`.
//
// With `vary_appearance`, every image also gets its own appearance, wider than the avatars'
// (capture/face/README.md, "Appearance"): a skin tone across the Fitzpatrick range with a hue
// jitter; a lip colour from none (the skin's own) through pale and natural to lipsticks and dark;
// a per-pixel procedural skin texture (pores, fine grain, freckles, blotches) and for some a
// stubble shadow; light from any direction in front (ambient 0.1-0.6, directional 0.3-1.0),
// specular highlights on some; camera gain 0.55-1.6, noise 1-6 steps, blur up to 0.9 px, a fifth
// nearly grey; the headset body on half of them, seated +-3 mm / +-3 degrees.
// `occluded_fraction` of the images get an occluder (a shaded skin-coloured blob, like a hand or a
// microphone) over most of the mouth and `far_start_fraction` of the start shapes are off by 8-16
// px: samples the descent is not trained on (`verifier_only`; occluded ones `lips_hidden`), from
// which the regressor learns to say when it has not found the lips.
struct LipDataOptions {
  int images = 400;
  std::uint64_t first_identity = 1000;
  int starts_per_image = 3;
  double weight_noise = 0.15;
  // The fraction of start shapes that are near, as a tracker following the previous frame gives
  // them (its pose locked on the head: 0.7-0.9 px off on the facecap heads' true rigs): projected
  // through the head's true pose (jitter included), weights off by N(0, near_weight_noise), half
  // the pixel noise. Teaches the descent to leave a right start where it is.
  double near_start_fraction = 0.0;
  double near_weight_noise = 0.03;
  // Of the occluded images, the fraction whose occluder is 2-5 parallel bars at any angle
  // (fingers, a pen) instead of a smooth blob: edges across the mouth that are not lips.
  double barred_occluder_fraction = 0.0;
  double pixel_noise = 1.0;
  double jitter_mm = 1.0;
  double jitter_deg = 1.0;
  bool vary_appearance = false;
  // With vary_appearance, the fraction of images that get it (the others keep the avatar's own
  // appearance and the camera's default light): keeps the common case well represented.
  double varied_fraction = 1.0;
  double occluded_fraction = 0.0;
  double far_start_fraction = 0.0;
  // Generated people only: the fraction whose lips get a random shape beyond the identity fields
  // (mouth width 0.8-1.15x, upper lip 0.7-1.5x and lower lip 0.55-1.2x as high, pushed out or
  // drawn in by up to 2.5 / 2 mm, a cupid's bow up to 1.2 mm), and the lower-face expressions
  // scaled by a random factor in [1, max_expression_scale] per image (real rigs' ARKit targets
  // open the mouth further than the generator's). The defaults leave the data as they were.
  double lip_shape_fraction = 0.0;
  double max_expression_scale = 1.0;
};
std::vector<LipTrainingSample> RenderLipTrainingSamples(const FaceModel& generic,
                                                        const LipDataOptions& options);

// A head other than the generated ones to render lip samples of: any ARKit-named glTF head (a
// user's own scan), its albedo texture if it has one, and its 18 lip landmarks.
// By default they are defined on its own geometry and albedo (FindLipLandmarks, lip_landmarks.h;
// as vertices, as the tracker uses them: the renders' truth is those vertices' projections).
// kTransfer is the older definition (the nearest vertices to the generated face's landmarks,
// TransferLipLandmarks), kept to compare; kGeometry falls back to it, and says so in
// `landmarks_from`, when the head has no mouth opening.
enum class LipLandmarkDefinition { kGeometry, kTransfer };
struct LipHead {
  std::string name;            // The file name, for reports.
  FaceModel model;             // With landmarks.
  cv::Mat texture;             // Linear RGB (CV_32FC3) or empty.
  std::string landmarks_from;  // "geometry" or "transfer".
};
Result<LipHead> LoadLipHead(const FaceModel& generic, const std::filesystem::path& glb,
                            LipLandmarkDefinition definition = LipLandmarkDefinition::kGeometry);

// `options.images` renders of `head`, as RenderLipTrainingSamples renders generated people but with
// the head's own shape and targets (random lower-face weights over the channels it has) and its own
// texture. `options.first_identity` seeds the weights, lighting and noise (a head has one
// identity); with `vary_appearance` its colours are tinted towards a random skin tone (the tint's
// strength random, so some keep their own colour), and it gets the lighting, highlights and camera
// of the generated people; occluders and far starts as there.
std::vector<LipTrainingSample> RenderLipHeadSamples(const LipHead& head,
                                                    const LipDataOptions& options);

// How a regressor does on labelled samples (held-out renders): landmark error at the start and
// the result (mean and 90th percentile over the samples whose lips are visible), the confidence
// (mean; fraction found, >= kMinLipConfidence) and how well it separates good fits from bad ones.
// Samples with near_start are predicted as LipStart::kTracked (as FindLips does), the others as
// kUnknown.
struct LipEvaluation {
  int samples = 0;             // Lips visible.
  int hidden = 0;              // Lips hidden (lips_hidden).
  double start_px = 0.0;       // Mean start error, visible.
  double mean_px = 0.0;        // Mean result error, visible.
  double p90_px = 0.0;         // 90th percentile of the result error, visible.
  double confidence = 0.0;     // Mean confidence, visible.
  double found = 0.0;          // Fraction of visible samples found.
  double hidden_found = 0.0;   // Fraction of hidden samples (wrongly) found.
  double found_mean_px = 0.0;  // Mean result error of the visible samples found (0 if none).
  // Area under the ROC curve of the confidence: for a fit within `good_fit_px` against one beyond
  // it (visible samples; NaN without both), and for a visible sample against a hidden one (NaN
  // without both). 1 = perfect ranking, 0.5 = chance.
  double fit_auc = 0.0;
  double hidden_auc = 0.0;
  double good_fit_px = 4.0;
  // The systematic part of the error: HeldOffsetPx of the visible samples' signed errors (a
  // landmark the regressor always puts 3 px left of the truth counts 3 px here, however noisy it is
  // otherwise; the noise does not count, however few the samples).
  double bias_px = 0.0;
  // The mean error once each landmark's mean signed error is subtracted: what is left when the
  // landmarks' definitions differ by a constant offset (personalize re-picks the landmark
  // vertices where the regressor finds the lips, which absorbs such an offset).
  double debiased_px = 0.0;
};
LipEvaluation EvaluateLipRegressor(LipRegressor& regressor,
                                   const std::vector<LipTrainingSample>& samples,
                                   double good_fit_px = 4.0);

// The held (systematic) part of per-sample landmark errors `residuals` (each sample's result less
// its truth, one vector per landmark; all the same size): the RMS over the landmarks of each
// one's mean error, estimated without the noise. The length of a mean over n samples is inflated
// by the noise (its square by 2 sigma^2 / n per landmark: 2.2 px where 0.7 px is held on 40 real
// renders, capture/face/README.md "What ranks fits on real lips"); the dot product of the means of
// two halves (even and odd samples), whose noise is independent, is not. 0 with fewer than two
// samples or a held part the noise hides entirely.
double HeldOffsetPx(const std::vector<std::vector<Eigen::Vector2f>>& residuals);

// The probability that a random positive scores above a random negative (ties count a half): the
// area under the ROC curve; NaN when either set is empty.
double RocAuc(const std::vector<double>& positives, const std::vector<double>& negatives);

}  // namespace facecast::capture::face
