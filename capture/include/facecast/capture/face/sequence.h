// RGB-D sources: recorded sequences (a folder, format in capture/face/README.md) and live cameras
// through OpenCV's VideoCapture depth backends when the installed OpenCV has one.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "facecast/capture/face/rgbd.h"
#include "facecast/shared/channels.h"
#include "facecast/shared/status.h"

namespace facecast::capture::face {

// A source of RGB-D frames. Next() fills `frame` and returns Ok, or returns an error for a frame
// that could not be read (missing, corrupt: the caller reports it and calls Next() again, the
// source has moved on), or sets *end = true when there are no more frames.
class RgbdSource {
 public:
  virtual ~RgbdSource() = default;
  virtual const CameraIntrinsics& intrinsics() const = 0;
  virtual Status Next(RgbdFrame* frame, bool* end) = 0;
};

// Writes SEQ_DIR/{intrinsics.json, timestamps.txt, depth/NNNNNN.png, color/NNNNNN.png} and, when
// given, truth.csv (t + b.<name> for all 28 channels) and landmarks.csv (t + u<i>,v<i> per
// landmark). Every file is written atomically; timestamps.txt, truth.csv and landmarks.csv when
// Finish() is called.
class SequenceWriter {
 public:
  static Result<std::unique_ptr<SequenceWriter>> Create(const std::filesystem::path& dir,
                                                        const CameraIntrinsics& intrinsics);
  Status Add(const RgbdFrame& frame);
  void AddTruth(double time_s, const std::array<float, kChannelCount>& weights);
  void AddLandmarks(double time_s, const std::vector<Eigen::Vector2f>& pixels);
  Status Finish();
  int frame_count() const { return static_cast<int>(times_.size()); }

 private:
  SequenceWriter(std::filesystem::path dir, CameraIntrinsics intrinsics);
  std::filesystem::path dir_;
  CameraIntrinsics intrinsics_;
  std::vector<double> times_;
  std::vector<std::vector<double>> truth_rows_;
  std::vector<std::vector<double>> landmark_rows_;
};

// Reads a sequence folder. Open() fails (naming the file and line) when intrinsics.json or
// timestamps.txt is missing or malformed; a missing or corrupt image only fails its own frame.
class SequenceReader final : public RgbdSource {
 public:
  static Result<std::unique_ptr<SequenceReader>> Open(const std::filesystem::path& dir);
  const CameraIntrinsics& intrinsics() const override { return intrinsics_; }
  Status Next(RgbdFrame* frame, bool* end) override;
  Status Read(int index, RgbdFrame* frame) const;
  int frame_count() const { return static_cast<int>(times_.size()); }
  double time_s(int index) const { return times_[index]; }
  const std::filesystem::path& dir() const { return dir_; }

 private:
  std::filesystem::path dir_;
  CameraIntrinsics intrinsics_;
  std::vector<double> times_;
  int next_ = 0;
};

// The frame's file names inside a sequence folder.
std::filesystem::path DepthPath(const std::filesystem::path& dir, int index);
std::filesystem::path ColorPath(const std::filesystem::path& dir, int index);

// Which OpenCV VideoCapture depth backends (OpenNI2, OpenNI2 Astra, RealSense, OpenNI) this build
// of OpenCV has, in one human-readable line.
std::string DescribeDepthBackends();
// Opens live camera `index` through the first depth backend OpenCV has; an error that says so when
// there is none (the usual case for Debian's OpenCV) or the device does not open.
Result<std::unique_ptr<RgbdSource>> OpenLiveDepthCamera(int index);

}  // namespace facecast::capture::face
