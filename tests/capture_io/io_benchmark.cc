// Benchmarks of the live inputs' per-sample work: parsing one serial line (with a sscanf parse of
// the same line as the baseline), its CRC alone, one line end to end through a pseudo-terminal and
// SerialStrainReader (write + poll + read + parse), and decoding one pose datagram.
//   build/bin/capture_io_benchmark --benchmark_repetitions=5 --benchmark_report_aggregates_only
#include <benchmark/benchmark.h>

#include <array>
#include <cstdio>
#include <string>

#include "facecast/capture/pose/datagram.h"
#include "facecast/capture/strain/serial_board.h"
#include "facecast/capture/strain/serial_line.h"
#include "facecast/capture/strain/serial_reader.h"
#include "facecast/shared/log.h"

namespace facecast::capture {
namespace {

const std::string& TypicalLine() {
  static const std::string line = [] {
    std::array<char, strain::kMaxSerialLine> buffer{};
    const std::size_t n = strain::FormatSerialSample(
        123456, 1234567890, {-151234, 20456, 3345, -4012, 512345, -60001, 7123, -812345}, buffer);
    return std::string(buffer.data(), n - 2);  // Without CR LF.
  }();
  return line;
}

void ParseSerialLineBenchmark(benchmark::State& state) {
  const std::string& line = TypicalLine();
  strain::SerialLine out;
  for (auto _ : state) {
    benchmark::DoNotOptimize(strain::ParseSerialLine(line, &out));
    benchmark::DoNotOptimize(out);
  }
}
BENCHMARK(ParseSerialLineBenchmark);

// Baseline: the fields by sscanf, with no CRC and no range checks.
void ParseSerialLineSscanfBaselineBenchmark(benchmark::State& state) {
  const std::string& line = TypicalLine();
  unsigned sequence = 0;
  unsigned long long time = 0;
  int c[8];
  unsigned crc = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(std::sscanf(line.c_str(), "$FCS,%u,%llu,%d,%d,%d,%d,%d,%d,%d,%d*%4x",
                                         &sequence, &time, &c[0], &c[1], &c[2], &c[3], &c[4], &c[5],
                                         &c[6], &c[7], &crc));
    benchmark::DoNotOptimize(c);
  }
}
BENCHMARK(ParseSerialLineSscanfBaselineBenchmark);

void SerialCrc16Benchmark(benchmark::State& state) {
  const std::string& line = TypicalLine();
  for (auto _ : state) {
    benchmark::DoNotOptimize(strain::SerialCrc16({line.data() + 1, line.size() - 6}));
  }
}
BENCHMARK(SerialCrc16Benchmark);

// One sample through a real pty: the board writes a line, the reader polls, reads and parses it.
void SerialLineThroughPtyBenchmark(benchmark::State& state) {
  SetLogLevel(LogLevel::kError);
  auto board = strain::SimulatedSerialBoard::Open({});
  strain::SerialReaderOptions options;
  options.path = (*board)->device_path();
  auto reader = strain::SerialStrainReader::Open(options);
  const strain::GaugeVector volts = strain::GaugeVector::Constant(1e-3);
  strain::StrainSample sample;
  std::uint64_t t = 0;
  for (auto _ : state) {
    (void)(*board)->SendSample(t += 10000, volts);
    if (!(*reader)->Receive(std::chrono::milliseconds(1000), &sample)) {
      state.SkipWithError("no sample");
      break;
    }
  }
}
BENCHMARK(SerialLineThroughPtyBenchmark);

void DecodePoseDatagramBenchmark(benchmark::State& state) {
  pose::PoseDatagram d;
  d.position = {0.1f, 1.6f, -0.3f};
  std::array<std::uint8_t, pose::kPoseDatagramSize> bytes{};
  pose::EncodePoseDatagram(d, bytes);
  pose::PoseDatagram out;
  for (auto _ : state) {
    benchmark::DoNotOptimize(pose::DecodePoseDatagram(bytes, &out));
    benchmark::DoNotOptimize(out);
  }
}
BENCHMARK(DecodePoseDatagramBenchmark);

}  // namespace
}  // namespace facecast::capture

BENCHMARK_MAIN();
