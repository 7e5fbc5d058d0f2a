// The 18 lip landmarks (face_generator.h order) defined by what they are on a head's own geometry,
// for any mesh: the mouth's opening and the lips' profile, not the nearest vertex to another
// face's landmarks (landmark_transfer.h), so that a landmark means the same on every head.
//
// In the head frame (head_frame.h: x = the subject's left, y = up, z = forward):
// - the lip line is the mouth's opening: the boundary loop of the mesh around the mouth (a head
//   modelled with its lips apart, as the facecap heads are) or the chain of coincident vertex
//   pairs there (a closed slit, as the generated face has), split into an upper and a lower row;
// - the corners (0, 1) are where the two rows meet: the opening's extreme left and right;
// - the inner contour (12..14 upper row, 15..17 lower row) is the lip line at x = -0.5, 0, 0.5 of
//   the mouth's half-width from its middle;
// - the outer contour (2..6 upper, 7..11 lower, at x = -0.6 .. 0.6 of the half-width) is found
//   in the vertical section through that x: the lip colour's edge where the head's albedo shows
//   one (the generator puts its landmarks at the outer end of its lip colour), else the lip's
//   shape (above: its most anterior point, labrale superius; below: halfway round the lower lip's
//   rounded edge, between its most anterior point and the inflection into the labiomental fold),
//   else the generator's spacing for a mouth that wide.
// Each landmark is then the head's vertex nearest to its point (FaceModel::landmarks are vertices).
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "facecast/capture/face/face_model.h"
#include "facecast/shared/status.h"

namespace facecast::capture::face {

// A point on a mesh as a blend of up to four of its vertices (weights sum to 1): it stays on the
// surface as the vertices move under any expression.
struct SurfacePoint {
  std::array<std::int32_t, 4> vertex{};
  std::array<float, 4> weight{};
  Eigen::Vector3f At(const std::vector<Eigen::Vector3f>& positions) const;
};

struct LipLandmarks {
  std::vector<std::int32_t> vertices;   // 18 vertex indices, face_generator.h order.
  std::vector<Eigen::Vector3f> points;  // The 18 defined points on the surface, model frame.
  std::vector<SurfacePoint> surface;    // The same points on the mesh (they follow its targets).
  bool from_opening = false;            // The lip line was a boundary loop (else coincident pairs).
  float half_width_m = 0.0f;            // Half the corner-to-corner distance.
  int outer_from_colour = 0;            // Of the 10 outer points, how many the lip colour gave,
  int outer_from_spacing = 0;           // and how many neither colour nor shape gave.
};

// Needs the lower-face targets FindHeadFrame uses (mouthSmileLeft/Right, the lip channels) and a
// mouth opening in the mesh; says what is missing otherwise.
// `texture` (linear RGB CV_32FC3 over the model's uvs, as LoadGltfHead gives it) joins the vertex
// colours as the head's albedo.
Result<LipLandmarks> FindLipLandmarks(const FaceModel& head, const cv::Mat& texture = cv::Mat());

}  // namespace facecast::capture::face
