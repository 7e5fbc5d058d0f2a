// Running facecast-capture as a user does, for the face CLI tests: the exit code and what it
// printed on stdout and stderr.
#pragma once

#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "facecast/shared/files.h"

namespace facecast::capture::face {

struct CliRun {
  int code = -1;
  std::string err;
  std::string out;
};

// $FACECAST_BIN_DIR/facecast-capture ARGS, its stdout and stderr written to DIR/out and DIR/err.
inline CliRun RunCapture(const std::filesystem::path& dir, const std::string& args) {
  const char* bin = std::getenv("FACECAST_BIN_DIR");
  const std::string cmd = std::string(bin ? bin : ".") + "/facecast-capture " + args + " >" +
                          (dir / "out").string() + " 2>" + (dir / "err").string();
  CliRun r;
  const int status = std::system(cmd.c_str());
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  auto out = ReadFile(dir / "out");
  auto err = ReadFile(dir / "err");
  r.out = out.ok() ? *out : "";
  r.err = err.ok() ? *err : "";
  return r;
}

}  // namespace facecast::capture::face
