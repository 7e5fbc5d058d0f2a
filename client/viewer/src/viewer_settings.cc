#include "facecast/viewer/viewer_settings.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <glm/gtc/quaternion.hpp>
#include <sstream>

#include "facecast/shared/channels.h"

namespace facecast::viewer {
namespace {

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

Status ParseNumbers(const std::string& flag, const std::string& text, int wanted, float* out) {
  std::stringstream stream(text);
  std::string part;
  int count = 0;
  const std::string expected = flag + ": expected " + std::to_string(wanted) +
                               " comma-separated numbers (degrees), got '" + text + "'";
  while (std::getline(stream, part, ',')) {
    char* end = nullptr;
    const float value = std::strtof(part.c_str(), &end);
    if (part.empty() || *end != '\0' || !std::isfinite(value) || count >= wanted) {
      return Status::Error(expected);
    }
    out[count++] = value;
  }
  if (count != wanted) return Status::Error(expected);
  return Status::Ok();
}

// --set name=value (repeatable): pins channels.
Status ParseSets(const std::vector<std::string>& sets, std::vector<std::pair<int, float>>* pins) {
  for (const std::string& set : sets) {
    const auto eq = set.find('=');
    if (eq == std::string::npos)
      return Status::Error("--set: expected name=value, got '" + set + "'");
    const std::string name = set.substr(0, eq);
    const std::optional<int> channel = FindChannel(name);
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

}  // namespace

HeadPose PoseFromDegrees(const float yaw_pitch_roll[3]) {
  const glm::quat q = glm::angleAxis(glm::radians(yaw_pitch_roll[0]), glm::vec3(0, 1, 0)) *
                      glm::angleAxis(glm::radians(yaw_pitch_roll[1]), glm::vec3(1, 0, 0)) *
                      glm::angleAxis(glm::radians(yaw_pitch_roll[2]), glm::vec3(0, 0, -1));
  HeadPose pose;
  pose.rotation_wxyz = {q.w, q.x, q.y, q.z};
  return pose;
}

Result<ViewerSettings> ResolveViewerSettings(const ViewerOptions& options,
                                             const std::vector<std::string>& default_avatars,
                                             const std::string& default_dir) {
  ViewerSettings settings;
  settings.options = options;
  if (Status s = ParseSize(options.size, &settings.width, &settings.height); !s.ok()) return s;
  if (Status s = ParseSets(options.sets, &settings.pins); !s.ok()) return s;
  if (options.morph != "gpu" && options.morph != "cpu")
    return Status::Error("--morph: expected gpu or cpu, got '" + options.morph + "'");
  settings.cpu_morph = options.morph == "cpu";
  if (options.frames < 0) return Status::Error("--frames: expected N >= 0");
  if (!(options.fps > 0.0 && options.fps <= 1000.0))
    return Status::Error("--fps: expected a rate in (0, 1000]");
  if (options.msaa < 0 || options.msaa > 16) return Status::Error("--msaa: expected 0..16");
  if (!options.head.empty()) {
    float ypr[3];
    if (Status s = ParseNumbers("--head", options.head, 3, ypr); !s.ok()) return s;
    settings.pinned_head = PoseFromDegrees(ypr);
  }
  if (!options.camera.empty()) {
    float angles[2];
    if (Status s = ParseNumbers("--camera", options.camera, 2, angles); !s.ok()) return s;
    settings.camera_yaw_deg = angles[0];
    settings.camera_pitch_deg = angles[1];
  }
  // A screenshot without --frames is of the first frame.
  if (!options.screenshot.empty() && options.frames == 0) settings.options.frames = 1;
  settings.frames_given = settings.options.frames > 0;
  settings.live = !options.server.empty() || !options.token_url.empty();
  settings.avatar_paths = options.avatars.empty() ? default_avatars : options.avatars;
  if (!options.contact_sheet.empty()) {
    // One avatar, square tiles: the window is one tile.
    if (settings.live || !options.play.empty() || !options.screenshot.empty())
      return Status::Error(
          "--contact-sheet renders one avatar at each channel by itself: it does not go with "
          "--server, --token-url, --play or --screenshot");
    if (options.avatars.size() > 1)
      return Status::Error("--contact-sheet: give at most one --avatar (default: the first of " +
                           default_dir + ")");
    if (options.tile < 32 || options.tile > 1024)
      return Status::Error("--tile: expected 32..1024 pixels, got " + std::to_string(options.tile));
    if (settings.avatar_paths.size() > 1) settings.avatar_paths.resize(1);
    settings.width = settings.height = static_cast<int>(options.tile);
  }
  if (settings.avatar_paths.empty()) {
    return Status::Error("no avatars: give --avatar FILE.glb (the default ones in " + default_dir +
                         " are not there)");
  }
  return settings;
}

}  // namespace facecast::viewer
