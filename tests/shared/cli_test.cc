#include "facecast/shared/cli.h"

#include <gtest/gtest.h>

#include <string>

namespace facecast {
namespace {

TEST(CliFailTest, PrintsProgramAndReasonToStderrAndReturnsTheCode) {
  testing::internal::CaptureStderr();
  const int code = Fail("facecast-strain", std::string("cannot read ") + "take.csv");
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "facecast-strain: cannot read take.csv\n");
  EXPECT_EQ(code, 1);

  testing::internal::CaptureStderr();
  EXPECT_EQ(Fail("facecast-track", "bad flag", 2), 2);
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "facecast-track: bad flag\n");
}

// A string_view is printed by its length, not up to a NUL: a view into a longer buffer prints
// only its own characters, and an embedded NUL does not cut the reason short.
TEST(CliFailTest, PrintsExactlyTheViewsCharacters) {
  const std::string buffer = "missing --key and more";
  testing::internal::CaptureStderr();
  Fail("p", std::string_view(buffer).substr(0, 13));
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "p: missing --key\n");

  const std::string with_nul("a\0b", 3);
  testing::internal::CaptureStderr();
  Fail("p", with_nul);
  EXPECT_EQ(testing::internal::GetCapturedStderr(), std::string("p: a\0b\n", 7));
}

}  // namespace
}  // namespace facecast
