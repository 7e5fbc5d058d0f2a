#include "mesh_smoothness.h"

#include <algorithm>

namespace facecast::capture::face {

MeshSmoothness BuildMeshSmoothness(const std::vector<Eigen::Vector3f>& positions,
                                   const std::vector<std::uint32_t>& indices) {
  const int nv = static_cast<int>(positions.size());
  MeshSmoothness out;
  out.neighbours.resize(nv);
  for (std::size_t t = 0; t + 2 < indices.size(); t += 3) {
    for (int e = 0; e < 3; ++e) {
      const int a = static_cast<int>(indices[t + e]);
      const int b = static_cast<int>(indices[t + (e + 1) % 3]);
      out.neighbours[a].push_back(b);
      out.neighbours[b].push_back(a);
    }
  }
  std::vector<Eigen::Triplet<double>> triplets;
  for (int v = 0; v < nv; ++v) {
    std::vector<int>& nb = out.neighbours[v];
    std::sort(nb.begin(), nb.end());
    nb.erase(std::unique(nb.begin(), nb.end()), nb.end());
    if (nb.empty()) continue;
    triplets.emplace_back(v, v, 1.0);
    for (int u : nb) triplets.emplace_back(v, u, -1.0 / static_cast<double>(nb.size()));
  }
  Eigen::SparseMatrix<double> laplacian(nv, nv);
  laplacian.setFromTriplets(triplets.begin(), triplets.end());
  out.bilaplacian = Eigen::SparseMatrix<double>(laplacian.transpose()) * laplacian;

  std::vector<int> order(nv);
  for (int v = 0; v < nv; ++v) order[v] = v;
  std::sort(order.begin(), order.end(), [&](int i, int j) {
    return std::lexicographical_compare(positions[i].data(), positions[i].data() + 3,
                                        positions[j].data(), positions[j].data() + 3);
  });
  // The order is by x first, so a vertex's copies follow it within kTwinDistanceM of its x.
  for (int i = 0; i + 1 < nv; ++i) {
    const Eigen::Vector3f& p = positions[order[i]];
    for (int j = i + 1; j < nv && positions[order[j]].x() - p.x() <= kTwinDistanceM; ++j) {
      if ((positions[order[j]] - p).squaredNorm() <= kTwinDistanceM * kTwinDistanceM)
        out.twins.emplace_back(order[i], order[j]);
    }
  }
  return out;
}

void AddBilaplacianTerms(const Eigen::SparseMatrix<double>& bilaplacian,
                         const std::vector<int>& free_index, double weight,
                         std::vector<Eigen::Triplet<double>>* triplets) {
  for (int k = 0; k < bilaplacian.outerSize(); ++k) {
    for (Eigen::SparseMatrix<double>::InnerIterator it(bilaplacian, k); it; ++it) {
      const int r = free_index[it.row()], c = free_index[it.col()];
      if (r < 0 || c < 0) continue;  // Fixed vertices: d = 0, no term in the unknowns.
      for (int e = 0; e < 3; ++e) triplets->emplace_back(3 * r + e, 3 * c + e, weight * it.value());
    }
  }
}

void AddTwinTies(const std::vector<std::pair<int, int>>& twins, const std::vector<int>& free_index,
                 std::vector<Eigen::Triplet<double>>* triplets) {
  for (const auto& [u0, v0] : twins) {
    const int u = free_index[u0], v = free_index[v0];
    if (u < 0 || v < 0) continue;
    for (int e = 0; e < 3; ++e) {
      triplets->emplace_back(3 * u + e, 3 * u + e, kTwinTie);
      triplets->emplace_back(3 * v + e, 3 * v + e, kTwinTie);
      triplets->emplace_back(3 * u + e, 3 * v + e, -kTwinTie);
      triplets->emplace_back(3 * v + e, 3 * u + e, -kTwinTie);
    }
  }
}

}  // namespace facecast::capture::face
