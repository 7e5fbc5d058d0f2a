// Rendering under a private Xvfb (llvmpipe): what the GPU draws is checked against what the CPU
// computes independently (CPU morphing + skinning + projection -> the expected screen rectangle;
// CPU-morphed draw vs GPU-morphed draw), and jawOpen changes pixels in the mouth region only.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <random>

#include "compressed_copies.h"
#include "facecast/capture/face/vrm_export.h"
#include "facecast/shared/files.h"
#include "facecast/viewer/avatar_asset.h"
#include "facecast/viewer/avatar_state.h"
#include "facecast/viewer/gl_window.h"
#include "facecast/viewer/renderer.h"
#include "facecast/viewer/retarget.h"
#include "facecast/viewer/scene_layout.h"
#include "facecast/viewer/screenshot.h"
#include "raw_gltf.h"
#include "test_gltf.h"
#include "xvfb.h"

namespace facecast::viewer {
namespace {

using testing::FacePlane;
using testing::Xvfb;

constexpr int kWidth = 640;
constexpr int kHeight = 480;
// Magenta: no lit geometry comes out exactly (255, 0, 255), even black-textured geometry.
const glm::vec3 kClear(1.0f, 0.0f, 1.0f);

std::filesystem::path AssetsRef() {
  const char* env = std::getenv("FACECAST_ASSETS_REF");
  return env ? std::filesystem::path(env) : std::filesystem::path();
}
std::filesystem::path SourceDir() {
  const char* env = std::getenv("FACECAST_SOURCE_DIR");
  return env ? std::filesystem::path(env) : std::filesystem::path(".");
}

struct Rect {
  int x0 = 1 << 30, y0 = 1 << 30, x1 = -1, y1 = -1;
  bool empty() const { return x1 < x0; }
  void Add(int x, int y) {
    x0 = std::min(x0, x);
    y0 = std::min(y0, y);
    x1 = std::max(x1, x);
    y1 = std::max(y1, y);
  }
};

class RenderTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    std::string why;
    xvfb_ = Xvfb::Start(&why).release();
    if (!xvfb_) {
      setup_error_ = new std::string(why);
      return;
    }
    WindowOptions options;
    options.width = kWidth;
    options.height = kHeight;
    options.visible = true;
    Result<std::unique_ptr<GlWindow>> window = GlWindow::Create(options);
    if (!window.ok()) {
      setup_error_ = new std::string(window.message());
      return;
    }
    window_ = std::move(window).value().release();
    Result<std::unique_ptr<Renderer>> renderer = Renderer::Create();
    if (!renderer.ok()) {
      setup_error_ = new std::string(renderer.message());
      return;
    }
    renderer_ = std::move(renderer).value().release();
  }
  static void TearDownTestSuite() {
    delete renderer_;
    delete window_;
    delete xvfb_;
    renderer_ = nullptr;
    window_ = nullptr;
    xvfb_ = nullptr;
  }
  void SetUp() override { ASSERT_TRUE(setup_error_ == nullptr) << *setup_error_; }

  struct Placed {
    const AvatarAsset* asset;
    std::vector<float> weights;  // Empty: the mesh defaults.
    glm::mat4 head{1.0f};
  };

  float pitch_deg_ = 0.0f;  // Camera elevation for the next renders.
  ViewParams View(int count) const {
    OrbitCamera camera;
    camera.Frame(count, static_cast<float>(kWidth) / kHeight);
    camera.pitch_deg = pitch_deg_;
    ViewParams view;
    view.view = camera.View();
    view.projection = camera.Projection(static_cast<float>(kWidth) / kHeight);
    view.eye = camera.Eye();
    return view;
  }

  // Renders the avatars side by side; also returns, through `expected`, the screen rectangle that
  // the CPU-morphed (and CPU-skinned) vertices project to.
  RgbImage Render(const std::vector<Placed>& placed, MorphMode mode, Rect* expected = nullptr) {
    const ViewParams view = View(static_cast<int>(placed.size()));
    renderer_->BeginFrame(kWidth, kHeight, kClear);
    for (std::size_t i = 0; i < placed.size(); ++i) {
      const AvatarAsset& asset = *placed[i].asset;
      Result<std::unique_ptr<GpuAvatar>> gpu = renderer_->Upload(asset);
      EXPECT_TRUE(gpu.ok()) << gpu.message();
      if (!gpu.ok()) return {};
      AvatarState state(asset);
      if (!placed[i].weights.empty())
        std::copy(placed[i].weights.begin(), placed[i].weights.end(),
                  state.target_weights().begin());
      if (state.rigged()) {  // As ViewerScene does: the pose turns the neck and head joints.
        state.SetHeadRotation(glm::quat_cast(glm::mat3(placed[i].head)));
        state.Update(SlotPlacement(asset, static_cast<int>(i), static_cast<int>(placed.size()),
                                   glm::mat4(1.0f)));
      } else {
        state.Update(SlotPlacement(asset, static_cast<int>(i), static_cast<int>(placed.size()),
                                   placed[i].head));
      }
      renderer_->Draw(**gpu, state, view, mode);
      if (expected) ProjectCpu(asset, state, view, expected);
    }
    return ReadFramebuffer(kWidth, kHeight);
  }

  static void ProjectCpu(const AvatarAsset& asset, const AvatarState& state, const ViewParams& view,
                         Rect* rect, bool skin = true) {
    const glm::mat4 vp = view.projection * view.view;
    for (int n : asset.node_order) {
      const Node& node = asset.nodes[static_cast<std::size_t>(n)];
      if (node.mesh < 0) continue;
      const Mesh& mesh = asset.meshes[static_cast<std::size_t>(node.mesh)];
      const auto weights = state.target_weights().subspan(
          static_cast<std::size_t>(mesh.first_target), mesh.target_names.size());
      for (const Primitive& p : mesh.primitives) {
        std::vector<glm::vec3> pos(p.vertex_count()), nrm(p.vertex_count());
        MorphCpu(p, weights, pos, nrm);
        const bool skinned = skin && node.skin >= 0 && !p.joints.empty();
        if (skinned) SkinCpu(p, state.JointMatrices(node.skin), pos, nrm);
        for (std::uint32_t index : p.indices) {  // Only what triangles use is drawn.
          const glm::vec3& v = pos[index];
          const glm::vec4 clip =
              vp * (skinned ? glm::vec4(v, 1.0f) : state.NodeWorld(n) * glm::vec4(v, 1.0f));
          const float x = (clip.x / clip.w * 0.5f + 0.5f) * kWidth;
          const float y = (0.5f - clip.y / clip.w * 0.5f) * kHeight;
          rect->Add(static_cast<int>(std::lround(x)), static_cast<int>(std::lround(y)));
        }
      }
    }
  }

  static Rect Drawn(const RgbImage& image) {
    Rect r;
    for (int y = 0; y < image.height; ++y) {
      for (int x = 0; x < image.width; ++x) {
        const std::uint8_t* p = image.At(x, y);
        if (p[0] != 255 || p[1] != 0 || p[2] != 255) r.Add(x, y);
      }
    }
    return r;
  }

  static void ExpectRectNear(const Rect& drawn, const Rect& expected, int tolerance,
                             const std::string& what) {
    ASSERT_FALSE(drawn.empty()) << what << ": nothing drawn";
    // Geometry beyond the window is clipped.
    Rect clipped = expected;
    clipped.x0 = std::clamp(clipped.x0, 0, kWidth - 1);
    clipped.x1 = std::clamp(clipped.x1, 0, kWidth - 1);
    clipped.y0 = std::clamp(clipped.y0, 0, kHeight - 1);
    clipped.y1 = std::clamp(clipped.y1, 0, kHeight - 1);
    ExpectRectNearUnclipped(drawn, clipped, tolerance, what);
  }
  static void ExpectRectNearUnclipped(const Rect& drawn, const Rect& expected, int tolerance,
                                      const std::string& what) {
    EXPECT_NEAR(drawn.x0, expected.x0, tolerance) << what;
    EXPECT_NEAR(drawn.x1, expected.x1, tolerance) << what;
    EXPECT_NEAR(drawn.y0, expected.y0, tolerance) << what;
    EXPECT_NEAR(drawn.y1, expected.y1, tolerance) << what;
  }

  static void SaveOnFailure(const RgbImage& image, const std::string& name) {
    if (!::testing::Test::HasFailure()) return;
    const auto path = std::filesystem::temp_directory_path() / ("facecast_render_" + name + ".png");
    (void)WritePng(path, image);
    std::fprintf(stderr, "saved %s\n", path.c_str());
  }

  static Xvfb* xvfb_;
  static GlWindow* window_;
  static Renderer* renderer_;
  static std::string* setup_error_;
};

Xvfb* RenderTest::xvfb_ = nullptr;
GlWindow* RenderTest::window_ = nullptr;
Renderer* RenderTest::renderer_ = nullptr;
std::string* RenderTest::setup_error_ = nullptr;

AvatarAsset Load(const std::filesystem::path& path) {
  Result<AvatarAsset> asset = LoadAvatarAsset(path);
  EXPECT_TRUE(asset.ok()) << asset.message();
  return asset.ok() ? std::move(asset).value() : AvatarAsset{};
}

AvatarAsset Plane(const std::string& texture_png = "") {
  return Load(testing::WriteTemp(texture_png.empty() ? "render_plane.glb" : "render_plane_tex.glb",
                                 FacePlane::Build(true, texture_png).ToGlb()));
}

TEST_F(RenderTest, MorphedPlaneCoversWhatTheCpuProjects) {
  const AvatarAsset plane = Plane();
  for (MorphMode mode : {MorphMode::kGpu, MorphMode::kCpu}) {
    for (float jaw : {0.0f, 1.0f}) {
      Rect expected;
      const RgbImage image =
          Render({{&plane, {jaw, 1.0f, 1.0f}, glm::mat4(1.0f)}}, mode, &expected);
      ExpectRectNear(
          Drawn(image), expected, 2,
          std::string(mode == MorphMode::kGpu ? "gpu" : "cpu") + " jaw " + std::to_string(jaw));
      // Red base colour factor, lit.
      const std::uint8_t* centre =
          image.At((expected.x0 + expected.x1) / 2, (expected.y0 + expected.y1) / 2);
      EXPECT_GT(centre[0], 3 * std::max<int>(centre[1], centre[2]) + 20);
      SaveOnFailure(image, "plane");
    }
  }
  // jawOpen 1 moves the lower edge down by a quarter of the plane's height (1 unit -> 1.25).
  Rect closed, open;
  Render({{&plane, {0.0f, 0.0f, 0.0f}}}, MorphMode::kGpu, &closed);
  Render({{&plane, {1.0f, 0.0f, 0.0f}}}, MorphMode::kGpu, &open);
  EXPECT_NEAR(open.y1 - open.y0, 1.25 * (closed.y1 - closed.y0), 3.0);
  EXPECT_NEAR(open.y0, closed.y0, 2.0);  // The top edge stays: placement uses the bind-pose bounds.
}

TEST_F(RenderTest, HeadPoseTurnsTheAvatar) {
  const AvatarAsset plane = Plane();
  HeadPose pose;
  const glm::quat q = glm::angleAxis(glm::radians(50.0f), glm::vec3(0, 1, 0));
  pose.rotation_wxyz = {q.w, q.x, q.y, q.z};
  const glm::mat4 head =
      HeadPoseTransform(pose, HeadPose{}, AssetCentre(plane), AssetUnitsPerMetre(plane));
  Rect straight, turned;
  Render({{&plane, {}, glm::mat4(1.0f)}}, MorphMode::kGpu, &straight);
  const RgbImage image = Render({{&plane, {}, head}}, MorphMode::kGpu, &turned);
  ExpectRectNear(Drawn(image), turned, 2, "turned");
  const double ratio = double(turned.x1 - turned.x0) / (straight.x1 - straight.x0);
  EXPECT_NEAR(ratio, std::cos(glm::radians(50.0)), 0.08);
}

TEST_F(RenderTest, BaseColourTextureIsSampled) {
  // 8x8 texture: red, green / blue, white quadrants (top row first).
  cv::Mat bgr(8, 8, CV_8UC3);
  for (int y = 0; y < 8; ++y) {
    for (int x = 0; x < 8; ++x) {
      cv::Vec3b c = y < 4 ? (x < 4 ? cv::Vec3b(0, 0, 255) : cv::Vec3b(0, 255, 0))
                          : (x < 4 ? cv::Vec3b(255, 0, 0) : cv::Vec3b(255, 255, 255));
      bgr.at<cv::Vec3b>(y, x) = c;
    }
  }
  std::vector<std::uint8_t> png;
  ASSERT_TRUE(cv::imencode(".png", bgr, png));
  const AvatarAsset plane = Plane(std::string(png.begin(), png.end()));
  ASSERT_EQ(plane.images.size(), 1u);
  Rect r;
  const RgbImage image = Render({{&plane, {0.0f, 0.0f, 0.0f}}}, MorphMode::kGpu, &r);
  const int qx[2] = {r.x0 + (r.x1 - r.x0) / 4, r.x0 + 3 * (r.x1 - r.x0) / 4};
  const int qy[2] = {r.y0 + (r.y1 - r.y0) / 4, r.y0 + 3 * (r.y1 - r.y0) / 4};
  auto dominant = [&](int x, int y) {
    const std::uint8_t* p = image.At(x, y);
    return static_cast<int>(std::max_element(p, p + 3) - p);
  };
  EXPECT_EQ(dominant(qx[0], qy[0]), 0) << "top-left red";
  EXPECT_EQ(dominant(qx[1], qy[0]), 1) << "top-right green";
  EXPECT_EQ(dominant(qx[0], qy[1]), 2) << "bottom-left blue";
  const std::uint8_t* white = image.At(qx[1], qy[1]);
  EXPECT_LT(std::max({white[0], white[1], white[2]}) - std::min({white[0], white[1], white[2]}), 40)
      << "bottom-right white";
  SaveOnFailure(image, "texture");
}

TEST_F(RenderTest, VertexColoursMultiplyTheBaseColour) {
  // The plane's red base colour times COLOR_0: white on the left half, black on the right.
  testing::GltfBuilder b = FacePlane::Build();
  std::vector<float> colours;
  for (const glm::vec3& p : FacePlane::Positions()) {
    const float c = p.x < -0.01f ? 1.0f : 0.0f;
    colours.insert(colours.end(), {c, c, c, 1.0f});
  }
  b.doc()["meshes"][0]["primitives"][0]["attributes"]["COLOR_0"] = b.AddFloats(colours, 4);
  const AvatarAsset plane = Load(testing::WriteTemp("render_colour.glb", b.ToGlb()));
  ASSERT_FALSE(plane.meshes[0].primitives[0].colors.empty());
  Rect r;
  const RgbImage image = Render({{&plane, {0.0f, 0.0f, 0.0f}}}, MorphMode::kGpu, &r);
  const int y = (r.y0 + r.y1) / 2;
  const std::uint8_t* left = image.At(r.x0 + (r.x1 - r.x0) / 5, y);
  const std::uint8_t* right = image.At(r.x0 + 4 * (r.x1 - r.x0) / 5, y);
  EXPECT_GT(left[0], 3 * std::max<int>(left[1], left[2]) + 20) << "left: red x white";
  // Right: red x black = black, but for the specular highlight (the same on every channel).
  EXPECT_LT(right[0] - std::min<int>(right[1], right[2]), 12) << "right: red x black";
  EXPECT_GT(left[0], right[0] + 40);
  // The same plane without COLOR_0 is red on both sides.
  const AvatarAsset plain = Plane();
  const RgbImage uncoloured = Render({{&plain, {0.0f, 0.0f, 0.0f}}}, MorphMode::kGpu, &r);
  const std::uint8_t* plain_right = uncoloured.At(r.x0 + 4 * (r.x1 - r.x0) / 5, y);
  EXPECT_GT(plain_right[0], 3 * std::max<int>(plain_right[1], plain_right[2]) + 20);
  SaveOnFailure(image, "vertex_colours");
}

TEST_F(RenderTest, SkinnedMeshFollowsItsJoints) {
  testing::GltfBuilder b = FacePlane::Build();
  std::vector<std::uint16_t> joints;
  std::vector<float> weights;
  for (const glm::vec3& p : FacePlane::Positions()) {
    joints.insert(joints.end(), {0, 1, 0, 0});
    const float w = p.y > 0.0f ? 1.0f : 0.0f;
    weights.insert(weights.end(), {1.0f - w, w, 0.0f, 0.0f});
  }
  auto& attributes = b.doc()["meshes"][0]["primitives"][0]["attributes"];
  attributes["JOINTS_0"] = b.AddJoints(joints);
  attributes["WEIGHTS_0"] = b.AddFloats(weights, 4);
  // Skinned vertices are in skin space (glTF ignores the mesh node's transform): the plane spans
  // y in [-0.5, 0.5] there. j1 sits at its centre and is rolled 60 degrees about z.
  const glm::quat roll = glm::angleAxis(glm::radians(60.0f), glm::vec3(0, 0, 1));
  const int j1 = b.AddNode({{"name", "j1"}, {"rotation", {roll.x, roll.y, roll.z, roll.w}}}, false);
  const int j0 = b.AddNode({{"name", "j0"}, {"children", {j1}}}, true);
  // Inverse bind matrices: both joints at the origin in bind pose; the second one shifted by 0.1 in
  // x so that a wrong joint matrix upload shows.
  const glm::mat4 inverse_bind_1 = glm::translate(glm::mat4(1.0f), glm::vec3(0.1f, 0.0f, 0.0f));
  std::vector<float> ibm(32, 0.0f);
  for (int i = 0; i < 16; ++i) ibm[static_cast<std::size_t>(i)] = (i % 5 == 0) ? 1.0f : 0.0f;
  std::memcpy(&ibm[16], &inverse_bind_1[0][0], 64);
  b.doc()["skins"] = {
      {{"name", "rig"}, {"joints", {j0, j1}}, {"inverseBindMatrices", b.AddFloats(ibm, 16)}}};
  b.doc()["nodes"][0]["skin"] = 0;
  const AvatarAsset asset = Load(testing::WriteTemp("skinned_render.glb", b.ToGlb()));
  ASSERT_EQ(asset.skins.size(), 1u);
  for (MorphMode mode : {MorphMode::kGpu, MorphMode::kCpu}) {
    Rect expected;
    const RgbImage image = Render({{&asset, {0.5f, 0.0f, 0.0f}}}, mode, &expected);
    ExpectRectNear(Drawn(image), expected, 2, "skinned");
    SaveOnFailure(image, "skinned");
  }
  // Without skinning the same vertices would land elsewhere: the check above could not pass by
  // ignoring the skin.
  AvatarState state(asset);
  state.Update(SlotPlacement(asset, 0, 1, glm::mat4(1.0f)));
  Rect skinned, rigid;
  ProjectCpu(asset, state, View(1), &skinned, true);
  ProjectCpu(asset, state, View(1), &rigid, false);
  EXPECT_GT(std::max({std::abs(skinned.x0 - rigid.x0), std::abs(skinned.x1 - rigid.x1),
                      std::abs(skinned.y0 - rigid.y0), std::abs(skinned.y1 - rigid.y1)}),
            20);
}

TEST_F(RenderTest, GpuMorphingMatchesCpuMorphing) {
  std::vector<std::filesystem::path> models = {
      testing::WriteTemp("match_plane.glb", FacePlane::Build().ToGlb())};
  if (!AssetsRef().empty() && std::filesystem::exists(AssetsRef() / "gltf")) {
    models.push_back(AssetsRef() / "gltf/facecap/facecap_plain.glb");
    models.push_back(AssetsRef() / "gltf/khronos/MorphStressTest/MorphStressTest.glb");
  }
  const std::filesystem::path own = SourceDir() / "assets/face/facecast_face_a.glb";
  if (std::filesystem::exists(own)) models.push_back(own);
  std::mt19937 rng(12345);
  std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
  std::printf("seed 12345\n");
  for (const auto& path : models) {
    const AvatarAsset asset = Load(path);
    std::vector<float> weights(static_cast<std::size_t>(asset.target_count));
    for (float& w : weights) w = uniform(rng) < 0.5f ? uniform(rng) : 0.0f;
    const RgbImage gpu = Render({{&asset, weights}}, MorphMode::kGpu);
    const RgbImage cpu = Render({{&asset, weights}}, MorphMode::kCpu);
    const RgbImage neutral =
        Render({{&asset, std::vector<float>(weights.size(), 0.0f)}}, MorphMode::kGpu);
    ASSERT_EQ(gpu.rgb.size(), cpu.rgb.size());
    std::size_t differ = 0, moved = 0;
    for (std::size_t i = 0; i < gpu.rgb.size(); i += 3) {
      int d = 0, m = 0;
      for (int c = 0; c < 3; ++c) {
        d = std::max(d, std::abs(gpu.rgb[i + c] - cpu.rgb[i + c]));
        m = std::max(m, std::abs(gpu.rgb[i + c] - neutral.rgb[i + c]));
      }
      differ += d > 12;
      moved += m > 12;
    }
    // The weights change the image a lot; the two morphing paths agree up to rasterisation noise.
    EXPECT_GT(moved, 200u) << path;
    EXPECT_LT(differ, moved / 50 + 20)
        << path << ": " << differ << " pixels differ, " << moved << " moved";
    if (::testing::Test::HasFailure()) {
      SaveOnFailure(gpu, "gpu");
      SaveOnFailure(cpu, "cpu");
    }
  }
}

// jawOpen at 0 and 1: changed pixels must lie where the jawOpen target moves vertices (the CPU
// projection of the vertices the target displaces, in both poses, plus a small margin) and must not
// reach the upper half of the face.
void ExpectJawChangesOnlyTheMouth(
    RenderTest* test, const AvatarAsset& asset,
    const std::function<RgbImage(const std::vector<float>&)>& render,
    const std::function<void(const std::vector<float>&, Rect*)>& project_moving, Rect face) {
  (void)test;
  // Every jawOpen target (the face's, and our avatars' teeth and tongue, each its own mesh).
  std::vector<int> jaw_targets;
  for (const Mesh& mesh : asset.meshes) {
    for (std::size_t t = 0; t < mesh.target_names.size(); ++t) {
      if (FindSource(mesh.target_names[t]) == ChannelIndex("jawOpen"))
        jaw_targets.push_back(mesh.first_target + static_cast<int>(t));
    }
  }
  ASSERT_FALSE(jaw_targets.empty()) << asset.source << " has no jawOpen target";
  std::vector<float> closed(static_cast<std::size_t>(asset.target_count), 0.0f), open = closed;
  for (int t : jaw_targets) open[static_cast<std::size_t>(t)] = 1.0f;
  const RgbImage a = render(closed);
  const RgbImage b = render(open);
  Rect moving;
  project_moving(closed, &moving);
  project_moving(open, &moving);
  ASSERT_FALSE(moving.empty());
  const int margin = std::max(4, (face.y1 - face.y0) / 20);
  std::size_t changed = 0, outside = 0, upper = 0;
  const int face_middle = (face.y0 + face.y1) / 2;
  for (int y = 0; y < a.height; ++y) {
    for (int x = 0; x < a.width; ++x) {
      const std::uint8_t* p = a.At(x, y);
      const std::uint8_t* q = b.At(x, y);
      if (std::max({std::abs(p[0] - q[0]), std::abs(p[1] - q[1]), std::abs(p[2] - q[2])}) <= 8)
        continue;
      ++changed;
      if (x < moving.x0 - margin || x > moving.x1 + margin || y < moving.y0 - margin ||
          y > moving.y1 + margin)
        ++outside;
      if (y < face_middle - (face.y1 - face.y0) / 10) ++upper;
    }
  }
  EXPECT_GT(changed, 300u) << asset.source << ": jawOpen changed too few pixels";
  EXPECT_LE(outside, changed / 100) << asset.source << ": " << outside << " of " << changed
                                    << " changed pixels are outside the mouth region";
  EXPECT_EQ(upper, 0u) << asset.source << ": jawOpen changed pixels in the upper face";
  if (::testing::Test::HasFailure()) {
    (void)WritePng(std::filesystem::temp_directory_path() / "facecast_jaw_closed.png", a);
    (void)WritePng(std::filesystem::temp_directory_path() / "facecast_jaw_open.png", b);
  }
}

TEST_F(RenderTest, JawOpenChangesPixelsInTheMouthRegionOnly) {
  std::vector<std::filesystem::path> models;
  for (const char* name : {"assets/face/facecast_face_a.glb", "assets/face/facecast_face_b.glb"}) {
    if (std::filesystem::exists(SourceDir() / name)) models.push_back(SourceDir() / name);
  }
  if (!AssetsRef().empty() && std::filesystem::exists(AssetsRef() / "gltf")) {
    models.push_back(AssetsRef() / "gltf/facecap/facecap_plain.glb");
  }
  if (models.empty())
    GTEST_SKIP() << "neither the project's avatars nor the reference models are present";
  for (const auto& path : models) {
    const AvatarAsset asset = Load(path);
    auto render = [&](const std::vector<float>& w) {
      return Render({{&asset, w}}, MorphMode::kGpu);
    };
    // The moving part: project only the vertices the jaw target displaces.
    auto project_moving = [&](const std::vector<float>& w, Rect* rect) {
      const ViewParams view = View(1);
      AvatarState state(asset);
      std::copy(w.begin(), w.end(), state.target_weights().begin());
      state.Update(SlotPlacement(asset, 0, 1, glm::mat4(1.0f)));
      const glm::mat4 vp = view.projection * view.view;
      for (int n : asset.node_order) {
        const Node& node = asset.nodes[static_cast<std::size_t>(n)];
        if (node.mesh < 0) continue;
        const Mesh& mesh = asset.meshes[static_cast<std::size_t>(node.mesh)];
        for (std::size_t t = 0; t < mesh.target_names.size(); ++t) {
          if (FindSource(mesh.target_names[t]) != ChannelIndex("jawOpen")) continue;
          for (const Primitive& p : mesh.primitives) {
            float largest = 0.0f;
            for (const glm::vec3& d : p.position_deltas[t])
              largest = std::max(largest, glm::length(d));
            std::vector<glm::vec3> pos(p.vertex_count()), nrm(p.vertex_count());
            MorphCpu(p,
                     state.target_weights().subspan(static_cast<std::size_t>(mesh.first_target),
                                                    mesh.target_names.size()),
                     pos, nrm);
            for (std::size_t v = 0; v < p.vertex_count(); ++v) {
              if (glm::length(p.position_deltas[t][v]) < 0.02f * largest) continue;
              const glm::vec4 clip = vp * state.NodeWorld(n) * glm::vec4(pos[v], 1.0f);
              rect->Add(static_cast<int>((clip.x / clip.w * 0.5f + 0.5f) * kWidth),
                        static_cast<int>((0.5f - clip.y / clip.w * 0.5f) * kHeight));
            }
          }
        }
      }
    };
    Rect face;
    Render({{&asset, std::vector<float>(static_cast<std::size_t>(asset.target_count), 0.0f)}},
           MorphMode::kGpu, &face);
    if (asset.head_joint >= 0) {
      // A bust (our avatars have neck and shoulders): the face is the head's box, not all drawn.
      face = Rect{};
      const glm::mat4 m =
          View(1).projection * View(1).view * SlotPlacement(asset, 0, 1, glm::mat4(1.0f));
      for (int corner = 0; corner < 8; ++corner) {
        const glm::vec3 p((corner & 1) ? asset.face_max.x : asset.face_min.x,
                          (corner & 2) ? asset.face_max.y : asset.face_min.y,
                          (corner & 4) ? asset.face_max.z : asset.face_min.z);
        const glm::vec4 clip = m * glm::vec4(p, 1.0f);
        face.Add(static_cast<int>((clip.x / clip.w * 0.5f + 0.5f) * kWidth),
                 static_cast<int>((0.5f - clip.y / clip.w * 0.5f) * kHeight));
      }
    }
    ExpectJawChangesOnlyTheMouth(this, asset, render, project_moving, face);
  }
}

TEST_F(RenderTest, EveryReferenceModelRendersInBothModes) {
  if (AssetsRef().empty() || !std::filesystem::exists(AssetsRef() / "gltf"))
    GTEST_SKIP() << "FACECAST_ASSETS_REF is absent";
  pitch_deg_ = 25.0f;  // From above: MorphPrimitivesTest is a flat square, edge-on at pitch 0.
  for (const char* name :
       {"gltf/facecap/facecap_plain.glb", "gltf/facecap/facecap_head_generic_mit.glb",
        "gltf/khronos/SimpleMorph/SimpleMorph.glb",
        "gltf/khronos/MorphPrimitivesTest/MorphPrimitivesTest.glb",
        "gltf/khronos/MorphPrimitivesTest/glTF/MorphPrimitivesTest.gltf",
        "gltf/khronos/MorphStressTest/MorphStressTest.glb",
        "gltf/khronos/AnimatedMorphSphere/AnimatedMorphSphere.glb",
        "gltf/khronos/AnimatedMorphCube/AnimatedMorphCube.glb"}) {
    const AvatarAsset asset = Load(AssetsRef() / name);
    for (MorphMode mode : {MorphMode::kGpu, MorphMode::kCpu}) {
      Rect expected;
      const RgbImage image = Render({{&asset, {}}}, mode, &expected);
      // What is drawn is where the CPU says the geometry is (default weights, e.g.
      // MorphPrimitivesTest's 0.5).
      ExpectRectNear(Drawn(image), expected, 3, name);
    }
  }
}

// The viewer's order: every avatar's morph pass into the shared atlas first, then every draw. With
// more instances than the atlas holds, the overflow is morphed on the CPU that frame and the atlas
// is larger the next: the picture is the same in every case.
TEST_F(RenderTest, BatchedMorphAtlasMatchesCpuAndGrowsWhenFull) {
  const AvatarAsset plane = Plane();
  const int count = 140;  // One atlas row each; the atlas starts with 128.
  std::vector<std::unique_ptr<GpuAvatar>> gpu;
  std::vector<std::unique_ptr<AvatarState>> states;
  Result<std::unique_ptr<GpuAvatar>> uploaded = renderer_->Upload(plane);
  ASSERT_TRUE(uploaded.ok()) << uploaded.message();
  for (int i = 0; i < count; ++i) {
    states.push_back(std::make_unique<AvatarState>(plane));
    const float w = static_cast<float>(i % 7) / 6.0f;
    std::vector<float> weights = {w, 1.0f - w, 0.5f};
    std::copy(weights.begin(), weights.end(), states.back()->target_weights().begin());
    // A 14 x 10 grid of small avatars.
    const int column = i % 14, row = i / 14;
    const glm::mat4 place =
        glm::translate(glm::mat4(1.0f), glm::vec3((static_cast<float>(column) - 6.5f) * 0.55f,
                                                  (static_cast<float>(row) - 4.5f) * 0.4f, 0.0f)) *
        glm::scale(glm::mat4(1.0f), glm::vec3(0.3f));
    states.back()->Update(place);
  }
  OrbitCamera camera;
  camera.distance = 9.0f;
  ViewParams view;
  view.view = camera.View();
  view.projection = camera.Projection(static_cast<float>(kWidth) / kHeight);
  view.eye = camera.Eye();
  auto frame = [&](MorphMode mode, int* overflowed) {
    renderer_->BeginFrame(kWidth, kHeight, kClear);
    std::vector<MorphHandle> handles(count);
    for (int i = 0; i < count; ++i) {
      if (mode == MorphMode::kGpu)
        handles[static_cast<std::size_t>(i)] =
            renderer_->PrepareMorph(**uploaded, *states[static_cast<std::size_t>(i)]);
    }
    *overflowed = 0;
    for (int i = 0; i < count; ++i) {
      *overflowed += mode == MorphMode::kGpu && handles[static_cast<std::size_t>(i)].first_row < 0;
      renderer_->Draw(**uploaded, *states[static_cast<std::size_t>(i)], view, mode,
                      handles[static_cast<std::size_t>(i)]);
    }
    return ReadFramebuffer(kWidth, kHeight);
  };
  int overflowed = 0;
  const RgbImage cpu = frame(MorphMode::kCpu, &overflowed);
  const RgbImage first = frame(MorphMode::kGpu, &overflowed);
  EXPECT_EQ(overflowed, count - 128);
  const RgbImage second = frame(MorphMode::kGpu, &overflowed);
  EXPECT_EQ(overflowed, 0) << "the atlas grew";
  for (const RgbImage* image : {&first, &second}) {
    std::size_t differ = 0, drawn = 0;
    for (std::size_t i = 0; i < cpu.rgb.size(); i += 3) {
      drawn += cpu.rgb[i] != 255 || cpu.rgb[i + 1] != 0;
      int d = 0;
      for (int c = 0; c < 3; ++c) d = std::max(d, std::abs(cpu.rgb[i + c] - image->rgb[i + c]));
      differ += d > 12;
    }
    EXPECT_GT(drawn, 20000u);
    EXPECT_LT(differ, drawn / 100) << differ << " of " << drawn;
  }
  uploaded->reset();
}

TEST_F(RenderTest, LabelsAreDrawnWhereAsked) {
  renderer_->BeginFrame(kWidth, kHeight, kClear);
  renderer_->DrawLabel("participant 42", glm::vec2(320, 400), 2.0f, glm::vec4(0, 1, 0, 1));
  const RgbImage image = ReadFramebuffer(kWidth, kHeight);
  Rect green;
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      const std::uint8_t* p = image.At(x, y);
      if (p[1] > 200 && p[0] < 60) green.Add(x, y);
    }
  }
  ASSERT_FALSE(green.empty());
  const float width = LabelBuilder::Width("participant 42", 2.0f);
  EXPECT_NEAR((green.x0 + green.x1) / 2.0, 320.0, 3.0);
  EXPECT_NEAR(green.x1 - green.x0, width, 6.0);
  EXPECT_NEAR((green.y0 + green.y1) / 2.0, 400.0, 6.0);
}

// Meshopt- and Draco-compressed copies of our own avatar (made by the libraries'
// encoders, tests/gltf/compressed_copies.h) render the image the original renders, with the jaw
// open and other channels set, up to the quantisation they keep.
TEST_F(RenderTest, CompressedCopiesRenderLikeTheOriginal) {
  const std::filesystem::path own = SourceDir() / "assets/face/facecast_face_a.glb";
  Result<std::string> bytes = ReadFile(own);
  ASSERT_TRUE(bytes.ok()) << bytes.message();
  const AvatarAsset original = Load(own);
  std::vector<float> weights(static_cast<std::size_t>(original.target_count), 0.0f);
  for (std::size_t t = 0; t < weights.size(); ++t) weights[t] = t % 3 == 0 ? 0.7f : 0.0f;
  const RgbImage reference = Render({{&original, weights}}, MorphMode::kGpu);
  std::size_t drawn = 0;
  for (std::size_t i = 0; i < reference.rgb.size(); i += 3)
    drawn += !(reference.rgb[i] == 255 && reference.rgb[i + 1] == 0 && reference.rgb[i + 2] == 255);
  ASSERT_GT(drawn, 20000u);
  const std::pair<const char*, std::string> copies[] = {
      {"meshopt", gltf::testing::MeshoptCopy(*bytes)}, {"draco", gltf::testing::DracoCopy(*bytes)}};
  for (const auto& [name, glb] : copies) {
    const AvatarAsset copy = Load(testing::WriteTemp(std::string("render_") + name + ".glb", glb));
    ASSERT_EQ(copy.target_count, original.target_count) << name;
    for (MorphMode mode : {MorphMode::kGpu, MorphMode::kCpu}) {
      const RgbImage image = Render({{&copy, weights}}, mode);
      ASSERT_EQ(image.rgb.size(), reference.rgb.size());
      std::size_t differ = 0;
      double sum = 0.0;
      const double pixels = static_cast<double>(image.rgb.size()) / 3.0;
      for (std::size_t i = 0; i < image.rgb.size(); i += 3) {
        int d = 0;
        for (int c = 0; c < 3; ++c)
          d = std::max(d, std::abs(image.rgb[i + c] - reference.rgb[i + c]));
        differ += d > 24;
        sum += d;
      }
      std::printf("%s (%s morphing): %zu of %zu drawn pixels differ by more than 24, mean %.3f\n",
                  name, mode == MorphMode::kGpu ? "GPU" : "CPU", differ, drawn, sum / pixels);
      // Silhouette pixels may flip where a vertex moved by a few micrometres: well under 0.5%.
      EXPECT_LT(differ, drawn / 200) << name;
      EXPECT_LT(sum / pixels, 0.5) << name;
      SaveOnFailure(image, name);
    }
  }
}

// MASK drops fragments under the cutoff; BLEND mixes the surface with what is behind it.
TEST_F(RenderTest, AlphaMaskAndBlendModes) {
  auto plane_with = [](const char* mode, double cutoff) {
    testing::GltfBuilder b = FacePlane::Build();
    auto& material = b.doc()["materials"][0];
    material["pbrMetallicRoughness"]["baseColorFactor"] = {0.9, 0.1, 0.1, 0.3};
    material["alphaMode"] = mode;
    material["alphaCutoff"] = cutoff;
    return Load(testing::WriteTemp(std::string("alpha_") + mode + std::to_string(cutoff) + ".glb",
                                   b.ToGlb()));
  };
  Rect r;
  const AvatarAsset opaque = plane_with("OPAQUE", 0.5);
  const RgbImage opaque_image = Render({{&opaque, {0.0f, 0.0f, 0.0f}}}, MorphMode::kGpu, &r);
  const int cx = (r.x0 + r.x1) / 2, cy = (r.y0 + r.y1) / 2;
  const std::uint8_t* o = opaque_image.At(cx, cy);
  EXPECT_LT(o[2], 90) << "opaque ignores alpha: red, not magenta";
  const AvatarAsset cut = plane_with("MASK", 0.5);
  EXPECT_TRUE(Drawn(Render({{&cut, {0.0f, 0.0f, 0.0f}}}, MorphMode::kGpu)).empty())
      << "alpha 0.3 under a 0.5 cutoff: nothing drawn";
  const AvatarAsset kept = plane_with("MASK", 0.2);
  const RgbImage kept_image = Render({{&kept, {0.0f, 0.0f, 0.0f}}}, MorphMode::kGpu);
  EXPECT_EQ(kept_image.rgb, opaque_image.rgb) << "alpha 0.3 over a 0.2 cutoff: drawn as opaque";
  const AvatarAsset blend = plane_with("BLEND", 0.5);
  const RgbImage blend_image = Render({{&blend, {0.0f, 0.0f, 0.0f}}}, MorphMode::kGpu);
  const std::uint8_t* b = blend_image.At(cx, cy);
  // 0.3 x surface + 0.7 x magenta clear colour.
  for (int c = 0; c < 3; ++c) {
    const double want = 0.3 * o[c] + 0.7 * (c == 1 ? 0.0 : 255.0);
    EXPECT_NEAR(b[c], want, 3.0) << "channel " << c;
  }
  SaveOnFailure(blend_image, "blend");
}

// On a skinned full body the head pose turns the head, not the body. The body
// rows of the image (below the face, as the CPU projects it) stay identical; the face changes.
TEST_F(RenderTest, HeadPoseTurnsTheHeadOfARiggedBodyAndNotTheBody) {
  const AvatarAsset body =
      Load(testing::WriteTemp("rigged_render.glb", testing::RiggedBody::Build().ToGlb()));
  ASSERT_GE(body.head_joint, 0);
  const glm::mat4 yaw = glm::mat4_cast(glm::angleAxis(glm::radians(40.0f), glm::vec3(0, 1, 0)));
  Rect at_rest;
  const RgbImage still = Render({{&body, {}, glm::mat4(1.0f)}}, MorphMode::kGpu, &at_rest);
  const RgbImage turned = Render({{&body, {}, yaw}}, MorphMode::kGpu);
  // Where the face is: the head quad's vertices projected at rest.
  AvatarState state(body);
  state.Update(SlotPlacement(body, 0, 1, glm::mat4(1.0f)));
  const glm::mat4 vp = View(1).projection * View(1).view;
  float face_bottom = 0.0f;
  for (std::size_t v = 4; v < 8; ++v) {
    const glm::vec4 clip =
        vp * state.JointMatrices(0)[3] * glm::vec4(testing::RiggedBody::Positions()[v], 1.0f);
    face_bottom = std::max(face_bottom, (0.5f - clip.y / clip.w * 0.5f) * kHeight);
  }
  ASSERT_GT(face_bottom, 20.0f);
  ASSERT_LT(face_bottom, kHeight - 60.0f) << "the body must be in view below the face";
  std::size_t body_pixels = 0, body_changed = 0, face_changed = 0;
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      const std::uint8_t* a = still.At(x, y);
      const std::uint8_t* b = turned.At(x, y);
      const bool below_face = y > face_bottom + 4;
      if (below_face) body_pixels += !(a[0] == 255 && a[1] == 0 && a[2] == 255);
      (below_face ? body_changed : face_changed) += std::memcmp(a, b, 3) != 0 ? 1u : 0u;
    }
  }
  EXPECT_GT(body_pixels, 5000u) << "the body is drawn";
  EXPECT_EQ(body_changed, 0u) << "the body did not move";
  EXPECT_GT(face_changed, 1000u) << "the head turned";
  SaveOnFailure(turned, "rigged_turned");
  SaveOnFailure(still, "rigged_still");
}

// Our generator's VRM (0.x and 1.0 of our avatar, 1.0 of a real scanned head; capture/face
// vrm_export.h): the channels drive the preset
// expressions, and driving `aa` (jawOpen through the default table) opens the mouth: pixels change
// where the CPU puts the vertices the bound jaw target moves, none in the upper face. Head yaw
// turns the humanoid's head and neck: the shoulders below them (chest-only skin) keep every pixel.
TEST_F(RenderTest, OurVrmOpensItsMouthForAaAndTurnsItsHeadNotItsBody) {
  // Our avatar, and a real scanned head we did not make (its face a rigid mesh under the head
  // bone).
  std::vector<std::pair<std::filesystem::path, int>> heads = {
      {SourceDir() / "assets/face/facecast_face_a.glb", 0},
      {SourceDir() / "assets/face/facecast_face_a.glb", 1}};
  if (!AssetsRef().empty() && std::filesystem::exists(AssetsRef() / "gltf/facecap"))
    heads.emplace_back(AssetsRef() / "gltf/facecap/facecap_head_generic_mit.glb", 1);
  for (const auto& [source, version] : heads) {
    Result<std::string> glb = ReadFile(source);
    ASSERT_TRUE(glb.ok()) << glb.message();
    capture::face::VrmExportOptions options;
    options.version = version;
    Result<std::string> vrm = capture::face::ConvertGlbToVrm(*glb, options);
    ASSERT_TRUE(vrm.ok()) << vrm.message();
    const std::string name = source.stem().string() + "_vrm" + std::to_string(version) + ".vrm";
    const AvatarAsset asset = Load(testing::WriteTemp(name, *vrm));
    ASSERT_TRUE(asset.vrm.present()) << name;
    ASSERT_GE(asset.head_joint, 0);
    ASSERT_GE(asset.neck_joint, 0);
    const RetargetMap map = RetargetMap::Build(asset, nullptr);
    SourceWeights sources{};
    std::vector<float> closed(static_cast<std::size_t>(asset.target_count)), open = closed;
    map.Apply(sources, closed);
    sources[static_cast<std::size_t>(*ChannelIndex("jawOpen"))] = 1.0f;
    map.Apply(sources, open);
    std::vector<float> expressions(static_cast<std::size_t>(map.expression_count()));
    map.ApplyExpressions(sources, expressions);
    for (std::size_t e = 0; e < expressions.size(); ++e) {
      EXPECT_FLOAT_EQ(expressions[e], asset.vrm.expressions[e].name == "aa" ? 1.0f : 0.0f)
          << "only aa is on: " << asset.vrm.expressions[e].name;
    }
    // The face's jaw target and its skinned node.
    int face_node = -1, jaw = -1;
    for (int n : asset.node_order) {
      const Node& node = asset.nodes[static_cast<std::size_t>(n)];
      if (node.mesh < 0) continue;
      const Mesh& mesh = asset.meshes[static_cast<std::size_t>(node.mesh)];
      for (std::size_t t = 0; t < mesh.target_names.size(); ++t) {
        if (mesh.target_names[t] == "jawOpen") face_node = n, jaw = static_cast<int>(t);
      }
    }
    ASSERT_GE(jaw, 0);
    // CPU projection (morph, skin, project) of a node's vertices that pass `keep`.
    const ViewParams view = View(1);
    const glm::mat4 vp = view.projection * view.view;
    auto project = [&](int n, const std::vector<float>& weights, const glm::mat4& head,
                       const std::function<bool(const Primitive&, std::size_t)>& keep, Rect* r) {
      AvatarState state(asset);
      std::copy(weights.begin(), weights.end(), state.target_weights().begin());
      state.SetHeadRotation(glm::quat_cast(glm::mat3(head)));
      state.Update(SlotPlacement(asset, 0, 1, glm::mat4(1.0f)));
      const Node& node = asset.nodes[static_cast<std::size_t>(n)];
      const Mesh& mesh = asset.meshes[static_cast<std::size_t>(node.mesh)];
      for (const Primitive& p : mesh.primitives) {
        std::vector<glm::vec3> pos(p.vertex_count()), nrm(p.vertex_count());
        MorphCpu(p,
                 state.target_weights().subspan(static_cast<std::size_t>(mesh.first_target),
                                                mesh.target_names.size()),
                 pos, nrm);
        const bool skinned = node.skin >= 0 && !p.joints.empty();
        if (skinned) SkinCpu(p, state.JointMatrices(node.skin), pos, nrm);
        for (std::size_t v = 0; v < p.vertex_count(); ++v) {
          if (!keep(p, v)) continue;
          const glm::vec4 clip = vp * (skinned ? glm::vec4(pos[v], 1.0f)
                                               : state.NodeWorld(n) * glm::vec4(pos[v], 1.0f));
          r->Add(static_cast<int>((clip.x / clip.w * 0.5f + 0.5f) * kWidth),
                 static_cast<int>((0.5f - clip.y / clip.w * 0.5f) * kHeight));
        }
      }
    };
    // What aa moves, on every mesh (the face through the bind, teeth or tongue by their own
    // jawOpen rules): vertices whose morphed position changes by 2 % of the largest change or more.
    std::map<const Primitive*, std::vector<bool>> aa_moves;
    float largest = 0.0f;
    std::vector<std::pair<const Primitive*, std::vector<float>>> change;
    for (const Mesh& mesh : asset.meshes) {
      for (const Primitive& p : mesh.primitives) {
        std::vector<glm::vec3> a_pos(p.vertex_count()), b_pos(p.vertex_count()),
            nrm(p.vertex_count());
        const auto first = static_cast<std::size_t>(mesh.first_target);
        MorphCpu(p, std::span<const float>(closed).subspan(first, mesh.target_names.size()), a_pos,
                 nrm);
        MorphCpu(p, std::span<const float>(open).subspan(first, mesh.target_names.size()), b_pos,
                 nrm);
        std::vector<float> d(p.vertex_count());
        for (std::size_t v = 0; v < d.size(); ++v) {
          d[v] = glm::length(b_pos[v] - a_pos[v]);
          largest = std::max(largest, d[v]);
        }
        change.emplace_back(&p, std::move(d));
      }
    }
    for (const auto& [p, d] : change) {
      std::vector<bool>& m = aa_moves[p];
      for (float x : d) m.push_back(x >= 0.02f * largest);
    }
    auto moved_by_aa = [&](const Primitive& p, std::size_t v) { return aa_moves.at(&p)[v]; };
    Rect mouth, face_rect;
    for (int n : asset.node_order) {
      if (asset.nodes[static_cast<std::size_t>(n)].mesh < 0) continue;
      project(n, closed, glm::mat4(1.0f), moved_by_aa, &mouth);
      project(n, open, glm::mat4(1.0f), moved_by_aa, &mouth);
    }
    project(
        face_node, closed, glm::mat4(1.0f), [](const Primitive&, std::size_t) { return true; },
        &face_rect);
    ASSERT_FALSE(mouth.empty());
    const RgbImage a = Render({{&asset, closed}}, MorphMode::kGpu);
    const RgbImage b = Render({{&asset, open}}, MorphMode::kGpu);
    const int margin = std::max(4, (face_rect.y1 - face_rect.y0) / 20);
    const int face_middle = (face_rect.y0 + face_rect.y1) / 2;
    std::size_t changed = 0, outside = 0, upper = 0;
    for (int y = 0; y < kHeight; ++y) {
      for (int x = 0; x < kWidth; ++x) {
        const std::uint8_t* p = a.At(x, y);
        const std::uint8_t* q = b.At(x, y);
        if (std::max({std::abs(p[0] - q[0]), std::abs(p[1] - q[1]), std::abs(p[2] - q[2])}) <= 8)
          continue;
        ++changed;
        if (x < mouth.x0 - margin || x > mouth.x1 + margin || y < mouth.y0 - margin ||
            y > mouth.y1 + margin)
          ++outside;
        if (y < face_middle - (face_rect.y1 - face_rect.y0) / 10) ++upper;
      }
    }
    EXPECT_GT(changed, 300u) << name << ": aa changed too few pixels";
    EXPECT_LE(outside, changed / 100)
        << name << ": " << outside << " of " << changed << " changed pixels are outside the mouth";
    EXPECT_EQ(upper, 0u) << name << ": aa changed the upper face";
    SaveOnFailure(b, name + "_aa");

    // Head yaw. Rows below every vertex the head or neck moves (in either pose), and below the
    // front top edge of the shoulders, show only chest-skinned geometry: they must not change.
    const glm::mat4 yaw = glm::mat4_cast(glm::angleAxis(glm::radians(40.0f), glm::vec3(0, 1, 0)));
    const RgbImage turned = Render({{&asset, closed, yaw}}, MorphMode::kGpu);
    const int chest = asset.vrm.FindBone("chest");
    ASSERT_GE(chest, 0);
    // Every triangle with a vertex the head or neck moves can change pixels (its own, or what it
    // covers); triangles of chest-only vertices rasterise identically. So rows below every such
    // triangle, in both poses, must be identical.
    // A rigid mesh under the neck moves whole.
    Rect moving;
    std::vector<bool> under_neck(asset.nodes.size(), false);
    for (int n : asset.node_order) {
      const Node& node = asset.nodes[static_cast<std::size_t>(n)];
      under_neck[static_cast<std::size_t>(n)] =
          n == asset.neck_joint ||
          (node.parent >= 0 && under_neck[static_cast<std::size_t>(node.parent)]);
    }
    for (int n : asset.node_order) {
      const Node& node = asset.nodes[static_cast<std::size_t>(n)];
      if (node.mesh < 0) continue;
      if (node.skin < 0) {
        if (!under_neck[static_cast<std::size_t>(n)]) continue;
        for (const glm::mat4& pose : {glm::mat4(1.0f), yaw}) {
          project(
              n, closed, pose, [](const Primitive&, std::size_t) { return true; }, &moving);
        }
        continue;
      }
      const Skin& skin = asset.skins[static_cast<std::size_t>(node.skin)];
      for (const Primitive& p : asset.meshes[static_cast<std::size_t>(node.mesh)].primitives) {
        std::vector<bool> touched(p.vertex_count(), false);
        for (std::size_t i = 0; i + 2 < p.indices.size(); i += 3) {
          bool moves = false;
          for (std::size_t k = 0; k < 3; ++k) {
            const std::uint32_t v = p.indices[i + k];
            for (int j = 0; j < 4; ++j) {
              moves =
                  moves || (p.joint_weights[v][j] > 0.0f && skin.joints[p.joints[v][j]] != chest);
            }
          }
          if (moves) {
            for (std::size_t k = 0; k < 3; ++k) touched[p.indices[i + k]] = true;
          }
        }
        for (const glm::mat4& pose : {glm::mat4(1.0f), yaw}) {
          project(
              n, closed, pose,
              [&](const Primitive& q, std::size_t v) { return &q == &p && touched[v]; }, &moving);
        }
      }
    }
    ASSERT_FALSE(moving.empty());
    const int body_from = moving.y1 + 3;
    ASSERT_LT(body_from, kHeight - 30) << "the shoulders must be in view";
    std::size_t body_pixels = 0, body_changed = 0, head_changed = 0;
    for (int y = 0; y < kHeight; ++y) {
      for (int x = 0; x < kWidth; ++x) {
        const std::uint8_t* p = a.At(x, y);
        const std::uint8_t* q = turned.At(x, y);
        const bool body = y >= body_from;
        if (body) body_pixels += !(p[0] == 255 && p[1] == 0 && p[2] == 255);
        (body ? body_changed : head_changed) += std::memcmp(p, q, 3) != 0 ? 1u : 0u;
      }
    }
    EXPECT_GT(body_pixels, 3000u) << name << ": the shoulders are drawn";
    EXPECT_EQ(body_changed, 0u) << name << ": the body did not move";
    EXPECT_GT(head_changed, 2000u) << name << ": the head turned";
    std::printf(
        "%s: aa changed %zu pixels (%zu outside the mouth); yaw 40 deg changed %zu head "
        "pixels and %zu of %zu body pixels\n",
        name.c_str(), changed, outside, head_changed, body_changed, body_pixels);
    SaveOnFailure(turned, name + "_turned");
    SaveOnFailure(a, name + "_still");
  }
}

// Full-body rigs have more than 64 joints (Ready Player Me: about 67). A skin of 100 joints draws
// like the two-joint rig it contains; one over the GL's limit is refused, naming skin and limit.
TEST_F(RenderTest, SkinsOverSixtyFourJointsDrawOrAreRefusedClearly) {
  ASSERT_GE(renderer_->max_joints(), 64);
  std::printf("max joints on this GL: %d\n", renderer_->max_joints());
  auto rig = [](int joint_count) {
    testing::GltfBuilder b = FacePlane::Build();
    std::vector<std::uint16_t> joints;
    std::vector<float> weights;
    const auto last = static_cast<std::uint16_t>(joint_count - 1);
    for (const glm::vec3& p : FacePlane::Positions()) {
      joints.insert(joints.end(), {static_cast<std::uint16_t>(last - 1), last, 0, 0});
      const float w = p.y > 0.0f ? 1.0f : 0.0f;
      weights.insert(weights.end(), {1.0f - w, w, 0.0f, 0.0f});
    }
    auto& attributes = b.doc()["meshes"][0]["primitives"][0]["attributes"];
    attributes["JOINTS_0"] = b.AddJoints(joints);
    attributes["WEIGHTS_0"] = b.AddFloats(weights, 4);
    // Joints 0 .. n-3 are idle leaves (moved far away, weightless); the last two roll the top half.
    std::vector<int> nodes;
    for (int j = 0; j + 2 < joint_count; ++j)
      nodes.push_back(b.AddNode(
          {{"name", "idle" + std::to_string(j)}, {"translation", {5.0, 0.0, 0.0}}}, true));
    const glm::quat roll = glm::angleAxis(glm::radians(60.0f), glm::vec3(0, 0, 1));
    const int j1 =
        b.AddNode({{"name", "j1"}, {"rotation", {roll.x, roll.y, roll.z, roll.w}}}, false);
    const int j0 = b.AddNode({{"name", "j0"}, {"children", {j1}}}, true);
    nodes.push_back(j0);
    nodes.push_back(j1);
    std::vector<float> ibm;
    for (int j = 0; j < joint_count; ++j) {
      const glm::mat4 m = j + 2 < joint_count
                              ? glm::translate(glm::mat4(1.0f), glm::vec3(-5.0f, 0.0f, 0.0f))
                              : glm::mat4(1.0f);
      ibm.insert(ibm.end(), &m[0][0], &m[0][0] + 16);
    }
    b.doc()["skins"] = {
        {{"name", "big_rig"}, {"joints", nodes}, {"inverseBindMatrices", b.AddFloats(ibm, 16)}}};
    b.doc()["nodes"][0]["skin"] = 0;
    return Load(testing::WriteTemp("rig_" + std::to_string(joint_count) + ".glb", b.ToGlb()));
  };
  const AvatarAsset small = rig(2);
  const AvatarAsset big = rig(100);
  ASSERT_EQ(big.skins[0].joints.size(), 100u);
  for (MorphMode mode : {MorphMode::kGpu, MorphMode::kCpu}) {
    Rect expected;
    const RgbImage a = Render({{&small, {0.5f, 0.0f, 0.0f}}}, mode);
    const RgbImage b = Render({{&big, {0.5f, 0.0f, 0.0f}}}, mode, &expected);
    ExpectRectNear(Drawn(b), expected, 2, "100 joints");
    EXPECT_EQ(a.rgb, b.rgb) << "the same two joints move the same vertices";
  }
  const int too_many = renderer_->max_joints() + 1;
  const AvatarAsset huge = rig(too_many);
  Result<std::unique_ptr<GpuAvatar>> refused = renderer_->Upload(huge);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.message().find("skin 'big_rig' has " + std::to_string(too_many) +
                                   " joints; this OpenGL allows " +
                                   std::to_string(renderer_->max_joints())),
            std::string::npos)
      << refused.message();
}

// The Khronos morph samples render where their own geometry says. The expected
// screen rectangle comes from the file alone (raw_gltf.h: POSITION and target deltas by memcpy,
// node matrices from the JSON's TRS), morphed with the weights given, placed by the slot layout and
// projected; the drawn pixels must cover it to 2 px, at rest and with every target at 1.
TEST_F(RenderTest, KhronosMorphSamplesRenderWhereTheirGeometrySays) {
  if (AssetsRef().empty() || !std::filesystem::exists(AssetsRef() / "gltf"))
    GTEST_SKIP() << "FACECAST_ASSETS_REF (../shared/assets-ref) is absent";
  pitch_deg_ = 25.0f;  // From above: MorphPrimitivesTest is a horizontal plane.
  for (const char* sample :
       {"SimpleMorph/glTF/SimpleMorph.gltf", "MorphPrimitivesTest/glTF/MorphPrimitivesTest.gltf",
        "MorphStressTest/glTF/MorphStressTest.gltf",
        "AnimatedMorphSphere/glTF/AnimatedMorphSphere.gltf",
        "AnimatedMorphCube/glTF/AnimatedMorphCube.gltf"}) {
    const std::filesystem::path path = AssetsRef() / "gltf/khronos" / sample;
    const gltf::testing::RawGltf raw = gltf::testing::RawGltf::Open(path);
    const std::vector<glm::mat4> node_world = gltf::testing::RawWorldMatrices(raw.json);
    const AvatarAsset asset = Load(path);
    for (const float w : {0.0f, 1.0f}) {
      SCOPED_TRACE(std::string(sample) + " weights " + std::to_string(w));
      const std::vector<float> weights(static_cast<std::size_t>(asset.target_count), w);
      const RgbImage image = Render({{&asset, weights}}, MorphMode::kGpu);
      const glm::mat4 vp = View(1).projection * View(1).view;
      const glm::mat4 placement = SlotPlacement(asset, 0, 1, glm::mat4(1.0f));
      Rect expected;
      for (std::size_t n = 0; n < raw.json["nodes"].size(); ++n) {
        if (!raw.json["nodes"][n].contains("mesh")) continue;
        const auto& mesh = raw.json["meshes"][raw.json["nodes"][n]["mesh"].get<std::size_t>()];
        for (const auto& primitive : mesh["primitives"]) {
          std::vector<float> p = raw.Floats(primitive["attributes"]["POSITION"].get<int>());
          for (const auto& target : primitive.value("targets", nlohmann::json::array())) {
            const std::vector<float> d = raw.Floats(target["POSITION"].get<int>());
            for (std::size_t k = 0; k < p.size(); ++k) p[k] += w * d[k];
          }
          for (std::size_t v = 0; v + 2 < p.size(); v += 3) {
            const glm::vec4 clip =
                vp * placement * node_world[n] * glm::vec4(p[v], p[v + 1], p[v + 2], 1.0f);
            expected.Add(static_cast<int>(std::lround((clip.x / clip.w * 0.5f + 0.5f) * kWidth)),
                         static_cast<int>(std::lround((0.5f - clip.y / clip.w * 0.5f) * kHeight)));
          }
        }
      }
      ExpectRectNear(Drawn(image), expected, 2, sample);
      SaveOnFailure(image, "khronos");
    }
  }
  pitch_deg_ = 0.0f;
}

}  // namespace
}  // namespace facecast::viewer
