#include "lip_line.h"

#include <algorithm>
#include <cstdint>
#include <limits>
#include <utility>

#include "mesh_smoothness.h"

namespace facecast::capture::face {
namespace {

// The mouth's opening as a boundary loop: among the loops of edges with one triangle, the most
// forward one that crosses the midline near the mouth centre; split at its extreme x.
bool OpeningLine(const std::vector<Eigen::Vector3f>& h, const std::vector<std::uint32_t>& indices,
                 LipLine* line) {
  // The edges with one triangle: each edge as (low << 32 | high), sorted, the runs of one.
  std::vector<std::uint64_t> edges;
  edges.reserve(indices.size());
  for (std::size_t t = 0; t + 2 < indices.size(); t += 3) {
    for (int e = 0; e < 3; ++e) {
      const std::uint64_t a = indices[t + e], b = indices[t + (e + 1) % 3];
      edges.push_back(std::min(a, b) << 32 | std::max(a, b));
    }
  }
  std::sort(edges.begin(), edges.end());
  std::vector<std::vector<int>> boundary(h.size());
  for (std::size_t i = 0; i < edges.size();) {
    std::size_t j = i + 1;
    while (j < edges.size() && edges[j] == edges[i]) ++j;
    if (j == i + 1) {
      const int a = static_cast<int>(edges[i] >> 32), b = static_cast<int>(edges[i] & 0xffffffffu);
      boundary[a].push_back(b);
      boundary[b].push_back(a);
    }
    i = j;
  }
  std::vector<char> seen(h.size(), 0);
  std::vector<int> best;
  float best_z = -std::numeric_limits<float>::max();
  for (int start = 0; start < static_cast<int>(h.size()); ++start) {
    if (boundary[start].empty() || seen[start]) continue;
    // Walk the loop in order; a vertex with other than two boundary edges ends the walk (not a
    // simple loop: not taken).
    std::vector<int> loop;
    bool simple = true;
    int prev = -1, at = start;
    while (true) {
      seen[at] = 1;
      loop.push_back(at);
      const std::vector<int>& next = boundary[at];
      if (next.size() != 2) {
        simple = false;
        break;
      }
      const int go = next[0] != prev ? next[0] : next[1];
      prev = at;
      at = go;
      if (at == start) break;
      if (seen[at]) {
        simple = false;
        break;
      }
    }
    if (!simple || loop.size() < 6) continue;
    Eigen::Vector3f centre = Eigen::Vector3f::Zero();
    float lo = 1e9f, hi = -1e9f;
    for (int v : loop) {
      centre += h[v] / static_cast<float>(loop.size());
      lo = std::min(lo, h[v].x());
      hi = std::max(hi, h[v].x());
    }
    if (!(lo < 0.0f && hi > 0.0f) || centre.norm() > kMouthRadiusM) continue;
    if (centre.z() > best_z) best_z = centre.z(), best = loop;
  }
  if (best.empty()) return false;
  const auto by_x = [&](int a, int b) { return h[a].x() < h[b].x(); };
  const std::size_t n = best.size();
  const std::size_t l = std::max_element(best.begin(), best.end(), by_x) - best.begin();
  const std::size_t r = std::min_element(best.begin(), best.end(), by_x) - best.begin();
  std::vector<int> a, b;  // l -> r one way round, and the other.
  for (std::size_t i = (l + 1) % n; i != r; i = (i + 1) % n) a.push_back(best[i]);
  for (std::size_t i = (r + 1) % n; i != l; i = (i + 1) % n) b.push_back(best[i]);
  if (a.empty() || b.empty()) return false;
  auto mean_y = [&](const std::vector<int>& row) {
    float s = 0.0f;
    for (int v : row) s += h[v].y() / static_cast<float>(row.size());
    return s;
  };
  line->upper = mean_y(a) >= mean_y(b) ? a : b;
  line->lower = mean_y(a) >= mean_y(b) ? b : a;
  for (std::vector<int>* row : {&line->upper, &line->lower})
    std::sort(row->begin(), row->end(), by_x);
  line->left = best[l];
  line->right = best[r];
  line->from_opening = true;
  return true;
}

// The mouth's slit as coincident vertex pairs: of each pair near the mouth, the copy whose other
// neighbours lie higher is the upper lip's; the corners are the forward-facing vertices the
// outermost pairs' two copies share.
bool SlitLine(const std::vector<Eigen::Vector3f>& h, const std::vector<Eigen::Vector3f>& n,
              const MeshSmoothness& mesh, LipLine* line) {
  // The mesh's twins (mesh_smoothness.h) in the mesh and near the mouth.
  std::vector<std::pair<int, int>> twins;
  std::vector<char> twin(h.size(), 0);
  for (const auto& [a, b] : mesh.twins) {
    if (h[a].norm() > kMouthRadiusM || mesh.neighbours[a].empty() || mesh.neighbours[b].empty())
      continue;
    twins.emplace_back(a, b);
    twin[a] = twin[b] = 1;
  }
  auto neighbour_y = [&](int v) {
    float s = 0.0f;
    int k = 0;
    for (int u : mesh.neighbours[v]) {
      if (twin[u]) continue;
      s += h[u].y();
      ++k;
    }
    return k > 0 ? s / k : h[v].y();
  };
  std::vector<std::pair<int, int>> pairs;  // (upper, lower)
  pairs.reserve(twins.size());
  for (const auto& [u, v] : twins)
    pairs.push_back(neighbour_y(u) >= neighbour_y(v) ? std::pair(u, v) : std::pair(v, u));
  if (pairs.size() < 3) return false;
  std::sort(pairs.begin(), pairs.end(),
            [&](const auto& a, const auto& b) { return h[a.first].x() < h[b.first].x(); });
  if (!(h[pairs.front().first].x() < 0.0f && h[pairs.back().first].x() > 0.0f)) return false;
  line->upper.clear();
  line->lower.clear();
  for (const auto& [u, v] : pairs) line->upper.push_back(u), line->lower.push_back(v);
  auto corner = [&](const std::pair<int, int>& end, float side) {
    int best = end.first;
    float best_x = side * h[end.first].x();
    for (int c : mesh.neighbours[end.first]) {
      if (twin[c] || n[c].z() <= 0.0f) continue;
      const auto& other = mesh.neighbours[end.second];
      if (std::find(other.begin(), other.end(), c) == other.end()) continue;
      if (side * h[c].x() > best_x) best_x = side * h[c].x(), best = c;
    }
    return best;
  };
  line->left = corner(pairs.back(), 1.0f);
  line->right = corner(pairs.front(), -1.0f);
  line->from_opening = false;
  return true;
}

}  // namespace

bool FindLipLine(const std::vector<Eigen::Vector3f>& h, const std::vector<Eigen::Vector3f>& n,
                 const std::vector<Eigen::Vector3f>& positions,
                 const std::vector<std::uint32_t>& indices, LipLine* line) {
  if (OpeningLine(h, indices, line)) return true;
  return SlitLine(h, n, BuildMeshSmoothness(positions, indices), line);
}

bool FindMouthCorners(const std::vector<Eigen::Vector3f>& h, const std::vector<Eigen::Vector3f>& n,
                      const FaceModel& model, int* left, int* right) {
  const std::vector<std::uint32_t>& indices = model.neutral.indices;
  LipLine line;
  bool found = OpeningLine(h, indices, &line);
  if (!found && model.parts.size() == h.size()) {
    std::vector<std::uint32_t> lips;  // The triangles outside the mouth's interior.
    lips.reserve(indices.size());
    for (std::size_t t = 0; t + 2 < indices.size(); t += 3) {
      bool inside = false;
      for (int e = 0; e < 3; ++e)
        inside = inside || model.parts[indices[t + e]] == VertexPart::kMouthInterior;
      if (inside) continue;
      for (int e = 0; e < 3; ++e) lips.push_back(indices[t + e]);
    }
    found = lips.size() < indices.size() && OpeningLine(h, lips, &line);
  }
  if (!found) found = SlitLine(h, n, BuildMeshSmoothness(model.neutral.positions, indices), &line);
  if (!found) return false;
  *left = line.left;
  *right = line.right;
  return true;
}

}  // namespace facecast::capture::face
