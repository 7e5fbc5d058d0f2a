// `facecast-capture serial-board`: a simulated serial strain board on a pseudo-terminal, playing a
// recording's gauges in real time in the line protocol (capture/strain/README.md, "Serial strain
// board"), so that `run --strain serial:PATH` can be exercised without hardware.
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <string>
#include <thread>

#include "command.h"
#include "facecast/capture/strain/recording.h"
#include "facecast/capture/strain/serial_board.h"
#include "facecast/shared/cli.h"
#include "facecast/shared/flags.h"

namespace facecast::capture::strain::cli {
namespace {

std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop.store(true); }

// Points `link` at `target` atomically (a temporary link renamed over it).
bool Relink(const std::filesystem::path& link, const std::string& target, std::string* why) {
  std::error_code ec;
  const auto temporary = link.string() + ".tmp";
  std::filesystem::remove(temporary, ec);
  std::filesystem::create_symlink(target, temporary, ec);
  if (!ec) std::filesystem::rename(temporary, link, ec);
  if (ec) *why = "cannot link " + link.string() + " to " + target + ": " + ec.message();
  return !ec;
}

int RunSerialBoard(int argc, char** argv) {
  std::string recording_path, link;
  double speed = 1.0, lsb_nv = SerialBoardOptions{}.lsb_nv;
  std::int64_t header_every = 100;
  bool loop = false;
  FlagParser flags(
      argv[0], "--recording REC.csv --link PATH [--speed F] [--loop] [--lsb-nv NV]",
      "Plays the gauges (s0..s7, volts) of a strain recording, e.g. simulate's\n"
      "performance.csv, in real time as a serial strain board would send them: the line\n"
      "protocol of capture/strain/README.md on a pseudo-terminal. PATH becomes a symbolic\n"
      "link to the terminal (like /dev/serial/by-id/...), for `run --strain serial:PATH`.\n"
      "Prints the terminal's name on stdout; removes PATH at the end or on SIGINT/SIGTERM.");
  flags.AddString("recording", &recording_path, "REC.csv", "strain recording to play",
                  FlagParser::kRequired);
  flags.AddString("link", &link, "PATH", "symbolic link to create to the board's terminal",
                  FlagParser::kRequired);
  flags.AddDouble("speed", &speed, "FACTOR", "playback speed factor, default 1 (real time)");
  flags.AddBool("loop", &loop, "start again at the end, until interrupted");
  flags.AddDouble("lsb-nv", &lsb_nv, "NV",
                  "the board's ADC step in nanovolts per code (default the NI 9236's, 11.5657)");
  flags.AddInt("header-every", &header_every, "N",
               "send the $FCH scale header every N samples, default 100 (0: once)");
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  if (!(speed > 0)) return Fail(argv[0], "--speed must be positive");
  if (!(lsb_nv >= 1e-6 && lsb_nv <= 1e6)) return Fail(argv[0], "--lsb-nv must be in [1e-6, 1e6]");
  if (header_every < 0) return Fail(argv[0], "--header-every must be >= 0");
  auto recording = LoadRecording(recording_path);
  if (!recording.ok()) return Fail(argv[0], recording.message());
  if (recording->size() < 2) return Fail(argv[0], recording_path + ": fewer than two samples");

  SerialBoardOptions options;
  options.lsb_nv = lsb_nv;
  options.rate_hz = static_cast<int>(std::lround(recording->rate_hz()));
  options.header_every = static_cast<int>(header_every);
  options.drop_when_full = true;  // Real time: a board does not wait for its reader.
  auto board = SimulatedSerialBoard::Open(options);
  if (!board.ok()) return Fail(argv[0], board.message());
  std::string why;
  if (!Relink(link, (*board)->device_path(), &why)) return Fail(argv[0], why);
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  std::printf("serial board on %s, linked as %s\n", (*board)->device_path().c_str(), link.c_str());
  std::fflush(stdout);
  std::fprintf(stderr, "%s: playing %zu samples at %d Hz\n", argv[0], recording->size(),
               options.rate_hz);

  const Recording& rec = *recording;
  const double span = rec.time_s.back() - rec.time_s.front();
  const double period = span / static_cast<double>(rec.size() - 1);
  const auto start = std::chrono::steady_clock::now();
  std::uint64_t sent = 0;
  double offset = 0.0;  // Device time of this pass's first sample.
  int status = 0;
  do {
    for (std::size_t i = 0; i < rec.size() && !g_stop.load(); ++i) {
      const double t = offset + rec.time_s[i] - rec.time_s.front();
      std::this_thread::sleep_until(start +
                                    std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                        std::chrono::duration<double>(t / speed)));
      const Status s =
          (*board)->SendSample(static_cast<std::uint64_t>(std::llround(t * 1e6)), rec.volts[i]);
      if (!s.ok()) {
        status = Fail(argv[0], s.message());
        g_stop.store(true);
        break;
      }
      ++sent;
    }
    offset += span + period;
  } while (loop && !g_stop.load());
  std::error_code ec;
  std::filesystem::remove(link, ec);
  std::fprintf(stderr, "%s: sent %llu samples (%llu bytes lost while nobody read)\n", argv[0],
               static_cast<unsigned long long>(sent),
               static_cast<unsigned long long>((*board)->dropped_bytes()));
  return status;
}

const CommandRegistration kSerialBoard{
    {"serial-board", "a simulated serial strain board on a pseudo-terminal, playing a recording",
     &RunSerialBoard}};

}  // namespace
}  // namespace facecast::capture::strain::cli
