// The per-user linear map x = T·u + c from the inputs u = [s; b] (normalised gauge signals, then
// the tracked lower face) to the 28 channels, by least squares against the tracked full-face
// weights:
//     minimise (1/N)·Σ‖T·u_i + c − x_i‖² + λ·‖T‖²_F
// solved by a column-pivoting QR of the (augmented) design, never by forming normal equations, so
// that noiseless data give T and c to rounding. λ may be chosen by k-fold cross-validation over
// contiguous blocks (the samples are a time series: random folds would leak).
#pragma once

#include <span>
#include <vector>

#include "facecast/capture/strain/types.h"
#include "facecast/shared/status.h"

namespace facecast::capture::strain {

struct LinearFitOptions {
  double ridge = 0;                      // λ, used when ridge_candidates is empty.
  std::vector<double> ridge_candidates;  // Non-empty: choose λ among these by cross-validation.
  int folds = 5;
  bool use_strain = true;  // Inputs [0, 8): false leaves those columns of T at zero.
  bool use_lower = true;   // Inputs [8, 28).

  bool IsValid(std::string* why) const;
};

struct LinearFitResult {
  MapMatrix t = MapMatrix::Zero();
  FaceVector c = FaceVector::Zero();
  double ridge = 0;            // The λ used.
  double train_rmse = 0;       // Over all 28 outputs and all frames.
  std::vector<double> cv_mse;  // Per candidate, when cross-validated.
  int rank = 0;                // Numerical rank of the design.
};

// Errors: invalid options, mismatched sizes, fewer frames than unknowns, non-finite values.
Result<LinearFitResult> FitLinearMap(std::span<const InputVector> inputs,
                                     std::span<const FaceVector> targets,
                                     const LinearFitOptions& options);

}  // namespace facecast::capture::strain
