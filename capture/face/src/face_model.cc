// FaceModel helpers and its binary form (.fcface, documented in capture/face/README.md).
#include "facecast/capture/face/face_model.h"

#include <cmath>
#include <cstring>
#include <string_view>

#include <Eigen/Geometry>

#include "facecast/shared/files.h"

namespace facecast::capture::face {
namespace {

constexpr char kMagic[8] = {'F', 'C', 'F', 'A', 'C', 'E', '\0', '\0'};
constexpr std::uint32_t kVersion = 1;

std::uint32_t Fnv1a(std::string_view bytes) {
  std::uint32_t h = 2166136261u;
  for (char c : bytes) {
    h ^= static_cast<std::uint8_t>(c);
    h *= 16777619u;
  }
  return h;
}

class Writer {
 public:
  void Bytes(const void* p, std::size_t n) { out_.append(static_cast<const char*>(p), n); }
  template <typename T>
  void Pod(T v) {
    Bytes(&v, sizeof v);
  }
  template <int N>
  void Vectors(const std::vector<Eigen::Matrix<float, N, 1>>& v) {
    for (const auto& x : v) Bytes(x.data(), sizeof(float) * N);
  }
  std::string& out() { return out_; }

 private:
  std::string out_;
};

class Reader {
 public:
  Reader(std::string_view bytes, std::string source) : bytes_(bytes), source_(std::move(source)) {}
  Status Bytes(void* p, std::size_t n, const char* what) {
    if (bytes_.size() - pos_ < n) {
      return Status::Error(source_ + ": truncated at byte " + std::to_string(pos_) + " reading " + what);
    }
    std::memcpy(p, bytes_.data() + pos_, n);
    pos_ += n;
    return Status::Ok();
  }
  template <typename T>
  Status Pod(T* v, const char* what) {
    return Bytes(v, sizeof *v, what);
  }
  template <int N>
  Status Vectors(std::size_t count, std::vector<Eigen::Matrix<float, N, 1>>* v, const char* what) {
    if ((bytes_.size() - pos_) / (sizeof(float) * N) < count) {
      return Status::Error(source_ + ": truncated at byte " + std::to_string(pos_) + " reading " + what);
    }
    v->resize(count);
    for (auto& x : *v) FACECAST_RETURN_IF_ERROR(Bytes(x.data(), sizeof(float) * N, what));
    for (const auto& x : *v) {
      if (!x.allFinite()) return Error(std::string("non-finite value in ") + what);
    }
    return Status::Ok();
  }
  Status Error(const std::string& what) const {
    return Status::Error(source_ + ": byte " + std::to_string(pos_) + ": " + what);
  }
  std::size_t pos() const { return pos_; }

 private:
  std::string_view bytes_;
  std::string source_;
  std::size_t pos_ = 0;
};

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
    if (i >= n) return Status::Error("face model: triangle index " + std::to_string(i) + " out of range");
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
      return Status::Error("face model: non-finite delta in '" + std::string(kChannels[c].name) + "'");
    }
  }
  for (std::size_t k = 0; k < m.identity.size(); ++k) {
    if (m.identity[k].size() != n) {
      return Status::Error("face model: identity component " + std::to_string(k) + " has the wrong size");
    }
  }
  if (m.parts.size() != n) return Status::Error("face model: parts do not have one entry per vertex");
  for (std::int32_t l : m.landmarks) {
    if (l < 0 || static_cast<std::size_t>(l) >= n) {
      return Status::Error("face model: landmark vertex " + std::to_string(l) + " out of range");
    }
  }
  return Status::Ok();
}

void ComputeNormals(const std::vector<Eigen::Vector3f>& positions, const std::vector<std::uint32_t>& indices,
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

std::vector<Eigen::Vector3f> IdentityShape(const FaceModel& model, const std::vector<double>& coefficients) {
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
  Writer w;
  w.Bytes(kMagic, sizeof kMagic);
  w.Pod<std::uint32_t>(kVersion);
  w.Pod<std::uint32_t>(static_cast<std::uint32_t>(m.neutral.positions.size()));
  w.Pod<std::uint32_t>(static_cast<std::uint32_t>(m.neutral.indices.size() / 3));
  w.Pod<std::uint32_t>(kChannelCount);
  w.Pod<std::uint32_t>(static_cast<std::uint32_t>(m.identity.size()));
  w.Pod<std::uint32_t>(static_cast<std::uint32_t>(m.landmarks.size()));
  w.Vectors(m.neutral.positions);
  w.Vectors(m.neutral.normals);
  w.Vectors(m.neutral.uvs);
  w.Vectors(m.neutral.colors);
  for (VertexPart p : m.parts) w.Pod(static_cast<std::uint8_t>(p));
  for (std::uint32_t i : m.neutral.indices) w.Pod(i);
  for (int c = 0; c < kChannelCount; ++c) {
    w.Pod(static_cast<std::uint8_t>(kChannels[c].name.size()));
    w.Bytes(kChannels[c].name.data(), kChannels[c].name.size());
    w.Pod<std::uint8_t>(m.has_expression[c] ? 1 : 0);
    w.Vectors(m.expressions[c]);
  }
  for (const auto& comp : m.identity) w.Vectors(comp);
  for (std::int32_t l : m.landmarks) w.Pod(l);
  w.Pod(Fnv1a(w.out()));
  return std::move(w.out());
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
  Reader r(data, source);
  char magic[8];
  FACECAST_RETURN_IF_ERROR(r.Bytes(magic, sizeof magic, "magic"));
  if (std::memcmp(magic, kMagic, sizeof magic) != 0) return r.Error("not a .fcface file (bad magic)");
  std::uint32_t version, nv, nt, nc, nk, nl;
  FACECAST_RETURN_IF_ERROR(r.Pod(&version, "version"));
  if (version != kVersion) {
    return r.Error("unsupported version " + std::to_string(version) + " (expected " + std::to_string(kVersion) + ")");
  }
  FACECAST_RETURN_IF_ERROR(r.Pod(&nv, "vertex count"));
  FACECAST_RETURN_IF_ERROR(r.Pod(&nt, "triangle count"));
  FACECAST_RETURN_IF_ERROR(r.Pod(&nc, "channel count"));
  FACECAST_RETURN_IF_ERROR(r.Pod(&nk, "identity count"));
  FACECAST_RETURN_IF_ERROR(r.Pod(&nl, "landmark count"));
  // Size check before allocating anything the header asks for.
  const std::uint64_t need = std::uint64_t{nv} * (12 * 3 + 8 + 1 + 12 * (std::uint64_t{nc} + nk)) +
                             std::uint64_t{nt} * 12 + std::uint64_t{nl} * 4;
  if (nc != kChannelCount) {
    return r.Error("channel count " + std::to_string(nc) + ", expected " + std::to_string(kChannelCount));
  }
  if (nv == 0 || nt == 0) return r.Error("empty mesh in the header");
  if (need > data.size()) {
    return r.Error("truncated: the header promises at least " + std::to_string(need) + " bytes, the file has " +
                   std::to_string(data.size()));
  }
  FaceModel m;
  FACECAST_RETURN_IF_ERROR(r.Vectors(nv, &m.neutral.positions, "positions"));
  FACECAST_RETURN_IF_ERROR(r.Vectors(nv, &m.neutral.normals, "normals"));
  FACECAST_RETURN_IF_ERROR(r.Vectors(nv, &m.neutral.uvs, "uvs"));
  FACECAST_RETURN_IF_ERROR(r.Vectors(nv, &m.neutral.colors, "colors"));
  m.parts.resize(nv);
  for (auto& p : m.parts) {
    std::uint8_t b;
    FACECAST_RETURN_IF_ERROR(r.Pod(&b, "vertex part"));
    if (b > static_cast<std::uint8_t>(VertexPart::kEye)) return r.Error("bad vertex part " + std::to_string(b));
    p = static_cast<VertexPart>(b);
  }
  m.neutral.indices.resize(std::size_t{nt} * 3);
  for (auto& i : m.neutral.indices) FACECAST_RETURN_IF_ERROR(r.Pod(&i, "indices"));
  for (int c = 0; c < kChannelCount; ++c) {
    std::uint8_t len, has;
    char name[256];
    FACECAST_RETURN_IF_ERROR(r.Pod(&len, "channel name length"));
    FACECAST_RETURN_IF_ERROR(r.Bytes(name, len, "channel name"));
    if (std::string_view(name, len) != kChannels[c].name) {
      return r.Error("channel " + std::to_string(c) + " is '" + std::string(name, len) + "', expected '" +
                     std::string(kChannels[c].name) + "'");
    }
    FACECAST_RETURN_IF_ERROR(r.Pod(&has, "has_expression"));
    m.has_expression[c] = has != 0;
    FACECAST_RETURN_IF_ERROR(r.Vectors(nv, &m.expressions[c], "expression deltas"));
  }
  m.identity.resize(nk);
  for (auto& comp : m.identity) FACECAST_RETURN_IF_ERROR(r.Vectors(nv, &comp, "identity component"));
  m.landmarks.resize(nl);
  for (auto& l : m.landmarks) FACECAST_RETURN_IF_ERROR(r.Pod(&l, "landmarks"));
  const std::size_t body = r.pos();
  std::uint32_t checksum;
  FACECAST_RETURN_IF_ERROR(r.Pod(&checksum, "checksum"));
  if (checksum != Fnv1a(std::string_view(data).substr(0, body))) return r.Error("checksum mismatch (corrupt file)");
  if (r.pos() != data.size()) return r.Error("trailing bytes after the checksum");
  Status valid = ValidateFaceModel(m);
  if (!valid.ok()) return Status::Error(source + ": " + valid.message());
  return m;
}

}  // namespace facecast::capture::face
