#include "facecast/capture/face/example_rigging.h"

#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <numbers>
#include <optional>
#include <random>
#include <string_view>
#include <utility>

#include "facecast/capture/face/box_qp.h"
#include "facecast/capture/face/sequence.h"
#include "facecast/shared/csv.h"
#include "facecast/shared/files.h"
#include "facecast/shared/log.h"
#include "mesh_smoothness.h"
#include "rasterizer.h"

namespace facecast::capture::face {
namespace {

int Channel(std::string_view name) {
  const std::optional<int> c = ChannelIndex(name);
  FACECAST_CHECK(c.has_value());
  return *c;
}

ExamplePrompt Prompt(std::string name,
                     std::initializer_list<std::pair<std::string_view, float>> w) {
  ExamplePrompt p;
  p.name = std::move(name);
  for (const auto& [channel, weight] : w) p.weights[Channel(channel)] = weight;
  return p;
}

// The other side of a ...Left / ...Right channel, or -1.
int Mirror(int c) {
  const std::string_view name = kChannels[c].name;
  auto swap = [&](std::string_view from, std::string_view to) -> int {
    if (name.size() < from.size() || name.substr(name.size() - from.size()) != from) return -1;
    std::string other(name.substr(0, name.size() - from.size()));
    other += to;
    const std::optional<int> i = ChannelIndex(other);
    return i ? *i : -1;
  };
  const int left = swap("Left", "Right");
  return left >= 0 ? left : swap("Right", "Left");
}

// The channel a person most often moves along with `c` (same side): what "bleed" goes into.
int Neighbour(int c) {
  const std::string_view n = kChannels[c].name;
  const bool left = n.ends_with("Left");
  auto side = [&](std::string_view stem) {
    return Channel(std::string(stem) + (left ? "Left" : "Right"));
  };
  if (n == "jawOpen") return Channel("mouthLowerDownLeft");
  if (n == "mouthClose") return Channel("mouthPressLeft");
  if (n == "mouthFunnel") return Channel("mouthPucker");
  if (n == "mouthPucker") return Channel("mouthFunnel");
  if (n == "mouthRollLower") return Channel("mouthRollUpper");
  if (n == "mouthRollUpper") return Channel("mouthRollLower");
  if (n.starts_with("mouthLeft")) return Channel("mouthSmileLeft");
  if (n.starts_with("mouthRight")) return Channel("mouthSmileRight");
  if (n.starts_with("mouthSmile")) return side("mouthStretch");
  if (n.starts_with("mouthFrown")) return side("mouthPress");
  if (n.starts_with("mouthStretch")) return side("mouthLowerDown");
  if (n.starts_with("mouthUpperUp")) return side("mouthSmile");
  if (n.starts_with("mouthLowerDown")) return Channel("jawOpen");
  if (n.starts_with("mouthPress")) return Channel("mouthRollLower");
  return -1;
}

// Projective association of one example: model vertex -> the depth pixel it projects onto.
struct Match {
  int v = 0;
  Eigen::Vector3d n_model = Eigen::Vector3d::Zero();  // Unit normal of the deformed model.
  Eigen::Vector3d p_camera = Eigen::Vector3d::Zero();
  Eigen::Vector3d n_camera = Eigen::Vector3d::Zero();
  double r = 0.0;  // n . (model point - depth point), metres.
  double w = 1.0;  // Geman-McClure weight of r.
};

class Associator {
 public:
  Associator(const CameraIntrinsics& k, const ExampleRiggingOptions& o) : k_(k), o_(o) {}
  // Matches of the vertices `usable` marks, at `positions` (model frame) seen from `pose`, that
  // the model itself does not hide (its own z-buffer: a vertex behind a lip or inside the mouth
  // would otherwise partner the surface in front of it, and the correction learn that).
  double Associate(const cv::Mat& depth, const Eigen::Isometry3d& pose,
                   const std::vector<Eigen::Vector3f>& positions,
                   const std::vector<Eigen::Vector3f>& normals, const std::vector<char>& usable,
                   const std::vector<std::uint32_t>& indices, std::vector<Match>* out) {
    out->clear();
    const Eigen::Matrix3d r = pose.linear();
    {
      camera_positions_.resize(positions.size());
      camera_normals_.resize(positions.size());
      const Eigen::Isometry3f posef = pose.cast<float>();
      for (std::size_t v = 0; v < positions.size(); ++v) {
        camera_positions_[v] = posef * positions[v];
        camera_normals_[v] = posef.linear() * normals[v];
      }
      colors_.assign(positions.size(), Eigen::Vector3f::Zero());
      Pinhole pinhole;
      pinhole.width = k_.width;
      pinhole.height = k_.height;
      pinhole.fx = k_.fx, pinhole.fy = k_.fy, pinhole.cx = k_.cx, pinhole.cy = k_.cy;
      Rasterize(pinhole, camera_positions_, camera_normals_, colors_, indices, &raster_);
    }
    const double s2 = o_.robust_scale_m * o_.robust_scale_m;
    double sum = 0.0;
    for (int v = 0; v < static_cast<int>(positions.size()); ++v) {
      if (!usable[v]) continue;
      const Eigen::Vector3d p = pose * positions[v].cast<double>();
      const Eigen::Vector3d n = r * normals[v].cast<double>();
      if (p.z() <= 0.0 || n.dot(p) > -0.2 * p.norm()) continue;  // Facing away or grazing.
      const int u = static_cast<int>(std::lround(k_.fx * p.x() / p.z() + k_.cx));
      const int w = static_cast<int>(std::lround(k_.fy * p.y() / p.z() + k_.cy));
      if (u < 0 || w < 0 || u >= k_.width || w >= k_.height) continue;
      const float front = raster_.depth_m.at<float>(w, u);
      if (front > 0.0f && p.z() > front + kHidden) continue;
      const std::uint16_t d = depth.at<std::uint16_t>(w, u);
      if (d == 0) continue;
      const double z = d * k_.depth_unit_m;
      const Eigen::Vector3d q((u - k_.cx) / k_.fx * z, (w - k_.cy) / k_.fy * z, z);
      if ((q - p).squaredNorm() > o_.max_gap_m * o_.max_gap_m) continue;
      Match m;
      m.v = v;
      m.p_camera = p;
      m.n_camera = n;
      m.n_model = normals[v].cast<double>();
      m.r = n.dot(p - q);
      const double g = s2 / (s2 + m.r * m.r);
      m.w = g * g;
      sum += m.r * m.r;
      out->push_back(m);
    }
    return sum;
  }

 private:
  static constexpr double kHidden = 0.0015;  // Behind the model's own front surface by this.
  CameraIntrinsics k_;
  ExampleRiggingOptions o_;
  std::vector<Eigen::Vector3f> camera_positions_, camera_normals_, colors_;
  RasterOutput raster_;
};

// The channels the rigging rigs (ExampleRiggingOptions::rigged_channels): the channel of each of
// the weights step's unknowns (-1: none), and which channels they are.
struct RiggedChannels {
  std::array<int, kLowerChannelCount> unknown{};
  std::array<char, kChannelCount> rigged{};
  // Deform's order: the held channels (ascending), then the rigged ones in their order.
  std::array<int, kChannelCount> deform_order{};
  int held_count = 0;
  std::vector<int> list;  // The rigged ones, in their order.
};
RiggedChannels MakeRiggedChannels(const std::vector<int>& channels) {
  RiggedChannels r;
  r.unknown.fill(-1);
  if (channels.empty()) {
    for (int c = kFirstLowerChannel; c < kChannelCount; ++c) r.list.push_back(c);
  } else {
    r.list = channels;
  }
  for (std::size_t i = 0; i < r.list.size(); ++i) {
    r.unknown[i] = r.list[i];
    r.rigged[r.list[i]] = 1;
  }
  int k = 0;
  for (int c = 0; c < kChannelCount; ++c)
    if (!r.rigged[c]) r.deform_order[k++] = c;
  r.held_count = k;
  for (int c : r.list) r.deform_order[k++] = c;
  return r;
}

// b0 + sum of the rigged channels at `x` (with `held`, of all channels: the held ones first).
void Deform(const FaceModel& m, const RiggedChannels& channels, const ChannelWeights& x,
            std::vector<Eigen::Vector3f>* out, bool held = false) {
  *out = m.neutral.positions;
  for (int i = held ? 0 : channels.held_count; i < kChannelCount; ++i) {
    const int c = channels.deform_order[i];
    if (x[c] == 0.0f || !m.has_expression[c]) continue;
    const std::vector<Eigen::Vector3f>& b = m.expressions[c];
    for (std::size_t v = 0; v < out->size(); ++v) (*out)[v] += x[c] * b[v];
  }
}

constexpr int kUnknowns = kLowerChannelCount + 6;
// What the tracker counts as moved by a channel (tracker.cc): 0.2 mm.
constexpr float kMoved = 2e-4f;

// A Gaussian prior on an example's pose (ExampleRiggingOptions::rest_prior_deg / _mm): toward
// `pose` (the rest's), its rotation with sigma `rotation_rad` and the model point `centre`'s
// position with sigma `centre_m`.
struct PosePrior {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double rotation_rad = 0.0;
  double centre_m = 0.0;
};

// One Gauss-Newton step of an example's lower weights (bounded, toward the prompt) and pose; the
// pose alone when !estimate_weights; with `prior` (may be null), the pose drawn toward it.
void WeightStep(const FaceModel& m, const RiggedChannels& channels,
                const std::vector<Match>& matches, const ChannelWeights& prompt,
                const ExampleRiggingOptions& o, bool estimate_weights, bool estimate_pose,
                ChannelWeights* x, Eigen::Isometry3d* pose, const PosePrior* prior = nullptr) {
  BoxQpMatrix<kUnknowns> h = BoxQpMatrix<kUnknowns>::Zero();
  BoxQpVector<kUnknowns> g = BoxQpVector<kUnknowns>::Zero();
  const double wd = 1.0 / (o.depth_sigma_m * o.depth_sigma_m);
  BoxQpVector<kUnknowns> j;
  for (const Match& mt : matches) {
    for (int c = 0; c < kLowerChannelCount; ++c) {
      const int ch = channels.unknown[c];
      j[c] = ch >= 0 && m.has_expression[ch]
                 ? mt.n_model.dot(m.expressions[ch][mt.v].cast<double>())
                 : 0.0;
    }
    j.segment<3>(kLowerChannelCount) = mt.p_camera.cross(mt.n_camera);
    j.segment<3>(kLowerChannelCount + 3) = mt.n_camera;
    h.noalias() += (mt.w * wd) * j * j.transpose();
    g.noalias() += (mt.w * wd * mt.r) * j;
  }
  BoxQpVector<kUnknowns> lower, upper, step = BoxQpVector<kUnknowns>::Zero();
  for (int c = 0; c < kLowerChannelCount; ++c) {
    const int ch = channels.unknown[c];
    if (ch < 0) {  // No channel: held at 0 (its column of the Jacobian is 0).
      h(c, c) += 1.0;
      lower[c] = upper[c] = 0.0;
      continue;
    }
    const double sigma = prompt[ch] > 0.0f ? o.prompt_sigma : o.unprompted_sigma;
    const double wp = 1.0 / (sigma * sigma);
    h(c, c) += wp;
    g[c] += wp * (static_cast<double>((*x)[ch]) - std::clamp(prompt[ch], 0.0f, 1.0f));
    lower[c] = -(*x)[ch];
    upper[c] = m.has_expression[ch] ? 1.0 - (*x)[ch] : -(*x)[ch];
    if (!estimate_weights) lower[c] = upper[c] = 0.0;  // Held at the prompt.
  }
  if (prior && estimate_pose) {
    // The step (omega, t) moves the pose to exp(omega) * pose + t: the rotation's deviation from
    // the prior's goes to log(R R_p^T) + omega, the centre's x = pose * c to x + omega x x + t.
    const Eigen::AngleAxisd turned(pose->linear() * prior->pose.linear().transpose());
    const Eigen::Vector3d d_rotation = turned.angle() * turned.axis();
    const Eigen::Vector3d at = *pose * prior->centre;
    const Eigen::Vector3d d_centre = at - prior->pose * prior->centre;
    Eigen::Matrix<double, 3, 6> jc;
    jc.leftCols<3>() << 0.0, at.z(), -at.y(), -at.z(), 0.0, at.x(), at.y(), -at.x(), 0.0;
    jc.rightCols<3>().setIdentity();
    const double wr = 1.0 / (prior->rotation_rad * prior->rotation_rad);
    const double wc = 1.0 / (prior->centre_m * prior->centre_m);
    h.block<6, 6>(kLowerChannelCount, kLowerChannelCount).noalias() += wc * jc.transpose() * jc;
    h.block<3, 3>(kLowerChannelCount, kLowerChannelCount).diagonal().array() += wr;
    g.segment<6>(kLowerChannelCount).noalias() += wc * jc.transpose() * d_centre;
    g.segment<3>(kLowerChannelCount) += wr * d_rotation;
  }
  for (int i = kLowerChannelCount; i < kUnknowns; ++i) {
    h(i, i) += 1e-6 * wd;  // A whisper of damping: the pose is well determined by the face.
    lower[i] = estimate_pose ? -0.05 : 0.0;
    upper[i] = estimate_pose ? 0.05 : 0.0;
  }
  SolveBoxQpActiveSet<kUnknowns>(h, -g, lower, upper, &step);
  for (int c = 0; c < kLowerChannelCount; ++c) {
    const int ch = channels.unknown[c];
    if (ch < 0) continue;
    (*x)[ch] = std::clamp(static_cast<float>((*x)[ch] + step[c]), 0.0f, 1.0f);
  }
  const Eigen::Vector3d omega = step.segment<3>(kLowerChannelCount);
  Eigen::Isometry3d update = Eigen::Isometry3d::Identity();
  if (omega.norm() > 0.0)
    update.linear() = Eigen::AngleAxisd(omega.norm(), omega.normalized()).toRotationMatrix();
  update.translation() = step.segment<3>(kLowerChannelCount + 3);
  *pose = update * *pose;
}

// The one thing the examples cannot tell: x B = (x / s)(s B), so a channel's scale is a choice.
// Choose it so that its estimated weights agree with the prompts in least squares over the
// examples that prompt it (the prompt says what weight the person's own expression is), moving
// along that valley exactly: the data terms do not change.
// The corrections' reference (the transferred B) is scaled with it: the prompts set a channel's
// magnitude, the Laplacian regulariser its shape.
void FixScale(const std::vector<RiggingExample>& examples, const RiggedChannels& channels,
              std::vector<ChannelWeights>* weights, FaceModel* m,
              std::array<std::vector<Eigen::Vector3f>, kChannelCount>* reference) {
  for (int ch : channels.list) {
    if (!m->has_expression[ch]) continue;
    double xp = 0.0, xx = 0.0;
    for (std::size_t e = 0; e < examples.size(); ++e) {
      if (examples[e].prompt[ch] <= 0.0f) continue;
      xp += (*weights)[e][ch] * examples[e].prompt[ch];
      xx += (*weights)[e][ch] * (*weights)[e][ch];
    }
    if (xx <= 0.0 || xp <= 0.0) continue;
    double s = xp / xx;  // Weights x s, B / s.
    // Weights stay in [0, 1]: no larger scale than the largest weight allows.
    double largest = 0.0;
    for (const ChannelWeights& w : *weights) largest = std::max<double>(largest, w[ch]);
    if (largest > 0.0) s = std::min(s, 1.0 / largest);
    s = std::clamp(s, 0.5, 2.0);
    for (ChannelWeights& w : *weights) w[ch] = static_cast<float>(w[ch] * s);
    for (Eigen::Vector3f& b : m->expressions[ch]) b /= static_cast<float>(s);
    for (Eigen::Vector3f& b : (*reference)[ch]) b /= static_cast<float>(s);
  }
}

// The evidence test of one slot's whole correction (ExampleRiggingOptions::shrink_to_evidence).
// `whole` = A^-1 b, A = base + s lap (s = o.smoothness, factorised in `solver`). The same fit at
// s, s r, s r^2, ... (r = evidence_band_ratio) splits it into bands of smoothness, from the
// smoothest (the fit at the largest s) to the roughest (what s lets through beyond s r): the
// regulariser's own low-pass filters, so no eigenvectors are needed. Each band is kept by the
// positive-part James-Stein factor max(0, 1 - n_j / e_j), e_j its data energy c_j' M c_j and n_j
// the same band's energy when the residuals are the floor alone (the mean over the noise probes,
// `noise_rhs`'s columns, passed through the same filters). A correction the examples support at a
// smooth scale keeps that scale whole, and the floor (white across the bands, a fit of it rough)
// goes with the rough bands; one band is the whole correction scaled as one.
struct EvidenceKeep {
  Eigen::VectorXd correction;
  double kept = 1.0;  // sqrt(c' M c / whole' M whole), c the kept correction.
};
Result<EvidenceKeep> KeepByEvidence(const Eigen::SparseMatrix<double>& data,
                                    const Eigen::SparseMatrix<double>& base,
                                    const Eigen::SparseMatrix<double>& lap,
                                    const ExampleRiggingOptions& o,
                                    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>>* solver,
                                    const Eigen::VectorXd& b, const Eigen::VectorXd& whole,
                                    const Eigen::MatrixXd& noise_rhs) {
  const int bands = o.evidence_bands;
  std::vector<Eigen::VectorXd> fit{whole};
  std::vector<Eigen::MatrixXd> noise_fit{solver->solve(noise_rhs)};
  for (int j = 1; j < bands; ++j) {  // The same pattern: the solver's analysis holds.
    solver->factorize(base + (o.smoothness * std::pow(o.evidence_band_ratio, j)) * lap);
    if (solver->info() != Eigen::Success)
      return Status::Error("example rigging: the evidence test's smoother system is singular");
    fit.push_back(solver->solve(b));
    noise_fit.push_back(solver->solve(noise_rhs));
  }
  EvidenceKeep out;
  out.correction = Eigen::VectorXd::Zero(whole.size());
  for (int j = 0; j < bands; ++j) {
    const Eigen::VectorXd band = j + 1 < bands ? Eigen::VectorXd(fit[j] - fit[j + 1]) : fit[j];
    const Eigen::MatrixXd noise =
        j + 1 < bands ? Eigen::MatrixXd(noise_fit[j] - noise_fit[j + 1]) : noise_fit[j];
    const double energy = band.dot(data * band);
    const double floor = (noise.transpose() * (data * noise)).trace() / noise.cols();
    const double keep = energy > 0.0 ? std::clamp(1.0 - floor / energy, 0.0, 1.0) : 0.0;
    out.correction += keep * band;
  }
  const double before = whole.dot(data * whole);
  out.kept = before > 0.0 ? std::sqrt(out.correction.dot(data * out.correction) / before) : 0.0;
  return out;
}

}  // namespace

const std::vector<ExamplePrompt>& LowerFacePrompts() {
  static const std::vector<ExamplePrompt> prompts = [] {
    std::vector<ExamplePrompt> p;
    p.push_back(Prompt("neutral", {}));
    for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
      const std::string_view name = kChannels[c].name;
      if (name == "mouthClose") {
        p.push_back(Prompt("mouthClose", {{"jawOpen", 0.5f}, {"mouthClose", 0.5f}}));
      } else {
        p.push_back(Prompt(std::string(name), {{name, 1.0f}}));
      }
    }
    p.push_back(Prompt("smile", {{"mouthSmileLeft", 1.0f}, {"mouthSmileRight", 1.0f}}));
    p.push_back(Prompt("sad", {{"mouthFrownLeft", 0.8f}, {"mouthFrownRight", 0.8f}}));
    p.push_back(Prompt("fear", {{"mouthStretchLeft", 0.8f},
                                {"mouthStretchRight", 0.8f},
                                {"mouthLowerDownLeft", 0.5f},
                                {"mouthLowerDownRight", 0.5f}}));
    p.push_back(Prompt("oh", {{"jawOpen", 0.4f}, {"mouthFunnel", 0.8f}}));
    p.push_back(Prompt("lips in", {{"mouthRollLower", 1.0f}, {"mouthRollUpper", 1.0f}}));
    p.push_back(Prompt("snarl", {{"mouthUpperUpLeft", 0.8f}, {"mouthUpperUpRight", 0.8f}}));
    return p;
  }();
  return prompts;
}

ChannelWeights PerformPrompt(const ExamplePrompt& prompt, std::mt19937_64& rng,
                             const PerformanceNoise& noise) {
  std::uniform_real_distribution<double> fraction(noise.min_fraction, 1.0), bleed(0.0, 1.0);
  ChannelWeights w{};
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    if (prompt.weights[c] > 0.0f) w[c] = static_cast<float>(prompt.weights[c] * fraction(rng));
  }
  ChannelWeights out = w;
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    if (prompt.weights[c] <= 0.0f) continue;
    for (int other : {Mirror(c), Neighbour(c)}) {
      if (other < 0 || prompt.weights[other] > 0.0f) continue;
      out[other] += static_cast<float>(noise.max_bleed * bleed(rng) * prompt.weights[c]);
    }
  }
  for (float& v : out) v = std::clamp(v, 0.0f, 1.0f);
  return out;
}

cv::Mat MedianDepthImage(const std::vector<RgbdFrame>& frames) {
  if (frames.empty()) return cv::Mat();
  const cv::Mat& first = frames.front().depth;
  cv::Mat out(first.rows, first.cols, CV_16UC1, cv::Scalar(0));
  std::vector<std::uint16_t> values;
  for (int y = 0; y < first.rows; ++y) {
    for (int x = 0; x < first.cols; ++x) {
      values.clear();
      for (const RgbdFrame& f : frames) {
        const std::uint16_t d = f.depth.at<std::uint16_t>(y, x);
        if (d != 0) values.push_back(d);
      }
      if (values.empty() || values.size() * 2 < frames.size()) continue;
      std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
      out.at<std::uint16_t>(y, x) = values[values.size() / 2];
    }
  }
  return out;
}

bool ExampleRiggingOptions::IsValid(std::string* why) const {
  if (iterations < 0 || iterations > 50 || weight_steps < 1 || weight_steps > 50) {
    *why = "iterations must be in [0, 50] and weight_steps in [1, 50]";
    return false;
  }
  if (!(prompt_sigma > 0) || !(unprompted_sigma > 0) || !(depth_sigma_m > 0) ||
      !(robust_scale_m > 0) || !(max_gap_m > 0)) {
    *why = "sigmas, the robust scale and the gap must be positive";
    return false;
  }
  if (!(smoothness > 0) || !(anchor > 0)) {
    *why = "smoothness and anchor must be positive";
    return false;
  }
  if (rigged_channels.size() > static_cast<std::size_t>(kLowerChannelCount)) {
    *why = "rigged_channels: at most " + std::to_string(kLowerChannelCount) + " channels";
    return false;
  }
  std::array<char, kChannelCount> seen{};
  for (int c : rigged_channels) {
    if (c < 0 || c >= kChannelCount || seen[c]) {
      *why = "rigged_channels: each a channel index in [0, " + std::to_string(kChannelCount) +
             "), once";
      return false;
    }
    seen[c] = 1;
  }
  if (!(rest_prior_deg >= 0) || !(rest_prior_mm >= 0) ||
      (rest_prior_deg > 0) != (rest_prior_mm > 0)) {
    *why = "rest_prior_deg and rest_prior_mm must be both 0 (rests held) or both positive";
    return false;
  }
  if (evidence_probes < 1 || evidence_probes > 1000 || !(floor_m >= 0) || evidence_bands < 1 ||
      evidence_bands > 8 || !(evidence_band_ratio > 1)) {
    *why =
        "evidence_probes must be in [1, 1000], evidence_bands in [1, 8], evidence_band_ratio > 1 "
        "and floor_m >= 0";
    return false;
  }
  if (!(floor_quantile >= 0.0 && floor_quantile <= 1.0)) {
    *why = "floor_quantile must be in [0, 1]";
    return false;
  }
  if (free_rings < 0 || free_rings > 20 || !(min_weight >= 0 && min_weight < 1) ||
      prompted_alternations < 0) {
    *why = "free_rings must be in [0, 20], min_weight in [0, 1), prompted_alternations >= 0";
    return false;
  }
  return lock.IsValid(why);
}

namespace {
Result<ExampleRiggingResult> Rig(const CameraIntrinsics& k,
                                 const std::vector<RiggingExample>& examples,
                                 const Eigen::Isometry3f& guess, const ExampleRiggingOptions& o,
                                 FaceModel* model);
}  // namespace

Result<ExampleRiggingResult> RigFromExamples(const CameraIntrinsics& k,
                                             const std::vector<RiggingExample>& examples,
                                             const Eigen::Isometry3f& guess,
                                             const ExampleRiggingOptions& o, FaceModel* model) {
  const bool rests = std::any_of(examples.begin(), examples.end(),
                                 [](const RiggingExample& e) { return !e.rest_depth.empty(); });
  if (!o.rests_as_neutral_examples || !rests || !o.held_poses.empty())
    return Rig(k, examples, guess, o, model);
  // Each rest also a neutral example (its pose locked on itself): b0 seen in every wearing.
  std::vector<RiggingExample> all = examples;
  for (const RiggingExample& e : examples) {
    if (e.rest_depth.empty()) continue;
    RiggingExample rest;
    rest.name = e.name + " (rest)";
    rest.depth = e.rest_depth;
    rest.rest_depth = e.rest_depth;
    all.push_back(std::move(rest));
  }
  Result<ExampleRiggingResult> r = Rig(k, all, guess, o, model);
  if (r.ok()) {
    r->weights.resize(examples.size());
    r->poses.resize(examples.size());
  }
  return r;
}

namespace {
Result<ExampleRiggingResult> Rig(const CameraIntrinsics& k,
                                 const std::vector<RiggingExample>& examples,
                                 const Eigen::Isometry3f& guess, const ExampleRiggingOptions& o,
                                 FaceModel* model) {
  std::string why;
  if (!o.IsValid(&why)) return Status::Error("example rigging options: " + why);
  if (!k.IsValid(&why)) return Status::Error("intrinsics: " + why);
  if (examples.empty()) return Status::Error("example rigging: no example");
  if (!o.held_poses.empty() && o.held_poses.size() != examples.size())
    return Status::Error("example rigging: held_poses must have one pose per example");
  FACECAST_RETURN_IF_ERROR(ValidateFaceModel(*model));
  for (const RiggingExample& e : examples) {
    for (const cv::Mat* d : {&e.depth, &e.rest_depth}) {
      if (d == &e.rest_depth && d->empty()) continue;
      if (d->type() != CV_16UC1 || d->cols != k.width || d->rows != k.height) {
        return Status::Error("example '" + e.name + "': expected a 16-bit " +
                             (d == &e.depth ? "depth" : "rest depth") + " image of " +
                             std::to_string(k.width) + "x" + std::to_string(k.height));
      }
    }
  }
  FaceModel& m = *model;
  const RiggedChannels channels = MakeRiggedChannels(o.rigged_channels);
  const int nv = m.neutral.vertex_count();
  const int ne = static_cast<int>(examples.size());
  std::vector<char> usable(nv, 0);
  for (int v = 0; v < nv; ++v)
    usable[v] = m.parts[v] != VertexPart::kMouthInterior && m.parts[v] != VertexPart::kEye;

  ExampleRiggingResult result;
  result.correction_kept.fill(1.0);
  result.weights.resize(ne);
  result.poses.resize(ne);
  std::vector<Eigen::Isometry3d> pose(ne);
  // With rest_prior_*: each rested example's pose prior (the lock on its rest), about the centroid
  // of the vertices the rigging uses.
  const bool rest_prior = o.rest_prior_deg > 0.0;
  std::vector<PosePrior> prior(rest_prior ? ne : 0);
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  if (rest_prior) {
    int used = 0;
    for (int v = 0; v < nv; ++v) {
      if (!usable[v]) continue;
      centre += m.neutral.positions[v].cast<double>();
      ++used;
    }
    centre /= std::max(used, 1);
  }
  // The pose lock per example (each may be its own wearing), with the model as it is.
  {
    TrackerOptions lock = o.lock;
    lock.full_face = false;
    for (int e = 0; e < ne; ++e) {
      Result<std::unique_ptr<FaceTracker>> tracker = FaceTracker::Create(m, k, guess, lock);
      if (!tracker.ok()) return tracker.status();
      RgbdFrame frame;
      const bool rest = !examples[e].rest_depth.empty();
      frame.depth = rest ? examples[e].rest_depth : examples[e].depth;
      const IcpResult icp = (*tracker)->LockPose(frame);
      if (icp.termination == IcpTermination::kNoCorrespondences) {
        return Status::Error("example '" + examples[e].name +
                             "': the face model does not overlap its depth");
      }
      if ((*tracker)->lock_summary().unsure) {
        FACECAST_LOG_WARNING("example rigging: example '%s': the pose lock is unsure (%.2f mm)",
                             examples[e].name.c_str(),
                             1000.0 * (*tracker)->lock_summary().inlier_rmse);
      }
      pose[e] = (*tracker)->camera_from_model().cast<double>();
      if (!o.held_poses.empty()) pose[e] = o.held_poses[e].cast<double>();
      if (rest_prior) {
        prior[e].pose = pose[e];
        prior[e].centre = centre;
        prior[e].rotation_rad = o.rest_prior_deg * std::numbers::pi / 180.0;
        prior[e].centre_m = 1e-3 * o.rest_prior_mm;
      }
      for (int c = 0; c < kChannelCount; ++c) {
        if (!o.hold_upper_at_prompt && !channels.rigged[c]) continue;
        result.weights[e][c] =
            m.has_expression[c] ? std::clamp(examples[e].prompt[c], 0.0f, 1.0f) : 0.0f;
      }
    }
  }

  // The uniform graph Laplacian's square (the regulariser ||L D||^2); vertices that are one point
  // of b0 (the two copies of the lip line) keep one correction of b0, as RefineNeutral keeps them
  // together.
  const MeshSmoothness mesh = BuildMeshSmoothness(m.neutral.positions, m.neutral.indices);
  const std::vector<std::vector<int>>& neighbours = mesh.neighbours;
  const Eigen::SparseMatrix<double>& bilaplacian = mesh.bilaplacian;

  // The transferred expressions and the neutral, what the regulariser measures the corrections
  // from (FixScale scales the expressions' with them).
  std::array<std::vector<Eigen::Vector3f>, kChannelCount> transferred = m.expressions;
  const std::array<std::vector<Eigen::Vector3f>, kChannelCount> original = m.expressions;
  const std::vector<Eigen::Vector3f> neutral = m.neutral.positions;
  Associator associator(k, o);
  std::vector<std::vector<Match>> matches(ne);
  std::vector<Eigen::Vector3f> positions, normals;
  // Per slot (the channels, then b0 at kNeutralSlot): the vertices its correction lives on, and
  // their index in its system.
  constexpr int kNeutralSlot = kChannelCount;
  std::array<std::vector<int>, kChannelCount + 1> free_index, free_vertices;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver;
  // The neutral examples (prompt all 0), which alone correct b0 when there are any.
  std::vector<char> is_neutral(ne, 1);
  for (int e = 0; e < ne; ++e)
    for (int c : channels.list)
      if (examples[e].prompt[c] > 0.0f) is_neutral[e] = 0;
  const bool neutral_only =
      o.neutral_from_neutral_examples && std::count(is_neutral.begin(), is_neutral.end(), 1) > 0;

  for (int it = 0; it <= o.iterations; ++it) {
    // Weights and pose given B.
    double sum = 0.0;
    std::size_t count = 0;
    for (int e = 0; e < ne; ++e) {
      for (int s = 0; s <= o.weight_steps; ++s) {
        Deform(m, channels, result.weights[e], &positions, o.hold_upper_at_prompt);
        ComputeNormals(positions, m.neutral.indices, &normals);
        const double sq = associator.Associate(examples[e].depth, pose[e], positions, normals,
                                               usable, m.neutral.indices, &matches[e]);
        if (s == o.weight_steps) {
          sum += sq;
          count += matches[e].size();
          break;
        }
        const bool estimate_weights = it >= o.prompted_alternations;
        const bool rested = !examples[e].rest_depth.empty();
        if (!o.held_poses.empty() || (rested && !rest_prior)) {  // Poses held.
          WeightStep(m, channels, matches[e], examples[e].prompt, o, estimate_weights, false,
                     &result.weights[e], &pose[e]);
          continue;
        }
        WeightStep(m, channels, matches[e], examples[e].prompt, o, estimate_weights, true,
                   &result.weights[e], &pose[e], rested ? &prior[e] : nullptr);
      }
    }
    if (count == 0) return Status::Error("example rigging: no example overlaps the face model");
    result.residual_m.push_back(std::sqrt(sum / static_cast<double>(count)));
    FACECAST_LOG_INFO(
        "example rigging: alternation %d/%d: point-to-plane RMS %.3f mm over %zu matches in %d "
        "examples",
        it, o.iterations, 1000.0 * result.residual_m.back(), count, ne);
    if (o.on_alternation) {
      ExampleRiggingOptions::Alternation a;
      a.alternation = it;
      a.residual_m = result.residual_m.back();
      a.model = &m;
      a.weights = &result.weights;
      a.poses = &pose;
      o.on_alternation(a);
    }
    if (it == o.iterations) break;
    if (o.scale_from_prompts) FixScale(examples, channels, &result.weights, &m, &transferred);

    if (it == 0) {
      // The corrections' support per channel: what the channel moves (as transferred), grown by
      // free_rings rings, within what any example sees (and free_rings around it) and within what
      // any lower channel moves. The rest stays as it is: what no channel moves (the nose, the
      // cheeks under the rim) is what the tracker's pose refinement holds on to, and a correction
      // there would also soak up the examples' pose errors. b0's correction: all that is seen.
      std::vector<char> seen(nv, 0), moved_any(nv, 0);
      for (const std::vector<Match>& ms : matches)
        for (const Match& mt : ms) seen[mt.v] = 1;
      for (int v = 0; v < nv; ++v) {
        for (int ch : channels.list)
          moved_any[v] = moved_any[v] || (m.has_expression[ch] && original[ch][v].norm() >= kMoved);
      }
      auto grow = [&](std::vector<char>* in) {
        for (int ring = 0; ring < o.free_rings; ++ring) {
          std::vector<char> grown = *in;
          for (int v = 0; v < nv; ++v) {
            if (!(*in)[v]) continue;
            for (int u : neighbours[v]) grown[u] = grown[u] || usable[u];
          }
          in->swap(grown);
        }
      };
      grow(&seen);
      std::vector<char> any(nv, 0);
      for (int slot = 0; slot <= kNeutralSlot; ++slot) {
        if (slot < kChannelCount && !channels.rigged[slot]) continue;
        std::vector<char> in(nv, 0);
        if (slot == kNeutralSlot) {
          in = seen;
        } else {
          if (!m.has_expression[slot]) continue;
          for (int v = 0; v < nv; ++v) in[v] = original[slot][v].norm() >= kMoved;
          grow(&in);
          for (int v = 0; v < nv; ++v) in[v] = in[v] && seen[v] && moved_any[v];
        }
        free_index[slot].assign(nv, -1);
        for (int v = 0; v < nv; ++v) {
          if (!in[v]) continue;
          free_index[slot][v] = static_cast<int>(free_vertices[slot].size());
          free_vertices[slot].push_back(v);
          if (slot != kNeutralSlot) any[v] = 1;
        }
      }
      result.free_vertices = static_cast<int>(std::count(any.begin(), any.end(), 1));
    }

    // The examples' floor (their noise and depth steps, what no model explains): the median
    // (floor_quantile) of the neutral examples' weighted mean square residuals (prompt all 0;
    // b0 is personalize's, fitted at the sensor's noise). Each is the floor plus that wearing's
    // own misfit (its pose, b0 there): the largest of the ~28 a rested enrolment has is an
    // extreme of them and grows with their number, the median is the typical example's and does
    // not. Without a neutral example, o.floor_m.
    double floor2 = o.floor_m * o.floor_m;
    if (o.shrink_to_evidence && o.floor_m <= 0.0) {
      std::vector<double> neutral_ms;  // Each neutral example's weighted mean square residual.
      for (int e = 0; e < ne; ++e) {
        if (!is_neutral[e]) continue;
        double wr = 0.0, w = 0.0;
        for (const Match& mt : matches[e]) wr += mt.w * mt.r * mt.r, w += mt.w;
        if (w > 0.0) neutral_ms.push_back(wr / w);
      }
      if (!neutral_ms.empty()) {
        std::sort(neutral_ms.begin(), neutral_ms.end());
        floor2 = neutral_ms[static_cast<std::size_t>(
            std::lround(o.floor_quantile * static_cast<double>(neutral_ms.size() - 1)))];
      }
    }
    result.floor_m = std::sqrt(floor2);

    double kept_sum = 0.0;
    int kept_count = 0;
    // B (and b0) given the weights: one slot at a time, b0 first, the matches held (their
    // residuals updated as each correction lands). An example's coefficient of a channel is its
    // weight, of b0 one.
    for (int step = 0; step <= static_cast<int>(channels.list.size()); ++step) {
      const int slot = step == 0 ? kNeutralSlot : channels.list[step - 1];
      if (slot != kNeutralSlot && !m.has_expression[slot]) continue;
      if (free_vertices[slot].empty()) continue;
      std::vector<Eigen::Vector3f>& field =
          slot == kNeutralSlot ? m.neutral.positions : m.expressions[slot];
      const std::vector<Eigen::Vector3f>& reference =
          slot == kNeutralSlot ? neutral : transferred[slot];
      auto coefficient = [&](int e) {
        if (slot == kNeutralSlot) return neutral_only && !is_neutral[e] ? 0.0 : 1.0;
        return static_cast<double>(result.weights[e][slot]);
      };
      if (slot != kNeutralSlot && o.free_scale) {
        // The channel's size given the weights: B_c -> a B_c, least squares over its examples.
        double num = 0.0, den = 0.0;
        for (int e = 0; e < ne; ++e) {
          const double x = coefficient(e);
          if (x <= o.min_weight) continue;
          for (const Match& mt : matches[e]) {
            const double j = x * mt.n_model.dot(field[mt.v].cast<double>());
            num -= mt.w * j * mt.r;
            den += mt.w * j * j;
          }
        }
        if (den > 0.0) {
          const double a = std::clamp(1.0 + num / den, 0.5, 2.0);
          for (int e = 0; e < ne; ++e) {  // Every example that uses the channel sees it.
            const double x = result.weights[e][slot];
            if (x <= 0.0) continue;
            for (Match& mt : matches[e])
              mt.r += (a - 1.0) * x * mt.n_model.dot(field[mt.v].cast<double>());
          }
          for (Eigen::Vector3f& b : field) b *= static_cast<float>(a);
          for (Eigen::Vector3f& b : transferred[slot]) b *= static_cast<float>(a);
        }
      }
      const std::vector<int>& index = free_index[slot];
      const std::vector<int>& vertices = free_vertices[slot];
      const int nf = static_cast<int>(vertices.size());
      std::vector<Eigen::Triplet<double>> triplets;
      Eigen::VectorXd rhs = Eigen::VectorXd::Zero(3 * nf);
      int informed = 0;
      for (int e = 0; e < ne; ++e) {
        const double x = coefficient(e);
        if (x <= o.min_weight) continue;
        ++informed;
        for (const Match& mt : matches[e]) {
          const int f = index[mt.v];
          if (f < 0) continue;
          const Eigen::Matrix3d nn = (mt.w * x * x) * mt.n_model * mt.n_model.transpose();
          for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c) triplets.emplace_back(3 * f + r, 3 * f + c, nn(r, c));
          rhs.segment<3>(3 * f) -= (mt.w * x * mt.r) * mt.n_model;
        }
      }
      if (informed == 0) continue;
      const bool shrink = o.shrink_to_evidence && floor2 > 0.0;
      Eigen::SparseMatrix<double> data;  // The data term alone (M), for the evidence test.
      Eigen::MatrixXd noise_rhs;         // Right-hand sides of residuals that are the floor alone.
      if (shrink) {
        data.resize(3 * nf, 3 * nf);
        data.setFromTriplets(triplets.begin(), triplets.end());
        // Each probe: every match's residual replaced by +-f (what the floor alone would give
        // the solve), through the same weights as the data.
        std::mt19937_64 rng(static_cast<std::uint64_t>(7919 * slot + it));
        std::bernoulli_distribution coin(0.5);
        const double f0 = std::sqrt(floor2);
        noise_rhs = Eigen::MatrixXd::Zero(3 * nf, o.evidence_probes);
        for (int e = 0; e < ne; ++e) {
          const double x = coefficient(e);
          if (x <= o.min_weight) continue;
          for (const Match& mt : matches[e]) {
            const int f = index[mt.v];
            if (f < 0) continue;
            for (int p = 0; p < o.evidence_probes; ++p)
              noise_rhs.block<3, 1>(3 * f, p) += (coin(rng) ? f0 : -f0) * mt.w * x * mt.n_model;
          }
        }
      }
      // The current correction D (from the reference), and the regulariser's pull on it.
      Eigen::MatrixXd d = Eigen::MatrixXd::Zero(nv, 3);
      for (int f = 0; f < nf; ++f) {
        const int v = vertices[f];
        d.row(v) = (field[v] - reference[v]).cast<double>().transpose();
      }
      const Eigen::MatrixXd ld = bilaplacian * d;
      for (int f = 0; f < nf; ++f) {
        const int v = vertices[f];
        rhs.segment<3>(3 * f) -=
            o.smoothness * ld.row(v).transpose() + o.anchor * d.row(v).transpose();
        for (int r = 0; r < 3; ++r) triplets.emplace_back(3 * f + r, 3 * f + r, o.anchor);
      }
      if (slot == kNeutralSlot) AddTwinTies(mesh.twins, index, &triplets);
      // A = base + s * lap: the evidence test solves the same system at larger s.
      Eigen::SparseMatrix<double> base(3 * nf, 3 * nf), lap(3 * nf, 3 * nf);
      base.setFromTriplets(triplets.begin(), triplets.end());
      {
        std::vector<Eigen::Triplet<double>> lt;
        AddBilaplacianTerms(bilaplacian, index, 1.0, &lt);
        lap.setFromTriplets(lt.begin(), lt.end());
      }
      const Eigen::SparseMatrix<double> a = base + o.smoothness * lap;
      solver.compute(a);
      if (solver.info() != Eigen::Success)
        return Status::Error("example rigging: the correction system is singular");
      Eigen::VectorXd delta = solver.solve(rhs);
      if (shrink) {
        // The whole correction from the reference (the current one plus this step: the
        // regularised least-squares fit of the residuals measured from the reference), kept band
        // by band of smoothness as far as it explains more than a fit of the examples' floor.
        Eigen::VectorXd current(3 * nf);
        for (int f = 0; f < nf; ++f) current.segment<3>(3 * f) = d.row(vertices[f]).transpose();
        const Eigen::VectorXd whole = current + delta;
        Result<EvidenceKeep> keep =
            KeepByEvidence(data, base, lap, o, &solver, rhs + a * current, whole, noise_rhs);
        if (!keep.ok()) return keep.status();
        delta = keep->correction - current;
        if (slot == kNeutralSlot) {
          result.neutral_correction_kept = keep->kept;
        } else {
          result.correction_kept[slot] = keep->kept;
          kept_sum += keep->kept, ++kept_count;
        }
      }
      for (int f = 0; f < nf; ++f) field[vertices[f]] += delta.segment<3>(3 * f).cast<float>();
      for (int e = 0; e < ne; ++e) {  // Every example that uses the slot sees the correction.
        const double x = slot == kNeutralSlot ? 1.0 : static_cast<double>(result.weights[e][slot]);
        if (x <= 0.0) continue;
        for (Match& mt : matches[e]) {
          const int f = index[mt.v];
          if (f >= 0) mt.r += x * mt.n_model.dot(delta.segment<3>(3 * f));
        }
      }
    }
    if (kept_count > 0) {
      FACECAST_LOG_INFO(
          "example rigging: the examples' floor %.3f mm; of the corrections kept: b0 %.2f, the "
          "channels %.2f on average",
          1000.0 * result.floor_m, result.neutral_correction_kept, kept_sum / kept_count);
    }
  }
  ComputeNormals(m.neutral.positions, m.neutral.indices, &m.neutral.normals);

  for (int e = 0; e < ne; ++e) result.poses[e] = pose[e].cast<float>();
  for (int ch : channels.list) {
    if (!m.has_expression[ch] || free_vertices[ch].empty()) continue;
    double dd = 0.0, before = 0.0, after = 0.0;
    for (int v : free_vertices[ch]) {
      dd += (m.expressions[ch][v] - original[ch][v]).squaredNorm();
      before += original[ch][v].squaredNorm();
      after += m.expressions[ch][v].squaredNorm();
    }
    result.correction_rms_m[ch] = std::sqrt(dd / static_cast<double>(free_vertices[ch].size()));
    result.magnitude_ratio[ch] = before > 0.0 ? std::sqrt(after / before) : 0.0;
  }
  if (!free_vertices[kNeutralSlot].empty()) {
    double dd = 0.0;
    for (int v : free_vertices[kNeutralSlot])
      dd += (m.neutral.positions[v] - neutral[v]).squaredNorm();
    result.neutral_correction_rms_m =
        std::sqrt(dd / static_cast<double>(free_vertices[kNeutralSlot].size()));
  }
  return result;
}
}  // namespace

Result<std::vector<RiggingExample>> LoadRiggingExamples(const std::filesystem::path& dir,
                                                        CameraIntrinsics* intrinsics) {
  Result<std::unique_ptr<SequenceReader>> reader = SequenceReader::Open(dir);
  if (!reader.ok()) return reader.status();
  *intrinsics = (*reader)->intrinsics();
  const std::filesystem::path path = dir / "prompts.csv";
  Result<CsvTable> table = CsvTable::Load(path);
  if (!table.ok()) return table.status();
  std::optional<std::size_t> first = table->Column("first_frame"),
                             last = table->Column("last_frame"), name = table->Column("name"),
                             rest_first = table->Column("rest_first"),
                             rest_last = table->Column("rest_last");
  if (!first) return table->MissingColumn("first_frame");
  if (!last) return table->MissingColumn("last_frame");
  if (rest_first.has_value() != rest_last.has_value())
    return table->MissingColumn(rest_first ? "rest_last" : "rest_first");
  std::vector<std::pair<std::size_t, int>> weights;  // Column, channel.
  for (std::size_t c = 0; c < table->column_count(); ++c) {
    const std::string& h = table->header()[c];
    if (!h.starts_with("b.")) continue;
    const std::optional<int> ch = ChannelIndex(std::string_view(h).substr(2));
    if (!ch) {
      return Status::Error(path.string() + ": column '" + h +
                           "': not a channel (expected b.<ARKit name>, e.g. b.jawOpen)");
    }
    weights.emplace_back(c, *ch);
  }
  if (weights.empty())
    return Status::Error(path.string() + ": no b.<channel> column (the prompted weights)");
  if (table->row_count() == 0) return Status::Error(path.string() + ": no example");
  std::vector<RiggingExample> out;
  for (std::size_t row = 0; row < table->row_count(); ++row) {
    Result<double> f0 = table->Number(row, *first), f1 = table->Number(row, *last);
    if (!f0.ok()) return f0.status();
    if (!f1.ok()) return f1.status();
    const int a = static_cast<int>(*f0), b = static_cast<int>(*f1);
    if (*f0 != a || *f1 != b || a < 0 || b < a || b >= (*reader)->frame_count()) {
      return Status::Error(table->Where(row, *first) +
                           ": expected frames 0 <= first_frame <= "
                           "last_frame < " +
                           std::to_string((*reader)->frame_count()) +
                           " (the sequence's frame count)");
    }
    RiggingExample e;
    e.name = name ? table->Cell(row, *name) : "example " + std::to_string(row + 1);
    for (const auto& [column, ch] : weights) {
      Result<double> w = table->Number(row, column);
      if (!w.ok()) return w.status();
      if (!(*w >= 0.0 && *w <= 1.0))
        return Status::Error(table->Where(row, column) + ": expected a weight in [0, 1]");
      e.prompt[ch] = static_cast<float>(*w);
    }
    std::vector<RgbdFrame> frames;
    for (int i = a; i <= b; ++i) {
      RgbdFrame frame;
      if (Status s = (*reader)->Read(i, &frame); !s.ok()) {
        FACECAST_LOG_WARNING("example '%s': frame %d skipped: %s", e.name.c_str(), i,
                             s.message().c_str());
        continue;
      }
      frames.push_back(std::move(frame));
    }
    if (frames.empty())
      return Status::Error(path.string() + ": example '" + e.name + "': no readable frame");
    e.depth = MedianDepthImage(frames);
    if (rest_first) {
      Result<double> r0 = table->Number(row, *rest_first), r1 = table->Number(row, *rest_last);
      if (!r0.ok()) return r0.status();
      if (!r1.ok()) return r1.status();
      const int c = static_cast<int>(*r0), d = static_cast<int>(*r1);
      if (*r0 != c || *r1 != d || (c < 0) != (d < 0) ||
          (c >= 0 && (d < c || d >= (*reader)->frame_count()))) {
        return Status::Error(table->Where(row, *rest_first) +
                             ": expected rest frames 0 <= rest_first <= rest_last < " +
                             std::to_string((*reader)->frame_count()) + ", or both -1 (no rest)");
      }
      std::vector<RgbdFrame> rest;
      for (int i = c; c >= 0 && i <= d; ++i) {
        RgbdFrame frame;
        if (Status st = (*reader)->Read(i, &frame); !st.ok()) {
          FACECAST_LOG_WARNING("example '%s': rest frame %d skipped: %s", e.name.c_str(), i,
                               st.message().c_str());
          continue;
        }
        rest.push_back(std::move(frame));
      }
      if (!rest.empty()) e.rest_depth = MedianDepthImage(rest);
    }
    out.push_back(std::move(e));
  }
  return out;
}

Status SavePromptsCsv(const std::filesystem::path& path, const std::vector<PromptedFrames>& rows) {
  const bool rests = std::any_of(rows.begin(), rows.end(),
                                 [](const PromptedFrames& r) { return r.rest_first >= 0; });
  std::string text = "first_frame,last_frame,name";
  for (int c = 0; c < kChannelCount; ++c) text += ",b." + std::string(kChannels[c].name);
  if (rests) text += ",rest_first,rest_last";
  text += "\n";
  char cell[48];
  for (const PromptedFrames& row : rows) {
    std::snprintf(cell, sizeof cell, "%d,%d,", row.first_frame, row.last_frame);
    text += cell;
    text += "\"" + row.prompt.name + "\"";
    for (int c = 0; c < kChannelCount; ++c) {
      std::snprintf(cell, sizeof cell, ",%.6g", static_cast<double>(row.prompt.weights[c]));
      text += cell;
    }
    if (rests) {
      std::snprintf(cell, sizeof cell, ",%d,%d", row.rest_first, row.rest_last);
      text += cell;
    }
    text += "\n";
  }
  return WriteFileAtomically(path, text);
}

Status SavePromptsCsv(const std::filesystem::path& path, const std::vector<ExamplePrompt>& prompts,
                      int frames_per_example, bool with_rest) {
  std::vector<PromptedFrames> rows;
  const int per = frames_per_example * (with_rest ? 2 : 1);
  for (std::size_t i = 0; i < prompts.size(); ++i) {
    const int start = static_cast<int>(i) * per;
    const int first = with_rest ? start + frames_per_example : start;
    PromptedFrames row{first, first + frames_per_example - 1, prompts[i]};
    if (with_rest) row.rest_first = start, row.rest_last = start + frames_per_example - 1;
    rows.push_back(row);
  }
  return SavePromptsCsv(path, rows);
}

}  // namespace facecast::capture::face
