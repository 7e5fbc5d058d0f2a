// The lower-face blendshape model: a triangle mesh, one expression (per-vertex displacement) per
// channel of the 28-channel schema, and an optional linear identity model.
//
//   v(x) = neutral + sum_c x_c * expressions[c]            (x in [0,1]^28, kChannels order)
//   neutral(a) = mean + sum_k a_k * identity[k]             (a_k ~ N(0, 1))
//
// Coordinates are glTF's: metres, +Y up, the face looks along +Z, +X is the subject's LEFT (so the
// "...Left" channels move +X vertices). The binary form (".fcface") is documented in
// capture/face/README.md; SaveFaceModel/LoadFaceModel read and write it, LoadExpressionsFromGltf
// reads any ARKit-named glTF avatar into the same structure.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "facecast/shared/channels.h"
#include "facecast/shared/status.h"

namespace facecast::capture::face {

// What a vertex is, for the generator, the renderer's colouring and the trackers' sampling.
enum class VertexPart : std::uint8_t {
  kSkin = 0,
  kUpperLip = 1,       // Red of the upper lip (incl. the upper copy of the lip line).
  kLowerLip = 2,       // Red of the lower lip (incl. the lower copy of the lip line).
  kMouthInterior = 3,  // The closed pouch behind the lips.
  kEye = 4,            // Eyeball bulges.
};

struct FaceMesh {
  std::vector<Eigen::Vector3f> positions;  // Metres.
  std::vector<Eigen::Vector3f> normals;    // Unit, outward.
  std::vector<Eigen::Vector2f> uvs;        // [0,1]^2, cylindrical.
  std::vector<Eigen::Vector3f> colors;     // Linear RGB albedo in [0,1].
  std::vector<std::uint32_t> indices;      // Triangles, counter-clockwise seen from outside.

  int vertex_count() const { return static_cast<int>(positions.size()); }
  int triangle_count() const { return static_cast<int>(indices.size() / 3); }
};

struct FaceModel {
  FaceMesh neutral;  // The mean face (generic model) or the user's b0 (personalised model).
  // expressions[c][v]: displacement of vertex v at full weight of channel c. A channel the source
  // does not have is all zeros and has_expression[c] == false.
  std::array<std::vector<Eigen::Vector3f>, kChannelCount> expressions;
  std::array<bool, kChannelCount> has_expression{};
  // identity[k][v]: displacement of vertex v for one standard deviation of identity component k.
  // Mutually orthogonal, ordered by decreasing norm. Empty for glTF sources.
  std::vector<std::vector<Eigen::Vector3f>> identity;
  std::vector<VertexPart> parts;        // One per vertex (all kSkin for glTF sources).
  std::vector<std::int32_t> landmarks;  // Vertex indices of the lip landmarks (see LipLandmarks).
  // Where the headset body's lower rim sits: its height above the mouth centre in the head frame
  // (FindHeadFrame), i.e. the camera-frame plane y = -headset_rim_up_m of a headset camera, above
  // which the body hides the face. The one decision the renderer, personalisation and the tracker
  // share. NaN = not decided for this face: FindHeadFrame then puts it kRimAboveNoseTipM above the
  // nose tip. Personalisation stores the rim it finds in the depth (HeadsetRimFromDepth).
  float headset_rim_up_m = std::numeric_limits<float>::quiet_NaN();
};

// Checks sizes and finiteness; the message names the first inconsistency.
Status ValidateFaceModel(const FaceModel& model);

// Area-weighted vertex normals of `positions` over the triangles `indices`.
void ComputeNormals(const std::vector<Eigen::Vector3f>& positions,
                    const std::vector<std::uint32_t>& indices,
                    std::vector<Eigen::Vector3f>* normals);

// mean + sum_k coefficients[k] * identity[k]; extra coefficients are an error (FACECAST_CHECK).
std::vector<Eigen::Vector3f> IdentityShape(const FaceModel& model,
                                           const std::vector<double>& coefficients);

// The model with `neutral` replaced by the identity shape (expressions kept as they are).
FaceModel WithIdentity(const FaceModel& model, const std::vector<double>& coefficients);

// Binary form, little-endian, written atomically. Load reports truncation, bad magic/version and
// inconsistent sizes with the file name and the byte offset.
Status SaveFaceModel(const FaceModel& model, const std::filesystem::path& path);
Result<FaceModel> LoadFaceModel(const std::filesystem::path& path);
// The same bytes in memory; `source` names them in errors.
Result<std::string> EncodeFaceModel(const FaceModel& model);
Result<FaceModel> DecodeFaceModel(std::string_view bytes, const std::string& source);

// Loads a .fcface, or the mesh primitive of a .glb/.gltf with the most morph targets that
// carry ARKit names (mesh.extras.targetNames in any spelling FindChannel accepts). Targets with
// other names are ignored; channels without a target get zeros. Positions and deltas are taken
// through the node's world transform of the default scene; a head whose width is outside 0.10-0.25
// (not metres) is scaled to kNominalHeadWidthM.
inline constexpr float kNominalHeadWidthM = 0.15f;
Result<FaceModel> LoadFaceModelAny(const std::filesystem::path& path);

}  // namespace facecast::capture::face
