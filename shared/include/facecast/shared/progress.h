// A progress line for long work (tracking a sequence, training, calibrating) that reads well both
// on a terminal and in a log file.
//
// On a terminal the line is redrawn in place (`\r`, cleared to the end) as often as Update is
// called, and Finish ends it with a newline. Into a file or a pipe every shown update is a whole
// line, and at most one per `min_interval` is shown (the first always is, and Finish always
// writes the final state), so a log gets a readable line a second instead of one giant line.
//
// Not thread-safe: one thread reports one piece of work. Update formats into a fixed buffer and
// allocates nothing.
#pragma once

#include <chrono>
#include <cstdio>

namespace facecast {

class ProgressLine {
 public:
  using Clock = std::chrono::steady_clock;

  // `terminal`: redraw in place; by default, whether `out` is a terminal (isatty).
  explicit ProgressLine(std::FILE* out = stderr,
                        Clock::duration min_interval = std::chrono::seconds(1));
  ProgressLine(std::FILE* out, Clock::duration min_interval, bool terminal);
  ~ProgressLine();  // Ends a line left open on a terminal.
  ProgressLine(const ProgressLine&) = delete;
  ProgressLine& operator=(const ProgressLine&) = delete;

  // printf-style; lines over 512 bytes are cut. `now` is for tests; callers use the overload.
  void Update(const char* format, ...) __attribute__((format(printf, 2, 3)));
  void UpdateAt(Clock::time_point now, const char* format, ...)
      __attribute__((format(printf, 3, 4)));
  // Writes the final state as a whole line, whatever the interval.
  void Finish(const char* format, ...) __attribute__((format(printf, 2, 3)));

  bool terminal() const { return terminal_; }

 private:
  void Show(Clock::time_point now, bool final, const char* format, va_list args);

  std::FILE* out_;
  Clock::duration min_interval_;
  bool terminal_;
  bool open_ = false;  // A terminal line without its newline yet.
  bool shown_any_ = false;
  Clock::time_point last_shown_{};
};

}  // namespace facecast
