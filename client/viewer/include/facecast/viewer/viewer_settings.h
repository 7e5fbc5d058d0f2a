// facecast-viewer's command line, checked and resolved before anything is loaded or opened
// (GPU-free, so every refusal is tested without a display). The flags: client/viewer/README.md.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "facecast/shared/frame.h"
#include "facecast/shared/status.h"

namespace facecast::viewer {

// The flags as given.
struct ViewerOptions {
  std::string server;
  std::string token;
  std::string token_url;  // Instead of --server/--token: a token service (role subscribe).
  std::int64_t participant = 0;
  double token_wait = 10.0;  // With token_url: how long the first fetch keeps asking.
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
  bool stats =
      false;  // Per participant: latency, buffer, loss, confidence, health (and on stderr).
  std::string contact_sheet;  // OUT.png: the avatar neutral and at each channel, then exit.
  std::int64_t tile = 200;    // Contact sheet tile size in pixels.
};

// What they mean.
struct ViewerSettings {
  ViewerOptions options;
  int width = 0, height = 0;
  std::vector<std::pair<int, float>> pins;  // (channel, value) from --set.
  bool cpu_morph = false;
  std::optional<HeadPose> pinned_head;  // From --head.
  float camera_yaw_deg = 0.0f, camera_pitch_deg = 0.0f;
  bool live = false;          // --server or --token-url given.
  bool frames_given = false;  // --frames N (or --screenshot): a fixed number of frames, then exit.
  std::vector<std::string> avatar_paths;
};

// Every flag checked, with an error that names the flag and what it expects. `default_avatars`:
// the avatars to show when --avatar is absent (none found: an error naming `default_dir`).
Result<ViewerSettings> ResolveViewerSettings(const ViewerOptions& options,
                                             const std::vector<std::string>& default_avatars,
                                             const std::string& default_dir);

// --head YAW,PITCH,ROLL in degrees: yaw about +y (+ turns left), then pitch about +x, roll about
// -z.
HeadPose PoseFromDegrees(const float yaw_pitch_roll[3]);

}  // namespace facecast::viewer
