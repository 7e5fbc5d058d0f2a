// facecast-viewer's application: loads the avatars, opens the session, and runs the frame loop
// (reconcile the roster, update weights and poses, render, screenshot). The GPU-free parts it
// stands on are ViewerSettings, ViewerScene, ViewControls and SessionSubscription, each tested
// alone.
#pragma once

#include <array>
#include <atomic>
#include <memory>
#include <optional>

#include "facecast/shared/status.h"
#include "facecast/viewer/coeff_playback.h"
#include "facecast/viewer/gl_window.h"
#include "facecast/viewer/renderer.h"
#include "facecast/viewer/session_subscription.h"
#include "facecast/viewer/view_controls.h"
#include "facecast/viewer/viewer_scene.h"
#include "facecast/viewer/viewer_settings.h"

namespace facecast::viewer {

class ViewerApp {
 public:
  // Everything that can fail on a file or the network before a window opens, so those errors come
  // first and fast: avatars, the mapping, the playback CSV, the session's token.
  // `engine`: the live session's timers and jitter buffer (--handshake-timeout-ms, --buffer-...).
  static Result<std::unique_ptr<ViewerApp>> Create(const ViewerSettings& settings,
                                                   const client::EngineOptions& engine);
  ~ViewerApp();

  // Opens the window and runs until it is closed, --frames are done, or `stop` is set (SIGINT,
  // SIGTERM). The process exit code: 0, or 1 with the reason logged -- also when a --frames run
  // of a live session never reached its server, or the token expired.
  int Run(const std::atomic<bool>& stop);

 private:
  explicit ViewerApp(ViewerSettings settings) : settings_(std::move(settings)) {}
  Status OpenWindow();
  // The session's roster into the scene; reframes the camera unless the user moved it.
  void FollowRoster(std::uint64_t now_us);
  void RenderFrame(double dt);
  // --stats: each participant's line, refreshed 4 times a second (and logged once a second).
  void UpdateStats(std::uint64_t now_us);
  Status Screenshot(int width, int height) const;
  // --contact-sheet: the first avatar neutral, then at each channel, one tile each, in one PNG.
  int RunContactSheet();

  ViewerSettings settings_;
  std::unique_ptr<ViewerScene> scene_;
  std::optional<CoeffPlayback> playback_;
  std::unique_ptr<SessionSubscription> session_;
  std::unique_ptr<ParticipantRoster> roster_;
  std::unique_ptr<GlWindow> window_;
  std::unique_ptr<Renderer> renderer_;
  std::vector<std::unique_ptr<GpuAvatar>> gpu_;  // Per kind.
  std::vector<MorphHandle> morphs_;              // Per shown avatar, this frame.
  ViewControls controls_;
  float initial_aspect_ = 1.0f;
  double clock_s_ = 0.0;
  ChannelWeights played_{};
  // Per roster entry (grows when someone joins): the frame shown now, for --stats.
  struct ShownFrame {
    bool have = false;
    Frame frame;
    client::SampleState state = client::SampleState::kNeutral;
    std::array<char, 160> stats_text{};
  };
  std::vector<ShownFrame> shown_frames_;
  std::uint64_t next_stats_us_ = 0, next_stats_log_us_ = 0;
};

}  // namespace facecast::viewer
