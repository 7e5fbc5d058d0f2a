// The lip landmarks defined on a head's own geometry and albedo (lip_landmarks.h).
// Known truth first: the generated face, whose 18 landmarks the generator places by construction
// (face_generator.cc: the corners at the slit's ends, the inner contour on the lip line, the outer
// contour 8.5 mm above and 10.5 mm below it at the end of its lip colour). Then the real facecap
// heads (../shared/assets-ref, FACECAST_ASSETS_REF; skipped without it), against cues the
// definition does not read: the mouth's opening in a render with the jaw open (the depth image)
// for the corners and the lip line, and facecap_head_generic_mit's texture, which shows its lips,
// for the outer contour the shape alone gives an untextured head.
#include "facecast/capture/face/lip_landmarks.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "face_test_util.h"
#include "facecast/capture/face/gltf_avatar.h"
#include "facecast/capture/face/landmark_transfer.h"
#include "facecast/capture/face/synthetic_camera.h"

namespace facecast::capture::face {
namespace {

namespace fs = std::filesystem;

constexpr double kMm = 1000.0;

TEST(LipLandmarks, TheGeneratedFacesLandmarksAsTheGeneratorPlacesThem) {
  const FaceModel& face = Generic();
  const MouthGeometry m = GeneratedMouth();
  Result<LipLandmarks> found = FindLipLandmarks(face);
  ASSERT_TRUE(found.ok()) << found.message();
  ASSERT_EQ(found->vertices.size(), 18u);
  EXPECT_FALSE(found->from_opening) << "the generated mouth is a slit of coincident pairs";
  EXPECT_EQ(found->outer_from_colour, 10) << "the generated lips are coloured";
  // The generator's construction, in the model frame (its head frame is the model's axes).
  std::vector<Eigen::Vector2f> target = {{m.corner_x, m.line_y}, {-m.corner_x, m.line_y}};
  for (float f : {-0.6f, -0.3f, 0.0f, 0.3f, 0.6f})
    target.emplace_back(f * m.corner_x, m.line_y + 0.0085f);
  for (float f : {-0.6f, -0.3f, 0.0f, 0.3f, 0.6f})
    target.emplace_back(f * m.corner_x, m.line_y - 0.0105f);
  for (int k = 0; k < 2; ++k) {
    for (float f : {-0.5f, 0.0f, 0.5f}) target.emplace_back(f * m.corner_x, m.line_y);
  }
  double worst_outer = 0.0, worst_line = 0.0;
  for (int l = 0; l < 18; ++l) {
    const double mm = kMm * (found->points[l].head<2>() - target[l]).norm();
    const bool outer = l >= 2 && l <= 11;
    (outer ? worst_outer : worst_line) = std::max(outer ? worst_outer : worst_line, mm);
    // The surface points are where the points say.
    EXPECT_LT(kMm * (found->surface[l].At(face.neutral.positions) - found->points[l]).norm(), 1e-3);
  }
  std::printf(
      "generated mean face: corners and lip line within %.2f mm, outer contour within %.2f "
      "mm of the generator's construction\n",
      worst_line, worst_outer);
  EXPECT_LT(worst_line, 0.1);
  EXPECT_LT(worst_outer, 1.0);
  // The corners and the lip line are the generator's own vertices, the upper rows' copies on the
  // upper lip.
  for (int l : {0, 1, 12, 13, 14, 15, 16, 17})
    EXPECT_EQ(found->vertices[l], face.landmarks[l]) << l;
}

TEST(LipLandmarks, GeneratedPeopleKeepTheirLandmarks) {
  // Other people: their shape and the lip colour move with the identity; the generator's vertices
  // are the truth (the outer contour's are the nearest vertices to its construction, rows 3-4 mm
  // apart, so the defined points sit up to ~2 mm from them by quantisation alone).
  for (std::uint64_t identity : {3u, 12u}) {
    const FaceModel person = MakeAvatar(Generic(), identity, true);
    Result<LipLandmarks> found = FindLipLandmarks(person);
    ASSERT_TRUE(found.ok()) << found.message();
    double mean_mm = 0.0, worst_mm = 0.0;
    int same = 0;
    for (int l = 0; l < 18; ++l) {
      const double mm =
          kMm * (found->points[l] - person.neutral.positions[person.landmarks[l]]).norm();
      mean_mm += mm / 18.0;
      worst_mm = std::max(worst_mm, mm);
      same += found->vertices[l] == person.landmarks[l];
    }
    std::printf(
        "identity %llu: defined points %.2f mm from the generator's landmarks on average, "
        "worst %.2f mm; %d of 18 the same vertex\n",
        static_cast<unsigned long long>(identity), mean_mm, worst_mm, same);
    EXPECT_LT(mean_mm, 2.0);
    EXPECT_LT(worst_mm, 3.0);
    // The corners are the slit's ends whatever the shape (the generator picks the rest on the mean
    // face, so a person's x along the row can put another vertex nearest).
    for (int l : {0, 1}) EXPECT_EQ(found->vertices[l], person.landmarks[l]) << identity << " " << l;
  }
}

TEST(LipLandmarks, SaysWhatIsMissing) {
  // The generated face with its lip line welded shut (each lower copy replaced by its upper twin):
  // no opening, no coincident pairs.
  FaceModel shut = Generic();
  std::vector<std::uint32_t> same(shut.neutral.positions.size());
  for (std::size_t v = 0; v < same.size(); ++v) same[v] = static_cast<std::uint32_t>(v);
  for (std::size_t a = 0; a < same.size(); ++a) {
    if (shut.parts[a] != VertexPart::kLowerLip) continue;
    for (std::size_t b = 0; b < same.size(); ++b) {
      if (b != a && shut.neutral.positions[b] == shut.neutral.positions[a]) same[a] = b;
    }
  }
  for (auto& i : shut.neutral.indices) i = same[i];
  Result<LipLandmarks> found = FindLipLandmarks(shut);
  ASSERT_FALSE(found.ok());
  EXPECT_NE(found.message().find("no mouth opening"), std::string::npos) << found.message();
  FaceModel empty;
  EXPECT_FALSE(FindLipLandmarks(empty).ok());
}

fs::path Facecap(const char* file) {
  if (AssetsRef().empty()) return {};
  const fs::path path = AssetsRef() / "gltf/facecap" / file;
  return fs::exists(path) ? path : fs::path();
}

// Where the mouth is open: the pixels around the mouth whose depth went back by more than 5 mm
// (or to none) when the jaw opened, grown from the mouth centre's pixel; the skin beside the
// corners hardly moves, so the region ends where the lips meet.
cv::Mat OpeningMask(const RgbdFrame& closed, const RgbdFrame& open, const cv::Point& centre) {
  cv::Mat deeper(open.depth.size(), CV_8U, cv::Scalar(0));
  for (int y = 0; y < deeper.rows; ++y) {
    for (int x = 0; x < deeper.cols; ++x) {
      const int before = closed.depth.at<std::uint16_t>(y, x),
                after = open.depth.at<std::uint16_t>(y, x);
      deeper.at<std::uint8_t>(y, x) = before > 0 && (after == 0 || after > before + 5) ? 255 : 0;
    }
  }
  // Without the one-pixel streaks where the lower lip's edge slid down over the skin.
  cv::morphologyEx(deeper, deeper, cv::MORPH_OPEN, cv::Mat::ones(3, 3, CV_8U));
  if (deeper.at<std::uint8_t>(centre) == 0) return cv::Mat();
  cv::Mat mask = cv::Mat::zeros(deeper.rows + 2, deeper.cols + 2, CV_8U);
  cv::floodFill(deeper, mask, centre, cv::Scalar(128), nullptr, cv::Scalar(), cv::Scalar(),
                4 | cv::FLOODFILL_MASK_ONLY | (255 << 8));
  return mask(cv::Rect(1, 1, deeper.cols, deeper.rows)).clone();
}

struct OpeningFigures {
  double corner_px = 0.0;  // Mean of the two corners' distance to the opening's ends.
  double line_px = 0.0;    // Mean of the midline lip line's distance to the opening's edges.
};

// Renders `rig` with the jaw open and compares landmarks 0, 1 (the corners), 13 and 16 (the lip
// line at the middle) with the opening's extremes; draws the overlay into `png` when given.
OpeningFigures CheckOpening(const FaceModel& rig, const std::vector<std::int32_t>& marks,
                            const cv::Mat& texture) {
  SyntheticCamera camera(rig, Clean());
  if (!texture.empty()) camera.SetTexture(texture);
  std::array<float, kChannelCount> w{};
  w[*ChannelIndex("jawOpen")] = 0.35f;
  RgbdFrame closed, frame;
  camera.Render({}, Eigen::Isometry3f::Identity(), 0.0, &closed);
  camera.Render(w, Eigen::Isometry3f::Identity(), 0.0, &frame);
  const CameraIntrinsics& k = camera.intrinsics();
  auto project = [&](const Eigen::Vector3f& model) {
    const Eigen::Vector3f p = camera.CameraFromModel() * model;
    return Eigen::Vector2f(static_cast<float>(k.fx * p.x() / p.z() + k.cx),
                           static_cast<float>(k.fy * p.y() / p.z() + k.cy));
  };
  const std::vector<Eigen::Vector3f>& x = camera.vertices();
  const Eigen::Vector2f upper = project(x[marks[13]]), lower = project(x[marks[16]]);
  const Eigen::Vector2f mid = 0.5f * (upper + lower);
  const cv::Point centre(static_cast<int>(std::lround(mid.x())),
                         static_cast<int>(std::lround(mid.y())));
  const cv::Mat open = OpeningMask(closed, frame, centre);
  OpeningFigures fig;
  if (open.empty()) {
    ADD_FAILURE() << "the mouth centre's pixel is not in the opening";
    return fig;
  }
  std::vector<cv::Point> pixels;
  cv::findNonZero(open, pixels);
  // Each corner against the opening's end on its own rows (+-2 px): the extreme column there.
  auto end_distance = [&](const Eigen::Vector2f& corner, int side) {
    int extreme = side > 0 ? -1 : open.cols;
    for (const cv::Point& p : pixels) {
      if (std::abs(p.y - corner.y()) > 2.0f) continue;
      extreme = side > 0 ? std::max(extreme, p.x) : std::min(extreme, p.x);
    }
    if (extreme < 0 || extreme >= open.cols) return 1e9;
    return static_cast<double>(std::abs(extreme + 0.5f * side - corner.x()));
  };
  int top = centre.y, bottom = centre.y;
  while (top > 0 && open.at<std::uint8_t>(top - 1, centre.x)) --top;
  while (bottom + 1 < open.rows && open.at<std::uint8_t>(bottom + 1, centre.x)) ++bottom;
  // Each corner against the end on its own side of the image.
  const Eigen::Vector2f c0 = project(x[marks[0]]), c1 = project(x[marks[1]]);
  fig.corner_px = 0.5 * (end_distance(c0, c0.x() > c1.x() ? 1 : -1) +
                         end_distance(c1, c0.x() > c1.x() ? -1 : 1));
  fig.line_px = 0.5 * (std::abs(upper.y() - (top - 0.5f)) + std::abs(lower.y() - (bottom + 0.5f)));
  return fig;
}

// The lip colour's edges in the rendered image along the midline, found from the pixels alone: the
// head rendered as its albedo (ambient light only); the column through the mouth centre, from the
// darkest pixel near it (the line between the lips) up and down to where the grey level has come
// 80 % of the way from the lip's level (5-8 px off that line) to the skin's (24-27 px off).
// Returns the rows of the upper and lower edge and every vertex's pixel in that render.
struct ImageEdges {
  double upper_row = 0.0, lower_row = 0.0;
  std::vector<Eigen::Vector2f> pixels;  // Every vertex, projected.
};
ImageEdges ImageLipEdges(const FaceModel& rig, const cv::Mat& texture) {
  SyntheticCameraOptions o = Clean();
  o.ambient = 1.0;
  o.diffuse = 0.0;
  SyntheticCamera camera(rig, o);
  camera.SetTexture(texture);
  RgbdFrame frame;
  camera.Render({}, Eigen::Isometry3f::Identity(), 0.0, &frame);
  cv::Mat grey;
  cv::cvtColor(frame.color, grey, cv::COLOR_BGR2GRAY);
  const CameraIntrinsics& k = camera.intrinsics();
  ImageEdges e;
  auto project = [&](const Eigen::Vector3f& model) {
    const Eigen::Vector3f p = camera.CameraFromModel() * model;
    return Eigen::Vector2f(static_cast<float>(k.fx * p.x() / p.z() + k.cx),
                           static_cast<float>(k.fy * p.y() / p.z() + k.cy));
  };
  for (const Eigen::Vector3f& v : camera.vertices()) e.pixels.push_back(project(v));
  const Eigen::Vector2f centre = project(MouthCentre(rig));
  const int x = static_cast<int>(std::lround(centre.x()));
  auto level = [&](int y) { return static_cast<double>(grey.at<std::uint8_t>(y, x)); };
  const int near = static_cast<int>(std::lround(centre.y()));
  int y0 = near;
  for (int y = near - 8; y <= near + 8; ++y) {
    if (level(y) < level(y0)) y0 = y;
  }
  auto edge = [&](int step) {
    double lip = 0.0, skin = 0.0;
    for (int d = 5; d <= 8; ++d) lip += level(y0 + d * step) / 4.0;
    for (int d = 24; d <= 27; ++d) skin += level(y0 + d * step) / 4.0;
    const double at = lip + 0.8 * (skin - lip);
    for (int d = 6; d < 24; ++d) {
      const double a = level(y0 + (d - 1) * step), b = level(y0 + d * step);
      if ((b - at) * (skin - lip) >= 0.0)
        return y0 + step * ((d - 1) + (b != a ? (at - a) / (b - a) : 0.0));
    }
    return static_cast<double>(y0 + 24 * step);
  };
  e.upper_row = edge(-1);
  e.lower_row = edge(+1);
  return e;
}

// The overlay people would rather see: the head's neutral render at 4x, the geometric landmarks
// green, the transferred ones blue. Written into the build tree only (derived from assets-ref:
// never into the project).
void DrawOverlay(const FaceModel& rig, const cv::Mat& texture, const std::vector<std::int32_t>& a,
                 const std::vector<std::int32_t>& b, const fs::path& png) {
  SyntheticCamera camera(rig, Clean());
  if (!texture.empty()) camera.SetTexture(texture);
  RgbdFrame frame;
  camera.Render({}, Eigen::Isometry3f::Identity(), 0.0, &frame);
  constexpr int kScale = 4;
  cv::Mat big;
  cv::resize(frame.color, big, cv::Size(), kScale, kScale, cv::INTER_CUBIC);
  const CameraIntrinsics& k = camera.intrinsics();
  auto pixel = [&](int v) {
    const Eigen::Vector3f p = camera.CameraFromModel() * camera.vertices()[v];
    return cv::Point2f(static_cast<float>(kScale * (k.fx * p.x() / p.z() + k.cx + 0.5) - 0.5),
                       static_cast<float>(kScale * (k.fy * p.y() / p.z() + k.cy + 0.5) - 0.5));
  };
  for (std::size_t l = 0; l < a.size(); ++l) {
    cv::circle(big, pixel(b[l]), 5, cv::Scalar(255, 90, 0), 2, cv::LINE_AA);
    cv::circle(big, pixel(a[l]), 5, cv::Scalar(0, 210, 0), 2, cv::LINE_AA);
  }
  fs::create_directories(png.parent_path());
  cv::imwrite(png.string(), big);
}

TEST(LipLandmarks, RealHeadsAgainstTheirOpeningAndTexture) {
  int tested = 0;
  for (const char* file : {"facecap_plain.glb", "facecap_head_generic_mit.glb"}) {
    const fs::path path = Facecap(file);
    if (path.empty()) continue;
    Result<GltfHead> head = LoadGltfHead(path);
    ASSERT_TRUE(head.ok()) << head.message();
    Result<LipLandmarks> found = FindLipLandmarks(head->model, head->texture);
    ASSERT_TRUE(found.ok()) << file << ": " << found.message();
    EXPECT_TRUE(found->from_opening) << file << " is modelled with its lips apart";
    Result<std::vector<std::int32_t>> transferred = TransferLipLandmarks(Generic(), head->model);
    ASSERT_TRUE(transferred.ok()) << transferred.message();
    const OpeningFigures now = CheckOpening(head->model, found->vertices, head->texture);
    const OpeningFigures before = CheckOpening(head->model, *transferred, head->texture);
    std::printf(
        "%s, jaw open: corners %.1f px from the opening's ends (transferred %.1f), lip "
        "line %.1f px from its edges at the middle (transferred %.1f)\n",
        file, now.corner_px, before.corner_px, now.line_px, before.line_px);
    // Measured 1.7 / 4.4 px (the mit head's opening also spreads below its corners as the jaw
    // opens) and 0.4 / 0.9 px; the transferred corners lie 9.4 px beyond the opening's ends.
    EXPECT_LT(now.corner_px, 6.0);
    EXPECT_LT(now.line_px, 2.0);
    EXPECT_LT(now.corner_px, 0.7 * before.corner_px);
    EXPECT_LT(now.line_px, before.line_px);
    DrawOverlay(head->model, head->texture, found->vertices, *transferred,
                fs::path(FACECAST_TEST_BIN_DIR) / ".." / "lip_landmarks" /
                    (fs::path(file).stem().string() + ".png"));
    if (!head->texture.empty()) {
      // The texture shows the lips: the colour gives the outer contour; the shape alone (what an
      // untextured head gets) must land near it.
      EXPECT_EQ(found->outer_from_colour, 10) << file;
      const ImageEdges edges = ImageLipEdges(head->model, head->texture);
      auto off = [&](const std::vector<std::int32_t>& marks, int l, double row) {
        return std::abs(edges.pixels[marks[l]].y() - row);
      };
      const double upper_now = off(found->vertices, 4, edges.upper_row),
                   lower_now = off(found->vertices, 9, edges.lower_row),
                   upper_before = off(*transferred, 4, edges.upper_row),
                   lower_before = off(*transferred, 9, edges.lower_row);
      std::printf(
          "%s: the rendered lip colour's edges on the midline are %.1f px (upper) and %.1f "
          "px (lower) from landmarks 4 and 9 (transferred %.1f and %.1f px)\n",
          file, upper_now, lower_now, upper_before, lower_before);
      // The lower lip's colour stands out in the image (about 111 against 137 grey levels); the
      // upper lip's hardly does on the midline (123 against 126), so its edge there is only shown.
      EXPECT_LT(lower_now, 3.0);
      EXPECT_LT(lower_now, 0.5 * lower_before);
      FaceModel bare = head->model;
      Result<LipLandmarks> shape = FindLipLandmarks(bare);
      ASSERT_TRUE(shape.ok()) << shape.message();
      EXPECT_EQ(shape->outer_from_colour, 0);
      double upper = 0.0, lower = 0.0;
      for (int l = 2; l <= 11; ++l) {
        const double mm = kMm * (shape->points[l] - found->points[l]).norm();
        (l <= 6 ? upper : lower) += mm / 5.0;
      }
      std::printf(
          "%s: the shape's outer contour is %.2f mm (upper) and %.2f mm (lower) from the "
          "texture's on average\n",
          file, upper, lower);
      EXPECT_LT(upper, 1.5);  // Measured 0.94 and 1.33 mm.
      EXPECT_LT(lower, 2.0);
    }
    ++tested;
  }
  if (tested == 0) GTEST_SKIP() << "FACECAST_ASSETS_REF/gltf/facecap not found";
}

}  // namespace
}  // namespace facecast::capture::face
