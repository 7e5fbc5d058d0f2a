// The offline baseline of the evaluation: exact Gaussian-process regression from the 28 inputs to
// the 28 channels, on a subsample of the training frames (exact GP costs O(n³)).
//
// Kernel k(u, u') = σ²·exp(−‖u − u'‖² / (2ℓ²)), independent outputs sharing the kernel, each
// centred on its training mean; noise variance σn². Fit factorises K + σn²·I by Cholesky once and
// keeps α = (K + σn²I)⁻¹·(Y − ȳ); Predict is k(u, U)·α + ȳ. ℓ and σn² are chosen from a small grid
// by the log marginal likelihood (summed over outputs), ℓ's grid scaled by the median pairwise
// distance.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <span>
#include <vector>

#include "facecast/capture/strain/types.h"
#include "facecast/shared/status.h"

namespace facecast::capture::strain {

struct GpOptions {
  int max_points = 1000;  // Subsample size (evenly spaced in time).
  std::vector<double> length_scale_factors = {0.5, 1.0, 2.0};  // × median distance.
  std::vector<double> noise_variances = {1e-3, 1e-2};
  bool IsValid(std::string* why) const;
};

class GaussianProcess {
 public:
  static Result<GaussianProcess> Fit(std::span<const InputVector> inputs,
                                     std::span<const FaceVector> targets, const GpOptions& options);
  FaceVector Predict(const InputVector& u) const;

  double length_scale() const { return length_scale_; }
  double noise_variance() const { return noise_variance_; }
  double log_marginal_likelihood() const { return log_marginal_likelihood_; }
  int points() const { return static_cast<int>(points_.rows()); }

 private:
  Eigen::MatrixXd points_;  // n × 28
  Eigen::MatrixXd alpha_;   // n × 28
  FaceVector mean_ = FaceVector::Zero();
  double signal_variance_ = 1;
  double length_scale_ = 1;
  double noise_variance_ = 1e-2;
  double log_marginal_likelihood_ = 0;
};

}  // namespace facecast::capture::strain
