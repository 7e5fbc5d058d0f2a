#include "facecast/capture/strain/calibration.h"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <cmath>
#include <limits>
#include <string>

#include "facecast/shared/log.h"

namespace facecast::capture::strain {
namespace {

constexpr int kD = kGaugeCount;
constexpr int kW = kD * (kD + 1);  // Entries of W = [H h], column-major: (i, j) -> i + kD·j.
using WVector = Eigen::Matrix<double, kW, 1>;
using WMatrix = Eigen::Matrix<double, kW, kW>;

WVector Pack(const AffineTransform& t) {
  WVector w;
  for (int j = 0; j < kD; ++j) w.segment<kD>(kD * j) = t.matrix.col(j);
  w.segment<kD>(kD * kD) = t.bias;
  return w;
}

AffineTransform Unpack(const WVector& w) {
  AffineTransform t;
  for (int j = 0; j < kD; ++j) t.matrix.col(j) = w.segment<kD>(kD * j);
  t.bias = w.segment<kD>(kD * kD);
  return t;
}

std::vector<int> FreeEntries(TransformForm form) {
  std::vector<int> free;
  switch (form) {
    case TransformForm::kFull:
      for (int i = 0; i < kW; ++i) free.push_back(i);
      break;
    case TransformForm::kDiagonal:
      for (int i = 0; i < kD; ++i) free.push_back(i + kD * i);
      for (int i = 0; i < kD; ++i) free.push_back(kD * kD + i);
      break;
    case TransformForm::kBiasOnly:
      for (int i = 0; i < kD; ++i) free.push_back(kD * kD + i);
      break;
  }
  return free;
}

// log|det H|, or −inf when H is singular.
double LogAbsDet(const GaugeMatrix& h) {
  Eigen::PartialPivLU<GaugeMatrix> lu(h);
  const double log_det = lu.matrixLU().diagonal().array().abs().log().sum();
  return std::isfinite(log_det) ? log_det : -std::numeric_limits<double>::infinity();
}

// The auxiliary function in vector form: Q(w) = β·log|det H| − ½·wᵀAw + lᵀw.
// With the off-diagonal penalty folded into A: ½·τ·β·Σ_{i≠j} H_ij² is a quadratic in w.
struct Auxiliary {
  double beta = 0;
  WMatrix a = WMatrix::Zero();
  WVector l = WVector::Zero();

  double Value(const WVector& w) const {
    const double log_det = LogAbsDet(Unpack(w).matrix);
    return beta * log_det - 0.5 * w.dot(a * w) + l.dot(w);
  }
};

void AddOffDiagonalPenalty(double penalty, Auxiliary* aux) {
  if (penalty <= 0) return;
  for (int j = 0; j < kD; ++j) {
    for (int i = 0; i < kD; ++i) {
      if (i != j) aux->a(i + kD * j, i + kD * j) += penalty * aux->beta;
    }
  }
}

double OffDiagonalPenalty(double penalty, double frames, const GaugeMatrix& h) {
  if (penalty <= 0) return 0;
  return 0.5 * penalty * frames * (h.squaredNorm() - h.diagonal().squaredNorm());
}

Auxiliary BuildAuxiliary(const CmllrAccumulator& stats, const Gmm& gmm) {
  Auxiliary aux;
  aux.beta = stats.frames();
  Eigen::Matrix<double, kD, kD + 1> linear = Eigen::Matrix<double, kD, kD + 1>::Zero();
  for (int m = 0; m < gmm.size(); ++m) {
    const GaugeMatrix& p = gmm.precision(m);
    const auto& g = stats.g(m);
    // A += G_m ⊗ P_m: block (j, l) of size kD×kD is G_jl·P.
    for (int j = 0; j <= kD; ++j) {
      for (int l = 0; l <= kD; ++l) {
        aux.a.block<kD, kD>(kD * j, kD * l) += g(j, l) * p;
      }
    }
    linear += (p * gmm.component(m).mean) * stats.k(m).transpose();
  }
  for (int j = 0; j <= kD; ++j) aux.l.segment<kD>(kD * j) = linear.col(j);
  return aux;
}

}  // namespace

const char* TransformFormName(TransformForm form) {
  switch (form) {
    case TransformForm::kFull:
      return "full";
    case TransformForm::kDiagonal:
      return "diagonal";
    case TransformForm::kBiasOnly:
      return "bias";
  }
  return "unknown";
}

bool ParseTransformForm(std::string_view word, TransformForm* form) {
  for (TransformForm f :
       {TransformForm::kFull, TransformForm::kDiagonal, TransformForm::kBiasOnly}) {
    if (word == TransformFormName(f)) {
      *form = f;
      return true;
    }
  }
  return false;
}

const char* StartPointName(StartPoint start) {
  return start == StartPoint::kIdentity ? "identity" : "moment-matched";
}

bool CalibrationOptions::IsValid(std::string* why) const {
  if (min_frames < 1 || diagonal_min_frames < min_frames || full_min_frames < diagonal_min_frames) {
    *why = "need 1 <= min_frames <= diagonal_min_frames <= full_min_frames";
  } else if (!try_identity && !try_moment_matched) {
    *why = "at least one start (identity or moment-matched) must be tried";
  } else if (max_iterations < 1 || newton_iterations < 1) {
    *why = "max_iterations and newton_iterations must be positive";
  } else if (!(tolerance >= 0)) {
    *why = "tolerance must be non-negative";
  } else if (!(min_relative_spread >= 0)) {
    *why = "min_relative_spread must be non-negative";
  } else if (!(off_diagonal_penalty >= 0)) {
    *why = "off_diagonal_penalty must be non-negative";
  } else {
    return true;
  }
  return false;
}

CmllrAccumulator::CmllrAccumulator(int components)
    : g_(components, ExtendedMatrix::Zero()),
      k_(components, Extended::Zero()),
      gamma_(components, 0.0) {}

double CmllrAccumulator::Accumulate(const Gmm& gmm, const AffineTransform& transform,
                                    const GaugeVector& s) {
  FACECAST_CHECK(gmm.size() == components());
  const double ll = gmm.Posteriors(transform.Apply(s), gamma_.data());
  Extended xi;
  xi.head<kD>() = s;
  xi(kD) = 1.0;
  const ExtendedMatrix outer = xi * xi.transpose();
  for (int m = 0; m < components(); ++m) {
    const double g = gamma_[m];
    if (g < 1e-12) continue;
    g_[m] += g * outer;
    k_[m] += g * xi;
  }
  frames_ += 1;
  log_likelihood_ += ll;
  return ll;
}

void CmllrAccumulator::Merge(const CmllrAccumulator& other) {
  FACECAST_CHECK(other.components() == components());
  for (int m = 0; m < components(); ++m) {
    g_[m] += other.g_[m];
    k_[m] += other.k_[m];
  }
  frames_ += other.frames_;
  log_likelihood_ += other.log_likelihood_;
}

Result<CmllrUpdateResult> UpdateCmllr(const CmllrAccumulator& stats, const Gmm& gmm,
                                      TransformForm form, AffineTransform* transform,
                                      int newton_steps, double off_diagonal_penalty) {
  FACECAST_CHECK(stats.frames() > 0);
  Auxiliary aux = BuildAuxiliary(stats, gmm);
  AddOffDiagonalPenalty(off_diagonal_penalty, &aux);
  const std::vector<int> free = FreeEntries(form);
  const int p = static_cast<int>(free.size());
  WVector w = Pack(*transform);
  double q = aux.Value(w);
  if (!std::isfinite(q)) return Status::Error("calibration: the start transform is singular");
  const double q_start = q;
  CmllrUpdateResult result;
  Eigen::VectorXd grad(p);
  Eigen::MatrixXd neg_hess(p, p);
  for (int it = 0; it < newton_steps; ++it) {
    const GaugeMatrix h_inv = Unpack(w).matrix.inverse();
    WVector full_grad = aux.l - aux.a * w;
    for (int j = 0; j < kD; ++j) {
      full_grad.segment<kD>(kD * j) += aux.beta * h_inv.transpose().col(j);
    }
    for (int a = 0; a < p; ++a) {
      grad(a) = full_grad(free[a]);
      for (int b = 0; b < p; ++b) {
        double v = aux.a(free[a], free[b]);
        // −∂²(β·log|det H|)/∂H_ij∂H_kl = β·[H⁻¹]_jk·[H⁻¹]_li, for entries of H (not of h).
        if (free[a] < kD * kD && free[b] < kD * kD) {
          const int i = free[a] % kD, j = free[a] / kD;
          const int k = free[b] % kD, l = free[b] / kD;
          v += aux.beta * h_inv(j, k) * h_inv(l, i);
        }
        neg_hess(a, b) = v;
      }
    }
    Eigen::LDLT<Eigen::MatrixXd> ldlt(neg_hess);
    Eigen::VectorXd step = ldlt.solve(grad);
    if (ldlt.info() != Eigen::Success || !step.allFinite() || grad.dot(step) <= 0) {
      step = grad / (neg_hess.diagonal().cwiseAbs().maxCoeff() + 1e-12);  // A safe ascent step.
    }
    double alpha = 1.0;
    bool improved = false;
    for (int halving = 0; halving < 40; ++halving, alpha *= 0.5) {
      WVector candidate = w;
      for (int a = 0; a < p; ++a) candidate(free[a]) += alpha * step(a);
      const double q_new = aux.Value(candidate);
      if (std::isfinite(q_new) && q_new > q) {
        w = candidate;
        improved = q_new - q > 1e-12 * std::max(1.0, std::abs(q));
        q = q_new;
        break;
      }
    }
    ++result.newton_steps;
    if (!improved) break;
  }
  *transform = Unpack(w);
  result.auxiliary_change = q - q_start;
  return result;
}

double CalibrationObjective(const Gmm& gmm, std::span<const GaugeVector> signals,
                            const AffineTransform& transform, GaugeMatrix* gradient_matrix,
                            GaugeVector* gradient_bias) {
  const double n = static_cast<double>(signals.size());
  double total = n * LogAbsDet(transform.matrix);
  GaugeMatrix g_matrix = GaugeMatrix::Zero();
  GaugeVector g_bias = GaugeVector::Zero();
  std::vector<double> gamma(gmm.size());
  for (const GaugeVector& s : signals) {
    const GaugeVector mapped = transform.Apply(s);
    total += gmm.Posteriors(mapped, gamma.data());
    GaugeVector d = GaugeVector::Zero();  // ∂ log p / ∂ŝ
    for (int m = 0; m < gmm.size(); ++m) {
      d -= gamma[m] * (gmm.precision(m) * (mapped - gmm.component(m).mean));
    }
    g_matrix += d * s.transpose();
    g_bias += d;
  }
  if (gradient_matrix) *gradient_matrix = g_matrix + n * transform.matrix.inverse().transpose();
  if (gradient_bias) *gradient_bias = g_bias;
  return total;
}

AffineTransform MomentMatchedStart(const Gmm& gmm, std::span<const GaugeVector> signals,
                                   TransformForm form) {
  const GaugeVector target_mean = gmm.MixtureMean();
  const GaugeVector target_var = gmm.MixtureCovariance().diagonal();
  GaugeVector mean = GaugeVector::Zero();
  for (const auto& s : signals) mean += s;
  mean /= static_cast<double>(signals.size());
  GaugeVector var = GaugeVector::Zero();
  for (const auto& s : signals) var += (s - mean).cwiseAbs2();
  var /= static_cast<double>(signals.size());
  AffineTransform t;
  if (form != TransformForm::kBiasOnly) {
    t.matrix = (target_var.array() / var.array()).sqrt().matrix().asDiagonal();
  }
  t.bias = target_mean - t.matrix * mean;
  return t;
}

namespace {

Status ValidateSignals(const Gmm& gmm, std::span<const GaugeVector> signals,
                       const CalibrationOptions& options) {
  for (std::size_t i = 0; i < signals.size(); ++i) {
    for (int g = 0; g < kD; ++g) {
      if (!std::isfinite(signals[i](g))) {
        return Status::Error("calibration: frame " + std::to_string(i) + ", gauge s" +
                             std::to_string(g) + ": not a finite number");
      }
    }
  }
  GaugeVector mean = GaugeVector::Zero();
  for (const auto& s : signals) mean += s;
  mean /= static_cast<double>(signals.size());
  GaugeVector var = GaugeVector::Zero();
  for (const auto& s : signals) var += (s - mean).cwiseAbs2();
  var /= static_cast<double>(signals.size());
  const GaugeVector model_var = gmm.MixtureCovariance().diagonal();
  for (int g = 0; g < kD; ++g) {
    if (!(std::sqrt(var(g)) > options.min_relative_spread * std::sqrt(model_var(g)))) {
      return Status::Error("calibration: gauge s" + std::to_string(g) +
                           " is constant over the sequence (stuck or disconnected gauge?)");
    }
  }
  return Status::Ok();
}

// One EM run from `start`.
CalibrationResult RunEm(const Gmm& gmm, std::span<const GaugeVector> signals, TransformForm form,
                        const AffineTransform& start, const CalibrationOptions& options,
                        Status* error) {
  CalibrationResult run;
  run.transform = start;
  run.form = form;
  run.termination = Termination::kMaxIterations;
  const double n = static_cast<double>(signals.size());
  double previous = -std::numeric_limits<double>::infinity();
  for (int it = 0; it <= options.max_iterations; ++it) {
    CmllrAccumulator stats(gmm.size());
    for (const auto& s : signals) stats.Accumulate(gmm, run.transform, s);
    const double ll = (stats.log_likelihood() + n * LogAbsDet(run.transform.matrix.eval()) -
                       OffDiagonalPenalty(options.off_diagonal_penalty, n, run.transform.matrix)) /
                      n;
    run.history.push_back(ll);
    run.log_likelihood = ll;
    if (ll - previous < options.tolerance) {
      run.termination = Termination::kConverged;
      break;
    }
    previous = ll;
    if (it == options.max_iterations) break;
    run.iterations = it + 1;
    auto step = UpdateCmllr(stats, gmm, form, &run.transform, options.newton_iterations,
                            options.off_diagonal_penalty);
    if (!step.ok()) {
      *error = step.status();
      return run;
    }
  }
  return run;
}

}  // namespace

Result<CalibrationResult> Calibrate(const Gmm& gmm, std::span<const GaugeVector> signals,
                                    const CalibrationOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return Status::Error("calibration options: " + why);
  const auto frames = static_cast<int>(signals.size());
  if (frames < options.min_frames) {
    return Status::Error("calibration: the sequence is too short: " + std::to_string(frames) +
                         " frames, need at least " + std::to_string(options.min_frames));
  }
  TransformForm form = TransformForm::kBiasOnly;
  if (options.form) {
    form = *options.form;
    const int need = form == TransformForm::kFull       ? options.full_min_frames
                     : form == TransformForm::kDiagonal ? options.diagonal_min_frames
                                                        : options.min_frames;
    if (frames < need) {
      return Status::Error(std::string("calibration: the sequence is too short for a ") +
                           TransformFormName(form) + " transform: " + std::to_string(frames) +
                           " frames, need " + std::to_string(need));
    }
  } else if (frames >= options.full_min_frames) {
    form = TransformForm::kFull;
  } else if (frames >= options.diagonal_min_frames) {
    form = TransformForm::kDiagonal;
  }
  FACECAST_RETURN_IF_ERROR(ValidateSignals(gmm, signals, options));

  CalibrationResult best;
  best.log_likelihood = -std::numeric_limits<double>::infinity();
  std::vector<CalibrationStart> starts;
  for (StartPoint start : {StartPoint::kIdentity, StartPoint::kMomentMatched}) {
    if (start == StartPoint::kIdentity && !options.try_identity) continue;
    if (start == StartPoint::kMomentMatched && !options.try_moment_matched) continue;
    const AffineTransform init =
        start == StartPoint::kIdentity ? AffineTransform{} : MomentMatchedStart(gmm, signals, form);
    Status error;
    CalibrationResult run = RunEm(gmm, signals, form, init, options, &error);
    if (!error.ok()) return error;
    starts.push_back(
        {start, run.history.front(), run.log_likelihood, run.iterations, run.termination});
    FACECAST_LOG_DEBUG("calibration from %s: %d iterations, %.6f -> %.6f per frame",
                       StartPointName(start), run.iterations, run.history.front(),
                       run.log_likelihood);
    if (run.log_likelihood > best.log_likelihood) {
      run.start = start;
      best = std::move(run);
    }
  }
  best.starts = std::move(starts);
  best.form = form;
  best.form_automatic = !options.form.has_value();
  best.frames = signals.size();
  // At H = I the off-diagonal penalty is zero: this is the same objective, before calibration.
  best.uncalibrated_log_likelihood =
      CalibrationObjective(gmm, signals, AffineTransform{}, nullptr, nullptr) / frames;
  return best;
}

}  // namespace facecast::capture::strain
