#include "viewer_app.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>

#include "facecast/shared/log.h"
#include "facecast/viewer/scene_layout.h"
#include "facecast/viewer/screenshot.h"

namespace facecast::viewer {

Result<std::unique_ptr<ViewerApp>> ViewerApp::Create(const ViewerSettings& settings,
                                                     const client::EngineOptions& engine) {
  auto app = std::unique_ptr<ViewerApp>(new ViewerApp(settings));
  std::optional<MappingSpec> spec;
  if (!settings.options.map.empty()) {
    Result<MappingSpec> loaded = LoadMappingSpec(settings.options.map);
    if (!loaded.ok()) return loaded.status();
    spec = std::move(loaded).value();
  }
  std::vector<AvatarKind> kinds(settings.avatar_paths.size());
  for (std::size_t i = 0; i < kinds.size(); ++i) {
    kinds[i].path = settings.avatar_paths[i];
    Result<AvatarAsset> asset = LoadAvatarAsset(kinds[i].path);
    if (!asset.ok()) return asset.status();
    kinds[i].asset = std::make_unique<AvatarAsset>(std::move(asset).value());
    kinds[i].map =
        std::make_unique<RetargetMap>(RetargetMap::Build(*kinds[i].asset, spec ? &*spec : nullptr));
    FACECAST_LOG_INFO("%s", kinds[i].map->report().ToString(*kinds[i].asset).c_str());
    // The glTF load report: every extension the file lists, used, approximated or ignored.
    std::string report = kinds[i].asset->LoadReport();
    if (!report.empty() && report.back() == '\n') report.pop_back();
    FACECAST_LOG_INFO("%s: glTF extensions:\n%s", kinds[i].path.c_str(), report.c_str());
  }
  const int kind_count = static_cast<int>(kinds.size());
  app->scene_ = std::make_unique<ViewerScene>(std::move(kinds),
                                              static_cast<std::uint32_t>(settings.options.seed));
  if (!settings.options.play.empty()) {
    Result<CoeffPlayback> loaded = CoeffPlayback::Load(settings.options.play);
    if (!loaded.ok()) return loaded.status();
    app->playback_ = std::move(loaded).value();
    FACECAST_LOG_INFO("%s: %zu rows, %.2f s", settings.options.play.c_str(),
                      app->playback_->row_count(), app->playback_->duration());
  }
  if (settings.live) {
    SessionSubscriptionOptions session;
    session.server = settings.options.server;
    session.token_path = settings.options.token;
    session.engine = engine;
    session.token_url = settings.options.token_url;
    session.participant = static_cast<std::uint32_t>(settings.options.participant);
    session.token_wait_s = settings.options.token_wait;
    Result<std::unique_ptr<SessionSubscription>> opened = SessionSubscription::Open(session);
    if (!opened.ok()) return opened.status();
    app->session_ = std::move(opened).value();
    app->roster_ = std::make_unique<ParticipantRoster>(kind_count);
  } else {
    app->scene_->ShowEveryKind(settings.options.labels);
  }
  return app;
}

ViewerApp::~ViewerApp() {
  // GPU objects go before the renderer, and the renderer before the context.
  gpu_.clear();
  renderer_.reset();
  window_.reset();
}

Status ViewerApp::OpenWindow() {
  WindowOptions options;
  options.width = settings_.width;
  options.height = settings_.height;
  options.msaa_samples = static_cast<int>(settings_.options.msaa);
  options.visible = !settings_.options.hidden;
  Result<std::unique_ptr<GlWindow>> window = GlWindow::Create(options);
  if (!window.ok()) return window.status();
  window_ = std::move(window).value();
  FACECAST_LOG_INFO("OpenGL: %s", window_->RendererName().c_str());
  Result<std::unique_ptr<Renderer>> renderer = Renderer::Create();
  if (!renderer.ok()) return renderer.status();
  renderer_ = std::move(renderer).value();
  for (const AvatarKind& kind : scene_->kinds()) {
    Result<std::unique_ptr<GpuAvatar>> gpu = renderer_->Upload(*kind.asset);
    if (!gpu.ok()) return gpu.status();
    gpu_.push_back(std::move(gpu).value());
  }
  return Status::Ok();
}

void ViewerApp::FollowRoster(std::uint64_t now_us) {
  if (!session_) return;
  session_->Poll(now_us, roster_.get());
  if (scene_->SyncWithRoster(*roster_)) {
    next_stats_us_ = 0;  // The lines follow the new order at once.
    controls_.Reframe(static_cast<int>(scene_->shown().size()), initial_aspect_,
                      settings_.camera_yaw_deg, settings_.camera_pitch_deg);
  }
  const std::size_t count = roster_->entries().size();
  if (shown_frames_.size() < count) shown_frames_.resize(count);  // Only when someone joins.
  for (std::size_t i = 0; i < count; ++i) {
    auto& entry = roster_->entries()[i];
    ShownFrame& shown = shown_frames_[i];
    shown.have = session_->Sample(entry.participant_id, now_us, &shown.frame, &shown.state);
    if (shown.have) ParticipantRoster::Apply(shown.frame, &entry);
  }
  if (settings_.options.stats) UpdateStats(now_us);
}

void ViewerApp::UpdateStats(std::uint64_t now_us) {
  if (now_us < next_stats_us_) return;
  next_stats_us_ = now_us + 250'000;
  const bool log = now_us >= next_stats_log_us_;
  if (log) next_stats_log_us_ = now_us + 1'000'000;
  for (std::size_t i = 0; i < roster_->entries().size(); ++i) {
    const auto& entry = roster_->entries()[i];
    ParticipantStatsView view;
    client::MemberStats member;
    ShownFrame& shown = shown_frames_[i];
    view.have_frame =
        shown.have && session_->Stats(entry.participant_id, &member) && member.frames_received > 0;
    if (view.have_frame) {
      view.latency_ms =
          (static_cast<double>(now_us) - static_cast<double>(shown.frame.capture_time_us)) / 1000.0;
      view.buffer_ms = member.buffer_delay_ms;
      view.loss = member.loss;
      view.silent_s = static_cast<double>(now_us - member.last_arrival_us) / 1e6;
      view.confidence = shown.frame.confidence;
      view.flags = shown.frame.flags;
      view.state = shown.state;
    }
    FormatParticipantStats(view, shown.stats_text.data(), shown.stats_text.size());
    if (log) FACECAST_LOG_INFO("stats: %s: %s", entry.label.c_str(), shown.stats_text.data());
  }
}

void ViewerApp::RenderFrame(double dt) {
  const ViewerOptions& options = settings_.options;
  played_.fill(0.0f);
  if (playback_) playback_->Sample(clock_s_, !options.no_loop, &played_);
  SceneInputs inputs;
  inputs.played = &played_;
  inputs.roster = roster_.get();
  inputs.pins = settings_.pins;
  inputs.pinned_head = &settings_.pinned_head;
  inputs.eyes = controls_.eyes;
  inputs.eye_dt_s = controls_.paused ? 0.0 : dt;
  scene_->Compose(inputs);

  int fb_width = settings_.width, fb_height = settings_.height;
  window_->FramebufferSize(&fb_width, &fb_height);
  const float aspect = static_cast<float>(fb_width) / static_cast<float>(std::max(fb_height, 1));
  ViewParams view;
  view.view = controls_.camera.View();
  view.projection = controls_.camera.Projection(aspect);
  view.eye = controls_.camera.Eye();
  renderer_->BeginFrame(fb_width, fb_height, glm::vec3(0.11f, 0.12f, 0.14f));
  const MorphMode mode = controls_.cpu_morph ? MorphMode::kCpu : MorphMode::kGpu;
  const auto& shown = scene_->shown();
  const int count = static_cast<int>(shown.size());
  morphs_.resize(shown.size());  // Grows only when someone joins.
  // All morph passes first, then all draws: the GL switches render targets once per frame.
  for (std::size_t i = 0; i < shown.size(); ++i) {
    GpuAvatar& gpu = *gpu_[static_cast<std::size_t>(shown[i].kind)];
    morphs_[i] =
        mode == MorphMode::kGpu ? renderer_->PrepareMorph(gpu, *shown[i].state) : MorphHandle{};
  }
  for (std::size_t i = 0; i < shown.size(); ++i) {
    renderer_->Draw(*gpu_[static_cast<std::size_t>(shown[i].kind)], *shown[i].state, view, mode,
                    morphs_[i]);
  }
  const float label_scale = std::max(1.0f, static_cast<float>(fb_height) / 360.0f);
  const glm::vec4 label_colour(0.95f, 0.95f, 0.9f, 1.0f);
  for (int i = 0; i < count; ++i) {
    const glm::vec3 anchor = SlotCentre(i, count) + glm::vec3(0.0f, -0.68f, 0.0f);
    const glm::vec4 clip = view.projection * view.view * glm::vec4(anchor, 1.0f);
    if (clip.w <= 0.0f) continue;
    const glm::vec2 pixel((clip.x / clip.w * 0.5f + 0.5f) * static_cast<float>(fb_width),
                          (0.5f - clip.y / clip.w * 0.5f) * static_cast<float>(fb_height));
    renderer_->DrawLabel(shown[static_cast<std::size_t>(i)].label, pixel, label_scale,
                         label_colour);
    if (settings_.options.stats && static_cast<std::size_t>(i) < shown_frames_.size()) {
      // Under the label, smaller: why a face lags, stutters or fades.
      renderer_->DrawLabel(shown_frames_[static_cast<std::size_t>(i)].stats_text.data(),
                           pixel + glm::vec2(0.0f, 14.0f * label_scale),
                           std::max(1.0f, std::floor(0.75f * label_scale)),
                           glm::vec4(0.8f, 0.85f, 0.7f, 1.0f));
    }
  }
  if (session_ && count == 0) {
    // An unreachable server must not look like an empty session.
    const std::string& problem = session_->problem();
    renderer_->DrawLabel(
        problem.empty() ? std::string_view("waiting for participants...") : problem,
        glm::vec2(0.5f * static_cast<float>(fb_width), 0.5f * static_cast<float>(fb_height)),
        label_scale, label_colour);
  }
}

Status ViewerApp::Screenshot(int width, int height) const {
  const RgbImage image = ReadFramebuffer(width, height);
  if (Status st = WritePng(settings_.options.screenshot, image); !st.ok()) return st;
  FACECAST_LOG_INFO("wrote %s (%dx%d, %zu avatar(s))", settings_.options.screenshot.c_str(), width,
                    height, scene_->shown().size());
  return Status::Ok();
}

int ViewerApp::RunContactSheet() {
  constexpr int kColumns = 6;
  const int tiles = kChannelCount + 1;
  const int rows = (tiles + kColumns - 1) / kColumns;
  int tile = settings_.width, tile_height = settings_.height;
  window_->FramebufferSize(&tile, &tile_height);
  tile = std::min(tile, tile_height);
  const glm::vec3 clear(0.11f, 0.12f, 0.14f);
  RgbImage sheet;
  sheet.width = kColumns * tile;
  sheet.height = rows * tile;
  sheet.rgb.resize(static_cast<std::size_t>(sheet.width) * static_cast<std::size_t>(sheet.height) *
                   3);
  for (std::size_t i = 0; i < sheet.rgb.size(); i += 3) {
    sheet.rgb[i] = 28;
    sheet.rgb[i + 1] = 31;
    sheet.rgb[i + 2] = 36;
  }
  // The camera on the face (its bounds as placed in the slot), a little room under it for the name.
  const AvatarKind& kind = scene_->kinds()[0];
  const AvatarAsset& asset = *kind.asset;
  const float s = NormalisingScale(asset);
  const glm::vec3 extent = s * (asset.face_max - asset.face_min);
  OrbitCamera camera;
  camera.yaw_deg = settings_.camera_yaw_deg;
  camera.pitch_deg = settings_.camera_pitch_deg;
  camera.target = s * (0.5f * (asset.face_min + asset.face_max) - AssetCentre(asset)) -
                  glm::vec3(0.0f, 0.05f * extent.y, 0.0f);
  camera.distance =
      0.5f * 1.1f * std::max(extent.x, extent.y) / std::tan(glm::radians(camera.fov_y_deg) * 0.5f) +
      0.5f * extent.z;
  ViewParams view;
  view.view = camera.View();
  view.projection = camera.Projection(1.0f);
  view.eye = camera.Eye();
  const MorphMode mode = settings_.cpu_morph ? MorphMode::kCpu : MorphMode::kGpu;
  const float label_scale = std::max(1.0f, std::floor(static_cast<float>(tile) / 200.0f));
  for (int t = 0; t < tiles; ++t) {
    std::vector<std::pair<int, float>> pins = settings_.pins;
    if (t > 0) pins.emplace_back(t - 1, 1.0f);
    SceneInputs inputs;
    inputs.pins = pins;
    inputs.pinned_head = &settings_.pinned_head;
    scene_->Compose(inputs);
    const ShownAvatar& shown = scene_->shown()[0];
    GpuAvatar& gpu = *gpu_[static_cast<std::size_t>(shown.kind)];
    renderer_->BeginFrame(tile, tile, clear);
    const MorphHandle morph =
        mode == MorphMode::kGpu ? renderer_->PrepareMorph(gpu, *shown.state) : MorphHandle{};
    renderer_->Draw(gpu, *shown.state, view, mode, morph);
    const std::string_view name =
        t == 0 ? std::string_view("neutral") : kChannels[static_cast<std::size_t>(t - 1)].name;
    renderer_->DrawLabel(
        name,
        glm::vec2(0.5f * static_cast<float>(tile), static_cast<float>(tile) - 9.0f * label_scale),
        label_scale, glm::vec4(0.95f, 0.95f, 0.9f, 1.0f));
    const RgbImage image = ReadFramebuffer(tile, tile);
    const int x0 = (t % kColumns) * tile, y0 = (t / kColumns) * tile;
    for (int y = 0; y < tile; ++y) {
      std::copy_n(
          image.At(0, y), static_cast<std::size_t>(tile) * 3,
          &sheet.rgb[(static_cast<std::size_t>(y0 + y) * static_cast<std::size_t>(sheet.width) +
                      static_cast<std::size_t>(x0)) *
                     3]);
    }
    window_->SwapBuffers();
    window_->PollEvents();
    FACECAST_LOG_DEBUG("contact sheet: tile %d of %d (%.*s)", t + 1, tiles,
                       static_cast<int>(name.size()), name.data());
  }
  if (Status st = WritePng(settings_.options.contact_sheet, sheet); !st.ok()) {
    FACECAST_LOG_ERROR("%s", st.message().c_str());
    return 1;
  }
  FACECAST_LOG_INFO("wrote %s (%dx%d: %s neutral and at each of the %d channels, %d px tiles)",
                    settings_.options.contact_sheet.c_str(), sheet.width, sheet.height,
                    kind.path.c_str(), kChannelCount, tile);
  return 0;
}

int ViewerApp::Run(const std::atomic<bool>& stop) {
  if (Status s = OpenWindow(); !s.ok()) {
    FACECAST_LOG_ERROR("%s", s.message().c_str());
    return 1;
  }
  if (!settings_.options.contact_sheet.empty()) return RunContactSheet();
  const ViewerOptions& options = settings_.options;
  controls_.eyes = options.eyes;
  controls_.cpu_morph = settings_.cpu_morph;
  initial_aspect_ = static_cast<float>(settings_.width) / static_cast<float>(settings_.height);
  controls_.Reframe(static_cast<int>(scene_->shown().size()), initial_aspect_,
                    settings_.camera_yaw_deg, settings_.camera_pitch_deg);

  // Headless runs (--frames N) without a session use a fixed clock of 1/fps per frame, so that
  // screenshots repeat. Otherwise (a live session, or a window until it is closed) the wall clock,
  // paced at --fps: there is no vsync under Xvfb, and a late frame moves the schedule instead of
  // making the next ones burst.
  const bool fixed_clock = settings_.frames_given && !settings_.live;
  const double fixed_dt = 1.0 / options.fps;
  const auto start = std::chrono::steady_clock::now();
  const auto period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(1.0 / options.fps));
  auto next_frame = start;
  double previous_wall = 0.0;
  clock_s_ = options.start;
  for (std::int64_t frame = 0; !window_->ShouldClose() && !controls_.quit; ++frame) {
    if (stop.load()) {
      FACECAST_LOG_INFO("stopping on a signal");
      break;
    }
    if (settings_.frames_given && frame >= options.frames) break;
    if (!fixed_clock) {
      std::this_thread::sleep_until(next_frame);
      next_frame = std::max(next_frame, std::chrono::steady_clock::now()) + period;
    }
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double dt = fixed_clock ? (frame == 0 ? 0.0 : fixed_dt) : wall - previous_wall;
    previous_wall = wall;
    if (!controls_.paused) clock_s_ += dt;
    FollowRoster(client::Client::NowUs());
    RenderFrame(dt);
    if (settings_.frames_given && frame + 1 == options.frames && !options.screenshot.empty()) {
      int width = 0, height = 0;
      window_->FramebufferSize(&width, &height);
      if (Status st = Screenshot(width, height); !st.ok()) {
        FACECAST_LOG_ERROR("%s", st.message().c_str());
        return 1;
      }
    }
    window_->SwapBuffers();
    window_->PollEvents();
    int fb_width = 0, fb_height = 0;
    window_->FramebufferSize(&fb_width, &fb_height);
    controls_.Apply(window_->TakeInput(), fb_height);
  }
  // A run that was meant to show a session and could not is a failure, with the reason.
  if (session_ && (session_->fatal() || (settings_.frames_given && !session_->ever_connected()))) {
    FACECAST_LOG_ERROR("%s", session_->problem().empty()
                                 ? ("never connected to " + session_->server()).c_str()
                                 : session_->problem().c_str());
    return 1;
  }
  return 0;
}

}  // namespace facecast::viewer
