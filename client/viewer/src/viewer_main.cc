// facecast-viewer: shows glTF avatars driven by the 28 channels, from a coefficient CSV, pinned
// values, or (with --server) a live session. See client/viewer/README.md.
#include <GLFW/glfw3.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <glm/gtc/quaternion.hpp>

#include "facecast/shared/channels.h"
#include "facecast/shared/flags.h"
#include "facecast/shared/log.h"
#include "facecast/viewer/avatar_asset.h"
#include "facecast/viewer/avatar_state.h"
#include "facecast/viewer/coeff_playback.h"
#include "facecast/viewer/gl_window.h"
#include "facecast/viewer/procedural_eyes.h"
#include "facecast/viewer/renderer.h"
#include "facecast/viewer/retarget.h"
#include "facecast/viewer/scene_layout.h"
#include "facecast/viewer/screenshot.h"

namespace fv = facecast::viewer;
using facecast::Result;
using facecast::Status;

namespace {

struct Options {
  std::string server;
  std::string token;
  std::vector<std::string> avatars;
  std::string map;
  std::string play;
  std::vector<std::string> sets;
  std::string size = "1280x720";
  std::int64_t frames = 0;
  std::string screenshot;
  std::string morph = "gpu";
  bool eyes = false;
  std::int64_t seed = 1;
  std::string head;
  std::string camera;
  std::vector<std::string> labels;
  double fps = 60.0;
  double start = 0.0;
  std::int64_t msaa = 4;
  bool no_loop = false;
  bool hidden = false;
  std::string log_level = "info";
};

struct Slot {
  const fv::AvatarAsset* asset = nullptr;
  std::unique_ptr<fv::GpuAvatar> gpu;
  std::unique_ptr<fv::RetargetMap> map;
  std::unique_ptr<fv::AvatarState> state;
  std::unique_ptr<fv::ProceduralEyes> eyes;
  std::string label;
  facecast::HeadPose reference;
};

struct Input {
  fv::OrbitCamera camera;
  fv::OrbitCamera initial;
  bool eyes = false;
  bool paused = false;
  fv::MorphMode morph = fv::MorphMode::kGpu;
  double last_x = 0, last_y = 0;
  int viewport_height = 1;
};

Status ParseSize(const std::string& text, int* width, int* height) {
  unsigned w = 0, h = 0;
  char extra = 0;
  if (std::sscanf(text.c_str(), "%ux%u%c", &w, &h, &extra) != 2 || w == 0 || h == 0 || w > 16384 || h > 16384) {
    return Status::Error("--size: expected WIDTHxHEIGHT such as 1280x720, got '" + text + "'");
  }
  *width = static_cast<int>(w);
  *height = static_cast<int>(h);
  return Status::Ok();
}

Status ParseTriple(const std::string& flag, const std::string& text, int wanted, float* out) {
  std::stringstream stream(text);
  std::string part;
  int count = 0;
  while (std::getline(stream, part, ',')) {
    char* end = nullptr;
    const float value = std::strtof(part.c_str(), &end);
    if (part.empty() || *end != '\0' || !std::isfinite(value) || count >= wanted) {
      return Status::Error(flag + ": expected " + std::to_string(wanted) + " comma-separated numbers (degrees), got '" + text + "'");
    }
    out[count++] = value;
  }
  if (count != wanted) return Status::Error(flag + ": expected " + std::to_string(wanted) + " comma-separated numbers, got '" + text + "'");
  return Status::Ok();
}

// --set name=value (repeatable): pins channels.
Status ParseSets(const std::vector<std::string>& sets, std::vector<std::pair<int, float>>* pins) {
  for (const std::string& set : sets) {
    const auto eq = set.find('=');
    if (eq == std::string::npos) return Status::Error("--set: expected name=value, got '" + set + "'");
    const std::string name = set.substr(0, eq);
    const std::optional<int> channel = facecast::FindChannel(name);
    if (!channel) return Status::Error("--set: '" + name + "' is not a channel (names as in shared/channels.h, e.g. jawOpen)");
    char* end = nullptr;
    const float value = std::strtof(set.c_str() + eq + 1, &end);
    if (eq + 1 == set.size() || *end != '\0' || !std::isfinite(value)) {
      return Status::Error("--set " + name + ": expected a number, got '" + set.substr(eq + 1) + "'");
    }
    pins->emplace_back(*channel, value);
  }
  return Status::Ok();
}

std::vector<std::string> DefaultAvatars() {
  const char* env = std::getenv("FACECAST_AVATAR_DIR");
  const std::filesystem::path dir = env && *env ? env : FACECAST_DEFAULT_AVATAR_DIR;
  std::vector<std::string> found;
  for (const char* name : {"facecast_face_a.glb", "facecast_face_b.glb"}) {
    if (std::filesystem::exists(dir / name)) found.push_back((dir / name).string());
  }
  return found;
}

facecast::HeadPose PoseFromDegrees(const float ypr[3]) {
  // Yaw about +y, pitch about +x, roll about -z (the participant's forward axis), in that order.
  const glm::quat q = glm::angleAxis(glm::radians(ypr[0]), glm::vec3(0, 1, 0)) *
                      glm::angleAxis(glm::radians(ypr[1]), glm::vec3(1, 0, 0)) *
                      glm::angleAxis(glm::radians(ypr[2]), glm::vec3(0, 0, -1));
  facecast::HeadPose pose;
  pose.rotation_wxyz = {q.w, q.x, q.y, q.z};
  return pose;
}

void InstallCallbacks(GLFWwindow* window, Input* input) {
  glfwSetWindowUserPointer(window, input);
  glfwSetKeyCallback(window, [](GLFWwindow* w, int key, int, int action, int) {
    if (action != GLFW_PRESS) return;
    auto* in = static_cast<Input*>(glfwGetWindowUserPointer(w));
    switch (key) {
      case GLFW_KEY_ESCAPE:
      case GLFW_KEY_Q: glfwSetWindowShouldClose(w, GLFW_TRUE); break;
      case GLFW_KEY_R: in->camera = in->initial; break;
      case GLFW_KEY_E: in->eyes = !in->eyes; break;
      case GLFW_KEY_SPACE: in->paused = !in->paused; break;
      case GLFW_KEY_M: in->morph = in->morph == fv::MorphMode::kGpu ? fv::MorphMode::kCpu : fv::MorphMode::kGpu; break;
      default: break;
    }
  });
  glfwSetCursorPosCallback(window, [](GLFWwindow* w, double x, double y) {
    auto* in = static_cast<Input*>(glfwGetWindowUserPointer(w));
    const auto dx = static_cast<float>(x - in->last_x);
    const auto dy = static_cast<float>(y - in->last_y);
    in->last_x = x;
    in->last_y = y;
    if (glfwGetMouseButton(w, GLFW_MOUSE_BUTTON_LEFT) == GLFW_PRESS) in->camera.Rotate(dx, dy);
    if (glfwGetMouseButton(w, GLFW_MOUSE_BUTTON_RIGHT) == GLFW_PRESS ||
        glfwGetMouseButton(w, GLFW_MOUSE_BUTTON_MIDDLE) == GLFW_PRESS) {
      in->camera.Pan(dx, dy, in->viewport_height);
    }
  });
  glfwSetScrollCallback(window, [](GLFWwindow* w, double, double dy) {
    static_cast<Input*>(glfwGetWindowUserPointer(w))->camera.Zoom(static_cast<float>(dy));
  });
}

int Fail(const Status& status) {
  std::fprintf(stderr, "facecast-viewer: %s\n", status.message().c_str());
  return 1;
}

int Run(const Options& options, bool frames_given) {
  int width = 0, height = 0;
  if (Status s = ParseSize(options.size, &width, &height); !s.ok()) return Fail(s);
  std::vector<std::pair<int, float>> pins;
  if (Status s = ParseSets(options.sets, &pins); !s.ok()) return Fail(s);
  if (options.morph != "gpu" && options.morph != "cpu") return Fail(Status::Error("--morph: expected gpu or cpu, got '" + options.morph + "'"));
  if (options.frames < 0) return Fail(Status::Error("--frames: expected N >= 0"));
  if (!(options.fps > 0.0 && options.fps <= 1000.0)) return Fail(Status::Error("--fps: expected a rate in (0, 1000]"));
  if (options.msaa < 0 || options.msaa > 16) return Fail(Status::Error("--msaa: expected 0..16"));
  std::optional<facecast::HeadPose> pinned_head;
  if (!options.head.empty()) {
    float ypr[3];
    if (Status s = ParseTriple("--head", options.head, 3, ypr); !s.ok()) return Fail(s);
    pinned_head = PoseFromDegrees(ypr);
  }
  float camera_angles[2] = {0.0f, 0.0f};
  if (!options.camera.empty()) {
    if (Status s = ParseTriple("--camera", options.camera, 2, camera_angles); !s.ok()) return Fail(s);
  }
  if (!options.server.empty() || !options.token.empty()) {
    // The client library (client/include/facecast/client/) is not in the tree yet; see README.md.
    return Fail(Status::Error("--server/--token: live sessions need the Facecast client library, which this build "
                              "does not have yet; use --play COEFFS.csv or --set name=value"));
  }

  std::vector<std::string> avatar_paths = options.avatars.empty() ? DefaultAvatars() : options.avatars;
  if (avatar_paths.empty()) {
    return Fail(Status::Error(std::string("no avatars: give --avatar FILE.glb (the default ones in ") +
                              FACECAST_DEFAULT_AVATAR_DIR + " are not there)"));
  }
  // Load everything before opening a window, so that file errors come first and fast.
  std::map<std::string, std::unique_ptr<fv::AvatarAsset>> assets;
  for (const std::string& path : avatar_paths) {
    if (assets.count(path)) continue;
    Result<fv::AvatarAsset> asset = fv::LoadAvatarAsset(path);
    if (!asset.ok()) return Fail(asset.status());
    assets[path] = std::make_unique<fv::AvatarAsset>(std::move(asset).value());
  }
  std::optional<fv::MappingSpec> spec;
  if (!options.map.empty()) {
    Result<fv::MappingSpec> loaded = fv::LoadMappingSpec(options.map);
    if (!loaded.ok()) return Fail(loaded.status());
    spec = std::move(loaded).value();
  }
  std::optional<fv::CoeffPlayback> playback;
  if (!options.play.empty()) {
    Result<fv::CoeffPlayback> loaded = fv::CoeffPlayback::Load(options.play);
    if (!loaded.ok()) return Fail(loaded.status());
    playback = std::move(loaded).value();
    FACECAST_LOG_INFO("%s: %zu rows, %.2f s", options.play.c_str(), playback->row_count(), playback->duration());
  }

  fv::WindowOptions window_options;
  window_options.width = width;
  window_options.height = height;
  window_options.msaa_samples = static_cast<int>(options.msaa);
  window_options.visible = !options.hidden;
  Result<std::unique_ptr<fv::GlWindow>> window = fv::GlWindow::Create(window_options);
  if (!window.ok()) return Fail(window.status());
  FACECAST_LOG_INFO("OpenGL: %s", (*window)->RendererName().c_str());
  Result<std::unique_ptr<fv::Renderer>> renderer = fv::Renderer::Create();
  if (!renderer.ok()) return Fail(renderer.status());

  std::vector<Slot> slots(avatar_paths.size());
  for (std::size_t i = 0; i < slots.size(); ++i) {
    Slot& slot = slots[i];
    slot.asset = assets[avatar_paths[i]].get();
    Result<std::unique_ptr<fv::GpuAvatar>> gpu = (*renderer)->Upload(*slot.asset);
    if (!gpu.ok()) return Fail(gpu.status());
    slot.gpu = std::move(gpu).value();
    slot.map = std::make_unique<fv::RetargetMap>(fv::RetargetMap::Build(*slot.asset, spec ? &*spec : nullptr));
    slot.state = std::make_unique<fv::AvatarState>(*slot.asset);
    fv::ProceduralEyesOptions eye_options;
    eye_options.seed = static_cast<std::uint32_t>(options.seed) + static_cast<std::uint32_t>(i);
    slot.eyes = std::make_unique<fv::ProceduralEyes>(eye_options);
    slot.label = i < options.labels.size() ? options.labels[i] : std::filesystem::path(avatar_paths[i]).stem().string();
    FACECAST_LOG_INFO("%s", slot.map->report().ToString(*slot.asset).c_str());
  }

  Input input;
  input.eyes = options.eyes;
  input.morph = options.morph == "cpu" ? fv::MorphMode::kCpu : fv::MorphMode::kGpu;
  input.camera.Frame(static_cast<int>(slots.size()), static_cast<float>(width) / static_cast<float>(height));
  input.camera.yaw_deg = camera_angles[0];
  input.camera.pitch_deg = camera_angles[1];
  input.initial = input.camera;
  InstallCallbacks((*window)->handle(), &input);

  // Headless runs (--frames N) use a fixed clock of 1/fps per frame, so that screenshots repeat.
  const double fixed_dt = 1.0 / options.fps;
  const auto start = std::chrono::steady_clock::now();
  double clock = options.start;
  double previous_wall = 0.0;
  fv::ChannelWeights channels{};
  fv::SourceWeights sources{};
  for (std::int64_t frame = 0; !(*window)->ShouldClose(); ++frame) {
    if (frames_given && frame >= options.frames) break;
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double dt = frames_given ? (frame == 0 ? 0.0 : fixed_dt) : wall - previous_wall;
    previous_wall = wall;
    if (!input.paused) clock += dt;
    channels.fill(0.0f);
    if (playback) playback->Sample(clock, !options.no_loop, &channels);
    for (const auto& [channel, value] : pins) channels[static_cast<std::size_t>(channel)] = value;
    const facecast::HeadPose head = pinned_head ? *pinned_head : facecast::HeadPose{};

    int fb_width = width, fb_height = height;
    (*window)->FramebufferSize(&fb_width, &fb_height);
    input.viewport_height = fb_height;
    const float aspect = static_cast<float>(fb_width) / static_cast<float>(std::max(fb_height, 1));
    fv::ViewParams view;
    view.view = input.camera.View();
    view.projection = input.camera.Projection(aspect);
    view.eye = input.camera.Eye();
    (*renderer)->BeginFrame(fb_width, fb_height, glm::vec3(0.11f, 0.12f, 0.14f));
    for (std::size_t i = 0; i < slots.size(); ++i) {
      Slot& slot = slots[i];
      std::copy(channels.begin(), channels.end(), sources.begin());
      std::fill(sources.begin() + fv::kFirstEyeSource, sources.end(), 0.0f);
      if (input.eyes) slot.eyes->Update(input.paused ? 0.0 : dt, &sources);
      slot.map->Apply(sources, slot.state->target_weights());
      const glm::mat4 head_transform = fv::HeadPoseTransform(head, slot.reference, fv::AssetCentre(*slot.asset),
                                                             fv::AssetUnitsPerMetre(*slot.asset));
      slot.state->Update(fv::SlotPlacement(*slot.asset, static_cast<int>(i), static_cast<int>(slots.size()), head_transform));
      (*renderer)->Draw(*slot.gpu, *slot.state, view, input.morph);
    }
    const float label_scale = std::max(1.0f, static_cast<float>(fb_height) / 360.0f);
    for (std::size_t i = 0; i < slots.size(); ++i) {
      const glm::vec3 anchor = fv::SlotCentre(static_cast<int>(i), static_cast<int>(slots.size())) + glm::vec3(0.0f, -0.6f, 0.0f);
      const glm::vec4 clip = view.projection * view.view * glm::vec4(anchor, 1.0f);
      if (clip.w <= 0.0f) continue;
      const glm::vec2 ndc(clip.x / clip.w, clip.y / clip.w);
      const glm::vec2 pixel((ndc.x * 0.5f + 0.5f) * static_cast<float>(fb_width),
                            (0.5f - ndc.y * 0.5f) * static_cast<float>(fb_height));
      (*renderer)->DrawLabel(slots[i].label, pixel, label_scale, glm::vec4(0.95f, 0.95f, 0.9f, 1.0f));
    }
    const bool last = frames_given && frame + 1 == options.frames;
    if (last && !options.screenshot.empty()) {
      const fv::RgbImage image = fv::ReadFramebuffer(fb_width, fb_height);
      if (Status s = fv::WritePng(options.screenshot, image); !s.ok()) return Fail(s);
      FACECAST_LOG_INFO("wrote %s (%dx%d)", options.screenshot.c_str(), fb_width, fb_height);
    }
    (*window)->SwapBuffers();
    (*window)->PollEvents();
  }
  slots.clear();  // GPU objects go before the renderer and the context.
  renderer->reset();
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  facecast::FlagParser flags(
      "facecast-viewer",
      "[--server HOST:PORT --token FILE] [--avatar FILE.glb ...] [--map MAP.json] [--play COEFFS.csv] "
      "[--set name=value ...] [--size WxH] [--frames N] [--screenshot OUT.png]",
      "Shows glTF avatars driven by Facecast's 28 face channels: from a coefficient CSV (--play), pinned values\n"
      "(--set), or a live session (--server). Headless: run under xvfb-run -a with --frames and --screenshot.\n"
      "Mouse: left-drag orbits, right/middle-drag pans, wheel zooms. Keys: Esc/Q quit, R reset camera,\n"
      "E procedural eyes on/off, M GPU/CPU morphing, Space pause. Details: client/viewer/README.md.");
  flags.AddString("server", &options.server, "HOST:PORT", "rendezvous server of a live session (needs --token)");
  flags.AddString("token", &options.token, "FILE", "connect token file for --server");
  flags.AddStringList("avatar", &options.avatars, "FILE.glb",
                      "avatars (.glb or .gltf), one slot each; default: assets/face/facecast_face_{a,b}.glb");
  flags.AddString("map", &options.map, "MAP.json", "retargeting map (format in client/viewer/README.md)");
  flags.AddString("play", &options.play, "COEFFS.csv", "play a `t` + `x.<channel>` coefficient CSV (loops)");
  flags.AddStringList("set", &options.sets, "name=value", "pin a channel, e.g. --set jawOpen=1 (repeatable)");
  flags.AddString("size", &options.size, "WxH", "window size in pixels (default 1280x720)");
  flags.AddInt("frames", &options.frames, "N", "render N frames on a fixed 1/fps clock, then exit (0: until closed)");
  flags.AddString("screenshot", &options.screenshot, "OUT.png", "write the last of --frames N frames as PNG");
  flags.AddString("morph", &options.morph, "gpu|cpu", "where morph targets are blended (default gpu)");
  flags.AddBool("eyes", &options.eyes, "procedural blinks and saccades (the headset does not see the eyes)");
  flags.AddInt("seed", &options.seed, "N", "seed of the procedural eyes (avatar i uses N+i; default 1)");
  flags.AddString("head", &options.head, "YAW,PITCH,ROLL", "pin the head pose, degrees (yaw + = turn left)");
  flags.AddString("camera", &options.camera, "YAW,PITCH", "initial orbit angles, degrees");
  flags.AddStringList("label", &options.labels, "TEXT", "labels of the avatars without --server (default: file names)");
  flags.AddDouble("fps", &options.fps, "RATE", "frame rate of the fixed clock used with --frames (default 60)");
  flags.AddDouble("start", &options.start, "SECONDS", "playback time of the first frame (default 0)");
  flags.AddInt("msaa", &options.msaa, "N", "multisample anti-aliasing samples (default 4, 0 = off)");
  flags.AddBool("no-loop", &options.no_loop, "hold the last CSV row instead of looping");
  flags.AddBool("hidden", &options.hidden, "do not show the window (still needs a display, e.g. Xvfb)");
  flags.AddString("log-level", &options.log_level, "LEVEL", "debug, info, warning, error or off (default info)");
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  facecast::LogLevel level;
  if (!facecast::ParseLogLevel(options.log_level, &level)) {
    std::fprintf(stderr, "facecast-viewer: --log-level: expected debug, info, warning, error or off\n");
    return 2;
  }
  facecast::SetLogLevel(level);
  if (options.server.empty() != options.token.empty()) {
    std::fprintf(stderr, "facecast-viewer: --server and --token go together (see --help)\n");
    return 2;
  }
  // A screenshot without --frames is of the first frame.
  if (!options.screenshot.empty() && options.frames == 0) options.frames = 1;
  return Run(options, options.frames > 0);
}
