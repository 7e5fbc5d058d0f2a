// The bounded solvers against an exhaustive active-set enumeration on small problems (every
// assignment of each variable to lower / upper / free, keeping the feasible KKT point), on the
// bounds, warm starts, and without allocation.
#define EIGEN_RUNTIME_NO_MALLOC
#include "facecast/capture/face/box_qp.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <random>

namespace facecast::capture::face {
namespace {

template <int N>
struct Problem {
  BoxQpMatrix<N> a;
  BoxQpVector<N> b, lower, upper;
};

template <int N>
Problem<N> RandomProblem(std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  Problem<N> p;
  Eigen::Matrix<double, N + 3, N> j;
  for (int r = 0; r < N + 3; ++r) {
    for (int c = 0; c < N; ++c) j(r, c) = g(rng);
  }
  Eigen::Matrix<double, N + 3, 1> target;
  for (int r = 0; r < N + 3; ++r) target[r] = 1.5 * g(rng);
  p.a = j.transpose() * j + 1e-3 * BoxQpMatrix<N>::Identity();
  p.b = j.transpose() * target;
  p.lower.setZero();
  p.upper.setOnes();
  return p;
}

// The reference: try all 3^N faces of the box, solve each free subproblem with a dense LDLT, keep
// the points that are feasible and satisfy the KKT sign conditions, return the lowest objective.
template <int N>
BoxQpVector<N> Exhaustive(const Problem<N>& p, int* kkt_points) {
  int total = 1;
  for (int i = 0; i < N; ++i) total *= 3;
  double best = std::numeric_limits<double>::infinity();
  BoxQpVector<N> best_x = BoxQpVector<N>::Zero();
  *kkt_points = 0;
  for (int code = 0; code < total; ++code) {
    int c = code;
    int state[N];
    for (int i = 0; i < N; ++i) {
      state[i] = c % 3 - 1;  // -1 lower, 0 free, +1 upper.
      c /= 3;
    }
    BoxQpVector<N> x = BoxQpVector<N>::Zero();
    std::vector<int> free;
    for (int i = 0; i < N; ++i) {
      if (state[i] < 0)
        x[i] = p.lower[i];
      else if (state[i] > 0)
        x[i] = p.upper[i];
      else
        free.push_back(i);
    }
    if (!free.empty()) {
      Eigen::MatrixXd af(free.size(), free.size());
      Eigen::VectorXd bf(free.size());
      for (std::size_t r = 0; r < free.size(); ++r) {
        bf[r] = p.b[free[r]];
        for (int j = 0; j < N; ++j) {
          if (state[j] != 0) bf[r] -= p.a(free[r], j) * x[j];
        }
        for (std::size_t s = 0; s < free.size(); ++s) af(r, s) = p.a(free[r], free[s]);
      }
      Eigen::VectorXd xf = af.ldlt().solve(bf);
      for (std::size_t r = 0; r < free.size(); ++r) x[free[r]] = xf[r];
    }
    bool ok = true;
    const BoxQpVector<N> g = p.a * x - p.b;
    for (int i = 0; i < N && ok; ++i) {
      if (state[i] == 0) ok = x[i] >= p.lower[i] - 1e-12 && x[i] <= p.upper[i] + 1e-12;
      if (state[i] < 0) ok = g[i] >= -1e-9;
      if (state[i] > 0) ok = g[i] <= 1e-9;
    }
    if (!ok) continue;
    ++*kkt_points;
    const double f = BoxQpObjective<N>(p.a, p.b, x);
    if (f < best) best = f, best_x = x;
  }
  return best_x;
}

template <int N>
void CheckAgainstExhaustive(std::uint64_t seed, int problems) {
  std::mt19937_64 rng(seed);
  std::printf("box_qp_test N=%d seed=%llu\n", N, static_cast<unsigned long long>(seed));
  int with_active_bounds = 0;
  for (int k = 0; k < problems; ++k) {
    const Problem<N> p = RandomProblem<N>(rng);
    int kkt_points = 0;
    const BoxQpVector<N> reference = Exhaustive<N>(p, &kkt_points);
    EXPECT_GE(kkt_points, 1);
    BoxQpVector<N> x = BoxQpVector<N>::Constant(0.5);
    Eigen::internal::set_is_malloc_allowed(false);
    const BoxQpSummary s = SolveBoxQpActiveSet<N>(p.a, p.b, p.lower, p.upper, &x);
    BoxQpVector<N> y = BoxQpVector<N>::Zero();
    BoxQpOptions pgs;
    pgs.max_iterations = 20000;
    pgs.tolerance = 1e-13;
    const BoxQpSummary t = SolveBoxQpProjectedGaussSeidel<N>(p.a, p.b, p.lower, p.upper, &y, pgs);
    Eigen::internal::set_is_malloc_allowed(true);
    ASSERT_EQ(s.termination, BoxQpTermination::kConverged) << "problem " << k;
    EXPECT_LT((x - reference).cwiseAbs().maxCoeff(), 1e-8) << "problem " << k;
    EXPECT_EQ(t.termination, BoxQpTermination::kConverged) << "problem " << k;
    EXPECT_LT((y - reference).cwiseAbs().maxCoeff(), 1e-6) << "problem " << k;
    EXPECT_GE(x.minCoeff(), 0.0);
    EXPECT_LE(x.maxCoeff(), 1.0);
    EXPECT_GE(y.minCoeff(), 0.0);
    EXPECT_LE(y.maxCoeff(), 1.0);
    with_active_bounds += s.free_count < N;
  }
  EXPECT_GT(with_active_bounds, problems / 4) << "the problems should exercise the bounds";
}

TEST(BoxQp, MatchesExhaustiveActiveSetN1) { CheckAgainstExhaustive<1>(11, 50); }
TEST(BoxQp, MatchesExhaustiveActiveSetN3) { CheckAgainstExhaustive<3>(12, 100); }
TEST(BoxQp, MatchesExhaustiveActiveSetN6) { CheckAgainstExhaustive<6>(13, 100); }
TEST(BoxQp, MatchesExhaustiveActiveSetN8) { CheckAgainstExhaustive<8>(14, 30); }

TEST(BoxQp, InteriorSolutionIsTheUnconstrainedOne) {
  BoxQpMatrix<4> a = BoxQpMatrix<4>::Identity() * 2.0;
  a(0, 1) = a(1, 0) = 0.5;
  const BoxQpVector<4> truth(0.2, 0.4, 0.6, 0.8);
  const BoxQpVector<4> b = a * truth;
  BoxQpVector<4> x = BoxQpVector<4>::Zero();
  const BoxQpSummary s =
      SolveBoxQpActiveSet<4>(a, b, BoxQpVector<4>::Zero(), BoxQpVector<4>::Ones(), &x);
  EXPECT_EQ(s.free_count, 4);
  EXPECT_LT((x - truth).norm(), 1e-12);
}

TEST(BoxQp, WarmStartFromTheSolutionConvergesAtOnce) {
  std::mt19937_64 rng(21);
  const Problem<20> p = RandomProblem<20>(rng);
  BoxQpVector<20> x = BoxQpVector<20>::Zero();
  const BoxQpSummary cold = SolveBoxQpActiveSet<20>(p.a, p.b, p.lower, p.upper, &x);
  ASSERT_EQ(cold.termination, BoxQpTermination::kConverged);
  BoxQpVector<20> warm = x;
  const BoxQpSummary again = SolveBoxQpActiveSet<20>(p.a, p.b, p.lower, p.upper, &warm);
  EXPECT_LE(again.iterations, 1);
  EXPECT_LT((warm - x).norm(), 1e-12);
  EXPECT_LE(again.iterations, cold.iterations);
}

}  // namespace
}  // namespace facecast::capture::face
