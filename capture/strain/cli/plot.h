// Small PNG charts for the evaluation (OpenCV drawing), written atomically; axis ticks from
// facecast/shared/axis_ticks.h.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "facecast/shared/status.h"

namespace facecast::capture::strain::cli {

struct Series {
  std::string label;
  std::vector<double> x;
  std::vector<double> y;
};

Status SaveLinePlot(const std::filesystem::path& path, const std::string& title,
                    const std::string& x_label, const std::string& y_label,
                    const std::vector<Series>& series);
// One group of bars per category; series[s].y[c] is the bar of series s in category c.
Status SaveBarPlot(const std::filesystem::path& path, const std::string& title,
                   const std::string& y_label, const std::vector<std::string>& categories,
                   const std::vector<Series>& series);
// Histograms (fraction of samples per bin) of each sample set, over [0, max_value].
Status SaveHistogramPlot(const std::filesystem::path& path, const std::string& title,
                         const std::string& x_label, const std::vector<std::string>& labels,
                         const std::vector<std::vector<double>>& samples, int bins,
                         double max_value);

}  // namespace facecast::capture::strain::cli
