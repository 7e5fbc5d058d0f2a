#include "facecast/capture/strain/linear_map.h"

#include <Eigen/QR>
#include <cmath>
#include <limits>
#include <string>

namespace facecast::capture::strain {
namespace {

std::vector<int> ActiveInputs(const LinearFitOptions& options) {
  std::vector<int> active;
  for (int i = 0; i < kInputCount; ++i) {
    const bool strain = i < kGaugeCount;
    if ((strain && options.use_strain) || (!strain && options.use_lower)) active.push_back(i);
  }
  return active;
}

// Solves on rows [begin, end) excluded (a CV fold) or none excluded (begin == end).
LinearFitResult Solve(std::span<const InputVector> inputs, std::span<const FaceVector> targets,
                      const std::vector<int>& active, double ridge, std::size_t skip_begin,
                      std::size_t skip_end) {
  const std::size_t n = inputs.size() - (skip_end - skip_begin);
  const int p = static_cast<int>(active.size()) + 1;  // + intercept
  const bool ridged = ridge > 0;
  Eigen::MatrixXd design(static_cast<Eigen::Index>(n) + (ridged ? p - 1 : 0), p);
  Eigen::MatrixXd rhs(design.rows(), kChannelCount);
  design.setZero();
  rhs.setZero();
  Eigen::Index row = 0;
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    if (i >= skip_begin && i < skip_end) continue;
    for (int j = 0; j + 1 < p; ++j) design(row, j) = inputs[i](active[j]);
    design(row, p - 1) = 1.0;
    rhs.row(row) = targets[i].transpose();
    ++row;
  }
  if (ridged) {
    const double w = std::sqrt(ridge * static_cast<double>(n));
    for (int j = 0; j + 1 < p; ++j) design(row + j, j) = w;
  }
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(design);
  const Eigen::MatrixXd theta = qr.solve(rhs);  // p × 28
  LinearFitResult result;
  result.rank = static_cast<int>(qr.rank());
  result.ridge = ridge;
  for (int j = 0; j + 1 < p; ++j) result.t.col(active[j]) = theta.row(j).transpose();
  result.c = theta.row(p - 1).transpose();
  return result;
}

double MeanSquaredError(const LinearFitResult& fit, std::span<const InputVector> inputs,
                        std::span<const FaceVector> targets, std::size_t begin, std::size_t end) {
  double sum = 0;
  for (std::size_t i = begin; i < end; ++i) {
    sum += (fit.t * inputs[i] + fit.c - targets[i]).squaredNorm();
  }
  return sum / (static_cast<double>(end - begin) * kChannelCount);
}

}  // namespace

bool LinearFitOptions::IsValid(std::string* why) const {
  if (!(ridge >= 0) || !std::isfinite(ridge)) {
    *why = "ridge must be a non-negative number";
    return false;
  }
  for (double r : ridge_candidates) {
    if (!(r >= 0) || !std::isfinite(r)) {
      *why = "ridge candidates must be non-negative numbers";
      return false;
    }
  }
  if (!ridge_candidates.empty() && folds < 2) {
    *why = "cross-validation needs at least 2 folds";
    return false;
  }
  if (!use_strain && !use_lower) {
    *why = "at least one of strain and lower-face inputs must be used";
    return false;
  }
  return true;
}

Result<LinearFitResult> FitLinearMap(std::span<const InputVector> inputs,
                                     std::span<const FaceVector> targets,
                                     const LinearFitOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return Status::Error("linear fit options: " + why);
  if (inputs.size() != targets.size()) {
    return Status::Error("linear fit: " + std::to_string(inputs.size()) + " inputs but " +
                         std::to_string(targets.size()) + " targets");
  }
  const std::vector<int> active = ActiveInputs(options);
  const std::size_t unknowns = active.size() + 1;
  const std::size_t folds = options.ridge_candidates.empty() ? 1 : options.folds;
  if (inputs.size() < unknowns * folds + folds) {
    return Status::Error("linear fit: " + std::to_string(inputs.size()) +
                         " frames are too few for " + std::to_string(unknowns) + " unknowns" +
                         (folds > 1 ? " per cross-validation fold" : ""));
  }
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    if (!inputs[i].allFinite() || !targets[i].allFinite()) {
      return Status::Error("linear fit: frame " + std::to_string(i) + " has a non-finite value");
    }
  }
  double ridge = options.ridge;
  std::vector<double> cv_mse;
  if (!options.ridge_candidates.empty()) {
    double best = std::numeric_limits<double>::infinity();
    for (double candidate : options.ridge_candidates) {
      double total = 0;
      for (std::size_t f = 0; f < folds; ++f) {
        const std::size_t begin = inputs.size() * f / folds;
        const std::size_t end = inputs.size() * (f + 1) / folds;
        LinearFitResult fit = Solve(inputs, targets, active, candidate, begin, end);
        total += MeanSquaredError(fit, inputs, targets, begin, end) * (end - begin);
      }
      const double mse = total / static_cast<double>(inputs.size());
      cv_mse.push_back(mse);
      if (mse < best) {
        best = mse;
        ridge = candidate;
      }
    }
  }
  LinearFitResult result = Solve(inputs, targets, active, ridge, 0, 0);
  result.cv_mse = std::move(cv_mse);
  result.train_rmse = std::sqrt(MeanSquaredError(result, inputs, targets, 0, inputs.size()));
  return result;
}

}  // namespace facecast::capture::strain
