// The head's own frame, found from its geometry rather than assumed: where a headset sits on a head
// that was not made by the project (any ARKit-named glTF rig, any orientation of its axes).
//
// Axes come from what the ARKit targets mean, not from how the file is oriented: `left` is the
// direction from the mouthSmileRight region to the mouthSmileLeft region (falling back to the
// mouthRight -> mouthLeft motion), `forward` the model axis (+-X, +-Y, +-Z) nearest the mean
// outward normal of the lips (the vertices the mouthFunnel / mouthPucker / mouthRoll targets move,
// weighted by how far they move) -- the lips' own tilt is no measure of the head's pitch -- made
// orthogonal to `left`; up = forward x left. The origin is the mouth centre (MouthCentre). A model
// without those targets falls back to the glTF axes (+X left, +Y up, +Z forward).
//
// The nose tip is the most forward vertex near the midline above the mouth; the headset's lower rim
// is the model's own decision when it has one (FaceModel::headset_rim_up_m: personalisation stores
// the rim it found in the depth), else about mid-nose, kRimAboveNoseTipM above the tip.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "facecast/capture/face/face_model.h"

namespace facecast::capture::face {

struct HeadFrame {
  // Head frame (x = subject's left, y = up, z = forward, origin the mouth centre) -> model frame.
  Eigen::Isometry3f model_from_head = Eigen::Isometry3f::Identity();
  Eigen::Vector3f nose_tip_head = Eigen::Vector3f(0.0f, 0.025f, 0.02f);  // In the head frame.
  float rim_up_m = 0.04f;  // Height of the headset's lower rim above the mouth centre (head frame).
};

inline constexpr float kRimAboveNoseTipM = 0.012f;

HeadFrame FindHeadFrame(const FaceModel& model);

}  // namespace facecast::capture::face
