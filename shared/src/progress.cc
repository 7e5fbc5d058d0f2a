#include "facecast/shared/progress.h"

#include <unistd.h>

#include <cstdarg>

namespace facecast {

ProgressLine::ProgressLine(std::FILE* out, Clock::duration min_interval)
    : ProgressLine(out, min_interval, isatty(fileno(out)) == 1) {}

ProgressLine::ProgressLine(std::FILE* out, Clock::duration min_interval, bool terminal)
    : out_(out), min_interval_(min_interval), terminal_(terminal) {}

ProgressLine::~ProgressLine() {
  if (open_) {
    std::fputc('\n', out_);
    std::fflush(out_);
  }
}

void ProgressLine::Update(const char* format, ...) {
  va_list args;
  va_start(args, format);
  Show(Clock::now(), false, format, args);
  va_end(args);
}

void ProgressLine::UpdateAt(Clock::time_point now, const char* format, ...) {
  va_list args;
  va_start(args, format);
  Show(now, false, format, args);
  va_end(args);
}

void ProgressLine::Finish(const char* format, ...) {
  va_list args;
  va_start(args, format);
  Show(Clock::now(), true, format, args);
  va_end(args);
}

void ProgressLine::Show(Clock::time_point now, bool final, const char* format, va_list args) {
  // A terminal redraws cheaply, so it gets every update; a file keeps every line it is given.
  if (!final && !terminal_ && shown_any_ && now - last_shown_ < min_interval_) return;
  char line[512];
  std::vsnprintf(line, sizeof line, format, args);
  if (terminal_) {
    // \r back to the start, the text, then clear what a longer earlier line left (ANSI EL).
    std::fprintf(out_, "\r%s\033[K%s", line, final ? "\n" : "");
    open_ = !final;
  } else {
    std::fprintf(out_, "%s\n", line);
  }
  std::fflush(out_);
  shown_any_ = true;
  last_shown_ = now;
}

}  // namespace facecast
