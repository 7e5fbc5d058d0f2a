// The project's own face model, built procedurally and deterministically (no third-party data):
// a head mesh (~7k vertices) with a mouth that opens (a lip line with two copies of its vertices
// and a closed pouch behind it), one generic expression per channel of the schema, each confined to
// the region it should move, and a linear identity model of ten orthogonal shape components.
//
// Same options -> bit-identical model on the same platform (no random numbers are used; identities
// come from a counter-based generator of our own, IdentityCoefficients).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "facecast/capture/face/face_model.h"

namespace facecast::capture::face {

struct FaceGeneratorOptions {
  int columns = 112;  // Vertices around the head (denser towards the face).
  int rows = 64;      // Vertices from chin to crown, poles excluded (denser at the mouth).
  bool IsValid(std::string* why) const;
};

// Landmarks of the generated mouth, in the mean face's coordinates (metres).
struct MouthGeometry {
  float line_y = 0.0f;    // Height of the lip line.
  float corner_x = 0.0f;  // |x| of the mouth corners.
  float front_z = 0.0f;   // Depth of the lip line at the centre.
};

FaceModel GenerateFaceModel(const FaceGeneratorOptions& options = {});
MouthGeometry GeneratedMouth(const FaceGeneratorOptions& options = {});
// Where jawOpen at full weight moves a point of the mean face that is rigidly part of the jaw (the
// lower teeth): the jaw's rotation about its hinge, as the lower lip and chin follow it.
Eigen::Vector3f JawOpenDisplacement(const Eigen::Vector3f& point,
                                    const FaceGeneratorOptions& options = {});

// The lip landmarks GenerateFaceModel picks (FaceModel::landmarks), in this order:
//   0 left corner (+x), 1 right corner,
//   2..6 upper lip outer edge at x = -0.6, -0.3, 0, 0.3, 0.6 of the corner,
//   7..11 lower lip outer edge at the same x,
//   12..14 upper lip line (upper copy) at x = -0.5, 0, 0.5, 15..17 lower lip line (lower copy).
inline constexpr int kLipLandmarkCount = 18;

// Number of identity components GenerateFaceModel builds.
inline constexpr int kIdentityComponentCount = 10;

// Deterministic identity coefficients for avatar number `identity` (0 = the mean face): standard
// normal draws from SplitMix64(identity) by Box-Muller, clipped to [-2.5, 2.5].
std::vector<double> IdentityCoefficients(std::uint64_t identity,
                                         int count = kIdentityComponentCount);

// A skin albedo (linear RGB) for avatar number `identity`, from a small fixed palette.
Eigen::Vector3f SkinTone(std::uint64_t identity);

// Avatar number `identity` of a generated model: its identity shape, with the albedo of
// SkinTone(identity). With `transfer_expressions`, its expressions are the generic ones
// deformation-transferred onto its shape (personalize.h; about a second), which is how
// personalisation models a person; otherwise the generic deltas are reused unchanged (the glTF
// avatars, the lip regressor's training renders).
FaceModel MakeAvatar(const FaceModel& generic, std::uint64_t identity,
                     bool transfer_expressions = false);

// The albedo of every vertex of the generated (mean) `model` for a skin tone (lips, mouth, eyes,
// brows tinted by position on the mean face).
std::vector<Eigen::Vector3f> VertexColors(const FaceModel& model, const Eigen::Vector3f& skin);
// The same with the lips' own albedo `lip` (the default is skin x (0.85, 0.52, 0.55)).
std::vector<Eigen::Vector3f> VertexColors(const FaceModel& model, const Eigen::Vector3f& skin,
                                          const Eigen::Vector3f& lip);

}  // namespace facecast::capture::face
