// Subcommands of facecast-capture. Each part of capture/ registers its own from its CLI sources:
//
//   static const facecast::capture::CommandRegistration kTrain{
//       {"train", "fit the per-user model from a training recording", &RunTrain}};
//
// RunTrain(argc, argv) sees argv[0] == "facecast-capture train" and must handle --help itself
// (facecast::FlagParser does). It returns the process exit code: 0 on success, non-zero with a
// one-line reason on stderr on failure.
#pragma once

#include <string_view>

namespace facecast::capture {

struct Command {
  std::string_view name;
  std::string_view summary;
  int (*run)(int argc, char** argv);
};

struct CommandRegistration {
  explicit CommandRegistration(Command command);
};

}  // namespace facecast::capture
