#include "facecast/capture/strain/model.h"

#include <Eigen/LU>
#include <charconv>
#include <cinttypes>
#include <cstdio>
#include <vector>

#include "facecast/shared/files.h"

namespace facecast::capture::strain {
namespace {

constexpr std::string_view kModelMagic = "facecast-strain-model";
constexpr std::string_view kCalibrationMagic = "facecast-strain-calibration";

std::uint64_t Fnv1a(std::string_view text) {
  std::uint64_t hash = 0xcbf29ce484222325ull;
  for (unsigned char c : text) {
    hash ^= c;
    hash *= 0x100000001b3ull;
  }
  return hash;
}

class Writer {
 public:
  Writer& Word(std::string_view word) {
    Separate();
    text_ += word;
    return *this;
  }
  Writer& Number(double value) {
    Separate();
    char buffer[32];
    int n = std::snprintf(buffer, sizeof buffer, "%.17g", value);
    text_.append(buffer, static_cast<std::size_t>(n));
    return *this;
  }
  template <typename Derived>
  Writer& Numbers(const Eigen::MatrixBase<Derived>& row) {
    for (Eigen::Index i = 0; i < row.size(); ++i) Number(row(i));
    return *this;
  }
  Writer& End() {
    text_.push_back('\n');
    line_start_ = true;
    return *this;
  }
  // Appends the checksum line and returns the whole text.
  std::string Finish() {
    char buffer[40];
    std::snprintf(buffer, sizeof buffer, "checksum %016" PRIx64 "\n", Fnv1a(text_));
    return text_ + buffer;
  }
  const std::string& body() const { return text_; }

 private:
  void Separate() {
    if (!line_start_) text_.push_back(' ');
    line_start_ = false;
  }
  std::string text_;
  bool line_start_ = true;
};

// Reads a file written by Writer line by line; every error names the source and line.
class Reader {
 public:
  Reader(std::string_view text, std::string source) : source_(std::move(source)) {
    std::size_t pos = 0;
    while (pos < text.size()) {
      std::size_t end = text.find('\n', pos);
      if (end == std::string_view::npos) end = text.size();
      lines_.push_back(text.substr(pos, end - pos));
      pos = end + 1;
    }
    text_ = text;
  }

  // Checks the last line is a checksum of the rest.
  Status VerifyChecksum() {
    if (lines_.empty()) return Status::Error(source_ + ": empty file");
    std::string_view last = lines_.back();
    if (last.rfind("checksum ", 0) != 0) {
      return Status::Error(source_ + ":" + std::to_string(lines_.size()) +
                           ": expected the final 'checksum' line (truncated file?)");
    }
    const std::size_t body_end = static_cast<std::size_t>(last.data() - text_.data());
    char expected[20];
    std::snprintf(expected, sizeof expected, "%016" PRIx64, Fnv1a(text_.substr(0, body_end)));
    if (last.substr(9) != expected) {
      return Status::Error(source_ + ":" + std::to_string(lines_.size()) +
                           ": checksum mismatch: the file is corrupt or was edited");
    }
    lines_.pop_back();
    return Status::Ok();
  }

  // The next line split in words; its first word must be `keyword`, and it must have `numbers`
  // numbers after it (read into `out`, may be null when numbers is 0).
  Status Line(std::string_view keyword, int numbers, double* out) {
    if (next_ >= lines_.size()) {
      return Status::Error(source_ + ": ends early: expected '" + std::string(keyword) + "'");
    }
    const int line_number = static_cast<int>(next_) + 1;
    std::vector<std::string_view> words = Split(lines_[next_++]);
    const std::string where = source_ + ":" + std::to_string(line_number) + ": ";
    if (words.empty() || words[0] != keyword) {
      return Status::Error(where + "expected '" + std::string(keyword) + "', got '" +
                           std::string(words.empty() ? "" : words[0]) + "'");
    }
    if (static_cast<int>(words.size()) - 1 != numbers) {
      return Status::Error(where + "'" + std::string(keyword) + "' needs " +
                           std::to_string(numbers) + " numbers, got " +
                           std::to_string(words.size() - 1));
    }
    for (int i = 0; i < numbers; ++i) {
      std::string_view w = words[i + 1];
      double v = 0;
      auto [end, error] = std::from_chars(w.data(), w.data() + w.size(), v);
      if (error != std::errc() || end != w.data() + w.size() || !std::isfinite(v)) {
        return Status::Error(where + "'" + std::string(keyword) + "' value " +
                             std::to_string(i + 1) + ": expected a finite number, got '" +
                             std::string(w) + "'");
      }
      out[i] = v;
    }
    return Status::Ok();
  }
  template <typename Derived>
  Status Numbers(std::string_view keyword, Eigen::MatrixBase<Derived>* m) {
    double values[64];
    FACECAST_CHECK(m->size() <= 64);
    FACECAST_RETURN_IF_ERROR(Line(keyword, static_cast<int>(m->size()), values));
    for (Eigen::Index i = 0; i < m->size(); ++i) (*m)(i) = values[i];
    return Status::Ok();
  }
  // A line "keyword WORD".
  Status WordLine(std::string_view keyword, std::string* word) {
    if (next_ >= lines_.size()) {
      return Status::Error(source_ + ": ends early: expected '" + std::string(keyword) + "'");
    }
    const int line_number = static_cast<int>(next_) + 1;
    std::vector<std::string_view> words = Split(lines_[next_++]);
    if (words.size() != 2 || words[0] != keyword) {
      return Status::Error(source_ + ":" + std::to_string(line_number) + ": expected '" +
                           std::string(keyword) + " <word>'");
    }
    *word = std::string(words[1]);
    return Status::Ok();
  }
  Status Error(const std::string& what) const {
    return Status::Error(source_ + ":" + std::to_string(next_) + ": " + what);
  }
  Status ExpectEnd() const {
    if (next_ != lines_.size()) {
      return Status::Error(source_ + ":" + std::to_string(next_ + 1) +
                           ": unexpected extra content");
    }
    return Status::Ok();
  }

 private:
  static std::vector<std::string_view> Split(std::string_view line) {
    std::vector<std::string_view> words;
    std::size_t i = 0;
    while (i < line.size()) {
      while (i < line.size() && (line[i] == ' ' || line[i] == '\r' || line[i] == '\t')) ++i;
      std::size_t j = i;
      while (j < line.size() && line[j] != ' ' && line[j] != '\r' && line[j] != '\t') ++j;
      if (j > i) words.push_back(line.substr(i, j - i));
      i = j;
    }
    return words;
  }
  std::string source_;
  std::string_view text_;
  std::vector<std::string_view> lines_;
  std::size_t next_ = 0;
};

Status CheckMagic(Reader* reader, std::string_view magic, int version) {
  double v = 0;
  FACECAST_RETURN_IF_ERROR(reader->Line(magic, 1, &v));
  if (v != version) {
    return reader->Error("format version " + std::to_string(static_cast<int>(v)) +
                         " is not supported (this build reads version " + std::to_string(version) +
                         ")");
  }
  return Status::Ok();
}

Writer ModelBody(const UserModel& model) {
  Writer w;
  w.Word(kModelMagic).Number(kModelFormatVersion).End();
  w.Word("schema").Number(model.schema.id).Number(model.schema.version).End();
  const SignalNormalisation& n = model.normalisation;
  w.Word("unit").Word(SignalUnitName(n.unit)).End();
  w.Word("bridge")
      .Number(n.bridge.excitation_v)
      .Number(n.bridge.gauge_factor)
      .Number(n.bridge.gauge_resistance_ohm)
      .Number(n.bridge.thickness_m)
      .Number(n.bridge.input_range_v_per_v)
      .Number(n.bridge.adc_bits)
      .End();
  w.Word("signal_mean").Numbers(n.mean).End();
  w.Word("signal_scale").Numbers(n.scale).End();
  w.Word("ridge").Number(model.ridge).End();
  w.Word("map").Number(kChannelCount).Number(kInputCount).End();
  for (int r = 0; r < kChannelCount; ++r) w.Word("row").Numbers(model.t.row(r)).End();
  w.Word("offset").Numbers(model.c).End();
  w.Word("gmm").Number(model.gmm.size()).Number(kGaugeCount).End();
  for (const GmmComponent& c : model.gmm.components()) {
    w.Word("weight").Number(c.weight).End();
    w.Word("mean").Numbers(c.mean).End();
    for (int r = 0; r < kGaugeCount; ++r) w.Word("cov").Numbers(c.covariance.row(r)).End();
  }
  return w;
}

}  // namespace

GaugeVector SignalNormalisation::Normalise(const GaugeVector& volts) const {
  GaugeVector z;
  for (int g = 0; g < kGaugeCount; ++g) {
    z(g) = (VoltageToSignal(volts(g), unit, bridge) - mean(g)) / scale(g);
  }
  return z;
}

std::string FormatUserModel(const UserModel& model) { return ModelBody(model).Finish(); }

std::uint64_t ModelChecksum(const UserModel& model) { return Fnv1a(ModelBody(model).body()); }

std::uint64_t TextChecksum(std::string_view text) { return Fnv1a(text); }

Status CheckCalibrationMatches(const UserModel& model, const WearingCalibration& calibration,
                               const std::string& calibration_source) {
  const std::uint64_t expected = ModelChecksum(model);
  if (calibration.model_checksum == expected) return Status::Ok();
  char buffer[96];
  std::snprintf(buffer, sizeof buffer,
                "made for model %016" PRIx64 ", not this one (%016" PRIx64 ")",
                calibration.model_checksum, expected);
  return Status::Error(calibration_source + ": the calibration was " + buffer);
}

Result<UserModel> ParseUserModel(std::string_view text, const std::string& source) {
  Reader reader(text, source);
  FACECAST_RETURN_IF_ERROR(reader.VerifyChecksum());
  FACECAST_RETURN_IF_ERROR(CheckMagic(&reader, kModelMagic, kModelFormatVersion));
  UserModel model;
  double schema[2];
  FACECAST_RETURN_IF_ERROR(reader.Line("schema", 2, schema));
  if (SchemaId{static_cast<std::uint16_t>(schema[0]), static_cast<std::uint16_t>(schema[1])} !=
      kFace28Schema) {
    return reader.Error("the model is for channel schema " + std::to_string(int(schema[0])) + "." +
                        std::to_string(int(schema[1])) + ", this build uses " +
                        std::to_string(kFace28Schema.id) + "." +
                        std::to_string(kFace28Schema.version));
  }
  SignalNormalisation& n = model.normalisation;
  std::string unit;
  FACECAST_RETURN_IF_ERROR(reader.WordLine("unit", &unit));
  if (!ParseSignalUnit(unit, &n.unit)) {
    return reader.Error("unit must be volts, strain or curvature, got '" + unit + "'");
  }
  double bridge[6];
  FACECAST_RETURN_IF_ERROR(reader.Line("bridge", 6, bridge));
  n.bridge = {bridge[0], bridge[1], bridge[2], bridge[3], bridge[4], static_cast<int>(bridge[5])};
  if (!(n.bridge.excitation_v > 0) || !(n.bridge.gauge_factor > 0) || !(n.bridge.thickness_m > 0)) {
    return reader.Error("bridge excitation, gauge factor and thickness must be positive");
  }
  FACECAST_RETURN_IF_ERROR(reader.Numbers("signal_mean", &n.mean));
  FACECAST_RETURN_IF_ERROR(reader.Numbers("signal_scale", &n.scale));
  if (!(n.scale.array() > 0).all()) return reader.Error("signal_scale must be positive");
  FACECAST_RETURN_IF_ERROR(reader.Line("ridge", 1, &model.ridge));
  double shape[2];
  FACECAST_RETURN_IF_ERROR(reader.Line("map", 2, shape));
  if (shape[0] != kChannelCount || shape[1] != kInputCount) {
    return reader.Error("map must be " + std::to_string(kChannelCount) + " x " +
                        std::to_string(kInputCount));
  }
  for (int r = 0; r < kChannelCount; ++r) {
    Eigen::Matrix<double, 1, kInputCount> row;
    FACECAST_RETURN_IF_ERROR(reader.Numbers("row", &row));
    model.t.row(r) = row;
  }
  FACECAST_RETURN_IF_ERROR(reader.Numbers("offset", &model.c));
  double gmm_shape[2];
  FACECAST_RETURN_IF_ERROR(reader.Line("gmm", 2, gmm_shape));
  if (gmm_shape[1] != kGaugeCount || gmm_shape[0] < 1 || gmm_shape[0] > 64) {
    return reader.Error("gmm must have 1..64 components of dimension " +
                        std::to_string(kGaugeCount));
  }
  std::vector<GmmComponent> components(static_cast<std::size_t>(gmm_shape[0]));
  for (GmmComponent& c : components) {
    FACECAST_RETURN_IF_ERROR(reader.Line("weight", 1, &c.weight));
    FACECAST_RETURN_IF_ERROR(reader.Numbers("mean", &c.mean));
    for (int r = 0; r < kGaugeCount; ++r) {
      GaugeVector row;
      FACECAST_RETURN_IF_ERROR(reader.Numbers("cov", &row));
      c.covariance.row(r) = row.transpose();
    }
  }
  FACECAST_RETURN_IF_ERROR(reader.ExpectEnd());
  auto gmm = Gmm::Create(std::move(components));
  if (!gmm.ok()) return Status::Error(source + ": invalid mixture: " + gmm.message());
  model.gmm = std::move(gmm).value();
  return model;
}

Status SaveUserModel(const std::filesystem::path& path, const UserModel& model) {
  return WriteFileAtomically(path, FormatUserModel(model));
}

Result<UserModel> LoadUserModel(const std::filesystem::path& path) {
  auto text = ReadFile(path);
  if (!text.ok()) return text.status();
  return ParseUserModel(*text, path.string());
}

std::string FormatCalibration(const WearingCalibration& calibration) {
  Writer w;
  w.Word(kCalibrationMagic).Number(kCalibrationFormatVersion).End();
  char checksum[20];
  std::snprintf(checksum, sizeof checksum, "%016" PRIx64, calibration.model_checksum);
  w.Word("model").Word(checksum).End();
  w.Word("form").Word(TransformFormName(calibration.form)).End();
  w.Word("start").Word(StartPointName(calibration.start)).End();
  w.Word("frames").Number(static_cast<double>(calibration.frames)).End();
  w.Word("log_likelihood")
      .Number(calibration.log_likelihood)
      .Number(calibration.uncalibrated_log_likelihood)
      .End();
  for (int r = 0; r < kGaugeCount; ++r) {
    w.Word("h").Numbers(calibration.transform.matrix.row(r)).End();
  }
  w.Word("bias").Numbers(calibration.transform.bias).End();
  return w.Finish();
}

Result<WearingCalibration> ParseCalibration(std::string_view text, const std::string& source) {
  Reader reader(text, source);
  FACECAST_RETURN_IF_ERROR(reader.VerifyChecksum());
  FACECAST_RETURN_IF_ERROR(CheckMagic(&reader, kCalibrationMagic, kCalibrationFormatVersion));
  WearingCalibration cal;
  std::string word;
  FACECAST_RETURN_IF_ERROR(reader.WordLine("model", &word));
  auto [end, error] =
      std::from_chars(word.data(), word.data() + word.size(), cal.model_checksum, 16);
  if (error != std::errc() || end != word.data() + word.size() || word.size() != 16) {
    return reader.Error("model: expected 16 hex digits, got '" + word + "'");
  }
  FACECAST_RETURN_IF_ERROR(reader.WordLine("form", &word));
  if (!ParseTransformForm(word, &cal.form)) {
    return reader.Error("form must be full, diagonal or bias, got '" + word + "'");
  }
  FACECAST_RETURN_IF_ERROR(reader.WordLine("start", &word));
  if (word == StartPointName(StartPoint::kIdentity)) {
    cal.start = StartPoint::kIdentity;
  } else if (word == StartPointName(StartPoint::kMomentMatched)) {
    cal.start = StartPoint::kMomentMatched;
  } else {
    return reader.Error("start must be identity or moment-matched, got '" + word + "'");
  }
  double frames = 0;
  FACECAST_RETURN_IF_ERROR(reader.Line("frames", 1, &frames));
  if (frames < 0) return reader.Error("frames must be non-negative");
  cal.frames = static_cast<std::uint64_t>(frames);
  double ll[2];
  FACECAST_RETURN_IF_ERROR(reader.Line("log_likelihood", 2, ll));
  cal.log_likelihood = ll[0];
  cal.uncalibrated_log_likelihood = ll[1];
  for (int r = 0; r < kGaugeCount; ++r) {
    GaugeVector row;
    FACECAST_RETURN_IF_ERROR(reader.Numbers("h", &row));
    cal.transform.matrix.row(r) = row.transpose();
  }
  FACECAST_RETURN_IF_ERROR(reader.Numbers("bias", &cal.transform.bias));
  FACECAST_RETURN_IF_ERROR(reader.ExpectEnd());
  if (std::abs(cal.transform.matrix.determinant()) < 1e-12) {
    return Status::Error(source + ": the calibration matrix H is singular");
  }
  return cal;
}

Status SaveCalibration(const std::filesystem::path& path, const WearingCalibration& calibration) {
  return WriteFileAtomically(path, FormatCalibration(calibration));
}

Result<WearingCalibration> LoadCalibration(const std::filesystem::path& path) {
  auto text = ReadFile(path);
  if (!text.ok()) return text.status();
  return ParseCalibration(*text, path.string());
}

}  // namespace facecast::capture::strain
