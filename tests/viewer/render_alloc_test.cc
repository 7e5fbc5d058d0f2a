// The whole per-frame render path of the viewer allocates nothing on the C++ heap once warm: pose
// update, GPU morph passes, draws in both morphing modes, labels and the framebuffer read are run
// for many frames under a counting global operator new (Mesa itself is C and allocates with malloc,
// which this does not see; LLVM, which llvmpipe compiles shaders with, is C++ and would show).
#include <GL/gl.h>
#include <gtest/gtest.h>

#include "counting_allocator.h"
#include "facecast/viewer/avatar_asset.h"
#include "facecast/viewer/avatar_state.h"
#include "facecast/viewer/gl_window.h"
#include "facecast/viewer/renderer.h"
#include "facecast/viewer/retarget.h"
#include "facecast/viewer/scene_layout.h"
#include "test_gltf.h"
#include "xvfb.h"

namespace facecast::viewer {
namespace {

TEST(RenderPath, AllocatesNothingPerFrame) {
  std::string why;
  std::unique_ptr<testing::Xvfb> xvfb = testing::Xvfb::Start(&why);
  ASSERT_NE(xvfb, nullptr) << why;
  WindowOptions options;
  options.width = 320;
  options.height = 240;
  Result<std::unique_ptr<GlWindow>> window = GlWindow::Create(options);
  ASSERT_TRUE(window.ok()) << window.message();
  Result<std::unique_ptr<Renderer>> renderer = Renderer::Create();
  ASSERT_TRUE(renderer.ok()) << renderer.message();
  Result<AvatarAsset> asset =
      LoadAvatarAsset(testing::WriteTemp("alloc_plane.glb", testing::FacePlane::Build().ToGlb()));
  ASSERT_TRUE(asset.ok()) << asset.message();
  Result<std::unique_ptr<GpuAvatar>> gpu = (*renderer)->Upload(*asset);
  ASSERT_TRUE(gpu.ok()) << gpu.message();
  const RetargetMap map = RetargetMap::Build(*asset, nullptr);
  constexpr int kAvatars = 3;
  std::vector<std::unique_ptr<AvatarState>> states;
  for (int i = 0; i < kAvatars; ++i) states.push_back(std::make_unique<AvatarState>(*asset));
  std::vector<MorphHandle> handles(kAvatars);
  OrbitCamera camera;
  camera.Frame(kAvatars, 320.0f / 240.0f);
  ViewParams view;
  view.view = camera.View();
  view.projection = camera.Projection(320.0f / 240.0f);
  view.eye = camera.Eye();
  SourceWeights sources{};
  std::vector<std::uint8_t> pixels(320 * 240 * 3);
  long checksum = 0;
  auto frame = [&](int n) {
    const MorphMode mode = (n / 10) % 2 == 0 ? MorphMode::kGpu : MorphMode::kCpu;
    (*renderer)->BeginFrame(320, 240, glm::vec3(0.1f));
    for (int i = 0; i < kAvatars; ++i) {
      sources[static_cast<std::size_t>(*ChannelIndex("jawOpen"))] =
          static_cast<float>((n + i) % 10) / 10.0f;
      map.Apply(sources, states[static_cast<std::size_t>(i)]->target_weights());
      states[static_cast<std::size_t>(i)]->Update(
          SlotPlacement(*asset, i, kAvatars, glm::mat4(1.0f)));
      handles[static_cast<std::size_t>(i)] =
          mode == MorphMode::kGpu
              ? (*renderer)->PrepareMorph(**gpu, *states[static_cast<std::size_t>(i)])
              : MorphHandle{};
    }
    for (int i = 0; i < kAvatars; ++i) {
      (*renderer)->Draw(**gpu, *states[static_cast<std::size_t>(i)], view, mode,
                        handles[static_cast<std::size_t>(i)]);
      (*renderer)->DrawLabel("participant 1",
                             glm::vec2(60.0f + 100.0f * static_cast<float>(i), 220.0f), 1.0f,
                             glm::vec4(1.0f));
    }
    glReadPixels(0, 0, 320, 240, GL_RGB, GL_UNSIGNED_BYTE, pixels.data());
    checksum += pixels[320 * 120 * 3 + 160 * 3];
    (*window)->SwapBuffers();
  };
  for (int n = 0; n < 40; ++n) frame(n);  // Warm up: both modes, every shader variant.
  const long before = facecast::testing::AllocationCount();
  for (int n = 0; n < 200; ++n) frame(n);
  EXPECT_EQ(facecast::testing::AllocationCount() - before, 0);
  EXPECT_GT(checksum, 0);
  // The counter works.
  const long probe_before = facecast::testing::AllocationCount();
  auto* probe = new std::vector<int>(3);
  const long probe_after = facecast::testing::AllocationCount();
  delete probe;
  EXPECT_GE(probe_after - probe_before, 1);
  gpu->reset();
}

}  // namespace
}  // namespace facecast::viewer
