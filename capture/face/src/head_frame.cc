#include "facecast/capture/face/head_frame.h"

#include <Eigen/Geometry>
#include <cmath>

#include "facecast/shared/channels.h"
#include "lip_line.h"

namespace facecast::capture::face {
namespace {

// Displacement-weighted centroid and summed displacement of channel `name`; false without it.
bool ChannelCentroid(const FaceModel& model, const char* name, Eigen::Vector3d* centroid,
                     Eigen::Vector3d* motion) {
  const int c = *ChannelIndex(name);
  if (!model.has_expression[c]) return false;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero(), move = Eigen::Vector3d::Zero();
  double weight = 0.0;
  for (std::size_t v = 0; v < model.neutral.positions.size(); ++v) {
    const double w = model.expressions[c][v].norm();
    sum += w * model.neutral.positions[v].cast<double>();
    move += model.expressions[c][v].cast<double>();
    weight += w;
  }
  if (!(weight > 0.0)) return false;
  *centroid = sum / weight;
  *motion = move;
  return true;
}

// Where the lips are roughly, to look for the lip line from: the centroid of what the lip channels
// (funnel, pucker, rolls) move, weighted by the squared displacement; without them the mesh's
// centroid.
Eigen::Vector3f RoughMouth(const FaceModel& model, HeadOrigin* source) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double weight = 0.0;
  for (const char* name : {"mouthFunnel", "mouthPucker", "mouthRollLower", "mouthRollUpper"}) {
    const int c = *ChannelIndex(name);
    if (!model.has_expression[c]) continue;
    for (std::size_t v = 0; v < model.neutral.positions.size(); ++v) {
      const double w = model.expressions[c][v].squaredNorm();
      sum += w * model.neutral.positions[v].cast<double>();
      weight += w;
    }
  }
  if (weight > 0.0) {
    *source = HeadOrigin::kLipMotion;
    return (sum / weight).cast<float>();
  }
  *source = HeadOrigin::kMeshCentroid;
  sum.setZero();
  for (const auto& p : model.neutral.positions) sum += p.cast<double>();
  if (model.neutral.positions.empty()) return Eigen::Vector3f::Zero();
  return (sum / static_cast<double>(model.neutral.positions.size())).cast<float>();
}

}  // namespace

HeadFrame FindHeadFrame(const FaceModel& model) {
  HeadFrame frame;
  Eigen::Vector3d left = Eigen::Vector3d::UnitX();
  Eigen::Vector3d cl, ml, cr, mr;
  if (ChannelCentroid(model, "mouthSmileLeft", &cl, &ml) &&
      ChannelCentroid(model, "mouthSmileRight", &cr, &mr) && (cl - cr).norm() > 1e-4) {
    left = (cl - cr).normalized();
  } else if (ChannelCentroid(model, "mouthLeft", &cl, &ml) &&
             ChannelCentroid(model, "mouthRight", &cr, &mr) && (ml - mr).norm() > 1e-9) {
    left = (ml - mr).normalized();
  }
  // Lip normals, weighted by how far the lip channels move each vertex.
  Eigen::Vector3d forward = Eigen::Vector3d::Zero();
  for (const char* name : {"mouthFunnel", "mouthPucker", "mouthRollLower", "mouthRollUpper"}) {
    const int c = *ChannelIndex(name);
    if (!model.has_expression[c]) continue;
    for (std::size_t v = 0; v < model.neutral.positions.size(); ++v)
      forward += model.expressions[c][v].norm() * model.neutral.normals[v].cast<double>();
  }
  // The lip normals say which way the face looks, but tilt with the lips' shape (our generated lips
  // by 27 degrees, facecap's by 13): the pitch is the file's, so snap to the model axis nearest the
  // lip normals (a head modelled looking +Z, -Z or +Y all work), then square it with `left`.
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
  if (forward.norm() > 1e-12) {
    double best = -2.0;
    for (int a = 0; a < 3; ++a) {
      for (double sign : {1.0, -1.0}) {
        const Eigen::Vector3d candidate = sign * Eigen::Vector3d::Unit(a);
        const double score = candidate.dot(forward.normalized()) - std::abs(candidate.dot(left));
        if (score > best) best = score, axis = candidate;
      }
    }
  }
  forward = axis - axis.dot(left) * left;
  if (forward.norm() < 1e-6) {
    forward = Eigen::Vector3d::UnitZ() - left.z() * left;
    if (forward.norm() < 1e-6) forward = Eigen::Vector3d::UnitY();
  }
  forward.normalize();
  const Eigen::Vector3d up = forward.cross(left);
  Eigen::Matrix3f axes;
  axes.col(0) = left.cast<float>();
  axes.col(1) = up.cast<float>();
  axes.col(2) = forward.cast<float>();
  frame.model_from_head.linear() = axes;

  // The origin: the midpoint of the mouth's corners, the ends of the lip line found in the mesh
  // (lip_line.h), looked for from the lips' rough position. It is the mesh's own geometry, never
  // the landmark vertices a lip regressor happens to use, and it means the same on every head.
  frame.model_from_head.translation() = RoughMouth(model, &frame.origin);
  const std::size_t nv = model.neutral.positions.size();
  if (model.neutral.normals.size() == nv && nv > 0) {
    const Eigen::Isometry3f rough_from_model = frame.model_from_head.inverse();
    std::vector<Eigen::Vector3f> h(nv), n(nv);
    for (std::size_t v = 0; v < nv; ++v) {
      h[v] = rough_from_model * model.neutral.positions[v];
      n[v] = rough_from_model.linear() * model.neutral.normals[v];
    }
    int left_corner = -1, right_corner = -1;
    if (FindMouthCorners(h, n, model, &left_corner, &right_corner)) {
      frame.model_from_head.translation() =
          0.5f * (model.neutral.positions[left_corner] + model.neutral.positions[right_corner]);
      frame.origin = HeadOrigin::kMouthCorners;
    }
  }

  // Nose tip: the most forward vertex within 1.5 cm of the midline, 0.8-7 cm above the mouth.
  const Eigen::Isometry3f head_from_model = frame.model_from_head.inverse();
  float best = -1e9f;
  for (const Eigen::Vector3f& p : model.neutral.positions) {
    const Eigen::Vector3f h = head_from_model * p;
    if (std::abs(h.x()) > 0.015f || h.y() < 0.008f || h.y() > 0.07f) continue;
    if (h.z() > best) best = h.z(), frame.nose_tip_head = h;
  }
  // The model's own rim decision when it has one (personalisation found it in the depth).
  frame.rim_up_m = std::isnan(model.headset_rim_up_m) ? frame.nose_tip_head.y() + kRimAboveNoseTipM
                                                      : model.headset_rim_up_m;
  return frame;
}

Eigen::Vector3f MouthCentre(const FaceModel& model) {
  return FindHeadFrame(model).model_from_head.translation();
}

}  // namespace facecast::capture::face
