#include "facecast/capture/face/sequence.h"

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <opencv2/videoio/registry.hpp>
#include <sstream>

#include "facecast/shared/csv.h"
#include "facecast/shared/files.h"
#include "facecast/shared/log.h"

namespace facecast::capture::face {
namespace {

std::string FrameName(int index) {
  char name[32];
  std::snprintf(name, sizeof name, "%06d.png", index);
  return name;
}

Status WritePng(const std::filesystem::path& path, const cv::Mat& image) {
  std::vector<unsigned char> bytes;
  if (!cv::imencode(".png", image, bytes))
    return Status::Error(path.string() + ": PNG encoding failed");
  return WriteFileAtomically(path, std::string(bytes.begin(), bytes.end()));
}

std::uint32_t Crc32(const unsigned char* data, std::size_t n) {
  static const std::array<std::uint32_t, 256> table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  std::uint32_t c = 0xFFFFFFFFu;
  for (std::size_t i = 0; i < n; ++i) c = table[(c ^ data[i]) & 0xFFu] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

// libpng prints its own "libpng error" line on stderr before OpenCV sees a failure, so a damaged
// frame is caught here first: the signature, then every chunk's length and CRC up to IEND. Our
// caller then prints the one line that names the file.
Status CheckPngStructure(const std::filesystem::path& path, const std::string& bytes) {
  static constexpr unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data());
  const std::size_t n = bytes.size();
  if (n < 8 || std::memcmp(p, kSignature, 8) != 0)
    return Status::Error(path.string() + ": not a readable PNG: no PNG signature");
  std::size_t at = 8;
  bool first = true;
  while (true) {
    if (n - at < 12)
      return Status::Error(path.string() + ": not a readable PNG: cut short at byte " +
                           std::to_string(at) + " of " + std::to_string(n) + " (no IEND chunk)");
    const std::uint32_t length = (std::uint32_t{p[at]} << 24) | (std::uint32_t{p[at + 1]} << 16) |
                                 (std::uint32_t{p[at + 2]} << 8) | std::uint32_t{p[at + 3]};
    if (length > n - at - 12)
      return Status::Error(path.string() + ": not a readable PNG: cut short, a chunk at byte " +
                           std::to_string(at) + " claims " + std::to_string(length) +
                           " bytes, the file ends first");
    const unsigned char* type = p + at + 4;
    const std::string name(reinterpret_cast<const char*>(type), 4);
    if (first && name != "IHDR")
      return Status::Error(path.string() + ": not a readable PNG: no IHDR chunk first");
    first = false;
    const unsigned char* crc = type + 4 + length;
    const std::uint32_t stored = (std::uint32_t{crc[0]} << 24) | (std::uint32_t{crc[1]} << 16) |
                                 (std::uint32_t{crc[2]} << 8) | std::uint32_t{crc[3]};
    if (Crc32(type, 4 + length) != stored)
      return Status::Error(path.string() + ": not a readable PNG: damaged, CRC mismatch in the " +
                           name + " chunk at byte " + std::to_string(at));
    at += 12 + length;
    if (name == "IEND") return Status::Ok();
  }
}

Status ReadPng(const std::filesystem::path& path, int flags, int type, const CameraIntrinsics& k,
               cv::Mat* out) {
  Result<std::string> bytes = ReadFile(path);
  if (!bytes.ok()) return bytes.status();
  if (Status s = CheckPngStructure(path, *bytes); !s.ok()) return s;
  std::vector<unsigned char> data(bytes->begin(), bytes->end());
  cv::Mat image;
  try {
    image = cv::imdecode(data, flags);
  } catch (const cv::Exception&) {
    image.release();
  }
  if (image.empty()) return Status::Error(path.string() + ": not a readable PNG");
  if (image.type() != type) {
    return Status::Error(path.string() + ": expected a " +
                         (type == CV_16UC1 ? "16-bit grey" : "8-bit colour") + " image");
  }
  if (image.cols != k.width || image.rows != k.height) {
    return Status::Error(path.string() + ": size " + std::to_string(image.cols) + "x" +
                         std::to_string(image.rows) + ", intrinsics.json says " +
                         std::to_string(k.width) + "x" + std::to_string(k.height));
  }
  *out = image;
  return Status::Ok();
}

std::vector<std::string> TruthHeader() {
  std::vector<std::string> h = {"t"};
  for (const auto& c : kChannels) {
    std::string name = "b.";
    h.push_back(name.append(c.name));
  }
  return h;
}

}  // namespace

std::filesystem::path DepthPath(const std::filesystem::path& dir, int index) {
  return dir / "depth" / FrameName(index);
}
std::filesystem::path ColorPath(const std::filesystem::path& dir, int index) {
  return dir / "color" / FrameName(index);
}

SequenceWriter::SequenceWriter(std::filesystem::path dir, CameraIntrinsics intrinsics)
    : dir_(std::move(dir)), intrinsics_(intrinsics) {}

Result<std::unique_ptr<SequenceWriter>> SequenceWriter::Create(const std::filesystem::path& dir,
                                                               const CameraIntrinsics& intrinsics) {
  std::string why;
  if (!intrinsics.IsValid(&why)) return Status::Error("intrinsics: " + why);
  std::error_code ec;
  std::filesystem::create_directories(dir / "depth", ec);
  if (!ec) std::filesystem::create_directories(dir / "color", ec);
  if (ec)
    return Status::Error(dir.string() + ": cannot create the sequence folder: " + ec.message());
  FACECAST_RETURN_IF_ERROR(SaveIntrinsics(intrinsics, dir / "intrinsics.json"));
  return std::unique_ptr<SequenceWriter>(new SequenceWriter(dir, intrinsics));
}

Status SequenceWriter::Add(const RgbdFrame& frame) {
  FACECAST_CHECK(frame.depth.type() == CV_16UC1 && frame.color.type() == CV_8UC3);
  FACECAST_CHECK(frame.depth.cols == intrinsics_.width && frame.depth.rows == intrinsics_.height);
  const int index = static_cast<int>(times_.size());
  FACECAST_RETURN_IF_ERROR(WritePng(DepthPath(dir_, index), frame.depth));
  FACECAST_RETURN_IF_ERROR(WritePng(ColorPath(dir_, index), frame.color));
  times_.push_back(frame.time_s);
  return Status::Ok();
}

void SequenceWriter::AddTruth(double time_s, const std::array<float, kChannelCount>& weights) {
  std::vector<double> row = {time_s};
  for (float w : weights) row.push_back(w);
  truth_rows_.push_back(std::move(row));
}

void SequenceWriter::AddLandmarks(double time_s, const std::vector<Eigen::Vector2f>& pixels) {
  std::vector<double> row = {time_s};
  for (const auto& p : pixels) {
    row.push_back(p.x());
    row.push_back(p.y());
  }
  landmark_rows_.push_back(std::move(row));
}

Status SequenceWriter::Finish() {
  std::string text = "# frame time_s\n";
  for (std::size_t i = 0; i < times_.size(); ++i) {
    char line[64];
    std::snprintf(line, sizeof line, "%06zu %.6f\n", i, times_[i]);
    text += line;
  }
  FACECAST_RETURN_IF_ERROR(WriteFileAtomically(dir_ / "timestamps.txt", text));
  if (!truth_rows_.empty()) {
    CsvWriter truth(TruthHeader());
    for (const auto& row : truth_rows_) truth.AddRow(row);
    FACECAST_RETURN_IF_ERROR(truth.Save(dir_ / "truth.csv"));
  }
  if (!landmark_rows_.empty()) {
    std::vector<std::string> header = {"t"};
    for (std::size_t i = 0; i + 1 < landmark_rows_[0].size(); i += 2) {
      const std::string number = std::to_string(i / 2);
      std::string u = "u", v = "v";  // (Not "u" + number: GCC 12 -Wrestrict false positive.)
      header.push_back(u.append(number));
      header.push_back(v.append(number));
    }
    CsvWriter marks(header);
    for (const auto& row : landmark_rows_) marks.AddRow(row);
    FACECAST_RETURN_IF_ERROR(marks.Save(dir_ / "landmarks.csv"));
  }
  return Status::Ok();
}

Result<std::unique_ptr<SequenceReader>> SequenceReader::Open(const std::filesystem::path& dir) {
  auto reader = std::make_unique<SequenceReader>();
  reader->dir_ = dir;
  Result<CameraIntrinsics> k = LoadIntrinsics(dir / "intrinsics.json");
  if (!k.ok()) return k.status();
  reader->intrinsics_ = *k;
  const std::filesystem::path ts = dir / "timestamps.txt";
  Result<std::string> text = ReadFile(ts);
  if (!text.ok()) return text.status();
  std::istringstream in(*text);
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    int index = -1;
    double t = 0.0;
    char extra = 0;
    if (std::sscanf(line.c_str(), "%d %lf %c", &index, &t, &extra) != 2 || !std::isfinite(t)) {
      return Status::Error(ts.string() + ":" + std::to_string(line_no) +
                           ": expected 'FRAME TIME_S', got '" + line + "'");
    }
    if (index != static_cast<int>(reader->times_.size())) {
      return Status::Error(ts.string() + ":" + std::to_string(line_no) + ": frame " +
                           std::to_string(index) + ", expected " +
                           std::to_string(reader->times_.size()) + " (frames are numbered from 0)");
    }
    if (!reader->times_.empty() && t < reader->times_.back()) {
      return Status::Error(ts.string() + ":" + std::to_string(line_no) + ": time goes backwards");
    }
    reader->times_.push_back(t);
  }
  if (reader->times_.empty()) return Status::Error(ts.string() + ": no frames");
  return reader;
}

Status SequenceReader::Read(int index, RgbdFrame* frame) const {
  FACECAST_CHECK(index >= 0 && index < frame_count());
  frame->time_s = times_[index];
  FACECAST_RETURN_IF_ERROR(
      ReadPng(DepthPath(dir_, index), cv::IMREAD_UNCHANGED, CV_16UC1, intrinsics_, &frame->depth));
  FACECAST_RETURN_IF_ERROR(
      ReadPng(ColorPath(dir_, index), cv::IMREAD_COLOR, CV_8UC3, intrinsics_, &frame->color));
  return Status::Ok();
}

Status SequenceReader::Next(RgbdFrame* frame, bool* end) {
  *end = next_ >= frame_count();
  if (*end) return Status::Ok();
  return Read(next_++, frame);
}

namespace {

struct DepthBackend {
  cv::VideoCaptureAPIs api;
  const char* name;
};
constexpr DepthBackend kDepthBackends[] = {
    {cv::CAP_OPENNI2, "OpenNI2"},
    {cv::CAP_OPENNI2_ASTRA, "OpenNI2 (Astra)"},
    {cv::CAP_INTELPERC, "RealSense (Intel Perceptual)"},
    {cv::CAP_OPENNI, "OpenNI"},
};

class LiveDepthCamera final : public RgbdSource {
 public:
  LiveDepthCamera(std::unique_ptr<cv::VideoCapture> capture, CameraIntrinsics k)
      : capture_(std::move(capture)), k_(k) {}
  const CameraIntrinsics& intrinsics() const override { return k_; }
  Status Next(RgbdFrame* frame, bool* end) override {
    *end = false;
    if (!capture_->grab()) {
      *end = true;
      return Status::Error("live camera: grab failed (device gone?)");
    }
    cv::Mat depth, color;
    if (!capture_->retrieve(depth, cv::CAP_OPENNI_DEPTH_MAP) ||
        !capture_->retrieve(color, cv::CAP_OPENNI_BGR_IMAGE) || depth.type() != CV_16UC1 ||
        color.type() != CV_8UC3) {
      return Status::Error("live camera: frame without 16-bit depth and BGR colour");
    }
    frame->depth = depth;
    frame->color = color;
    frame->time_s = static_cast<double>(cv::getTickCount()) / cv::getTickFrequency();
    return Status::Ok();
  }

 private:
  std::unique_ptr<cv::VideoCapture> capture_;
  CameraIntrinsics k_;
};

}  // namespace

std::string DescribeDepthBackends() {
  std::string have, missing;
  for (const DepthBackend& b : kDepthBackends) {
    std::string& list = cv::videoio_registry::hasBackend(b.api) ? have : missing;
    list += (list.empty() ? "" : ", ") + std::string(b.name);
  }
  std::string out = "OpenCV " CV_VERSION " VideoCapture depth backends: ";
  out += have.empty() ? "none" : have;
  if (!missing.empty()) out += " (not built in: " + missing + ")";
  return out;
}

Result<std::unique_ptr<RgbdSource>> OpenLiveDepthCamera(int index) {
  for (const DepthBackend& b : kDepthBackends) {
    if (!cv::videoio_registry::hasBackend(b.api)) continue;
    auto capture = std::make_unique<cv::VideoCapture>();
    if (!capture->open(index, b.api)) continue;
    CameraIntrinsics k;
    k.width = static_cast<int>(capture->get(cv::CAP_PROP_OPENNI_FRAME_MAX_DEPTH) > 0
                                   ? capture->get(cv::CAP_PROP_FRAME_WIDTH)
                                   : 320);
    k.height = static_cast<int>(capture->get(cv::CAP_PROP_FRAME_HEIGHT));
    const double focal = capture->get(cv::CAP_PROP_OPENNI_FOCAL_LENGTH);
    if (focal > 0) k.fx = k.fy = focal;
    k.cx = (k.width - 1) / 2.0;
    k.cy = (k.height - 1) / 2.0;
    FACECAST_LOG_INFO("live camera %d opened through %s", index, b.name);
    return std::unique_ptr<RgbdSource>(new LiveDepthCamera(std::move(capture), k));
  }
  return Status::Error("no live RGB-D camera: " + DescribeDepthBackends() +
                       "; record a sequence folder instead (see capture/face/README.md)");
}

}  // namespace facecast::capture::face
