// Bounded least squares as a box-constrained convex QP:
//
//   minimise  f(x) = 1/2 x^T A x - b^T x   subject to  lower <= x <= upper,   A symmetric positive
//   definite
//
// (least squares ||J x - c||^2 gives A = J^T J, b = J^T c). Two solvers, both fixed-size,
// header-only and allocation-free (tested with EIGEN_RUNTIME_NO_MALLOC), both warm-started from the
// x passed in:
// - SolveBoxQpActiveSet: a primal active-set method (bounded-variable least squares, Lawson &
// Hanson):
//   exact in a finite number of steps; each step solves the free subproblem with a fixed-size LLT.
// - SolveBoxQpProjectedGaussSeidel: the projected iterative method (coordinate descent with
// clamping,
//   in the spirit of Sugimoto 1995); cheap per sweep, linear convergence.
// Thread-safety: pure functions.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>

namespace facecast::capture::face {

struct BoxQpOptions {
  int max_iterations = 200;  // Active-set changes, or sweeps for Gauss-Seidel.
  double tolerance =
      1e-10;  // KKT tolerance on the gradient (active set) / step size (Gauss-Seidel).
};

enum class BoxQpTermination { kConverged, kMaxIterations };

struct BoxQpSummary {
  BoxQpTermination termination = BoxQpTermination::kMaxIterations;
  int iterations = 0;
  int free_count = 0;      // Variables strictly inside their bounds at the solution.
  double objective = 0.0;  // f(x) at the returned x.
};

template <int N>
using BoxQpMatrix = Eigen::Matrix<double, N, N>;
template <int N>
using BoxQpVector = Eigen::Matrix<double, N, 1>;

template <int N>
double BoxQpObjective(const BoxQpMatrix<N>& a, const BoxQpVector<N>& b, const BoxQpVector<N>& x) {
  return 0.5 * x.dot(a * x) - b.dot(x);
}

template <int N>
BoxQpSummary SolveBoxQpActiveSet(const BoxQpMatrix<N>& a, const BoxQpVector<N>& b,
                                 const BoxQpVector<N>& lower, const BoxQpVector<N>& upper,
                                 BoxQpVector<N>* x, const BoxQpOptions& options = {}) {
  BoxQpSummary summary;
  // state: 0 free, -1 held at lower, +1 held at upper.
  Eigen::Matrix<int, N, 1> state;
  *x = x->cwiseMax(lower).cwiseMin(upper);
  BoxQpVector<N> g = a * *x - b;
  for (int i = 0; i < N; ++i) {
    state[i] = 0;
    if ((*x)[i] <= lower[i] && g[i] >= 0.0) state[i] = -1;
    if ((*x)[i] >= upper[i] && g[i] <= 0.0) state[i] = +1;
  }
  BoxQpMatrix<N> m;
  BoxQpVector<N> rhs, y;
  Eigen::LLT<BoxQpMatrix<N>> llt;
  for (summary.iterations = 0; summary.iterations < options.max_iterations; ++summary.iterations) {
    // The subproblem over the free variables with the held ones fixed, written as one N x N system
    // (held rows and columns replaced by the identity) so that its size never changes.
    for (int i = 0; i < N; ++i) {
      if (state[i] != 0) {
        m.row(i).setZero();
        m.col(i).setZero();
        m(i, i) = 1.0;
        rhs[i] = (*x)[i];
        continue;
      }
      rhs[i] = b[i];
      for (int j = 0; j < N; ++j) {
        if (state[j] != 0) {
          rhs[i] -= a(i, j) * (*x)[j];
          m(i, j) = 0.0;
        } else {
          m(i, j) = a(i, j);
        }
      }
    }
    llt.compute(m);
    y = llt.solve(rhs);
    // Step from x towards y as far as the box allows; the first bound hit becomes held.
    double alpha = 1.0;
    int blocking = -1;
    for (int i = 0; i < N; ++i) {
      if (state[i] != 0) continue;
      const double d = y[i] - (*x)[i];
      if (d < 0.0 && y[i] < lower[i]) {
        const double t = ((*x)[i] - lower[i]) / -d;
        if (t < alpha) alpha = t, blocking = i;
      } else if (d > 0.0 && y[i] > upper[i]) {
        const double t = (upper[i] - (*x)[i]) / d;
        if (t < alpha) alpha = t, blocking = i;
      }
    }
    if (blocking >= 0) {
      *x += alpha * (y - *x);
      *x = x->cwiseMax(lower).cwiseMin(upper);
      const bool at_lower = y[blocking] < lower[blocking];
      (*x)[blocking] = at_lower ? lower[blocking] : upper[blocking];
      state[blocking] = at_lower ? -1 : +1;
      continue;
    }
    *x = y;
    // Optimal on this face; release the held variable whose multiplier has the wrong sign, if any.
    g = a * *x - b;
    int release = -1;
    double worst = options.tolerance;
    for (int i = 0; i < N; ++i) {
      const double violation = state[i] < 0 ? -g[i] : state[i] > 0 ? g[i] : 0.0;
      if (violation > worst) worst = violation, release = i;
    }
    if (release < 0) {
      summary.termination = BoxQpTermination::kConverged;
      break;
    }
    state[release] = 0;
  }
  summary.free_count = 0;
  for (int i = 0; i < N; ++i) summary.free_count += ((*x)[i] > lower[i] && (*x)[i] < upper[i]);
  summary.objective = BoxQpObjective<N>(a, b, *x);
  return summary;
}

template <int N>
BoxQpSummary SolveBoxQpProjectedGaussSeidel(const BoxQpMatrix<N>& a, const BoxQpVector<N>& b,
                                            const BoxQpVector<N>& lower,
                                            const BoxQpVector<N>& upper, BoxQpVector<N>* x,
                                            const BoxQpOptions& options = {}) {
  BoxQpSummary summary;
  *x = x->cwiseMax(lower).cwiseMin(upper);
  for (summary.iterations = 0; summary.iterations < options.max_iterations;) {
    ++summary.iterations;
    double largest_step = 0.0;
    for (int i = 0; i < N; ++i) {
      const double gi = a.row(i).dot(*x) - b[i];
      const double xi = std::clamp((*x)[i] - gi / a(i, i), lower[i], upper[i]);
      largest_step = std::max(largest_step, std::abs(xi - (*x)[i]));
      (*x)[i] = xi;
    }
    if (largest_step <= options.tolerance) {
      summary.termination = BoxQpTermination::kConverged;
      break;
    }
  }
  summary.free_count = 0;
  for (int i = 0; i < N; ++i) summary.free_count += ((*x)[i] > lower[i] && (*x)[i] < upper[i]);
  summary.objective = BoxQpObjective<N>(a, b, *x);
  return summary;
}

}  // namespace facecast::capture::face
