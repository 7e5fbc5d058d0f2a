// facecast-viewer: shows glTF avatars driven by the 28 channels, from a coefficient CSV, pinned
// values, or (with --server) a live session. See client/viewer/README.md.
#include <GLFW/glfw3.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <glm/gtc/quaternion.hpp>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "facecast/client/client.h"
#include "facecast/protocol/token.h"
#include "facecast/shared/channels.h"
#include "facecast/shared/flags.h"
#include "facecast/shared/log.h"
#include "facecast/viewer/avatar_asset.h"
#include "facecast/viewer/avatar_state.h"
#include "facecast/viewer/coeff_playback.h"
#include "facecast/viewer/gl_window.h"
#include "facecast/viewer/participant_roster.h"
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

// One loaded avatar of the --avatar list: uploaded once, shared by every participant shown with it.
struct AvatarKind {
  std::string path;
  std::unique_ptr<fv::AvatarAsset> asset;
  std::unique_ptr<fv::GpuAvatar> gpu;
  std::unique_ptr<fv::RetargetMap> map;
};

// One avatar on screen.
struct Shown {
  int kind = 0;
  std::uint32_t participant_id = 0;  // 0 without a session.
  std::unique_ptr<fv::AvatarState> state;
  std::unique_ptr<fv::ProceduralEyes> eyes;
  std::string label;
  fv::MorphHandle morph;  // This frame's place in the GPU morph atlas.
};

// A subscribe-only member of a live session: roster events in, jitter-buffered frames out.
class Session {
 public:
  static Result<std::unique_ptr<Session>> Open(const std::string& server,
                                               const std::string& token_path) {
    if (!facecast::protocol::InitCrypto()) return Status::Error("libsodium failed to initialise");
    Result<facecast::protocol::ConnectToken> token = facecast::protocol::ReadTokenFile(token_path);
    if (!token.ok()) return token.status();
    if (token->role != facecast::protocol::Role::kSubscribe) {
      FACECAST_LOG_WARNING("%s: the token's role is publish; the viewer only subscribes",
                           token_path.c_str());
    }
    facecast::client::EngineOptions options;
    options.token = *token;
    options.server_override = server;
    std::string why;
    if (!options.IsValid(&why)) return Status::Error(token_path + ": " + why);
    Result<std::unique_ptr<facecast::client::Client>> client =
        facecast::client::Client::Create(options);
    if (!client.ok()) return client.status();
    FACECAST_LOG_INFO("joining session '%s' at %s as participant %u", token->session_name.c_str(),
                      server.c_str(), token->participant_id);
    auto session = std::unique_ptr<Session>(new Session());
    session->client_ = std::move(client).value();
    return session;
  }
  // Applies pending roster events; true when the roster changed.
  bool Poll(fv::ParticipantRoster* roster) {
    bool changed = false;
    facecast::client::Event event;
    while (client_->PollEvent(&event)) {
      using Kind = facecast::client::Event::Kind;
      switch (event.kind) {
        case Kind::kConnected: {
          FACECAST_LOG_INFO("connected as participant %u", event.participant_id);
          // The roster of the session as we find it (on the first connect and after a reconnect,
          // when it may have changed while we were away).
          std::vector<std::uint32_t> ids;
          for (const auto& member : client_->Roster()) {
            if (member.role == facecast::protocol::Role::kPublish)
              ids.push_back(member.participant_id);
          }
          std::vector<std::uint32_t> gone;
          for (const auto& entry : roster->entries()) {
            if (std::find(ids.begin(), ids.end(), entry.participant_id) == ids.end())
              gone.push_back(entry.participant_id);
          }
          for (std::uint32_t id : gone) {
            roster->Leave(id);
            FACECAST_LOG_INFO("participant %u left", id);
            changed = true;
          }
          for (std::uint32_t id : ids) {
            if (!roster->Join(id)) continue;
            FACECAST_LOG_INFO("participant %u joined", id);
            changed = true;
          }
          break;
        }
        case Kind::kJoined:
          if (event.role != facecast::protocol::Role::kPublish)
            break;  // Other viewers have no face to show.
          if (roster->Join(event.participant_id)) {
            FACECAST_LOG_INFO("participant %u joined", event.participant_id);
            changed = true;
          }
          break;
        case Kind::kLeft:
        case Kind::kTimedOut:
          if (roster->Leave(event.participant_id)) {
            FACECAST_LOG_INFO("participant %u %s", event.participant_id,
                              event.kind == Kind::kLeft ? "left" : "timed out");
            changed = true;
          }
          break;
        case Kind::kDisconnected:
          FACECAST_LOG_WARNING("disconnected from the server; reconnecting");
          break;
        case Kind::kDenied:
          FACECAST_LOG_WARNING("the server denied the connection; retrying");
          break;
        case Kind::kNeedToken:
          FACECAST_LOG_ERROR("the connect token has expired: start the viewer with a new --token");
          break;
      }
    }
    return changed;
  }
  bool Sample(std::uint32_t participant_id, facecast::Frame* frame) {
    return client_->Sample(participant_id, facecast::client::Client::NowUs(), frame);
  }

 private:
  Session() = default;
  std::unique_ptr<facecast::client::Client> client_;
};

struct Input {
  fv::OrbitCamera camera;
  fv::OrbitCamera initial;
  bool eyes = false;
  bool paused = false;
  fv::MorphMode morph = fv::MorphMode::kGpu;
  double last_x = 0, last_y = 0;
  bool camera_moved = false;  // The user orbited, panned or zoomed: roster changes keep the view.
  int viewport_height = 1;
};

Status ParseSize(const std::string& text, int* width, int* height) {
  unsigned w = 0, h = 0;
  char extra = 0;
  if (std::sscanf(text.c_str(), "%ux%u%c", &w, &h, &extra) != 2 || w == 0 || h == 0 || w > 16384 ||
      h > 16384) {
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
      return Status::Error(flag + ": expected " + std::to_string(wanted) +
                           " comma-separated numbers (degrees), got '" + text + "'");
    }
    out[count++] = value;
  }
  if (count != wanted)
    return Status::Error(flag + ": expected " + std::to_string(wanted) +
                         " comma-separated numbers, got '" + text + "'");
  return Status::Ok();
}

// --set name=value (repeatable): pins channels.
Status ParseSets(const std::vector<std::string>& sets, std::vector<std::pair<int, float>>* pins) {
  for (const std::string& set : sets) {
    const auto eq = set.find('=');
    if (eq == std::string::npos)
      return Status::Error("--set: expected name=value, got '" + set + "'");
    const std::string name = set.substr(0, eq);
    const std::optional<int> channel = facecast::FindChannel(name);
    if (!channel)
      return Status::Error("--set: '" + name +
                           "' is not a channel (names as in shared/channels.h, e.g. jawOpen)");
    char* end = nullptr;
    const float value = std::strtof(set.c_str() + eq + 1, &end);
    if (eq + 1 == set.size() || *end != '\0' || !std::isfinite(value)) {
      return Status::Error("--set " + name + ": expected a number, got '" + set.substr(eq + 1) +
                           "'");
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
      case GLFW_KEY_Q:
        glfwSetWindowShouldClose(w, GLFW_TRUE);
        break;
      case GLFW_KEY_R:
        in->camera = in->initial;
        in->camera_moved = false;
        break;
      case GLFW_KEY_E:
        in->eyes = !in->eyes;
        break;
      case GLFW_KEY_SPACE:
        in->paused = !in->paused;
        break;
      case GLFW_KEY_M:
        in->morph = in->morph == fv::MorphMode::kGpu ? fv::MorphMode::kCpu : fv::MorphMode::kGpu;
        break;
      default:
        break;
    }
  });
  glfwSetCursorPosCallback(window, [](GLFWwindow* w, double x, double y) {
    auto* in = static_cast<Input*>(glfwGetWindowUserPointer(w));
    const auto dx = static_cast<float>(x - in->last_x);
    const auto dy = static_cast<float>(y - in->last_y);
    in->last_x = x;
    in->last_y = y;
    if (glfwGetMouseButton(w, GLFW_MOUSE_BUTTON_LEFT) == GLFW_PRESS) {
      in->camera.Rotate(dx, dy);
      in->camera_moved = true;
    }
    if (glfwGetMouseButton(w, GLFW_MOUSE_BUTTON_RIGHT) == GLFW_PRESS ||
        glfwGetMouseButton(w, GLFW_MOUSE_BUTTON_MIDDLE) == GLFW_PRESS) {
      in->camera.Pan(dx, dy, in->viewport_height);
      in->camera_moved = true;
    }
  });
  glfwSetScrollCallback(window, [](GLFWwindow* w, double, double dy) {
    auto* in = static_cast<Input*>(glfwGetWindowUserPointer(w));
    in->camera.Zoom(static_cast<float>(dy));
    in->camera_moved = true;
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
  if (options.morph != "gpu" && options.morph != "cpu")
    return Fail(Status::Error("--morph: expected gpu or cpu, got '" + options.morph + "'"));
  if (options.frames < 0) return Fail(Status::Error("--frames: expected N >= 0"));
  if (!(options.fps > 0.0 && options.fps <= 1000.0))
    return Fail(Status::Error("--fps: expected a rate in (0, 1000]"));
  if (options.msaa < 0 || options.msaa > 16) return Fail(Status::Error("--msaa: expected 0..16"));
  std::optional<facecast::HeadPose> pinned_head;
  if (!options.head.empty()) {
    float ypr[3];
    if (Status s = ParseTriple("--head", options.head, 3, ypr); !s.ok()) return Fail(s);
    pinned_head = PoseFromDegrees(ypr);
  }
  float camera_angles[2] = {0.0f, 0.0f};
  if (!options.camera.empty()) {
    if (Status s = ParseTriple("--camera", options.camera, 2, camera_angles); !s.ok())
      return Fail(s);
  }
  const bool live = !options.server.empty();

  std::vector<std::string> avatar_paths =
      options.avatars.empty() ? DefaultAvatars() : options.avatars;
  if (avatar_paths.empty()) {
    return Fail(
        Status::Error(std::string("no avatars: give --avatar FILE.glb (the default ones in ") +
                      FACECAST_DEFAULT_AVATAR_DIR + " are not there)"));
  }
  // Load everything before opening a window, so that file errors come first and fast.
  std::vector<AvatarKind> kinds(avatar_paths.size());
  for (std::size_t i = 0; i < kinds.size(); ++i) {
    kinds[i].path = avatar_paths[i];
    Result<fv::AvatarAsset> asset = fv::LoadAvatarAsset(avatar_paths[i]);
    if (!asset.ok()) return Fail(asset.status());
    kinds[i].asset = std::make_unique<fv::AvatarAsset>(std::move(asset).value());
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
    FACECAST_LOG_INFO("%s: %zu rows, %.2f s", options.play.c_str(), playback->row_count(),
                      playback->duration());
  }
  std::unique_ptr<Session> session;
  if (live) {
    Result<std::unique_ptr<Session>> opened = Session::Open(options.server, options.token);
    if (!opened.ok()) return Fail(opened.status());
    session = std::move(opened).value();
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
  for (AvatarKind& kind : kinds) {
    Result<std::unique_ptr<fv::GpuAvatar>> gpu = (*renderer)->Upload(*kind.asset);
    if (!gpu.ok()) return Fail(gpu.status());
    kind.gpu = std::move(gpu).value();
    kind.map = std::make_unique<fv::RetargetMap>(
        fv::RetargetMap::Build(*kind.asset, spec ? &*spec : nullptr));
    FACECAST_LOG_INFO("%s", kind.map->report().ToString(*kind.asset).c_str());
  }

  // Who is on screen: the avatars themselves without a session, the roster's participants with one.
  fv::ParticipantRoster roster(static_cast<int>(kinds.size()));
  std::vector<Shown> shown;
  auto make_shown = [&](int kind, std::uint32_t participant, std::string label, std::size_t index) {
    Shown s;
    s.kind = kind;
    s.participant_id = participant;
    s.state = std::make_unique<fv::AvatarState>(*kinds[static_cast<std::size_t>(kind)].asset);
    fv::ProceduralEyesOptions eye_options;
    eye_options.seed = static_cast<std::uint32_t>(options.seed) +
                       (participant ? participant : static_cast<std::uint32_t>(index));
    s.eyes = std::make_unique<fv::ProceduralEyes>(eye_options);
    s.label = std::move(label);
    return s;
  };
  auto rebuild_from_roster = [&]() {
    std::vector<Shown> next;
    for (const auto& entry : roster.entries()) {
      // Keep the state of those already shown (their eyes go on blinking where they were).
      auto it = std::find_if(shown.begin(), shown.end(), [&](const Shown& s) {
        return s.participant_id == entry.participant_id;
      });
      if (it != shown.end()) {
        next.push_back(std::move(*it));
      } else {
        next.push_back(make_shown(entry.avatar, entry.participant_id, entry.label, next.size()));
        FACECAST_LOG_INFO("%s shown as %s", entry.label.c_str(),
                          kinds[static_cast<std::size_t>(entry.avatar)].path.c_str());
      }
    }
    shown = std::move(next);
  };
  if (!live) {
    for (std::size_t i = 0; i < kinds.size(); ++i) {
      std::string label = i < options.labels.size()
                              ? options.labels[i]
                              : std::filesystem::path(kinds[i].path).stem().string();
      shown.push_back(make_shown(static_cast<int>(i), 0, std::move(label), i));
    }
  }

  Input input;
  input.eyes = options.eyes;
  input.morph = options.morph == "cpu" ? fv::MorphMode::kCpu : fv::MorphMode::kGpu;
  const float initial_aspect = static_cast<float>(width) / static_cast<float>(height);
  input.camera.Frame(std::max<int>(static_cast<int>(shown.size()), 1), initial_aspect);
  input.camera.yaw_deg = camera_angles[0];
  input.camera.pitch_deg = camera_angles[1];
  input.initial = input.camera;
  InstallCallbacks((*window)->handle(), &input);

  // Headless runs (--frames N) without a session use a fixed clock of 1/fps per frame, so that
  // screenshots repeat. Otherwise (a live session, or a window until it is closed) the wall clock,
  // paced at --fps.
  const double fixed_dt = 1.0 / options.fps;
  const auto start = std::chrono::steady_clock::now();
  const bool paced = live || !frames_given;
  const auto period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(1.0 / options.fps));
  auto next_frame = start;
  double clock = options.start;
  double previous_wall = 0.0;
  fv::ChannelWeights channels{};
  fv::SourceWeights sources{};
  facecast::Frame frame_in;
  for (std::int64_t frame = 0; !(*window)->ShouldClose(); ++frame) {
    if (frames_given && frame >= options.frames) break;
    if (paced) {
      // At most --fps frames a second (no vsync under Xvfb); a late frame moves the schedule
      // instead of making the next ones burst.
      std::this_thread::sleep_until(next_frame);
      next_frame = std::max(next_frame, std::chrono::steady_clock::now()) + period;
    }
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double dt = frames_given && !live ? (frame == 0 ? 0.0 : fixed_dt) : wall - previous_wall;
    previous_wall = wall;
    if (!input.paused) clock += dt;
    if (session && session->Poll(&roster)) {
      rebuild_from_roster();
      if (!input.camera_moved) {
        input.camera.Frame(std::max<int>(static_cast<int>(shown.size()), 1), initial_aspect);
        input.camera.yaw_deg = camera_angles[0];
        input.camera.pitch_deg = camera_angles[1];
        input.initial = input.camera;
      }
    }
    channels.fill(0.0f);
    if (playback) playback->Sample(clock, !options.no_loop, &channels);

    int fb_width = width, fb_height = height;
    (*window)->FramebufferSize(&fb_width, &fb_height);
    input.viewport_height = fb_height;
    const float aspect = static_cast<float>(fb_width) / static_cast<float>(std::max(fb_height, 1));
    fv::ViewParams view;
    view.view = input.camera.View();
    view.projection = input.camera.Projection(aspect);
    view.eye = input.camera.Eye();
    (*renderer)->BeginFrame(fb_width, fb_height, glm::vec3(0.11f, 0.12f, 0.14f));
    const int count = static_cast<int>(shown.size());
    for (int i = 0; i < count; ++i) {
      Shown& s = shown[static_cast<std::size_t>(i)];
      const AvatarKind& kind = kinds[static_cast<std::size_t>(s.kind)];
      facecast::HeadPose head = pinned_head ? *pinned_head : facecast::HeadPose{};
      facecast::HeadPose reference;
      std::copy(channels.begin(), channels.end(), sources.begin());
      if (session) {
        fv::ParticipantRoster::Entry& entry = roster.entries()[static_cast<std::size_t>(i)];
        if (session->Sample(s.participant_id, &frame_in))
          fv::ParticipantRoster::Apply(frame_in, &entry);
        std::copy(entry.weights.begin(), entry.weights.end(), sources.begin());
        if (!pinned_head) {
          head = entry.head;
          reference = entry.reference;
        }
      }
      for (const auto& [channel, value] : pins) sources[static_cast<std::size_t>(channel)] = value;
      std::fill(sources.begin() + fv::kFirstEyeSource, sources.end(), 0.0f);
      if (input.eyes) s.eyes->Update(input.paused ? 0.0 : dt, &sources);
      kind.map->Apply(sources, s.state->target_weights());
      const glm::mat4 head_transform = fv::HeadPoseTransform(
          head, reference, fv::AssetCentre(*kind.asset), fv::AssetUnitsPerMetre(*kind.asset));
      s.state->Update(fv::SlotPlacement(*kind.asset, i, count, head_transform));
      // All morph passes first, then all draws: the GL switches render targets once per frame.
      s.morph = input.morph == fv::MorphMode::kGpu ? (*renderer)->PrepareMorph(*kind.gpu, *s.state)
                                                   : fv::MorphHandle{};
    }
    for (const Shown& s : shown) {
      const AvatarKind& kind = kinds[static_cast<std::size_t>(s.kind)];
      (*renderer)->Draw(*kind.gpu, *s.state, view, input.morph, s.morph);
    }
    const float label_scale = std::max(1.0f, static_cast<float>(fb_height) / 360.0f);
    const glm::vec4 label_colour(0.95f, 0.95f, 0.9f, 1.0f);
    for (int i = 0; i < count; ++i) {
      const glm::vec3 anchor = fv::SlotCentre(i, count) + glm::vec3(0.0f, -0.68f, 0.0f);
      const glm::vec4 clip = view.projection * view.view * glm::vec4(anchor, 1.0f);
      if (clip.w <= 0.0f) continue;
      const glm::vec2 pixel((clip.x / clip.w * 0.5f + 0.5f) * static_cast<float>(fb_width),
                            (0.5f - clip.y / clip.w * 0.5f) * static_cast<float>(fb_height));
      (*renderer)->DrawLabel(shown[static_cast<std::size_t>(i)].label, pixel, label_scale,
                             label_colour);
    }
    if (live && count == 0) {
      (*renderer)->DrawLabel(
          "waiting for participants...",
          glm::vec2(0.5f * static_cast<float>(fb_width), 0.5f * static_cast<float>(fb_height)),
          label_scale, label_colour);
    }
    const bool last = frames_given && frame + 1 == options.frames;
    if (last && !options.screenshot.empty()) {
      const fv::RgbImage image = fv::ReadFramebuffer(fb_width, fb_height);
      if (Status st = fv::WritePng(options.screenshot, image); !st.ok()) return Fail(st);
      FACECAST_LOG_INFO("wrote %s (%dx%d, %d avatar(s))", options.screenshot.c_str(), fb_width,
                        fb_height, count);
    }
    (*window)->SwapBuffers();
    (*window)->PollEvents();
  }
  shown.clear();
  kinds.clear();  // GPU objects go before the renderer and the context.
  renderer->reset();
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  facecast::FlagParser flags(
      "facecast-viewer",
      "[--server HOST:PORT --token FILE] [--avatar FILE.glb ...] [--map MAP.json] [--play "
      "COEFFS.csv] "
      "[--set name=value ...] [--size WxH] [--frames N] [--screenshot OUT.png]",
      "Shows glTF avatars driven by Facecast's 28 face channels: from a coefficient CSV (--play), "
      "pinned values\n"
      "(--set), or a live session (--server). Headless: run under xvfb-run -a with --frames and "
      "--screenshot.\n"
      "Mouse: left-drag orbits, right/middle-drag pans, wheel zooms. Keys: Esc/Q quit, R reset "
      "camera,\n"
      "E procedural eyes on/off, M GPU/CPU morphing, Space pause. Details: "
      "client/viewer/README.md.");
  flags.AddString("server", &options.server, "HOST:PORT",
                  "rendezvous server of a live session (needs --token)");
  flags.AddString("token", &options.token, "FILE", "connect token file for --server");
  flags.AddStringList(
      "avatar", &options.avatars, "FILE.glb",
      "avatars (.glb or .gltf), one slot each; default: assets/face/facecast_face_{a,b}.glb");
  flags.AddString("map", &options.map, "MAP.json",
                  "retargeting map (format in client/viewer/README.md)");
  flags.AddString("play", &options.play, "COEFFS.csv",
                  "play a `t` + `x.<channel>` coefficient CSV or an ARKit take (loops)");
  flags.AddStringList("set", &options.sets, "name=value",
                      "pin a channel, e.g. --set jawOpen=1 (repeatable)");
  flags.AddString("size", &options.size, "WxH", "window size in pixels (default 1280x720)");
  flags.AddInt(
      "frames", &options.frames, "N",
      "render N frames, then exit (0: until closed); without --server on a fixed 1/fps clock");
  flags.AddString("screenshot", &options.screenshot, "OUT.png",
                  "write the last of --frames N frames as PNG");
  flags.AddString("morph", &options.morph, "gpu|cpu",
                  "where morph targets are blended (default gpu)");
  flags.AddBool("eyes", &options.eyes,
                "procedural blinks and saccades (the headset does not see the eyes)");
  flags.AddInt("seed", &options.seed, "N",
               "seed of the procedural eyes (avatar i uses N+i; default 1)");
  flags.AddString("head", &options.head, "YAW,PITCH,ROLL",
                  "pin the head pose, degrees (yaw + = turn left)");
  flags.AddString("camera", &options.camera, "YAW,PITCH", "initial orbit angles, degrees");
  flags.AddStringList("label", &options.labels, "TEXT",
                      "labels of the avatars without --server (default: file names)");
  flags.AddDouble("fps", &options.fps, "RATE",
                  "frames per second: the fixed clock of --frames without --server, else the pace "
                  "(default 60)");
  flags.AddDouble("start", &options.start, "SECONDS",
                  "playback time of the first frame (default 0)");
  flags.AddInt("msaa", &options.msaa, "N",
               "multisample anti-aliasing samples (default 4, 0 = off)");
  flags.AddBool("no-loop", &options.no_loop, "hold the last CSV row instead of looping");
  flags.AddBool("hidden", &options.hidden,
                "do not show the window (still needs a display, e.g. Xvfb)");
  flags.AddString("log-level", &options.log_level, "LEVEL",
                  "debug, info, warning, error or off (default info)");
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  facecast::LogLevel level;
  if (!facecast::ParseLogLevel(options.log_level, &level)) {
    std::fprintf(stderr,
                 "facecast-viewer: --log-level: expected debug, info, warning, error or off\n");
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
