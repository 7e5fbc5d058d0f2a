// Personalisation, once per person, from a neutral RGB-D capture:
//   1. rigid alignment of the mean face to the depth points (point-to-plane ICP, icp.h), from the
//      nominal headset pose;
//   2. fit of the identity model: b0 = mean + U a, minimising point-to-plane distances to the
//      depth points plus ||a||^2 (regularised least squares, a ~ N(0, I)), jointly with the pose
//      and optionally a global scale (Levenberg-Marquardt rounds with renewed correspondences);
//   3. non-rigid refinement of b0 to the depth points (Li et al. 2013 after their morphable-model
//      fit): per-vertex displacements minimising point-to-plane distances plus a bi-Laplacian
//      (||L d||^2) smoothness term, over the vertices the camera sees (RefineNeutral); with the
//      neutral colour frames and a lip regressor (PersonalizeOptions::lips), b0's lip landmark
//      vertices are also pulled to where the lips are in the images (LipLineTargets);
//   4. deformation transfer (Sumner & Popovic 2004) of the generic expressions onto b0 (B).
// The result is saved per user as FACE.model (format in capture/face/README.md), atomically.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "facecast/capture/face/face_model.h"
#include "facecast/capture/face/icp.h"
#include "facecast/capture/face/rgbd.h"

namespace facecast::capture::face {

struct PersonalFace {
  FaceModel model;  // b0 in neutral, B in expressions; no identity basis.
  Eigen::Isometry3f camera_from_model =
      Eigen::Isometry3f::Identity();  // From the personalisation ICP.
  std::vector<double> identity;       // The fitted identity coefficients a.
  double icp_fitness = 0.0;
  double icp_inlier_rmse_m = 0.0;
};

Status SavePersonalFace(const PersonalFace& face, const std::filesystem::path& path);
Result<PersonalFace> LoadPersonalFace(const std::filesystem::path& path);
// A FACE.model, or a generic .fcface/.glb taken as it is (with the nominal headset pose).
Result<PersonalFace> LoadAnyFace(const std::filesystem::path& path);

// Non-rigid refinement of a neutral shape to depth points (step 3 above).
struct RefineOptions {
  int rounds = 5;  // Correspondences renewed per round; 0 = no refinement.
  // Weight of ||L d||^2 (L the uniform graph Laplacian of the displacements d, in units of the
  // depth sigma) against the point-to-plane terms (one per depth point, several per vertex), first
  // and last round (geometric in between: coarse to fine).
  double smoothness_first = 30.0;
  double smoothness_last = 1.0;
  double anchor = 1e-4;  // Weight of ||d||^2 per vertex: keeps what the camera never sees in place.
  double max_distance_m = 0.006;  // Depth point to the surface, for a correspondence.
  // The lip-line term (with LipLineTargets): weight of each landmark's image-plane distance (in
  // metres at its depth, per axis) to its lips' ray, in depth points (each point-to-plane term
  // weighs 1). Depth hardly sees where the lip line is; the image does.
  double lip_weight = 50.0;
  // A landmark within this of its lips (px) is not pulled (the regressor's own error on a neutral
  // is about a pixel; depth decides there); one beyond is pulled by the excess.
  double lip_deadband_px = 1.0;
  // The same along the ray (metres): the depth at a landmark's pixel pulls its vertex beyond this,
  // unless the two are over lip_depth_reach_m apart (the pixel then sees past the lips).
  double lip_depth_deadband_m = 0.0005;
  double lip_depth_reach_m = 0.005;
  // While the lip line pulls: the weight of sliding along the surface beyond the mouth.
  double lip_anchor = 1e-2;
  bool IsValid(std::string* why) const;
};

// Where the lips are in the neutral images, for the refinement's lip-line term: per landmark of
// the model (FaceModel::landmarks order), the pixel its vertex should project to (NaN: not seen).
struct LipLineTargets {
  CameraIntrinsics k;
  std::vector<Eigen::Vector2f> pixels;
  // The camera z of the face at each pixel (metres; NaN: none), what the lip line's vertex should
  // have there: the image places the lip line across the face, the depth at it along the ray.
  std::vector<float> depth_m;
};

struct NeutralRefinement {
  std::vector<Eigen::Vector3f> positions;  // The refined shape.
  double rmse_before_m = 0.0;  // RMS point-to-plane distance of the depth points, before ...
  double rmse_after_m = 0.0;   // ... and after (correspondences of the refined shape).
  // The same as robust sigmas, median |distance| / 0.6745: the bulk of the points, not the few
  // outliers (holes' edges, what the model has and the person not) that dominate an RMS.
  double robust_before_m = 0.0;
  double robust_after_m = 0.0;
  int correspondences = 0;  // Depth points matched to the refined shape.
  int vertices_seen = 0;    // Vertices with at least one depth point.
  // With LipLineTargets: the landmarks' mean distance from their targets (px), before and after.
  double lip_before_px = 0.0;
  double lip_after_px = 0.0;
};

// Refines `shape` (the vertices of `model`'s mesh; parts and triangles from `model`) so that the
// depth points, mapped by `model_from_camera`, lie on it: Gauss-Newton rounds of point-to-plane
// (the closest point on the triangles around the nearest front-facing, non-interior vertex, the
// triangle's normal, barycentric weights) plus smoothness of the displacement field; vertices that
// are the same point in `model.neutral` (the lip line) stay together. With `lips`, the landmark
// vertices are also pulled onto the rays of their pixels (options.lip_weight), the mouth's inside
// then free to follow the lips.
NeutralRefinement RefineNeutral(const FaceModel& model, const std::vector<Eigen::Vector3f>& shape,
                                const Eigen::Isometry3d& model_from_camera,
                                const std::vector<Eigen::Vector3d>& depth_points,
                                const RefineOptions& options, const LipLineTargets* lips = nullptr);

// The neutral frames and the regressor that find the lips for the refinement's lip-line term
// (PersonalizeOptions::lips). The regressor runs on every frame from b0's landmarks as the
// identity fit projects them (LipStart::kUnknown, twice, as AdaptLandmarks); the targets are the
// per-landmark medians over the frames at or above kMinLipConfidence.
class LipRegressor;
struct NeutralLips {
  LipRegressor* regressor = nullptr;  // Null: no lip-line term.
  const std::vector<RgbdFrame>* frames = nullptr;
  CameraIntrinsics k;
  int min_frames = 3;  // Fewer confident frames: no lip-line term.
};

struct PersonalizeOptions {
  int rounds = 12;               // Joint pose + identity Gauss-Newton rounds after the ICP.
  IcpOptions icp;                // Per round.
  double depth_sigma_m = 0.001;  // Point-to-plane noise in the identity fit.
  bool fit_identity = true;
  // A global scale s fitted with the identity, about the generic mouth centre c (MouthCentre):
  // b0 before its refinement is c + s (mean + U a - c), with a Gaussian prior of this standard
  // deviation on s - 1. Off by default: on our own faces scaled by 0.85 and 1.27 the size
  // components already follow the head (the transferred targets 0.97-1.02 of the truth's, with or
  // without s), and on the facecap heads s does not move what is wrong (the README's "Expressions
  // against real rigs" has the figures).
  bool fit_scale = false;
  double scale_prior_sd = 0.2;
  // > 0: no identity coefficient beyond this many standard deviations (a box on a, held by an
  // active set in each step). 0 = none, the default.
  double identity_limit_sd = 0.0;
  RefineOptions refine;  // refine.rounds = 0 keeps b0 in the identity model's span.
  bool transfer_expressions =
      true;  // Deformation transfer onto b0; false keeps the generic deltas.
  // The headset body is fixed to its camera, so its lower rim is one plane in the camera frame,
  // found in the depth by HeadsetRimFromDepth() (its underside; the nominal rim of the generic
  // face is 11 mm off on facecap_head_generic_mit and 4 mm on our seed 6). Depth at or above it,
  // less this margin, is the headset's inside, not face, and is dropped before any fit. No rim in
  // the depth (no headset body in view) drops nothing; negative never drops.
  double rim_margin_m = 0.003;
  // The lips in the neutral frames: b0's lip line is refined to where the image puts it (before
  // the expressions are transferred, so they follow). Without, b0's mouth sits where depth alone
  // leaves it: 5.6 / 6.3 mm from the real corners and lip line on facecap plain / mit.
  NeutralLips lips;
  bool IsValid(std::string* why) const;
};

struct PersonalizeResult {
  PersonalFace face;
  IcpResult icp;                   // The last alignment.
  std::vector<double> fit_rmse_m;  // Point-to-plane RMSE after each round's identity fit.
  double scale = 1.0;  // The fitted global scale s (PersonalizeOptions::fit_scale), else 1;
                       // face.identity is then a = b / s, the coefficients before scaling.
  // b0's RMS point-to-plane distance to the depth points after the identity fit and after the
  // refinement (equal when there is none): what the tracker will see on a neutral frame.
  double identity_residual_m = 0.0;
  double neutral_residual_m = 0.0;
  double identity_robust_residual_m = 0.0;  // Robust sigma (median |r| / 0.6745), before ...
  double neutral_robust_residual_m = 0.0;   // ... and after the refinement.
  int refined_vertices = 0;                 // Vertices the refinement saw depth on.
  int above_rim_points = 0;     // Depth points dropped as the headset body (rim_margin_m).
  bool rim_from_depth = false;  // A headset rim was found in the depth (and the points dropped).
  double rim_y_m = 0.0;         // Its camera y (metres, y down).
  // The lip-line term (PersonalizeOptions::lips): the frames whose lips were found (0: no term),
  // and b0's landmarks' mean distance from the lips found, before and after the refinement (px).
  int lip_frames = 0;
  double lip_before_px = 0.0;
  double lip_after_px = 0.0;
};

// Depth points (camera frame, metres) of the valid pixels of `frames`, per-pixel median over the
// frames, every `stride`-th pixel.
std::vector<Eigen::Vector3d> DepthPoints(const std::vector<RgbdFrame>& frames,
                                         const CameraIntrinsics& k, int stride = 2);

// The headset's lower rim in depth points (camera frame, y down): the underside of the headset
// body is a plane of constant camera y fixed to the camera, seen from below as a spike of points in
// a 1 mm band of y far above what any face surface puts there (a face spreads over y). Returns the
// camera y of the band's lower edge, or nothing when no band holds over 400 points and 6x the
// median band above the mouth (no headset body in view).
std::optional<double> HeadsetRimFromDepth(const std::vector<Eigen::Vector3d>& points);

// The noise of the per-pixel median DepthPoints() takes, estimated from the frames themselves: the
// RMS over pixels valid in every frame of the frame-to-frame standard deviation, times
// 1.2533 / sqrt(frames) (the median's efficiency on Gaussian noise). Metres; 0 for < 2 frames.
double MedianDepthNoise(const std::vector<RgbdFrame>& frames, const CameraIntrinsics& k,
                        int stride = 2);

// `generic` must have an identity basis (a generated .fcface) for the identity fit.
Result<PersonalizeResult> Personalize(const FaceModel& generic,
                                      const std::vector<Eigen::Vector3d>& depth_points,
                                      const PersonalizeOptions& options);

// Re-picks `face`'s lip landmark vertices so that they project where `regressor` finds the lips
// in the neutral colour frames (under face.camera_from_model): per landmark, the front-facing
// vertex of the same part (upper lip, lower lip, skin) whose projection is nearest the regressed
// point, if within `max_px`. A real person's lip outline is not where the generic model's landmark
// vertices put it; without this the tracker explains the difference with expressions. Frames whose
// confidence is below kMinLipConfidence are left out. Returns the landmarks moved (0 when no frame
// found the lips).
struct LandmarkAdaptation {
  int frames_used = 0;
  int moved = 0;
  double mean_offset_px = 0.0;    // Regressed point to the original vertex's projection, mean.
  double mean_residual_px = 0.0;  // ... to the chosen vertex's projection, mean.
};
LandmarkAdaptation AdaptLandmarks(LipRegressor& regressor, const std::vector<RgbdFrame>& frames,
                                  const CameraIntrinsics& k, PersonalFace* face,
                                  double max_px = 6.0);

// Deformation transfer (Sumner & Popovic 2004) for meshes that share the triangulation: the
// deformation gradients of `source_neutral` -> `source_neutral + source_deltas[k]` per triangle
// (with the fourth, normal-offset vertex) are imposed on `target_neutral` in the least-squares
// sense; returns the target deltas. The translation the energy leaves free is chosen so that
// vertices the source does not move stay where they are. Triangles of (near) zero area are left out
// of the energy.
std::vector<std::vector<Eigen::Vector3f>> TransferDeformations(
    const std::vector<Eigen::Vector3f>& source_neutral,
    const std::vector<std::vector<Eigen::Vector3f>>& source_deltas,
    const std::vector<Eigen::Vector3f>& target_neutral, const std::vector<std::uint32_t>& indices);

}  // namespace facecast::capture::face
