#include "facecast/capture/face/correctives.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <utility>

namespace facecast::capture::face {

bool CorrectivesOptions::IsValid(std::string* why) const {
  if (basis_size < 0 || basis_size > 400) {
    *why = "corrective basis_size must be in [0, 400]";
    return false;
  }
  if (!(memory_frames >= 1.0 && memory_frames < 1e9) ||
      !(prior_frames > 0.0 && prior_frames < 1e9)) {
    *why = "corrective memory_frames must be >= 1 and prior_frames > 0";
    return false;
  }
  if (!(min_confidence >= 0.0 && min_confidence <= 1.0) || update_frames < 1 ||
      update_frames > 100000 || !(gain > 0.0 && gain <= 1.0)) {
    *why = "corrective min_confidence in [0, 1], update_frames >= 1, gain in (0, 1]";
    return false;
  }
  return true;
}

Result<Eigen::MatrixXd> LowLaplacianModes(int vertex_count,
                                          const std::vector<std::uint32_t>& indices,
                                          const std::vector<int>& region, int k,
                                          Eigen::VectorXd* eigenvalues) {
  std::vector<int> local(vertex_count, -1);
  int n = 0;
  for (int v : region) {
    if (v < 0 || v >= vertex_count) return Status::Error("region vertex out of range");
    if (local[v] < 0) local[v] = n++;
  }
  if (n == 0 || k < 1) return Status::Error("LowLaplacianModes: an empty region or k < 1");
  k = std::min(k, n);
  std::vector<std::pair<int, int>> edges;
  for (std::size_t t = 0; t + 2 < indices.size(); t += 3) {
    for (int e = 0; e < 3; ++e) {
      const int a = local[indices[t + e]], b = local[indices[t + (e + 1) % 3]];
      if (a < 0 || b < 0 || a == b) continue;
      edges.emplace_back(std::min(a, b), std::max(a, b));
    }
  }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  std::vector<Eigen::Triplet<double>> triplets;
  std::vector<double> degree(n, 0.0);
  for (const auto& [a, b] : edges) {
    triplets.emplace_back(a, b, -1.0);
    triplets.emplace_back(b, a, -1.0);
    degree[a] += 1.0;
    degree[b] += 1.0;
  }
  // The shift keeps L + sigma I definite (L's constant fields have eigenvalue 0) and is far below
  // the modes wanted, so shift-invert converges at their own ratios.
  constexpr double kShift = 1e-6;
  for (int v = 0; v < n; ++v) triplets.emplace_back(v, v, degree[v] + kShift);
  Eigen::SparseMatrix<double> l(n, n);
  l.setFromTriplets(triplets.begin(), triplets.end());
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(l);
  if (solver.info() != Eigen::Success)
    return Status::Error("LowLaplacianModes: factorisation failed");

  // Subspace iteration on (L + sigma I)^-1 with a guard block of extra vectors, then Rayleigh-Ritz.
  const int p = std::min(n, k + std::max(8, k / 2));
  Eigen::MatrixXd x(n, p);
  std::mt19937_64 rng(12345);
  std::normal_distribution<double> normal;
  for (int j = 0; j < p; ++j)
    for (int v = 0; v < n; ++v) x(v, j) = normal(rng);
  auto orthonormalise = [&](Eigen::MatrixXd* m) {
    Eigen::HouseholderQR<Eigen::MatrixXd> qr(*m);
    *m = qr.householderQ() * Eigen::MatrixXd::Identity(n, p);
  };
  orthonormalise(&x);
  for (int it = 0; it < 60; ++it) {
    x = solver.solve(x);
    orthonormalise(&x);
  }
  const Eigen::MatrixXd t = x.transpose() * (l * x);
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(0.5 * (t + t.transpose()));
  const Eigen::MatrixXd ritz = x * eig.eigenvectors();
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(vertex_count, k);
  for (int v = 0; v < vertex_count; ++v)
    if (local[v] >= 0) out.row(v) = ritz.row(local[v]).head(k);
  if (eigenvalues != nullptr) *eigenvalues = eig.eigenvalues().head(k).array() - kShift;
  return out;
}

Status OnlineCorrectives::Reset(const Eigen::MatrixXf& basis, const Eigen::MatrixXf& keep_apart,
                                const CorrectivesOptions& options) {
  fields_ = 0;
  frames_ = 0;
  options_ = options;
  std::string why;
  if (!options.IsValid(&why)) return Status::Error(why);
  const int n = static_cast<int>(basis.rows());
  if (n == 0 || basis.cols() == 0) return Status::Error("correctives: no samples or no basis");
  if (keep_apart.rows() != n)
    return Status::Error("correctives: the basis and the fields kept apart differ in samples");
  // Orthonormal fields spanning keep_apart (mean over samples), by modified Gram-Schmidt twice;
  // fields that are (nearly) combinations of earlier ones are dropped.
  std::vector<Eigen::VectorXd> q;
  auto project_off = [&](Eigen::VectorXd* f) {
    for (int pass = 0; pass < 2; ++pass)
      for (const Eigen::VectorXd& e : q) *f -= e.dot(*f) * e;
  };
  for (int j = 0; j < keep_apart.cols(); ++j) {
    Eigen::VectorXd f = keep_apart.col(j).cast<double>();
    const double before = f.norm();
    project_off(&f);
    if (before > 0.0 && f.norm() > 1e-6 * before) q.push_back(f / f.norm());
  }
  std::vector<Eigen::VectorXd> kept;
  for (int j = 0; j < basis.cols(); ++j) {
    Eigen::VectorXd f = basis.col(j).cast<double>();
    const double before = f.norm();
    project_off(&f);
    for (int pass = 0; pass < 2; ++pass)
      for (const Eigen::VectorXd& e : kept) f -= e.dot(f) * e;
    if (!(before > 0.0) || f.norm() < 0.05 * before) continue;
    f /= f.norm();
    kept.push_back(f);
  }
  if (kept.empty())
    return Status::Error("correctives: nothing of the basis is left apart from the expressions");
  fields_ = static_cast<int>(kept.size());
  samples_ = n;
  basis_.resize(n, fields_);
  // Unit mean square over the samples: a coefficient is its field's RMS.
  const double scale = std::sqrt(static_cast<double>(n));
  for (int k = 0; k < fields_; ++k) basis_.col(k) = (kept[k] * scale).cast<float>();
  z_.setZero();
  g_ = Eigen::MatrixXd::Zero(kCorrectiveColumns, fields_);
  applied_ = Eigen::MatrixXd::Zero(fields_, kCorrectiveColumns);
  mz_ = Eigen::VectorXd::Zero(fields_);
  proj_ = Eigen::VectorXd::Zero(fields_);
  return Status::Ok();
}

void OnlineCorrectives::Observe(const float* residual, const float* weight, const CorrectiveZ& z) {
  if (fields_ == 0) return;
  // Explicit loops over preallocated buffers: no Eigen temporaries, nothing allocated.
  for (int k = 0; k < fields_; ++k) {
    double s = 0.0;
    for (int j = 0; j < kCorrectiveColumns; ++j) s += applied_(k, j) * z[j];
    mz_[k] = s;
    proj_[k] = 0.0;
  }
  for (int i = 0; i < samples_; ++i) {
    const float* phi = basis_.data() + static_cast<std::size_t>(i) * fields_;
    double s = 0.0;
    for (int k = 0; k < fields_; ++k) s += phi[k] * mz_[k];
    // The correction that cancels the residual: s - r where the sample saw depth, the correction
    // applied now where it did not (no evidence: the weighted solve's fixed point, as EM imputes),
    // in between by the robust weight.
    const double w = weight[i] > 0.0f ? weight[i] : 0.0;
    const double t = s - w * residual[i];
    for (int k = 0; k < fields_; ++k) proj_[k] += phi[k] * t;
  }
  const double forget = 1.0 - 1.0 / options_.memory_frames;
  const double inv_n = 1.0 / samples_;
  z_ *= forget;
  z_.noalias() += z * z.transpose();
  for (int k = 0; k < fields_; ++k) {
    const double gk = proj_[k] * inv_n;
    for (int j = 0; j < kCorrectiveColumns; ++j) g_(j, k) = forget * g_(j, k) + z[j] * gk;
  }
  ++frames_;
}

void OnlineCorrectives::Update(Eigen::MatrixXd* delta) {
  if (fields_ == 0) return;
  using Square = Eigen::Matrix<double, kCorrectiveColumns, kCorrectiveColumns>;
  Square a = z_;
  const int columns = options_.neutral_only ? 1 : kCorrectiveColumns;
  if (options_.neutral_only) {
    a.setIdentity();
    a(0, 0) = z_(0, 0);
  }
  a.diagonal().array() += options_.prior_frames;
  const Eigen::LLT<Square> llt(a);
  for (int k = 0; k < fields_; ++k) {
    CorrectiveZ rhs;
    for (int j = 0; j < kCorrectiveColumns; ++j) rhs[j] = j < columns ? g_(j, k) : 0.0;
    CorrectiveZ target = llt.solve(rhs);
    if (!options_.apply_neutral) target[0] = 0.0;
    for (int j = 0; j < kCorrectiveColumns; ++j) {
      const double d = options_.gain * (target[j] - applied_(k, j));
      (*delta)(k, j) = d;
      applied_(k, j) += d;
    }
  }
}

}  // namespace facecast::capture::face
