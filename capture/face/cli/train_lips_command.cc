// facecast-capture train-lips: trains the lip landmark regressor on synthetic renders.
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "command.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/lip_regressor.h"
#include "facecast/shared/files.h"
#include "facecast/shared/flags.h"

namespace facecast::capture::face {
namespace {

int RunTrainLips(int argc, char** argv) {
  std::string out, plot;
  std::int64_t images = 600, held_out = 150, stages = 4;
  FlagParser flags(
      argv[0], "--out LIPS.sdm [options]",
      "Trains the supervised-descent lip landmark regressor on the project's own renders (random\n"
      "identity, expression, lighting, noise and small pose jitter) and reports its landmark "
      "error\n"
      "in pixels on held-out renders (identities not seen in training).");
  flags.AddString("out", &out, "LIPS.sdm", "output regressor", FlagParser::kRequired);
  flags.AddInt("images", &images, "N", "training renders (default 600; 3 start shapes each)");
  flags.AddInt("held-out", &held_out, "M", "held-out renders (default 150)");
  flags.AddInt("stages", &stages, "K", "descent stages (default 4)");
  double ridge = LipTrainingOptions{}.ridge;
  flags.AddDouble("ridge", &ridge, "R", "ridge penalty (default " + std::to_string(ridge) + ")");
  flags.AddString("plot", &plot, "PNG",
                  "also draw held-out examples (start blue, result green, truth red)");
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  if (images < 10 || held_out < 1 || stages < 1 || stages > 16) {
    std::fprintf(stderr, "%s: --images >= 10, --held-out >= 1, --stages in [1, 16] (see --help)\n",
                 argv[0]);
    return 2;
  }
  const FaceModel generic = GenerateFaceModel();
  LipDataOptions data;
  data.images = static_cast<int>(images);
  data.first_identity = 1000;
  std::fprintf(stderr, "train-lips: rendering %lld training images...\n",
               static_cast<long long>(images));
  const auto train = RenderLipTrainingSamples(generic, data);
  LipTrainingOptions options;
  options.stages = static_cast<int>(stages);
  options.ridge = ridge;
  Result<std::unique_ptr<LipRegressor>> reg = LipRegressor::Train(train, options);
  if (!reg.ok()) {
    std::fprintf(stderr, "%s: %s\n", argv[0], reg.message().c_str());
    return 1;
  }
  LipDataOptions test = data;
  test.images = static_cast<int>(held_out);
  test.first_identity = 900000;  // Identities, lighting and noise not used in training.
  test.starts_per_image = 1;
  const auto held = RenderLipTrainingSamples(generic, test);
  double before = 0.0, after = 0.0;
  std::vector<Eigen::Vector2f> predicted;
  for (const auto& s : held) {
    (*reg)->Predict(s.color, s.start, &predicted);
    before += MeanLandmarkError(s.start, s.truth);
    after += MeanLandmarkError(predicted, s.truth);
  }
  std::fprintf(stderr,
               "train-lips: held-out (%zu renders): mean landmark error %.2f px at the start shape "
               "-> %.2f px\n",
               held.size(), before / held.size(), after / held.size());
  if (!plot.empty()) {
    std::vector<cv::Mat> tiles;
    for (std::size_t i = 0; i < held.size() && i < 6; ++i) {
      cv::Mat tile = held[i].color.clone();
      (*reg)->Predict(held[i].color, held[i].start, &predicted);
      for (std::size_t k = 0; k < predicted.size(); ++k) {
        cv::circle(tile,
                   {static_cast<int>(held[i].start[k].x()), static_cast<int>(held[i].start[k].y())},
                   1, {255, 0, 0}, -1);
        cv::circle(tile,
                   {static_cast<int>(held[i].truth[k].x()), static_cast<int>(held[i].truth[k].y())},
                   2, {0, 0, 255}, 1);
        cv::circle(tile, {static_cast<int>(predicted[k].x()), static_cast<int>(predicted[k].y())},
                   1, {0, 255, 0}, -1);
      }
      tiles.push_back(tile(cv::Rect(60, 60, 200, 150)).clone());
    }
    cv::Mat sheet;
    cv::hconcat(tiles, sheet);
    std::vector<unsigned char> png;
    cv::imencode(".png", sheet, png);
    if (Status s = WriteFileAtomically(plot, std::string(png.begin(), png.end())); !s.ok()) {
      std::fprintf(stderr, "%s: %s\n", argv[0], s.message().c_str());
      return 1;
    }
  }
  if (Status s = (*reg)->Save(out); !s.ok()) {
    std::fprintf(stderr, "%s: %s\n", argv[0], s.message().c_str());
    return 1;
  }
  std::fprintf(stderr, "train-lips: wrote %s\n", out.c_str());
  return 0;
}

const CommandRegistration kTrainLips{
    {"train-lips", "train the lip landmark regressor on synthetic renders", &RunTrainLips}};

}  // namespace
}  // namespace facecast::capture::face
