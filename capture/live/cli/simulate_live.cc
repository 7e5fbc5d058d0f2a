// facecast-capture simulate --live: the simulated headset in real time, for `run`.
//
// One simulated person: strain subject N at wearing K (strain/simulator.h) performing a free
// performance, recorded ARKit curves, or (with --sequence-first) the calibration sequence and then
// the performance. Per 10 ms the eight gauges go out as acquisition datagrams (udp://); per camera
// frame the weights go out as a scene datagram (scene.h), from which `run --rgbd
// synthetic:SEED@HOST:PORT` renders avatar SEED (`synthetic:HEAD.glb@HOST:PORT`: any glTF head
// with ARKit-named targets); per strain sample a head pose (a slow sway) goes
// to --pose. The ground truth (t,x.<name>, t on the strain datagrams' device clock) is written
// before streaming starts.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include "facecast/capture/live/scene.h"
#include "facecast/capture/live/sources.h"
#include "facecast/capture/strain/acquisition.h"
#include "facecast/capture/strain/enrolment.h"
#include "facecast/capture/strain/simulator.h"
#include "facecast/shared/arkit_curves.h"
#include "facecast/shared/cli.h"
#include "facecast/shared/csv.h"
#include "facecast/shared/flags.h"
#include "live_simulator.h"

namespace facecast::capture {
namespace {

std::atomic<bool> g_stop{false};
extern "C" void StopSimulation(int) { g_stop.store(true); }

HeadPose Sway(double t) {
  constexpr double kPi = 3.14159265358979323846;
  const double yaw = 8 * kPi / 180 * std::sin(2 * kPi * 0.23 * t);
  const double pitch = 4 * kPi / 180 * std::sin(2 * kPi * 0.31 * t + 1.0);
  const double cy = std::cos(yaw / 2), sy = std::sin(yaw / 2), cp = std::cos(pitch / 2),
               sp = std::sin(pitch / 2);
  HeadPose pose;
  pose.position_m = {0.0f, 1.6f, 0.0f};
  pose.rotation_wxyz = {static_cast<float>(cy * cp), static_cast<float>(cy * sp),
                        static_cast<float>(sy * cp), static_cast<float>(-sy * sp)};
  return pose;
}

strain::Performance Concatenate(const strain::Performance& a, const strain::Performance& b,
                                double rate) {
  strain::Performance out = a;
  const double offset = a.time_s.empty() ? 0 : a.time_s.back() + 1.0 / rate;
  for (std::size_t i = 0; i < b.time_s.size(); ++i) {
    out.time_s.push_back(b.time_s[i] + offset);
    out.face.push_back(b.face[i]);
  }
  return out;
}

// The calibration sequence (one take), its clock stretched or squeezed to last `seconds`: what
// `enrol --sequence-seconds` and `run --calibrate-seconds` prompt for.
strain::Performance SequenceLasting(double seconds, double rate, std::uint64_t take) {
  const strain::Performance natural = strain::ExpressionSequence(rate, take);
  const double length = natural.time_s.back() + 1.0 / rate;
  strain::Performance out = strain::ExpressionSequence(rate * seconds / length, take);
  for (std::size_t i = 0; i < out.time_s.size(); ++i) out.time_s[i] = i / rate;
  return out;
}

struct LiveSimulationFlags {
  std::string strain_url, camera, pose_url, truth_path, curves;
  std::int64_t subject = 0, wearing = 1, seed = 1;
  double duration = 120, fps = 30;
  bool sequence_first = false, loop = false, live = false, enrolment = false;
  bool duration_given = false;
  strain::EnrolmentTiming timing;
  double ramp = 0.4, sequence_seconds = 27.5;
};

std::optional<int> ParseLiveSimulationFlags(int argc, char** argv, LiveSimulationFlags* f) {
  FlagParser flags(
      argv[0],
      "--live --strain udp://HOST:PORT [--camera HOST:PORT] [--pose udp://HOST:PORT] "
      "[--truth TRUTH.csv] [options]",
      "The simulated headset, live: a simulated person performs in real time. Strain datagrams\n"
      "go to --strain at 100 Hz; the person's face goes to --camera as scene datagrams at --fps,\n"
      "which `run` or `enrol --rgbd synthetic:SEED@HOST:PORT` renders on avatar SEED\n"
      "(synthetic:HEAD.glb@HOST:PORT: on any glTF head with ARKit-named morph targets;\n"
      "capture/live/README.md); a slowly swaying head goes to --pose as pose datagrams; the "
      "ground\n"
      "truth (t,x.<name>, t in the strain datagrams' device time) is written to --truth before\n"
      "streaming starts. Ends after the performance (or never with --loop), or on SIGINT/SIGTERM.");
  flags.AddBool("live", &f->live, "(this mode)");
  flags.AddString("strain", &f->strain_url, "udp://HOST:PORT", "where `run --strain` listens",
                  FlagParser::kRequired);
  flags.AddString("camera", &f->camera, "HOST:PORT",
                  "where `run`/`enrol --rgbd synthetic:SEED|HEAD.glb@HOST:PORT` listens");
  flags.AddString("pose", &f->pose_url, "udp://HOST:PORT", "where `run --pose` listens");
  flags.AddString("truth", &f->truth_path, "TRUTH.csv", "write the ground truth here");
  flags.AddInt("subject", &f->subject, "N", "participant (0 = A, 1 = B, ...), default 0");
  flags.AddInt("wearing", &f->wearing, "K",
               "wearing of the headset, default 1 (not the training one)");
  flags.AddInt("seed", &f->seed, "S", "seed of the simulation, default 1");
  flags.AddString("curves", &f->curves, "ARKIT.csv", "perform recorded ARKit curves");
  flags.AddDouble("duration", &f->duration, "SECONDS",
                  "free performance length, default 120 (with --curves or --enrolment: play only "
                  "this much)");
  flags.AddDouble("fps", &f->fps, "HZ",
                  "scene datagrams per second (the camera's rate), default 30");
  flags.AddBool("sequence-first", &f->sequence_first,
                "perform the calibration sequence first (for `run --calibrate`)");
  flags.AddBool("loop", &f->loop, "start again at the end, forever");
  flags.AddBool("enrolment", &f->enrolment,
                "perform the enrolment (for `enrol`): the 20 expressions as prompted, then the "
                "calibration sequence; wearing 0 (the training one) unless --wearing is given");
  flags.AddDouble("countdown", &f->timing.countdown_s, "S",
                  "with --enrolment: before each expression, default 3 (as `enrol`)");
  flags.AddDouble("hold", &f->timing.hold_s, "S",
                  "with --enrolment: each expression held, default 4");
  flags.AddDouble("rest", &f->timing.rest_s, "S",
                  "with --enrolment: neutral after each expression, default 1.5");
  flags.AddDouble("ramp", &f->ramp, "S",
                  "with --enrolment: easing in and out of a pose, default 0.4");
  flags.AddDouble("sequence-seconds", &f->sequence_seconds, "S",
                  "with --enrolment: the calibration sequence's length, default 27.5 (as `enrol`)");
  if (auto exit = flags.Parse(argc, argv)) return exit;
  f->duration_given = flags.Given("duration");
  if (f->enrolment) {
    std::string why;
    if (!f->timing.IsValid(&why)) return Fail(argv[0], why);
    if (!(f->ramp >= 0 && f->ramp <= f->timing.rest_s))
      return Fail(argv[0], "--ramp must be in [0, --rest]");
    if (!(f->sequence_seconds >= 3 && f->sequence_seconds <= 600))
      return Fail(argv[0], "--sequence-seconds must be in [3, 600]");
    if (!f->curves.empty() || f->sequence_first)
      return Fail(argv[0], "--enrolment performs its own script: no --curves or --sequence-first");
    if (!flags.Given("wearing")) f->wearing = 0;
  }
  if (f->strain_url.rfind("udp://", 0) != 0)
    return Fail(argv[0], "--strain: expected udp://HOST:PORT, got '" + f->strain_url + "'");
  if (!(f->fps > 0 && f->fps <= 120)) return Fail(argv[0], "--fps must be in (0, 120]");
  if (!(f->duration > 0 && f->duration <= 3600))
    return Fail(argv[0], "--duration must be in (0, 3600]");
  return std::nullopt;
}

// What the person performs: the enrolment, or --curves (either cut to --duration when given), or
// a free performance; after the calibration sequence with --sequence-first.
Result<strain::Performance> LivePerformance(const LiveSimulationFlags& f,
                                            const strain::SimulatorOptions& options) {
  const double rate = options.rate_hz;
  strain::Performance performance;
  if (f.enrolment) {
    performance = Concatenate(
        strain::EnrolmentPerformance(strain::EnrolmentSchedule(f.timing), rate, f.ramp),
        SequenceLasting(f.sequence_seconds, rate,
                        strain::TakeSeed(options.seed, options.subject, options.wearing, 2)),
        rate);
  } else if (!f.curves.empty()) {
    auto loaded = LoadArkitCurves(f.curves);
    if (!loaded.ok()) return loaded.status();
    performance = strain::CurvePerformance(*loaded, rate);
  } else {
    performance = strain::FreePerformance(
        f.duration, rate, strain::TakeSeed(options.seed, options.subject, options.wearing, 3));
  }
  if ((f.enrolment || !f.curves.empty()) && f.duration_given) {  // A part of a long take.
    std::size_t n = 0;
    while (n < performance.time_s.size() && performance.time_s[n] < f.duration) ++n;
    performance.time_s.resize(std::max<std::size_t>(n, 1));
    performance.face.resize(performance.time_s.size());
  }
  if (f.sequence_first) {
    performance =
        Concatenate(strain::ExpressionSequence(
                        rate, strain::TakeSeed(options.seed, options.subject, options.wearing, 2)),
                    performance, rate);
  }
  return performance;
}

Status WriteTruth(const std::string& path, const strain::Recording& rec) {
  std::vector<std::string> header = {"t"};
  for (int c = 0; c < kChannelCount; ++c) header.push_back(strain::FaceColumn(c));
  CsvWriter truth(header);
  std::vector<double> row(1 + kChannelCount);
  for (std::size_t i = 0; i < rec.size(); ++i) {
    row[0] = rec.time_s[i];
    for (int c = 0; c < kChannelCount; ++c) row[1 + c] = rec.face[i][c];
    truth.AddRow(row);
  }
  return truth.Save(path);
}

// Where the simulated headset's streams go: strain always, the camera scene and the pose if asked.
struct LiveSinks {
  std::unique_ptr<strain::StrainSender> strain;
  std::unique_ptr<live::SceneSender> scene;
  std::unique_ptr<live::PoseSink> pose;
};

Result<LiveSinks> OpenSinks(const LiveSimulationFlags& f, const strain::SimulatorOptions& options) {
  LiveSinks sinks;
  auto sender = strain::StrainSender::Open(f.strain_url.substr(6), options.bridge);
  if (!sender.ok()) return sender.status();
  sinks.strain = std::move(*sender);
  if (!f.camera.empty()) {
    auto opened = live::SceneSender::Open(f.camera);
    if (!opened.ok()) return opened.status();
    sinks.scene = std::move(*opened);
  }
  if (!f.pose_url.empty()) {
    auto opened = live::OpenPoseSink(f.pose_url);
    if (!opened.ok()) return opened.status();
    sinks.pose = std::move(*opened);
  }
  return sinks;
}

struct StreamCounts {
  std::uint64_t sent = 0, scenes = 0;
};

// The recording in real time: a strain datagram per sample, a scene per camera frame, a pose per
// sample; until its end (never with --loop) or SIGINT/SIGTERM.
Status Stream(const LiveSimulationFlags& f, const strain::Recording& rec, double rate,
              LiveSinks& sinks, StreamCounts* counts) {
  const double length = rec.time_s.back() + 1.0 / rate;
  const auto start = std::chrono::steady_clock::now();
  double next_scene = 0;
  std::array<float, kChannelCount> weights{};
  for (std::uint64_t k = 0; !g_stop.load(); ++k) {
    const std::size_t i = k % rec.size();
    if (!f.loop && k >= rec.size()) break;
    const std::uint64_t lap = k / rec.size();  // Whole passes through the recording so far.
    const double t = rec.time_s[i] + static_cast<double>(lap) * length;
    std::this_thread::sleep_until(start +
                                  std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                      std::chrono::duration<double>(t - rec.time_s[0])));
    const auto device_us = static_cast<std::uint64_t>(std::llround(t * 1e6));
    if (Status s = sinks.strain->Send(device_us, rec.volts[i]); !s.ok()) return s;
    ++counts->sent;
    if (sinks.scene && t >= next_scene) {
      for (int c = 0; c < kChannelCount; ++c) weights[c] = static_cast<float>(rec.face[i][c]);
      if (Status s = sinks.scene->Send(device_us, weights, Sway(t)); !s.ok()) return s;
      ++counts->scenes;
      next_scene += 1.0 / f.fps;
    }
    if (sinks.pose) {
      if (Status s = sinks.pose->Send(device_us, Sway(t)); !s.ok()) return s;
    }
  }
  return Status::Ok();
}

}  // namespace

int RunLiveSimulation(int argc, char** argv) {
  LiveSimulationFlags f;
  if (auto exit = ParseLiveSimulationFlags(argc, argv, &f)) return *exit;
  strain::SimulatorOptions options;
  options.subject = static_cast<int>(f.subject);
  options.wearing = static_cast<int>(f.wearing);
  options.seed = static_cast<std::uint64_t>(f.seed);
  std::string why;
  if (!options.IsValid(&why)) return Fail(argv[0], why);
  Result<strain::Performance> performance = LivePerformance(f, options);
  if (!performance.ok()) return Fail(argv[0], performance.message());
  const strain::SimulatedHeadset headset(options);
  const strain::Recording rec = headset.Record(*performance, 3);
  if (!f.truth_path.empty()) {
    if (Status s = WriteTruth(f.truth_path, rec); !s.ok()) return Fail(argv[0], s.message());
  }
  Result<LiveSinks> sinks = OpenSinks(f, options);
  if (!sinks.ok()) return Fail(argv[0], sinks.message());
  std::signal(SIGINT, StopSimulation);
  std::signal(SIGTERM, StopSimulation);
  std::fprintf(
      stderr, "simulate: live: subject %lld, wearing %lld, %.1f s%s; strain to %s%s%s%s%s\n",
      static_cast<long long>(f.subject), static_cast<long long>(f.wearing), rec.time_s.back(),
      f.loop ? " looped" : "", f.strain_url.c_str(), sinks->scene ? ", camera scene to " : "",
      f.camera.c_str(), sinks->pose ? ", pose to " : "", f.pose_url.c_str());
  StreamCounts counts;
  if (Status s = Stream(f, rec, options.rate_hz, *sinks, &counts); !s.ok())
    return Fail(argv[0], s.message());
  std::printf("simulate: sent %llu strain datagrams and %llu camera scenes\n",
              static_cast<unsigned long long>(counts.sent),
              static_cast<unsigned long long>(counts.scenes));
  return 0;
}

}  // namespace facecast::capture
