// FaceModel helpers and its binary form (.fcface, documented in capture/face/README.md).
#include "facecast/capture/face/face_model.h"

#include <Eigen/Geometry>
#include <cmath>
#include <cstring>
#include <string_view>

#include "facecast/shared/binary_io.h"
#include "facecast/shared/files.h"

namespace facecast::capture::face {
namespace {

// Version 2 appends the headset rim (FaceModel::headset_rim_up_m). A model without one is still
// written as version 1, byte for byte as before, and version-1 files still load (rim NaN).
constexpr BinaryFormat kFormat{std::string_view("FCFACE\0\0", 8), 2, ".fcface"};
constexpr BinaryFormat kFormatV1{std::string_view("FCFACE\0\0", 8), 1, ".fcface"};

template <int N>
void PutVectors(const std::vector<Eigen::Matrix<float, N, 1>>& v, BinaryWriter* w) {
  for (const auto& x : v) w->PodArray(x.data(), N);
}

// Checks the size before allocating, and that every value is finite.
template <int N>
Status GetVectors(std::size_t count, std::vector<Eigen::Matrix<float, N, 1>>* v, const char* what,
                  BinaryReader* r) {
  if (r->remaining() / (sizeof(float) * N) < count) {
    return r->Error(std::string("truncated reading '") + what + "' (" + std::to_string(count) +
                    " vectors)");
  }
  v->resize(count);
  for (auto& x : *v) FACECAST_RETURN_IF_ERROR(r->PodArray(x.data(), N, what));
  for (const auto& x : *v) {
    if (!x.allFinite()) return r->Error(std::string("non-finite value in ") + what);
  }
  return Status::Ok();
}

template <typename T>
bool AllFinite(const std::vector<T>& v) {
  for (const auto& x : v) {
    if (!x.allFinite()) return false;
  }
  return true;
}

}  // namespace

Status ValidateFaceModel(const FaceModel& m) {
  const std::size_t n = m.neutral.positions.size();
  if (n == 0) return Status::Error("face model has no vertices");
  if (m.neutral.normals.size() != n || m.neutral.uvs.size() != n || m.neutral.colors.size() != n) {
    return Status::Error("face model: normals/uvs/colors do not have one entry per vertex");
  }
  if (m.neutral.indices.empty() || m.neutral.indices.size() % 3 != 0) {
    return Status::Error("face model: index count is not a positive multiple of 3");
  }
  for (std::uint32_t i : m.neutral.indices) {
    if (i >= n)
      return Status::Error("face model: triangle index " + std::to_string(i) + " out of range");
  }
  if (!AllFinite(m.neutral.positions) || !AllFinite(m.neutral.normals)) {
    return Status::Error("face model: non-finite neutral position or normal");
  }
  for (int c = 0; c < kChannelCount; ++c) {
    if (m.expressions[c].size() != n) {
      return Status::Error("face model: expression '" + std::string(kChannels[c].name) +
                           "' does not have one delta per vertex");
    }
    if (!AllFinite(m.expressions[c])) {
      return Status::Error("face model: non-finite delta in '" + std::string(kChannels[c].name) +
                           "'");
    }
  }
  for (std::size_t k = 0; k < m.identity.size(); ++k) {
    if (m.identity[k].size() != n) {
      return Status::Error("face model: identity component " + std::to_string(k) +
                           " has the wrong size");
    }
  }
  if (m.parts.size() != n)
    return Status::Error("face model: parts do not have one entry per vertex");
  for (std::int32_t l : m.landmarks) {
    if (l < 0 || static_cast<std::size_t>(l) >= n) {
      return Status::Error("face model: landmark vertex " + std::to_string(l) + " out of range");
    }
  }
  if (!std::isnan(m.headset_rim_up_m) &&
      !(m.headset_rim_up_m > 0.0f && m.headset_rim_up_m < 0.3f)) {
    return Status::Error("face model: headset rim " + std::to_string(m.headset_rim_up_m) +
                         " m above the mouth, expected NaN (none) or in (0, 0.3)");
  }
  return Status::Ok();
}

void ComputeNormals(const std::vector<Eigen::Vector3f>& positions,
                    const std::vector<std::uint32_t>& indices,
                    std::vector<Eigen::Vector3f>* normals) {
  std::vector<Eigen::Vector3d> acc(positions.size(), Eigen::Vector3d::Zero());
  for (std::size_t k = 0; k + 2 < indices.size(); k += 3) {
    const Eigen::Vector3d a = positions[indices[k]].cast<double>();
    const Eigen::Vector3d b = positions[indices[k + 1]].cast<double>();
    const Eigen::Vector3d c = positions[indices[k + 2]].cast<double>();
    const Eigen::Vector3d n = (b - a).cross(c - a);  // Twice the area, outward for CCW.
    for (int i = 0; i < 3; ++i) acc[indices[k + i]] += n;
  }
  normals->resize(positions.size());
  for (std::size_t v = 0; v < positions.size(); ++v) {
    double len = acc[v].norm();
    (*normals)[v] = len > 0.0 ? (acc[v] / len).cast<float>() : Eigen::Vector3f(0.0f, 0.0f, 1.0f);
  }
}

std::vector<Eigen::Vector3f> IdentityShape(const FaceModel& model,
                                           const std::vector<double>& coefficients) {
  FACECAST_CHECK(coefficients.size() <= model.identity.size());
  std::vector<Eigen::Vector3f> out = model.neutral.positions;
  for (std::size_t k = 0; k < coefficients.size(); ++k) {
    const float a = static_cast<float>(coefficients[k]);
    if (a == 0.0f) continue;
    for (std::size_t v = 0; v < out.size(); ++v) out[v] += a * model.identity[k][v];
  }
  return out;
}

FaceModel WithIdentity(const FaceModel& model, const std::vector<double>& coefficients) {
  FaceModel out = model;
  out.neutral.positions = IdentityShape(model, coefficients);
  ComputeNormals(out.neutral.positions, out.neutral.indices, &out.neutral.normals);
  return out;
}

Result<std::string> EncodeFaceModel(const FaceModel& m) {
  FACECAST_RETURN_IF_ERROR(ValidateFaceModel(m));
  const bool has_rim = !std::isnan(m.headset_rim_up_m);
  BinaryWriter w(has_rim ? kFormat : kFormatV1);
  w.Pod<std::uint32_t>(static_cast<std::uint32_t>(m.neutral.positions.size()));
  w.Pod<std::uint32_t>(static_cast<std::uint32_t>(m.neutral.indices.size() / 3));
  w.Pod<std::uint32_t>(kChannelCount);
  w.Pod<std::uint32_t>(static_cast<std::uint32_t>(m.identity.size()));
  w.Pod<std::uint32_t>(static_cast<std::uint32_t>(m.landmarks.size()));
  PutVectors(m.neutral.positions, &w);
  PutVectors(m.neutral.normals, &w);
  PutVectors(m.neutral.uvs, &w);
  PutVectors(m.neutral.colors, &w);
  for (VertexPart p : m.parts) w.Pod(static_cast<std::uint8_t>(p));
  w.PodArray(m.neutral.indices.data(), m.neutral.indices.size());
  for (int c = 0; c < kChannelCount; ++c) {
    w.Pod(static_cast<std::uint8_t>(kChannels[c].name.size()));
    w.Bytes(kChannels[c].name);
    w.Pod<std::uint8_t>(m.has_expression[c] ? 1 : 0);
    PutVectors(m.expressions[c], &w);
  }
  for (const auto& comp : m.identity) PutVectors(comp, &w);
  w.PodArray(m.landmarks.data(), m.landmarks.size());
  if (has_rim) w.Pod<float>(m.headset_rim_up_m);
  return std::move(w).Finish();
}

Status SaveFaceModel(const FaceModel& m, const std::filesystem::path& path) {
  Result<std::string> bytes = EncodeFaceModel(m);
  if (!bytes.ok()) return bytes.status();
  return WriteFileAtomically(path, *bytes);
}

Result<FaceModel> LoadFaceModel(const std::filesystem::path& path) {
  Result<std::string> bytes = ReadFile(path);
  if (!bytes.ok()) return bytes.status();
  return DecodeFaceModel(*bytes, path.string());
}

Result<FaceModel> DecodeFaceModel(std::string_view data, const std::string& source) {
  std::uint32_t version = 0;
  if (data.size() >= 12) std::memcpy(&version, data.data() + 8, 4);  // Little-endian hosts.
  const bool v1 = version == 1;
  Result<BinaryReader> opened = OpenBinary(data, v1 ? kFormatV1 : kFormat, source);
  if (!opened.ok()) return opened.status();
  BinaryReader& r = *opened;
  std::uint32_t nv = 0, nt = 0, nc = 0, nk = 0, nl = 0;
  FACECAST_RETURN_IF_ERROR(r.Pod(&nv, "vertex count"));
  FACECAST_RETURN_IF_ERROR(r.Pod(&nt, "triangle count"));
  FACECAST_RETURN_IF_ERROR(r.Pod(&nc, "channel count"));
  FACECAST_RETURN_IF_ERROR(r.Pod(&nk, "identity count"));
  FACECAST_RETURN_IF_ERROR(r.Pod(&nl, "landmark count"));
  // Size check before allocating anything the header asks for.
  const std::uint64_t need = std::uint64_t{nv} * (12 * 3 + 8 + 1 + 12 * (std::uint64_t{nc} + nk)) +
                             std::uint64_t{nt} * 12 + std::uint64_t{nl} * 4;
  if (nc != kChannelCount) {
    return r.Error("channel count " + std::to_string(nc) + ", expected " +
                   std::to_string(kChannelCount));
  }
  if (nv == 0 || nt == 0) return r.Error("empty mesh in the header");
  if (need > r.remaining()) {
    return r.Error("truncated: the header promises at least " + std::to_string(need) +
                   " more bytes, the file has " + std::to_string(r.remaining()));
  }
  FaceModel m;
  FACECAST_RETURN_IF_ERROR(GetVectors(nv, &m.neutral.positions, "positions", &r));
  FACECAST_RETURN_IF_ERROR(GetVectors(nv, &m.neutral.normals, "normals", &r));
  FACECAST_RETURN_IF_ERROR(GetVectors(nv, &m.neutral.uvs, "uvs", &r));
  FACECAST_RETURN_IF_ERROR(GetVectors(nv, &m.neutral.colors, "colors", &r));
  m.parts.resize(nv);
  for (auto& p : m.parts) {
    std::uint8_t b = 0;
    FACECAST_RETURN_IF_ERROR(r.Pod(&b, "vertex part"));
    if (b > static_cast<std::uint8_t>(VertexPart::kEye))
      return r.Error("bad vertex part " + std::to_string(b));
    p = static_cast<VertexPart>(b);
  }
  m.neutral.indices.resize(std::size_t{nt} * 3);
  FACECAST_RETURN_IF_ERROR(
      r.PodArray(m.neutral.indices.data(), m.neutral.indices.size(), "indices"));
  for (int c = 0; c < kChannelCount; ++c) {
    std::uint8_t len = 0, has = 0;
    std::string_view name;
    FACECAST_RETURN_IF_ERROR(r.Pod(&len, "channel name length"));
    FACECAST_RETURN_IF_ERROR(r.View(len, &name, "channel name"));
    if (name != kChannels[c].name) {
      return r.Error("channel " + std::to_string(c) + " is '" + std::string(name) +
                     "', expected '" + std::string(kChannels[c].name) + "'");
    }
    FACECAST_RETURN_IF_ERROR(r.Pod(&has, "has_expression"));
    m.has_expression[c] = has != 0;
    FACECAST_RETURN_IF_ERROR(GetVectors(nv, &m.expressions[c], "expression deltas", &r));
  }
  m.identity.resize(nk);
  for (auto& comp : m.identity)
    FACECAST_RETURN_IF_ERROR(GetVectors(nv, &comp, "identity component", &r));
  m.landmarks.resize(nl);
  FACECAST_RETURN_IF_ERROR(r.PodArray(m.landmarks.data(), m.landmarks.size(), "landmarks"));
  if (!v1) FACECAST_RETURN_IF_ERROR(r.Pod(&m.headset_rim_up_m, "headset rim"));
  FACECAST_RETURN_IF_ERROR(r.ExpectEnd());
  Status valid = ValidateFaceModel(m);
  if (!valid.ok()) return Status::Error(source + ": " + valid.message());
  return m;
}

}  // namespace facecast::capture::face
