// The evaluation charts (capture/strain/cli/plot.cc): every chart a valid PNG of the documented
// size (their axis ticks: tests/shared/axis_ticks_test.cc).
#include "plot.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>

namespace facecast::capture::strain::cli {
namespace {

TEST(PlotFiles, EveryChartIsAPngOfTheDocumentedSize) {
  const std::filesystem::path dir = testing::TempDir();
  Series a{"a", {0, 1, 2, 3}, {0.1, 0.5, 0.3, 0.87}}, b{"b", {0, 1, 2, 3}, {0.2, 0.1, 0.6, 0.4}};
  ASSERT_TRUE(SaveLinePlot(dir / "line.png", "line", "t (s)", "x", {a, b}).ok());
  ASSERT_TRUE(SaveBarPlot(dir / "bar.png", "bars", "RMSE", {"p", "q", "r", "s"}, {a, b}).ok());
  ASSERT_TRUE(
      SaveHistogramPlot(dir / "hist.png", "hist", "error", {"a", "b"}, {a.y, b.y}, 10, 1.0).ok());
  for (const char* name : {"line.png", "bar.png", "hist.png"}) {
    const cv::Mat img = cv::imread((dir / name).string(), cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(img.empty()) << name;
    EXPECT_EQ(img.cols, 1100) << name;
    EXPECT_EQ(img.rows, 600) << name;
    EXPECT_EQ(img.channels(), 3) << name;
  }
  EXPECT_FALSE(SaveLinePlot(dir / "no" / "such" / "dir.png", "t", "x", "y", {a}).ok());
}

}  // namespace
}  // namespace facecast::capture::strain::cli
