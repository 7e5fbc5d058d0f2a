#pragma once
// The mesh terms the two non-rigid refinements share (the neutral's in personalize.cc, the
// expressions' in example_rigging.cc): a uniform graph Laplacian's square as the smoothness
// regulariser ||L d||^2, and ties that keep the coincident copies of one point (the lip line's
// two rows) moving together. Both act on unknowns laid out 3 per free vertex.

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <cstdint>
#include <utility>
#include <vector>

namespace facecast::capture::face {

struct MeshSmoothness {
  std::vector<std::vector<int>> neighbours;  // Per vertex, sorted and unique.
  Eigen::SparseMatrix<double> bilaplacian;   // L^T L of the uniform graph Laplacian.
  std::vector<std::pair<int, int>> twins;    // Copies of one point: within kTwinDistanceM.
};

// Copies of one point (the lip line's two rows, a seam) coincide within float rounding, not
// exactly, once a file's skin or node transforms have moved them.
inline constexpr float kTwinDistanceM = 1e-5f;

MeshSmoothness BuildMeshSmoothness(const std::vector<Eigen::Vector3f>& positions,
                                   const std::vector<std::uint32_t>& indices);

// Stiff enough that twins move as one, small enough to keep the system well conditioned.
inline constexpr double kTwinTie = 1e3;

// Adds weight * L^T L over the free vertices (free_index[v] >= 0 is v's slot), per axis.
void AddBilaplacianTerms(const Eigen::SparseMatrix<double>& bilaplacian,
                         const std::vector<int>& free_index, double weight,
                         std::vector<Eigen::Triplet<double>>* triplets);

// Adds kTwinTie * (d_u - d_v)^2 for each pair of twins that are both free.
void AddTwinTies(const std::vector<std::pair<int, int>>& twins, const std::vector<int>& free_index,
                 std::vector<Eigen::Triplet<double>>* triplets);

}  // namespace facecast::capture::face
