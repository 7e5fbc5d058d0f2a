#include "plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "facecast/shared/axis_ticks.h"
#include "facecast/shared/files.h"

namespace facecast::capture::strain::cli {
namespace {

constexpr int kWidth = 1100, kHeight = 600;
constexpr int kLeft = 80, kRight = 30, kTop = 50, kBottom = 90;

const cv::Scalar kColours[] = {{40, 40, 40},  {200, 90, 30},  {40, 160, 40},
                               {30, 30, 200}, {160, 60, 160}, {0, 150, 220}};

struct Frame {
  double x0, x1, y0, y1;
  cv::Point At(double x, double y) const {
    const double u = (x - x0) / (x1 - x0), v = (y - y0) / (y1 - y0);
    return {kLeft + static_cast<int>(u * (kWidth - kLeft - kRight)),
            kHeight - kBottom - static_cast<int>(v * (kHeight - kTop - kBottom))};
  }
};

void Text(cv::Mat* img, const std::string& s, cv::Point at, double scale = 0.5,
          const cv::Scalar& colour = {0, 0, 0}) {
  cv::putText(*img, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv::LINE_AA);
}

std::string Number(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g", v);
  return b;
}

// Draws the frame with grid lines and labels at `x_ticks` and `y_ticks` (NiceTicks of f's range:
// their ends are f's bounds); no x labels when `x_ticks` is empty (bar charts).
cv::Mat Axes(const Frame& f, const std::string& title, const std::string& x_label,
             const std::string& y_label, const std::vector<double>& x_ticks,
             const std::vector<double>& y_ticks) {
  cv::Mat img(kHeight, kWidth, CV_8UC3, cv::Scalar(255, 255, 255));
  Text(&img, title, {kLeft, 22}, 0.65);
  for (double y : y_ticks) {
    const cv::Point p = f.At(f.x0, y);
    cv::line(img, p, f.At(f.x1, y), {225, 225, 225}, 1);
    Text(&img, Number(y), {p.x - 60, p.y + 5}, 0.45);
  }
  for (double x : x_ticks) {
    const cv::Point q = f.At(x, f.y0);
    cv::line(img, q, f.At(x, f.y1), {235, 235, 235}, 1);
    Text(&img, Number(x), {q.x - 12, q.y + 20}, 0.45);
  }
  cv::rectangle(img, f.At(f.x0, f.y1), f.At(f.x1, f.y0), {0, 0, 0}, 1);
  Text(&img, x_label, {kWidth / 2 - 60, kHeight - kBottom + 45});
  Text(&img, y_label, {8, kTop - 6});
  return img;
}

// Widens [*lo, *hi] to its nice ticks and returns them.
std::vector<double> Widen(double* lo, double* hi) {
  std::vector<double> ticks = NiceTicks(*lo, *hi);
  *lo = ticks.front();
  *hi = ticks.back();
  return ticks;
}

void Legend(cv::Mat* img, const std::vector<std::string>& labels) {
  int y = kTop + 20;
  for (std::size_t i = 0; i < labels.size(); ++i, y += 20) {
    const cv::Scalar c = kColours[i % std::size(kColours)];
    cv::line(*img, {kWidth - kRight - 300, y - 5}, {kWidth - kRight - 270, y - 5}, c, 3);
    Text(img, labels[i], {kWidth - kRight - 262, y}, 0.45);
  }
}

Status Save(const std::filesystem::path& path, const cv::Mat& img) {
  std::vector<unsigned char> png;
  if (!cv::imencode(".png", img, png))
    return Status::Error(path.string() + ": PNG encoding failed");
  return WriteFileAtomically(
      path, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
}

}  // namespace

Status SaveLinePlot(const std::filesystem::path& path, const std::string& title,
                    const std::string& x_label, const std::string& y_label,
                    const std::vector<Series>& series) {
  Frame f{INFINITY, -INFINITY, INFINITY, -INFINITY};
  for (const auto& s : series) {
    for (double x : s.x) f.x0 = std::min(f.x0, x), f.x1 = std::max(f.x1, x);
    for (double y : s.y) f.y0 = std::min(f.y0, y), f.y1 = std::max(f.y1, y);
  }
  if (!(f.x1 > f.x0)) f.x1 = f.x0 + 1;
  if (!(f.y1 > f.y0)) f.y1 = f.y0 + 1;
  const std::vector<double> x_ticks = Widen(&f.x0, &f.x1), y_ticks = Widen(&f.y0, &f.y1);
  cv::Mat img = Axes(f, title, x_label, y_label, x_ticks, y_ticks);
  std::vector<std::string> labels;
  for (std::size_t i = 0; i < series.size(); ++i) {
    const cv::Scalar c = kColours[i % std::size(kColours)];
    std::vector<cv::Point> points;
    for (std::size_t k = 0; k < series[i].x.size(); ++k) {
      points.push_back(f.At(series[i].x[k], series[i].y[k]));
    }
    cv::polylines(img, points, false, c, i == 0 ? 2 : 1, cv::LINE_AA);
    labels.push_back(series[i].label);
  }
  Legend(&img, labels);
  return Save(path, img);
}

Status SaveBarPlot(const std::filesystem::path& path, const std::string& title,
                   const std::string& y_label, const std::vector<std::string>& categories,
                   const std::vector<Series>& series) {
  double top = 0;
  for (const auto& s : series) {
    for (double y : s.y) top = std::max(top, y);
  }
  Frame f{0, static_cast<double>(categories.size()), 0, top > 0 ? top * 1.05 : 1};
  const std::vector<double> y_ticks = Widen(&f.y0, &f.y1);
  cv::Mat img = Axes(f, title, "", y_label, {}, y_ticks);
  const double width = 0.8 / static_cast<double>(series.size());
  std::vector<std::string> labels;
  for (std::size_t s = 0; s < series.size(); ++s) {
    const cv::Scalar c = kColours[s % std::size(kColours)];
    for (std::size_t k = 0; k < categories.size() && k < series[s].y.size(); ++k) {
      const double x = static_cast<double>(k) + 0.1 + width * static_cast<double>(s);
      cv::rectangle(img, f.At(x, series[s].y[k]), f.At(x + width * 0.9, 0), c, cv::FILLED);
    }
    labels.push_back(series[s].label);
  }
  for (std::size_t k = 0; k < categories.size(); ++k) {
    const cv::Point p = f.At(static_cast<double>(k) + 0.1, 0);
    Text(&img, categories[k], {p.x, p.y + 18 + 16 * static_cast<int>(k % 2)}, 0.42);
  }
  Legend(&img, labels);
  return Save(path, img);
}

Status SaveHistogramPlot(const std::filesystem::path& path, const std::string& title,
                         const std::string& x_label, const std::vector<std::string>& labels,
                         const std::vector<std::vector<double>>& samples, int bins,
                         double max_value) {
  std::vector<Series> series;
  for (std::size_t s = 0; s < samples.size(); ++s) {
    Series h{labels[s], {}, {}};
    std::vector<double> counts(bins, 0.0);
    for (double v : samples[s]) {
      const int b = std::clamp(static_cast<int>(v / max_value * bins), 0, bins - 1);
      counts[b] += 1;
    }
    for (int b = 0; b < bins; ++b) {
      h.x.push_back((b + 0.5) * max_value / bins);
      h.y.push_back(samples[s].empty() ? 0 : counts[b] / static_cast<double>(samples[s].size()));
    }
    series.push_back(std::move(h));
  }
  return SaveLinePlot(path, title, x_label, "fraction of samples", series);
}

}  // namespace facecast::capture::strain::cli
