// On-the-fly correctives (issue 9 point 2; after Li, Yu, Ye & Bregler 2013, "Realtime facial
// animation with on-the-fly correctives", and Bouaziz, Wang & Pauly 2013, "Online modeling for
// realtime facial animation"): while tracking, the depth residual the blendshapes could not explain
// is learned as smooth corrections of b0 and of every expression target, along the surface normal,
// so that the next frames track with a model closer to the person's.
//
// The model, at the depth samples i (points on the surface placed at the pose lock):
//
//   s_i(x) = phi_i^T M z,   z = [1; x] (the neutral and the 20 lower channels' weights)
//
// is the correction along sample i's normal, phi_i its K smooth basis fields (the lowest modes of
// the mesh's graph Laplacian over the region the samples cover, interpolated at the sample) and M
// (K x 21) the coefficients. The basis is made orthogonal to what the tracker already explains
// (every channel's displacement along the normal and the six rigid motions of the pose, over the
// samples), so a correction can neither stand in for an expression nor for a pose change: a b0
// correction leaves the weights' fit where it was (to first order), and an expression's correction
// only adds shape its target lacks (Li et al. keep the correctives apart from the blendshapes' span
// in the same way). The basis is orthonormal under the mean over samples, so a coefficient is the
// RMS of its field in metres.
//
// Each confident frame adds its residual, with the correction applied so far taken out, to
// decaying sufficient statistics of the regression of the residual on z:
//
//   Z <- l Z + z z^T,   G <- l G + z g^T,   g_k = (1/N) sum_i phi_ik (s_i(x) - w_i r_i)
//
// (r_i the residual of the model as corrected now, w_i the sample's robust weight, 0 when it had no
// depth partner: such a sample's target is the correction it has, so it neither pulls nor shrinks
// it, the fixed point of the weighted solve as EM imputes it; l = 1 - 1/memory_frames), and M
// = ((Z + prior_frames I)^-1 G)^T, a ridge towards no correction worth prior_frames frames. Because
// the basis is orthonormal the normal equations decouple per basis field and share one 21 x 21
// matrix, so a frame costs O(N (K + 21)) and a solve O(21^3 + 21^2 K). Nothing is allocated per
// frame (buffers are sized by Reset).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "facecast/shared/channels.h"
#include "facecast/shared/status.h"

namespace facecast::capture::face {

inline constexpr int kCorrectiveColumns = 1 + kLowerChannelCount;  // z = [1; x].
using CorrectiveZ = Eigen::Matrix<double, kCorrectiveColumns, 1>;

struct CorrectivesOptions {
  int basis_size = 0;             // K Laplacian modes before orthogonalisation; 0 = off.
  double memory_frames = 1000.0;  // The statistics' forgetting factor is 1 - 1/memory_frames.
  double prior_frames = 30.0;     // Ridge towards 0, as this many frames of no residual.
  double min_confidence = 0.6;    // A frame below this (TrackResult::confidence) teaches nothing.
  int update_frames = 5;          // The tracker applies the latest solve every this many frames.
  double gain = 1.0;              // Each update moves the applied M this fraction of the way.
  bool neutral_only = false;      // Corrections of b0 alone (no expression correctives).
  // Keep the basis apart from the expressions' span (and the pose's motions). Off only to measure
  // what that costs: the corrections can then stand in for the weights.
  bool apart_from_expressions = true;
  // Apply b0's correction. Off: it is still estimated (the regression's intercept, so a static
  // misfit is not put on the expressions) but the samples keep b0 as it was.
  bool apply_neutral = true;
  bool IsValid(std::string* why) const;
};

// The K lowest eigenvectors (smoothest fields) of the combinatorial graph Laplacian D - A of the
// mesh restricted to `region` (vertices; the edges of `indices` between two of them), by
// shift-invert subspace iteration. Returns a (vertex count x K) matrix, 0 outside the region; the
// columns are orthonormal over the region, ascending in eigenvalue (in *eigenvalues when given).
Result<Eigen::MatrixXd> LowLaplacianModes(int vertex_count,
                                          const std::vector<std::uint32_t>& indices,
                                          const std::vector<int>& region, int k,
                                          Eigen::VectorXd* eigenvalues = nullptr);

class OnlineCorrectives {
 public:
  // basis: N x K fields at the N samples; keep_apart: N x P fields the corrections must not
  // contain. The basis is projected off keep_apart's span and orthonormalised (fields left with
  // under 5 % of their norm are dropped); fails when nothing is left.
  Status Reset(const Eigen::MatrixXf& basis, const Eigen::MatrixXf& keep_apart,
               const CorrectivesOptions& options);
  bool active() const { return fields_ > 0; }
  int fields() const { return fields_; }    // K' after the orthogonalisation.
  int samples() const { return samples_; }  // N.
  int frames_learned() const { return frames_; }

  // One frame: r (N point-to-plane residuals of the model as corrected now, metres), w (N weights
  // in [0, 1], 0 = no depth partner) and the frame's weights. Does not change applied().
  void Observe(const float* residual, const float* weight, const CorrectiveZ& z);
  // Solves the statistics and moves the applied coefficients by `gain` of the way; *delta (K' x
  // 21, sized by Reset) gets the change, for the caller to move its samples by.
  void Update(Eigen::MatrixXd* delta);
  const Eigen::MatrixXd& applied() const { return applied_; }  // M, K' x 21.
  // Sample i's correction for column j (0 = b0, 1 + c = channel c per unit weight) under
  // `coefficients` (K' x 21): phi_i^T M(:, j).
  float At(int sample, const Eigen::MatrixXd& coefficients, int column) const {
    double s = 0.0;
    for (int k = 0; k < fields_; ++k) s += basis_(sample, k) * coefficients(k, column);
    return static_cast<float>(s);
  }
  float Basis(int sample, int field) const { return basis_(sample, field); }

 private:
  CorrectivesOptions options_;
  int fields_ = 0, samples_ = 0, frames_ = 0;
  Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> basis_;  // N x K'.
  Eigen::Matrix<double, kCorrectiveColumns, kCorrectiveColumns> z_ =
      Eigen::Matrix<double, kCorrectiveColumns, kCorrectiveColumns>::Zero();
  Eigen::MatrixXd g_;          // 21 x K'.
  Eigen::MatrixXd applied_;    // K' x 21.
  Eigen::VectorXd mz_, proj_;  // K' scratch.
};

}  // namespace facecast::capture::face
