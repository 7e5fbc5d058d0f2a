// What the user's mouse and keys do to the view. Window-free and GPU-free: GlWindow turns GLFW's
// callbacks into InputEvents once per frame, and ViewControls applies them, so the mapping is
// tested without a display. Allocation-free.
#pragma once

#include <array>

#include "facecast/viewer/scene_layout.h"

namespace facecast::viewer {

enum class ViewKey : int { kQuit, kResetCamera, kToggleEyes, kTogglePause, kToggleMorph };

// Everything the user did since the last frame.
struct InputEvents {
  static constexpr int kMaxKeys = 16;  // More presses in one frame than this are dropped.
  std::array<ViewKey, kMaxKeys> keys{};
  int key_count = 0;
  float rotate_dx = 0.0f, rotate_dy = 0.0f;  // Pixels dragged with the left button.
  float pan_dx = 0.0f, pan_dy = 0.0f;        // Pixels dragged with the right or middle button.
  float zoom_steps = 0.0f;                   // Mouse-wheel steps, + towards the avatars.

  void AddKey(ViewKey key) {
    if (key_count < kMaxKeys) keys[static_cast<std::size_t>(key_count++)] = key;
  }
};

struct ViewControls {
  OrbitCamera camera;
  OrbitCamera initial;  // What R goes back to.
  bool eyes = false;
  bool paused = false;
  bool cpu_morph = false;
  bool quit = false;
  bool camera_moved = false;  // The user orbited, panned or zoomed: roster changes keep the view.

  // Esc/Q quit, R resets the camera, E toggles the procedural eyes, Space pauses, M switches
  // GPU/CPU morphing; left drag orbits, right/middle drag pans, the wheel zooms.
  void Apply(const InputEvents& input, int viewport_height);
  // Frames `count` avatars at `aspect` from the given angles, unless the user has moved the camera.
  void Reframe(int count, float aspect, float yaw_deg, float pitch_deg);
};

}  // namespace facecast::viewer
