#include "facecast/capture/live/session.h"

#include <algorithm>
#include <cmath>
#include <mutex>

#include "facecast/capture/face/sequence.h"
#include "facecast/capture/face/tracker.h"
#include "facecast/shared/clock.h"
#include "facecast/shared/csv.h"

namespace facecast::capture::live {
namespace {

// The reference a live stream's log p_GMM(H.z + h) is compared with: what the calibration reached
// on its own sequence, without the Jacobian term (a constant of H) and without the off-diagonal
// penalty (τ = 10 for the full form, CalibrationOptions' default).
double CalibrationReference(const strain::WearingCalibration& c) {
  const double log_det = std::log(std::abs(c.transform.matrix.determinant()));
  double penalty = 0;
  if (c.form == strain::TransformForm::kFull) {
    for (int i = 0; i < strain::kGaugeCount; ++i)
      for (int j = 0; j < strain::kGaugeCount; ++j)
        if (i != j) penalty += c.transform.matrix(i, j) * c.transform.matrix(i, j);
    penalty *= 0.5 * strain::CalibrationOptions{}.off_diagonal_penalty;
  }
  return c.log_likelihood - log_det + penalty;
}

// Per-frame latencies for the summary: a fixed ring, sorted only when asked.
class LatencyRing {
 public:
  void Add(double us) {
    values_[next_ % values_.size()] = us;
    ++next_;
  }
  void Percentiles(double* p50, double* p99, double* max) const {
    const std::size_t n = std::min<std::size_t>(next_, values_.size());
    if (n == 0) return;
    std::vector<double> v(values_.begin(), values_.begin() + static_cast<long>(n));
    std::sort(v.begin(), v.end());
    *p50 = v[n / 2];
    *p99 = v[std::min(n - 1, n * 99 / 100)];
    *max = v.back();
  }

 private:
  std::array<double, 8192> values_{};
  std::size_t next_ = 0;
};

struct Calibrated {
  strain::OnlineMapper mapper;
  std::optional<strain::WearingCalibration> calibration;
  double reference = 0;
  Calibrated(const strain::UserModel& model, const std::optional<strain::WearingCalibration>& c)
      : mapper(model, c ? &*c : nullptr),
        calibration(c),
        reference(c ? CalibrationReference(*c) : 0) {}
};

}  // namespace

struct LiveSession::Impl {
  LiveInputs in;
  LiveOptions options;
  std::atomic<bool> stop{false};
  std::vector<std::thread> threads;

  std::vector<std::unique_ptr<Calibrated>> calibrations;  // Kept alive; the last one is in use.
  std::atomic<const Calibrated*> current{nullptr};

  Seqlock<MappedSample> mapped;
  Doorbell mapped_bell;  // Rung after every mapped.Store.
  Seqlock<TrackerState> tracking;
  Seqlock<PoseSample> pose;
  Seqlock<strain::ReceiverStats> strain_stats;
  std::atomic<std::uint64_t> camera_frames{0}, camera_errors{0}, pose_samples{0};
  std::atomic<std::uint64_t> published{0}, not_connected{0};
  std::unique_ptr<face::FaceTracker> tracker;

  mutable std::mutex latency_mutex;  // Publisher thread and Summary() only; never the hot path.
  LatencyRing latency;

  // --calibrate: the strain thread fills `calibration_buffer` up to its capacity.
  std::atomic<bool> calibrating{false};
  std::vector<strain::GaugeVector> calibration_volts;
  std::vector<double> calibration_time;
  std::atomic<std::size_t> calibration_count{0};

  // --record.
  bool recording = false;
  strain::Recording raw;                           // Strain thread only.
  std::atomic<std::int64_t> first_device_us{-1};   // Of the first recorded strain sample.
  std::unique_ptr<face::SequenceWriter> sequence;  // Camera thread only.
  CsvWriter coefficients{[] {
    std::vector<std::string> h = {"t"};
    for (int c = 0; c < kChannelCount; ++c) h.push_back(strain::FaceColumn(c));
    return h;
  }()};  // Publisher thread only.

  void StrainLoop();
  void CameraLoop();
  void PoseLoop();
  void PublishLoop();
};

void LiveSession::Impl::StrainLoop() {
  const HealthOptions& h = options.health;
  const double alpha = 1.0 / std::max(1.0, h.stale_window_s * options.nominal_strain_rate_hz);
  strain::StrainSample sample;
  MappedSample out;
  TrackerState track;
  strain::LowerVector b = strain::LowerVector::Zero();
  strain::FaceVector x;
  double running_ll = 0;
  bool have_ll = false;
  const Calibrated* last = nullptr;
  std::int64_t last_sample_ns = NowNs();
  while (!stop.load(std::memory_order_relaxed)) {
    if (!in.strain->Receive(std::chrono::milliseconds(20), &sample)) {
      // A stalled stream: the upper face is unknown; say so in the frames still being published.
      if ((NowNs() - last_sample_ns) * 1e-9 > h.strain_timeout_s && mapped.version() > 0) {
        MappedSample stale;
        mapped.Load(&stale);
        if (!(stale.flags & kUpperFaceNoContact)) {
          stale.flags |= kUpperFaceNoContact;
          stale.upper_confidence = 0;
          mapped.Store(stale);
        }
      }
      continue;
    }
    if (sample.late) continue;  // Older than what was mapped already.
    last_sample_ns = NowNs();
    const Calibrated* cal = current.load(std::memory_order_acquire);
    if (cal != last) {
      have_ll = false;
      last = cal;
    }
    tracking.Load(&track);
    for (int i = 0; i < kLowerChannelCount; ++i) b[i] = track.b[i];
    cal->mapper.Map(sample.volts, b, &x);

    out.strain_sequence = sample.sequence;
    out.camera_ns = track.ok ? track.entered_ns : 0;
    out.tracked_ns = track.ok ? track.frame_ns : 0;
    out.device_time_us = sample.device_time_us;
    out.arrival_ns =
        std::chrono::duration_cast<std::chrono::nanoseconds>(sample.arrival.time_since_epoch())
            .count();
    for (int c = 0; c < kChannelCount; ++c) out.weights[c] = static_cast<float>(x[c]);
    int railed = 0;
    for (int g = 0; g < strain::kGaugeCount; ++g)
      railed += strain::AtRail(sample.volts[g], in.model.normalisation.bridge) ? 1 : 0;
    out.flags = 0;
    if (railed > 0) out.flags |= kUpperFaceNoContact;
    out.upper_confidence = 1.0f - static_cast<float>(railed) / strain::kGaugeCount;
    const double camera_age = (last_sample_ns - track.frame_ns) * 1e-9;
    const bool lower_lost = !track.ok || track.frame_ns == 0 || camera_age > h.camera_timeout_s ||
                            track.confidence < h.min_tracking_confidence;
    if (lower_lost) out.flags |= kLowerFaceLost;
    if (!track.lips_found) out.flags |= kLipsNotFound;
    out.lower_confidence = lower_lost ? 0.0f : static_cast<float>(track.confidence);
    if (calibrating.load(std::memory_order_relaxed)) out.flags |= kCalibrating;

    if (cal->calibration && railed == 0) {
      const strain::GaugeVector z =
          cal->calibration->transform.Apply(in.model.normalisation.Normalise(sample.volts));
      const double ll = in.model.gmm.LogLikelihood(z);
      running_ll = have_ll ? running_ll + alpha * (ll - running_ll) : ll;
      have_ll = true;
      out.log_likelihood = running_ll;
      out.calibration_stale = running_ll < cal->reference - h.stale_margin;
    } else {
      out.calibration_stale = false;
    }
    out.calibration_factor = (!cal->calibration || out.calibration_stale)
                                 ? static_cast<float>(h.uncalibrated_factor)
                                 : 1.0f;
    out.mapped_ns = NowNs();
    mapped.Store(out);
    mapped_bell.Ring();
    strain_stats.Store(in.strain->stats());

    if (calibrating.load(std::memory_order_relaxed)) {
      const std::size_t n = calibration_count.load(std::memory_order_relaxed);
      if (n < calibration_volts.size()) {
        calibration_volts[n] = sample.volts;
        calibration_time[n] = sample.device_time_us * 1e-6;
        calibration_count.store(n + 1, std::memory_order_release);
      }
    }
    if (recording) {
      const double t = sample.device_time_us * 1e-6;
      if (raw.time_s.empty() || t > raw.time_s.back()) {
        if (raw.time_s.empty())
          first_device_us.store(static_cast<std::int64_t>(sample.device_time_us),
                                std::memory_order_release);
        raw.time_s.push_back(t);
        raw.volts.push_back(sample.volts);
        raw.lower.push_back(b);
      }
    }
  }
}

void LiveSession::Impl::CameraLoop() {
  face::RgbdFrame frame;
  face::TrackResult result;
  std::vector<Eigen::Vector2f> start, marks;
  start.reserve(64);
  marks.reserve(64);
  TrackerState state;
  bool locked = false;
  while (!stop.load(std::memory_order_relaxed)) {
    bool end = false;
    Status s = in.rgbd->Next(&frame, &end);
    if (end) {
      state.ok = false;
      tracking.Store(state);
      std::fprintf(options.log, "run: the RGB-D source ended; the lower face is lost from now\n");
      return;
    }
    if (!s.ok()) {
      const std::uint64_t errors = camera_errors.fetch_add(1) + 1;
      if (errors <= 3 || errors % 100 == 0)
        std::fprintf(options.log, "run: camera frame skipped (%llu so far): %s\n",
                     static_cast<unsigned long long>(errors), s.message().c_str());
      state.ok = false;
      tracking.Store(state);
      continue;
    }
    const std::int64_t t0 = NowNs();
    state.entered_ns = t0;
    if (!locked) {
      face::IcpResult icp = tracker->LockPose(frame);
      std::fprintf(options.log,
                   "run: camera pose locked after %d ICP iterations: fitness %.3f, inlier RMSE "
                   "%.2f mm\n",
                   icp.iterations, icp.fitness, icp.inlier_rmse * 1000.0);
      locked = true;
    }
    const std::vector<Eigen::Vector2f>* landmarks = nullptr;
    if (in.lips) landmarks = face::FindLips(*tracker, *in.lips, frame, result.x, &start, &marks);
    tracker->Track(frame, landmarks, &result);
    const std::int64_t t1 = NowNs();
    for (int i = 0; i < kLowerChannelCount; ++i) state.b[i] = result.x[i];
    state.confidence = result.confidence;
    state.landmark_rms_px = result.landmark_rms_px;
    state.lips_found =
        landmarks != nullptr && result.landmark_rms_px <= options.health.max_landmark_rms_px;
    state.ok = true;
    state.frame_ns = t1;
    state.track_ns = t1 - t0;
    tracking.Store(state);
    camera_frames.fetch_add(1, std::memory_order_relaxed);
    // Recorded frames are stamped on the strain stream's clock, counted from the recording's first
    // strain sample (as `map --lower-face` counts a track's times), so that `track` of the
    // recorded sequence lines up with the recorded strain. Frames before any strain are not kept.
    MappedSample latest;
    if (sequence && first_device_us.load(std::memory_order_acquire) >= 0 &&
        mapped.Load(&latest) > 0) {
      // At the frame's exposure (its source's stamp), not when it was read or tracked.
      const auto taken_ns = static_cast<std::int64_t>(std::llround(frame.time_s * 1e9));
      const double device_now_s =
          latest.device_time_us * 1e-6 + (taken_ns - latest.arrival_ns) * 1e-9;
      frame.time_s = device_now_s - first_device_us.load(std::memory_order_relaxed) * 1e-6;
      if (Status w = sequence->Add(frame); !w.ok())
        std::fprintf(options.log, "run: recording a camera frame failed: %s\n",
                     w.message().c_str());
    }
  }
}

void LiveSession::Impl::PoseLoop() {
  PoseSample sample, last_tracked;
  while (!stop.load(std::memory_order_relaxed)) {
    if (!in.pose->Receive(std::chrono::milliseconds(50), &sample)) continue;
    if (sample.tracked) {
      last_tracked = sample;
    } else {
      // Lost: the frames keep the last tracked pose, flagged, until tracking comes back.
      const auto arrival = sample.arrival;
      sample = last_tracked;
      sample.arrival = arrival;
      sample.tracked = false;
    }
    pose.Store(sample);
    pose_samples.fetch_add(1, std::memory_order_relaxed);
  }
}

void LiveSession::Impl::PublishLoop() {
  const auto period = std::chrono::duration<double>(1.0 / options.publish_rate_hz);
  const auto start = std::chrono::steady_clock::now();
  auto next_report = start + std::chrono::seconds(1);
  auto last_report = start;
  Frame frame;
  MappedSample m;
  PoseSample p;
  std::uint32_t last_sequence = 0;
  bool have_last = false, was_stale = false;
  std::uint64_t last_strain = 0, last_camera = 0, last_published = 0;
  double last_latency_us = 0;
  for (std::uint64_t tick = 0; !stop.load(std::memory_order_relaxed); ++tick) {
    const auto due =
        start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(period * tick);
    std::this_thread::sleep_until(due);
    // Publish the next sample as soon as it is mapped rather than the one already waiting at the
    // tick (that would add up to a strain period of age): publishing follows the strain stream,
    // at most at --rate. When the stream is late, the last sample is published again.
    const auto hold =
        due + std::chrono::duration_cast<std::chrono::steady_clock::duration>(period * 0.75);
    const std::uint32_t at_tick = mapped_bell.value();
    while (have_last && mapped_bell.value() == at_tick && !stop.load(std::memory_order_relaxed)) {
      const auto left = hold - std::chrono::steady_clock::now();
      if (left <= std::chrono::steady_clock::duration::zero()) break;
      mapped_bell.Wait(at_tick, left);
    }
    if (mapped.Load(&m) == 0) continue;  // Nothing mapped yet.
    const bool fresh = !have_last || m.strain_sequence != last_sequence;
    frame.sequence = static_cast<std::uint32_t>(tick);
    frame.capture_time_us = static_cast<std::uint64_t>(m.arrival_ns / 1000);
    frame.weights = m.weights;
    frame.flags = m.flags;
    if (options.simulated) frame.flags |= kSimulated;
    const std::int64_t now = NowNs();
    if (in.pose && pose.Load(&p) > 0) {
      frame.head = p.pose;
      const double age =
          (now - std::chrono::duration_cast<std::chrono::nanoseconds>(p.arrival.time_since_epoch())
                     .count()) *
          1e-9;
      if (age > options.health.pose_timeout_s || !p.tracked) frame.flags |= kHeadPoseLost;
    } else {
      frame.head = HeadPose{};
      frame.flags |= kHeadPoseLost;
    }
    frame.confidence = std::min(m.upper_confidence, m.lower_confidence) * m.calibration_factor;
    if (in.publisher->Publish(frame, m)) {
      published.fetch_add(1, std::memory_order_relaxed);
    } else {
      not_connected.fetch_add(1, std::memory_order_relaxed);
    }
    if (fresh) {
      last_latency_us = (NowNs() - m.arrival_ns) * 1e-3;
      std::lock_guard<std::mutex> lock(latency_mutex);
      latency.Add(last_latency_us);
    }
    if (recording && fresh) {
      double row[1 + kChannelCount];
      row[0] = m.device_time_us * 1e-6;
      for (int c = 0; c < kChannelCount; ++c) row[1 + c] = m.weights[c];
      coefficients.AddRow(row, 1 + kChannelCount);
    }
    have_last = true;
    last_sequence = m.strain_sequence;
    if (m.calibration_stale != was_stale) {
      std::fprintf(options.log,
                   m.calibration_stale
                       ? "run: the calibration looks stale (signal log-likelihood %.1f per frame, "
                         "%.1f below the calibration's): confidence lowered; recalibrate with "
                         "--calibrate\n"
                       : "run: the calibration fits again (log-likelihood %.1f, %.1f)\n",
                   m.log_likelihood, current.load()->reference - m.log_likelihood);
      was_stale = m.calibration_stale;
    }
    if (const auto now_tp = std::chrono::steady_clock::now();
        !options.quiet && now_tp >= next_report) {
      // Rates over the time since the last line (the first one after an idle start is longer).
      const double elapsed =
          std::max(1e-3, std::chrono::duration<double>(now_tp - last_report).count());
      last_report = now_tp;
      next_report = now_tp + std::chrono::seconds(1);
      strain::ReceiverStats s;
      strain_stats.Load(&s);
      const std::uint64_t cam = camera_frames.load(), pub = published.load() + not_connected.load();
      TrackerState t;
      tracking.Load(&t);
      char note[160] = "";
      in.publisher->StatusNote(note);
      std::fprintf(options.log,
                   "run: strain %.0f Hz, camera %.0f Hz (tracking %.1f ms), published %.0f Hz, "
                   "latency %.0f us, confidence %.2f%s%s%s%s%s%s\n",
                   static_cast<double>(s.delivered - last_strain) / elapsed,
                   static_cast<double>(cam - last_camera) / elapsed, t.track_ns * 1e-6,
                   static_cast<double>(pub - last_published) / elapsed, last_latency_us,
                   frame.confidence, (frame.flags & kUpperFaceNoContact) ? " [gauge off]" : "",
                   (frame.flags & kLowerFaceLost) ? " [lower face lost]" : "",
                   (frame.flags & kLipsNotFound) ? " [lips not found]" : "",
                   (frame.flags & kHeadPoseLost) ? " [no head pose]" : "",
                   !current.load()->calibration ? " [uncalibrated]"
                   : m.calibration_stale        ? " [calibration stale]"
                                                : "",
                   note);
      last_strain = s.delivered;
      last_camera = cam;
      last_published = pub;
    }
  }
}

LiveSession::LiveSession(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
LiveSession::~LiveSession() { (void)Stop(); }

Result<std::unique_ptr<LiveSession>> LiveSession::Start(LiveInputs inputs,
                                                        const LiveOptions& options) {
  if (!inputs.strain || !inputs.rgbd || inputs.publisher == nullptr)
    return Status::Error(
        "live session: a strain source, an RGB-D source and a publisher are needed");
  if (!(options.publish_rate_hz > 0 && options.publish_rate_hz <= 1000))
    return Status::Error("--rate must be in (0, 1000] Hz");
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  impl->in = std::move(inputs);
  if (impl->in.calibration) {
    if (Status s = strain::CheckCalibrationMatches(impl->in.model, *impl->in.calibration,
                                                   "the calibration");
        !s.ok())
      return s;
  }
  auto tracker = face::FaceTracker::Create(impl->in.face.model, impl->in.rgbd->intrinsics(),
                                           impl->in.face.camera_from_model, face::TrackerOptions{});
  if (!tracker.ok()) return tracker.status();
  impl->tracker = std::move(*tracker);
  if (impl->in.lips && impl->in.lips->landmark_count() != impl->tracker->landmark_count()) {
    return Status::Error(
        "the lip regressor has " + std::to_string(impl->in.lips->landmark_count()) +
        " landmarks, the face model " + std::to_string(impl->tracker->landmark_count()));
  }
  impl->calibrations.push_back(std::make_unique<Calibrated>(impl->in.model, impl->in.calibration));
  impl->current.store(impl->calibrations.back().get());
  if (!options.record_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(options.record_dir, ec);
    if (ec) return Status::Error(options.record_dir.string() + ": cannot create: " + ec.message());
    auto writer =
        face::SequenceWriter::Create(options.record_dir / "rgbd", impl->in.rgbd->intrinsics());
    if (!writer.ok()) return writer.status();
    impl->sequence = std::move(*writer);
    impl->recording = true;
    impl->raw.source = (options.record_dir / "strain.csv").string();
  }
  Impl* p = impl.get();
  p->threads.emplace_back([p] { p->StrainLoop(); });
  p->threads.emplace_back([p] { p->CameraLoop(); });
  if (p->in.pose) p->threads.emplace_back([p] { p->PoseLoop(); });
  p->threads.emplace_back([p] { p->PublishLoop(); });
  return std::unique_ptr<LiveSession>(new LiveSession(std::move(impl)));
}

Result<strain::Recording> LiveSession::RecordCalibration(std::size_t samples,
                                                         std::chrono::milliseconds timeout,
                                                         const std::atomic<bool>* cancel) {
  Impl& m = *impl_;
  m.calibration_volts.assign(samples, strain::GaugeVector::Zero());
  m.calibration_time.assign(samples, 0.0);
  m.calibration_count.store(0);
  m.calibrating.store(true);
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (m.calibration_count.load(std::memory_order_acquire) < samples &&
         std::chrono::steady_clock::now() < end && !(cancel != nullptr && cancel->load()))
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  m.calibrating.store(false);
  if (cancel != nullptr && cancel->load()) return Status::Error("calibration: interrupted");
  const std::size_t n = m.calibration_count.load(std::memory_order_acquire);
  if (n < samples) {
    return Status::Error("calibration: only " + std::to_string(n) + " of " +
                         std::to_string(samples) + " strain samples arrived in " +
                         std::to_string(timeout.count() / 1000) +
                         " s (is the strain source sending?)");
  }
  strain::Recording rec;
  rec.source = "the calibration recording";
  for (std::size_t i = 0; i < n; ++i) {
    if (!rec.time_s.empty() && m.calibration_time[i] <= rec.time_s.back()) continue;
    rec.time_s.push_back(m.calibration_time[i]);
    rec.volts.push_back(m.calibration_volts[i]);
  }
  return rec;
}

std::size_t LiveSession::calibration_samples() const {
  return impl_->calibration_count.load(std::memory_order_acquire);
}

void LiveSession::SetCalibration(const strain::WearingCalibration& calibration) {
  impl_->calibrations.push_back(std::make_unique<Calibrated>(impl_->in.model, calibration));
  impl_->current.store(impl_->calibrations.back().get(), std::memory_order_release);
}

MappedSample LiveSession::Latest() const {
  MappedSample m;
  impl_->mapped.Load(&m);
  return m;
}

TrackerState LiveSession::LatestTracking() const {
  TrackerState t;
  impl_->tracking.Load(&t);
  return t;
}

LiveSummary LiveSession::Summary() const {
  LiveSummary s;
  impl_->strain_stats.Load(&s.strain);
  s.strain_samples = s.strain.delivered;
  s.camera_frames = impl_->camera_frames.load();
  s.camera_errors = impl_->camera_errors.load();
  s.pose_samples = impl_->pose_samples.load();
  s.published = impl_->published.load();
  s.not_connected = impl_->not_connected.load();
  std::lock_guard<std::mutex> lock(impl_->latency_mutex);
  impl_->latency.Percentiles(&s.latency_p50_us, &s.latency_p99_us, &s.latency_max_us);
  return s;
}

Status LiveSession::Stop() {
  Impl& m = *impl_;
  if (m.stop.exchange(true)) return Status::Ok();
  for (auto& t : m.threads) t.join();
  m.threads.clear();
  if (!m.recording) return Status::Ok();
  FACECAST_RETURN_IF_ERROR(strain::SaveRecording(m.options.record_dir / "strain.csv", m.raw));
  FACECAST_RETURN_IF_ERROR(m.sequence->Finish());
  return m.coefficients.Save(m.options.record_dir / "coefficients.csv");
}

}  // namespace facecast::capture::live
