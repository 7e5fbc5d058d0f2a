#include "facecast/capture/face/landmark_transfer.h"

#include <cmath>
#include <limits>

#include "facecast/capture/face/head_frame.h"
#include "facecast/capture/face/icp.h"
#include "facecast/shared/channels.h"

namespace facecast::capture::face {
namespace {

// Displacement-weighted centroid of a channel's motion, in the model frame; false without it.
bool Centroid(const FaceModel& model, const char* name, Eigen::Vector3f* out) {
  const int c = *ChannelIndex(name);
  if (!model.has_expression[c]) return false;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double weight = 0.0;
  for (int v = 0; v < model.neutral.vertex_count(); ++v) {
    const double w = model.expressions[c][v].norm();
    sum += w * model.neutral.positions[v].cast<double>();
    weight += w;
  }
  if (!(weight > 0.0)) return false;
  *out = (sum / weight).cast<float>();
  return true;
}

}  // namespace

Result<std::vector<std::int32_t>> TransferLipLandmarks(const FaceModel& reference,
                                                       const FaceModel& head) {
  if (reference.landmarks.size() < 18)
    return Status::Error("landmark transfer: the reference model has no lip landmarks");
  const int jaw = *ChannelIndex("jawOpen");
  Eigen::Vector3f rl, rr, hl, hr;
  if (!head.has_expression[jaw] || !Centroid(head, "mouthSmileLeft", &hl) ||
      !Centroid(head, "mouthSmileRight", &hr) || !Centroid(reference, "mouthSmileLeft", &rl) ||
      !Centroid(reference, "mouthSmileRight", &rr))
    return Status::Error(
        "landmark transfer: the head needs mouthSmileLeft, mouthSmileRight and jawOpen targets");
  const float ref_width = (rl - rr).norm(), head_width = (hl - hr).norm();
  if (!(ref_width > 1e-3f) || !(head_width > 1e-3f))
    return Status::Error("landmark transfer: the smile targets do not separate left and right");
  // 1. A similarity from the reference's head frame to the head's: mouth centre to mouth centre,
  //    axes to axes, scaled by the ratio of the smile regions' separation. Both origins are the
  //    midpoint of the mouth's corners in each mesh (FindHeadFrame), never landmarks one of them
  //    has: they mean the same point on both faces.
  const HeadFrame ref_frame = FindHeadFrame(reference), head_frame = FindHeadFrame(head);
  const float scale = head_width / ref_width;
  const Eigen::Isometry3f ref_from_model = ref_frame.model_from_head.inverse();
  auto place = [&](const Eigen::Vector3f& p) {
    return Eigen::Vector3f(head_frame.model_from_head * (scale * (ref_from_model * p)));
  };
  // 2. Rigid ICP of the reference's lower face (its lips and their surround, within 2.5 cm of the
  // mouth, facing forward) onto the
  //    head: the two faces differ, but their mouths then overlap.
  std::vector<Eigen::Vector3d> target, normals, source;
  for (int v = 0; v < head.neutral.vertex_count(); ++v) {
    target.push_back(head.neutral.positions[v].cast<double>());
    normals.push_back(head.neutral.normals[v].cast<double>());
  }
  for (int v = 0; v < reference.neutral.vertex_count(); ++v) {
    const Eigen::Vector3f h = ref_from_model * reference.neutral.positions[v];
    if (h.norm() > 0.025f || h.z() < -0.01f) continue;
    if ((ref_from_model.linear() * reference.neutral.normals[v]).z() < 0.3f) continue;
    if (reference.parts[v] == VertexPart::kMouthInterior) continue;
    source.push_back(place(reference.neutral.positions[v]).cast<double>());
  }
  PointToPlaneIcp icp(std::move(target), std::move(normals), 0.01);
  IcpOptions options;
  options.max_iterations = 20;
  options.max_correspondence_distance_m = 0.01;
  const IcpResult aligned = icp.Align(source, Eigen::Isometry3d::Identity(), options);
  const Eigen::Isometry3f fit = aligned.termination == IcpTermination::kNoCorrespondences
                                    ? Eigen::Isometry3f::Identity()
                                    : aligned.transformation.cast<float>();
  // 3. Each landmark: the nearest head vertex facing forward; the lip-line copies (12..17) among
  //    vertices the jaw hardly moves (upper) or moves (lower), which separates a closed mouth's
  //    lips.
  float jaw_max = 0.0f;
  for (const auto& d : head.expressions[jaw]) jaw_max = std::max(jaw_max, d.norm());
  const Eigen::Vector3f forward = head_frame.model_from_head.linear().col(2);
  std::vector<std::int32_t> out;
  for (std::size_t l = 0; l < reference.landmarks.size(); ++l) {
    const Eigen::Vector3f target_point =
        fit * place(reference.neutral.positions[reference.landmarks[l]]);
    const int lip = l >= 12 && l <= 14 ? 1 : (l >= 15 && l <= 17 ? 2 : 0);
    int best = -1;
    float best_d = std::numeric_limits<float>::max();
    for (int pass = 0; pass < 2 && best < 0; ++pass) {
      for (int v = 0; v < head.neutral.vertex_count(); ++v) {
        if (pass == 0) {
          if (head.neutral.normals[v].dot(forward) < 0.0f) continue;
          const float moved = head.expressions[jaw][v].norm();
          if (lip == 1 && moved > 0.35f * jaw_max) continue;
          if (lip == 2 && moved < 0.35f * jaw_max) continue;
        }
        const float d = (head.neutral.positions[v] - target_point).squaredNorm();
        if (d < best_d) best_d = d, best = v;
      }
    }
    out.push_back(best);
  }
  return out;
}

}  // namespace facecast::capture::face
