// Rigid registration by point-to-plane ICP (Chen & Medioni), with the Open3D result shape:
// convergence criteria in; transformation, fitness (inlier correspondences / source points) and
// inlier RMSE out.
//
// The target (points with unit normals) is indexed once in a uniform grid whose cell is the maximum
// correspondence distance; Align() then finds, per iteration, each source point's nearest target
// point within that distance and takes one Gauss-Newton step of the linearised point-to-plane
// energy (small-angle rotation + translation, a 6x6 solve). Align() allocates nothing per
// iteration. Thread-safety: Align() is const and may run concurrently.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <unordered_map>
#include <vector>

namespace facecast::capture::face {

struct IcpOptions {
  int max_iterations = 30;
  double max_correspondence_distance_m = 0.01;
  double relative_fitness =
      1e-6;  // Stop when fitness and RMSE change by less than these (relative).
  double relative_rmse = 1e-6;
  bool IsValid(std::string* why) const;
};

enum class IcpTermination { kConverged, kMaxIterations, kNoCorrespondences };

struct IcpResult {
  Eigen::Isometry3d transformation =
      Eigen::Isometry3d::Identity();  // Maps source into the target frame.
  double fitness = 0.0;               // Inlier correspondences / source points, in [0, 1].
  double inlier_rmse = 0.0;           // RMS point-to-plane distance of the inliers, metres.
  int correspondences = 0;
  int iterations = 0;
  IcpTermination termination = IcpTermination::kMaxIterations;
};

class PointToPlaneIcp {
 public:
  // `normals` are unit normals of `points`. `cell_m` should be the largest correspondence distance
  // Align() will be called with.
  PointToPlaneIcp(std::vector<Eigen::Vector3d> points, std::vector<Eigen::Vector3d> normals,
                  double cell_m);

  IcpResult Align(const std::vector<Eigen::Vector3d>& source, const Eigen::Isometry3d& initial,
                  const IcpOptions& options) const;

  // Index of the nearest target point within `max_distance` of `p`, or -1.
  int Nearest(const Eigen::Vector3d& p, double max_distance) const;
  const std::vector<Eigen::Vector3d>& points() const { return points_; }
  const std::vector<Eigen::Vector3d>& normals() const { return normals_; }

 private:
  std::int64_t Key(int x, int y, int z) const;
  std::vector<Eigen::Vector3d> points_;
  std::vector<Eigen::Vector3d> normals_;
  double cell_;
  std::unordered_map<std::int64_t, std::vector<int>> grid_;
};

}  // namespace facecast::capture::face
