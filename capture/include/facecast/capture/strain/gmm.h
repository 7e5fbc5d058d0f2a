// A full-covariance Gaussian mixture over the eight gauge signals, fitted by EM.
//
// EM is split the way Kaldi splits it: GmmAccumulator gathers the sufficient statistics of one pass
// (mergeable across threads or files), UpdateGmm turns them into new parameters and reports the
// change of the EM auxiliary objective, which is never negative; so the data log-likelihood never
// decreases. The covariance floor is part of the M-step (eigenvalues clamped from below: the exact
// maximiser under the constraint Σ ⪰ floor·I), so it does not break that guarantee.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "facecast/capture/strain/types.h"
#include "facecast/shared/status.h"

namespace facecast::capture::strain {

struct GmmComponent {
  double weight = 0;
  GaugeVector mean = GaugeVector::Zero();
  GaugeMatrix covariance = GaugeMatrix::Identity();
};

class Gmm {
 public:
  Gmm() = default;
  // Weights must be positive and sum to 1 (±1e-9), covariances symmetric positive definite;
  // otherwise an error (a model file can be corrupt).
  static Result<Gmm> Create(std::vector<GmmComponent> components);

  int size() const { return static_cast<int>(components_.size()); }
  const std::vector<GmmComponent>& components() const { return components_; }
  const GmmComponent& component(int m) const { return components_[m]; }
  const GaugeMatrix& precision(int m) const { return cache_[m].precision; }

  // log Σ_m w_m N(x; μ_m, Σ_m). Allocation-free.
  double LogLikelihood(const GaugeVector& x) const;
  // The same, and the posteriors γ_m (size() entries). Allocation-free.
  double Posteriors(const GaugeVector& x, double* gamma) const;
  // log w_m + log N(x; μ_m, Σ_m).
  double ComponentLogDensity(int m, const GaugeVector& x) const;
  // Mean and covariance of the whole mixture.
  GaugeVector MixtureMean() const;
  GaugeMatrix MixtureCovariance() const;

 private:
  struct Cache {
    GaugeMatrix precision;
    GaugeMatrix inverse_cholesky;  // L⁻¹ with Σ = L·Lᵀ.
    double log_constant = 0;       // log w − ½(d·log 2π + log|Σ|).
  };
  std::vector<GmmComponent> components_;
  std::vector<Cache> cache_;
};

// Sufficient statistics of one EM pass: occupancies, first and second moments, and the data
// log-likelihood under the parameters that produced the posteriors.
class GmmAccumulator {
 public:
  explicit GmmAccumulator(int components);
  // Adds x with weight `frame_weight`; returns its log-likelihood.
  double Accumulate(const Gmm& gmm, const GaugeVector& x, double frame_weight = 1.0);
  void Merge(const GmmAccumulator& other);

  int components() const { return static_cast<int>(occupancy_.size()); }
  double frames() const { return frames_; }
  double log_likelihood() const { return log_likelihood_; }
  double occupancy(int m) const { return occupancy_[m]; }
  const GaugeVector& first(int m) const { return first_[m]; }
  const GaugeMatrix& second(int m) const { return second_[m]; }

 private:
  std::vector<double> occupancy_;
  std::vector<GaugeVector> first_;
  std::vector<GaugeMatrix> second_;
  std::vector<double> gamma_;
  double frames_ = 0;
  double log_likelihood_ = 0;
};

struct GmmUpdateOptions {
  double variance_floor = 1e-3;  // Absolute eigenvalue floor for every covariance.
  double min_occupancy = 1e-6;   // A component with less occupancy keeps its old parameters.
};

struct GmmUpdateResult {
  double auxiliary_change = 0;  // Q(new) − Q(old), total over frames; ≥ 0 up to rounding.
  int floored_eigenvalues = 0;
  int kept_components = 0;  // Components left unchanged for want of occupancy.
};

// The M-step. `gmm` holds the parameters the accumulator's posteriors came from.
Result<GmmUpdateResult> UpdateGmm(const GmmAccumulator& stats, const GmmUpdateOptions& options,
                                  Gmm* gmm);

struct GmmFitOptions {
  int components = 8;
  int max_iterations = 200;
  double tolerance = 1e-6;     // Stop when the per-frame log-likelihood gains less.
  int restarts = 4;            // k-means++ initialisations; the best final likelihood wins.
  int kmeans_iterations = 10;  // Lloyd steps after k-means++ seeding.
  // Eigenvalue floor relative to the mean variance of the data (trace(Σ_data)/d).
  double relative_variance_floor = 1e-3;
  std::uint64_t seed = 1;

  bool IsValid(std::string* why) const;
};

struct GmmFitResult {
  Gmm gmm;
  double log_likelihood = 0;    // Per frame, final.
  std::vector<double> history;  // Per-frame log-likelihood of each EM iteration (best restart).
  std::vector<double> restart_log_likelihoods;
  int best_restart = 0;
  int iterations = 0;
  Termination termination = Termination::kMaxIterations;
};

// Fits a mixture to `data`. Errors: invalid options, fewer than components·(d+1) frames, a
// non-finite value.
Result<GmmFitResult> FitGmm(std::span<const GaugeVector> data, const GmmFitOptions& options);

}  // namespace facecast::capture::strain
