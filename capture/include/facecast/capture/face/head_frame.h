// The head's own frame, found from its geometry rather than assumed: where a headset sits on a head
// that was not made by the project (any ARKit-named glTF rig, any orientation of its axes).
//
// Axes come from what the ARKit targets mean, not from how the file is oriented: `left` is the
// direction from the mouthSmileRight region to the mouthSmileLeft region (falling back to the
// mouthRight -> mouthLeft motion), `forward` the model axis (+-X, +-Y, +-Z) nearest the mean
// outward normal of the lips (the vertices the mouthFunnel / mouthPucker / mouthRoll targets move,
// weighted by how far they move) -- the lips' own tilt is no measure of the head's pitch -- made
// orthogonal to `left`; up = forward x left. A model without those targets falls back to the glTF
// axes (+X left, +Y up, +Z forward).
//
// The origin is the mouth centre (MouthCentre): the midpoint of the mouth's two corners, the ends
// of its opening found in the neutral mesh itself (lip_line.h): a boundary loop of the mesh (the
// facecap heads model their lips apart); for a mouth that opens onto an interior
// (VertexPart::kMouthInterior, our generated faces) the loop of the lips' inner edge without the
// interior's triangles; else a slit of coincident vertex pairs. It is looked for within 3 cm of the
// lips' motion centroid. It never reads the model's landmark vertices, so re-picking them
// (AdaptLandmarks) moves neither the frame nor depth-only tracking, and it means the same point on
// our generated faces (the generator's own corner vertices) and on any rig. A mesh without a mouth
// opening falls back to the lips' motion centroid, and a model without lip targets to the mesh's
// centroid (`origin` says which).
//
// The nose tip is the most forward vertex near the midline above the mouth; the headset's lower rim
// is the model's own decision when it has one (FaceModel::headset_rim_up_m: personalisation stores
// the rim it found in the depth), else about mid-nose, kRimAboveNoseTipM above the tip.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "facecast/capture/face/face_model.h"

namespace facecast::capture::face {

// Where a head frame's origin came from, best first.
enum class HeadOrigin {
  kMouthCorners,  // The midpoint of the lip line's corners in the mesh.
  kLipMotion,     // No lip line: the centroid of what the lip targets move.
  kMeshCentroid,  // Neither: the neutral mesh's centroid.
};

struct HeadFrame {
  // Head frame (x = subject's left, y = up, z = forward, origin the mouth centre) -> model frame.
  Eigen::Isometry3f model_from_head = Eigen::Isometry3f::Identity();
  Eigen::Vector3f nose_tip_head = Eigen::Vector3f(0.0f, 0.025f, 0.02f);  // In the head frame.
  float rim_up_m = 0.04f;  // Height of the headset's lower rim above the mouth centre (head frame).
  HeadOrigin origin = HeadOrigin::kMouthCorners;
};

inline constexpr float kRimAboveNoseTipM = 0.012f;

HeadFrame FindHeadFrame(const FaceModel& model);

// The head frame's origin in the model frame (above): where the headset's camera aims.
Eigen::Vector3f MouthCentre(const FaceModel& model);

}  // namespace facecast::capture::face
