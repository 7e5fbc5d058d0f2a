// Playback of a coefficient CSV without a server: the `t` + `x.<name>` format that the strain
// capture writes (one row per frame; `t` in seconds, strictly increasing; `x.<name>` a channel
// weight with <name> any spelling FindChannel accepts). Other columns are ignored; channels the
// file lacks stay at 0 and are listed by has_channel().
//
// A file without `x.` columns and without `t` is read as an ARKit curve export instead
// (shared/arkit_curves.h: Live Link Face's CSV, or `time,<names>` such as Face Cap's), so recorded
// takes play too; rows where such a take lost tracking hold the last tracked weights.
//
// Sample() interpolates linearly between rows and allocates nothing.
#pragma once

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include "facecast/shared/arkit_curves.h"
#include "facecast/shared/channels.h"
#include "facecast/shared/csv.h"
#include "facecast/shared/status.h"

namespace facecast::viewer {

using ChannelWeights = facecast::ChannelWeights;  // shared/arkit_curves.h

class CoeffPlayback {
 public:
  static Result<CoeffPlayback> Load(const std::filesystem::path& path);
  // `source` names the text in errors.
  static Result<CoeffPlayback> Parse(std::string_view text, const std::string& source);

  double start_time() const { return times_.front(); }
  double end_time() const { return times_.back(); }
  double duration() const { return times_.back() - times_.front(); }
  std::size_t row_count() const { return times_.size(); }
  bool has_channel(int channel) const { return present_[static_cast<std::size_t>(channel)]; }

  // The weights at `seconds` after the first row; with `loop` time wraps over the duration, else it
  // holds the last row. Channels absent from the file are 0.
  void Sample(double seconds, bool loop, ChannelWeights* out) const;

 private:
  static Result<CoeffPlayback> FromTable(const CsvTable& table);
  static Result<CoeffPlayback> FromAnyTable(const CsvTable& table);
  std::vector<double> times_;
  std::vector<ChannelWeights> rows_;
  std::array<bool, kChannelCount> present_{};
};

}  // namespace facecast::viewer
