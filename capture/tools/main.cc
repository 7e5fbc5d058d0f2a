// facecast-capture: one executable, a subcommand per capture job (see `facecast-capture --help`).
#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "command.h"

namespace facecast::capture {
namespace {

std::vector<Command>& Registry() {
  static std::vector<Command> commands;
  return commands;
}

void PrintHelp() {
  std::printf(
      "Usage: facecast-capture COMMAND [options]\n\n"
      "The capture side of a Facecast participant: strain-gauge upper face, RGB-D lower face,\n"
      "their simulators, training, calibration and evaluation. `facecast-capture COMMAND --help`\n"
      "describes each command.\n\nCommands:\n");
  std::vector<Command> sorted = Registry();
  std::sort(sorted.begin(), sorted.end(),
            [](const Command& a, const Command& b) { return a.name < b.name; });
  for (const Command& c : sorted) {
    std::printf("  %-12.*s %.*s\n", static_cast<int>(c.name.size()), c.name.data(),
                static_cast<int>(c.summary.size()), c.summary.data());
  }
}

}  // namespace

CommandRegistration::CommandRegistration(Command command) { Registry().push_back(command); }

}  // namespace facecast::capture

int main(int argc, char** argv) {
  using facecast::capture::Registry;
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h") {
    facecast::capture::PrintHelp();
    return argc < 2 ? 2 : 0;
  }
  std::string name = argv[1];
  for (const auto& command : Registry()) {
    if (command.name == name) {
      std::string program = "facecast-capture " + name;
      std::vector<char*> args(argv + 1, argv + argc);
      args[0] = program.data();
      return command.run(static_cast<int>(args.size()), args.data());
    }
  }
  std::fprintf(stderr, "facecast-capture: unknown command '%s' (see --help)\n", name.c_str());
  return 2;
}
