#include "facecast/viewer/coeff_playback.h"

#include <algorithm>
#include <cmath>

namespace facecast::viewer {

namespace {

// Live Link Face writes `<timecode>,0` while tracking is lost: the table keeps such rows (the ARKit
// reader holds the last tracked values there) and FromTable refuses them in our own format.
CsvTable::Options TolerantRows() {
  CsvTable::Options options;
  options.allow_short_rows = true;
  return options;
}

}  // namespace

Result<CoeffPlayback> CoeffPlayback::Load(const std::filesystem::path& path) {
  Result<CsvTable> table = CsvTable::Load(path, TolerantRows());
  if (!table.ok()) return table.status();
  return FromAnyTable(*table);
}

Result<CoeffPlayback> CoeffPlayback::Parse(std::string_view text, const std::string& source) {
  Result<CsvTable> table = CsvTable::Parse(text, source, TolerantRows());
  if (!table.ok()) return table.status();
  return FromAnyTable(*table);
}

Result<CoeffPlayback> CoeffPlayback::FromAnyTable(const CsvTable& table) {
  const bool coefficients =
      std::any_of(table.header().begin(), table.header().end(),
                  [](const std::string& name) { return name.rfind("x.", 0) == 0; });
  if (coefficients || table.Column("t")) return FromTable(table);
  // Not the `t` + `x.<name>` format: an ARKit curve export (Live Link Face, or `time,<names>`).
  Result<ArkitCurves> curves = ParseArkitCurves(table);
  if (!curves.ok()) return curves.status();
  CoeffPlayback playback;
  playback.times_ = curves->time_s;
  playback.rows_ = curves->weights;
  playback.present_ = curves->present;
  if (playback.times_.empty()) return Status::Error(table.source() + ": no data rows");
  // Rows at the same instant (allowed there) would divide by zero when interpolating: keep the
  // last.
  std::size_t kept = 0;
  for (std::size_t i = 0; i < playback.times_.size(); ++i) {
    if (kept > 0 && playback.times_[i] <= playback.times_[kept - 1]) --kept;
    playback.times_[kept] = playback.times_[i];
    playback.rows_[kept] = playback.rows_[i];
    ++kept;
  }
  playback.times_.resize(kept);
  playback.rows_.resize(kept);
  return playback;
}

Result<CoeffPlayback> CoeffPlayback::FromTable(const CsvTable& table) {
  const std::optional<std::size_t> time_column = table.Column("t");
  if (!time_column) return table.MissingColumn("t");
  // (column, channel) for every x.<name> column.
  std::vector<std::pair<std::size_t, int>> columns;
  CoeffPlayback playback;
  for (std::size_t c = 0; c < table.column_count(); ++c) {
    const std::string& name = table.header()[c];
    if (name.rfind("x.", 0) != 0) continue;
    const std::optional<int> channel = FindChannel(std::string_view(name).substr(2));
    if (!channel) {
      return Status::Error(table.source() + ":1: column '" + name + "': '" + name.substr(2) +
                           "' is not one of the channels of shared/channels.h");
    }
    if (playback.present_[static_cast<std::size_t>(*channel)]) {
      return Status::Error(table.source() + ":1: column '" + name + "': channel " +
                           std::string(kChannels[static_cast<std::size_t>(*channel)].name) +
                           " appears twice");
    }
    playback.present_[static_cast<std::size_t>(*channel)] = true;
    columns.emplace_back(c, *channel);
  }
  if (columns.empty()) return Status::Error(table.source() + ":1: no 'x.<channel>' columns");
  if (table.row_count() == 0) return Status::Error(table.source() + ": no data rows");
  playback.times_.reserve(table.row_count());
  playback.rows_.reserve(table.row_count());
  for (std::size_t r = 0; r < table.row_count(); ++r) {
    if (table.CellCount(r) != table.column_count()) {
      return Status::Error(table.source() + ":" + std::to_string(table.LineOf(r)) + ": expected " +
                           std::to_string(table.column_count()) + " cells as in the header, got " +
                           std::to_string(table.CellCount(r)));
    }
    Result<double> t = table.Number(r, *time_column);
    if (!t.ok()) return t.status();
    if (!playback.times_.empty() && !(*t > playback.times_.back())) {
      return Status::Error(
          table.Where(r, *time_column) + ": time " + table.Cell(r, *time_column) +
          " does not increase (previous row: " + std::to_string(playback.times_.back()) + ")");
    }
    ChannelWeights row{};
    for (const auto& [column, channel] : columns) {
      Result<double> value = table.Number(r, column);
      if (!value.ok()) return value.status();
      row[static_cast<std::size_t>(channel)] = static_cast<float>(*value);
    }
    playback.times_.push_back(*t);
    playback.rows_.push_back(row);
  }
  return playback;
}

void CoeffPlayback::Sample(double seconds, bool loop, ChannelWeights* out) const {
  const double span = duration();
  double t = seconds;
  if (loop && span > 0.0) t = std::fmod(std::fmod(t, span) + span, span);
  t += times_.front();
  if (t <= times_.front()) {
    *out = rows_.front();
    return;
  }
  if (t >= times_.back()) {
    *out = rows_.back();
    return;
  }
  const auto upper = std::upper_bound(times_.begin(), times_.end(), t);
  const auto i = static_cast<std::size_t>(upper - times_.begin());
  const double a = times_[i - 1];
  const double b = times_[i];
  const auto f = static_cast<float>((t - a) / (b - a));
  for (std::size_t c = 0; c < out->size(); ++c)
    (*out)[c] = rows_[i - 1][c] + f * (rows_[i][c] - rows_[i - 1][c]);
}

}  // namespace facecast::viewer
