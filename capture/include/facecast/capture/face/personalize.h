// Personalisation, once per person, from a neutral RGB-D capture:
//   1. rigid alignment of the mean face to the depth points (point-to-plane ICP, icp.h), from the
//      nominal headset pose;
//   2. fit of the identity model: b0 = mean + U a, minimising point-to-plane distances to the
//      depth points plus ||a||^2 (regularised least squares, a ~ N(0, I)), jointly with the pose
//      (Gauss-Newton rounds with renewed correspondences);
//   3. deformation transfer (Sumner & Popovic 2004) of the generic expressions onto b0 (B).
// The result is saved per user as FACE.model (format in capture/face/README.md), atomically.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <filesystem>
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

struct PersonalizeOptions {
  int rounds = 12;               // Joint pose + identity Gauss-Newton rounds after the ICP.
  IcpOptions icp;                // Per round.
  double depth_sigma_m = 0.001;  // Point-to-plane noise in the identity fit.
  bool fit_identity = true;
  bool transfer_expressions =
      true;  // Deformation transfer onto b0; false keeps the generic deltas.
  bool IsValid(std::string* why) const;
};

struct PersonalizeResult {
  PersonalFace face;
  IcpResult icp;                   // The last alignment.
  std::vector<double> fit_rmse_m;  // Point-to-plane RMSE after each round's identity fit.
};

// Depth points (camera frame, metres) of the valid pixels of `frames`, per-pixel median over the
// frames, every `stride`-th pixel.
std::vector<Eigen::Vector3d> DepthPoints(const std::vector<RgbdFrame>& frames,
                                         const CameraIntrinsics& k, int stride = 2);

// `generic` must have an identity basis (a generated .fcface) for the identity fit.
Result<PersonalizeResult> Personalize(const FaceModel& generic,
                                      const std::vector<Eigen::Vector3d>& depth_points,
                                      const PersonalizeOptions& options);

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
