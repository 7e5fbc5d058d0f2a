// facecast-capture track: per-frame lower-face tracking of a recorded sequence.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "command.h"
#include "depth_preview.h"
#include "facecast/capture/face/correctives.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/landmark_transfer.h"
#include "facecast/capture/face/lip_landmarks.h"
#include "facecast/capture/face/lip_regressor.h"
#include "facecast/capture/face/personalize.h"
#include "facecast/capture/face/sequence.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/capture/face/tracker.h"
#include "facecast/shared/axis_ticks.h"
#include "facecast/shared/cli.h"
#include "facecast/shared/csv.h"
#include "facecast/shared/files.h"
#include "facecast/shared/flags.h"
#include "facecast/shared/progress.h"

namespace facecast::capture::face {
namespace {

// Per-channel error of `estimate` rows against SEQ_DIR/truth.csv (matched by row), on stderr.
void ReportAccuracy(const std::filesystem::path& truth_path, const std::vector<double>& times,
                    const std::vector<std::array<float, kChannelCount>>& estimate) {
  Result<CsvTable> truth = CsvTable::Load(truth_path);
  if (!truth.ok()) return;
  std::fprintf(stderr, "track: accuracy against %s (mean abs error, RMS error, max error):\n",
               truth_path.c_str());
  double total = 0.0;
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    std::string column = "b.";
    auto col = truth->Column(column.append(kChannels[c].name));
    if (!col) continue;
    double abs_sum = 0.0, sq = 0.0, worst = 0.0;
    int n = 0;
    for (std::size_t i = 0; i < estimate.size() && i < truth->row_count(); ++i) {
      if (std::isnan(times[i])) continue;
      Result<double> want = truth->Number(i, *col);
      if (!want.ok()) continue;
      const double e = estimate[i][c] - *want;
      abs_sum += std::abs(e);
      sq += e * e;
      worst = std::max(worst, std::abs(e));
      ++n;
    }
    if (n == 0) continue;
    total += abs_sum / n;
    std::fprintf(stderr, "  %-20s %.3f %.3f %.3f\n", std::string(kChannels[c].name).c_str(),
                 abs_sum / n, std::sqrt(sq / n), worst);
  }
  std::fprintf(stderr, "  %-20s %.3f\n", "mean over channels", total / kLowerChannelCount);
}

// --plot: six channels, one panel each, sharing a time axis; the estimate in blue and, with
// SEQ_DIR/truth.csv, the truth in dark grey. A legend above the panels says which is which.
// Text is drawn without anti-aliasing so the two trace colours appear only where they are meant.
const cv::Scalar kTruthColour(60, 60, 60), kEstimateColour(200, 80, 0);

constexpr int kPlotPanels = 6, kPlotW = 1000, kPlotLeft = 60, kPlotRight = 20, kPlotHeader = 64,
              kPlotPanel = 100, kPlotGap = 10, kPlotFooter = 50;
constexpr int kPlotH = kPlotHeader + kPlotPanels * (kPlotPanel + kPlotGap) + kPlotFooter;

void PlotText(cv::Mat* image, const std::string& s, cv::Point at, double scale) {
  cv::putText(*image, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 0, 0), 1, cv::LINE_8);
}

std::string PlotNumber(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g", v);
  return b;
}

// The time axis: the tracked frames' timestamps (the truth's too), or [0, 1] without any, widened
// to its 1-2-5 ticks (NiceTicks, as the strain CLI's charts).
struct TimeAxis {
  double t0 = INFINITY, t1 = -INFINITY;
  std::vector<double> ticks;
  int X(double t) const {
    return kPlotLeft + static_cast<int>((t - t0) / (t1 - t0) * (kPlotW - kPlotLeft - kPlotRight));
  }
};

TimeAxis PlotTimeAxis(const std::vector<double>& times, const CsvTable* truth,
                      std::optional<std::size_t> truth_t) {
  TimeAxis axis;
  for (double t : times) {
    if (!std::isnan(t)) axis.t0 = std::min(axis.t0, t), axis.t1 = std::max(axis.t1, t);
  }
  if (truth && truth_t) {
    for (std::size_t i = 0; i < truth->row_count(); ++i) {
      Result<double> t = truth->Number(i, *truth_t);
      if (t.ok()) axis.t0 = std::min(axis.t0, *t), axis.t1 = std::max(axis.t1, *t);
    }
  }
  if (!(axis.t1 > axis.t0)) {
    axis.t1 = std::isfinite(axis.t0) ? axis.t0 + 1.0 : 1.0;
    axis.t0 = std::isfinite(axis.t0) ? axis.t0 : 0.0;
  }
  axis.ticks = NiceTicks(axis.t0, axis.t1);
  axis.t0 = axis.ticks.front();
  axis.t1 = axis.ticks.back();
  return axis;
}

// Panel k: channel `name`'s truth (when the truth has it) and estimate over time, with its grid.
void DrawTracePanel(cv::Mat* image, int k, const char* name, const TimeAxis& axis,
                    const CsvTable* truth, std::optional<std::size_t> truth_t,
                    const std::vector<double>& times,
                    const std::vector<std::array<float, kChannelCount>>& estimate) {
  const int c = *ChannelIndex(name);
  const int top = kPlotHeader + k * (kPlotPanel + kPlotGap), bottom = top + kPlotPanel;
  auto y = [&](double w) {
    return bottom - static_cast<int>(std::clamp(w, 0.0, 1.0) * kPlotPanel);
  };
  // Grid: weight 0, 0.5, 1 and the time axis' inner ticks; a frame around the panel.
  for (int g = 0; g <= 2; ++g) {
    const double w = 0.5 * g;
    cv::line(*image, {kPlotLeft, y(w)}, {kPlotW - kPlotRight, y(w)}, cv::Scalar(225, 225, 225), 1);
    PlotText(image, PlotNumber(w), {kPlotLeft - 32, y(w) + 5}, 0.4);
  }
  for (std::size_t g = 1; g + 1 < axis.ticks.size(); ++g) {
    const int gx = axis.X(axis.ticks[g]);
    cv::line(*image, {gx, top}, {gx, bottom}, cv::Scalar(225, 225, 225), 1);
  }
  cv::rectangle(*image, {kPlotLeft, top}, {kPlotW - kPlotRight, bottom}, cv::Scalar(0, 0, 0), 1);
  PlotText(image, name, {kPlotLeft + 6, top + 16}, 0.45);
  std::string column = "b.";
  if (truth) {
    if (auto col = truth->Column(column.append(name))) {
      for (std::size_t i = 1; i < truth->row_count(); ++i) {
        Result<double> a = truth->Number(i - 1, *col), b = truth->Number(i, *col);
        double ta = NAN, tb = NAN;
        if (truth_t) {
          Result<double> ra = truth->Number(i - 1, *truth_t), rb = truth->Number(i, *truth_t);
          if (ra.ok() && rb.ok()) ta = *ra, tb = *rb;
        } else if (i < times.size()) {
          ta = times[i - 1], tb = times[i];
        }
        if (a.ok() && b.ok() && !std::isnan(ta) && !std::isnan(tb))
          cv::line(*image, {axis.X(ta), y(*a)}, {axis.X(tb), y(*b)}, kTruthColour, 2, cv::LINE_8);
      }
    }
  }
  for (std::size_t i = 1; i < estimate.size(); ++i) {
    if (!std::isnan(times[i]) && !std::isnan(times[i - 1])) {
      cv::line(*image, {axis.X(times[i - 1]), y(estimate[i - 1][c])},
               {axis.X(times[i]), y(estimate[i][c])}, kEstimateColour, 1, cv::LINE_8);
    }
  }
}

Status PlotTraces(const std::filesystem::path& truth_path, const std::vector<double>& times,
                  const std::vector<std::array<float, kChannelCount>>& estimate,
                  const std::string& png) {
  Result<CsvTable> loaded = CsvTable::Load(truth_path);
  const CsvTable* truth = loaded.ok() ? &*loaded : nullptr;
  const std::optional<std::size_t> truth_t = truth ? truth->Column("t") : std::nullopt;
  const char* names[] = {"jawOpen",        "mouthFunnel",         "mouthPucker",
                         "mouthSmileLeft", "mouthLowerDownRight", "mouthRollLower"};
  cv::Mat image(kPlotH, kPlotW, CV_8UC3, cv::Scalar(255, 255, 255));
  const TimeAxis axis = PlotTimeAxis(times, truth, truth_t);
  PlotText(&image,
           std::string("track: blendshape weight over time, truth against estimate") +
               (truth ? "" : " (no truth.csv: estimate only)"),
           {kPlotLeft, 22}, 0.6);
  int legend_x = kPlotLeft;
  auto legend = [&](const cv::Scalar& colour, const std::string& label) {
    cv::line(image, {legend_x, 44}, {legend_x + 30, 44}, colour, 3, cv::LINE_8);
    PlotText(&image, label, {legend_x + 38, 49}, 0.5);
    legend_x += 60 + 10 * static_cast<int>(label.size());
  };
  if (truth) legend(kTruthColour, "truth (" + truth_path.filename().string() + ")");
  legend(kEstimateColour, "estimate (track)");
  for (int k = 0; k < kPlotPanels; ++k)
    DrawTracePanel(&image, k, names[k], axis, truth, truth_t, times, estimate);
  // The shared time axis under the last panel.
  const int bottom = kPlotHeader + kPlotPanels * (kPlotPanel + kPlotGap) - kPlotGap;
  for (double t : axis.ticks) {
    const int gx = axis.X(t);
    cv::line(image, {gx, bottom}, {gx, bottom + 5}, cv::Scalar(0, 0, 0), 1);
    PlotText(&image, PlotNumber(t), {gx - 12, bottom + 20}, 0.4);
  }
  PlotText(&image, "time (s)", {kPlotW / 2 - 30, bottom + 42}, 0.5);
  PlotText(&image, "weight", {4, kPlotHeader - 16}, 0.4);
  std::vector<unsigned char> bytes;
  if (!cv::imencode(".png", image, bytes)) return Status::Error(png + ": PNG encoding failed");
  return WriteFileAtomically(png, std::string(bytes.begin(), bytes.end()));
}

// With SEQ_DIR/camera_from_model.txt (written by render): how far the locked pose is from the
// true one, at the mouth centre and in rotation, on stderr.
Result<Eigen::Isometry3f> ReadPose(const std::filesystem::path& path) {
  Result<std::string> text = ReadFile(path);
  if (!text.ok()) return text.status();
  std::istringstream in(*text);
  std::string line;
  Eigen::Matrix4f m;
  int row = 0;
  while (row < 4 && std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    for (int c = 0; c < 4; ++c) fields >> m(row, c);
    if (!fields)
      return Status::Error(path.string() + ": line '" + line + "': expected four numbers");
    ++row;
  }
  if (row < 4) return Status::Error(path.string() + ": expected four rows of the 4x4 pose");
  Eigen::Isometry3f pose;
  pose.matrix() = m;
  return pose;
}

void ReportPoseError(const std::filesystem::path& path, const Eigen::Isometry3f& locked,
                     const FaceModel& model, const char* when) {
  Result<Eigen::Isometry3f> read = ReadPose(path);
  if (!read.ok()) {
    if (std::filesystem::exists(path)) std::fprintf(stderr, "track: %s\n", read.message().c_str());
    return;
  }
  const Eigen::Isometry3f& truth = *read;
  const Eigen::Vector3f mouth = MouthCentre(model);
  const float mm = 1000.0f * (locked * mouth - truth * mouth).norm();
  const float deg =
      Eigen::AngleAxisf(locked.linear() * truth.linear().transpose()).angle() * 57.2957795f;
  std::fprintf(stderr, "track: pose error %s against %s: %.2f mm at the mouth, %.2f degrees\n",
               when, path.c_str(), mm, deg);
}

std::vector<std::string> OutputHeader() {
  std::vector<std::string> header = {"t"};
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    std::string name = "b.";
    header.push_back(name.append(kChannels[c].name));
  }
  return header;
}

// Live RGB-D camera (depth only): says at once when this OpenCV has no depth backend.
int TrackLive(const char* program, const PersonalFace& face, const TrackerOptions& options,
              int index, std::int64_t frames, const std::string& out) {
  std::fprintf(stderr, "track: %s\n", DescribeDepthBackends().c_str());
  Result<std::unique_ptr<RgbdSource>> camera = OpenLiveDepthCamera(index);
  if (!camera.ok()) return Fail(program, camera.message());
  Result<std::unique_ptr<FaceTracker>> tracker =
      FaceTracker::Create(face.model, (*camera)->intrinsics(), face.camera_from_model, options);
  if (!tracker.ok()) return Fail(program, tracker.message());
  CsvWriter csv(OutputHeader());
  RgbdFrame frame;
  TrackResult result;
  bool locked = false;
  for (std::int64_t i = 0; i < frames; ++i) {
    bool end = false;
    Status s = (*camera)->Next(&frame, &end);
    if (end) break;
    if (!s.ok()) {
      std::fprintf(stderr, "track: live frame %lld skipped: %s\n", static_cast<long long>(i),
                   s.message().c_str());
      continue;
    }
    if (!locked) locked = ((*tracker)->LockPose(frame), true);
    (*tracker)->Track(frame, nullptr, &result);
    std::vector<double> row = {frame.time_s};
    for (int c = kFirstLowerChannel; c < kChannelCount; ++c) row.push_back(result.weights[c]);
    csv.AddRow(row);
  }
  if (Status s = csv.Save(out); !s.ok()) return Fail(program, s.message());
  return 0;
}

// What the command line asks for.
struct TrackFlags {
  std::string face_path, sequence, out, regressor_path, diagnostics_path, plot_path, preview_dir;
  std::int64_t identity = -1, live = -1, live_frames = 300;
  bool no_landmarks = false, oracle_landmarks = false, oracle_pose = false;
  bool regressor_given = false, transfer_landmarks = false;
  TrackerOptions tracker;
};

std::optional<int> ParseTrackFlags(int argc, char** argv, TrackFlags* f) {
  FlagParser flags(
      argv[0], "--face FACE.model (--sequence SEQ_DIR | --live INDEX) --out B.csv [options]",
      "Tracks the 20 lower-face channels in every frame of a recorded sequence and writes them as\n"
      "t + b.<name> (one row per frame that could be read; a missing or corrupt frame is reported\n"
      "and skipped). --face takes a personalised FACE.model (facecast-capture personalize) or a\n"
      "generic model (.fcface, or any ARKit-named .glb) used as it is. When SEQ_DIR has "
      "truth.csv,\n"
      "the per-channel error is reported on stderr.");
  flags.AddString("face", &f->face_path, "FACE.model", "personalised (or generic) face model",
                  FlagParser::kRequired);
  flags.AddString("sequence", &f->sequence, "SEQ_DIR", "recorded sequence folder (or --live)");
  flags.AddInt("live", &f->live, "INDEX",
               "track live camera INDEX through OpenCV's depth backends instead");
  flags.AddInt("live-frames", &f->live_frames, "N", "with --live: frames to track (default 300)");
  flags.AddString("out", &f->out, "B.csv", "output weights", FlagParser::kRequired);
  flags.AddInt("identity", &f->identity, "K",
               "apply generated identity K to a generic .fcface (oracle, for evaluation)");
  flags.AddString("regressor", &f->regressor_path, "LIPS.sdm",
                  "lip landmark regressor (default: $FACECAST_LIPS or the committed "
                  "assets/face/facecast_lips.sdm)");
  flags.AddBool("no-landmarks", &f->no_landmarks,
                "ignore the lip landmark regressor (depth terms only)");
  flags.AddString(
      "diagnostics", &f->diagnostics_path, "D.csv",
      "also write t,residual_mm,landmark_rms_px,confidence,associated,qp_iterations,flags per "
      "frame");
  flags.AddString(
      "plot", &f->plot_path, "PNG",
      "also write six channels' traces over time (with truth.csv: truth against estimate)");
  flags.AddBool("transfer-landmarks", &f->transfer_landmarks,
                "a glTF rig's lip landmarks carried over from the generated face instead of "
                "defined on its own mouth (to compare)");
  flags.AddBool("truth-landmarks", &f->oracle_landmarks,
                "use SEQ_DIR/landmarks.csv as the lip features (oracle, for evaluation)");
  flags.AddBool("truth-pose", &f->oracle_pose,
                "use SEQ_DIR/camera_from_model.txt as the headset pose, no lock (oracle, for "
                "evaluation)");
  f->tracker.Register(&flags);
  flags.AddString(
      "preview", &f->preview_dir, "DIR",
      "also write DIR/NNNNNN.png per frame read: its depth colour-mapped (near red, far "
      "blue, no measurement black) with a scale in mm, for people");
  if (auto exit = flags.Parse(argc, argv)) return exit;
  f->regressor_given = flags.Given("regressor");
  return std::nullopt;
}

// The face to track with: loaded, given --identity, and with lip landmarks found on its geometry
// when it has none (any glTF rig; then --no-landmarks when none can be found).
Result<PersonalFace> PrepareFace(TrackFlags* f) {
  Result<PersonalFace> face = LoadAnyFace(f->face_path);
  if (!face.ok()) return face.status();
  if (f->identity >= 0) {
    if (face->model.identity.empty())
      return Status::Error("--identity needs a model with an identity basis (.fcface)");
    face->model = MakeAvatar(face->model, static_cast<std::uint64_t>(f->identity),
                             /*transfer_expressions=*/true);
    face->camera_from_model = NominalCameraFromModel(face->model);
  }
  if (f->live >= 0 || f->no_landmarks || !face->model.landmarks.empty()) return face;
  // Defined on the rig's own mouth opening, lip profile and colours (lip_landmarks.h); a rig
  // without a mouth opening gets the generated face's carried over (landmark_transfer.h).
  const char* how = "found on its geometry";
  Result<LipLandmarks> found = f->transfer_landmarks
                                   ? Result<LipLandmarks>(Status::Error("--transfer-landmarks"))
                                   : FindLipLandmarks(face->model);
  if (found.ok()) {
    face->model.landmarks = std::move(found->vertices);
  } else {
    Result<std::vector<std::int32_t>> marks =
        TransferLipLandmarks(GenerateFaceModel(), face->model);
    if (!marks.ok()) {
      std::fprintf(stderr, "track: %s: %s; %s; depth terms only\n", f->face_path.c_str(),
                   found.message().c_str(), marks.message().c_str());
      f->no_landmarks = true;
      return face;
    }
    face->model.landmarks = std::move(*marks);
    how = f->transfer_landmarks ? "carried over from the generated face"
                                : "carried over from the generated face (no mouth opening found)";
  }
  std::fprintf(stderr, "track: %s has no lip landmarks: %zu %s (sigma %.1f px)\n",
               f->face_path.c_str(), face->model.landmarks.size(), how,
               f->tracker.landmark_sigma_px);
  return face;
}

// The lip regressor (null: depth terms only), checked against the tracker's landmark count.
Result<std::unique_ptr<LipRegressor>> LoadRegressor(TrackFlags* f, const FaceTracker& tracker) {
  if (!f->no_landmarks && f->regressor_path.empty() && !f->regressor_given)
    f->regressor_path = DefaultLipRegressorPath();
  if (f->no_landmarks || f->regressor_path.empty()) {
    std::fprintf(stderr, "track: no lip regressor: depth terms only\n");
    return std::unique_ptr<LipRegressor>();
  }
  std::fprintf(stderr, "track: lip regressor %s\n", f->regressor_path.c_str());
  Result<std::unique_ptr<LipRegressor>> loaded = LipRegressor::Load(f->regressor_path);
  if (!loaded.ok()) return loaded.status();
  if ((*loaded)->landmark_count() != tracker.landmark_count()) {
    return Status::Error(f->regressor_path + ": regressor has " +
                         std::to_string((*loaded)->landmark_count()) +
                         " landmarks, the face model " + std::to_string(tracker.landmark_count()));
  }
  return loaded;
}

// SEQ_DIR/landmarks.csv (t, then u,v per landmark): the --truth-landmarks oracle, per frame.
Result<std::vector<std::vector<Eigen::Vector2f>>> LoadTruthLandmarks(const std::string& sequence) {
  Result<CsvTable> table = CsvTable::Load(std::filesystem::path(sequence) / "landmarks.csv");
  if (!table.ok()) return table.status();
  std::vector<std::vector<Eigen::Vector2f>> marks;
  for (std::size_t r = 0; r < table->row_count(); ++r) {
    std::vector<Eigen::Vector2f> row;
    for (std::size_t c = 1; c + 1 < table->column_count(); c += 2) {
      Result<double> u = table->Number(r, c), v = table->Number(r, c + 1);
      if (!u.ok()) return u.status();
      if (!v.ok()) return v.status();
      row.emplace_back(static_cast<float>(*u), static_cast<float>(*v));
    }
    marks.push_back(std::move(row));
  }
  return marks;
}

Status WriteDepthPreview(const std::string& dir, int index, const RgbdFrame& frame,
                         double depth_unit_m) {
  char name[32];
  std::snprintf(name, sizeof name, "%06d.png", index);
  const std::filesystem::path path = std::filesystem::path(dir) / name;
  std::vector<unsigned char> png;
  if (!cv::imencode(".png", DepthPreview(frame.depth, depth_unit_m), png))
    return Status::Error(path.string() + ": PNG encoding failed");
  return WriteFileAtomically(path, std::string(png.begin(), png.end()));
}

void ReportLock(const FaceTracker& tracker, const std::string& sequence, const FaceModel& model) {
  const LockSummary& lock = tracker.lock_summary();
  std::fprintf(stderr,
               "track: pose locked (%d starts searched): inlier RMSE %.2f mm, fitness %.3f, "
               "confidence %.2f%s\n",
               lock.starts, lock.inlier_rmse * 1000.0, lock.fitness, lock.confidence,
               lock.unsure ? " -- UNSURE: every frame is flagged lower-face-lost" : "");
  std::fprintf(stderr, "track: %d depth samples, %d landmarks\n", tracker.sample_count(),
               tracker.landmark_count());
  ReportPoseError(std::filesystem::path(sequence) / "camera_from_model.txt",
                  tracker.camera_from_model(), model, "at the lock");
}

// What the frame loop produced: the two CSVs and, per frame (NaN time: skipped), the estimate.
struct TrackedSequence {
  CsvWriter csv{OutputHeader()};
  CsvWriter diagnostics{{"t", "residual_mm", "landmark_rms_px", "confidence", "associated",
                         "qp_iterations", "flags"}};
  std::vector<double> times;
  std::vector<std::array<float, kChannelCount>> estimates;
  int frames = 0, skipped = 0, lips_not_found = 0;
  double seconds = 0.0;  // Spent in tracking (regressor and tracker), not reading.

  void AddRow(double time_s, const TrackResult& result) {
    std::vector<double> row = {time_s};
    for (int c = kFirstLowerChannel; c < kChannelCount; ++c) row.push_back(result.weights[c]);
    csv.AddRow(row);
    const double diag[] = {time_s,
                           result.rms_residual_m * 1000.0,
                           result.landmark_rms_px,
                           result.confidence,
                           static_cast<double>(result.associated),
                           static_cast<double>(result.qp_iterations),
                           static_cast<double>(result.flags)};
    diagnostics.AddRow(diag, 7);
    times.push_back(time_s);
    estimates.push_back(result.weights);
  }
};

// Every frame of the sequence: read (a bad one is reported and skipped), previewed, the pose
// locked on the first, landmarks predicted, tracked.
Status TrackFrames(const TrackFlags& f, SequenceReader& reader, FaceTracker& tracker,
                   LipRegressor* regressor,
                   const std::vector<std::vector<Eigen::Vector2f>>& truth_marks,
                   const FaceModel& model, TrackedSequence* out) {
  if (!f.preview_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(f.preview_dir, ec);
    if (ec)
      return Status::Error("--preview " + f.preview_dir +
                           ": cannot create the folder: " + ec.message());
  }
  RgbdFrame frame;
  TrackResult result;
  std::vector<Eigen::Vector2f> start, marks;
  bool locked = false;
  out->frames = reader.frame_count();
  const int n = out->frames;
  // In place on a terminal; whole lines at most once a second into a log.
  ProgressLine progress;
  for (int i = 0; i < n; ++i) {
    if (Status s = reader.Read(i, &frame); !s.ok()) {
      std::fprintf(stderr, "track: frame %d skipped: %s\n", i, s.message().c_str());
      ++out->skipped;
      out->times.push_back(std::nan(""));
      out->estimates.push_back({});
      continue;
    }
    // Only with --preview: the encoding allocates, the tracking below does not.
    if (!f.preview_dir.empty()) {
      Status s = WriteDepthPreview(f.preview_dir, i, frame, reader.intrinsics().depth_unit_m);
      if (!s.ok()) return s;
    }
    if (!locked) {
      tracker.LockPose(frame);
      ReportLock(tracker, f.sequence, model);
      locked = true;
    }
    const auto t0 = std::chrono::steady_clock::now();
    const std::vector<Eigen::Vector2f>* landmarks = nullptr;
    if (regressor) landmarks = FindLips(tracker, *regressor, frame, result.x, &start, &marks);
    if (f.oracle_landmarks && static_cast<std::size_t>(i) < truth_marks.size())
      landmarks = &truth_marks[i];
    tracker.Track(frame, landmarks, &result);
    if (result.flags & kLipsNotFound) ++out->lips_not_found;
    out->seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    out->AddRow(frame.time_s, result);
    progress.Update("track: %d/%d frames, residual %.2f mm, confidence %.2f", i + 1, n,
                    result.rms_residual_m * 1000.0, result.confidence);
  }
  progress.Finish("track: %d frames", n);
  return Status::Ok();
}

// The CSVs and the plot written; the summary, the pose error and the accuracy (when the sequence
// has its truth) on stderr.
Status WriteAndReport(const TrackFlags& f, const TrackedSequence& t, const FaceTracker& tracker,
                      const FaceModel& model, bool used_landmarks) {
  if (Status s = t.csv.Save(f.out); !s.ok()) return s;
  if (!f.diagnostics_path.empty()) {
    if (Status s = t.diagnostics.Save(f.diagnostics_path); !s.ok()) return s;
  }
  const int tracked = t.frames - t.skipped;
  std::fprintf(stderr, "track: wrote %s: %d frames tracked, %d skipped, %.3f ms per frame\n",
               f.out.c_str(), tracked, t.skipped, tracked > 0 ? 1000.0 * t.seconds / tracked : 0.0);
  if (const OnlineCorrectives& c = tracker.correctives(); c.active()) {
    // A column's field RMS is its coefficients' norm (the fields are orthonormal over the samples).
    int largest = 1;
    double expressions = 0.0;
    for (int j = 1; j < kCorrectiveColumns; ++j) {
      expressions += c.applied().col(j).squaredNorm() / kLowerChannelCount;
      if (c.applied().col(j).norm() > c.applied().col(largest).norm()) largest = j;
    }
    std::fprintf(stderr,
                 "track: correctives learnt from %d of %d frames (%d fields): b0 %.3f mm RMS, the "
                 "expressions %.3f mm RMS per unit weight (largest %s %.3f mm)\n",
                 c.frames_learned(), tracked, c.fields(), 1000.0 * c.applied().col(0).norm(),
                 1000.0 * std::sqrt(expressions),
                 std::string(kChannels[kFirstLowerChannel + largest - 1].name).c_str(),
                 1000.0 * c.applied().col(largest).norm());
  }
  const std::filesystem::path dir(f.sequence);
  ReportPoseError(dir / "camera_from_model.txt", tracker.camera_from_model(), model, "at the end");
  if (used_landmarks)
    std::fprintf(stderr, "track: lips not found (depth alone) in %d of %d frames\n",
                 t.lips_not_found, tracked);
  ReportAccuracy(dir / "truth.csv", t.times, t.estimates);
  if (!f.preview_dir.empty()) {
    std::fprintf(stderr, "track: wrote %s/*.png (colour-mapped depth per frame, for people)\n",
                 f.preview_dir.c_str());
  }
  if (!f.plot_path.empty()) {
    if (Status s = PlotTraces(dir / "truth.csv", t.times, t.estimates, f.plot_path); !s.ok())
      return s;
    std::fprintf(stderr, "track: wrote %s (six channels over time%s)\n", f.plot_path.c_str(),
                 std::filesystem::exists(dir / "truth.csv") ? ", truth against estimate"
                                                            : "; no truth.csv, estimate only");
  }
  return Status::Ok();
}

int RunTrack(int argc, char** argv) {
  TrackFlags f;
  if (auto exit = ParseTrackFlags(argc, argv, &f)) return *exit;
  Result<PersonalFace> face = PrepareFace(&f);
  if (!face.ok()) return Fail(argv[0], face.message());
  if (f.live >= 0)
    return TrackLive(argv[0], *face, f.tracker, static_cast<int>(f.live), f.live_frames, f.out);
  if (f.sequence.empty()) {
    std::fprintf(stderr, "%s: --sequence SEQ_DIR or --live INDEX is required (see --help)\n",
                 argv[0]);
    return 2;
  }
  Result<std::unique_ptr<SequenceReader>> reader = SequenceReader::Open(f.sequence);
  if (!reader.ok()) return Fail(argv[0], reader.message());
  if (f.oracle_pose) {
    Result<Eigen::Isometry3f> pose =
        ReadPose(std::filesystem::path(f.sequence) / "camera_from_model.txt");
    if (!pose.ok()) return Fail(argv[0], "--truth-pose: " + pose.message());
    face->camera_from_model = *pose;
    f.tracker.lock_icp_iterations = f.tracker.pose_memory_frames = 0;
  }
  Result<std::unique_ptr<FaceTracker>> tracker =
      FaceTracker::Create(face->model, (*reader)->intrinsics(), face->camera_from_model, f.tracker);
  if (!tracker.ok()) return Fail(argv[0], tracker.message());
  Result<std::unique_ptr<LipRegressor>> regressor = LoadRegressor(&f, **tracker);
  if (!regressor.ok()) return Fail(argv[0], regressor.message());
  std::vector<std::vector<Eigen::Vector2f>> truth_marks;
  if (f.oracle_landmarks) {
    auto loaded = LoadTruthLandmarks(f.sequence);
    if (!loaded.ok()) return Fail(argv[0], loaded.message());
    truth_marks = std::move(*loaded);
  }
  TrackedSequence tracked;
  Status s =
      TrackFrames(f, **reader, **tracker, regressor->get(), truth_marks, face->model, &tracked);
  if (s.ok())
    s = WriteAndReport(f, tracked, **tracker, face->model, *regressor || f.oracle_landmarks);
  if (!s.ok()) return Fail(argv[0], s.message());
  return 0;
}

const CommandRegistration kTrack{
    {"track", "track the lower-face channels in a recorded sequence", &RunTrack}};

}  // namespace
}  // namespace facecast::capture::face
