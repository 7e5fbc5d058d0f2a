// facecast-capture run: the live participant, from the sensors to the session (capture/README.md).
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>
#include <thread>

#include "calibration_prompts.h"
#include "command.h"
#include "facecast/capture/live/session.h"
#include "facecast/client/client.h"
#include "facecast/client/connection_watch.h"
#include "facecast/shared/cli.h"
#include "facecast/shared/flags.h"
#include "publish_session.h"
#include "vrchat_forward.h"

namespace facecast::capture {
namespace {

std::atomic<bool> g_stop{false};
extern "C" void StopRun(int) { g_stop.store(true); }

// Publishes to the session and, with --vrchat-out, to one's own VRChat avatar (also while the
// session is not connected: the avatar is local).
class ClientPublisher final : public live::FramePublisher {
 public:
  ClientPublisher(client::Client& client, live::VrchatForward* vrchat)
      : client_(client), vrchat_(vrchat) {}
  bool Publish(const Frame& frame, const live::MappedSample&) override {
    if (vrchat_ != nullptr) vrchat_->Offer(frame, client::Client::NowUs());
    return client_.Publish(frame);
  }
  std::size_t StatusNote(std::span<char> out) override {
    return vrchat_ != nullptr ? vrchat_->StatusNote(out) : 0;
  }

 private:
  client::Client& client_;
  live::VrchatForward* vrchat_;
};

// $FACECAST_LIPS, else the committed assets/face/facecast_lips.sdm (found from the executable, as
// `track` does); "" if none.
std::string DefaultRegressorPath() {
  if (const char* env = std::getenv("FACECAST_LIPS"); env != nullptr && *env != '\0') return env;
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  std::vector<std::filesystem::path> candidates;
  if (!ec) candidates.push_back(exe.parent_path() / "../../assets/face/facecast_lips.sdm");
  candidates.push_back("assets/face/facecast_lips.sdm");
  for (const auto& c : candidates)
    if (std::filesystem::exists(c, ec)) return std::filesystem::weakly_canonical(c, ec).string();
  return "";
}

// The poses of the calibration sequence (strain/simulator.h ExpressionSequence), each prompted with
// a countdown and held for `hold_s`.
void PromptCalibration(double hold_s, const live::LiveSession& loop,
                       const std::atomic<bool>& done) {
  // The prompts follow the recording, which starts with the first strain sample.
  while (loop.calibration_samples() == 0 && !done.load())
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  const auto& poses = kCalibrationPoses;
  const int n = static_cast<int>(poses.size());
  for (int i = 0; i < n && !done.load(); ++i) {
    std::fprintf(stderr, "calibrate: pose %d/%d: %s ...", i + 1, n,
                 poses[static_cast<std::size_t>(i)]);
    const int steps = std::max(1, static_cast<int>(hold_s));
    for (int k = steps; k > 0 && !done.load(); --k) {
      std::fprintf(stderr, " %d", k);
      std::fflush(stderr);
      std::this_thread::sleep_for(std::chrono::duration<double>(hold_s / steps));
    }
    std::fprintf(stderr, "\n");
  }
}

struct RunFlags {
  client::TokenChoice token;
  std::string model_path, face_path, calibration_path, save_path, strain_text, rgbd_text, pose_text,
      record_dir, server, regressor_path, vrchat_out;
  double rate = 60, seconds = 0, calibrate_seconds = 27.5;
  bool calibrate = false, quiet = false, no_landmarks = false;
  client::EngineOptions engine;
  strain::CalibrationOptions calibration_options;  // Of --calibrate.
};

std::optional<int> ParseRunFlags(int argc, char** argv, RunFlags* f) {
  FlagParser flags(
      argv[0],
      "--model ME.model --face FACE.model (--token T.token | --token-url URL --participant N)\n"
      "       [--calibration C.calib | --calibrate [--save C.calib]]\n"
      "       --strain udp://HOST:PORT | serial:/dev/ttyACM0[@BAUD]\n"
      "       --rgbd openni2[:URI] | sequence:DIR | synthetic[:SEED|:HEAD.glb][@HOST:PORT]\n"
      "       [--pose udp://HOST:PORT] [--rate HZ] [--record DIR] [--vrchat-out HOST[:PORT]]\n"
      "       [--quiet] [options]",
      "The live participant: strain gauges (upper face) and an RGB-D camera (lower face) mapped\n"
      "by the per-user model and the wearing's calibration to 28 channels, published to the\n"
      "session through the client library. Health (gauge off, lower face lost, lips not found,\n"
      "no head pose) goes into every frame's flags and confidence; once a second stderr shows\n"
      "the rates, the latest latency and the confidence. SIGINT/SIGTERM leave cleanly.");
  flags.AddString("model", &f->model_path, "ME.model", "per-user strain model (train)",
                  FlagParser::kRequired);
  flags.AddString("face", &f->face_path, "FACE.model", "personalised face model (personalize)",
                  FlagParser::kRequired);
  client::AddTokenFlags(&flags, &f->token, "connect token from facecast-token (role publish)");
  flags.AddString("calibration", &f->calibration_path, "C.calib", "this wearing's calibration");
  flags.AddBool("calibrate", &f->calibrate,
                "calibrate this wearing first: prompts the calibration sequence, records it, fits");
  flags.AddString("save", &f->save_path, "C.calib", "with --calibrate: save the calibration here");
  flags.AddDouble("calibrate-seconds", &f->calibrate_seconds, "S",
                  "with --calibrate: how long to record (default 27.5, the sequence)");
  flags.AddString("strain", &f->strain_text, "SOURCE", "udp://HOST:PORT or serial:DEVICE[@BAUD]",
                  FlagParser::kRequired);
  flags.AddString("rgbd", &f->rgbd_text, "SOURCE",
                  "openni2[:URI], sequence:DIR or synthetic[:SEED|:HEAD.glb][@HOST:PORT]",
                  FlagParser::kRequired);
  flags.AddString("pose", &f->pose_text, "udp://HOST:PORT", "head pose datagrams (default: none)");
  flags.AddDouble("rate", &f->rate, "HZ", "frames published per second (default 60)");
  flags.AddString("record", &f->record_dir, "DIR",
                  "write DIR/strain.csv, DIR/rgbd/ and DIR/coefficients.csv");
  flags.AddString("vrchat-out", &f->vrchat_out, "HOST[:PORT]",
                  "also drive your own VRChat avatar: OSC face tracking to HOST (port default "
                  "9000), 20 Hz, changed values only");
  flags.AddBool("quiet", &f->quiet, "no once-a-second status line");
  flags.AddString("server", &f->server, "HOST:PORT", "the server (default: the token's)");
  flags.AddDouble("seconds", &f->seconds, "T", "leave after T seconds (default: run until SIGINT)");
  flags.AddString(
      "regressor", &f->regressor_path, "LIPS.sdm",
      "lip landmark regressor (default: $FACECAST_LIPS or assets/face/facecast_lips.sdm)");
  flags.AddBool("no-landmarks", &f->no_landmarks, "no lip regressor (depth only; kLipsNotFound)");
  f->engine.Register(&flags);
  f->calibration_options.Register(&flags);
  if (auto exit = flags.Parse(argc, argv)) return exit;
  if (f->calibrate && !f->calibration_path.empty())
    return Fail(argv[0], "--calibration and --calibrate exclude each other");
  if (!f->save_path.empty() && !f->calibrate) return Fail(argv[0], "--save needs --calibrate");
  f->token.limit_s = f->seconds;
  f->token.stop = &g_stop;  // A Ctrl-C while waiting for the first token ends the wait.
  return std::nullopt;
}

// The per-user model, this wearing's calibration, the face and its lip regressor.
Status LoadModels(RunFlags& f, live::LiveInputs* in) {
  auto model = strain::LoadUserModel(f.model_path);
  if (!model.ok()) return model.status();
  in->model = std::move(*model);
  if (!f.calibration_path.empty()) {
    auto c = strain::LoadCalibration(f.calibration_path);
    if (!c.ok()) return c.status();
    if (Status s = strain::CheckCalibrationMatches(in->model, *c, f.calibration_path); !s.ok())
      return s;
    in->calibration = *c;
  } else if (!f.calibrate) {
    std::fprintf(stderr,
                 "run: no calibration for this wearing: confidence lowered (use --calibrate or "
                 "--calibration C.calib)\n");
  }
  auto face = face::LoadAnyFace(f.face_path);
  if (!face.ok()) return face.status();
  in->face = std::move(*face);
  if (f.no_landmarks) return Status::Ok();
  if (f.regressor_path.empty()) f.regressor_path = DefaultRegressorPath();
  if (f.regressor_path.empty()) {
    std::fprintf(stderr, "run: no lip regressor found: depth only (kLipsNotFound)\n");
    return Status::Ok();
  }
  auto lips = face::LipRegressor::Load(f.regressor_path);
  if (!lips.ok()) return lips.status();
  in->lips = std::move(*lips);
  return Status::Ok();
}

// The sensors: strain gauges, the RGB-D camera and (optionally) the head pose.
Status OpenSensors(const RunFlags& f, const live::RgbdSpec& rgbd_spec, live::LiveInputs* in) {
  auto strain_source = strain::OpenStrainInput(f.strain_text, in->model.normalisation.bridge);
  if (!strain_source.ok()) return strain_source.status();
  in->strain = std::move(*strain_source);
  if (rgbd_spec.kind == live::RgbdSpec::Kind::kSynthetic)
    std::fprintf(stderr, "run: preparing the synthetic camera (%s)...\n",
                 live::SyntheticPerson(rgbd_spec).c_str());
  auto rgbd = live::OpenRgbdSource(rgbd_spec);
  if (!rgbd.ok()) return rgbd.status();
  in->rgbd = std::move(*rgbd);
  if (!f.pose_text.empty()) {
    auto pose = live::OpenPoseSource(f.pose_text);
    if (!pose.ok()) return pose.status();
    in->pose = std::move(*pose);
  }
  return Status::Ok();
}

// --calibrate: the sequence prompted and recorded from the live loop, fitted, saved (--save) and
// applied.
Status CalibrateLive(const RunFlags& f, const strain::UserModel& model, live::LiveSession& loop) {
  const auto samples = static_cast<std::size_t>(f.calibrate_seconds * 100);
  std::fprintf(stderr,
               "calibrate: take each pose when prompted and hold it until the next one "
               "(%.1f s in all)\n",
               f.calibrate_seconds);
  std::atomic<bool> done{false};
  std::thread prompts(PromptCalibration, f.calibrate_seconds / 11, std::cref(loop),
                      std::cref(done));
  auto recording = loop.RecordCalibration(
      samples, std::chrono::milliseconds(static_cast<long>(f.calibrate_seconds * 1000 + 5000)),
      &g_stop);
  done.store(true);
  prompts.join();
  if (!recording.ok()) return recording.status();
  auto fitted = strain::CalibrateWearing(model, *recording, f.calibration_options);
  if (!fitted.ok()) return Status::Error("calibration: " + fitted.message());
  std::fprintf(stderr,
               "calibrate: %s transform from %zu samples (%s start): log-likelihood per frame "
               "%.2f before, %.2f after\n",
               strain::TransformFormName(fitted->details.form), fitted->details.frames,
               strain::StartPointName(fitted->details.start),
               fitted->details.uncalibrated_log_likelihood, fitted->details.log_likelihood);
  if (!f.save_path.empty()) {
    if (Status s = strain::SaveCalibration(f.save_path, fitted->calibration); !s.ok()) return s;
    std::fprintf(stderr, "calibrate: saved %s\n", f.save_path.c_str());
  }
  loop.SetCalibration(fitted->calibration);
  std::fprintf(stderr, "calibrate: done, live now\n");
  return Status::Ok();
}

// Says what the session does until SIGINT/SIGTERM, --seconds, or a fatal problem (then true).
bool FollowSession(const RunFlags& f, client::Client& session, client::ConnectionWatch& watch,
                   std::chrono::steady_clock::time_point start) {
  client::Event event;
  // The events are said before the stop is looked at: a SIGINT during the set-up still reports
  // the join that happened before it.
  for (bool first = true;; first = false) {
    if (!first) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    while (session.PollEvent(&event)) {
      watch.OnEvent(event);
      if (!f.quiet)
        std::fprintf(stderr, "run: %s participant %u\n", client::ToString(event.kind),
                     event.participant_id);
    }
    watch.Tick(client::Client::NowUs());
    std::string problem;
    if (watch.TakeNewProblem(&problem)) std::fprintf(stderr, "run: %s\n", problem.c_str());
    if (watch.fatal()) return true;
    if (g_stop.load()) break;
    if (f.seconds > 0 &&
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >=
            f.seconds)
      break;
  }
  return false;
}

void PrintRunSummary(const live::LiveSummary& s, const client::EngineStats& stats) {
  std::printf(
      "published %llu frames (%llu while not connected), received %llu frames from others\n"
      "strain %llu samples (%llu malformed, %llu lost), camera %llu frames (%llu errors); latency "
      "strain arrival -> published: p50 %.0f us, p99 %.0f us, max %.0f us\n",
      static_cast<unsigned long long>(s.published),
      static_cast<unsigned long long>(s.not_connected),
      static_cast<unsigned long long>(stats.frames_received),
      static_cast<unsigned long long>(s.strain_samples),
      static_cast<unsigned long long>(s.strain.malformed),
      static_cast<unsigned long long>(s.strain.lost),
      static_cast<unsigned long long>(s.camera_frames),
      static_cast<unsigned long long>(s.camera_errors), s.latency_p50_us, s.latency_p99_us,
      s.latency_max_us);
}

int RunRun(int argc, char** argv) {
  RunFlags f;
  if (auto exit = ParseRunFlags(argc, argv, &f)) return *exit;
  // From the start: a SIGINT while the sensors open or the session joins must leave cleanly too
  // (the session is left, the summary printed), not kill the process half-joined.
  std::signal(SIGINT, StopRun);
  std::signal(SIGTERM, StopRun);
  std::unique_ptr<live::VrchatForward> vrchat;
  if (!f.vrchat_out.empty()) {
    auto forward = live::VrchatForward::Open(f.vrchat_out);
    if (!forward.ok()) return Fail(argv[0], forward.message(), 2);
    vrchat = std::move(forward).value();
    std::fprintf(stderr,
                 "run: sending our face to VRChat at %s (OSC, %g Hz, changed values only)\n",
                 vrchat->destination().c_str(), live::kVrchatDefaultRateHz);
  }
  live::LiveInputs in;
  if (Status s = LoadModels(f, &in); !s.ok()) return Fail(argv[0], s.message());
  auto rgbd_spec = live::ParseRgbdSpec(f.rgbd_text);
  if (!rgbd_spec.ok()) return Fail(argv[0], rgbd_spec.message());
  if (Status s = OpenSensors(f, *rgbd_spec, &in); !s.ok()) return Fail(argv[0], s.message());
  int exit_code = 0;
  std::optional<PublishSession> opened =
      OpenPublishSession(argv[0], "run", f.token, f.server, f.engine, &exit_code);
  if (!opened) return exit_code;
  client::Client& session = *opened->client;
  ClientPublisher publisher(session, vrchat.get());
  in.publisher = &publisher;

  live::LiveOptions options;
  options.publish_rate_hz = f.rate;
  options.quiet = f.quiet;
  options.record_dir = f.record_dir;
  options.simulated = rgbd_spec->kind == live::RgbdSpec::Kind::kSynthetic;
  std::fprintf(stderr, "run: strain from %s, camera %s%s, publishing at %g Hz\n",
               in.strain->description().c_str(), f.rgbd_text.c_str(),
               in.pose ? (", pose from " + f.pose_text).c_str() : " (no head pose)", f.rate);
  strain::UserModel model_copy = in.model;
  auto started = live::LiveSession::Start(std::move(in), options);
  if (!started.ok()) return Fail(argv[0], started.message());
  live::LiveSession& loop = **started;
  const auto start = std::chrono::steady_clock::now();
  if (f.calibrate) {
    if (Status s = CalibrateLive(f, model_copy, loop); !s.ok()) return Fail(argv[0], s.message());
  }
  const bool gave_up = FollowSession(f, session, *opened->watch, start);
  Status stopped = loop.Stop();
  const live::LiveSummary s = loop.Summary();
  const client::EngineStats stats = session.stats();
  session.Close();
  if (!stopped.ok()) std::fprintf(stderr, "run: recording: %s\n", stopped.message().c_str());
  PrintRunSummary(s, stats);
  if (vrchat)
    std::printf("vrchat-out: %llu OSC messages in %llu updates to %s\n",
                static_cast<unsigned long long>(vrchat->messages()),
                static_cast<unsigned long long>(vrchat->sends()), vrchat->destination().c_str());
  return s.published > 0 && stopped.ok() && !gave_up ? 0 : 1;
}

const CommandRegistration kRun{
    {"run", "the live participant: sensors -> model -> session", &RunRun}};

}  // namespace
}  // namespace facecast::capture
