#include "facecast/capture/strain/gmm.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "facecast/shared/log.h"
#include "rng.h"

namespace facecast::capture::strain {
namespace {

constexpr double kLog2Pi = 1.8378770664093454836;

double LogSumExp(const double* values, int n) {
  double top = -std::numeric_limits<double>::infinity();
  for (int i = 0; i < n; ++i) top = std::max(top, values[i]);
  if (!std::isfinite(top)) return top;
  double sum = 0;
  for (int i = 0; i < n; ++i) sum += std::exp(values[i] - top);
  return top + std::log(sum);
}

// Σ_m S_m(μ) = Σ γ (x−μ)(x−μ)ᵀ from the moments.
GaugeMatrix Scatter(double occupancy, const GaugeVector& first, const GaugeMatrix& second,
                    const GaugeVector& mean) {
  return second - mean * first.transpose() - first * mean.transpose() +
         occupancy * mean * mean.transpose();
}

// The EM auxiliary objective of one component's parameters under the statistics.
double ComponentAuxiliary(double occupancy, const GaugeVector& first, const GaugeMatrix& second,
                          const GmmComponent& c) {
  if (occupancy <= 0) return 0;
  Eigen::LLT<GaugeMatrix> llt(c.covariance);
  const double log_det = 2.0 * llt.matrixL().toDenseMatrix().diagonal().array().log().sum();
  const GaugeMatrix precision = llt.solve(GaugeMatrix::Identity());
  return occupancy * (std::log(c.weight) - 0.5 * (kGaugeCount * kLog2Pi + log_det)) -
         0.5 * (precision * Scatter(occupancy, first, second, c.mean)).trace();
}

// Clamps the eigenvalues of a symmetric matrix from below; returns how many were raised.
int FloorEigenvalues(double floor, GaugeMatrix* m) {
  Eigen::SelfAdjointEigenSolver<GaugeMatrix> eig(*m);
  GaugeVector values = eig.eigenvalues();
  int floored = 0;
  for (int i = 0; i < kGaugeCount; ++i) {
    if (values(i) < floor) {
      values(i) = floor;
      ++floored;
    }
  }
  *m = eig.eigenvectors() * values.asDiagonal() * eig.eigenvectors().transpose();
  *m = 0.5 * (*m + m->transpose());
  return floored;
}

}  // namespace

Result<Gmm> Gmm::Create(std::vector<GmmComponent> components) {
  if (components.empty()) return Status::Error("a mixture needs at least one component");
  double total = 0;
  Gmm gmm;
  gmm.cache_.resize(components.size());
  for (std::size_t m = 0; m < components.size(); ++m) {
    const GmmComponent& c = components[m];
    const std::string which = "component " + std::to_string(m);
    if (!(c.weight > 0) || !std::isfinite(c.weight)) {
      return Status::Error(which + ": weight must be positive, got " + std::to_string(c.weight));
    }
    if (!c.mean.allFinite() || !c.covariance.allFinite()) {
      return Status::Error(which + ": mean and covariance must be finite");
    }
    if (!c.covariance.isApprox(c.covariance.transpose(), 1e-9)) {
      return Status::Error(which + ": covariance is not symmetric");
    }
    Eigen::LLT<GaugeMatrix> llt(c.covariance);
    if (llt.info() != Eigen::Success) {
      return Status::Error(which + ": covariance is not positive definite");
    }
    Cache& cache = gmm.cache_[m];
    const GaugeMatrix l = llt.matrixL();
    cache.inverse_cholesky = l.triangularView<Eigen::Lower>().solve(GaugeMatrix::Identity());
    cache.precision = cache.inverse_cholesky.transpose() * cache.inverse_cholesky;
    const double log_det = 2.0 * l.diagonal().array().log().sum();
    cache.log_constant = std::log(c.weight) - 0.5 * (kGaugeCount * kLog2Pi + log_det);
    total += c.weight;
  }
  if (std::abs(total - 1.0) > 1e-9) {
    return Status::Error("mixture weights sum to " + std::to_string(total) + ", expected 1");
  }
  gmm.components_ = std::move(components);
  return gmm;
}

double Gmm::ComponentLogDensity(int m, const GaugeVector& x) const {
  const Cache& cache = cache_[m];
  const GaugeVector z =
      cache.inverse_cholesky.triangularView<Eigen::Lower>() * (x - components_[m].mean);
  return cache.log_constant - 0.5 * z.squaredNorm();
}

double Gmm::Posteriors(const GaugeVector& x, double* gamma) const {
  const int n = size();
  for (int m = 0; m < n; ++m) gamma[m] = ComponentLogDensity(m, x);
  const double total = LogSumExp(gamma, n);
  for (int m = 0; m < n; ++m) gamma[m] = std::exp(gamma[m] - total);
  return total;
}

double Gmm::LogLikelihood(const GaugeVector& x) const {
  constexpr int kMaxOnStack = 64;
  double terms[kMaxOnStack];
  const int n = size();
  FACECAST_CHECK(n <= kMaxOnStack);
  for (int m = 0; m < n; ++m) terms[m] = ComponentLogDensity(m, x);
  return LogSumExp(terms, n);
}

GaugeVector Gmm::MixtureMean() const {
  GaugeVector mean = GaugeVector::Zero();
  for (const auto& c : components_) mean += c.weight * c.mean;
  return mean;
}

GaugeMatrix Gmm::MixtureCovariance() const {
  const GaugeVector mean = MixtureMean();
  GaugeMatrix cov = GaugeMatrix::Zero();
  for (const auto& c : components_) {
    cov += c.weight * (c.covariance + (c.mean - mean) * (c.mean - mean).transpose());
  }
  return cov;
}

GmmAccumulator::GmmAccumulator(int components)
    : occupancy_(components, 0.0),
      first_(components, GaugeVector::Zero()),
      second_(components, GaugeMatrix::Zero()),
      gamma_(components, 0.0) {}

double GmmAccumulator::Accumulate(const Gmm& gmm, const GaugeVector& x, double frame_weight) {
  FACECAST_CHECK(gmm.size() == components());
  const double ll = gmm.Posteriors(x, gamma_.data());
  const GaugeMatrix xx = x * x.transpose();
  for (int m = 0; m < components(); ++m) {
    const double g = gamma_[m] * frame_weight;
    if (g == 0) continue;
    occupancy_[m] += g;
    first_[m] += g * x;
    second_[m] += g * xx;
  }
  frames_ += frame_weight;
  log_likelihood_ += frame_weight * ll;
  return ll;
}

void GmmAccumulator::Merge(const GmmAccumulator& other) {
  FACECAST_CHECK(other.components() == components());
  for (int m = 0; m < components(); ++m) {
    occupancy_[m] += other.occupancy_[m];
    first_[m] += other.first_[m];
    second_[m] += other.second_[m];
  }
  frames_ += other.frames_;
  log_likelihood_ += other.log_likelihood_;
}

Result<GmmUpdateResult> UpdateGmm(const GmmAccumulator& stats, const GmmUpdateOptions& options,
                                  Gmm* gmm) {
  FACECAST_CHECK(gmm->size() == stats.components());
  FACECAST_CHECK(stats.frames() > 0);
  GmmUpdateResult result;
  std::vector<GmmComponent> next = gmm->components();
  double total_occupancy = 0;
  for (int m = 0; m < stats.components(); ++m) total_occupancy += stats.occupancy(m);
  double old_aux = 0;
  double new_aux = 0;
  for (int m = 0; m < stats.components(); ++m) {
    const double occ = stats.occupancy(m);
    old_aux += ComponentAuxiliary(occ, stats.first(m), stats.second(m), gmm->component(m));
    if (occ < options.min_occupancy) {
      ++result.kept_components;
      continue;
    }
    GmmComponent& c = next[m];
    c.mean = stats.first(m) / occ;
    c.covariance = Scatter(occ, stats.first(m), stats.second(m), c.mean) / occ;
    c.covariance = 0.5 * (c.covariance + c.covariance.transpose());
    result.floored_eigenvalues += FloorEigenvalues(options.variance_floor, &c.covariance);
  }
  // Weights: the occupancy share of the updated components, with the kept ones' mass unchanged, so
  // the weight update stays a maximiser of its part of the auxiliary objective.
  double kept_weight = 0;
  double updated_occupancy = 0;
  for (int m = 0; m < stats.components(); ++m) {
    if (stats.occupancy(m) < options.min_occupancy) {
      kept_weight += next[m].weight;
    } else {
      updated_occupancy += stats.occupancy(m);
    }
  }
  for (int m = 0; m < stats.components(); ++m) {
    if (stats.occupancy(m) >= options.min_occupancy) {
      next[m].weight = (1.0 - kept_weight) * stats.occupancy(m) / updated_occupancy;
    }
  }
  for (int m = 0; m < stats.components(); ++m) {
    new_aux += ComponentAuxiliary(stats.occupancy(m), stats.first(m), stats.second(m), next[m]);
  }
  auto updated = Gmm::Create(std::move(next));
  if (!updated.ok()) return Status::Error("GMM update failed: " + updated.message());
  *gmm = std::move(updated).value();
  result.auxiliary_change = new_aux - old_aux;
  (void)total_occupancy;
  return result;
}

bool GmmFitOptions::IsValid(std::string* why) const {
  if (components < 1 || components > 64) {
    *why = "components must be in [1, 64]";
  } else if (max_iterations < 1) {
    *why = "max_iterations must be positive";
  } else if (!(tolerance >= 0)) {
    *why = "tolerance must be non-negative";
  } else if (restarts < 1) {
    *why = "restarts must be at least 1";
  } else if (kmeans_iterations < 0) {
    *why = "kmeans_iterations must be non-negative";
  } else if (!(relative_variance_floor > 0)) {
    *why = "relative_variance_floor must be positive";
  } else {
    return true;
  }
  return false;
}

namespace {

// k-means++ seeding and a few Lloyd steps; the clusters' weights, means and floored covariances.
std::vector<GmmComponent> KMeansPlusPlus(std::span<const GaugeVector> data, int k, int lloyd,
                                         double floor, const GaugeMatrix& data_cov, Rng* rng) {
  const std::size_t n = data.size();
  std::vector<GaugeVector> centres;
  centres.push_back(data[rng->Index(static_cast<int>(n))]);
  std::vector<double> d2(n, std::numeric_limits<double>::infinity());
  while (static_cast<int>(centres.size()) < k) {
    double total = 0;
    for (std::size_t i = 0; i < n; ++i) {
      d2[i] = std::min(d2[i], (data[i] - centres.back()).squaredNorm());
      total += d2[i];
    }
    std::size_t pick = 0;
    if (total > 0) {
      double target = rng->Uniform() * total;
      for (pick = 0; pick + 1 < n; ++pick) {
        target -= d2[pick];
        if (target < 0) break;
      }
    } else {
      pick = static_cast<std::size_t>(rng->Index(static_cast<int>(n)));
    }
    centres.push_back(data[pick]);
  }
  std::vector<int> label(n, 0);
  for (int it = 0; it <= lloyd; ++it) {
    for (std::size_t i = 0; i < n; ++i) {
      double best = std::numeric_limits<double>::infinity();
      for (int c = 0; c < k; ++c) {
        const double d = (data[i] - centres[c]).squaredNorm();
        if (d < best) {
          best = d;
          label[i] = c;
        }
      }
    }
    if (it == lloyd) break;
    std::vector<GaugeVector> sums(k, GaugeVector::Zero());
    std::vector<int> counts(k, 0);
    for (std::size_t i = 0; i < n; ++i) {
      sums[label[i]] += data[i];
      ++counts[label[i]];
    }
    for (int c = 0; c < k; ++c) {
      if (counts[c] > 0) centres[c] = sums[c] / counts[c];
    }
  }
  std::vector<GmmComponent> components(k);
  std::vector<int> counts(k, 0);
  std::vector<GaugeMatrix> scatter(k, GaugeMatrix::Zero());
  for (std::size_t i = 0; i < n; ++i) {
    ++counts[label[i]];
    const GaugeVector d = data[i] - centres[label[i]];
    scatter[label[i]] += d * d.transpose();
  }
  for (int c = 0; c < k; ++c) {
    GmmComponent& comp = components[c];
    // An empty cluster still gets a little weight so every component can take part in EM.
    comp.weight = (counts[c] + 1.0) / (static_cast<double>(n) + k);
    comp.mean = centres[c];
    comp.covariance = counts[c] > kGaugeCount ? GaugeMatrix(scatter[c] / counts[c])
                                              : GaugeMatrix(data_cov / (k * 1.0));
    FloorEigenvalues(floor, &comp.covariance);
  }
  return components;
}

}  // namespace

Result<GmmFitResult> FitGmm(std::span<const GaugeVector> data, const GmmFitOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return Status::Error("GMM options: " + why);
  const std::size_t min_frames = static_cast<std::size_t>(options.components) * (kGaugeCount + 1);
  if (data.size() < min_frames) {
    return Status::Error("too few frames for a " + std::to_string(options.components) +
                         "-component mixture: " + std::to_string(data.size()) + ", need " +
                         std::to_string(min_frames));
  }
  GaugeVector mean = GaugeVector::Zero();
  for (std::size_t i = 0; i < data.size(); ++i) {
    if (!data[i].allFinite()) {
      return Status::Error("frame " + std::to_string(i) + " has a non-finite value");
    }
    mean += data[i];
  }
  mean /= static_cast<double>(data.size());
  GaugeMatrix cov = GaugeMatrix::Zero();
  for (const auto& x : data) cov += (x - mean) * (x - mean).transpose();
  cov /= static_cast<double>(data.size());
  const double floor = options.relative_variance_floor * cov.trace() / kGaugeCount;
  if (!(floor > 0)) return Status::Error("the data are constant: no mixture can be fitted");

  GmmUpdateOptions update;
  update.variance_floor = floor;
  Rng rng(options.seed);
  GmmFitResult best;
  best.log_likelihood = -std::numeric_limits<double>::infinity();
  for (int restart = 0; restart < options.restarts; ++restart) {
    auto init = Gmm::Create(
        KMeansPlusPlus(data, options.components, options.kmeans_iterations, floor, cov, &rng));
    if (!init.ok()) return init.status();
    Gmm gmm = std::move(init).value();
    GmmFitResult run;
    run.termination = Termination::kMaxIterations;
    double previous = -std::numeric_limits<double>::infinity();
    for (int it = 0; it < options.max_iterations; ++it) {
      GmmAccumulator stats(gmm.size());
      for (const auto& x : data) stats.Accumulate(gmm, x);
      const double ll = stats.log_likelihood() / stats.frames();
      run.history.push_back(ll);
      run.iterations = it + 1;
      if (ll - previous < options.tolerance) {
        run.termination = Termination::kConverged;
        break;
      }
      previous = ll;
      auto step = UpdateGmm(stats, update, &gmm);
      if (!step.ok()) return step.status();
    }
    // The parameters after the last update were not scored; score them so the reported likelihood
    // belongs to the returned mixture.
    double final_ll = 0;
    for (const auto& x : data) final_ll += gmm.LogLikelihood(x);
    run.log_likelihood = final_ll / static_cast<double>(data.size());
    if (run.termination == Termination::kMaxIterations) run.history.push_back(run.log_likelihood);
    FACECAST_LOG_DEBUG("GMM restart %d: %d iterations, log-likelihood %.6f per frame", restart,
                       run.iterations, run.log_likelihood);
    best.restart_log_likelihoods.push_back(run.log_likelihood);
    if (run.log_likelihood > best.log_likelihood) {
      run.restart_log_likelihoods = best.restart_log_likelihoods;
      run.best_restart = restart;
      run.gmm = std::move(gmm);
      best = std::move(run);
    }
  }
  return best;
}

}  // namespace facecast::capture::strain
