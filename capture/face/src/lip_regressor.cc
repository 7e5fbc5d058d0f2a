#include "facecast/capture/face/lip_regressor.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include "facecast/shared/binary_io.h"
#include "facecast/shared/files.h"
#include "facecast/shared/log.h"

namespace facecast::capture::face {
namespace {

// Version 4 adds the near cascade (LipStart::kTracked), version 3 the scale normalisation and
// per-stage patch scales, version 2 the verifier; version-1 to -3 files still load (version 1 and
// 2 in pixels, version 1 without a confidence).
constexpr BinaryFormat kFormat{std::string_view("FCLIPS\0\0", 8), 4, ".sdm lip regressor"};
constexpr BinaryFormat kFormatV3{std::string_view("FCLIPS\0\0", 8), 3, ".sdm lip regressor"};
constexpr BinaryFormat kFormatV2{std::string_view("FCLIPS\0\0", 8), 2, ".sdm lip regressor"};
constexpr BinaryFormat kFormatV1{std::string_view("FCLIPS\0\0", 8), 1, ".sdm lip regressor"};
constexpr float kPi = 3.14159265358979323846f;

inline float Grey(const cv::Mat& bgr, int x, int y) {
  x = std::clamp(x, 0, bgr.cols - 1);
  y = std::clamp(y, 0, bgr.rows - 1);
  const cv::Vec3b& p = bgr.ptr<cv::Vec3b>(y)[x];
  return 0.114f * p[0] + 0.587f * p[1] + 0.299f * p[2];
}

// Bilinear grey level at (x, y), clamped to the image.
inline float GreyAt(const cv::Mat& bgr, float x, float y) {
  x = std::clamp(x, 0.0f, static_cast<float>(bgr.cols - 1));
  y = std::clamp(y, 0.0f, static_cast<float>(bgr.rows - 1));
  const int x0 = std::min(static_cast<int>(x), bgr.cols - 2 < 0 ? 0 : bgr.cols - 2);
  const int y0 = std::min(static_cast<int>(y), bgr.rows - 2 < 0 ? 0 : bgr.rows - 2);
  const float fx = x - x0, fy = y - y0;
  const float a = Grey(bgr, x0, y0), b = Grey(bgr, x0 + 1, y0);
  const float c = Grey(bgr, x0, y0 + 1), d = Grey(bgr, x0 + 1, y0 + 1);
  return (a + (b - a) * fx) * (1.0f - fy) + (c + (d - c) * fx) * fy;
}

// Adds gradient (gx, gy) to cell `cell` of a descriptor (linear binning over unsigned angles).
inline void Bin(float gx, float gy, int bins, float* cell) {
  const float m = std::sqrt(gx * gx + gy * gy);
  if (m == 0.0f) return;
  float angle = std::atan2(gy, gx);
  if (angle < 0.0f) angle += kPi;  // Unsigned orientation in [0, pi].
  const float b = angle / kPi * bins - 0.5f;
  const int b0 = static_cast<int>(std::floor(b));
  const float w1 = b - b0;
  cell[(b0 + bins) % bins] += m * (1.0f - w1);
  cell[(b0 + 1) % bins] += m * w1;
}

void Normalise(int dims, float* d) {
  float norm = 0.0f;
  for (int i = 0; i < dims; ++i) norm += d[i] * d[i];
  norm = std::sqrt(norm) + 1e-3f;
  for (int i = 0; i < dims; ++i) d[i] /= norm;
}

}  // namespace

std::string DefaultLipRegressorPath() {
  if (const char* env = std::getenv("FACECAST_LIPS"); env != nullptr && *env != '\0') return env;
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  std::vector<std::filesystem::path> candidates;
  if (!ec) candidates.push_back(exe.parent_path() / "../../assets/face/facecast_lips.sdm");
  candidates.push_back("assets/face/facecast_lips.sdm");
  for (const auto& c : candidates) {
    if (std::filesystem::exists(c, ec)) return std::filesystem::weakly_canonical(c, ec).string();
  }
  return "";
}

double MeanLandmarkError(const std::vector<Eigen::Vector2f>& predicted,
                         const std::vector<Eigen::Vector2f>& truth) {
  FACECAST_CHECK(predicted.size() == truth.size() && !truth.empty());
  double sum = 0.0;
  for (std::size_t i = 0; i < truth.size(); ++i) sum += (predicted[i] - truth[i]).norm();
  return sum / truth.size();
}

void LipRegressor::Features(const cv::Mat& bgr, const std::vector<Eigen::Vector2f>& shape,
                            const LipFeatureOptions& o, float* out) {
  const int side = o.cells * o.cell_px;
  const int dims = o.dims_per_landmark();
  for (std::size_t l = 0; l < shape.size(); ++l) {
    float* d = out + l * dims;
    std::fill(d, d + dims, 0.0f);
    const int x0 = static_cast<int>(std::lround(shape[l].x())) - side / 2;
    const int y0 = static_cast<int>(std::lround(shape[l].y())) - side / 2;
    for (int py = 0; py < side; ++py) {
      const int cy = py / o.cell_px;
      for (int px = 0; px < side; ++px) {
        const int x = x0 + px, y = y0 + py;
        const float gx = Grey(bgr, x + 1, y) - Grey(bgr, x - 1, y);
        const float gy = Grey(bgr, x, y + 1) - Grey(bgr, x, y - 1);
        Bin(gx, gy, o.bins,
            d + static_cast<std::ptrdiff_t>(cy * o.cells + px / o.cell_px) * o.bins);
      }
    }
    Normalise(dims, d);
  }
}

void LipRegressor::ScaledFeatures(const cv::Mat& bgr, const std::vector<Eigen::Vector2f>& shape,
                                  const LipFeatureOptions& o, float spacing, float* out) {
  const int side = o.cells * o.cell_px;
  const int dims = o.dims_per_landmark();
  // The grey levels on the sampling grid and one sample beyond it all round: the central
  // differences over +-spacing are then differences of grid values (a third of the lookups).
  constexpr int kMaxGrid = 66;
  const int n = side + 2;
  float grid_storage[kMaxGrid * kMaxGrid];
  const bool gridded = n <= kMaxGrid;
  for (std::size_t l = 0; l < shape.size(); ++l) {
    float* d = out + l * dims;
    std::fill(d, d + dims, 0.0f);
    const float x0 = shape[l].x() + (0.5f - 0.5f * side) * spacing;
    const float y0 = shape[l].y() + (0.5f - 0.5f * side) * spacing;
    if (gridded) {
      for (int gy = 0; gy < n; ++gy) {
        for (int gx = 0; gx < n; ++gx)
          grid_storage[gy * n + gx] = GreyAt(bgr, x0 + (gx - 1) * spacing, y0 + (gy - 1) * spacing);
      }
    }
    auto grey = [&](int px, int py) {  // Grid sample (px, py), -1 <= px, py <= side.
      return gridded ? grid_storage[(py + 1) * n + px + 1]
                     : GreyAt(bgr, x0 + px * spacing, y0 + py * spacing);
    };
    for (int py = 0; py < side; ++py) {
      const int cy = py / o.cell_px;
      for (int px = 0; px < side; ++px) {
        const float gx = grey(px + 1, py) - grey(px - 1, py);
        const float gy = grey(px, py + 1) - grey(px, py - 1);
        Bin(gx, gy, o.bins,
            d + static_cast<std::ptrdiff_t>(cy * o.cells + px / o.cell_px) * o.bins);
      }
    }
    Normalise(dims, d);
  }
}

void LipRegressor::EdgeFeatures(const cv::Mat& bgr, const std::vector<Eigen::Vector2f>& shape,
                                float scale, float* out) {
  FACECAST_CHECK(shape.size() == static_cast<std::size_t>(kEdgeLandmarks));
  constexpr int kReach = 8;  // Samples each side of the landmark, every half `scale`: +-4 scale.
  const float s = std::max(scale, 0.25f);
  std::fill(out, out + kEdgeFeatureCount, 0.0f);
  // The lip outline (landmarks 2-11, across it is up and down) and the lip line (12-17); the
  // corners' edges run every way and are left out.
  for (int l = 2; l < kEdgeLandmarks; ++l) {
    const bool outer = l < 12;
    const float weight = outer ? 0.1f : 1.0f / 6.0f;
    const Eigen::Vector2f u(0.0f, s);
    float best = 0.0f, best_d = 0.0f, here = 0.0f;
    for (int i = -kReach; i <= kReach; ++i) {
      const Eigen::Vector2f p = shape[l] + (0.5f * i) * u;
      const float g = std::abs(GreyAt(bgr, p.x() + u.x(), p.y() + u.y()) -
                               GreyAt(bgr, p.x() - u.x(), p.y() - u.y()));
      if (i == 0) here = g;
      if (g > best) {
        best = g;
        best_d = 0.5f * std::abs(i);
      }
    }
    (void)here;
    out[outer ? 0 : 1] += weight * best_d / 4.0f;
  }
}

float LipRegressor::ShapeSize(const std::vector<Eigen::Vector2f>& shape) {
  Eigen::Vector2f centre = Eigen::Vector2f::Zero();
  for (const auto& p : shape) centre += p;
  centre /= static_cast<float>(shape.size());
  float sum = 0.0f;
  for (const auto& p : shape) sum += (p - centre).squaredNorm();
  return std::sqrt(sum / static_cast<float>(shape.size()));
}

void LipRegressor::StageFeatures(const cv::Mat& bgr, const std::vector<Eigen::Vector2f>& shape,
                                 float patch_scale, float scale, float* out) const {
  if (reference_size_px_ > 0.0f) {
    ScaledFeatures(bgr, shape, features_, patch_scale * scale, out);
  } else {
    Features(bgr, shape, features_, out);
  }
}

Result<std::unique_ptr<LipRegressor>> LipRegressor::Train(
    const std::vector<LipTrainingSample>& samples, const LipTrainingOptions& options) {
  if (samples.size() < 10) return Status::Error("need at least 10 training samples");
  const int l = static_cast<int>(samples[0].truth.size());
  for (const auto& s : samples) {
    if (static_cast<int>(s.truth.size()) != l || static_cast<int>(s.start.size()) != l ||
        s.color.type() != CV_8UC3) {
      return Status::Error("training samples must all have the same landmark count and BGR images");
    }
  }
  if (!(options.good_px > 0) || !(options.bad_px > options.good_px) || !(options.failure_px > 0)) {
    return Status::Error("lip training options: need 0 < good_px < bad_px and failure_px > 0");
  }
  if (!(options.first_patch_scale > 0) || options.stages < 1 || options.near_stages < 0 ||
      !(options.near_ridge >= 0)) {
    return Status::Error(
        "lip training options: need stages >= 1, first_patch_scale > 0, near_stages >= 0 and "
        "near_ridge >= 0");
  }
  std::unique_ptr<LipRegressor> reg(new LipRegressor());
  reg->features_ = options.features;
  reg->landmarks_ = l;
  // The descent learns from the samples it can get right; the verifier from all of them.
  std::vector<const LipTrainingSample*> descent;
  for (const auto& s : samples) {
    if (!s.verifier_only) descent.push_back(&s);
  }
  if (descent.size() < 10) return Status::Error("need at least 10 descent training samples");
  auto sample = [&](int i) -> const LipTrainingSample& { return *descent[i]; };
  const int n = static_cast<int>(descent.size());
  const int dims = l * options.features.dims_per_landmark();
  // Each sample's scale: its start's size over the starts' mean size (1 without normalisation).
  std::vector<float> scale(n, 1.0f);
  if (options.normalise_scale) {
    double sum = 0.0;
    for (int i = 0; i < n; ++i) sum += ShapeSize(sample(i).start);
    reg->reference_size_px_ = static_cast<float>(sum / n);
    if (!(reg->reference_size_px_ > 0.0f))
      return Status::Error("lip training: the start shapes have no extent");
    for (int i = 0; i < n; ++i) scale[i] = ShapeSize(sample(i).start) / reg->reference_size_px_;
  }
  // Trains `count` stages on the samples `which` (indices into descent), patch scale falling
  // from `first_patch` to 1, into `out`; `label` names the cascade on the log.
  auto train_cascade = [&](const std::vector<int>& which, int count, double first_patch,
                           double ridge, const char* label, std::vector<Stage>* out) {
    const int m = static_cast<int>(which.size());
    std::vector<std::vector<Eigen::Vector2f>> shapes(m);
    for (int j = 0; j < m; ++j) shapes[j] = sample(which[j]).start;
    Eigen::MatrixXf x(m, dims + 1);
    Eigen::MatrixXf y(m, 2 * l);
    for (int stage = 0; stage < count; ++stage) {
      double before = 0.0;
      const float patch_scale =
          count == 1 ? static_cast<float>(first_patch)
                     : static_cast<float>(std::pow(first_patch, 1.0 - stage / (count - 1.0)));
      for (int j = 0; j < m; ++j) {
        const int i = which[j];
        Eigen::VectorXf phi(dims);
        reg->StageFeatures(sample(i).color, shapes[j], patch_scale, scale[i], phi.data());
        x.row(j).head(dims) = phi.transpose();
        x(j, dims) = 1.0f;
        for (int k = 0; k < l; ++k) {
          const Eigen::Index row = 2 * static_cast<Eigen::Index>(k);
          y(j, row) = (sample(i).truth[k].x() - shapes[j][k].x()) / scale[i];
          y(j, row + 1) = (sample(i).truth[k].y() - shapes[j][k].y()) / scale[i];
        }
        before += MeanLandmarkError(shapes[j], sample(i).truth);
      }
      // Ridge regression in double: (X^T X + lambda I) W = X^T Y (the bias column unpenalised).
      Eigen::MatrixXd xd = x.cast<double>();
      Eigen::MatrixXd xtx = xd.transpose() * xd;
      const double lambda = ridge * m * 1e-3;
      xtx.diagonal().head(dims).array() += lambda;
      Eigen::MatrixXd w = xtx.ldlt().solve(xd.transpose() * y.cast<double>());
      Stage st;
      st.patch_scale = patch_scale;
      st.r = w.topRows(dims).transpose().cast<float>();
      st.offset = w.row(dims).transpose().cast<float>();
      double after = 0.0;
      for (int j = 0; j < m; ++j) {
        const int i = which[j];
        const Eigen::VectorXf step =
            scale[i] * (st.r * x.row(j).head(dims).transpose() + st.offset);
        for (int k = 0; k < l; ++k) {
          const Eigen::Index row = 2 * static_cast<Eigen::Index>(k);
          shapes[j][k] += Eigen::Vector2f(step[row], step[row + 1]);
        }
        after += MeanLandmarkError(shapes[j], sample(i).truth);
      }
      FACECAST_LOG_INFO("lip regressor: %s stage %d: training error %.3f -> %.3f px", label,
                        stage + 1, before / m, after / m);
      out->push_back(std::move(st));
    }
  };
  // The near cascade learns only from starts as a tracker gives them: the residuals it meets.
  std::vector<int> near;
  for (int i = 0; i < n; ++i) {
    if (sample(i).near_start) near.push_back(i);
  }
  if (options.near_stages > 0 && near.size() < 10)
    return Status::Error(
        "lip training: a near cascade needs at least 10 near-start samples (near_start_fraction)");
  std::vector<int> all(n);
  for (int i = 0; i < n; ++i) all[i] = i;
  train_cascade(all, options.stages, options.first_patch_scale, options.ridge, "full",
                &reg->stages_);
  if (options.near_stages > 0)
    train_cascade(near, options.near_stages, 1.0, options.near_ridge, "near", &reg->near_stages_);
  reg->phi_.resize(dims);
  reg->delta_.resize(2 * static_cast<Eigen::Index>(l));
  // The verifiers: ridge regression of the mean landmark error after the descent (lips_hidden
  // samples count as failure_px) on the descriptor at the result; errors capped at failure_px. The
  // full cascade's on every sample run through it, so it is what it was before there was a near
  // cascade; the near cascade's own (near_verifier) on each sample through the cascade its start
  // calls for.
  std::vector<Eigen::Vector2f> out;
  const int m = static_cast<int>(samples.size());
  // `from`: every sample through that cascade; nullopt: each through the cascade its start calls
  // for (near_start: the near one).
  auto train_verifier = [&](std::optional<LipStart> from, const char* label, Eigen::VectorXf* into,
                            float* hidden_px) {
    Eigen::MatrixXd xv(m, dims + 1);
    Eigen::VectorXd ev(m);
    double sum_good = 0.0, sum_bad = 0.0;
    int good = 0, bad = 0;
    for (int i = 0; i < m; ++i) {
      // Predict leaves phi_ at the descriptor of the result, the verifier's input.
      reg->Predict(
          samples[i].color, samples[i].start, &out,
          from ? *from : (samples[i].near_start ? LipStart::kTracked : LipStart::kUnknown));
      xv.row(i).head(dims) = reg->phi_.cast<double>().transpose();
      xv(i, dims) = 1.0;
      ev[i] = samples[i].lips_hidden
                  ? options.failure_px
                  : std::min(options.failure_px, MeanLandmarkError(out, samples[i].truth));
    }
    Eigen::MatrixXd xtx = xv.transpose() * xv;
    xtx.diagonal().head(dims).array() += options.ridge * m * 1e-3;
    const Eigen::VectorXd wv = xtx.ldlt().solve(xv.transpose() * ev);
    *into = wv.cast<float>();
    const Eigen::VectorXd predicted = xv * wv;
    for (int i = 0; i < m; ++i) {
      if (samples[i].lips_hidden) {
        sum_bad += predicted[i];
        ++bad;
      } else {
        sum_good += predicted[i];
        ++good;
      }
    }
    FACECAST_LOG_INFO(
        "lip regressor: %s verifier: predicted error %.2f px on %d samples with lips, %.2f px on "
        "%d without",
        label, good ? sum_good / good : 0.0, good, bad ? sum_bad / bad : 0.0, bad);
    // Halfway between its mean prediction with the lips visible and hidden: with an edge
    // verifier, the descriptor verifier's veto.
    *hidden_px =
        good > 0 && bad > 0 ? static_cast<float>(0.5 * (sum_good / good + sum_bad / bad)) : 0.0f;
    return good > 0 && bad > 0;
  };
  {
    reg->good_px_ = static_cast<float>(options.good_px);
    reg->bad_px_ = static_cast<float>(options.bad_px);
    bool both = train_verifier(LipStart::kUnknown, "full", &reg->verifier_, &reg->hidden_px_);
    if (!reg->near_stages_.empty() && options.near_verifier) {
      both =
          train_verifier(std::nullopt, "near", &reg->near_verifier_, &reg->near_hidden_px_) && both;
    }
    int good = 0;
    for (const auto& s : samples) good += s.lips_hidden ? 0 : 1;
    if (options.edge_verifier) {
      if (!both)
        return Status::Error(
            "lip training: the edge verifier needs samples with the lips visible and hidden");
      // The descriptor verifiers keep the veto; the edge verifier learns the visible fits' error.
      if (l != kEdgeLandmarks)
        return Status::Error("lip training: the edge verifier needs the 18 lip landmarks");
      const int e = kEdgeFeatureCount;
      Eigen::MatrixXd xe(good, e + 1);
      Eigen::VectorXd ee(good);
      std::vector<float> phi(e);
      for (int i = 0, row = 0; i < m; ++i) {
        if (samples[i].lips_hidden) continue;
        reg->Predict(samples[i].color, samples[i].start, &out,
                     samples[i].near_start ? LipStart::kTracked : LipStart::kUnknown);
        const float sc = reg->reference_size_px_ > 0.0f
                             ? ShapeSize(samples[i].start) / reg->reference_size_px_
                             : 1.0f;
        EdgeFeatures(samples[i].color, out, sc, phi.data());
        for (int k = 0; k < e; ++k) xe(row, k) = phi[k];
        xe(row, e) = 1.0;
        ee[row] = std::min(options.failure_px, MeanLandmarkError(out, samples[i].truth));
        ++row;
      }
      Eigen::MatrixXd ete = xe.transpose() * xe;
      ete.diagonal().head(e).array() += good * 1e-3;
      reg->edge_verifier_ = ete.ldlt().solve(xe.transpose() * ee).cast<float>();
      reg->edge_phi_.resize(e);
      const Eigen::VectorXd fitted = xe * reg->edge_verifier_.cast<double>();
      const double r2 =
          1.0 - (fitted - ee).squaredNorm() / (ee.array() - ee.mean()).matrix().squaredNorm();
      FACECAST_LOG_INFO(
          "lip regressor: edge verifier on %d visible fits: R^2 %.2f; hidden above %.2f px", good,
          r2, reg->hidden_px_);
    }
  }
  return reg;
}

float LipRegressor::Predict(const cv::Mat& bgr, const std::vector<Eigen::Vector2f>& start,
                            std::vector<Eigen::Vector2f>* out, LipStart from) {
  FACECAST_CHECK(static_cast<int>(start.size()) == landmarks_);
  if (out->size() != start.size()) out->resize(start.size());
  std::copy(start.begin(), start.end(), out->begin());
  const float scale = reference_size_px_ > 0.0f ? ShapeSize(start) / reference_size_px_ : 1.0f;
  const std::vector<Stage>& cascade =
      from == LipStart::kTracked && !near_stages_.empty() ? near_stages_ : stages_;
  for (const Stage& s : cascade) {
    StageFeatures(bgr, *out, s.patch_scale, scale, phi_.data());
    delta_.noalias() = s.r * phi_;
    delta_ += s.offset;
    delta_ *= scale;
    for (int k = 0; k < landmarks_; ++k)
      (*out)[k] += Eigen::Vector2f(delta_[2 * static_cast<Eigen::Index>(k)],
                                   delta_[2 * static_cast<Eigen::Index>(k) + 1]);
  }
  predicted_error_px_ = 0.0f;
  // The verifier's descriptor: at the result, at the finest patch scale.
  StageFeatures(bgr, *out, stages_.empty() ? 1.0f : stages_.back().patch_scale, scale, phi_.data());
  const bool near = &cascade == &near_stages_ && near_verifier_.size() > 0;
  const Eigen::VectorXf& verifier = near ? near_verifier_ : verifier_;
  if (verifier.size() == 0) return 1.0f;
  const int dims = static_cast<int>(phi_.size());
  predicted_error_px_ = verifier.head(dims).dot(phi_) + verifier[dims];
  if (edge_verifier_.size() > 0) {
    // The descriptor says whether there are lips; the edges how well they are fitted.
    if (predicted_error_px_ >= (near ? near_hidden_px_ : hidden_px_)) return 0.0f;
    EdgeFeatures(bgr, *out, scale, edge_phi_.data());
    const int e = static_cast<int>(edge_phi_.size());
    predicted_error_px_ = edge_verifier_.head(e).dot(edge_phi_) + edge_verifier_[e];
  }
  return std::clamp((bad_px_ - predicted_error_px_) / (bad_px_ - good_px_), 0.0f, 1.0f);
}

float LipRegressor::VerifierError(const cv::Mat& bgr, const std::vector<Eigen::Vector2f>& shape,
                                  LipStart from, const std::vector<Eigen::Vector2f>* size_from) {
  FACECAST_CHECK(static_cast<int>(shape.size()) == landmarks_);
  const bool near =
      from == LipStart::kTracked && !near_stages_.empty() && near_verifier_.size() > 0;
  const Eigen::VectorXf& verifier = near ? near_verifier_ : verifier_;
  if (verifier.size() == 0) return 0.0f;
  const float scale =
      reference_size_px_ > 0.0f
          ? ShapeSize(size_from != nullptr ? *size_from : shape) / reference_size_px_
          : 1.0f;
  StageFeatures(bgr, shape, stages_.empty() ? 1.0f : stages_.back().patch_scale, scale,
                phi_.data());
  const int dims = static_cast<int>(phi_.size());
  return verifier.head(dims).dot(phi_) + verifier[dims];
}

Status LipRegressor::Save(const std::filesystem::path& path) const {
  BinaryWriter w(kFormat);
  w.Pod(static_cast<std::uint32_t>(landmarks_));
  w.Pod(static_cast<std::uint32_t>(features_.cells));
  w.Pod(static_cast<std::uint32_t>(features_.cell_px));
  w.Pod(static_cast<std::uint32_t>(features_.bins));
  w.Pod(static_cast<std::uint32_t>(stages_.size()));
  w.Pod(reference_size_px_);
  auto write_stage = [&w](const Stage& s) {
    w.Pod(s.patch_scale);
    for (int r = 0; r < s.r.rows(); ++r) {
      for (int c = 0; c < s.r.cols(); ++c) w.Pod(s.r(r, c));  // Row-major.
    }
    w.PodArray(s.offset.data(), static_cast<std::size_t>(s.offset.size()));
  };
  for (const Stage& s : stages_) write_stage(s);
  w.Pod(static_cast<std::uint32_t>(near_stages_.size()));
  for (const Stage& s : near_stages_) write_stage(s);
  w.Pod(static_cast<std::uint32_t>(near_verifier_.size()));
  w.PodArray(near_verifier_.data(), static_cast<std::size_t>(near_verifier_.size()));
  w.Pod(static_cast<std::uint32_t>(verifier_.size()));
  w.PodArray(verifier_.data(), static_cast<std::size_t>(verifier_.size()));
  w.Pod(good_px_);
  w.Pod(bad_px_);
  w.Pod(static_cast<std::uint32_t>(edge_verifier_.size()));
  w.PodArray(edge_verifier_.data(), static_cast<std::size_t>(edge_verifier_.size()));
  w.Pod(hidden_px_);
  w.Pod(near_hidden_px_);
  return WriteFileAtomically(path, std::move(w).Finish());
}

Result<std::unique_ptr<LipRegressor>> LipRegressor::Load(const std::filesystem::path& path) {
  Result<std::string> bytes = ReadFile(path);
  if (!bytes.ok()) return bytes.status();
  std::uint32_t version = 0;
  if (bytes->size() >= 12) std::memcpy(&version, bytes->data() + 8, 4);  // Little-endian hosts.
  const bool v1 = version == 1, v2 = version == 2, v3 = version == 3;
  Result<BinaryReader> opened = OpenBinary(
      *bytes, v1 ? kFormatV1 : (v2 ? kFormatV2 : (v3 ? kFormatV3 : kFormat)), path.string());
  if (!opened.ok()) return opened.status();
  BinaryReader& r = *opened;
  std::uint32_t l = 0, cells = 0, cell_px = 0, bins = 0, stages = 0;
  FACECAST_RETURN_IF_ERROR(r.Pod(&l, "landmark count"));
  FACECAST_RETURN_IF_ERROR(r.Pod(&cells, "cells"));
  FACECAST_RETURN_IF_ERROR(r.Pod(&cell_px, "cell_px"));
  FACECAST_RETURN_IF_ERROR(r.Pod(&bins, "bins"));
  FACECAST_RETURN_IF_ERROR(r.Pod(&stages, "stage count"));
  if (l == 0 || l > 256 || cells == 0 || cells > 8 || cell_px == 0 || cell_px > 32 || bins == 0 ||
      bins > 32 || stages > 16) {
    return r.Error("implausible header values");
  }
  std::unique_ptr<LipRegressor> reg(new LipRegressor());
  if (!v1 && !v2) {
    FACECAST_RETURN_IF_ERROR(r.Pod(&reg->reference_size_px_, "reference size"));
    if (!(reg->reference_size_px_ >= 0.0f) || !std::isfinite(reg->reference_size_px_))
      return r.Error("reference size must be finite and >= 0 (0: not scale-normalised)");
  }
  reg->landmarks_ = static_cast<int>(l);
  reg->features_ = {static_cast<int>(cells), static_cast<int>(cell_px), static_cast<int>(bins)};
  const int dims = reg->landmarks_ * reg->features_.dims_per_landmark();
  auto read_stage = [&](const std::string& what, std::vector<Stage>* into) -> Status {
    Stage st;
    st.r.resize(2 * static_cast<Eigen::Index>(l), dims);
    st.offset.resize(2 * static_cast<Eigen::Index>(l));
    if (!v1 && !v2) {
      FACECAST_RETURN_IF_ERROR(r.Pod(&st.patch_scale, what + " patch scale"));
      if (!(st.patch_scale > 0.0f && st.patch_scale < 100.0f))
        return r.Error(what + " patch scale must be in (0, 100)");
    }
    for (int row = 0; row < st.r.rows(); ++row) {
      for (int c = 0; c < dims; ++c)
        FACECAST_RETURN_IF_ERROR(r.Pod(&st.r(row, c), what + " matrix"));
    }
    FACECAST_RETURN_IF_ERROR(
        r.PodArray(st.offset.data(), static_cast<std::size_t>(st.offset.size()), what + " offset"));
    if (!st.r.allFinite() || !st.offset.allFinite())
      return r.Error("non-finite coefficients in " + what);
    into->push_back(std::move(st));
    return Status::Ok();
  };
  for (std::uint32_t s = 0; s < stages; ++s)
    FACECAST_RETURN_IF_ERROR(read_stage("stage " + std::to_string(s), &reg->stages_));
  if (!v1 && !v2 && !v3) {  // Version 4: the near cascade.
    std::uint32_t near = 0;
    FACECAST_RETURN_IF_ERROR(r.Pod(&near, "near stage count"));
    if (near > 16) return r.Error("near stage count " + std::to_string(near) + ", at most 16");
    for (std::uint32_t s = 0; s < near; ++s)
      FACECAST_RETURN_IF_ERROR(read_stage("near stage " + std::to_string(s), &reg->near_stages_));
    std::uint32_t nv = 0;
    FACECAST_RETURN_IF_ERROR(r.Pod(&nv, "near verifier size"));
    if (nv != 0 && nv != static_cast<std::uint32_t>(dims) + 1)
      return r.Error("near verifier size " + std::to_string(nv) + ", expected 0 or " +
                     std::to_string(dims + 1));
    reg->near_verifier_.resize(nv);
    FACECAST_RETURN_IF_ERROR(r.PodArray(reg->near_verifier_.data(), nv, "near verifier"));
    if (!reg->near_verifier_.allFinite()) return r.Error("non-finite near verifier");
  }
  if (!v1) {  // Versions 2 and 3: the verifier.
    std::uint32_t nv = 0;
    FACECAST_RETURN_IF_ERROR(r.Pod(&nv, "verifier size"));
    if (nv != 0 && nv != static_cast<std::uint32_t>(dims) + 1)
      return r.Error("verifier size " + std::to_string(nv) + ", expected 0 or " +
                     std::to_string(dims + 1));
    reg->verifier_.resize(nv);
    FACECAST_RETURN_IF_ERROR(r.PodArray(reg->verifier_.data(), nv, "verifier"));
    FACECAST_RETURN_IF_ERROR(r.Pod(&reg->good_px_, "good_px"));
    FACECAST_RETURN_IF_ERROR(r.Pod(&reg->bad_px_, "bad_px"));
    if (!reg->verifier_.allFinite() || !(reg->good_px_ > 0) || !(reg->bad_px_ > reg->good_px_))
      return r.Error("non-finite verifier or good_px/bad_px not 0 < good < bad");
  }
  if (!v1 && !v2 && !v3) {  // Version 4: the edge verifier.
    std::uint32_t ne = 0;
    FACECAST_RETURN_IF_ERROR(r.Pod(&ne, "edge verifier size"));
    const std::uint32_t expected = kEdgeFeatureCount + 1;
    if (ne != 0 && (ne != expected || reg->verifier_.size() == 0 || l != kEdgeLandmarks))
      return r.Error("edge verifier size " + std::to_string(ne) + ", expected 0 or " +
                     std::to_string(expected) + " (with a descriptor verifier and 18 landmarks)");
    reg->edge_verifier_.resize(ne);
    FACECAST_RETURN_IF_ERROR(r.PodArray(reg->edge_verifier_.data(), ne, "edge verifier"));
    FACECAST_RETURN_IF_ERROR(r.Pod(&reg->hidden_px_, "hidden_px"));
    FACECAST_RETURN_IF_ERROR(r.Pod(&reg->near_hidden_px_, "near hidden_px"));
    if (!reg->edge_verifier_.allFinite() || !std::isfinite(reg->hidden_px_) ||
        !std::isfinite(reg->near_hidden_px_))
      return r.Error("non-finite edge verifier or hidden_px");
    reg->edge_phi_.resize(ne == 0 ? 0 : ne - 1);
  }
  FACECAST_RETURN_IF_ERROR(r.ExpectEnd());
  reg->phi_.resize(dims);
  reg->delta_.resize(2 * static_cast<Eigen::Index>(l));
  return reg;
}

}  // namespace facecast::capture::face
