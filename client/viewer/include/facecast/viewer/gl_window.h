// A GLFW window with a current OpenGL 3.3 core context. Headless runs use it under Xvfb (Mesa's
// llvmpipe renders in software). One window per process at a time is what the viewer needs.
#pragma once

#include <memory>
#include <string>

#include "facecast/shared/status.h"
#include "facecast/viewer/view_controls.h"

struct GLFWwindow;

namespace facecast::viewer {

struct WindowOptions {
  int width = 1280;
  int height = 720;
  std::string title = "facecast-viewer";
  bool visible = true;
  int msaa_samples = 0;  // 0: none.
  bool vsync = false;
};

class GlWindow {
 public:
  // Error when there is no display ("is DISPLAY set? run under xvfb-run") or no GL 3.3 core.
  static Result<std::unique_ptr<GlWindow>> Create(const WindowOptions& options);
  ~GlWindow();
  GlWindow(const GlWindow&) = delete;
  GlWindow& operator=(const GlWindow&) = delete;

  GLFWwindow* handle() const { return window_; }
  // True once the user closed the window (or pressed Esc/Q, see ViewControls).
  bool ShouldClose() const;
  void SwapBuffers();
  // Processes the window system's events; mouse and keys collect into the pending InputEvents.
  void PollEvents();
  // What the user did since the last call (and clears it). Allocation-free.
  InputEvents TakeInput();
  void FramebufferSize(int* width, int* height) const;
  // GL_RENDERER / GL_VERSION, for logs and benchmark reports.
  std::string RendererName() const;

 private:
  explicit GlWindow(GLFWwindow* window) : window_(window) {}
  void InstallCallbacks();

  GLFWwindow* window_;
  InputEvents pending_;
  double last_x_ = 0.0, last_y_ = 0.0;
};

}  // namespace facecast::viewer
