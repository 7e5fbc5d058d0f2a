#include "facecast/capture/strain/recording.h"

#include <cmath>
#include <cstdio>
#include <optional>

#include "facecast/shared/files.h"

namespace facecast::capture::strain {
namespace {

void AppendNumber(std::string* out, double value) {
  char buffer[32];
  int n = std::snprintf(buffer, sizeof buffer, "%.17g", value);
  out->append(buffer, static_cast<std::size_t>(n));
}

// Column indices of a group (b.* or x.*): all present, none present, or an error naming the first
// absent one.
template <int N, typename NameOf>
Result<std::optional<std::array<std::size_t, N>>> GroupColumns(const CsvTable& table,
                                                               NameOf name_of) {
  std::array<std::size_t, N> columns{};
  int found = 0;
  int first_missing = -1;
  for (int i = 0; i < N; ++i) {
    if (auto c = table.Column(name_of(i))) {
      columns[i] = *c;
      ++found;
    } else if (first_missing < 0) {
      first_missing = i;
    }
  }
  if (found == 0) return std::optional<std::array<std::size_t, N>>();
  if (found < N) {
    return Status::Error(table.source() + ":1: missing column '" + name_of(first_missing) +
                         "' (the header has " + std::to_string(found) + " of the " +
                         std::to_string(N) + " columns of its group; give all or none)");
  }
  return std::optional<std::array<std::size_t, N>>(columns);
}

}  // namespace

double Recording::rate_hz() const {
  if (time_s.size() < 2 || time_s.back() <= time_s.front()) return 0.0;
  return static_cast<double>(time_s.size() - 1) / (time_s.back() - time_s.front());
}

std::string Recording::Where(std::size_t r) const {
  if (r < line.size()) return source + ":" + std::to_string(line[r]);
  return source + ": row " + std::to_string(r + 1);
}

// Built by appending: GCC 12 warns falsely (-Wrestrict) on `"literal" + std::string`.
std::string GaugeColumn(int gauge) {
  std::string name = "s";
  name += std::to_string(gauge);
  return name;
}
std::string LowerColumn(int lower_index) {
  std::string name = "b.";
  name += kChannels[kFirstLowerChannel + lower_index].name;
  return name;
}
std::string FaceColumn(int channel) {
  std::string name = "x.";
  name += kChannels[channel].name;
  return name;
}

Result<Recording> ParseRecording(const CsvTable& table) {
  Recording rec;
  rec.source = table.source();
  auto t_column = table.Column("t");
  if (!t_column) return table.MissingColumn("t");
  std::array<std::size_t, kGaugeCount> s_columns{};
  for (int g = 0; g < kGaugeCount; ++g) {
    auto c = table.Column(GaugeColumn(g));
    if (!c) return table.MissingColumn(GaugeColumn(g));
    s_columns[g] = *c;
  }
  auto b_columns = GroupColumns<kLowerChannelCount>(table, LowerColumn);
  if (!b_columns.ok()) return b_columns.status();
  auto x_columns = GroupColumns<kChannelCount>(table, FaceColumn);
  if (!x_columns.ok()) return x_columns.status();

  const std::size_t rows = table.row_count();
  rec.time_s.resize(rows);
  rec.line.resize(rows);
  rec.volts.resize(rows);
  if (b_columns->has_value()) rec.lower.resize(rows);
  if (x_columns->has_value()) rec.face.resize(rows);
  for (std::size_t r = 0; r < rows; ++r) {
    auto t = table.Number(r, *t_column);
    if (!t.ok()) return t.status();
    if (r > 0 && !(*t > rec.time_s[r - 1])) {
      return Status::Error(table.Where(r, *t_column) + ": time must increase, got " +
                           table.Cell(r, *t_column) + " after " + table.Cell(r - 1, *t_column));
    }
    rec.time_s[r] = *t;
    rec.line[r] = table.LineOf(r);
    for (int g = 0; g < kGaugeCount; ++g) {
      auto v = table.Number(r, s_columns[g]);
      if (!v.ok()) return v.status();
      rec.volts[r](g) = *v;
    }
    if (b_columns->has_value()) {
      for (int i = 0; i < kLowerChannelCount; ++i) {
        auto v = table.Number(r, (**b_columns)[i]);
        if (!v.ok()) return v.status();
        rec.lower[r](i) = *v;
      }
    }
    if (x_columns->has_value()) {
      for (int i = 0; i < kChannelCount; ++i) {
        auto v = table.Number(r, (**x_columns)[i]);
        if (!v.ok()) return v.status();
        rec.face[r](i) = *v;
      }
    }
  }
  return rec;
}

Result<Recording> LoadRecording(const std::filesystem::path& path) {
  auto table = CsvTable::Load(path);
  if (!table.ok()) return table.status();
  return ParseRecording(*table);
}

std::string FormatRecording(const Recording& recording) {
  FACECAST_CHECK(recording.volts.size() == recording.size());
  FACECAST_CHECK(recording.lower.empty() || recording.lower.size() == recording.size());
  FACECAST_CHECK(recording.face.empty() || recording.face.size() == recording.size());
  std::string out = "t";
  for (int g = 0; g < kGaugeCount; ++g) out.append(",").append(GaugeColumn(g));
  if (recording.has_lower()) {
    for (int i = 0; i < kLowerChannelCount; ++i) out.append(",").append(LowerColumn(i));
  }
  if (recording.has_face()) {
    for (int i = 0; i < kChannelCount; ++i) out.append(",").append(FaceColumn(i));
  }
  out.push_back('\n');
  out.reserve(out.size() * (recording.size() + 1));
  for (std::size_t r = 0; r < recording.size(); ++r) {
    AppendNumber(&out, recording.time_s[r]);
    for (int g = 0; g < kGaugeCount; ++g) {
      out.push_back(',');
      AppendNumber(&out, recording.volts[r](g));
    }
    if (recording.has_lower()) {
      for (int i = 0; i < kLowerChannelCount; ++i) {
        out.push_back(',');
        AppendNumber(&out, recording.lower[r](i));
      }
    }
    if (recording.has_face()) {
      for (int i = 0; i < kChannelCount; ++i) {
        out.push_back(',');
        AppendNumber(&out, recording.face[r](i));
      }
    }
    out.push_back('\n');
  }
  return out;
}

Status SaveRecording(const std::filesystem::path& path, const Recording& recording) {
  return WriteFileAtomically(path, FormatRecording(recording));
}

}  // namespace facecast::capture::strain
