// The hot paths allocate nothing: per-sample mapping and per-datagram receiving. Every heap
// allocation in this binary goes through the counting malloc below (operator new calls malloc, and
// so does Eigen), so the count is the truth, whatever allocated.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>

#include "facecast/capture/strain/acquisition.h"
#include "facecast/capture/strain/pipeline.h"
#include "facecast/capture/strain/simulator.h"

namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};
}  // namespace

// AddressSanitizer owns malloc itself (the `dev` preset): replacing it there would hand ASan blocks
// it never allocated, so the sanitizer build skips these tests and the Release build runs them.
#if defined(__SANITIZE_ADDRESS__)
#define FACECAST_COUNTING_MALLOC 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define FACECAST_COUNTING_MALLOC 0
#endif
#endif
#ifndef FACECAST_COUNTING_MALLOC
#define FACECAST_COUNTING_MALLOC 1
extern "C" void* __libc_malloc(std::size_t size);  // glibc's own allocator.
extern "C" void* malloc(std::size_t size) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1);
  return __libc_malloc(size);
}
#endif

namespace facecast::capture::strain {
namespace {

#define SKIP_WITHOUT_COUNTING_MALLOC() \
  if (!FACECAST_COUNTING_MALLOC) GTEST_SKIP() << "malloc is AddressSanitizer's in this build"

class CountAllocations {
 public:
  CountAllocations() {
    g_allocations = 0;
    g_counting = true;
  }
  ~CountAllocations() { g_counting = false; }
  long count() const { return g_allocations.load(); }
};

TEST(Allocation, CountingWorks) {
  SKIP_WITHOUT_COUNTING_MALLOC();
  CountAllocations counter;
  void* volatile p = std::malloc(16);
  std::free(p);
  EXPECT_EQ(counter.count(), 1);
}

TEST(Allocation, OnlineMappingAllocatesNothing) {
  SKIP_WITHOUT_COUNTING_MALLOC();
  SimulatorOptions o;
  const SimulatedHeadset headset(o);
  const Recording train = headset.Record(FreePerformance(30, 100, 1), 1);
  const Recording ref = headset.Record(ExpressionSequence(100, 2), 2);
  auto trained = TrainUserModel(train, ref, {});
  ASSERT_TRUE(trained.ok()) << trained.message();
  auto cal = CalibrateWearing(trained->model, ref, {});
  ASSERT_TRUE(cal.ok()) << cal.message();
  const OnlineMapper mapper(trained->model, &cal->calibration);
  FaceVector x;
  double sum = 0;
  long count = 0;
  {
    CountAllocations counter;
    for (std::size_t i = 0; i < train.size(); ++i) {
      mapper.Map(train.volts[i], train.lower[i], &x);
      sum += x.sum();
    }
    count = counter.count();
  }
  EXPECT_EQ(count, 0);
  EXPECT_GT(sum, 0.0);
}

TEST(Allocation, ReceivingDatagramsAllocatesNothing) {
  SKIP_WITHOUT_COUNTING_MALLOC();
  auto receiver = StrainReceiver::Open({});
  ASSERT_TRUE(receiver.ok()) << receiver.message();
  auto sender = StrainSender::Open("127.0.0.1:" + std::to_string((*receiver)->port()), {});
  ASSERT_TRUE(sender.ok()) << sender.message();
  StrainSample s;
  const GaugeVector v = GaugeVector::Constant(1e-4);
  int received = 0;
  long count = 0;
  {
    CountAllocations counter;
    for (int i = 0; i < 200; ++i) {
      (void)(*sender)->Send(i, v);
      if ((*receiver)->Receive(std::chrono::milliseconds(500), &s)) ++received;
    }
    count = counter.count();
  }
  EXPECT_EQ(count, 0);
  EXPECT_EQ(received, 200);
}

}  // namespace
}  // namespace facecast::capture::strain
