// Jitter buffer: order, loss, duplicates, clock skew, adaptive delay, hold/fade, slerp.
// Ground truth: weights[1] is a linear function of the sender's capture time, so interpolation
// between any two received frames (across gaps too) must reproduce it exactly at the sampled
// capture time.
#include "facecast/client/jitter_buffer.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>

namespace facecast::client {
namespace {

constexpr std::uint64_t kSenderOffset = 5'000'000'000ull;  // Sender clock far from ours.

float Truth(double capture_us) { return static_cast<float>((capture_us - kSenderOffset) * 1e-7); }

Frame MakeFrame(std::uint32_t seq, std::uint64_t capture_us) {
  Frame f;
  f.sequence = seq;
  f.capture_time_us = capture_us;
  f.weights[1] = Truth(static_cast<double>(capture_us));
  f.confidence = 1.0f;
  return f;
}

// Feeds `n` frames at `period_us`; arrival = true send time + base + jitter(rng); skips frames for
// which `drop` says so; returns the arrival time of the last one.
struct Feed {
  double skew = 0.0;  // Sender clock rate error (0.001 = 0.1 % fast).
  std::uint64_t period_us = 10'000;
  std::uint64_t base_transit_us = 20'000;
  std::uint64_t jitter_us = 0;
  double loss = 0.0;
  double duplicate = 0.0;
};

TEST(JitterBuffer, InOrderInterpolatesExactly) {
  JitterBuffer b;
  Frame out;
  EXPECT_FALSE(b.Sample(1000, &out));
  for (std::uint32_t i = 0; i < 100; ++i) {
    const std::uint64_t t = 1'000'000 + i * 10'000ull;
    ASSERT_TRUE(b.Insert(MakeFrame(i, kSenderOffset + t), t + 20'000));
  }
  const std::uint64_t last_arrival = 1'000'000 + 99 * 10'000ull + 20'000;
  int interpolated = 0;
  for (std::uint64_t now = last_arrival - 200'000; now <= last_arrival; now += 3'333) {
    SampleState s;
    ASSERT_TRUE(b.Sample(now, &out, &s));
    EXPECT_NEAR(out.weights[1], Truth(static_cast<double>(out.capture_time_us)), 2e-6);
    interpolated += s == SampleState::kInterpolated;
  }
  EXPECT_GT(interpolated, 55);  // All of them but possibly the very newest.
  // Playout delay is within bounds and close to 1.5 frame intervals (no jitter here).
  EXPECT_GE(b.delay_us(), 15'000 * 0.9);
  EXPECT_NEAR(b.interval_us(), 10'000, 1);
}

void RunStream(const Feed& feed, unsigned seed, int frames, JitterBuffer* b, int* interpolated,
               int* samples, double* max_error, std::uint64_t* dups) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  struct Arrival {
    std::uint64_t at;
    Frame f;
  };
  std::vector<Arrival> arrivals;
  for (int i = 0; i < frames; ++i) {
    const std::uint64_t true_t = 1'000'000 + static_cast<std::uint64_t>(i) * feed.period_us;
    const std::uint64_t capture =
        kSenderOffset + static_cast<std::uint64_t>(true_t * (1.0 + feed.skew));
    if (u(rng) < feed.loss) continue;
    const int copies = u(rng) < feed.duplicate ? 2 : 1;
    for (int c = 0; c < copies; ++c) {
      const std::uint64_t j = feed.jitter_us ? rng() % feed.jitter_us : 0;
      arrivals.push_back(
          {true_t + feed.base_transit_us + j, MakeFrame(static_cast<std::uint32_t>(i), capture)});
    }
  }
  std::stable_sort(arrivals.begin(), arrivals.end(),
                   [](const Arrival& a, const Arrival& b2) { return a.at < b2.at; });
  // Interleave inserts with samples every 11 ms of local time.
  std::size_t next = 0;
  *interpolated = *samples = 0;
  *max_error = 0;
  const std::uint64_t start = arrivals.front().at, end = arrivals.back().at;
  for (std::uint64_t now = start; now <= end; now += 1'000) {
    while (next < arrivals.size() && arrivals[next].at <= now) {
      b->Insert(arrivals[next].f, arrivals[next].at);
      ++next;
    }
    if (now - start < 1'000'000 || (now - start) % 11'000 != 0) continue;  // 1 s warm-up.
    Frame out;
    SampleState s;
    ASSERT_TRUE(b->Sample(now, &out, &s));
    ++*samples;
    if (s == SampleState::kInterpolated) {
      ++*interpolated;
      *max_error = std::max<double>(
          *max_error, std::abs(out.weights[1] - Truth(static_cast<double>(out.capture_time_us))));
    }
  }
  *dups = b->stats().duplicates;
}

TEST(JitterBuffer, LossReorderAndDuplicatesKeepTheStreamContinuous) {
  const unsigned seed = 20261213;
  std::printf("seed %u\n", seed);
  Feed feed;
  feed.loss = 0.2;
  feed.duplicate = 0.2;
  feed.jitter_us = 30'000;  // Up to 3 frame periods: heavy reordering.
  JitterBuffer b;
  int interpolated, samples;
  double max_error;
  std::uint64_t dups;
  RunStream(feed, seed, 1000, &b, &interpolated, &samples, &max_error, &dups);
  EXPECT_GT(samples, 700);
  EXPECT_GE(interpolated, samples * 98 / 100) << "the playout ran dry";
  EXPECT_LT(max_error, 2e-6);
  EXPECT_GT(dups, 100u);  // ~20% of 800 delivered frames were duplicated, each rejected once.
  EXPECT_GT(b.delay_us(), 30'000);  // Adapted to the jitter.
}

TEST(JitterBuffer, DelayAdaptsToJitter) {
  int interpolated, samples;
  double max_error;
  std::uint64_t dups;
  Feed calm;
  calm.jitter_us = 1'000;
  JitterBuffer a;
  RunStream(calm, 1, 600, &a, &interpolated, &samples, &max_error, &dups);
  Feed rough;
  rough.jitter_us = 40'000;
  JitterBuffer b;
  RunStream(rough, 1, 600, &b, &interpolated, &samples, &max_error, &dups);
  EXPECT_LT(a.delay_us(), 20'000);
  EXPECT_GT(b.delay_us(), 2 * a.delay_us());
  EXPECT_GE(interpolated, samples * 98 / 100);
}

TEST(JitterBuffer, FollowsClockSkew) {
  // Sender clock 0.2 % fast (2 ms per second): over 30 s the offset drifts by 60 ms.
  for (double skew : {0.002, -0.002}) {
    Feed feed;
    feed.skew = skew;
    feed.jitter_us = 5'000;
    JitterBuffer b;
    int interpolated, samples;
    double max_error;
    std::uint64_t dups;
    RunStream(feed, 7, 3000, &b, &interpolated, &samples, &max_error, &dups);
    EXPECT_GE(interpolated, samples * 98 / 100) << "skew " << skew;
    EXPECT_LT(max_error, 2e-6);
  }
}

TEST(JitterBuffer, HoldThenFadeToNeutral) {
  JitterOptions o;
  o.hold_ms = 100;
  o.fade_ms = 200;
  JitterBuffer b(o);
  for (std::uint32_t i = 0; i < 50; ++i) {
    Frame f = MakeFrame(i, kSenderOffset + i * 10'000ull);
    f.weights[5] = 0.8f;
    b.Insert(f, i * 10'000ull + 20'000);
  }
  // The newest frame's time in local terms: capture 490 ms, played at arrival-transit+delay.
  const double newest_local = 490'000 + 20'000 + b.delay_us();
  Frame out;
  SampleState s;
  ASSERT_TRUE(b.Sample(static_cast<std::uint64_t>(newest_local + 50'000), &out, &s));
  EXPECT_EQ(s, SampleState::kHeld);
  EXPECT_FLOAT_EQ(out.weights[5], 0.8f);
  ASSERT_TRUE(b.Sample(static_cast<std::uint64_t>(newest_local + 200'000), &out, &s));
  EXPECT_EQ(s, SampleState::kFading);
  EXPECT_NEAR(out.weights[5], 0.4f, 0.01f);  // Halfway through the fade.
  EXPECT_NEAR(out.confidence, 0.5f, 0.02f);
  ASSERT_TRUE(b.Sample(static_cast<std::uint64_t>(newest_local + 400'000), &out, &s));
  EXPECT_EQ(s, SampleState::kNeutral);
  EXPECT_EQ(out.weights[5], 0.0f);
  EXPECT_EQ(out.confidence, 0.0f);
}

TEST(JitterBuffer, SenderRestartResetsTheBuffer) {
  JitterBuffer b;
  for (std::uint32_t i = 1000; i < 1100; ++i)
    b.Insert(MakeFrame(i, kSenderOffset + i * 10'000ull), i * 10'000ull);
  // The sender restarts: sequence from 0, capture times go on.
  EXPECT_TRUE(b.Insert(MakeFrame(0, kSenderOffset + 1200 * 10'000ull), 1200 * 10'000ull));
  EXPECT_EQ(b.stats().resets, 1u);
  // A stale straggler from before the restart with an old sequence is rejected.
  EXPECT_FALSE(b.Insert(MakeFrame(900, kSenderOffset + 900 * 10'000ull), 1201 * 10'000ull));
  Frame out;
  ASSERT_TRUE(b.Sample(1201 * 10'000ull, &out));
  EXPECT_EQ(out.sequence, 0u);
}

TEST(JitterBuffer, SlerpMatchesEigen) {
  std::mt19937 rng(99);
  std::normal_distribution<float> n(0, 1);
  for (int i = 0; i < 500; ++i) {
    Eigen::Quaternionf qa(n(rng), n(rng), n(rng), n(rng)), qb(n(rng), n(rng), n(rng), n(rng));
    qa.normalize();
    qb.normalize();
    const float t = static_cast<float>(i % 11) / 10.0f;
    const Eigen::Quaternionf ref = qa.slerp(t, qb);
    const auto got = Slerp({qa.w(), qa.x(), qa.y(), qa.z()}, {qb.w(), qb.x(), qb.y(), qb.z()}, t);
    const float dot = got[0] * ref.w() + got[1] * ref.x() + got[2] * ref.y() + got[3] * ref.z();
    EXPECT_NEAR(std::abs(dot), 1.0f, 1e-5f) << "i=" << i;
  }
}

TEST(JitterBuffer, InterpolatesHeadPose) {
  JitterBuffer b;
  Frame f0 = MakeFrame(0, kSenderOffset), f1 = MakeFrame(1, kSenderOffset + 100'000);
  f1.head.position_m = {1.0f, 2.0f, -3.0f};
  const float h = std::sqrt(0.5f);
  f1.head.rotation_wxyz = {h, 0.0f, h, 0.0f};  // 90 degrees about y.
  b.Insert(f0, 20'000);
  b.Insert(f1, 120'000);
  // Find the local time that maps to capture 50 ms: mapping is local - 20 ms - delay.
  const std::uint64_t now = static_cast<std::uint64_t>(50'000 + 20'000 + b.delay_us());
  Frame out;
  SampleState s;
  ASSERT_TRUE(b.Sample(now, &out, &s));
  ASSERT_EQ(s, SampleState::kInterpolated);
  const double alpha = (static_cast<double>(out.capture_time_us - kSenderOffset)) / 100'000.0;
  EXPECT_NEAR(out.head.position_m[0], alpha, 1e-4);
  EXPECT_NEAR(out.head.position_m[2], -3 * alpha, 1e-4);
  // Slerp about one axis: the angle is alpha * 90 degrees.
  const double angle = 2 * std::acos(std::clamp<double>(out.head.rotation_wxyz[0], -1, 1));
  EXPECT_NEAR(angle, alpha * M_PI / 2, 1e-3);
}

}  // namespace
}  // namespace facecast::client
