#pragma once
// The refinement's lip-line term (personalize.cc, RefineNeutral): where the lips are in the
// neutral images, and b0's landmark vertices pulled onto those pixels' rays. Depth hardly sees
// where the lip line is on a face (the lips' profile is smooth across it), so b0's mouth can sit
// millimetres from the real one with a depth residual at the noise level; the image shows it.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <utility>
#include <vector>

#include "facecast/capture/face/face_model.h"
#include "facecast/capture/face/personalize.h"

namespace facecast::capture::face {

// Runs `lips.regressor` on each of `lips.frames` from `model`'s landmarks at `positions` through
// `camera_from_model` (LipStart::kUnknown, twice); the targets are the per-landmark medians (x and
// y apart) over the frames at or above kMinLipConfidence. Returns the frames used; fewer than
// lips.min_frames leave `out` without pixels.
int FindNeutralLips(const NeutralLips& lips, const FaceModel& model,
                    const std::vector<Eigen::Vector3f>& positions,
                    const Eigen::Isometry3d& camera_from_model, LipLineTargets* out);

// The landmark vertices' mean image distance from their targets (px), over the targets seen.
double LipLineDistancePx(const LipLineTargets& targets, const std::vector<std::int32_t>& landmarks,
                         const std::vector<Eigen::Vector3f>& positions,
                         const Eigen::Isometry3d& camera_from_model);

// The lip-line term linearised about `current` (the refinement's unknowns are the displacements d
// from `shape`): per landmark, weight * |J (d - d_current) + r|^2 with r the image-plane offset
// from its target in metres at the vertex's depth (both axes) and J its Jacobian in d; a landmark
// within `deadband_px` of its target adds nothing, one beyond pulls by the excess; the same along
// the ray against targets.depth_m (`depth_deadband_m`; none beyond `depth_reach_m`). Adds the 3x3
// blocks of the normal equations per vertex to `blocks` and their right-hand sides to `b`.
void AddLipLineTerms(const LipLineTargets& targets, const std::vector<std::int32_t>& landmarks,
                     const std::vector<Eigen::Vector3f>& shape,
                     const std::vector<Eigen::Vector3f>& current,
                     const Eigen::Isometry3d& camera_from_model, double weight, double deadband_px,
                     double depth_deadband_m, double depth_reach_m,
                     std::vector<std::pair<int, Eigen::Matrix3d>>* blocks,
                     std::vector<Eigen::Vector3d>* b);

}  // namespace facecast::capture::face
