#include "facecast/shared/cli.h"

#include <cstdio>

namespace facecast {

int Fail(const char* program, std::string_view reason, int code) {
  // fwrite, not "%.*s": printf stops at a NUL inside the view.
  std::fprintf(stderr, "%s: ", program);
  std::fwrite(reason.data(), 1, reason.size(), stderr);
  std::fputc('\n', stderr);
  return code;
}

}  // namespace facecast
