// Fuzz target for the serial line parser: any byte string parses or is rejected, never read out of
// bounds; whatever parses formats back to a line that parses to the same values. An input that
// starts with '#' is a line body the target seals with its correct CRC first, so that mutations
// reach the field parsers instead of stopping at the checksum.
#include <array>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include "facecast/capture/strain/serial_line.h"

using facecast::capture::strain::SerialLine;
using facecast::capture::strain::SerialLineError;
using facecast::capture::strain::SerialLineKind;

std::vector<std::vector<std::uint8_t>> FuzzSeeds() {
  std::vector<std::vector<std::uint8_t>> seeds;
  for (const std::string_view text :
       {std::string_view("$FCS,1234,5678901,0,1,-1,8388607,-8388608,1000,-1000,123456*8314"),
        std::string_view("$FCH,1,8,1.53668,80*494D"),
        std::string_view("#FCS,4294967295,18446744073709551615,-8388608,8388607,0,0,0,0,0,0"),
        std::string_view("#FCH,1,8,1e-3,100000")}) {
    seeds.emplace_back(text.begin(), text.end());
  }
  return seeds;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::string sealed;
  std::string_view text(reinterpret_cast<const char*>(data), size);
  if (!text.empty() && text.front() == '#') {
    const std::string_view body = text.substr(1);
    char crc[8];
    std::snprintf(crc, sizeof crc, "*%04X",
                  facecast::capture::strain::SerialCrc16({body.data(), body.size()}));
    sealed = "$" + std::string(body) + crc;
    text = sealed;
  }
  SerialLine line;
  if (facecast::capture::strain::ParseSerialLine(text, &line) != SerialLineError::kOk) return 0;
  std::array<char, facecast::capture::strain::kMaxSerialLine> again{};
  const std::size_t n =
      line.kind == SerialLineKind::kSample
          ? facecast::capture::strain::FormatSerialSample(line.sequence, line.device_time_us,
                                                          line.codes, again)
          : facecast::capture::strain::FormatSerialHeader(line.lsb_nv, line.rate_hz, again);
  if (n < 2) std::abort();
  SerialLine reparsed;
  if (facecast::capture::strain::ParseSerialLine({again.data(), n - 2}, &reparsed) !=
      SerialLineError::kOk) {
    std::abort();
  }
  if (reparsed.kind != line.kind) std::abort();
  if (line.kind == SerialLineKind::kSample &&
      (reparsed.sequence != line.sequence || reparsed.device_time_us != line.device_time_us ||
       reparsed.codes != line.codes)) {
    std::abort();
  }
  if (line.kind == SerialLineKind::kHeader &&
      (reparsed.rate_hz != line.rate_hz ||
       std::abs(reparsed.lsb_nv - line.lsb_nv) > 1e-8 * line.lsb_nv)) {
    std::abort();
  }
  return 0;
}
