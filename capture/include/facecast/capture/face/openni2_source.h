// Live RGB-D through OpenNI2 (libopenni2, not through OpenCV): PrimeSense Carmine, Asus Xtion
// (Debian's PS1080 driver) and other OpenNI2 devices whose driver is installed (Orbbec ships one
// for the Astra), and OpenNI2's own .oni recordings. Depth is registered to colour where the device
// can do it, so both images share the colour camera's viewpoint, as RgbdFrame requires.
// Details and what was tested without a device: capture/face/README.md, "OpenNI2 cameras".
//
// One thread owns a source. OpenNI2 itself is initialised once per process and never shut down.
#pragma once

#include <chrono>
#include <memory>
#include <string>

#include "facecast/capture/face/sequence.h"
#include "facecast/shared/status.h"

namespace facecast::capture::face {

struct OpenNi2Options {
  // "" = the first device OpenNI2 finds; a device URI (from `lsusb`-like listings, e.g.
  // "1d27/0601@2/5"); or the path of a .oni recording.
  std::string uri;
  // The video mode asked of a live device (both streams); a device without it keeps its default.
  int width = 640;
  int height = 480;
  int fps = 30;
  // How long Next() waits for a frame before it reports the device as stalled.
  std::chrono::milliseconds frame_timeout{2000};
};

struct OpenNi2DeviceInfo {
  std::string uri;
  std::string vendor;
  std::string name;
  bool playback = false;     // A .oni recording.
  int recorded_frames = -1;  // Depth frames in the recording; -1 live.
  bool registered = false;   // Depth registered to colour.
  bool assumed_fov =
      false;  // The device reported no field of view; nominal PrimeSense values used.
};

class OpenNi2Source final : public RgbdSource {
 public:
  // Fails with what to do: no device found, the URI or file does not open, a stream or format the
  // tracker cannot use, or a build without OpenNI2.
  static Result<std::unique_ptr<OpenNi2Source>> Open(const OpenNi2Options& options);
  ~OpenNi2Source() override;
  OpenNi2Source(const OpenNi2Source&) = delete;
  OpenNi2Source& operator=(const OpenNi2Source&) = delete;

  const CameraIntrinsics& intrinsics() const override { return intrinsics_; }
  // One depth frame and the newest colour frame. time_s is the device's depth timestamp
  // (seconds since the device started). A recording sets *end after its last frame; a live device
  // that sends nothing within frame_timeout is an error that says so.
  Status Next(RgbdFrame* frame, bool* end) override;
  const OpenNi2DeviceInfo& info() const { return info_; }

 private:
  struct Impl;
  OpenNi2Source(std::unique_ptr<Impl> impl, const OpenNi2Options& options);
  std::unique_ptr<Impl> impl_;
  OpenNi2Options options_;
  OpenNi2DeviceInfo info_;
  CameraIntrinsics intrinsics_;
  int frames_read_ = 0;
};

// `run --rgbd openni2[:URI]`'s source: OpenNi2Source with the default options and `uri`.
Result<std::unique_ptr<RgbdSource>> OpenOpenNi2Source(const std::string& uri);

// Whether this build has OpenNI2 (libopenni2-dev was found at configure time).
bool HaveOpenNi2();

}  // namespace facecast::capture::face
