#include "facecast/shared/arkit_curves.h"

#include <algorithm>
#include <charconv>

namespace facecast {
namespace {

// "HH:MM:SS:FF.fff" on a 60 fps base -> seconds.
bool ParseTimecode(const std::string& text, double* seconds) {
  int fields[3] = {0, 0, 0};
  const char* p = text.data();
  const char* end = text.data() + text.size();
  for (int& field : fields) {
    auto [next, error] = std::from_chars(p, end, field);
    if (error != std::errc() || next == end || *next != ':' || field < 0) return false;
    p = next + 1;
  }
  double frame = 0;
  auto [next, error] = std::from_chars(p, end, frame);
  if (error != std::errc() || next != end || frame < 0 || frame >= 61) return false;
  *seconds = fields[0] * 3600.0 + fields[1] * 60.0 + fields[2] + frame / 60.0;
  return true;
}

}  // namespace

void ArkitCurves::Sample(double t, ChannelWeights* out) const {
  FACECAST_CHECK(!time_s.empty());
  if (t <= time_s.front()) {
    *out = weights.front();
    return;
  }
  if (t >= time_s.back()) {
    *out = weights.back();
    return;
  }
  std::size_t hi =
      static_cast<std::size_t>(std::upper_bound(time_s.begin(), time_s.end(), t) - time_s.begin());
  std::size_t lo = hi - 1;
  double span = time_s[hi] - time_s[lo];
  float a = span > 0 ? static_cast<float>((t - time_s[lo]) / span) : 0.0f;
  for (int c = 0; c < kChannelCount; ++c) {
    (*out)[c] = weights[lo][c] + a * (weights[hi][c] - weights[lo][c]);
  }
}

Result<ArkitCurves> ParseArkitCurves(const CsvTable& table) {
  ArkitCurves curves;
  curves.source = table.source();
  std::optional<std::size_t> timecode = table.Column("Timecode");
  std::optional<std::size_t> count = table.Column("BlendShapeCount");
  std::optional<std::size_t> time = table.Column("time");
  if (!time) time = table.Column("t");
  if (!timecode && !time) {
    return Status::Error(table.source() +
                         ":1: expected a 'Timecode' column (Live Link Face) or a 'time' column");
  }
  std::array<std::optional<std::size_t>, kChannelCount> column{};
  for (std::size_t c = 0; c < table.column_count(); ++c) {
    if (c == timecode || c == time || c == count) continue;
    if (std::optional<int> channel = FindChannel(table.header()[c])) {
      if (column[*channel]) {
        return Status::Error(table.source() + ":1: columns '" + table.header()[*column[*channel]] +
                             "' and '" + table.header()[c] + "' are both channel " +
                             std::string(kChannels[*channel].name));
      }
      column[*channel] = c;
      curves.present[*channel] = true;
    }
  }
  if (std::none_of(curves.present.begin(), curves.present.end(), [](bool b) { return b; })) {
    return Status::Error(table.source() + ":1: no column names one of the 28 channels");
  }

  ChannelWeights held{};
  double first_time = 0;
  for (std::size_t row = 0; row < table.row_count(); ++row) {
    double t = 0;
    if (timecode) {
      if (!ParseTimecode(table.Cell(row, *timecode), &t)) {
        return Status::Error(table.Where(row, *timecode) +
                             ": expected a timecode HH:MM:SS:FF.fff, got '" +
                             table.Cell(row, *timecode) + "'");
      }
    } else {
      Result<double> value = table.Number(row, *time);
      if (!value.ok()) return value.status();
      t = *value;
    }
    bool lost = table.CellCount(row) < table.column_count();
    if (!lost && count) {
      Result<double> n = table.Number(row, *count);
      if (!n.ok()) return n.status();
      lost = *n == 0;
    }
    if (row == 0) first_time = t;
    t -= first_time;
    if (!curves.time_s.empty() && t < curves.time_s.back()) {
      return Status::Error(table.source() + ":" + std::to_string(table.LineOf(row)) +
                           ": time goes backwards");
    }
    if (!lost) {
      for (int c = 0; c < kChannelCount; ++c) {
        if (!column[c]) continue;
        Result<double> w = table.Number(row, *column[c]);
        if (!w.ok()) return w.status();
        held[c] = static_cast<float>(std::clamp(*w, 0.0, 1.0));
      }
    }
    curves.time_s.push_back(t);
    curves.weights.push_back(held);
    curves.tracked.push_back(lost ? 0 : 1);
  }
  if (curves.time_s.empty()) return Status::Error(table.source() + ": no data rows");
  return curves;
}

Result<ArkitCurves> LoadArkitCurves(const std::filesystem::path& path) {
  CsvTable::Options options;
  options.allow_short_rows = true;
  Result<CsvTable> table = CsvTable::Load(path, options);
  if (!table.ok()) return table.status();
  return ParseArkitCurves(*table);
}

}  // namespace facecast
