// Frame codec cost per frame, with a memcpy of the raw Frame as the baseline in the same run.
#include <benchmark/benchmark.h>

#include <cstring>

#include "facecast/shared/frame_codec.h"

namespace {

facecast::Frame SampleFrame() {
  facecast::Frame frame;
  frame.participant_id = 12;
  frame.sequence = 123456;
  frame.capture_time_us = 987654321012;
  for (int i = 0; i < facecast::kChannelCount; ++i) frame.weights[i] = (i % 7) / 7.0f;
  frame.head.position_m = {0.1f, 1.6f, -0.2f};
  frame.head.rotation_wxyz = {0.96f, 0.1f, 0.25f, 0.05f};
  return frame;
}

void BM_CopyRawFrame(benchmark::State& state) {
  facecast::Frame frame = SampleFrame(), out;
  for (auto _ : state) {
    std::memcpy(&out, &frame, sizeof frame);
    benchmark::DoNotOptimize(out);
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_CopyRawFrame);

void BM_EncodeFrame(benchmark::State& state) {
  facecast::Frame frame = SampleFrame();
  std::uint8_t buffer[facecast::kMaxFramePayloadBytes];
  for (auto _ : state) {
    benchmark::DoNotOptimize(facecast::EncodeFrame(frame, buffer));
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(state.iterations() * facecast::EncodeFrame(frame, buffer));
}
BENCHMARK(BM_EncodeFrame);

void BM_DecodeFrame(benchmark::State& state) {
  facecast::Frame frame = SampleFrame(), out;
  std::uint8_t buffer[facecast::kMaxFramePayloadBytes];
  std::size_t size = facecast::EncodeFrame(frame, buffer);
  for (auto _ : state) {
    benchmark::DoNotOptimize(facecast::DecodeFrame({buffer, size}, &out));
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * size));
}
BENCHMARK(BM_DecodeFrame);

}  // namespace

BENCHMARK_MAIN();
