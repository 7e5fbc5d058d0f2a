#include "facecast/capture/face/landmark_transfer.h"

#include <cmath>
#include <limits>

#include "facecast/capture/face/head_frame.h"
#include "facecast/shared/channels.h"

namespace facecast::capture::face {
namespace {

int MostMoved(const FaceModel& model, const char* name) {
  const int c = *ChannelIndex(name);
  if (!model.has_expression[c]) return -1;
  int best = -1;
  float most = 0.0f;
  for (int v = 0; v < model.neutral.vertex_count(); ++v) {
    const float d = model.expressions[c][v].squaredNorm();
    if (d > most) most = d, best = v;
  }
  return best;
}

}  // namespace

Result<std::vector<std::int32_t>> TransferLipLandmarks(const FaceModel& reference,
                                                       const FaceModel& head) {
  if (reference.landmarks.size() < 18)
    return Status::Error("landmark transfer: the reference model has no lip landmarks");
  const int left = MostMoved(head, "mouthSmileLeft"), right = MostMoved(head, "mouthSmileRight");
  const int jaw = *ChannelIndex("jawOpen");
  if (left < 0 || right < 0 || !head.has_expression[jaw])
    return Status::Error(
        "landmark transfer: the head needs mouthSmileLeft, mouthSmileRight and jawOpen targets");
  const HeadFrame ref_frame = FindHeadFrame(reference), head_frame = FindHeadFrame(head);
  const Eigen::Isometry3f ref_from_model = ref_frame.model_from_head.inverse();
  const Eigen::Isometry3f head_from_model = head_frame.model_from_head.inverse();
  // Corners in each head frame: centre and half-width.
  const Eigen::Vector3f rl = ref_from_model * reference.neutral.positions[reference.landmarks[0]];
  const Eigen::Vector3f rr = ref_from_model * reference.neutral.positions[reference.landmarks[1]];
  const Eigen::Vector3f hl = head_from_model * head.neutral.positions[left];
  const Eigen::Vector3f hr = head_from_model * head.neutral.positions[right];
  const float ref_half = 0.5f * (rl - rr).norm(), head_half = 0.5f * (hl - hr).norm();
  if (!(ref_half > 1e-3f) || !(head_half > 1e-3f))
    return Status::Error("landmark transfer: mouth corners coincide");
  const Eigen::Vector3f ref_centre = 0.5f * (rl + rr), head_centre = 0.5f * (hl + hr);
  const float scale = head_half / ref_half;
  float jaw_max = 0.0f;
  for (const auto& d : head.expressions[jaw]) jaw_max = std::max(jaw_max, d.norm());
  std::vector<Eigen::Vector3f> local(head.neutral.vertex_count());
  for (int v = 0; v < head.neutral.vertex_count(); ++v)
    local[v] = head_from_model * head.neutral.positions[v];
  const Eigen::Vector3f forward = head_frame.model_from_head.linear().col(2);
  std::vector<std::int32_t> out;
  for (std::size_t l = 0; l < reference.landmarks.size(); ++l) {
    if (l == 0) {
      out.push_back(left);
      continue;
    }
    if (l == 1) {
      out.push_back(right);
      continue;
    }
    const Eigen::Vector3f target =
        head_centre +
        scale * (ref_from_model * reference.neutral.positions[reference.landmarks[l]] - ref_centre);
    // 0: any, 1: upper lip (the jaw hardly moves it), 2: lower lip (the jaw moves it).
    const int lip = l >= 12 && l <= 14 ? 1 : (l >= 15 ? 2 : 0);
    int best = -1;
    float best_score = std::numeric_limits<float>::max();
    for (int v = 0; v < head.neutral.vertex_count(); ++v) {
      if (head.neutral.normals[v].dot(forward) < 0.2f) continue;
      const float moved = head.expressions[jaw][v].norm();
      if (lip == 1 && moved > 0.35f * jaw_max) continue;
      if (lip == 2 && moved < 0.35f * jaw_max) continue;
      const float dx = local[v].x() - target.x(), dy = local[v].y() - target.y();
      const float planar = dx * dx + dy * dy;
      if (planar > 0.004f * 0.004f) continue;
      // Nearest in the face plane first; among near ties, the front-most surface.
      const float score = planar - 0.05f * 0.004f * local[v].z();
      if (score < best_score) best_score = score, best = v;
    }
    if (best < 0) {
      // Nothing within 4 mm in the face plane: the nearest vertex in 3D.
      for (int v = 0; v < head.neutral.vertex_count(); ++v) {
        const float d = (local[v] - target).squaredNorm();
        if (d < best_score) best_score = d, best = v;
      }
    }
    out.push_back(best);
  }
  return out;
}

}  // namespace facecast::capture::face
