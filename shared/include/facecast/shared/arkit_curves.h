// Recorded ARKit blendshape curves, as the simulators' performances: the two formats people have.
//
// 1. Live Link Face's CSV export: `Timecode,BlendShapeCount,<52 PascalCase ARKit
// names>,HeadYaw,...`.
//    Timecode is HH:MM:SS:FF.fff on a 60 fps base. A row with BlendShapeCount 0 or fewer cells than
//    the header (`<timecode>,0`) means tracking was lost: it is kept, marked untracked, and holds
//    the weights of the last tracked row (neutral before the first).
// 2. A plain `time,<names>` CSV (seconds), e.g. Face Cap's export; `t` is accepted for `time`, so
// the
//    project's own `t,x.<name>` recordings load too.
// Column names are matched to the 28 channels with FindChannel (any ARKit spelling); columns that
// are not channels (eyes, tongue, head angles) are ignored. Times are shifted to start at 0 and
// must not decrease.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "facecast/shared/channels.h"
#include "facecast/shared/csv.h"
#include "facecast/shared/status.h"

namespace facecast {

using ChannelWeights = std::array<float, kChannelCount>;

struct ArkitCurves {
  std::string source;
  std::vector<double> time_s;                 // Ascending, time_s[0] == 0.
  std::vector<ChannelWeights> weights;        // Per row, in kChannels order, clamped to [0, 1].
  std::vector<std::uint8_t> tracked;          // Per row: 0 where the source lost tracking.
  std::array<bool, kChannelCount> present{};  // Channels the file had a column for.

  double duration_s() const { return time_s.empty() ? 0.0 : time_s.back(); }
  // Weights at time t by linear interpolation between rows; held at the ends. Allocation-free.
  void Sample(double t, ChannelWeights* out) const;
};

Result<ArkitCurves> ParseArkitCurves(const CsvTable& table);
Result<ArkitCurves> LoadArkitCurves(const std::filesystem::path& path);

}  // namespace facecast
