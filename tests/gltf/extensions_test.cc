// The reader's extensions on compressed copies of the project's own avatar (assets/face), made here
// with the libraries' encoders (compressed_copies.h): each copy must read as the original does,
// within the precision its quantisation keeps. WebP and KTX2 textures, the load report, and the
// errors for a required extension we lack or a corrupt stream.
#include <gtest/gtest.h>
#include <webp/encode.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <glm/gtc/matrix_transform.hpp>

#include "compressed_copies.h"
#include "facecast/gltf/avatar_asset.h"
#include "facecast/gltf/glb.h"
#include "facecast/shared/files.h"

namespace facecast::gltf {
namespace {

using testing::DracoCopy;
using testing::Glb;
using testing::MeshoptCopy;

std::filesystem::path AvatarPath() {
  return std::filesystem::path(FACECAST_TEST_SOURCE_DIR) / "assets/face/facecast_face_a.glb";
}

std::string AvatarBytes() {
  Result<std::string> bytes = ReadFile(AvatarPath());
  EXPECT_TRUE(bytes.ok()) << bytes.message();
  return bytes.ok() ? *bytes : std::string();
}

Result<AvatarAsset> Parse(const std::string& bytes, const std::string& name) {
  return ParseAvatarAsset(bytes, name, std::filesystem::temp_directory_path());
}

// The face (mesh 0, the one the copies compress) with its node's world matrix.
struct Drawn {
  const Primitive* primitive = nullptr;
  glm::mat4 world{1.0f};
};
Drawn TheMesh(const AvatarAsset& asset) {
  std::vector<glm::mat4> world(asset.nodes.size(), glm::mat4(1.0f));
  Drawn drawn;
  for (int n : asset.node_order) {
    const Node& node = asset.nodes[static_cast<std::size_t>(n)];
    world[static_cast<std::size_t>(n)] =
        (node.parent >= 0 ? world[static_cast<std::size_t>(node.parent)] : glm::mat4(1.0f)) *
        node.LocalMatrix();
    if (node.mesh == 0) {
      drawn.primitive = &asset.meshes[static_cast<std::size_t>(node.mesh)].primitives[0];
      drawn.world = world[static_cast<std::size_t>(n)];
    }
  }
  return drawn;
}

struct Differences {
  float position = 0.0f;    // Metres, in the scene.
  float normal_cos = 1.0f;  // Worst cosine between normals.
  float uv = 0.0f;
  float colour = 0.0f;
  float delta = 0.0f;       // Morph position deltas, metres in the scene.
  float delta_size = 0.0f;  // The largest delta, for scale.
  bool same_indices = false;
};

Differences Compare(const AvatarAsset& a, const AvatarAsset& b) {
  const Drawn x = TheMesh(a), y = TheMesh(b);
  Differences d;
  const Primitive& p = *x.primitive;
  const Primitive& q = *y.primitive;
  EXPECT_EQ(p.vertex_count(), q.vertex_count());
  EXPECT_EQ(a.meshes[0].target_names, b.meshes[0].target_names);
  if (p.vertex_count() != q.vertex_count()) return d;
  const glm::mat3 xn(x.world), yn(y.world);
  for (std::size_t v = 0; v < p.vertex_count(); ++v) {
    const glm::vec3 pa(x.world * glm::vec4(p.positions[v], 1.0f));
    const glm::vec3 pb(y.world * glm::vec4(q.positions[v], 1.0f));
    d.position = std::max(d.position, glm::length(pa - pb));
    d.normal_cos = std::min(d.normal_cos, glm::dot(glm::normalize(xn * p.normals[v]),
                                                   glm::normalize(yn * q.normals[v])));
    d.uv = std::max(d.uv, glm::length(p.uvs[v] - q.uvs[v]));
    d.colour = std::max(d.colour, glm::length(p.colors[v] - q.colors[v]));
    for (std::size_t t = 0; t < p.position_deltas.size(); ++t) {
      const glm::vec3 da = xn * p.position_deltas[t][v];
      const glm::vec3 db = yn * q.position_deltas[t][v];
      d.delta = std::max(d.delta, glm::length(da - db));
      d.delta_size = std::max(d.delta_size, glm::length(da));
    }
  }
  // The same triangles in the same order; meshopt's index codec may rotate a triangle's corners.
  d.same_indices = p.indices.size() == q.indices.size();
  for (std::size_t i = 0; d.same_indices && i + 2 < p.indices.size(); i += 3) {
    bool same = false;
    for (std::size_t r = 0; r < 3; ++r) {
      same = same ||
             (p.indices[i] == q.indices[i + r] && p.indices[i + 1] == q.indices[i + (r + 1) % 3] &&
              p.indices[i + 2] == q.indices[i + (r + 2) % 3]);
    }
    d.same_indices = same;
  }
  return d;
}

const ExtensionReport* Report(const AvatarAsset& asset, const std::string& name) {
  for (const ExtensionReport& e : asset.extensions) {
    if (e.name == name) return &e;
  }
  return nullptr;
}

TEST(GltfExtensions, MeshoptQuantisedCopyReadsLikeTheOriginal) {
  const std::string original = AvatarBytes();
  const std::string packed = MeshoptCopy(original);
  Result<AvatarAsset> a = Parse(original, "original.glb");
  Result<AvatarAsset> b = Parse(packed, "meshopt.glb");
  ASSERT_TRUE(a.ok()) << a.message();
  ASSERT_TRUE(b.ok()) << b.message();
  const Differences d = Compare(*a, *b);
  // 14-bit positions over the head's extent (0.253 m): a step is 15.4 um, so at most half a step
  // per axis, sqrt(3) / 2 steps in all: 13.4 um.
  EXPECT_LT(d.position, 1.35e-5f);
  EXPECT_GT(d.normal_cos, 0.999f);  // 8-bit octahedral: under 2.6 degrees.
  EXPECT_EQ(d.uv, 0.0f);            // Float streams go through meshopt bit for bit.
  EXPECT_EQ(d.colour, 0.0f);
  EXPECT_LT(d.delta, 1e-4f * d.delta_size + 1e-7f);  // 15-bit exponential mantissa.
  EXPECT_TRUE(d.same_indices);
  EXPECT_EQ(a->bounds_min.x, a->bounds_min.x);
  EXPECT_NEAR(b->bounds_max.y, a->bounds_max.y, 1e-5f);
  const ExtensionReport* meshopt = Report(*b, "EXT_meshopt_compression");
  ASSERT_NE(meshopt, nullptr);
  EXPECT_TRUE(meshopt->required);
  EXPECT_EQ(meshopt->use, ExtensionUse::kUsed);
  // One view per accessor (the face's 4 attributes + indices + 2 per target, and the parts').
  const std::size_t views = Glb::Parse(original).json["accessors"].size();
  EXPECT_NE(meshopt->note.find(std::to_string(views) + " bufferViews"), std::string::npos)
      << meshopt->note;
  ASSERT_NE(Report(*b, "KHR_mesh_quantization"), nullptr);
  // Against the same data dense (the avatars store their morph targets sparse already).
  Glb dense = Glb::Parse(original);
  dense.Densify();
  const std::size_t dense_size = dense.Bytes().size();
  EXPECT_LT(packed.size(), dense_size / 2)
      << "meshopt copy " << packed.size() << " bytes, original made dense " << dense_size;
  EXPECT_NE(b->LoadReport().find("EXT_meshopt_compression (required): used"), std::string::npos)
      << b->LoadReport();
}

TEST(GltfExtensions, DracoCopyReadsLikeTheOriginal) {
  const std::string original = AvatarBytes();
  Result<AvatarAsset> a = Parse(original, "original.glb");
  Result<AvatarAsset> b = Parse(DracoCopy(original), "draco.glb");
  ASSERT_TRUE(a.ok()) << a.message();
  ASSERT_TRUE(b.ok()) << b.message();
  const Differences d = Compare(*a, *b);
  EXPECT_LT(d.position, 1e-5f);  // 16-bit positions over 0.25 m: 3.8 um steps.
  EXPECT_GT(d.normal_cos, 0.999f);
  EXPECT_LT(d.uv, 1e-3f);
  EXPECT_LT(d.colour, 5e-3f);  // 10-bit colours.
  EXPECT_EQ(d.delta, 0.0f);    // The morph targets are not in the Draco payload.
  EXPECT_TRUE(d.same_indices) << "sequential Draco keeps the vertex order";
  const ExtensionReport* draco = Report(*b, "KHR_draco_mesh_compression");
  ASSERT_NE(draco, nullptr);
  EXPECT_EQ(draco->use, ExtensionUse::kUsed);
  EXPECT_NE(draco->note.find("1 primitives"), std::string::npos) << draco->note;
}

TEST(GltfExtensions, CorruptCompressedStreamsAreErrorsThatNameTheView) {
  Glb meshopt = Glb::Parse(MeshoptCopy(AvatarBytes()));
  meshopt.json["bufferViews"][0]["extensions"]["EXT_meshopt_compression"]["byteLength"] = 12;
  Result<AvatarAsset> a = Parse(meshopt.Bytes(), "cut.glb");
  ASSERT_FALSE(a.ok());
  EXPECT_NE(a.message().find("cut.glb: bufferView 0 EXT_meshopt_compression"), std::string::npos)
      << a.message();
  Glb draco = Glb::Parse(DracoCopy(AvatarBytes()));
  const int view = draco
                       .json["meshes"][0]["primitives"][0]["extensions"]
                            ["KHR_draco_mesh_compression"]["bufferView"]
                       .get<int>();
  // Overwrite the payload after its header: Draco refuses it, or it yields indices out of range.
  const std::size_t start = draco.json["bufferViews"][view]["byteOffset"].get<std::size_t>();
  for (std::size_t i = start + 16; i < start + 400; ++i) draco.bin[i] = '\xFF';
  Result<AvatarAsset> b = Parse(draco.Bytes(), "bad_draco.glb");
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.message().find("bad_draco.glb: mesh '"), std::string::npos) << b.message();
}

// A 3x2 RGBA pattern with every channel different, so a swapped or dropped channel shows.
std::vector<std::uint8_t> Pattern() {
  std::vector<std::uint8_t> rgba(std::size_t{3} * 2 * 4);
  for (std::size_t i = 0; i < rgba.size(); ++i) rgba[i] = static_cast<std::uint8_t>(17 + 37 * i);
  return rgba;
}

// The avatar with a base colour texture whose image is `image` (in the BIN chunk).
Glb WithTexture(const std::string& image, const std::string& mime, const std::string& extension) {
  Glb glb = Glb::Parse(AvatarBytes());
  const int view = glb.AddView(image, &glb.bin, 0);
  glb.json["buffers"][0]["byteLength"] = glb.bin.size();
  glb.json["images"] = {{{"bufferView", view}, {"mimeType", mime}, {"name", "skin_albedo"}}};
  glb.json["textures"] = {{{"extensions", {{extension, {{"source", 0}}}}}}};
  glb.json["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = {{"index", 0}};
  glb.Uses(extension, true);
  return glb;
}

TEST(GltfExtensions, WebpTexturesDecodeThroughLibwebp) {
  const std::vector<std::uint8_t> rgba = Pattern();
  std::uint8_t* webp = nullptr;
  const std::size_t size = WebPEncodeLosslessRGBA(rgba.data(), 3, 2, 12, &webp);
  ASSERT_GT(size, 0u);
  const std::string image(reinterpret_cast<const char*>(webp), size);
  WebPFree(webp);
  Result<AvatarAsset> a =
      Parse(WithTexture(image, "image/webp", "EXT_texture_webp").Bytes(), "webp.glb");
  ASSERT_TRUE(a.ok()) << a.message();
  ASSERT_EQ(a->materials[0].base_color_image, 0);
  EXPECT_EQ(a->images[0].width, 3);
  EXPECT_EQ(a->images[0].height, 2);
  EXPECT_EQ(a->images[0].rgba, rgba);  // Lossless: every byte back.
  const ExtensionReport* report = Report(*a, "EXT_texture_webp");
  ASSERT_NE(report, nullptr);
  EXPECT_NE(report->note.find("1 images"), std::string::npos) << report->note;
}

TEST(GltfExtensions, Ktx2TexturesFallBackToTheFactorsWithOneWarningNamingThem) {
  std::string ktx2 = "\xABKTX 20\xBB\r\n\x1A\n";
  ktx2.resize(80, '\0');
  Result<AvatarAsset> a =
      Parse(WithTexture(ktx2, "image/ktx2", "KHR_texture_basisu").Bytes(), "basisu.glb");
  ASSERT_TRUE(a.ok()) << a.message();
  EXPECT_EQ(a->materials[0].base_color_image, -1);
  ASSERT_EQ(a->warnings.size(), 1u);
  EXPECT_NE(a->warnings[0].find("texture 0 (image 0 'skin_albedo') is KTX2"), std::string::npos)
      << a->warnings[0];
  const ExtensionReport* report = Report(*a, "KHR_texture_basisu");
  ASSERT_NE(report, nullptr);
  EXPECT_EQ(report->use, ExtensionUse::kIgnored);
  EXPECT_NE(a->LoadReport().find("warning: material"), std::string::npos) << a->LoadReport();
}

TEST(GltfExtensions, ARequiredExtensionWeLackIsRefusedByName) {
  Glb glb = Glb::Parse(AvatarBytes());
  glb.Uses("KHR_materials_unlit", false);
  glb.Uses("EXT_mesh_gpu_instancing", true);
  Result<AvatarAsset> a = Parse(glb.Bytes(), "instanced.glb");
  ASSERT_FALSE(a.ok());
  EXPECT_NE(a.message().find("instanced.glb: requires glTF extension(s) this reader does not "
                             "support: EXT_mesh_gpu_instancing"),
            std::string::npos)
      << a.message();
  // Optional: listed in the report as what it is.
  Glb optional = Glb::Parse(AvatarBytes());
  optional.Uses("KHR_materials_unlit", false);
  optional.Uses("EXT_mesh_gpu_instancing", false);
  optional.json["materials"][0]["extensions"]["KHR_materials_unlit"] = nlohmann::json::object();
  Result<AvatarAsset> b = Parse(optional.Bytes(), "optional.glb");
  ASSERT_TRUE(b.ok()) << b.message();
  EXPECT_TRUE(b->materials[0].unlit);
  ASSERT_EQ(b->extensions.size(), 2u);
  EXPECT_EQ(b->extensions[0].use, ExtensionUse::kUsed);
  EXPECT_EQ(b->extensions[1].use, ExtensionUse::kIgnored);
  EXPECT_EQ(b->extensions[1].note, "not known to this reader");
}

TEST(GltfExtensions, AlphaModesAndCutoffAreRead) {
  Glb glb = Glb::Parse(AvatarBytes());
  glb.json["materials"][0]["alphaMode"] = "MASK";
  glb.json["materials"][0]["alphaCutoff"] = 0.25;
  glb.json["materials"][0]["doubleSided"] = true;
  Result<AvatarAsset> a = Parse(glb.Bytes(), "mask.glb");
  ASSERT_TRUE(a.ok()) << a.message();
  EXPECT_EQ(a->materials[0].alpha_mode, AlphaMode::kMask);
  EXPECT_FLOAT_EQ(a->materials[0].alpha_cutoff, 0.25f);
  EXPECT_TRUE(a->materials[0].double_sided);
  glb.json["materials"][0]["alphaMode"] = "BLEND";
  Result<AvatarAsset> b = Parse(glb.Bytes(), "blend.glb");
  ASSERT_TRUE(b.ok()) << b.message();
  EXPECT_EQ(b->materials[0].alpha_mode, AlphaMode::kBlend);
}

// The GLB container: the committed avatar (written by tinygltf, not by PackGlb) splits into its
// two chunks and packs back into the same bytes; odd lengths are padded as the spec asks; a file
// that is not a GLB, or is shorter than its header says, is refused with what is wrong (the
// loader's test, avatar_test.cc, goes through each way a GLB can be cut or mislabelled).
TEST(Glb, SplitAndPackRoundTripAFileAnotherWriterMade) {
  const std::string original = AvatarBytes();
  Result<GlbChunks> chunks = SplitGlb(original, "facecast_face_a.glb");
  ASSERT_TRUE(chunks.ok()) << chunks.message();
  EXPECT_FALSE(nlohmann::json::parse(chunks->json).is_discarded());
  EXPECT_GT(chunks->bin.size(), 1000u);
  EXPECT_EQ(PackGlb(chunks->json, chunks->bin), original);

  const std::string packed = PackGlb("{\"asset\":1}", std::string("\x01\x02\x03\x04\x05", 5));
  ASSERT_EQ(packed.size(), 12u + 8 + 12 + 8 + 8);
  std::uint32_t total = 0;
  std::memcpy(&total, packed.data() + 8, 4);
  EXPECT_EQ(total, packed.size());
  Result<GlbChunks> back = SplitGlb(packed, "t.glb");
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_EQ(back->json, "{\"asset\":1} ");
  EXPECT_EQ(back->bin, std::string("\x01\x02\x03\x04\x05\0\0\0", 8));

  Result<GlbChunks> bad = SplitGlb("not a glb at all, really", "x.glb");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("x.glb: not a GLB"), std::string::npos) << bad.message();
  bad = SplitGlb(std::string_view(packed).substr(0, packed.size() - 4), "cut.glb");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(
      bad.message().find("cut.glb: GLB header says 48 bytes but the file has 44 (truncated or "
                         "padded)"),
      std::string::npos)
      << bad.message();
}

}  // namespace
}  // namespace facecast::gltf
