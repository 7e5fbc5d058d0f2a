#include "facecast/capture/face/icp.h"

#include <Eigen/Cholesky>
#include <cmath>
#include <limits>
#include <string>

#include "facecast/shared/status.h"

namespace facecast::capture::face {

bool IcpOptions::IsValid(std::string* why) const {
  if (max_iterations < 1 || max_iterations > 10000) {
    *why = "max_iterations must be in [1, 10000]";
    return false;
  }
  if (!(max_correspondence_distance_m > 0.0 && max_correspondence_distance_m < 10.0)) {
    *why = "max_correspondence_distance_m must be in (0, 10)";
    return false;
  }
  return true;
}

PointToPlaneIcp::PointToPlaneIcp(std::vector<Eigen::Vector3d> points,
                                 std::vector<Eigen::Vector3d> normals, double cell_m)
    : points_(std::move(points)), normals_(std::move(normals)), cell_(cell_m) {
  FACECAST_CHECK(points_.size() == normals_.size() && cell_ > 0.0);
  for (int i = 0; i < static_cast<int>(points_.size()); ++i) {
    const Eigen::Vector3d c = (points_[i] / cell_).array().floor();
    grid_[Key(static_cast<int>(c.x()), static_cast<int>(c.y()), static_cast<int>(c.z()))].push_back(
        i);
  }
}

std::int64_t PointToPlaneIcp::Key(int x, int y, int z) const {
  return (static_cast<std::int64_t>(x) & 0x1FFFFF) |
         ((static_cast<std::int64_t>(y) & 0x1FFFFF) << 21) |
         ((static_cast<std::int64_t>(z) & 0x1FFFFF) << 42);
}

int PointToPlaneIcp::Nearest(const Eigen::Vector3d& p, double max_distance) const {
  const Eigen::Vector3d c = (p / cell_).array().floor();
  const int cx = static_cast<int>(c.x()), cy = static_cast<int>(c.y()),
            cz = static_cast<int>(c.z());
  const int reach = static_cast<int>(std::ceil(max_distance / cell_));
  int best = -1;
  double best_d2 = max_distance * max_distance;
  for (int dx = -reach; dx <= reach; ++dx) {
    for (int dy = -reach; dy <= reach; ++dy) {
      for (int dz = -reach; dz <= reach; ++dz) {
        auto it = grid_.find(Key(cx + dx, cy + dy, cz + dz));
        if (it == grid_.end()) continue;
        for (int i : it->second) {
          const double d2 = (points_[i] - p).squaredNorm();
          if (d2 < best_d2) best_d2 = d2, best = i;
        }
      }
    }
  }
  return best;
}

IcpResult PointToPlaneIcp::Align(const std::vector<Eigen::Vector3d>& source,
                                 const Eigen::Isometry3d& initial,
                                 const IcpOptions& options) const {
  std::string why;
  FACECAST_CHECK(options.IsValid(&why));
  IcpResult result;
  result.transformation = initial;
  double last_fitness = -1.0, last_rmse = -1.0;
  for (result.iterations = 0; result.iterations < options.max_iterations;) {
    Eigen::Matrix<double, 6, 6> jtj = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> jtr = Eigen::Matrix<double, 6, 1>::Zero();
    int count = 0;
    double sum_r2 = 0.0;
    for (const Eigen::Vector3d& s : source) {
      const Eigen::Vector3d p = result.transformation * s;
      const int t = Nearest(p, options.max_correspondence_distance_m);
      if (t < 0) continue;
      const Eigen::Vector3d& n = normals_[t];
      const double r = n.dot(p - points_[t]);
      Eigen::Matrix<double, 6, 1> j;
      j.head<3>() = p.cross(n);
      j.tail<3>() = n;
      jtj.selfadjointView<Eigen::Lower>().rankUpdate(j);
      jtr += j * r;
      sum_r2 += r * r;
      ++count;
    }
    result.correspondences = count;
    result.fitness = source.empty() ? 0.0 : static_cast<double>(count) / source.size();
    result.inlier_rmse = count > 0 ? std::sqrt(sum_r2 / count) : 0.0;
    if (count < 6) {
      result.termination = IcpTermination::kNoCorrespondences;
      return result;
    }
    if (last_fitness >= 0.0 &&
        std::abs(result.fitness - last_fitness) <=
            options.relative_fitness * std::max(last_fitness, 1e-12) &&
        std::abs(result.inlier_rmse - last_rmse) <=
            options.relative_rmse * std::max(last_rmse, 1e-12)) {
      result.termination = IcpTermination::kConverged;
      return result;
    }
    last_fitness = result.fitness;
    last_rmse = result.inlier_rmse;
    jtj.diagonal().array() += 1e-12;  // Keeps a degenerate (planar) problem solvable.
    const Eigen::Matrix<double, 6, 1> delta =
        jtj.selfadjointView<Eigen::Lower>().ldlt().solve(-jtr);
    Eigen::Isometry3d step = Eigen::Isometry3d::Identity();
    const double angle = delta.head<3>().norm();
    if (angle > 0.0)
      step.linear() = Eigen::AngleAxisd(angle, delta.head<3>() / angle).toRotationMatrix();
    step.translation() = delta.tail<3>();
    result.transformation = step * result.transformation;
    ++result.iterations;
  }
  // Report fitness and RMSE at the final transformation.
  int count = 0;
  double sum_r2 = 0.0;
  for (const Eigen::Vector3d& s : source) {
    const Eigen::Vector3d p = result.transformation * s;
    const int t = Nearest(p, options.max_correspondence_distance_m);
    if (t < 0) continue;
    const double r = normals_[t].dot(p - points_[t]);
    sum_r2 += r * r;
    ++count;
  }
  result.correspondences = count;
  result.fitness = source.empty() ? 0.0 : static_cast<double>(count) / source.size();
  result.inlier_rmse = count > 0 ? std::sqrt(sum_r2 / count) : 0.0;
  result.termination = IcpTermination::kMaxIterations;
  return result;
}

}  // namespace facecast::capture::face
