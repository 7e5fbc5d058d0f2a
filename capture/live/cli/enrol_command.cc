// facecast-capture enrol: the once-per-person training, live (capture/live/README.md, "Enrolment").
// The person performs the 20 expressions and the calibration sequence as prompted; the session
// (live/enrolment.h) records strain, personalises the face from the neutral pose and tracks the
// whole face; at the end the face is rigged from the holds (lower face, then upper face), the kept
// frames are tracked again with it for the upper face's reference, `train`'s library path runs with
// cross-validation on that, and ME.model, FACE.model and a report with plots are written.
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdarg>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <thread>

#include "calibration_prompts.h"
#include "command.h"
#include "facecast/capture/face/example_rigging.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/live/enrolment.h"
#include "facecast/capture/strain/model.h"
#include "facecast/capture/strain/pipeline.h"
#include "facecast/shared/cli.h"
#include "facecast/shared/csv.h"
#include "facecast/shared/files.h"
#include "facecast/shared/flags.h"
#include "plot.h"

namespace facecast::capture {
namespace {

namespace fs = std::filesystem;

std::atomic<bool> g_stop{false};
extern "C" void StopEnrol(int) { g_stop.store(true); }

// What the terminal shows at strain-clock time t: the script's prompt, then the calibration
// sequence's poses (`sequence_s` for all of them).
std::string PromptAt(std::span<const strain::EnrolmentStep> schedule, double sequence_s, double t) {
  std::array<char, 256> line{};
  const double script_end = schedule.back().end_s;
  if (t < script_end) {
    const strain::EnrolmentPrompt p = strain::EnrolmentPromptAt(schedule, t);
    // One line per whole second of a countdown or hold, not per tenth.
    strain::EnrolmentPrompt shown = p;
    if (p.phase == strain::EnrolmentPhase::kHold) shown.seconds_left = std::ceil(p.seconds_left);
    const std::size_t n = strain::FormatEnrolmentPrompt(schedule, shown, line);
    return std::string(line.data(), n);
  }
  const double per_pose = sequence_s / static_cast<double>(kCalibrationPoses.size());
  const auto pose =
      std::min(kCalibrationPoses.size() - 1, static_cast<std::size_t>((t - script_end) / per_pose));
  std::snprintf(line.data(), line.size(), "calibration sequence: pose %zu/%zu: %s", pose + 1,
                kCalibrationPoses.size(), kCalibrationPoses[pose]);
  return line.data();
}

struct Fit {
  std::vector<strain::FaceVector> predicted;
  std::array<double, kChannelCount> rmse{};
  double upper_rmse = 0, lower_rmse = 0;
};

Fit TrainingFit(const strain::UserModel& model, const strain::Recording& training) {
  Fit fit;
  const strain::OnlineMapper mapper(model);
  fit.predicted = strain::MapRecording(mapper, training);
  double upper = 0, lower = 0;
  for (std::size_t i = 0; i < training.size(); ++i) {
    for (int c = 0; c < kChannelCount; ++c) {
      const double d = fit.predicted[i](c) - training.face[i](c);
      fit.rmse[static_cast<std::size_t>(c)] += d * d;
      (c < kUpperChannelCount ? upper : lower) += d * d;
    }
  }
  const double n = static_cast<double>(std::max<std::size_t>(training.size(), 1));
  for (double& r : fit.rmse) r = std::sqrt(r / n);
  fit.upper_rmse = std::sqrt(upper / (n * kUpperChannelCount));
  fit.lower_rmse = std::sqrt(lower / (n * kLowerChannelCount));
  return fit;
}

// The plots of the training fit: per upper channel the tracked reference against the model's
// prediction over the script, the per-channel RMSE, and the cross-validation error per ridge.
Status WritePlots(const fs::path& dir, const strain::Recording& training, const Fit& fit,
                  const std::vector<double>& candidates, const std::vector<double>& cv_mse,
                  std::vector<std::string>* written) {
  for (int c = 0; c < kUpperChannelCount; ++c) {
    strain::cli::Series reference{"reference (camera, full face)", {}, {}};
    strain::cli::Series predicted{"ME.model from strain", {}, {}};
    for (std::size_t i = 0; i < training.size(); i += 2) {
      reference.x.push_back(training.time_s[i]);
      reference.y.push_back(training.face[i](c));
      predicted.x.push_back(training.time_s[i]);
      predicted.y.push_back(fit.predicted[i](c));
    }
    const std::string name(kChannels[c].name);
    const fs::path path = dir / ("fit_" + name + ".png");
    FACECAST_RETURN_IF_ERROR(strain::cli::SaveLinePlot(
        path,
        name + ": reference vs prediction over the enrolment (RMSE " +
            std::to_string(fit.rmse[static_cast<std::size_t>(c)]).substr(0, 5) + ")",
        "time (s)", "weight", {reference, predicted}));
    written->push_back(path.filename().string());
  }
  std::vector<std::string> names;
  strain::cli::Series rmse{"training RMSE", {}, {}};
  for (int c = 0; c < kChannelCount; ++c) {
    names.emplace_back(kChannels[c].name);
    rmse.y.push_back(fit.rmse[static_cast<std::size_t>(c)]);
  }
  FACECAST_RETURN_IF_ERROR(strain::cli::SaveBarPlot(dir / "fit_rmse.png",
                                                    "ME.model against the reference, per channel",
                                                    "RMSE (weight)", names, {rmse}));
  written->push_back("fit_rmse.png");
  if (!cv_mse.empty()) {
    strain::cli::Series cv{"5-fold cross-validation MSE", {}, {}};
    for (std::size_t i = 0; i < cv_mse.size() && i < candidates.size(); ++i) {
      cv.x.push_back(std::log10(std::max(candidates[i], 1e-7)));  // lambda 0 drawn at 1e-7.
      cv.y.push_back(cv_mse[i]);
    }
    FACECAST_RETURN_IF_ERROR(strain::cli::SaveLinePlot(
        dir / "cv_error.png", "cross-validation error per ridge penalty (0 drawn at 1e-7)",
        "log10 lambda", "MSE (weight^2)", {cv}));
    written->push_back("cv_error.png");
  }
  return Status::Ok();
}

// printf into the end of `out` (the report's lines).
__attribute__((format(printf, 2, 3))) void Appendf(std::string* out, const char* format, ...) {
  char line[512];
  va_list args;
  va_start(args, format);
  std::vsnprintf(line, sizeof line, format, args);
  va_end(args);
  *out += line;
}

Status WritePoses(const fs::path& path, const std::vector<live::PoseRecord>& poses) {
  CsvWriter csv({"t", "x", "y", "z", "qw", "qx", "qy", "qz", "tracked"});
  for (const live::PoseRecord& p : poses) {
    csv.AddRow({p.clock_s, p.pose.position_m[0], p.pose.position_m[1], p.pose.position_m[2],
                p.pose.rotation_wxyz[0], p.pose.rotation_wxyz[1], p.pose.rotation_wxyz[2],
                p.pose.rotation_wxyz[3], p.tracked ? 1.0 : 0.0});
  }
  return csv.Save(path);
}

// The rigging from the holds (capture/live/README.md, "Rigging from the holds"): the lower face for
// FACE.model, then the upper face too for the reference's re-tracking. Run as soon as the holds'
// examples are complete (EnrolmentSession::CompleteExamples: during the calibration sequence), or
// after the session when they were not by then.
struct Rigging {
  std::optional<live::RiggedEnrolment> rigged;  // Empty: the rigging failed (`problem`).
  std::string problem;
  std::optional<face::FaceModel> upper;  // The second pass's face; empty: `upper_problem`.
  face::ExampleRiggingResult upper_details;
  std::string upper_problem;
};
Rigging RigTheFace(const live::EnrolmentExamples& in, const face::CameraIntrinsics& k,
                   int iterations, double smoothness) {
  Rigging out;
  auto examples = [&] {
    std::vector<face::RiggingExample> e;
    e.reserve(in.examples.size());
    for (const live::HoldExample& h : in.examples) e.push_back(h.example);
    return e;
  };
  std::fprintf(stderr,
               "enrol: rigging the face to you from %zu held expressions and the neutral "
               "(example-based rigging, %d alternations; about 10 s)...\n",
               in.examples.size(), iterations);
  face::ExampleRiggingOptions rig_options = live::OutsideRiggingOptions();
  rig_options.iterations = iterations;
  rig_options.smoothness = smoothness;
  auto result = live::RigEnrolment(in.face, examples(), in.neutral_depth, k, rig_options);
  if (!result.ok()) {
    // The enrolment itself is good: keep it, with the transferred expressions, and say why.
    out.problem = result.message();
    std::fprintf(stderr, "enrol: %s: FACE.model keeps the transferred expressions\n",
                 out.problem.c_str());
    return out;
  }
  out.rigged = std::move(*result);
  std::fprintf(stderr,
               "enrol: rigging the upper face too (its expressions refined from the holds)...\n");
  auto upper = live::RigUpperFace(in.face, *out.rigged, examples(), in.neutral_depth, k,
                                  rig_options, &out.upper_details);
  if (upper.ok()) {
    out.upper = std::move(*upper);
  } else {
    out.upper_problem = upper.message();
  }
  return out;
}

int RunEnrol(int argc, char** argv) {
  std::string strain_text, rgbd_text, pose_text, out_dir, record_dir, face_path;
  strain::EnrolmentTiming timing;
  double sequence_seconds = 27.5, distance_cm = 45, wait_seconds = 30, stall_seconds = 2;
  double rig_smoothness = live::kOutsideRigSmoothness;
  std::int64_t neutral_frames = 10, rig_iterations = face::ExampleRiggingOptions{}.iterations;
  bool quiet = false, no_rig = false, still_head = false;
  FlagParser flags(
      argv[0],
      "--strain udp://HOST:PORT | serial:/dev/ttyACM0[@BAUD]\n"
      "       --rgbd openni2[:URI] | sequence:DIR | synthetic[:SEED|:HEAD.glb][@HOST:PORT]\n"
      "       [--pose udp://HOST:PORT] --out DIR [--record DIR] [--quiet] [timing options]",
      "Enrolment, once per person: with the headset on and its display off, and the RGB-D\n"
      "camera outside the headset in front of you (about 45 cm, seeing the whole face), you\n"
      "make the 20 FACS-based expressions as the terminal prompts them, then the calibration\n"
      "sequence; strain is recorded meanwhile. The face is personalised from the neutral pose\n"
      "and the camera tracks all 28 channels. During the sequence the face's expressions are\n"
      "rigged to you from the depth of each held expression (example-based rigging: the lower\n"
      "face for FACE.model, then the upper face too; --no-rig skips it); at the end the\n"
      "camera's frames are tracked again with that face (the upper face's reference), and the\n"
      "per-user model is trained on it with cross-validation.\n"
      "Writes DIR/ME.model, DIR/FACE.model (for `run`), DIR/report.txt with PNG plots of the\n"
      "training fit and of the rigging's residual (DIR/rig_residual.png), and the data it\n"
      "trained on (DIR/enrolment.csv, DIR/sequence.csv, DIR/pose.csv); --record DIR2 also keeps\n"
      "the frames and the holds' prompts (DIR2/rgbd/, DIR2/rgbd/prompts.csv) for `personalize\n"
      "--examples` to redo the rigging offline (capture/live/README.md).");
  flags.AddString("strain", &strain_text, "SOURCE", "udp://HOST:PORT or serial:DEVICE[@BAUD]",
                  FlagParser::kRequired);
  flags.AddString(
      "rgbd", &rgbd_text, "SOURCE",
      "openni2[:URI], sequence:DIR or synthetic[:SEED|:HEAD.glb][@HOST:PORT] (synthetic: the "
      "camera outside the headset, 320x240 at 45 cm)",
      FlagParser::kRequired);
  flags.AddString("pose", &pose_text, "udp://HOST:PORT", "head pose datagrams (kept in pose.csv)");
  flags.AddString("out", &out_dir, "DIR", "where ME.model, FACE.model and the report go",
                  FlagParser::kRequired);
  flags.AddString("record", &record_dir, "DIR",
                  "also write the camera frames as DIR/rgbd/, with the holds' frame ranges and "
                  "prompts as DIR/rgbd/prompts.csv");
  flags.AddBool("no-rig", &no_rig,
                "FACE.model with the transferred expressions only (no example-based rigging from "
                "the holds)");
  flags.AddInt("rig-iterations", &rig_iterations, "N",
               "alternations of the example-based rigging, default 5");
  flags.AddDouble("rig-smoothness", &rig_smoothness, "W",
                  "weight of the rigging corrections' Laplacian regulariser, default 30 (the "
                  "outside camera's depth is coarser than the headset's: capture/live/README.md)");
  flags.AddBool("still-head", &still_head,
                "with --rgbd synthetic: the simulated person holds the head still in front of "
                "the camera (by default it sways up to 2 mm / 1.5 degrees per axis and moves with "
                "the expressions, as a seated person's does: capture/live/README.md)");
  flags.AddBool("quiet", &quiet, "no status line every 5 s");
  flags.AddString("face", &face_path, "GENERIC.fcface",
                  "the generic face model to personalise (default: generated)");
  flags.AddDouble("countdown", &timing.countdown_s, "S", "before each expression, default 3");
  flags.AddDouble("hold", &timing.hold_s, "S", "each expression held, default 4");
  flags.AddDouble("rest", &timing.rest_s, "S", "neutral after each expression, default 1.5");
  flags.AddDouble("sequence-seconds", &sequence_seconds, "S",
                  "the calibration sequence at the end, default 27.5");
  flags.AddDouble("camera-distance-cm", &distance_cm, "CM",
                  "about how far the camera is from your mouth, default 45");
  flags.AddInt("neutral-frames", &neutral_frames, "N",
               "camera frames of the neutral pose to personalise from, default 10");
  flags.AddDouble("wait-seconds", &wait_seconds, "S",
                  "how long to wait for the first strain sample, default 30");
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  std::string why;
  if (!timing.IsValid(&why)) return Fail(argv[0], why);
  if (!(sequence_seconds >= 3 && sequence_seconds <= 600))
    return Fail(argv[0], "--sequence-seconds must be in [3, 600]");
  if (!(distance_cm >= 20 && distance_cm <= 150))
    return Fail(argv[0], "--camera-distance-cm must be in [20, 150]");
  if (neutral_frames < 3 || neutral_frames > 100)
    return Fail(argv[0], "--neutral-frames must be in [3, 100]");
  if (!(wait_seconds > 0)) return Fail(argv[0], "--wait-seconds must be positive");
  if (rig_iterations < 0 || rig_iterations > 50)
    return Fail(argv[0], "--rig-iterations must be in [0, 50]");
  if (!(rig_smoothness > 0)) return Fail(argv[0], "--rig-smoothness must be positive");
  if (still_head && rgbd_text.rfind("synthetic", 0) != 0)
    return Fail(argv[0],
                "--still-head is for --rgbd synthetic (a real camera shows a real person's head, "
                "which no flag holds still)");
  const fs::path out = out_dir;
  const auto schedule = strain::EnrolmentSchedule(timing);
  const double script_end = schedule.back().end_s;
  const double total = script_end + sequence_seconds;

  live::EnrolmentInputs in;
  if (face_path.empty()) {
    in.generic = face::GenerateFaceModel();
  } else {
    auto loaded = face::LoadFaceModelAny(face_path);
    if (!loaded.ok()) return Fail(argv[0], loaded.message());
    in.generic = std::move(*loaded);
  }
  auto strain_source = strain::OpenStrainInput(strain_text);
  if (!strain_source.ok()) return Fail(argv[0], strain_source.message());
  in.strain = std::move(*strain_source);
  auto rgbd_spec = live::ParseRgbdSpec(rgbd_text);
  if (!rgbd_spec.ok()) return Fail(argv[0], rgbd_spec.message());
  if (rgbd_spec->kind == live::RgbdSpec::Kind::kSynthetic)
    std::fprintf(stderr, "enrol: preparing the synthetic camera (%s, outside the headset, %s)\n",
                 live::SyntheticPerson(*rgbd_spec).c_str(),
                 still_head ? "the head held still" : "the head moving as a seated person's");
  live::RgbdOpenOptions rgbd_options;
  rgbd_options.outside = true;
  rgbd_options.still_head = still_head;
  auto rgbd = live::OpenRgbdSource(*rgbd_spec, rgbd_options);
  if (!rgbd.ok()) return Fail(argv[0], rgbd.message());
  const face::CameraIntrinsics face_intrinsics = (*rgbd)->intrinsics();
  in.rgbd = std::move(*rgbd);
  if (!pose_text.empty()) {
    auto pose = live::OpenPoseSource(pose_text);
    if (!pose.ok()) return Fail(argv[0], pose.message());
    in.pose = std::move(*pose);
  }
  live::EnrolmentSessionOptions options;
  const strain::EnrolmentStep& neutral = schedule.front();
  // The neutral hold, once the face has settled.
  options.neutral_start_s = neutral.hold_start_s + 0.25 * timing.hold_s;
  options.neutral_end_s = neutral.hold_end_s;
  options.neutral_frames = static_cast<int>(neutral_frames);
  options.outside.camera_distance_m = distance_cm / 100;
  options.tracker.max_samples = 1600;
  options.record_dir = record_dir;
  if (!no_rig || !record_dir.empty()) options.example_schedule = schedule;
  const std::string strain_description = in.strain->description();
  auto started = live::EnrolmentSession::Start(std::move(in), options);
  if (!started.ok()) return Fail(argv[0], started.message());
  live::EnrolmentSession& session = **started;
  std::signal(SIGINT, StopEnrol);
  std::signal(SIGTERM, StopEnrol);
  std::fprintf(stderr,
               "enrol: strain from %s, camera %s%s. Sit facing the camera, about %.0f cm away, "
               "your whole face in view, the display off. The prompts start with the first strain "
               "sample: %zu expressions, then the calibration sequence (%.0f s in all).\n",
               strain_description.c_str(), rgbd_text.c_str(),
               pose_text.empty() ? "" : (", pose from " + pose_text).c_str(), distance_cm,
               schedule.size(), total);
  const auto waiting = std::chrono::steady_clock::now();
  while (session.Clock() < 0) {
    if (g_stop.load()) return Fail(argv[0], "interrupted before the first strain sample");
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - waiting).count() >
        wait_seconds)
      return Fail(argv[0], "no strain sample arrived on " + strain_description + " in " +
                               std::to_string(static_cast<int>(wait_seconds)) +
                               " s: is the board (or `simulate --live --enrolment`) sending?");
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  std::string shown;
  double next_status = 5;
  // The rigging starts with the calibration sequence (the holds are over; 10-15 s of CPU that
  // would otherwise follow it); joined before RunEnrol returns, however it returns.
  std::optional<Rigging> rigging;
  std::jthread rigging_thread;
  for (double t = session.Clock(); t < total; t = session.Clock()) {
    if (!no_rig && !rigging_thread.joinable() && t >= script_end) {
      if (std::optional<live::EnrolmentExamples> complete = session.CompleteExamples()) {
        rigging_thread = std::jthread([&rigging, examples = std::move(*complete), &face_intrinsics,
                                       rig_iterations, rig_smoothness] {
          rigging = RigTheFace(examples, face_intrinsics, static_cast<int>(rig_iterations),
                               rig_smoothness);
        });
      }
    }
    if (g_stop.load()) {
      // The rigging cannot be stopped half way: it ends (its 10-15 s at most) before enrol does.
      return Fail(argv[0], rigging_thread.joinable()
                               ? "interrupted: nothing written (ending once the rigging running "
                                 "meanwhile is done)"
                               : "interrupted: nothing written");
    }
    if (session.StrainSilence() > stall_seconds) {
      char line[200];
      std::snprintf(line, sizeof line,
                    "the strain stream stopped at %.1f s of %.1f s (%llu samples): is the board "
                    "still connected? Nothing written",
                    t - session.StrainSilence(), total,
                    static_cast<unsigned long long>(session.strain_samples()));
      return Fail(argv[0], line);
    }
    // A camera that gave nothing to personalise from will not recover: say so now, not at the end.
    if (!session.personalised()) {
      const std::string problem = session.camera_problem();
      if (!problem.empty()) return Fail(argv[0], "camera: " + problem + ". Nothing written");
    }
    const std::string prompt = PromptAt(schedule, sequence_seconds, t);
    if (prompt != shown) {
      std::fprintf(stderr, "%s\n", prompt.c_str());
      shown = prompt;
    }
    if (!quiet && t >= next_status) {
      std::fprintf(stderr, "enrol: %.0f s of %.0f s: %llu strain samples, %llu frames tracked%s\n",
                   t, total, static_cast<unsigned long long>(session.strain_samples()),
                   static_cast<unsigned long long>(session.tracked_frames()),
                   session.personalised() ? "" : " (personalising the face)");
      next_status += 5;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  std::fprintf(stderr, "done: all %zu expressions and the calibration sequence recorded\n",
               schedule.size());
  live::EnrolmentCapture capture = session.Finish();
  if (!capture.face) {
    return Fail(argv[0],
                "the face could not be personalised: " +
                    (capture.problem.empty() ? std::string("no reason") : capture.problem));
  }
  // The holds' examples: prompts.csv for the recording, and the rigging of FACE.model.
  const live::OutsideFace& face = *capture.face;
  if (!record_dir.empty() && !capture.examples.empty()) {
    if (Status p =
            live::SaveHoldPrompts(fs::path(record_dir) / "rgbd/prompts.csv", capture.examples);
        !p.ok())
      return Fail(argv[0], "recording the prompts: " + p.message());
  }
  if (rigging_thread.joinable()) {
    rigging_thread.join();  // Started with the calibration sequence.
  } else if (!no_rig) {
    rigging = RigTheFace({face, capture.examples, capture.neutral_depth}, face_intrinsics,
                         static_cast<int>(rig_iterations), rig_smoothness);
  }
  std::optional<live::RiggedEnrolment> rigged;
  std::string rig_problem;
  if (rigging) {
    rigged = std::move(rigging->rigged);
    rig_problem = rigging->problem;
  }

  // The upper face's reference (capture/live/README.md, "The upper face's reference"): the live
  // tracking's upper channels are the transferred generic expressions'; with the rigging done, its
  // second pass refined the upper expressions from the holds too, and the kept frames are tracked
  // again with that face. Without the rigging, or when either step fails, the live tracking's
  // reference is trained on, as the report says.
  std::string reference_note;
  std::optional<face::ExampleRiggingResult> upper_rig;
  std::size_t live_frames = capture.frames.size();
  if (rigged) {
    if (!rigging->upper) {
      reference_note = rigging->upper_problem;
    } else {
      std::fprintf(stderr,
                   "enrol: re-tracking %zu camera frames (full face) with the rigged face for the "
                   "upper face's reference...\n",
                   capture.reference_frames.size());
      auto retracked = live::RetrackReference(capture.reference_frames, *rigging->upper,
                                              face_intrinsics, face.outside_camera_from_model,
                                              capture.neutral_depth, options.tracker, stderr);
      if (!retracked.ok()) {
        reference_note = retracked.message();
      } else {
        upper_rig = std::move(rigging->upper_details);
        capture.frames = std::move(*retracked);
      }
    }
    if (!reference_note.empty())
      std::fprintf(stderr, "enrol: %s: training on the live tracking's reference\n",
                   reference_note.c_str());
  } else {
    reference_note = no_rig ? "not rigged (--no-rig)" : "the rigging failed (" + rig_problem + ")";
  }

  auto data = live::BuildEnrolment(capture, schedule, total, {});
  if (!data.ok()) return Fail(argv[0], data.message() + ". Nothing written");

  strain::TrainOptions train;
  train.linear.ridge_candidates = {0,    1e-6, 1e-5, 1e-4,
                                   1e-3, 1e-2, 1e-1};  // train --cross-validate
  std::fprintf(stderr,
               "enrol: training ME.model on %zu samples against the tracked face (5-fold "
               "cross-validation over %zu ridge penalties), its GMM on the %zu samples of the "
               "calibration sequence...\n",
               data->training.size(), train.linear.ridge_candidates.size(), data->sequence.size());
  auto trained = strain::TrainUserModel(data->training, data->sequence, train);
  if (!trained.ok()) return Fail(argv[0], "training: " + trained.message());
  const Fit fit = TrainingFit(trained->model, data->training);

  // Everything atomically; the models last, so a crash leaves no model without its data. The folder
  // is made only now: a failed enrolment leaves nothing behind.
  {
    std::error_code ec;
    fs::create_directories(out, ec);
    if (ec) return Fail(argv[0], out_dir + ": cannot create the folder: " + ec.message());
  }
  Status s = strain::SaveRecording(out / "enrolment.csv", data->training);
  if (s.ok()) s = strain::SaveRecording(out / "sequence.csv", data->sequence);
  if (s.ok() && !capture.poses.empty()) s = WritePoses(out / "pose.csv", capture.poses);
  std::vector<std::string> plots;
  if (s.ok()) {
    std::fprintf(stderr, "enrol: plotting the training fit...\n");
    s = WritePlots(out, data->training, fit, train.linear.ridge_candidates, trained->linear.cv_mse,
                   &plots);
  }
  if (s.ok() && rigged) {
    strain::cli::Series residual{"the examples' point-to-plane RMS", {}, {}};
    for (std::size_t i = 0; i < rigged->details.residual_m.size(); ++i) {
      residual.x.push_back(static_cast<double>(i));
      residual.y.push_back(1000.0 * rigged->details.residual_m[i]);
    }
    s = strain::cli::SaveLinePlot(out / "rig_residual.png",
                                  "example rigging: residual per alternation (0 = transferred)",
                                  "alternation", "mm", {residual});
    if (s.ok()) plots.push_back("rig_residual.png");
  }
  std::string report;
  Appendf(&report, "# facecast-capture enrol\n\n");
  Appendf(&report, "strain %s: %zu samples (%llu malformed, %llu lost)\n",
          strain_description.c_str(), capture.strain.size(),
          static_cast<unsigned long long>(capture.strain_stats.malformed),
          static_cast<unsigned long long>(capture.strain_stats.lost));
  Appendf(&report,
          "camera %s: %llu frames, %llu errors, %zu tracked (full face, %.2f ms each), %llu not "
          "tracked (buffer full)\n",
          rgbd_text.c_str(), static_cast<unsigned long long>(capture.camera_frames),
          static_cast<unsigned long long>(capture.camera_errors), capture.frames.size(),
          capture.tracking_ms, static_cast<unsigned long long>(capture.dropped_frames));
  Appendf(&report, "head pose: %zu samples%s\n", capture.poses.size(),
          pose_text.empty() ? " (no --pose)" : " (pose.csv)");
  Appendf(&report, "script: %zu expressions, %.1f s; calibration sequence %.1f s\n\n",
          schedule.size(), script_end, sequence_seconds);
  Appendf(&report,
          "FACE.model: personalised from the neutral pose in %.1f s: %zu depth points, nose tip at "
          "%.0f mm; residual %.3f mm (identity fit %.3f mm); ICP fitness %.3f\n",
          capture.personalize_s, face.depth_points, face.nose_tip_camera.z() * 1000.0,
          face.details.neutral_residual_m * 1000.0, face.details.identity_residual_m * 1000.0,
          face.details.icp.fitness);
  Appendf(&report,
          "camera pose lock (outside): inlier RMSE %.2f mm, fitness %.2f, confidence %.2f%s\n\n",
          capture.lock.inlier_rmse * 1000.0, capture.lock.fitness, capture.lock.confidence,
          capture.lock.unsure ? " (UNSURE)" : "");
  Appendf(&report,
          "training: %zu samples (%.0f %% of the script had a tracked frame near), ridge %g by "
          "cross-validation\n",
          data->training.size(), 100 * data->covered, trained->linear.ridge);
  Appendf(&report, "  lambda      CV MSE\n");
  for (std::size_t i = 0; i < trained->linear.cv_mse.size(); ++i)
    Appendf(&report, "  %-10g  %.6f\n", train.linear.ridge_candidates[i],
            trained->linear.cv_mse[i]);
  Appendf(&report, "training fit against the reference: upper-face RMSE %.4f, lower-face %.4f\n",
          fit.upper_rmse, fit.lower_rmse);
  Appendf(&report, "  channel              RMSE\n");
  for (int c = 0; c < kChannelCount; ++c)
    Appendf(&report, "  %-20s %.4f\n", std::string(kChannels[c].name).c_str(),
            fit.rmse[static_cast<std::size_t>(c)]);
  if (upper_rig) {
    Appendf(&report,
            "\nthe upper face's reference: %zu kept frames (the face's box %dx%d, %llu not kept) "
            "re-tracked in full-face mode with the face rigged from the holds, upper expressions "
            "included (its second pass: residual %.3f -> %.3f mm); the live tracking had %zu\n",
            capture.frames.size(), capture.face_box.width, capture.face_box.height,
            static_cast<unsigned long long>(capture.reference_frames_dropped),
            1000.0 * upper_rig->residual_m.front(), 1000.0 * upper_rig->residual_m.back(),
            live_frames);
    Appendf(&report, "  magnitude rigged / transferred:");
    for (int c = 0; c < kUpperChannelCount; ++c)
      Appendf(&report, " %s %.2f", std::string(kChannels[c].name).c_str(),
              upper_rig->magnitude_ratio[c]);
    Appendf(&report,
            "\n  estimated upper-face weights per hold (prompted -> estimated, where either is "
            "0.05 or more):\n");
    for (std::size_t e = 0; e < capture.examples.size() && e < upper_rig->weights.size(); ++e) {
      const live::HoldExample& h = capture.examples[e];
      Appendf(&report, "  %-16s", h.example.name.c_str());
      for (int c = 0; c < kUpperChannelCount; ++c) {
        const float p = h.example.prompt[c], w = upper_rig->weights[e][c];
        if (p < 0.05f && w < 0.05f) continue;
        Appendf(&report, " %s %.2f->%.2f", std::string(kChannels[c].name).c_str(), p, w);
      }
      Appendf(&report, "\n");
    }
  } else {
    Appendf(&report,
            "\nthe upper face's reference: the live tracking's (the transferred upper "
            "expressions): %s\n",
            reference_note.c_str());
  }
  Appendf(&report, "\nexpressions (largest channel change from neutral, as tracked):\n");
  for (int e = 0; e < strain::kEnrolmentExpressionCount; ++e)
    Appendf(&report, "  %-16s %.2f\n",
            std::string(strain::EnrolmentExpressions()[static_cast<std::size_t>(e)].name).c_str(),
            data->movement[static_cast<std::size_t>(e)]);
  Appendf(&report,
          "\nGMM: %d components over the calibration sequence, log-likelihood %.3f per frame\n",
          static_cast<int>(trained->gmm.gmm.size()), trained->gmm.log_likelihood);
  if (rigged) {
    const face::ExampleRiggingResult& r = rigged->details;
    Appendf(&report,
            "\nexample rigging: %zu examples (%zu holds + the personalisation's neutral), "
            "point-to-plane residual %.3f mm with the transferred expressions -> %.3f mm "
            "rigged; per alternation (mm):",
            rigged->examples, capture.examples.size(), 1000.0 * r.residual_m.front(),
            1000.0 * r.residual_m.back());
    for (double m : r.residual_m) Appendf(&report, " %.3f", 1000.0 * m);
    Appendf(&report,
            "\n  b0 moved %.3f mm RMS; expressions refined over %d vertices; magnitude "
            "rigged / transferred:",
            1000.0 * r.neutral_correction_rms_m, r.free_vertices);
    for (int c = kFirstLowerChannel; c < kChannelCount; ++c)
      Appendf(&report, " %s %.2f", std::string(kChannels[c].name).c_str(), r.magnitude_ratio[c]);
    Appendf(&report,
            "\n  estimated lower-face weights per hold (prompted -> estimated, where "
            "either is 0.05 or more):\n");
    for (std::size_t e = 0; e < capture.examples.size() && e < r.weights.size(); ++e) {
      const live::HoldExample& h = capture.examples[e];
      Appendf(&report, "  %-16s frames %d-%d:", h.example.name.c_str(), h.first_frame,
              h.last_frame);
      for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
        const float p = h.example.prompt[c], w = r.weights[e][c];
        if (p < 0.05f && w < 0.05f) continue;
        Appendf(&report, " %s %.2f->%.2f", std::string(kChannels[c].name).c_str(), p, w);
      }
      Appendf(&report, "\n");
    }
  } else {
    Appendf(&report, "\nexample rigging: %s: FACE.model has the transferred expressions\n",
            no_rig ? "skipped (--no-rig)" : ("FAILED, " + rig_problem).c_str());
  }
  if (!record_dir.empty() && capture.neutral_first_frame >= 0) {
    Appendf(&report,
            "offline (the same personalisation and rigging from the recording): facecast-capture "
            "personalize --sequence %s/rgbd --first-frame %d --frames %d --outside-camera-cm %g "
            "--examples %s/rgbd --rig-iterations %lld --rig-smoothness %g --out FACE.model\n",
            record_dir.c_str(), capture.neutral_first_frame, capture.neutral_frame_count,
            distance_cm, record_dir.c_str(), static_cast<long long>(rig_iterations),
            rig_smoothness);
  }
  Appendf(&report, "plots:");
  for (const std::string& p : plots) Appendf(&report, " %s", p.c_str());
  Appendf(&report, "\n");
  if (s.ok()) s = WriteFileAtomically(out / "report.txt", report);
  if (s.ok()) s = face::SavePersonalFace(rigged ? rigged->face : face.face, out / "FACE.model");
  if (s.ok()) s = strain::SaveUserModel(out / "ME.model", trained->model);
  if (!s.ok()) return Fail(argv[0], s.message());
  char rig_line[96] = ", not rigged";
  if (rigged) {
    std::snprintf(rig_line, sizeof rig_line, ", rigged: the examples' residual %.3f -> %.3f mm",
                  1000.0 * rigged->details.residual_m.front(),
                  1000.0 * rigged->details.residual_m.back());
  }
  std::printf(
      "wrote %s/ME.model (ridge %g, training upper-face RMSE %.4f against the camera's "
      "reference), %s/FACE.model (residual %.3f mm%s) and %s/report.txt with %zu plots\n",
      out_dir.c_str(), trained->linear.ridge, fit.upper_rmse, out_dir.c_str(),
      face.details.neutral_residual_m * 1000.0, rig_line, out_dir.c_str(), plots.size());
  return 0;
}

const CommandRegistration kEnrol{
    {"enrol", "once per person: the 20 expressions -> ME.model, FACE.model, a report", &RunEnrol}};

}  // namespace
}  // namespace facecast::capture
