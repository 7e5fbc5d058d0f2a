// `facecast-capture enrol-script`: the enrolment script (enrolment.h) as an ARKit curve file, so
// that the simulated headset can perform it (`simulate --curves SCRIPT.csv`), and its prompts.
#include <array>
#include <cstdio>
#include <string>

#include "command.h"
#include "facecast/capture/strain/enrolment.h"
#include "facecast/shared/channels.h"
#include "facecast/shared/cli.h"
#include "facecast/shared/files.h"
#include "facecast/shared/flags.h"

namespace facecast::capture::strain::cli {
namespace {

int RunEnrolScript(int argc, char** argv) {
  std::string out;
  EnrolmentTiming timing;
  double rate = 100, ramp = 0.4;
  bool prompts = false;
  FlagParser flags(
      argv[0], "--out SCRIPT.csv [--countdown S] [--hold S] [--rest S] [--rate HZ]",
      "Writes the enrolment script, the 20 FACS-based expressions a person performs\n"
      "once (capture/strain/README.md, \"Enrolment script\"), as a `time,<channel>`\n"
      "ARKit curve CSV: the simulated person following the prompts, for\n"
      "`simulate --curves SCRIPT.csv`. --prompts also prints the terminal prompts with\n"
      "their times on stdout.");
  flags.AddString("out", &out, "SCRIPT.csv", "curve file to write", FlagParser::kRequired);
  flags.AddDouble("countdown", &timing.countdown_s, "SECONDS", "before each hold, default 3");
  flags.AddDouble("hold", &timing.hold_s, "SECONDS", "each expression held, default 4");
  flags.AddDouble("rest", &timing.rest_s, "SECONDS", "neutral after each hold, default 1.5");
  flags.AddDouble("rate", &rate, "HZ", "rows per second, default 100");
  flags.AddDouble("ramp", &ramp, "SECONDS", "ease in and out of each pose, default 0.4");
  flags.AddBool("prompts", &prompts, "print the prompts and their times on stdout");
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  std::string why;
  if (!timing.IsValid(&why)) return Fail(argv[0], why);
  if (!(rate >= 1 && rate <= 1000)) return Fail(argv[0], "--rate must be in [1, 1000]");
  if (!(ramp >= 0 && ramp <= timing.rest_s)) {
    return Fail(argv[0], "--ramp must be in [0, --rest]");
  }
  const auto schedule = EnrolmentSchedule(timing);
  const Performance performance = EnrolmentPerformance(schedule, rate, ramp);
  std::string csv = "time";
  for (const auto& channel : kChannels) csv += "," + std::string(channel.name);
  csv += "\n";
  char cell[32];
  for (std::size_t i = 0; i < performance.time_s.size(); ++i) {
    std::snprintf(cell, sizeof cell, "%.6f", performance.time_s[i]);
    csv += cell;
    for (int c = 0; c < kChannelCount; ++c) {
      std::snprintf(cell, sizeof cell, ",%.9g", performance.face[i](c));
      csv += cell;
    }
    csv += "\n";
  }
  if (auto s = WriteFileAtomically(out, csv); !s.ok()) return Fail(argv[0], s.message());
  if (prompts) {
    std::array<char, 256> line{};
    for (const EnrolmentStep& step : schedule) {
      for (const double t : {step.countdown_start_s, step.hold_start_s, step.hold_end_s}) {
        const auto prompt = EnrolmentPromptAt(schedule, t);
        const std::size_t n = FormatEnrolmentPrompt(schedule, prompt, line);
        std::printf("%8.2f  %.*s\n", t, static_cast<int>(n), line.data());
      }
    }
  }
  std::fprintf(stderr, "%s: wrote %s (%zu rows, %.1f s, %zu expressions)\n", argv[0], out.c_str(),
               performance.time_s.size(), performance.time_s.back(), schedule.size());
  return 0;
}

const CommandRegistration kEnrolScript{
    {"enrol-script", "the enrolment script (20 FACS-based expressions) as an ARKit curve file",
     &RunEnrolScript}};

}  // namespace
}  // namespace facecast::capture::strain::cli
