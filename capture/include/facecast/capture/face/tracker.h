// Per-frame lower-face tracking against a (personalised) blendshape model v(x) = b0 + B x, x in
// [0,1]^20 (the 20 lower-face channels, kChannels order from kFirstLowerChannel).
//
// Start: LockPose() finds the headset pose on the first frame and locks it (the camera is fixed to
// the head). A headset sits a few mm and degrees differently at every wearing, and its camera sees
// only the lower face, so one ICP from the nominal pose lands in wrong minima; instead it runs a
// coarse search over plausible seats (3^6 head-frame offsets about the mouth centre, +-lock_search
// mm and degrees, 8 robust ICP steps each on a few hundred model vertices), refines the best few
// with all visible vertices (robust point-to-plane ICP with projective association into the depth
// map, Geman-McClure weights, a gate shrinking 10 -> 3 mm) and alternates pose and weights twice,
// so an expression on the first frame does not bend the pose. It reports how sure it is: the
// inlier RMSE and the margin to the best distinct runner-up pose (LockSummary); when unsure every
// frame's flags carry kLowerFaceLost. After the lock, every frame refines the pose by one
// recursive Gauss-Newton step over the surface samples (at the weights just fitted) and points no
// channel moves, accumulating information over ~pose_memory_frames: one frame's depth noise moves
// the pose by a few tenths of a mm and degree, which is enough to read mouthLowerDown at 0.1. Every
// frame, Track() takes `gauss_newton_iterations` steps of
//
//   min_x  (E / N) sum_i rho(n_i(x)^T (p_i(x) - q_i)) / sd^2  +  sum_j ||pi(p_j(x)) - u_j||^2 /
//   sl^2
//          + ||x - x_pred||^2 / st^2 + ||x||^2 / sp^2 + c sum_k x_k    subject to 0 <= x <= 1
//
// where p_i(x) = R v_i(x) + t are model surface points in the camera frame, q_i the depth point
// they project onto (projective association; pairs further apart than max_depth_gap_m are dropped),
// n_i(x) the model normal at the step's weights (normalize(n_i + dN_i x), each channel's turn of
// the normal taken at the lock: with the neutral's normal a jaw opening centimetres measures the
// residual along the wrong direction; TrackerOptions::sample_normals), u_j the 2D lip landmarks
// (optional), pi the pinhole projection, E / N the
// depth term's weight per sample (TrackerOptions::depth_equivalent_samples over the N placed) and
// x_pred the previous weights (plus their velocity with temporal_velocity_gain). Each step is a
// 20-variable box QP (box_qp.h, active set) warm-started from the previous frame. What is shown,
// TrackResult::weights, is x through a causal One-Euro filter (one_euro.h; output_min_cutoff_hz).
// Optionally (TrackerOptions::correctives, off by default) each confident frame's residual teaches
// on-the-fly correctives of b0 and the expressions at the samples (correctives.h).
// Track() allocates nothing (buffers are sized in Create; tested with a counting allocator).
// Thread-safety: one tracker per thread.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "facecast/capture/face/box_qp.h"
#include "facecast/capture/face/correctives.h"
#include "facecast/capture/face/face_model.h"
#include "facecast/capture/face/head_frame.h"
#include "facecast/capture/face/icp.h"
#include "facecast/capture/face/one_euro.h"
#include "facecast/capture/face/rgbd.h"
#include "facecast/shared/channels.h"
#include "facecast/shared/frame.h"
#include "facecast/shared/options.h"

namespace facecast::capture::face {

inline constexpr int kTrackedCount = kLowerChannelCount;
using TrackedWeights = Eigen::Matrix<double, kTrackedCount, 1>;

class LipRegressor;

struct TrackerOptions {
  // Surface points in the depth term (spread by projected area). 1600 rather than 800 halves the
  // variance depth noise puts on the weights, which the [0, 1] bounds turn into a positive mean on
  // a still face (true-rig neutral at the exact pose: 0.025 at 800, 0.017 at 2400;
  // capture/face/README.md). It does not move the balance against the priors: see below.
  int max_samples = 1600;
  int gauss_newton_iterations = 3;  // Re-associations per frame.
  double max_depth_gap_m = 0.008;   // Association rejected beyond this point-to-point distance.
  // sd: the sensor's depth error per pixel (the renders' is 0.6 mm; 1 mm is a consumer sensor's at
  // 15 cm).
  double depth_sigma_m = 0.001;
  // The depth term weighs as this many independent samples at depth_sigma_m however many are
  // placed: each of the N samples counts depth_equivalent_samples / N (N = the samples placed at
  // the lock, not those associated in a frame, so a frame that sees less says less). The samples
  // are not independent (neighbours share pixels and the model's error is smooth over the
  // surface), so more of them sample the same evidence more densely; they lower the noise's
  // variance on the weights without outweighing the priors. 800 at 1 mm is the balance the
  // temporal, prior and activation terms were set against (at 1600 samples it is what the former
  // default of 1600 samples at 1.41 mm gave; at 1600 samples at 1 mm without it a personalised
  // facecap_plain tracked at RMSE 0.156 instead of 0.117, capture/face/README.md).
  double depth_equivalent_samples = 800.0;
  double robust_scale_m = 0.0025;  // Geman-McClure scale of the depth residuals; 0 = least squares.
  // sl: lip landmark error. The lip regressor finds our own renders' lips to ~1.4 px but real
  // heads' 4-7 px off (the facecap heads, issue 9): trusting it at 2 px made a personalised real
  // neutral read 0.24, at 6 px 0.05 (our own faces: mean error 0.072 -> 0.075). A user is a real
  // head, so `track`, `run` and `enrol` all start here.
  double landmark_sigma_px = 6.0;
  // Geman-McClure scale of each landmark's reprojection residual (px; 0 = least squares): a
  // landmark that lands much further than this from where the depth-fitted model puts it (the
  // regressor off the lips, or a personal model whose landmark does not move as the person's
  // does) loses its pull instead of dragging the weights. Measured in capture/face/README.md
  // ("What the lips could add").
  double landmark_robust_px = 0.0;
  // st: how far a weight may land from its prediction for this frame (the temporal prior).
  double temporal_sigma = 0.35;
  // The prediction: the last frame's weights plus their velocity v, an exponential average of the
  // per-frame changes, v <- (1 - h) v + h (x_t - x_{t-1}) with h = temporal_velocity_gain (a
  // constant-velocity model, as Weise et al. 2011 use); 0 = the last weights (a first-order prior,
  // which makes a tight st lag behind every motion).
  double temporal_velocity_gain = 0.0;
  // A One-Euro filter (one_euro.h) on TrackResult::weights, causal, per channel: cutoff
  // output_min_cutoff_hz + output_beta * |smoothed speed, weight/s|, so a still channel's noise is
  // smoothed hard and a moving one follows with little lag. The fit's own state (TrackResult::x,
  // the next frame's start and prediction) is not filtered. Lower-face mode only; 0 = off.
  // Measured (capture/face/README.md, "Temporal coherence"; true rigs of both facecap heads, three
  // wearings each): mean correlation 0.82 / 0.87 -> 0.89 / 0.92 and RMSE 0.029 / 0.027 -> 0.027 /
  // 0.025 for a delay of half a frame (18 ms at 30 fps). A tight temporal_sigma (0.1) instead reads
  // 0.88 / 0.90 at twice that delay on average and up to 3 frames on the weakly seen channels.
  double output_min_cutoff_hz = 3.0;
  double output_beta = 20.0;
  double output_speed_cutoff_hz = 1.0;  // Of the speed estimate that drives the cutoff.
  double prior_sigma = 0.4;  // sp: pull of every weight towards 0 (depth alone is ambiguous).
  // A constant cost per unit of every weight (an L1 prior; with x >= 0 it is linear): zero-mean
  // depth noise no longer holds a still channel above 0 (the bounds clip its negative half), at the
  // price of reading active channels lower (activation_cost times their row of the inverse
  // information: nothing for jawOpen, 0.02 for mouthLowerDown on facecap through the lip channels'
  // correlations). Objective units (depth residual^2 / sd^2). Lower-face mode only.
  double activation_cost = 1.0;
  int lock_icp_iterations = 20;        // Refinement ICP steps per candidate; 0 = keep the guess.
  double lock_icp_distance_m = 0.010;  // Starting association gate of the refinement.
  double lock_search_mm = 5.0;         // Coarse search: +-this translation per head axis...
  double lock_search_deg = 5.0;        // ...and +-this rotation per axis; 0 = nominal start only.
  double lost_confidence = 0.3;        // Frame confidence below this flags kLowerFaceLost.
  int pose_memory_frames = 100;  // After the lock, the pose is refined every frame from the last
                                 // ~this many frames (0 = locked for good).
  // The headset body is fixed to its camera: its lower rim is the plane camera y = -rim_up_m of the
  // model's head frame (FindHeadFrame: the model's stored rim, FaceModel::headset_rim_up_m, else
  // the nose-tip rule). With a margin >= 0, depth at or above it less the margin is taken as the
  // headset's inside and partners nothing, and model points there are not sampled; negative = off.
  // The body's underside lies in that plane to a fraction of a mm (depth noise moves its camera y
  // by ~0.2 mm at the rim), so 0.5 mm takes it all and almost no face. Kept, the Geman-McClure
  // weights do not discount it enough: it biased the pose refinement by ~0.05 mm, which read
  // mouthLowerDown 0.04 on a true-rig neutral (capture/face/README.md). Head-mounted mode only.
  double rim_margin_m = 0.0005;
  // Full-face mode (enrolment, `facecast-capture enrol`: the camera outside the headset sees the
  // whole face): all 28 channels are fitted jointly, the upper ones too, on samples of everything
  // any channel moves; TrackResult::weights then carries the upper face as well. Off: the 20
  // lower-face channels (the head-mounted camera sees nothing above the headset's rim).
  bool full_face = false;
  // On-the-fly correctives (correctives.h; lower-face mode, after a LockPose): the depth residual
  // the blendshapes leave is learned as smooth corrections of b0 and of the expressions at the
  // depth samples, apart from the blendshapes' span, and the next frames track with them. Off
  // (correctives.basis_size 0) until measured better (capture/face/README.md, "Tracking").
  CorrectivesOptions correctives;
  // How the depth term's normal at each sample follows the expression. "linear" (default):
  // normalize(n + sum_c x_c dn_c), dn_c each channel's turn of the normal at full weight (taken at
  // the lock), re-evaluated at every Gauss-Newton step, in the residual and in its Jacobian.
  // "neutral": the neutral's normal at any weights, as before issue 9's fix: once the jaw opens
  // centimetres the surface turns (true rigs over the range-of-motion take: 17 % of the samples
  // by more than 10 degrees) and the residual is measured along the wrong direction. "exact": the
  // posed mesh's normals recomputed every step, the reference (no better than linear, slower).
  // Measured (capture/face/README.md, true rigs over `alex_rom_3.csv`, three wearings per head):
  // RMSE 0.1425 -> 0.0907, correlation 0.706 -> 0.867; `facial.csv` unchanged.
  std::string sample_normals = "linear";
  BoxQpOptions qp;
  // The fields a user tunes, as `track`'s flags (src/tracker_options.cc).
  void Register(OptionsItf* opts);
  bool IsValid(std::string* why) const;
};

struct TrackResult {
  // Lower channels = x (through the output filter when TrackerOptions::output_min_cutoff_hz > 0);
  // upper channels 0, or in full-face mode the fitted upper face.
  std::array<float, kChannelCount> weights{};
  TrackedWeights x = TrackedWeights::Zero();  // The fit's own weights (never output-filtered).
  double rms_residual_m = 0.0;   // Point-to-plane RMS over the associated samples, last step.
  double landmark_rms_px = 0.0;  // Reprojection RMS of the landmarks (0 without landmarks).
  double confidence = 0.0;       // In [0, 1]: associated fraction x residual quality.
  int associated = 0;            // Samples with a depth partner in the last step.
  int qp_iterations = 0;         // Active-set steps, summed over the Gauss-Newton steps.
  // FrameFlag bits (shared/frame.h) for the frame: kLowerFaceLost when the pose is unsure or the
  // frame's confidence is below lost_confidence; kLipsNotFound when it was fitted without lip
  // landmarks (none given, e.g. the regressor's confidence was below kMinLipConfidence).
  std::uint8_t flags = 0;
};

// How LockPose() found the pose, and how sure it is.
struct LockSummary {
  int starts = 0;             // Coarse-search starts tried.
  double inlier_rmse = 0.0;   // Of the chosen pose, metres (inliers: |residual| < 3 mm).
  double fitness = 0.0;       // Inlier samples / samples that land on depth.
  double cost = 0.0;          // Robust cost of the chosen pose (mean truncated squared residual).
  double runner_up_cost = 0;  // The best pose more than 2 mm / 2 degrees away (0 = none).
  double confidence = 0.0;    // In [0, 1]; below 0.5 the lock is unsure.
  bool unsure = true;
};

// The nominal headset pose: the camera `distance_m` in front of the model's mouth centre on the
// head's own forward axis (FindHeadFrame), looking back (camera x = the subject's left, y = down).
// The synthetic camera renders from it (composed with its seat offset).
Eigen::Isometry3f NominalCameraFromModel(const FaceModel& model, double distance_m = 0.15);
// The same from a head frame, with the headset moved on the head by `seat` (head frame).
Eigen::Isometry3f NominalCameraFromHead(
    const HeadFrame& head, double distance_m = 0.15,
    const Eigen::Isometry3f& seat = Eigen::Isometry3f::Identity());

class FaceTracker {
 public:
  // `model` holds b0 (neutral) and B (the lower-face expressions); its landmarks (if any) are the
  // vertices the 2D lip features refer to, in order.
  static Result<std::unique_ptr<FaceTracker>> Create(
      const FaceModel& model, const CameraIntrinsics& intrinsics,
      const Eigen::Isometry3f& camera_from_model_guess, const TrackerOptions& options);

  // Point-to-plane ICP of the model (at the current weights) against the frame's depth; locks the
  // result as the camera pose and re-selects the samples visible from it.
  IcpResult LockPose(const RgbdFrame& frame);
  const LockSummary& lock_summary() const { return lock_; }

  // One frame. `landmarks` (pixels, model.landmarks order) may be null: the lips were not found,
  // the fit runs on depth alone and out->flags has kLipsNotFound. Never fails on content: a
  // frame without usable depth gives confidence 0 and keeps the previous weights.
  void Track(const RgbdFrame& frame, const std::vector<Eigen::Vector2f>* landmarks,
             TrackResult* out);

  void Reset();  // Weights back to 0 (the next frame is not warm-started).
  const Eigen::Isometry3f& camera_from_model() const { return camera_from_model_; }
  int sample_count() const { return static_cast<int>(samples_.size()); }
  int landmark_count() const { return static_cast<int>(landmark_vertices_.size()); }
  // Landmark pixels of the model at weights x under the locked pose (for the regressor's start
  // shape).
  void ProjectLandmarks(const TrackedWeights& x, std::vector<Eigen::Vector2f>* out) const;

  // Where the depth samples lie on the mesh (a triangle's vertices and barycentric coordinates),
  // in sample order, and the on-the-fly correctives learned over them since the last LockPose
  // (inactive when TrackerOptions::correctives is off). The correctives live at the samples: a new
  // lock (LockPose) places new samples and starts them again; Reset() keeps them.
  struct SurfacePoint {
    std::array<std::uint32_t, 3> vertices{};
    Eigen::Vector3f barycentric = Eigen::Vector3f::Zero();
  };
  const std::vector<SurfacePoint>& sample_points() const { return sample_points_; }
  const OnlineCorrectives& correctives() const { return correctives_; }

 private:
  FaceTracker() = default;
  void SelectSamples();
  void SetUpCorrectives();  // After a lock: the basis over the samples placed.
  void LearnCorrectives(const RgbdFrame& frame, const TrackResult& result);
  // `previous` (the last frame's weights) given: the lower-face path, joint with the weights.
  void RefinePose(const RgbdFrame& frame, const TrackedWeights* previous = nullptr);
  // Full-face mode (tracker_full_face.cc): the samples of everything any channel moves, and the
  // joint 28-channel fit.
  void SelectFullFaceSamples(const std::vector<char>& usable,
                             const std::vector<Eigen::Vector2f>& pixel);
  void TrackFullFace(const RgbdFrame& frame, const std::vector<Eigen::Vector2f>* landmarks,
                     TrackResult* out);
  struct FullSample {
    Eigen::Matrix<float, 3, kChannelCount> c;  // R * B_i, all channels.
    Eigen::Vector3f p0;
    Eigen::Vector3f n;
    Eigen::Matrix<float, 3, kChannelCount> dn;  // The normal's change per unit weight.
  };
  std::vector<FullSample> full_samples_;
  std::vector<FullSample> full_landmark_samples_;
  Eigen::Matrix<double, kChannelCount, 1> full_x_ = Eigen::Matrix<double, kChannelCount, 1>::Zero();
  struct Sample {
    Eigen::Matrix<float, 3, kTrackedCount> c;   // R * B_i.
    Eigen::Vector3f p0;                         // R * b0_i + t.
    Eigen::Vector3f n;                          // R * normal_i.
    Eigen::Matrix<float, 3, kTrackedCount> dn;  // The normal's change per unit weight.
  };
  // The samples' normals at weights x (TrackerOptions::sample_normals "exact"): the mesh posed
  // at x in the model frame, its normals, interpolated at the samples and turned into the camera
  // frame; into exact_normals_ (buffers sized at the lock).
  void UpdateExactNormals(const Eigen::Matrix<float, kTrackedCount, 1>& x);
  std::vector<Eigen::Matrix<float, 3, kChannelCount>> normal_rates_;  // Per vertex, model frame.
  int normal_model_ = 0;                                              // tracker_fit::NormalModel.
  std::vector<Eigen::Vector3f> exact_normals_;                        // Per sample.
  std::vector<Eigen::Vector3f> posed_positions_;
  std::vector<Eigen::Vector3f> posed_normals_;
  std::vector<std::uint32_t> exact_vertices_;   // Vertices whose normals the samples use.
  std::vector<std::uint32_t> exact_triangles_;  // Triangles touching them.
  std::vector<std::uint32_t> exact_posed_;      // Vertices of those triangles.
  FaceModel model_;
  CameraIntrinsics k_;
  TrackerOptions options_;
  Eigen::Isometry3f camera_from_model_ = Eigen::Isometry3f::Identity();
  std::vector<Sample> samples_;
  std::vector<int> landmark_vertices_;
  std::vector<Sample> landmark_samples_;
  std::vector<Sample> rigid_samples_;        // Surface points no lower-face channel moves.
  std::vector<SurfacePoint> sample_points_;  // Of samples_, in order.
  OnlineCorrectives correctives_;
  std::vector<float> corrective_residual_, corrective_weight_;  // Per sample, sized at the lock.
  Eigen::MatrixXd corrective_delta_;
  int corrective_frames_ = 0;  // Frames learned since the last update was applied.
  Eigen::Matrix<double, 6, 6> pose_information_ = Eigen::Matrix<double, 6, 6>::Zero();
  TrackedWeights x_ = TrackedWeights::Zero();
  TrackedWeights velocity_ = TrackedWeights::Zero();  // Of x_ per frame (temporal prediction).
  OneEuroFilter<kTrackedCount> output_filter_;        // TrackerOptions::output_min_cutoff_hz > 0.
  HeadFrame head_;
  float rim_y_ = -1e9f;  // Camera y below which (smaller y = higher up) is the headset body.
  LockSummary lock_;
  bool locked_ = false;
};

// The lips of `frame` for the tracker: the regressor started from the landmarks projected at
// `last` (the previous result's weights), as LipStart::kTracked. Returns `marks` when the regressor
// is confident
// (>= kMinLipConfidence), else nullptr: the frame is then fitted on depth alone and flagged
// kLipsNotFound. `start` and `marks` are the caller's scratch, so a frame allocates nothing.
const std::vector<Eigen::Vector2f>* FindLips(const FaceTracker& tracker, LipRegressor& lips,
                                             const RgbdFrame& frame, const TrackedWeights& last,
                                             std::vector<Eigen::Vector2f>* start,
                                             std::vector<Eigen::Vector2f>* marks);

}  // namespace facecast::capture::face
