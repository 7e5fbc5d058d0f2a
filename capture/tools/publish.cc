// facecast-capture publish: joins a session as a capture-enabled participant and publishes a
// coefficient recording in real time through the client library.
//
// The recording is any curve file LoadArkitCurves reads: the `t,x.<name>` output of
// `facecast-capture map`, a `t,b.<name>` track, Live Link Face's CSV or a `time,<names>` CSV.
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <optional>
#include <string>
#include <thread>

#include "command.h"
#include "facecast/client/client.h"
#include "facecast/client/connection_watch.h"
#include "facecast/shared/arkit_curves.h"
#include "facecast/shared/cli.h"
#include "facecast/shared/flags.h"
#include "publish_session.h"

namespace facecast::capture {
namespace {

constexpr double kPi = 3.14159265358979323846;

// SIGINT/SIGTERM end the loop, so the client says goodbye to the server and the summary is printed.
std::atomic<bool> g_stop{false};
extern "C" void RequestStop(int) { g_stop.store(true); }

// A slow, small head motion (yaw and pitch, a few degrees) so that a viewer shows the pose path
// working; the recordings carry no head pose of their own.
HeadPose SwayingHead(double t, double degrees) {
  double yaw = degrees * kPi / 180.0 * std::sin(2 * kPi * 0.23 * t);
  double pitch = 0.5 * degrees * kPi / 180.0 * std::sin(2 * kPi * 0.31 * t + 1.0);
  // q = yaw about +y, then pitch about +x.
  double cy = std::cos(yaw / 2), sy = std::sin(yaw / 2), cp = std::cos(pitch / 2),
         sp = std::sin(pitch / 2);
  HeadPose pose;
  pose.position_m = {0.0f, 0.0f, 0.0f};
  pose.rotation_wxyz = {static_cast<float>(cy * cp), static_cast<float>(cy * sp),
                        static_cast<float>(sy * cp), static_cast<float>(-sy * sp)};
  return pose;
}

struct PublishFlags {
  std::string server, play;
  client::TokenChoice token;
  double rate = 60, seconds = 0, sway = 0;
  bool loop = false, quiet = false;
  client::EngineOptions engine;
};

std::optional<int> ParsePublishFlags(int argc, char** argv, PublishFlags* f) {
  FlagParser flags(
      argv[0],
      "[--server HOST:PORT] (--token FILE | --token-url URL --participant N) --play COEFFS.csv "
      "[options]",
      "Joins a Facecast session with a connect token and publishes the 28-channel\n"
      "coefficients of a recording in real time (the t,x.<name> output of `map`, or any\n"
      "ARKit curve CSV). Publishing starts once the server has let us in; until then it\n"
      "says why it cannot connect (no answer, refused, token expired). Prints progress once a\n"
      "second and a summary at the end; SIGINT or SIGTERM leave the session cleanly.");
  flags.AddString("server", &f->server, "HOST:PORT",
                  "the rendezvous server (default: the token's)");
  client::AddTokenFlags(&flags, &f->token, "connect token from facecast-token (role publish)");
  flags.AddString("play", &f->play, "COEFFS.csv", "the coefficients to publish",
                  FlagParser::kRequired);
  flags.AddDouble("rate", &f->rate, "HZ", "frames per second to publish (default 60)");
  flags.AddDouble("seconds", &f->seconds, "T",
                  "stop after T seconds (default: the recording's length, or forever with --loop)");
  flags.AddBool("loop", &f->loop, "start the recording again when it ends");
  flags.AddDouble("head-sway", &f->sway, "DEGREES",
                  "add a slow head motion of this amplitude (default 0)");
  flags.AddBool("quiet", &f->quiet, "no progress lines, only the summary");
  f->engine.Register(&flags);
  if (auto exit = flags.Parse(argc, argv)) return exit;
  if (!(f->rate > 0 && f->rate <= 1000)) {
    std::fprintf(stderr, "%s: --rate must be in (0, 1000], got %g\n", argv[0], f->rate);
    return 2;
  }
  f->token.limit_s = f->seconds;
  return std::nullopt;
}

// The open session and what it says: events (unless quiet) and the watch's findings, once each.
struct Follower {
  const char* program;
  bool quiet;
  client::Client& session;
  client::ConnectionWatch& watch;

  // False when nothing more can be done (the watch found a fatal problem).
  bool Follow() {
    client::Event event;
    while (session.PollEvent(&event)) {
      watch.OnEvent(event);
      if (!quiet && event.kind != client::Event::kDenied && event.kind != client::Event::kNeedToken)
        std::fprintf(stderr, "publish: %s participant %u\n", client::ToString(event.kind),
                     event.participant_id);
    }
    watch.Tick(client::Client::NowUs());
    std::string problem;
    if (watch.TakeNewProblem(&problem)) std::fprintf(stderr, "%s: %s\n", program, problem.c_str());
    return !watch.fatal();
  }
};

// The recording's clock starts when we are in, so that no frame is published into the void.
// nullopt once connected (or stopped), else the exit code. `wait_start`: before the token was
// fetched, so that --seconds bounds the token's wait and the connection's together.
std::optional<int> WaitUntilConnected(Follower& follower, double seconds,
                                      std::chrono::steady_clock::time_point wait_start) {
  while (!follower.watch.connected() && !g_stop.load()) {
    if (!follower.Follow()) return 1;
    if (seconds > 0 &&
        std::chrono::steady_clock::now() - wait_start > std::chrono::duration<double>(seconds)) {
      std::fprintf(stderr, "%s: not connected within --seconds %g\n", follower.program, seconds);
      return 1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return std::nullopt;
}

struct PublishCounts {
  std::uint64_t published = 0, not_connected = 0;
  bool gave_up = false;
};

// One frame per tick of `f.rate` from the recording until it (or --seconds) ends, SIGINT or
// SIGTERM, or the watch gives up; a progress line once a second unless quiet.
PublishCounts PublishRecording(const PublishFlags& f, const ArkitCurves& curves,
                               Follower& follower) {
  client::Client& session = follower.session;
  const double length = curves.duration_s();
  const double seconds = f.seconds > 0 ? f.seconds : f.loop ? 1e18 : length;
  auto period = std::chrono::duration<double>(1.0 / f.rate);
  auto start = std::chrono::steady_clock::now();
  auto next_report = start + std::chrono::seconds(1);
  Frame frame;
  ChannelWeights weights;
  PublishCounts counts;
  for (std::uint64_t tick = 0; !g_stop.load(); ++tick) {
    auto due =
        start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(period * tick);
    std::this_thread::sleep_until(due);
    double t = std::chrono::duration<double>(due - start).count();
    if (t > seconds) break;
    double at = f.loop && length > 0 ? std::fmod(t, length) : t;
    curves.Sample(at, &weights);
    std::copy(weights.begin(), weights.end(), frame.weights.begin());
    frame.sequence = static_cast<std::uint32_t>(tick);
    frame.capture_time_us = client::Client::NowUs();
    frame.head = SwayingHead(t, f.sway);
    frame.confidence = 1.0f;
    frame.flags = kSimulated;
    if (session.Publish(frame)) {
      ++counts.published;
    } else {
      ++counts.not_connected;
    }
    if (!follower.Follow()) {
      counts.gave_up = true;
      break;
    }
    if (!f.quiet && std::chrono::steady_clock::now() >= next_report) {
      next_report += std::chrono::seconds(1);
      client::EngineStats stats = session.stats();
      std::fprintf(stderr, "publish: t=%.0fs %s, sent %llu, received %llu, %zu others\n", t,
                   client::ToString(session.state()),
                   static_cast<unsigned long long>(stats.frames_sent),
                   static_cast<unsigned long long>(stats.frames_received), session.Roster().size());
    }
  }
  return counts;
}

int RunPublish(int argc, char** argv) {
  PublishFlags f;
  if (auto exit = ParsePublishFlags(argc, argv, &f)) return *exit;
  Result<ArkitCurves> curves = LoadArkitCurves(f.play);
  if (!curves.ok()) {
    return Fail(argv[0], curves.message());
  }
  int exit_code = 0;
  const auto wait_start = std::chrono::steady_clock::now();
  // Before the token is waited for: a Ctrl-C then ends the wait with a message.
  std::signal(SIGINT, RequestStop);
  std::signal(SIGTERM, RequestStop);
  f.token.stop = &g_stop;
  std::optional<PublishSession> opened =
      OpenPublishSession(argv[0], "publish", f.token, f.server, f.engine, &exit_code);
  if (!opened) return exit_code;
  client::Client& session = *opened->client;
  Follower follower{argv[0], f.quiet, session, *opened->watch};
  if (auto exit = WaitUntilConnected(follower, f.seconds, wait_start)) return *exit;
  const PublishCounts counts = PublishRecording(f, *curves, follower);
  client::EngineStats stats = session.stats();
  session.Close();
  std::printf(
      "published %llu frames (%llu while not connected), received %llu frames from others\n",
      static_cast<unsigned long long>(counts.published),
      static_cast<unsigned long long>(counts.not_connected),
      static_cast<unsigned long long>(stats.frames_received));
  return counts.published > 0 && !counts.gave_up ? 0 : 1;
}

const CommandRegistration kPublish{
    {"publish", "join a session and publish a coefficient recording in real time", &RunPublish}};

}  // namespace
}  // namespace facecast::capture
