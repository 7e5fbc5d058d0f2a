// Fuzz target for the text formats a user hands us: the first byte picks the parser (recording CSV,
// model file, calibration file); any text is parsed or rejected with a message, never crashes, and
// whatever parses formats back to text that parses to the same values.
// (A model seed would only exercise the checksum: mutations of it fail there, as they should.)
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "facecast/capture/strain/model.h"
#include "facecast/capture/strain/recording.h"

namespace strain = facecast::capture::strain;

std::vector<std::vector<std::uint8_t>> FuzzSeeds() {
  std::string recording =
      "t,s0,s1,s2,s3,s4,s5,s6,s7\n0,1e-4,2e-4,3e-4,4e-4,5e-4,6e-4,7e-4,8e-4\n"
      "0.01,1e-4,2e-4,3e-4,4e-4,5e-4,6e-4,7e-4,9e-4\n";
  strain::WearingCalibration cal;
  cal.model_checksum = 0x0123456789abcdefull;
  std::string calibration = strain::FormatCalibration(cal);
  std::vector<std::vector<std::uint8_t>> seeds;
  for (auto [tag, text] : {std::pair{'r', recording}, std::pair{'c', calibration}}) {
    std::vector<std::uint8_t> s{static_cast<std::uint8_t>(tag)};
    s.insert(s.end(), text.begin(), text.end());
    seeds.push_back(s);
  }
  return seeds;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  switch (data[0] % 3) {
    case 0: {
      auto table = facecast::CsvTable::Parse(text, "fuzz.csv");
      if (!table.ok()) return 0;
      auto rec = strain::ParseRecording(*table);
      if (!rec.ok()) {
        if (rec.message().empty()) std::abort();
        return 0;
      }
      auto again = facecast::CsvTable::Parse(strain::FormatRecording(*rec), "again.csv");
      if (!again.ok()) std::abort();
      auto back = strain::ParseRecording(*again);
      if (!back.ok() || back->size() != rec->size() || back->time_s != rec->time_s) std::abort();
      return 0;
    }
    case 1: {
      auto model = strain::ParseUserModel(text, "fuzz.model");
      if (!model.ok()) {
        if (model.message().empty()) std::abort();
        return 0;
      }
      auto back = strain::ParseUserModel(strain::FormatUserModel(*model), "again.model");
      if (!back.ok() || back->t != model->t || back->c != model->c) std::abort();
      return 0;
    }
    default: {
      auto cal = strain::ParseCalibration(text, "fuzz.calib");
      if (!cal.ok()) {
        if (cal.message().empty()) std::abort();
        return 0;
      }
      auto back = strain::ParseCalibration(strain::FormatCalibration(*cal), "again.calib");
      if (!back.ok() || back->transform.matrix != cal->transform.matrix) std::abort();
      return 0;
    }
  }
}
