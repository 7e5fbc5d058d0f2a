// The avatar-only parts (avatar_parts.h): every part is there and deterministic, and each target
// moves what it should: eyeBlink closes the lids over the eye (seen from the front, by ray casts
// independent of how the lids are built), eyeLook turns the eye rigidly, jawOpen moves the lower
// teeth and the tongue but not the upper teeth, the brows follow the brow channels as the skin
// under them, and in the glb the parts are their own meshes and materials on a rig whose head the
// pose turns while the face stays where the face model has it.
#include "facecast/capture/face/avatar_parts.h"

#include <gtest/gtest.h>
#include <tiny_gltf.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <map>
#include <optional>
#include <string>

#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/gltf_avatar.h"
#include "facecast/shared/files.h"

namespace facecast::capture::face {
namespace {

using Eigen::Vector3f;

const FaceModel& Generic() {
  static const FaceModel model = GenerateFaceModel();
  return model;
}
const FaceModel& Avatar() {
  static const FaceModel avatar = MakeAvatar(Generic(), 1);
  return avatar;
}
const std::vector<AvatarPart>& Parts() {
  static const std::vector<AvatarPart> parts = [] {
    AvatarPartsOptions options;
    options.identity = 1;
    options.skin = SkinTone(1);
    return BuildAvatarParts(Generic(), Avatar(), options);
  }();
  return parts;
}
const AvatarPart& Part(const std::string& name) {
  for (const AvatarPart& p : Parts()) {
    if (p.name == name) return p;
  }
  ADD_FAILURE() << "no part " << name;
  return Parts().front();
}
// The part's vertices with target `name` at weight `w` (all zero when the part lacks it).
std::vector<Vector3f> Posed(const AvatarPart& part, const std::map<std::string, float>& weights) {
  std::vector<Vector3f> p = part.positions;
  for (std::size_t t = 0; t < part.target_names.size(); ++t) {
    auto it = weights.find(part.target_names[t]);
    if (it == weights.end()) continue;
    for (std::size_t v = 0; v < p.size(); ++v) p[v] += it->second * part.targets[t][v];
  }
  return p;
}
const std::vector<Vector3f>* Target(const AvatarPart& part, const std::string& name) {
  for (std::size_t t = 0; t < part.target_names.size(); ++t) {
    if (part.target_names[t] == name) return &part.targets[t];
  }
  return nullptr;
}

// The first surface a ray along -Z from (x, y, +1) meets: its depth, or nullopt.
std::optional<float> HitAlongMinusZ(const std::vector<Vector3f>& p,
                                    const std::vector<std::uint32_t>& ix, float x, float y) {
  std::optional<float> best;
  for (std::size_t t = 0; t + 2 < ix.size(); t += 3) {
    const Vector3f &a = p[ix[t]], &b = p[ix[t + 1]], &c = p[ix[t + 2]];
    const float d = (b.x() - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (b.y() - a.y());
    if (std::abs(d) < 1e-14f) continue;
    const float wb = ((x - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (y - a.y())) / d;
    const float wc = ((b.x() - a.x()) * (y - a.y()) - (x - a.x()) * (b.y() - a.y())) / d;
    if (wb < 0.0f || wc < 0.0f || wb + wc > 1.0f) continue;
    const float z = (1.0f - wb - wc) * a.z() + wb * b.z() + wc * c.z();
    if (!best || z > *best) best = z;
  }
  return best;
}

// The centre of an eye sphere: the middle of its vertices' box.
Vector3f EyeCentre(int side) {
  const AvatarPart& eyes = Part("eyes");
  Vector3f lo = Vector3f::Constant(1.0f), hi = -lo;
  for (const Vector3f& p : eyes.positions) {
    if (p.x() * side > 0.0f) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  }
  return 0.5f * (lo + hi);
}

// Of rays through a square around an eye's centre, the share that meets the eye before the lids.
double EyeVisible(int side, const std::map<std::string, float>& weights) {
  const AvatarPart& eyes = Part("eyes");
  const AvatarPart& lids = Part("eyelids");
  const std::vector<Vector3f> e = Posed(eyes, weights), l = Posed(lids, weights);
  const Vector3f c = EyeCentre(side);
  int seen = 0, rays = 0;
  for (int i = -8; i <= 8; ++i) {
    for (int j = -8; j <= 8; ++j) {
      const float x = c.x() + 0.0009f * i, y = c.y() + 0.0009f * j;
      const std::optional<float> eye = HitAlongMinusZ(e, eyes.indices, x, y);
      if (!eye) continue;
      ++rays;
      const std::optional<float> lid = HitAlongMinusZ(l, lids.indices, x, y);
      seen += !lid || *eye > *lid;
    }
  }
  return rays == 0 ? 0.0 : static_cast<double>(seen) / rays;
}

TEST(AvatarParts, EveryPartIsThereAndDeterministic) {
  for (const char* name : {"eyes", "eyelids", "brows", "teeth", "tongue", "hair", "body"}) {
    const AvatarPart& p = Part(name);
    EXPECT_GT(p.positions.size(), 50u) << name;
    EXPECT_EQ(p.normals.size(), p.positions.size()) << name;
    EXPECT_EQ(p.colors.size(), p.positions.size()) << name;
    EXPECT_EQ(p.indices.size() % 3, 0u) << name;
    for (std::uint32_t i : p.indices) ASSERT_LT(i, p.positions.size()) << name;
    for (const auto& t : p.targets) EXPECT_EQ(t.size(), p.positions.size()) << name;
  }
  AvatarPartsOptions options;
  options.identity = 1;
  options.skin = SkinTone(1);
  const std::vector<AvatarPart> again = BuildAvatarParts(Generic(), Avatar(), options);
  ASSERT_EQ(again.size(), Parts().size());
  for (std::size_t i = 0; i < again.size(); ++i) {
    EXPECT_EQ(again[i].positions, Parts()[i].positions) << again[i].name;
    EXPECT_EQ(again[i].targets, Parts()[i].targets) << again[i].name;
  }
  // Another identity: another hair colour.
  options.identity = 2;
  const std::vector<AvatarPart> other =
      BuildAvatarParts(Generic(), MakeAvatar(Generic(), 2), options);
  EXPECT_NE(other[5].colors[0], Parts()[5].colors[0]);
}

TEST(AvatarParts, BlinkClosesTheLidsOverTheEyeOnItsSideOnly) {
  const double open_left = EyeVisible(1, {});
  const double open_right = EyeVisible(-1, {});
  std::printf("eye visible from the front, open: left %.2f right %.2f\n", open_left, open_right);
  EXPECT_GT(open_left, 0.3);
  EXPECT_NEAR(open_left, open_right, 0.05);  // Mirror images.
  const double closed_left = EyeVisible(1, {{"eyeBlinkLeft", 1.0f}});
  const double right_meanwhile = EyeVisible(-1, {{"eyeBlinkLeft", 1.0f}});
  std::printf("eyeBlinkLeft = 1: left %.3f right %.2f\n", closed_left, right_meanwhile);
  EXPECT_LT(closed_left, 0.01);
  EXPECT_DOUBLE_EQ(right_meanwhile, open_right);
  // Half a blink hides part of the eye; wide opens it further, squint and cheekSquint narrow it.
  const double half = EyeVisible(1, {{"eyeBlinkLeft", 0.5f}});
  EXPECT_LT(half, open_left * 0.8);
  EXPECT_GT(half, closed_left);
  EXPECT_GT(EyeVisible(1, {{"eyeWideLeft", 1.0f}}), open_left);
  EXPECT_LT(EyeVisible(1, {{"eyeSquintLeft", 1.0f}}), open_left);
  EXPECT_LT(EyeVisible(1, {{"cheekSquintLeft", 1.0f}}), open_left);
  EXPECT_LT(EyeVisible(1, {{"browDownLeft", 1.0f}}), open_left);
}

TEST(AvatarParts, EyeLookTurnsOneEyeRigidly) {
  const AvatarPart& eyes = Part("eyes");
  for (int side : {1, -1}) {
    const std::string lr = side > 0 ? "Left" : "Right";
    const Vector3f c = EyeCentre(side);
    // The pupil: the most forward vertex of that eye.
    std::size_t pupil = 0;
    for (std::size_t v = 0; v < eyes.positions.size(); ++v) {
      if (eyes.positions[v].x() * side > 0.0f &&
          (eyes.positions[pupil].x() * side <= 0.0f ||
           eyes.positions[v].z() > eyes.positions[pupil].z()))
        pupil = v;
    }
    for (const char* look : {"eyeLookUp", "eyeLookDown", "eyeLookIn", "eyeLookOut"}) {
      const std::vector<Vector3f>* d = Target(eyes, look + lr);
      ASSERT_NE(d, nullptr) << look << lr;
      for (std::size_t v = 0; v < eyes.positions.size(); ++v) {
        const Vector3f moved = eyes.positions[v] + (*d)[v];
        if (eyes.positions[v].x() * side > 0.0f) {
          EXPECT_NEAR((moved - c).norm(), (eyes.positions[v] - c).norm(), 2e-6f) << look << lr;
        } else {
          EXPECT_TRUE((*d)[v].isZero(0.0f)) << look << lr << " moves the other eye";
        }
      }
      const Vector3f m = (*d)[pupil];
      const std::string name = look;
      if (name == "eyeLookUp") {
        EXPECT_GT(m.y(), 0.003f);
      }
      if (name == "eyeLookDown") {
        EXPECT_LT(m.y(), -0.003f);
      }
      // Out is away from the nose: +x for the left eye; in is towards it.
      if (name == "eyeLookOut") {
        EXPECT_GT(m.x() * side, 0.003f);
      }
      if (name == "eyeLookIn") {
        EXPECT_LT(m.x() * side, -0.003f);
      }
    }
  }
}

TEST(AvatarParts, JawOpenMovesTheLowerTeethAndTongueNotTheUpperTeeth) {
  const MouthGeometry m = GeneratedMouth();
  const AvatarPart& teeth = Part("teeth");
  const std::vector<Vector3f>* jaw = Target(teeth, "jawOpen");
  ASSERT_NE(jaw, nullptr);
  const int jaw_channel = *ChannelIndex("jawOpen");
  int upper = 0, lower = 0;
  for (std::size_t v = 0; v < teeth.positions.size(); ++v) {
    if ((*jaw)[v].norm() == 0.0f) {
      ++upper;
      continue;
    }
    ++lower;
    EXPECT_LT((*jaw)[v].y(), -0.01f) << "the lower teeth go down with the jaw";
    // As the face's lower lip nearest to them moves (the face's own jaw field): a rigid jaw
    // turns points a few millimetres apart by nearly the same.
    std::size_t nearest = 0;
    float best = 1.0f;
    for (std::size_t k = 0; k < Avatar().parts.size(); ++k) {
      if (Avatar().parts[k] != VertexPart::kLowerLip) continue;
      const float d = (Avatar().neutral.positions[k] - teeth.positions[v]).norm();
      if (d < best) best = d, nearest = k;
    }
    const Vector3f lip = Avatar().expressions[static_cast<std::size_t>(jaw_channel)][nearest];
    EXPECT_LT(((*jaw)[v] - lip).norm(), 0.004f) << "tooth vertex " << v;
  }
  EXPECT_GT(upper, 50);
  EXPECT_GT(lower, 50);
  // Upper teeth above lower ones, both about the lip line.
  float upper_low = 1.0f, lower_high = -1.0f;
  for (std::size_t v = 0; v < teeth.positions.size(); ++v) {
    if ((*jaw)[v].norm() > 0.0f)
      lower_high = std::max(lower_high, teeth.positions[v].y());
    else
      upper_low = std::min(upper_low, teeth.positions[v].y());
  }
  EXPECT_GT(upper_low, lower_high);
  EXPECT_NEAR(0.5f * (upper_low + lower_high), m.line_y, 0.01f);
  const AvatarPart& tongue = Part("tongue");
  const std::vector<Vector3f>* tongue_jaw = Target(tongue, "jawOpen");
  ASSERT_NE(tongue_jaw, nullptr);
  for (const Vector3f& d : *tongue_jaw) EXPECT_LT(d.y(), 0.0f);
  // Nothing above the mouth follows the jaw.
  for (const char* name : {"eyes", "eyelids", "brows", "body"})
    EXPECT_EQ(Target(Part(name), "jawOpen"), nullptr) << name;
}

TEST(AvatarParts, BrowsFollowTheBrowChannelsAsTheSkinUnderThem) {
  const AvatarPart& brows = Part("brows");
  for (const char* channel :
       {"browInnerUp", "browDownLeft", "browDownRight", "browOuterUpLeft", "browOuterUpRight"}) {
    const std::vector<Vector3f>* d = Target(brows, channel);
    ASSERT_NE(d, nullptr) << channel;
    float largest = 0.0f;
    for (const Vector3f& v : *d) largest = std::max(largest, v.norm());
    EXPECT_GT(largest, 0.002f) << channel;
    const std::string name = channel;
    const int side = name.ends_with("Left") ? 1 : name.ends_with("Right") ? -1 : 0;
    for (std::size_t v = 0; v < brows.positions.size(); ++v) {
      if (side != 0 && brows.positions[v].x() * side < -0.002f) {
        EXPECT_TRUE((*d)[v].isZero(0.0f)) << channel << " moves the other brow";
      }
      if (name.starts_with("browDown")) {
        EXPECT_LE((*d)[v].y(), 0.0f);
      }
      if (name.ends_with("Up") || name.starts_with("browOuterUp")) {
        EXPECT_GE((*d)[v].y(), 0.0f);
      }
    }
  }
  // Each brow vertex moves as the skin at its place: the mean of its deltas over the brow is the
  // mean of the skin's over the same patch, within the skin's variation there.
  const int inner = *ChannelIndex("browInnerUp");
  double brow_up = 0.0, skin_up = 0.0;
  int skin_n = 0;
  for (const Vector3f& v : *Target(brows, "browInnerUp")) brow_up += v.y();
  brow_up /= static_cast<double>(brows.positions.size());
  for (std::size_t v = 0; v < Avatar().neutral.positions.size(); ++v) {
    const Vector3f& p = Generic().neutral.positions[v];
    if (p.z() > 0.0f && std::abs(p.x()) > 0.011f && std::abs(p.x()) < 0.052f && p.y() > 0.034f &&
        p.y() < 0.047f) {
      skin_up += Avatar().expressions[static_cast<std::size_t>(inner)][v].y();
      ++skin_n;
    }
  }
  skin_up /= skin_n;
  EXPECT_NEAR(brow_up, skin_up, 0.4 * std::abs(skin_up) + 1e-4);
  // Lower-face channels never reach the brows; of them only the jaw reaches the hair, at the
  // sideburns in front of the ears (the hair there lies on the skin the jaw stretches).
  const AvatarPart& hair = Part("hair");
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    const std::string name(kChannels[static_cast<std::size_t>(c)].name);
    EXPECT_EQ(Target(brows, name), nullptr) << name;
    const std::vector<Vector3f>* d = Target(hair, name);
    if (name != "jawOpen") {
      EXPECT_EQ(d, nullptr) << name;
      continue;
    }
    ASSERT_NE(d, nullptr);
    for (std::size_t v = 0; v < hair.positions.size(); ++v) {
      if (!(*d)[v].isZero(0.0f)) {
        EXPECT_LT(hair.positions[v].y(), 0.01f);
      }
    }
  }
}

TEST(AvatarParts, BodyTurnsWithTheHeadAtTheTopOnly) {
  const AvatarPart& body = Part("body");
  ASSERT_EQ(body.head_share.size(), body.positions.size());
  EXPECT_TRUE(body.targets.empty());
  for (std::size_t v = 0; v < body.positions.size(); ++v) {
    const float y = body.positions[v].y();
    EXPECT_GE(body.head_share[v], 0.0f);
    EXPECT_LE(body.head_share[v], 1.0f);
    if (y > -0.07f) {
      EXPECT_EQ(body.head_share[v], 1.0f);
    }
    if (y < -0.16f) {
      EXPECT_EQ(body.head_share[v], 0.0f);
    }
  }
  for (const AvatarPart& p : Parts()) {
    if (p.name != "body") {
      EXPECT_TRUE(p.head_share.empty()) << p.name;
    }
  }
}

TEST(AvatarParts, GlbHasEachPartAsItsOwnMeshOnARig) {
  Result<std::string> glb = EncodeProjectAvatar(Generic(), "a", 1);
  ASSERT_TRUE(glb.ok()) << glb.message();
  EXPECT_LT(glb->size(), 5u << 19);  // 2.5 MB: the morph targets are sparse.
  tinygltf::TinyGLTF loader;
  tinygltf::Model g;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromMemory(&g, &err, &warn,
                                          reinterpret_cast<const unsigned char*>(glb->data()),
                                          static_cast<unsigned>(glb->size())))
      << err;
  ASSERT_EQ(g.meshes.size(), 1 + Parts().size());
  ASSERT_EQ(g.materials.size(), 1 + Parts().size());
  std::map<std::string, int> node;
  for (std::size_t n = 0; n < g.nodes.size(); ++n) node[g.nodes[n].name] = static_cast<int>(n);
  for (const char* name : {"face", "head", "neck", "chest", "eyes", "body"})
    ASSERT_TRUE(node.count(name)) << name;
  ASSERT_EQ(g.skins.size(), 1u);
  EXPECT_EQ(g.nodes[static_cast<std::size_t>(node["body"])].skin, 0);
  // The face and the rigid parts hang from the head joint; the head joint is back at the origin.
  const auto& head = g.nodes[static_cast<std::size_t>(node["head"])];
  EXPECT_NE(std::find(head.children.begin(), head.children.end(), node["face"]),
            head.children.end());
  EXPECT_NE(std::find(head.children.begin(), head.children.end(), node["eyes"]),
            head.children.end());
  const auto& neck = g.nodes[static_cast<std::size_t>(node["neck"])];
  for (int k = 0; k < 3; ++k) EXPECT_EQ(head.translation[k] + neck.translation[k], 0.0);
  // Every part's targets are named in its mesh's extras.
  for (std::size_t m = 1; m < g.meshes.size(); ++m) {
    const auto& prim = g.meshes[m].primitives.at(0);
    EXPECT_TRUE(prim.attributes.count("COLOR_0")) << g.meshes[m].name;
    if (prim.targets.empty()) continue;
    EXPECT_TRUE(
        g.accessors[static_cast<std::size_t>(prim.targets[0].at("POSITION"))].sparse.isSparse)
        << g.meshes[m].name;
    EXPECT_EQ(g.meshes[m].extras.Get("targetNames").ArrayLen(), prim.targets.size());
  }
  // The face model the tracker reads from it is the avatar's face, unchanged by the parts.
  const auto path = std::filesystem::temp_directory_path() /
                    ("facecast_parts_test_" + std::to_string(::getpid()) + ".glb");
  ASSERT_TRUE(WriteFileAtomically(path, *glb).ok());
  Result<FaceModel> back = LoadFaceModelAny(path);
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_EQ(back->neutral.positions, Avatar().neutral.positions);
  for (int c = 0; c < kChannelCount; ++c)
    EXPECT_EQ(back->expressions[c], Avatar().expressions[c]) << kChannels[c].name;
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace facecast::capture::face
