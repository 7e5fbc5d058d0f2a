// The mouth's lip line found in a mesh (internal to facecast::capture_face): where the two lips
// meet, which both the head frame's origin (head_frame.cc) and the lip landmarks
// (lip_landmarks.cc) are defined from.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "facecast/capture/face/face_model.h"

namespace facecast::capture::face {

// The lip line's two rows, each ordered by x, and the corners (vertex indices).
struct LipLine {
  std::vector<int> upper, lower;
  int left = -1, right = -1;  // Corner vertices (+x, -x).
  bool from_opening = false;  // A boundary loop of the mesh; else a slit of coincident pairs.
};

// Only what lies within this of the frame's origin counts as the mouth.
inline constexpr float kMouthRadiusM = 0.03f;

// `h` and `n` are the mesh's positions and normals in a head frame (x = the subject's left, y = up,
// z = forward) whose origin lies within a few mm of the mouth. The line is the mouth's opening:
// among the boundary loops of the mesh (edges with one triangle), the most forward one that crosses
// the midline within kMouthRadiusM of the origin (a head modelled with its lips apart), split at
// its extreme x; or else the row of coincident vertex pairs there (MeshSmoothness::twins: a slit,
// as the generator models it), the copy whose other neighbours lie higher being the upper lip's
// and the corners the forward-facing vertices the outermost pairs' two copies share. False when
// the mesh has neither.
bool FindLipLine(const std::vector<Eigen::Vector3f>& h, const std::vector<Eigen::Vector3f>& n,
                 const std::vector<Eigen::Vector3f>& positions,
                 const std::vector<std::uint32_t>& indices, LipLine* line);

// The mouth's corners (vertex indices, +x then -x), the ends of its opening: the opening loop of
// the mesh as FindLipLine finds it; else, for a mesh whose mouth opens onto an interior
// (VertexPart::kMouthInterior, our generated faces), the loop the lips' inner edge makes without
// that interior's triangles (topology: it holds however a deformation has moved the lip line's
// coincident copies apart); else the slit's corners. False when the mesh has none of them.
bool FindMouthCorners(const std::vector<Eigen::Vector3f>& h, const std::vector<Eigen::Vector3f>& n,
                      const FaceModel& model, int* left, int* right);

}  // namespace facecast::capture::face
