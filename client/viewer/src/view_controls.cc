#include "facecast/viewer/view_controls.h"

#include <algorithm>

namespace facecast::viewer {

void ViewControls::Apply(const InputEvents& input, int viewport_height) {
  for (int i = 0; i < input.key_count; ++i) {
    switch (input.keys[static_cast<std::size_t>(i)]) {
      case ViewKey::kQuit:
        quit = true;
        break;
      case ViewKey::kResetCamera:
        camera = initial;
        camera_moved = false;
        break;
      case ViewKey::kToggleEyes:
        eyes = !eyes;
        break;
      case ViewKey::kTogglePause:
        paused = !paused;
        break;
      case ViewKey::kToggleMorph:
        cpu_morph = !cpu_morph;
        break;
    }
  }
  if (input.rotate_dx != 0.0f || input.rotate_dy != 0.0f) {
    camera.Rotate(input.rotate_dx, input.rotate_dy);
    camera_moved = true;
  }
  if (input.pan_dx != 0.0f || input.pan_dy != 0.0f) {
    camera.Pan(input.pan_dx, input.pan_dy, viewport_height);
    camera_moved = true;
  }
  if (input.zoom_steps != 0.0f) {
    camera.Zoom(input.zoom_steps);
    camera_moved = true;
  }
}

void ViewControls::Reframe(int count, float aspect, float yaw_deg, float pitch_deg) {
  if (camera_moved) return;
  camera.Frame(std::max(count, 1), aspect);
  camera.yaw_deg = yaw_deg;
  camera.pitch_deg = pitch_deg;
  initial = camera;
}

}  // namespace facecast::viewer
