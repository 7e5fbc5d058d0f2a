#include "facecast/shared/progress.h"

#include <gtest/gtest.h>
#include <pty.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <string>

namespace facecast {
namespace {

using namespace std::chrono_literals;

std::string Contents(std::FILE* f) {
  std::fflush(f);
  std::rewind(f);
  std::string text;
  char buffer[256];
  std::size_t n = 0;
  while ((n = std::fread(buffer, 1, sizeof buffer, f)) > 0) text.append(buffer, n);
  return text;
}

TEST(ProgressLine, IntoAFileWritesWholeLinesAtMostOncePerInterval) {
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  {
    ProgressLine progress(f, 1s);
    EXPECT_FALSE(progress.terminal());  // A regular file is no terminal.
    const auto t0 = ProgressLine::Clock::now();
    progress.UpdateAt(t0, "frame %d", 1);           // The first is always shown.
    progress.UpdateAt(t0 + 300ms, "frame %d", 2);   // Within the interval: dropped.
    progress.UpdateAt(t0 + 999ms, "frame %d", 3);   // Still within.
    progress.UpdateAt(t0 + 1200ms, "frame %d", 4);  // A second on: shown.
    progress.UpdateAt(t0 + 1300ms, "frame %d", 5);  // Dropped again...
    progress.Finish("done, %d frames", 5);          // ...but the final state always is.
  }
  const std::string text = Contents(f);
  std::fclose(f);
  EXPECT_EQ(text, "frame 1\nframe 4\ndone, 5 frames\n");
  EXPECT_EQ(text.find('\r'), std::string::npos);
}

TEST(ProgressLine, OnATerminalRedrawsInPlaceAndEndsTheLine) {
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  {
    ProgressLine progress(f, 1s, /*terminal=*/true);
    const auto t0 = ProgressLine::Clock::now();
    progress.UpdateAt(t0, "frame 1");
    progress.UpdateAt(t0 + 10ms, "frame 2");  // A terminal shows every update.
  }                                           // Destroyed with the line open: it ends it.
  const std::string text = Contents(f);
  std::fclose(f);
  EXPECT_EQ(text, "\rframe 1\033[K\rframe 2\033[K\n");
}

TEST(ProgressLine, FindsARealPseudoTerminalByItself) {
  int master = -1, slave = -1;
  ASSERT_EQ(openpty(&master, &slave, nullptr, nullptr, nullptr), 0);
  std::FILE* tty = fdopen(slave, "w");
  ASSERT_NE(tty, nullptr);
  {
    ProgressLine progress(tty);
    EXPECT_TRUE(progress.terminal());
    progress.Finish("ok");
  }
  std::fclose(tty);
  char buffer[64] = {};
  const ssize_t n = read(master, buffer, sizeof buffer - 1);
  close(master);
  ASSERT_GT(n, 0);
  EXPECT_EQ(std::string(buffer, static_cast<std::size_t>(n)).rfind("\rok", 0), 0u);
}

}  // namespace
}  // namespace facecast
