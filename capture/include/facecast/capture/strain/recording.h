// Recordings of the upper-face capture (format in capture/strain/README.md):
// CSV with a header row; `t` (seconds, strictly increasing) and `s0`…`s7` (bridge output, volts)
// are required; `b.<name>` (the 20 lower-face channels as the RGB-D camera tracked them) and
// `x.<name>` (all 28 channels: ground truth during training) are optional, but a group that is
// present must be complete. Columns may come in any order; unknown columns are ignored. A missing
// required column, a non-number or a NaN is an error naming the file, line and column.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "facecast/capture/strain/types.h"
#include "facecast/shared/csv.h"
#include "facecast/shared/status.h"

namespace facecast::capture::strain {

struct Recording {
  std::string source;  // File name, for messages.
  std::vector<double> time_s;
  std::vector<GaugeVector> volts;  // s0…s7 per row.
  std::vector<LowerVector> lower;  // b.<name> per row; empty when the file has none.
  std::vector<FaceVector> face;    // x.<name> per row; empty when the file has none.
  std::vector<int> line;           // 1-based source line per row; empty when built in memory.

  std::size_t size() const { return time_s.size(); }
  bool has_lower() const { return !lower.empty(); }
  bool has_face() const { return !face.empty(); }
  // Mean sample rate in Hz (0 for fewer than two rows).
  double rate_hz() const;
  // "SOURCE:LINE" (or "SOURCE: row R" without line numbers), for messages about row r.
  std::string Where(std::size_t r) const;
};

// Column names: "s3", "b.jawOpen", "x.browInnerUp".
std::string GaugeColumn(int gauge);
std::string LowerColumn(
    int lower_index);  // lower_index in [0, 20): channel kFirstLowerChannel + i.
std::string FaceColumn(int channel);

Result<Recording> ParseRecording(const CsvTable& table);
Result<Recording> LoadRecording(const std::filesystem::path& path);
// The CSV text: t, s0..s7, then b.* and x.* when present. Numbers round-trip exactly (%.17g).
std::string FormatRecording(const Recording& recording);
Status SaveRecording(const std::filesystem::path& path, const Recording& recording);

}  // namespace facecast::capture::strain
