#include "facecast/capture/strain/gaussian_process.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace facecast::capture::strain {

bool GpOptions::IsValid(std::string* why) const {
  if (max_points < 10) {
    *why = "max_points must be at least 10";
    return false;
  }
  if (length_scale_factors.empty() || noise_variances.empty()) {
    *why = "the hyperparameter grids must not be empty";
    return false;
  }
  for (double v : length_scale_factors) {
    if (!(v > 0)) {
      *why = "length-scale factors must be positive";
      return false;
    }
  }
  for (double v : noise_variances) {
    if (!(v > 0)) {
      *why = "noise variances must be positive";
      return false;
    }
  }
  return true;
}

Result<GaussianProcess> GaussianProcess::Fit(std::span<const InputVector> inputs,
                                             std::span<const FaceVector> targets,
                                             const GpOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return Status::Error("GP options: " + why);
  if (inputs.size() != targets.size() || inputs.size() < 10) {
    return Status::Error("GP: need at least 10 frames with as many targets as inputs");
  }
  const std::size_t n = std::min<std::size_t>(inputs.size(), options.max_points);
  GaussianProcess gp;
  gp.points_.resize(static_cast<Eigen::Index>(n), kInputCount);
  Eigen::MatrixXd y(static_cast<Eigen::Index>(n), kChannelCount);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t j = i * inputs.size() / n;  // Evenly spaced in time.
    gp.points_.row(i) = inputs[j].transpose();
    y.row(i) = targets[j].transpose();
  }
  gp.mean_ = y.colwise().mean().transpose();
  y.rowwise() -= gp.mean_.transpose();
  gp.signal_variance_ = std::max(1e-6, y.array().square().mean());

  // Squared distances once; kernels for every length scale from them.
  const Eigen::VectorXd norms = gp.points_.rowwise().squaredNorm();
  Eigen::MatrixXd d2 = (-2.0 * gp.points_ * gp.points_.transpose()).eval();
  d2.colwise() += norms;
  d2.rowwise() += norms.transpose();
  d2 = d2.cwiseMax(0.0);
  std::vector<double> distances;
  for (Eigen::Index i = 0; i < d2.rows(); i += 7) {
    for (Eigen::Index j = i + 1; j < d2.cols(); j += 5) distances.push_back(std::sqrt(d2(i, j)));
  }
  std::nth_element(distances.begin(), distances.begin() + distances.size() / 2, distances.end());
  const double median = std::max(1e-6, distances[distances.size() / 2]);

  double best = -std::numeric_limits<double>::infinity();
  Eigen::MatrixXd k(d2.rows(), d2.cols());
  for (double factor : options.length_scale_factors) {
    const double ell = factor * median;
    for (double noise : options.noise_variances) {
      k = (gp.signal_variance_ * (-d2 / (2 * ell * ell)).array().exp()).matrix();
      k.diagonal().array() += noise;
      Eigen::LLT<Eigen::MatrixXd> llt(k);
      if (llt.info() != Eigen::Success) continue;
      Eigen::MatrixXd alpha = llt.solve(y);
      const double log_det = 2.0 * llt.matrixLLT().diagonal().array().log().sum();
      const double lml = -0.5 * (y.array() * alpha.array()).sum() - 0.5 * kChannelCount * log_det -
                         0.5 * kChannelCount * static_cast<double>(n) * std::log(2 * M_PI);
      if (lml > best) {
        best = lml;
        gp.alpha_ = std::move(alpha);
        gp.length_scale_ = ell;
        gp.noise_variance_ = noise;
      }
    }
  }
  if (!std::isfinite(best)) return Status::Error("GP: no hyperparameters gave a valid kernel");
  gp.log_marginal_likelihood_ = best;
  return gp;
}

FaceVector GaussianProcess::Predict(const InputVector& u) const {
  const Eigen::VectorXd d2 = (points_.rowwise() - u.transpose()).rowwise().squaredNorm();
  const Eigen::VectorXd kstar =
      signal_variance_ * (-d2 / (2 * length_scale_ * length_scale_)).array().exp();
  return (alpha_.transpose() * kstar) + mean_;
}

}  // namespace facecast::capture::strain
