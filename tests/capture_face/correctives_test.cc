// On-the-fly correctives (correctives.h; issue 9 point 2, after Li et al. 2013 and Bouaziz et al.
// 2013):
//  - the Laplacian modes against a dense eigensolver (a second method);
//  - the online regression against known synthetic truth: a known correction recovered from
//    residuals, nothing learnt from residuals the kept-apart fields explain;
//  - in the tracker, on our own generated face (known truth): a model missing a known smooth
//    deformation of one expression learns it (its part apart from the blendshapes' span, the
//    reference computed here by least squares), an exact model learns ~nothing; no allocation per
//    frame with correctives on;
// The real facecap heads with and without correctives are in correctives_real_test.cc (slow).
#include "facecast/capture/face/correctives.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "correctives_measure.h"
#include "counting_allocator.h"
#include "face_test_util.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/tracker.h"

namespace facecast::capture::face {
namespace {
using correctives_test::Variant;

using Weights = std::array<float, kChannelCount>;

// A w x h grid of vertices, two triangles per cell.
std::vector<std::uint32_t> GridTriangles(int w, int h) {
  std::vector<std::uint32_t> idx;
  for (int y = 0; y + 1 < h; ++y)
    for (int x = 0; x + 1 < w; ++x) {
      const std::uint32_t a = y * w + x, b = a + 1, c = a + w, d = c + 1;
      idx.insert(idx.end(), {a, b, d, a, d, c});
    }
  return idx;
}

TEST(LaplacianModes, MatchTheDenseEigensolverOnAGrid) {
  const int w = 14, h = 11, n = w * h;
  const std::vector<std::uint32_t> idx = GridTriangles(w, h);
  // The region: all but the first two rows (vertices outside it must stay 0).
  std::vector<int> region;
  for (int v = 2 * w; v < n; ++v) region.push_back(v);
  Eigen::VectorXd values;
  Result<Eigen::MatrixXd> modes = LowLaplacianModes(n, idx, region, 12, &values);
  ASSERT_TRUE(modes.ok()) << modes.message();
  ASSERT_EQ(modes->cols(), 12);
  // The reference: D - A of the region's graph, dense.
  const int m = static_cast<int>(region.size());
  Eigen::MatrixXd l = Eigen::MatrixXd::Zero(m, m);
  for (std::size_t t = 0; t < idx.size(); t += 3)
    for (int e = 0; e < 3; ++e) {
      const int a = static_cast<int>(idx[t + e]) - 2 * w,
                b = static_cast<int>(idx[t + (e + 1) % 3]) - 2 * w;
      if (a < 0 || b < 0) continue;
      l(a, b) = l(b, a) = -1.0;
    }
  for (int v = 0; v < m; ++v) l(v, v) = -(l.row(v).sum() - l(v, v));
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> dense(l);
  for (int k = 0; k < 12; ++k) {
    EXPECT_NEAR(values[k], dense.eigenvalues()[k], 1e-6 + 1e-6 * dense.eigenvalues()[k]) << k;
  }
  EXPECT_NEAR(values[0], 0.0, 1e-9);
  const Eigen::MatrixXd inside = modes->bottomRows(m);
  EXPECT_LT(modes->topRows(2 * w).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((inside.transpose() * inside - Eigen::MatrixXd::Identity(12, 12)).norm(), 1e-8);
  // The same subspace as the dense solver's first 8 modes (compared as a subspace: a degenerate
  // pair's vectors may be any rotation of each other; the 8th and 9th eigenvalues differ here).
  const Eigen::MatrixXd ref = dense.eigenvectors().leftCols(8);
  const double captured = (inside.transpose() * ref).squaredNorm();  // 8 if spanned.
  EXPECT_GT(captured, 8.0 - 1e-6);
}

TEST(OnlineCorrectives, RecoverAKnownCorrectionAndIgnoreWhatIsKeptApart) {
  // N samples on a line, basis cosines, the kept-apart fields two of them plus a linear ramp.
  const int n = 400, k = 10;
  Eigen::MatrixXf basis(n, k), keep(n, 2);
  for (int i = 0; i < n; ++i) {
    const double u = (i + 0.5) / n;
    for (int j = 0; j < k; ++j) basis(i, j) = static_cast<float>(std::cos(3.14159265 * j * u));
    keep(i, 0) = static_cast<float>(u);
    keep(i, 1) = static_cast<float>(std::cos(3.14159265 * 2 * u));
  }
  CorrectivesOptions o;
  o.basis_size = k;
  o.prior_frames = 1.0;
  o.memory_frames = 1e6;
  OnlineCorrectives c;
  ASSERT_TRUE(c.Reset(basis, keep, o).ok());
  EXPECT_EQ(c.fields(), k - 1);  // cos(2 pi u) is kept apart; the ramp only tilts the rest.
  // Orthonormal under the mean and orthogonal to what is kept apart.
  for (int a = 0; a < c.fields(); ++a) {
    double ramp = 0.0, self = 0.0;
    for (int i = 0; i < n; ++i) {
      ramp += c.Basis(i, a) * keep(i, 0) / n;
      self += c.Basis(i, a) * c.Basis(i, a) / n;
    }
    EXPECT_NEAR(ramp, 0.0, 1e-5);
    EXPECT_NEAR(self, 1.0, 1e-4);
  }
  // The truth: a correction M (fields x 21) and the residual of the uncorrected model -phi M z;
  // z random in [0, 1]^20, plus depth noise and a part the kept-apart fields explain.
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, 2e-4);
  Eigen::MatrixXd truth = Eigen::MatrixXd::Zero(c.fields(), kCorrectiveColumns);
  truth(0, 0) = 4e-4;
  truth(2, 0) = -2e-4;
  truth(1, 3) = 1e-3;  // Channel 2's target lacks field 1, 1 mm RMS.
  truth(4, 7) = -6e-4;
  std::vector<float> r(n), w(n, 1.0f);
  Eigen::MatrixXd delta(c.fields(), kCorrectiveColumns);
  for (int f = 0; f < 600; ++f) {
    CorrectiveZ z;
    z[0] = 1.0;
    for (int j = 1; j < kCorrectiveColumns; ++j) z[j] = unit(rng) < 0.3 ? unit(rng) : 0.0;
    const double explained = 3e-3 * unit(rng);
    for (int i = 0; i < n; ++i) {
      double s_truth = 0.0;
      for (int a = 0; a < c.fields(); ++a)
        for (int j = 0; j < kCorrectiveColumns; ++j) s_truth += c.Basis(i, a) * truth(a, j) * z[j];
      // The residual of the model as corrected now: the uncorrected one plus what is applied.
      double applied = 0.0;
      for (int j = 0; j < kCorrectiveColumns; ++j) applied += c.At(i, c.applied(), j) * z[j];
      r[i] = static_cast<float>(-s_truth + applied + explained * keep(i, 1) + noise(rng));
    }
    c.Observe(r.data(), w.data(), z);
    if (f % 5 == 4) c.Update(&delta);
  }
  const double error = (c.applied() - truth).norm() / truth.norm();
  std::printf("known correction recovered to %.3f relative (%d frames)\n", error,
              c.frames_learned());
  EXPECT_LT(error, 0.05);

  // Residuals the kept-apart fields explain (and noise) teach nothing.
  OnlineCorrectives none;
  ASSERT_TRUE(none.Reset(basis, keep, o).ok());
  for (int f = 0; f < 300; ++f) {
    CorrectiveZ z;
    z[0] = 1.0;
    for (int j = 1; j < kCorrectiveColumns; ++j) z[j] = unit(rng);
    for (int i = 0; i < n; ++i)
      r[i] = static_cast<float>(2e-3 * z[1] * keep(i, 0) + 1e-3 * z[5] * keep(i, 1) + noise(rng));
    none.Observe(r.data(), w.data(), z);
    if (f % 5 == 4) none.Update(&delta);
  }
  const double rms = none.applied().norm() / std::sqrt(static_cast<double>(none.applied().size()));
  std::printf("kept-apart residuals: coefficients' RMS %.2g m\n", rms);
  EXPECT_LT(rms, 2e-5);
}

// Tracks `weights` rendered of `rig` with `model` (nominal pose), correctives on or off; returns
// the tracker and the estimates.
struct Tracked {
  std::unique_ptr<FaceTracker> tracker;
  std::vector<Weights> estimates;
  long allocations = -1;  // In the frames after the first few.
};
Tracked TrackWith(const FaceModel& rig, const FaceModel& model,
                  const SyntheticCameraOptions& camera_options, const std::vector<Weights>& weights,
                  const TrackerOptions& options, bool true_lips = false) {
  SyntheticCamera camera(rig, camera_options);
  Tracked out;
  auto t = FaceTracker::Create(model, camera.intrinsics(), camera.CameraFromModel(), options);
  EXPECT_TRUE(t.ok()) << t.message();
  if (!t.ok()) return out;
  out.tracker = std::move(*t);
  RgbdFrame frame;
  TrackResult r;
  std::vector<Eigen::Vector2f> marks;
  out.allocations = 0;
  for (std::size_t f = 0; f < weights.size(); ++f) {
    camera.Render(weights[f], Eigen::Isometry3f::Identity(), f / 30.0, &frame);
    if (f == 0) out.tracker->LockPose(frame);
    marks = camera.landmarks();
    const long before = facecast::testing::AllocationCount();
    out.tracker->Track(frame, true_lips ? &marks : nullptr, &r);
    if (f > 0) out.allocations += facecast::testing::AllocationCount() - before;
    out.estimates.push_back(r.weights);
  }
  return out;
}

// Correctives on at their defaults, but with a weak prior (3 frames) so that the 240 frames of the
// synthetic take are not held back by it: the test is of what they learn, not how fast.
TrackerOptions WithCorrectives() {
  TrackerOptions o;
  o.correctives.basis_size = 48;
  o.correctives.prior_frames = 3.0;
  return o;
}

// The along-normal field of a per-vertex displacement at the tracker's samples (model frame: the
// normal's dot product does not change under the pose).
std::vector<double> AlongNormal(const FaceModel& model, const FaceTracker& t,
                                const std::vector<Eigen::Vector3f>& d) {
  std::vector<double> out;
  for (const FaceTracker::SurfacePoint& p : t.sample_points()) {
    Eigen::Vector3f n = Eigen::Vector3f::Zero(), v = Eigen::Vector3f::Zero();
    for (int j = 0; j < 3; ++j) {
      n += p.barycentric[j] * model.neutral.normals[p.vertices[j]];
      v += p.barycentric[j] * d[p.vertices[j]];
    }
    out.push_back(n.normalized().dot(v));
  }
  return out;
}

// `field` less its least-squares fit by the fields the correctives keep apart (every lower
// channel's displacement along the normal and the six rigid motions), at the samples, model frame.
Eigen::VectorXd ApartFromTheBlendshapes(const FaceModel& model, const FaceTracker& t,
                                        const std::vector<double>& field) {
  const int n = static_cast<int>(field.size());
  Eigen::MatrixXd a(n, kLowerChannelCount + 6);
  for (int c = 0; c < kLowerChannelCount; ++c) {
    const std::vector<double> col =
        AlongNormal(model, t, model.expressions[kFirstLowerChannel + c]);
    for (int i = 0; i < n; ++i) a(i, c) = col[i];
  }
  for (int i = 0; i < n; ++i) {
    const FaceTracker::SurfacePoint& s = t.sample_points()[i];
    Eigen::Vector3f p = Eigen::Vector3f::Zero(), nn = Eigen::Vector3f::Zero();
    for (int j = 0; j < 3; ++j) {
      p += s.barycentric[j] * model.neutral.positions[s.vertices[j]];
      nn += s.barycentric[j] * model.neutral.normals[s.vertices[j]];
    }
    nn.normalize();
    a.block<1, 3>(i, kLowerChannelCount) = p.cross(nn).cast<double>().transpose();
    a.block<1, 3>(i, kLowerChannelCount + 3) = nn.cast<double>().transpose();
  }
  const Eigen::VectorXd b = Eigen::Map<const Eigen::VectorXd>(field.data(), n);
  const Eigen::VectorXd fit = a * a.colPivHouseholderQr().solve(b);
  return b - fit;
}

double Rms(const Eigen::VectorXd& v) { return std::sqrt(v.squaredNorm() / v.size()); }

// Our own face (avatar 7, its expressions transferred) seen through the headset at its nominal
// pose without noise, the jaw opening and closing (0 to 0.7 over 2 s, 8 s): with its own model the
// correctives stay ~0; with jawOpen's target missing a smooth bump along the normal (3 mm peak,
// sigma 6 mm, 1.2 cm below the mouth centre), they learn the bump's part apart from the
// blendshapes' span. The reference is computed here from the model by least squares (the bump along
// the normals at the samples, less its fit by every channel's normal displacement and the six rigid
// motions), then restricted to what the corrective basis can hold. Measured: the bump 0.291 mm RMS
// at the samples, 0.174 apart from the span, 0.155 of that in the 48 modes; learnt 0.122 mm at
// cosine 0.92 with it (0.41 relative error); the exact model learns jawOpen 0.034 mm, b0 0.015 mm
// (the linearisation's own misfit: normals held at the neutral's while the chin turns).
TEST(CorrectivesInTheTracker, LearnAKnownMissingDeformationAndNothingOnAnExactModel) {
  const FaceModel person = MakeAvatar(Generic(), 7, /*transfer_expressions=*/true);
  SyntheticCameraOptions camera = Clean();
  camera.hmd = true;
  const int jaw = *ChannelIndex("jawOpen");
  std::vector<Weights> performance(240);
  for (std::size_t f = 0; f < performance.size(); ++f)
    performance[f][jaw] = static_cast<float>(0.35 * (1.0 - std::cos(3.14159265 * f / 30.0)));
  const HeadFrame head = FindHeadFrame(person);
  const Eigen::Vector3f centre = head.model_from_head * Eigen::Vector3f(0.0f, -0.012f, 0.0f);
  std::vector<Eigen::Vector3f> bump(person.neutral.vertex_count(), Eigen::Vector3f::Zero());
  for (int v = 0; v < person.neutral.vertex_count(); ++v) {
    if (person.expressions[jaw][v].norm() < 1e-4f) continue;  // Only where jawOpen moves.
    const float g = std::exp(-(person.neutral.positions[v] - centre).squaredNorm() / (2 * 36e-6f));
    bump[v] = 0.003f * g * person.neutral.normals[v];
  }
  FaceModel lacking = person;
  for (int v = 0; v < person.neutral.vertex_count(); ++v) lacking.expressions[jaw][v] -= bump[v];

  // The true lips as landmarks, so the weights are right and the residual is the model's.
  const Tracked exact = TrackWith(person, person, camera, performance, WithCorrectives(), true);
  const Tracked learnt = TrackWith(person, lacking, camera, performance, WithCorrectives(), true);
  ASSERT_TRUE(exact.tracker && learnt.tracker);
  const OnlineCorrectives& ce = exact.tracker->correctives();
  const OnlineCorrectives& cl = learnt.tracker->correctives();
  ASSERT_TRUE(ce.active());
  ASSERT_TRUE(cl.active());
  EXPECT_GT(cl.frames_learned(), 200);

  const std::vector<double> along = AlongNormal(lacking, *learnt.tracker, bump);
  const Eigen::VectorXd expected = ApartFromTheBlendshapes(lacking, *learnt.tracker, along);
  const int n = cl.samples();
  ASSERT_EQ(expected.size(), n);
  Eigen::VectorXd held = Eigen::VectorXd::Zero(n);  // Orthonormal fields under the mean.
  for (int a = 0; a < cl.fields(); ++a) {
    double coefficient = 0.0;
    for (int i = 0; i < n; ++i) coefficient += cl.Basis(i, a) * expected[i] / n;
    for (int i = 0; i < n; ++i) held[i] += coefficient * cl.Basis(i, a);
  }
  const int column = 1 + jaw - kFirstLowerChannel;
  Eigen::VectorXd got(n), exact_jaw(ce.samples()), exact_b0(ce.samples());
  for (int i = 0; i < n; ++i) got[i] = cl.At(i, cl.applied(), column);
  for (int i = 0; i < ce.samples(); ++i) {
    exact_jaw[i] = ce.At(i, ce.applied(), column);
    exact_b0[i] = ce.At(i, ce.applied(), 0);
  }
  const double cosine = got.dot(held) / (got.norm() * held.norm());
  std::printf(
      "missing jawOpen bump: %.3f mm RMS at the samples, %.3f apart from the span, %.3f of that "
      "in the %d fields; learnt %.3f mm, cosine %.3f, relative error %.2f; the exact model "
      "learns jawOpen %.4f mm, b0 %.4f mm\n",
      1000 * Rms(Eigen::Map<const Eigen::VectorXd>(along.data(), n)), 1000 * Rms(expected),
      1000 * Rms(held), cl.fields(), 1000 * Rms(got), cosine, Rms(got - held) / Rms(held),
      1000 * Rms(exact_jaw), 1000 * Rms(exact_b0));
  EXPECT_GT(Rms(held), 0.5 * Rms(expected));  // The basis can hold it (else the test is moot).
  EXPECT_GT(cosine, 0.85);
  EXPECT_GT(Rms(got), 0.5 * Rms(held));
  EXPECT_LT(Rms(got), 1.2 * Rms(held));
  EXPECT_LT(Rms(exact_jaw), 0.3 * Rms(held));
  EXPECT_LT(Rms(exact_b0), 0.15 * Rms(held));
  // And nothing is allocated per frame with the correctives learning and updating.
  EXPECT_EQ(learnt.allocations, 0);
  EXPECT_EQ(exact.allocations, 0);
}

// Our own face (known truth, the model exact, a random performance of 150 frames, noise on, depth
// alone): correctives on learn only the tracker's own misfit, and must not make it much worse.
TEST(CorrectivesInTheTracker, OurOwnFacesTrackNoWorse) {
  for (std::uint64_t identity : {13u}) {
    const FaceModel avatar = MakeAvatar(Generic(), identity);
    const std::vector<Weights> performance = RandomPerformance(identity, 150, 30.0);
    const bool lips = false;
    TrackerOptions on;
    on.correctives.basis_size = 48;
    const Tracked with = TrackWith(avatar, avatar, SyntheticCameraOptions{}, performance, on, lips);
    const Tracked without =
        TrackWith(avatar, avatar, SyntheticCameraOptions{}, performance, TrackerOptions{}, lips);
    ASSERT_TRUE(with.tracker && without.tracker);
    const LowerFaceScore a = ScoreLowerFace(performance, without.estimates, 0.02);
    const LowerFaceScore b = ScoreLowerFace(performance, with.estimates, 0.02);
    std::printf(
        "own face %llu (%s): RMSE / correlation %.4f / %.3f without correctives, %.4f / "
        "%.3f with (%d frames learnt)\n",
        static_cast<unsigned long long>(identity), lips ? "true lips" : "depth only", a.rmse,
        a.correlation, b.rmse, b.correlation, with.tracker->correctives().frames_learned());
    EXPECT_GT(with.tracker->correctives().frames_learned(), 120);
    EXPECT_LT(b.rmse, a.rmse + 0.01);
    EXPECT_GT(b.correlation, a.correlation - 0.02);
  }
}

}  // namespace
}  // namespace facecast::capture::face
