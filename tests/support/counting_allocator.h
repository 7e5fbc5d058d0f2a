// For tests that prove a hot path allocates nothing: link the object library
// facecast_counting_allocator into the test binary (LIBS in facecast_add_gtest) and it replaces the
// global operator new/delete with ones that count. One per binary; it counts every thread.
//
//   const long before = facecast::testing::AllocationCount();
//   RunTheHotPath();
//   EXPECT_EQ(facecast::testing::AllocationCount() - before, 0);
#pragma once

namespace facecast::testing {

// Calls of any global operator new (scalar or array, throwing or nothrow; not the over-aligned
// forms, which stay the library's own pair) since the process started.
long AllocationCount();

}  // namespace facecast::testing
