#include "facecast/capture/face/openni2_source.h"

#include <cmath>
#include <filesystem>
#include <mutex>
#include <opencv2/imgproc.hpp>
#include <thread>

#include "facecast/shared/log.h"

#if FACECAST_HAVE_OPENNI2
#include <OpenNI.h>
#endif

namespace facecast::capture::face {

#if FACECAST_HAVE_OPENNI2

namespace {

// The PrimeSense Carmine 1.08's depth field of view, for devices (and recordings) that report
// none.
constexpr double kNominalHfovRad = 58.0 * M_PI / 180.0;
constexpr double kNominalVfovRad = 45.0 * M_PI / 180.0;

std::string Extended() {
  std::string text = openni::OpenNI::getExtendedError();
  while (!text.empty() && (text.back() == '\n' || text.back() == ' ')) text.pop_back();
  while (!text.empty() && (text.front() == '\t' || text.front() == ' ')) text.erase(0, 1);
  return text.empty() ? "no details from OpenNI2" : text;
}

Status InitialiseOnce() {
  static std::once_flag once;
  static openni::Status status = openni::STATUS_OK;
  static std::string error;
  std::call_once(once, [] {
    status = openni::OpenNI::initialize();
    if (status != openni::STATUS_OK) error = Extended();
  });
  if (status != openni::STATUS_OK) {
    return Status::Error("OpenNI2: initialisation failed: " + error);
  }
  return Status::Ok();
}

const char* PixelFormatName(openni::PixelFormat format) {
  switch (format) {
    case openni::PIXEL_FORMAT_DEPTH_1_MM:
      return "DEPTH_1_MM";
    case openni::PIXEL_FORMAT_DEPTH_100_UM:
      return "DEPTH_100_UM";
    case openni::PIXEL_FORMAT_SHIFT_9_2:
      return "SHIFT_9_2";
    case openni::PIXEL_FORMAT_SHIFT_9_3:
      return "SHIFT_9_3";
    case openni::PIXEL_FORMAT_RGB888:
      return "RGB888";
    case openni::PIXEL_FORMAT_YUV422:
      return "YUV422";
    case openni::PIXEL_FORMAT_GRAY8:
      return "GRAY8";
    case openni::PIXEL_FORMAT_GRAY16:
      return "GRAY16";
    case openni::PIXEL_FORMAT_JPEG:
      return "JPEG";
    case openni::PIXEL_FORMAT_YUYV:
      return "YUYV";
  }
  return "unknown";
}

// Picks the asked mode among the sensor's, in `format`; false when the sensor has none.
bool FindMode(const openni::SensorInfo& sensor, openni::PixelFormat format,
              const OpenNi2Options& options, openni::VideoMode* mode) {
  const auto& modes = sensor.getSupportedVideoModes();
  for (int i = 0; i < modes.getSize(); ++i) {
    if (modes[i].getPixelFormat() == format && modes[i].getResolutionX() == options.width &&
        modes[i].getResolutionY() == options.height && modes[i].getFps() == options.fps) {
      *mode = modes[i];
      return true;
    }
  }
  return false;
}

}  // namespace

struct OpenNi2Source::Impl {
  openni::Device device;
  openni::VideoStream depth;
  openni::VideoStream color;
  openni::VideoFrameRef depth_frame;
  openni::VideoFrameRef color_frame;
  cv::Mat rgb_resized;  // Colour at depth's size, when the two differ.

  // OpenNI2's Dummy driver (vendor "Table Tennis") returns from stop() without joining the
  // thread that draws its frames, which then touches the destroyed stream: give it a few of its
  // 33 ms frame periods to notice first (generously: on a loaded machine 150 ms was not enough).
  bool stop_is_lazy = false;

  ~Impl() {
    depth.stop();
    color.stop();
    if (stop_is_lazy) std::this_thread::sleep_for(std::chrono::milliseconds(600));
    depth.destroy();
    color.destroy();
    device.close();
  }
};

OpenNi2Source::OpenNi2Source(std::unique_ptr<Impl> impl, const OpenNi2Options& options)
    : impl_(std::move(impl)), options_(options) {}
OpenNi2Source::~OpenNi2Source() = default;

Result<std::unique_ptr<OpenNi2Source>> OpenNi2Source::Open(const OpenNi2Options& options) {
  FACECAST_RETURN_IF_ERROR(InitialiseOnce());
  auto impl = std::make_unique<Impl>();
  const std::string shown = options.uri.empty() ? "the first device" : "'" + options.uri + "'";
  if (options.uri.empty()) {
    openni::Array<openni::DeviceInfo> devices;
    openni::OpenNI::enumerateDevices(&devices);
    if (devices.getSize() == 0) {
      return Status::Error(
          "OpenNI2: no RGB-D device found (PrimeSense Carmine and Asus Xtion need Debian's PS1080 "
          "driver, an Orbbec Astra needs Orbbec's OpenNI2 driver in OpenNI2/Drivers): is it "
          "plugged in, does `lsusb` list it, may you open it (udev rules, the 'video' or 'plugdev' "
          "group)? Without a camera use --rgbd sequence:DIR or --rgbd synthetic");
    }
  }
  if (options.uri.size() > 4 && options.uri.substr(options.uri.size() - 4) == ".oni" &&
      !std::filesystem::exists(options.uri)) {
    return Status::Error("OpenNI2: no such recording: " + options.uri);
  }
  if (impl->device.open(options.uri.empty() ? openni::ANY_DEVICE : options.uri.c_str()) !=
      openni::STATUS_OK) {
    return Status::Error("OpenNI2: cannot open " + shown + ": " + Extended());
  }
  OpenNi2DeviceInfo info;
  const openni::DeviceInfo& device_info = impl->device.getDeviceInfo();
  info.uri = device_info.getUri() != nullptr ? device_info.getUri() : options.uri;
  info.vendor = device_info.getVendor() != nullptr ? device_info.getVendor() : "";
  info.name = device_info.getName() != nullptr ? device_info.getName() : "";
  info.playback = impl->device.isFile();
  impl->stop_is_lazy = info.vendor == "Table Tennis";

  if (impl->depth.create(impl->device, openni::SENSOR_DEPTH) != openni::STATUS_OK) {
    return Status::Error("OpenNI2: " + shown + " has no depth stream: " + Extended());
  }
  if (impl->color.create(impl->device, openni::SENSOR_COLOR) != openni::STATUS_OK) {
    return Status::Error("OpenNI2: " + shown +
                         " has no colour stream (the tracker needs both; an IR-only device will "
                         "not do): " +
                         Extended());
  }
  if (!info.playback) {
    openni::VideoMode mode;
    if (FindMode(impl->depth.getSensorInfo(), openni::PIXEL_FORMAT_DEPTH_1_MM, options, &mode)) {
      impl->depth.setVideoMode(mode);
    }
    if (FindMode(impl->color.getSensorInfo(), openni::PIXEL_FORMAT_RGB888, options, &mode)) {
      impl->color.setVideoMode(mode);
    }
    // The images are the camera's view, not a mirror's: the tracker's left is the wearer's left.
    impl->depth.setMirroringEnabled(false);
    impl->color.setMirroringEnabled(false);
    if (impl->device.isImageRegistrationModeSupported(openni::IMAGE_REGISTRATION_DEPTH_TO_COLOR) &&
        impl->device.setImageRegistrationMode(openni::IMAGE_REGISTRATION_DEPTH_TO_COLOR) ==
            openni::STATUS_OK) {
      info.registered = true;
    }
    impl->device.setDepthColorSyncEnabled(true);
  } else {
    info.registered =
        impl->device.getImageRegistrationMode() == openni::IMAGE_REGISTRATION_DEPTH_TO_COLOR;
    openni::PlaybackControl* playback = impl->device.getPlaybackControl();
    if (playback != nullptr) {
      playback->setRepeatEnabled(false);
      info.recorded_frames = playback->getNumberOfFrames(impl->depth);
    }
  }
  if (!info.registered) {
    FACECAST_LOG_WARNING(
        "OpenNI2: %s does not register depth to colour (its driver cannot): colour and depth "
        "are offset by the sensors' baseline",
        shown.c_str());
  }

  const openni::VideoMode depth_mode = impl->depth.getVideoMode();
  const openni::VideoMode color_mode = impl->color.getVideoMode();
  CameraIntrinsics k;
  if (depth_mode.getPixelFormat() == openni::PIXEL_FORMAT_DEPTH_1_MM) {
    k.depth_unit_m = 0.001;
  } else if (depth_mode.getPixelFormat() == openni::PIXEL_FORMAT_DEPTH_100_UM) {
    k.depth_unit_m = 0.0001;
  } else {
    return Status::Error(std::string("OpenNI2: ") + shown + "'s depth format is " +
                         PixelFormatName(depth_mode.getPixelFormat()) +
                         "; expected DEPTH_1_MM or DEPTH_100_UM");
  }
  if (color_mode.getPixelFormat() != openni::PIXEL_FORMAT_RGB888) {
    return Status::Error(std::string("OpenNI2: ") + shown + "'s colour format is " +
                         PixelFormatName(color_mode.getPixelFormat()) + "; expected RGB888");
  }
  // Frames come out at depth's size; registered depth has the colour camera's optics.
  k.width = depth_mode.getResolutionX();
  k.height = depth_mode.getResolutionY();
  double hfov = info.registered ? impl->color.getHorizontalFieldOfView()
                                : impl->depth.getHorizontalFieldOfView();
  double vfov =
      info.registered ? impl->color.getVerticalFieldOfView() : impl->depth.getVerticalFieldOfView();
  if (!(hfov > 0.1 && hfov < 3.0 && vfov > 0.1 && vfov < 3.0)) {
    FACECAST_LOG_WARNING(
        "OpenNI2: %s reports no field of view; assuming a PrimeSense Carmine's "
        "58 x 45 degrees",
        shown.c_str());
    hfov = kNominalHfovRad;
    vfov = kNominalVfovRad;
    info.assumed_fov = true;
  }
  k.fx = 0.5 * k.width / std::tan(0.5 * hfov);
  k.fy = 0.5 * k.height / std::tan(0.5 * vfov);
  k.cx = (k.width - 1) / 2.0;
  k.cy = (k.height - 1) / 2.0;
  std::string why;
  if (!k.IsValid(&why)) {
    return Status::Error("OpenNI2: " + shown + " gives unusable intrinsics: " + why);
  }
  if (impl->depth.start() != openni::STATUS_OK || impl->color.start() != openni::STATUS_OK) {
    return Status::Error("OpenNI2: cannot start " + shown + "'s streams: " + Extended());
  }
  FACECAST_LOG_INFO("OpenNI2: %s (%s %s%s): depth %dx%d@%d, colour %dx%d@%d, %s", info.uri.c_str(),
                    info.vendor.c_str(), info.name.c_str(), info.playback ? ", a recording" : "",
                    depth_mode.getResolutionX(), depth_mode.getResolutionY(), depth_mode.getFps(),
                    color_mode.getResolutionX(), color_mode.getResolutionY(), color_mode.getFps(),
                    info.registered ? "registered" : "not registered");
  auto source = std::unique_ptr<OpenNi2Source>(new OpenNi2Source(std::move(impl), options));
  source->info_ = info;
  source->intrinsics_ = k;
  return source;
}

Status OpenNi2Source::Next(RgbdFrame* frame, bool* end) {
  *end = false;
  if (info_.playback && info_.recorded_frames >= 0 && frames_read_ >= info_.recorded_frames) {
    *end = true;
    return Status::Ok();
  }
  const int timeout_ms = static_cast<int>(options_.frame_timeout.count());
  const auto wait = [&](openni::VideoStream* stream, const char* what) -> Status {
    int ready = -1;
    if (openni::OpenNI::waitForAnyStream(&stream, 1, &ready, timeout_ms) != openni::STATUS_OK) {
      return Status::Error(std::string("OpenNI2: no ") + what + " frame from " + info_.uri +
                           " within " + std::to_string(timeout_ms) + " ms " +
                           (info_.playback
                                ? "(a recording this OpenNI2 cannot play back?)"
                                : "(unplugged, or a USB port that cannot carry the stream?)"));
    }
    return Status::Ok();
  };
  FACECAST_RETURN_IF_ERROR(wait(&impl_->depth, "depth"));
  if (impl_->depth.readFrame(&impl_->depth_frame) != openni::STATUS_OK) {
    return Status::Error("OpenNI2: reading a depth frame failed: " + Extended());
  }
  FACECAST_RETURN_IF_ERROR(wait(&impl_->color, "colour"));
  if (impl_->color.readFrame(&impl_->color_frame) != openni::STATUS_OK) {
    return Status::Error("OpenNI2: reading a colour frame failed: " + Extended());
  }
  const openni::VideoFrameRef& d = impl_->depth_frame;
  const openni::VideoFrameRef& c = impl_->color_frame;
  if (d.getWidth() != intrinsics_.width || d.getHeight() != intrinsics_.height) {
    return Status::Error("OpenNI2: a " + std::to_string(d.getWidth()) + "x" +
                         std::to_string(d.getHeight()) + " depth frame from a " +
                         std::to_string(intrinsics_.width) + "x" +
                         std::to_string(intrinsics_.height) + " stream");
  }
  // Wrap the driver's buffers (no copy), then copy into the caller's frame, whose buffers are
  // reused from frame to frame at a fixed size.
  const cv::Mat depth(d.getHeight(), d.getWidth(), CV_16UC1, const_cast<void*>(d.getData()),
                      static_cast<std::size_t>(d.getStrideInBytes()));
  const cv::Mat rgb(c.getHeight(), c.getWidth(), CV_8UC3, const_cast<void*>(c.getData()),
                    static_cast<std::size_t>(c.getStrideInBytes()));
  depth.copyTo(frame->depth);
  if (rgb.cols == depth.cols && rgb.rows == depth.rows) {
    cv::cvtColor(rgb, frame->color, cv::COLOR_RGB2BGR);
  } else {
    cv::resize(rgb, impl_->rgb_resized, depth.size(), 0, 0, cv::INTER_AREA);
    cv::cvtColor(impl_->rgb_resized, frame->color, cv::COLOR_RGB2BGR);
  }
  frame->time_s = static_cast<double>(d.getTimestamp()) * 1e-6;
  ++frames_read_;
  return Status::Ok();
}

bool HaveOpenNi2() { return true; }

#else  // !FACECAST_HAVE_OPENNI2

struct OpenNi2Source::Impl {};
OpenNi2Source::OpenNi2Source(std::unique_ptr<Impl> impl, const OpenNi2Options& options)
    : impl_(std::move(impl)), options_(options) {}
OpenNi2Source::~OpenNi2Source() = default;
Result<std::unique_ptr<OpenNi2Source>> OpenNi2Source::Open(const OpenNi2Options&) {
  return Status::Error(
      "OpenNI2: this build has no OpenNI2 (libopenni2-dev was not found when it was configured: "
      "run deploy/install-deps.sh and configure again)");
}
Status OpenNi2Source::Next(RgbdFrame*, bool* end) {
  *end = true;
  return Status::Error("OpenNI2: this build has no OpenNI2");
}
bool HaveOpenNi2() { return false; }

#endif

Result<std::unique_ptr<RgbdSource>> OpenOpenNi2Source(const std::string& uri) {
  OpenNi2Options options;
  options.uri = uri;
  auto source = OpenNi2Source::Open(options);
  if (!source.ok()) return source.status();
  return std::unique_ptr<RgbdSource>(std::move(source).value());
}

}  // namespace facecast::capture::face
