// How well the project's expressions, deformation-transferred onto a person, match that person's
// own ARKit rig: the rig's neutral is rendered by the synthetic camera, personalised
// (personalize.h) like any user, and for each lower-face channel the rig's own target is compared
// with the transferred one, vertex by vertex over the region the camera sees (camera frame, so the
// headset pose does not matter). The rig is any FaceModel with expressions, e.g. a facecap .glb.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "facecast/capture/face/face_model.h"
#include "facecast/capture/face/personalize.h"
#include "facecast/capture/face/rgbd.h"
#include "facecast/shared/status.h"

namespace facecast::capture::face {

struct RigComparisonOptions {
  int frames = 10;                // Neutral frames rendered for the personalisation.
  std::uint64_t seed = 1000014;   // Camera noise seed (what `render --face` uses by default).
  double max_distance_m = 0.003;  // Our vertex to the rig's surface, to be compared.
  double min_view_cos = 0.2;      // |normal . ray| below this: not seen (a hole for the camera).
  // Render the neutral through the headset body (SyntheticCameraOptions::hmd, nominal seat), as a
  // headset camera sees it and as the tracking tests personalise; false shows the whole face.
  bool headset = false;
  PersonalizeOptions personalize;  // As `personalize` runs it.
};

struct ChannelComparison {
  int channel = 0;           // kChannels index (a lower-face channel).
  bool rig_has = false;      // The rig has a target for it.
  double rig_rms_m = 0.0;    // RMS length of the rig's displacement over the compared vertices.
  double ours_rms_m = 0.0;   // RMS length of the transferred displacement.
  double error_rms_m = 0.0;  // RMS length of (ours - rig's).
  double error_max_m = 0.0;  // Largest vertex error.
  double cosine = 0.0;       // <ours, rig> / (|ours| |rig|) over all compared coordinates.
  // Magnitude apart from shape: the single factor k minimising |k ours - rig| over the compared
  // vertices (<ours, rig> / |ours|^2), and the error left after it (|rig| sqrt(1 - cosine^2)): what
  // no scaling of our target can remove.
  double best_scale = 0.0;
  double scaled_error_rms_m = 0.0;
  // The same along b0's normal at each vertex: the part of the motion a depth camera sees
  // (point-to-plane), without the tangential part it cannot.
  double normal_rig_rms_m = 0.0;
  double normal_ours_rms_m = 0.0;
  double normal_error_rms_m = 0.0;
};

struct RigComparison {
  double neutral_residual_m = 0.0;   // b0 against the rig's rendered neutral depth.
  double neutral_error_rms_m = 0.0;  // b0 against the rig's neutral surface (compared vertices).
  int vertices = 0;                  // Vertices of b0 compared.
  std::vector<ChannelComparison> channels;  // The 20 lower-face channels, kChannels order.
  // CompareWithRig only: the personalisation compared (b0, B, its pose) and its fitted scale.
  PersonalFace personal;
  double fitted_scale = 1.0;
};

// `generic` is the project's model with an identity basis (GenerateFaceModel()).
Result<RigComparison> CompareWithRig(const FaceModel& generic, const FaceModel& rig,
                                     const RigComparisonOptions& options);

// The comparison itself, of any model `ours` seen from `ours_pose` against `rig` seen from
// `rig_pose` through `k` (both camera_from_model of the same wearing), e.g. a personal model after
// example rigging (example_rigging.h) against the rig that performed its examples.
// neutral_residual_m is left 0 (no depth is involved); options.frames, seed, personalize unused.
Result<RigComparison> CompareModelWithRig(const FaceModel& ours, const Eigen::Isometry3d& ours_pose,
                                          const FaceModel& rig, const Eigen::Isometry3d& rig_pose,
                                          const CameraIntrinsics& k,
                                          const RigComparisonOptions& options);

// An oracle for measurement (what a user never has: the person's own rig): `ours` with every lower
// channel's displacement, at each vertex CompareModelWithRig compares (the ones the camera sees,
// paired with the rig's surface), replaced by the rig's own target at the partner, carried into
// ours' model frame; ours' b0 and the vertices the camera does not see are kept. Tracking with it
// tells B's shape errors from b0's and from the weights'. `carried` (optional): vertices replaced.
Result<FaceModel> CarryRigTargets(const FaceModel& ours, const Eigen::Isometry3d& ours_pose,
                                  const FaceModel& rig, const Eigen::Isometry3d& rig_pose,
                                  const CameraIntrinsics& k, const RigComparisonOptions& options,
                                  int* carried = nullptr);

// The table as text (one row per channel, millimetres), for the CLI, tests and README.
std::string FormatRigComparison(const RigComparison& comparison);

}  // namespace facecast::capture::face
