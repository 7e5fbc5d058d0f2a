// Fuzz target for the acquisition datagram: any byte string decodes or is rejected, never read out
// of bounds; whatever decodes re-encodes to the same bytes.
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "facecast/capture/strain/datagram.h"

using facecast::capture::strain::DatagramError;
using facecast::capture::strain::kDatagramSize;
using facecast::capture::strain::StrainDatagram;

std::vector<std::vector<std::uint8_t>> FuzzSeeds() {
  StrainDatagram d;
  d.sequence = 77;
  d.device_time_us = 123456789;
  d.codes = {0, -1, 1, 8388607, -8388608, 4242, -4242, 100};
  std::vector<std::uint8_t> bytes(kDatagramSize);
  facecast::capture::strain::EncodeDatagram(
      d, std::span<std::uint8_t, kDatagramSize>(bytes.data(), kDatagramSize));
  return {bytes};
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  StrainDatagram d;
  if (facecast::capture::strain::DecodeDatagram({data, size}, &d) != DatagramError::kOk) return 0;
  std::uint8_t again[kDatagramSize];
  facecast::capture::strain::EncodeDatagram(d, again);
  if (size != kDatagramSize || std::memcmp(again, data, kDatagramSize) != 0) std::abort();
  return 0;
}
