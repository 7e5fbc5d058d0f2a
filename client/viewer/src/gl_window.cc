#include "facecast/viewer/gl_window.h"

#include <GL/glcorearb.h>
#include <GLFW/glfw3.h>

#include "facecast/shared/log.h"

namespace facecast::viewer {
namespace {

std::string last_glfw_error;

void OnGlfwError(int code, const char* description) {
  last_glfw_error = description ? description : "";
  FACECAST_LOG_DEBUG("GLFW error %d: %s", code, last_glfw_error.c_str());
}

}  // namespace

Result<std::unique_ptr<GlWindow>> GlWindow::Create(const WindowOptions& options) {
  if (options.width <= 0 || options.height <= 0 || options.width > 16384 ||
      options.height > 16384) {
    return Status::Error("window size " + std::to_string(options.width) + "x" +
                         std::to_string(options.height) + " is out of range (1..16384)");
  }
  glfwSetErrorCallback(OnGlfwError);
  if (!glfwInit()) {
    return Status::Error(
        "cannot open a window: " + last_glfw_error +
        " (is DISPLAY set? for a headless run use xvfb-run -a facecast-viewer ...)");
  }
  glfwDefaultWindowHints();
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
  glfwWindowHint(GLFW_VISIBLE, options.visible ? GLFW_TRUE : GLFW_FALSE);
  glfwWindowHint(GLFW_SAMPLES, options.msaa_samples);
  GLFWwindow* window =
      glfwCreateWindow(options.width, options.height, options.title.c_str(), nullptr, nullptr);
  if (!window) {
    glfwTerminate();
    return Status::Error("cannot create an OpenGL 3.3 core window: " + last_glfw_error);
  }
  glfwMakeContextCurrent(window);
  glfwSwapInterval(options.vsync ? 1 : 0);
  auto created = std::unique_ptr<GlWindow>(new GlWindow(window));
  created->InstallCallbacks();
  return created;
}

void GlWindow::InstallCallbacks() {
  glfwSetWindowUserPointer(window_, this);
  glfwSetKeyCallback(window_, [](GLFWwindow* w, int key, int, int action, int) {
    if (action != GLFW_PRESS) return;
    auto* self = static_cast<GlWindow*>(glfwGetWindowUserPointer(w));
    switch (key) {
      case GLFW_KEY_ESCAPE:
      case GLFW_KEY_Q:
        glfwSetWindowShouldClose(w, GLFW_TRUE);
        self->pending_.AddKey(ViewKey::kQuit);
        break;
      case GLFW_KEY_R:
        self->pending_.AddKey(ViewKey::kResetCamera);
        break;
      case GLFW_KEY_E:
        self->pending_.AddKey(ViewKey::kToggleEyes);
        break;
      case GLFW_KEY_SPACE:
        self->pending_.AddKey(ViewKey::kTogglePause);
        break;
      case GLFW_KEY_M:
        self->pending_.AddKey(ViewKey::kToggleMorph);
        break;
      default:
        break;
    }
  });
  glfwSetCursorPosCallback(window_, [](GLFWwindow* w, double x, double y) {
    auto* self = static_cast<GlWindow*>(glfwGetWindowUserPointer(w));
    const auto dx = static_cast<float>(x - self->last_x_);
    const auto dy = static_cast<float>(y - self->last_y_);
    self->last_x_ = x;
    self->last_y_ = y;
    if (glfwGetMouseButton(w, GLFW_MOUSE_BUTTON_LEFT) == GLFW_PRESS) {
      self->pending_.rotate_dx += dx;
      self->pending_.rotate_dy += dy;
    }
    if (glfwGetMouseButton(w, GLFW_MOUSE_BUTTON_RIGHT) == GLFW_PRESS ||
        glfwGetMouseButton(w, GLFW_MOUSE_BUTTON_MIDDLE) == GLFW_PRESS) {
      self->pending_.pan_dx += dx;
      self->pending_.pan_dy += dy;
    }
  });
  glfwSetScrollCallback(window_, [](GLFWwindow* w, double, double dy) {
    auto* self = static_cast<GlWindow*>(glfwGetWindowUserPointer(w));
    self->pending_.zoom_steps += static_cast<float>(dy);
  });
}

InputEvents GlWindow::TakeInput() {
  InputEvents taken = pending_;
  pending_ = InputEvents{};
  return taken;
}

GlWindow::~GlWindow() {
  glfwDestroyWindow(window_);
  glfwTerminate();
}

bool GlWindow::ShouldClose() const { return glfwWindowShouldClose(window_) != 0; }
void GlWindow::SwapBuffers() { glfwSwapBuffers(window_); }
void GlWindow::PollEvents() { glfwPollEvents(); }
void GlWindow::FramebufferSize(int* width, int* height) const {
  glfwGetFramebufferSize(window_, width, height);
}

std::string GlWindow::RendererName() const {
  const auto* renderer = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
  const auto* version = reinterpret_cast<const char*>(glGetString(GL_VERSION));
  return std::string(renderer ? renderer : "?") + " / OpenGL " + (version ? version : "?");
}

}  // namespace facecast::viewer
