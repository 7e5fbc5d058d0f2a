// Helpers shared by the strain tests: seeded sampling from a known mixture, and random SPD
// matrices.
#pragma once

#include <Eigen/Cholesky>
#include <cstdint>
#include <random>
#include <vector>

#include "facecast/capture/strain/gmm.h"
#include "facecast/capture/strain/types.h"

namespace facecast::capture::strain::testing {

inline GaugeMatrix RandomSpd(std::mt19937_64* rng, double scale) {
  std::normal_distribution<double> normal;
  GaugeMatrix a;
  for (int i = 0; i < a.size(); ++i) a(i) = normal(*rng);
  return scale * (a * a.transpose() / kGaugeCount + 0.2 * GaugeMatrix::Identity());
}

// A mixture with well separated means (spread `separation`) and random full covariances.
inline Gmm RandomGmm(int components, double separation, std::mt19937_64* rng) {
  std::normal_distribution<double> normal;
  std::vector<GmmComponent> c(components);
  double total = 0;
  for (auto& comp : c) {
    comp.weight = 0.5 + std::uniform_real_distribution<double>(0, 1)(*rng);
    total += comp.weight;
    for (int i = 0; i < kGaugeCount; ++i) comp.mean(i) = separation * normal(*rng);
    comp.covariance = RandomSpd(rng, 0.3);
  }
  for (auto& comp : c) comp.weight /= total;
  return Gmm::Create(c).value();
}

inline std::vector<GaugeVector> Sample(const Gmm& gmm, std::size_t n, std::mt19937_64* rng) {
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> uniform(0, 1);
  std::vector<GaugeVector> out(n);
  for (auto& x : out) {
    double u = uniform(*rng);
    int m = 0;
    for (; m + 1 < gmm.size(); ++m) {
      u -= gmm.component(m).weight;
      if (u < 0) break;
    }
    const GaugeMatrix l = gmm.component(m).covariance.llt().matrixL();
    GaugeVector z;
    for (int i = 0; i < kGaugeCount; ++i) z(i) = normal(*rng);
    x = gmm.component(m).mean + l * z;
  }
  return out;
}

// Prints the seed so that a failure can be replayed.
inline std::uint64_t Seed(std::uint64_t seed) {
  std::printf("seed %llu\n", static_cast<unsigned long long>(seed));
  return seed;
}

}  // namespace facecast::capture::strain::testing
