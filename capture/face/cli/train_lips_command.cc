// facecast-capture train-lips: trains the lip landmark regressor on synthetic renders.
#include <algorithm>
#include <cstdio>
#include <functional>
#include <iterator>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <string>
#include <vector>

#include "command.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/lip_regressor.h"
#include "facecast/shared/files.h"
#include "facecast/shared/flags.h"

namespace facecast::capture::face {
namespace {

void PrintHeader() {
  std::printf("%-12s %-34s %16s %7s %6s %9s %6s %6s %7s %7s %8s %7s\n", "",
              "held-out set (visible + hidden)", "start -> result", "p90", "bias", "debiased",
              "conf", "found", "found:", "AUC", "hidden", "AUC");
  std::printf("%-12s %-34s %16s %7s %6s %9s %6s %6s %7s %7s %8s %7s\n", "", "", "px (mean)", "px",
              "px", "px", "mean", "%", "px", "fit<4px", "found %", "hidden");
}

void Report(const std::string& name, const std::string& set, const LipEvaluation& e) {
  std::printf("%-12s %-34s %6.2f -> %5.2f %7.2f %6.2f %9.2f %6.2f %6.1f %7.2f %7.2f %8.1f %7.2f\n",
              name.c_str(), set.c_str(), e.start_px, e.mean_px, e.p90_px, e.bias_px, e.debiased_px,
              e.confidence, 100.0 * e.found, e.found_mean_px, e.fit_auc, 100.0 * e.hidden_found,
              e.hidden_auc);
}

struct TrainLipsFlags {
  std::string out, plot;
  std::vector<std::string> heads, test_heads, baselines;
  std::int64_t images = 600, held_out = 150, stages = 4, near_stages = 0, head_images = 300,
               cells = LipFeatureOptions{}.cells;
  double ridge = LipTrainingOptions{}.ridge, occluded = 0.15, far = 0.15, varied = 1.0,
         patch_scale = LipTrainingOptions{}.first_patch_scale, lip_shapes = 0.0,
         expression_scale = 1.0, start_noise = LipDataOptions{}.weight_noise, near_starts = 0.0,
         bars = 0.0, near_ridge = LipTrainingOptions{}.near_ridge;
  bool held_out_near = false;
  bool plain = false, pixel_units = false, edge_verifier = false, near_verifier = false;
};

std::optional<int> ParseTrainLipsFlags(int argc, char** argv, TrainLipsFlags* f) {
  FlagParser flags(
      argv[0], "--out LIPS.sdm [options] | --baseline LIPS.sdm --test-head HEAD.glb ...",
      "Trains the supervised-descent lip landmark regressor on the project's own renders (random\n"
      "identity, expression and small pose jitter; skin tones, lip colours, skin textures,\n"
      "lighting, highlights and camera varied per image, capture/face/README.md) and reports it\n"
      "on held-out renders (identities not seen in training) in the avatars' own appearance and\n"
      "in varied appearance, each also with the lips hidden by an occluder: the landmark error\n"
      "(mean, 90th percentile), the mean confidence, the fraction found (confidence >= 0.5) and\n"
      "its error, and how well the confidence separates fits within 4 px from worse ones and\n"
      "visible lips from hidden ones (ROC AUC; 1 = perfect, 0.5 = chance).\n"
      "--head adds a textured real head of your own (any ARKit-named glTF, its lip landmarks\n"
      "defined on its own mouth and lip colour) to training; --test-head reports on one, held out. "
      "--baseline\n"
      "evaluates another regressor on the same renders; with --baseline and no --out nothing is\n"
      "trained.");
  flags.AddString("out", &f->out, "LIPS.sdm", "output regressor");
  flags.AddInt("images", &f->images, "N", "training renders (default 600; 3 start shapes each)");
  flags.AddInt("held-out", &f->held_out, "M",
               "held-out renders per set (default 150; as many again with the lips hidden)");
  flags.AddInt("stages", &f->stages, "K", "descent stages (default 4)");
  flags.AddInt("near-stages", &f->near_stages, "K",
               "stages of the near cascade, trained on the near starts alone (--near-starts) and "
               "used for starts as a tracker gives them (default 0: none)");
  flags.AddDouble(
      "near-ridge", &f->near_ridge, "R",
      "ridge penalty of the near cascade (default " + std::to_string(f->near_ridge) + ")");
  flags.AddBool("near-verifier", &f->near_verifier,
                "give the near cascade a verifier of its own, trained on each sample through the "
                "cascade its start calls for (default: the full cascade's judges its results)");
  flags.AddBool("edge-verifier", &f->edge_verifier,
                "the confidence from how the landmarks sit on the image's edges across the lip "
                "outline (the descriptor verifier then only says whether the lips are hidden)");
  flags.AddInt("cells", &f->cells, "C",
               "HOG cells per side of each landmark's patch (5 px each; default " +
                   std::to_string(f->cells) + ")");
  flags.AddDouble("first-patch-scale", &f->patch_scale, "S",
                  "patch spacing of the first stage, falling geometrically to 1 at the last "
                  "(coarse to fine; default " +
                      std::to_string(f->patch_scale) + ")");
  flags.AddDouble("lip-shapes", &f->lip_shapes, "F",
                  "fraction of training renders whose lips get a random shape (width, each lip's "
                  "height, protrusion, cupid's bow; default 0)");
  flags.AddDouble("expression-scale", &f->expression_scale, "K",
                  "scale each training render's lower-face expressions by a random factor in "
                  "[1, K] (default 1)");
  flags.AddDouble("start-noise", &f->start_noise, "W",
                  "training start shapes: the landmarks at the weights plus N(0, W) (default " +
                      std::to_string(f->start_noise) + ")");
  flags.AddDouble("near-starts", &f->near_starts, "F",
                  "fraction of training starts near the truth, as a tracker following the "
                  "previous frame gives them (default 0)");
  flags.AddDouble("barred-occluders", &f->bars, "F",
                  "of the occluded training renders, the fraction hidden by 2-5 bars at any angle "
                  "(fingers, a pen) instead of a blob (default 0)");
  flags.AddBool("held-out-near-starts", &f->held_out_near,
                "held-out starts near the truth, as a tracker gives them, predicted as the "
                "tracker does (through the near cascade where there is one; default: the "
                "training starts' spread, through the full cascade)");
  flags.AddBool("pixel-units", &f->pixel_units,
                "descriptors and steps in pixels, not relative to the start shape's size (as "
                "version-2 files)");
  flags.AddDouble("varied-fraction", &f->varied, "F",
                  "fraction of training renders in varied appearance (default 1; the others "
                  "the avatars' own)");
  flags.AddDouble("ridge", &f->ridge, "R",
                  "ridge penalty (default " + std::to_string(f->ridge) + ")");
  flags.AddString("plot", &f->plot, "PNG",
                  "also draw held-out examples, one row per set (start blue, result green, truth "
                  "red)");
  flags.AddBool("plain-appearance", &f->plain,
                "train on the avatars' own appearance only (no per-image skin, lips, texture)");
  flags.AddDouble("occluded", &f->occluded, "F",
                  "fraction of training renders with the lips occluded (default 0.15)");
  flags.AddDouble("far-starts", &f->far, "F",
                  "fraction of start shapes 8-16 px off, for the confidence (default 0.15)");
  flags.AddStringList("baseline", &f->baselines, "LIPS.sdm",
                      "also evaluate this regressor on the same held-out renders (repeatable; "
                      "reported by file name)");
  flags.AddStringList("head", &f->heads, "HEAD.glb",
                      "add renders of this glTF head (ARKit-named targets, its texture) to "
                      "training (repeatable)");
  flags.AddInt("head-images", &f->head_images, "N",
               "training renders per --head (default 300, varied appearance)");
  flags.AddStringList("test-head", &f->test_heads, "HEAD.glb",
                      "also report on held-out renders of this glTF head (repeatable)");
  if (auto exit = flags.Parse(argc, argv)) return exit;
  if (f->out.empty() && f->baselines.empty()) {
    std::fprintf(stderr, "%s: --out LIPS.sdm is required unless --baseline is given (see --help)\n",
                 argv[0]);
    return 2;
  }
  if (!(f->occluded >= 0 && f->occluded < 1) || !(f->far >= 0 && f->far < 1) ||
      !(f->varied >= 0 && f->varied <= 1) || !(f->lip_shapes >= 0 && f->lip_shapes <= 1) ||
      !(f->expression_scale >= 1 && f->expression_scale <= 4) ||
      !(f->start_noise >= 0 && f->start_noise <= 1) ||
      !(f->near_starts >= 0 && f->near_starts <= 1) || !(f->bars >= 0 && f->bars <= 1)) {
    std::fprintf(stderr,
                 "%s: --occluded and --far-starts are fractions in [0, 1), --varied-fraction and "
                 "--lip-shapes, --near-starts and --barred-occluders in [0, 1], --expression-scale "
                 "in [1, 4], "
                 "--start-noise in [0, 1]\n",
                 argv[0]);
    return 2;
  }
  if (f->near_stages > 0 && !(f->near_starts > 0)) {
    std::fprintf(stderr, "%s: --near-stages needs near starts to train on (--near-starts F > 0)\n",
                 argv[0]);
    return 2;
  }
  if (f->images < 10 || f->held_out < 1 || f->stages < 1 || f->stages > 16 || f->near_stages < 0 ||
      f->near_stages > 16 || !(f->near_ridge >= 0) || f->head_images < 1 || f->cells < 1 ||
      f->cells > 8 || !(f->patch_scale > 0 && f->patch_scale <= 10)) {
    std::fprintf(stderr,
                 "%s: --images >= 10, --held-out >= 1, --head-images >= 1, --stages in [1, 16], "
                 "--near-stages in [0, 16], --near-ridge >= 0, "
                 "--cells in [1, 8], --first-patch-scale in (0, 10] (see --help)\n",
                 argv[0]);
    return 2;
  }
  return std::nullopt;
}

Result<std::vector<LipHead>> LoadHeads(const FaceModel& generic,
                                       const std::vector<std::string>& paths) {
  std::vector<LipHead> heads;
  for (const std::string& path : paths) {
    Result<LipHead> head = LoadLipHead(generic, path);
    if (!head.ok()) return head.status();
    std::fprintf(stderr, "train-lips: %s: %d vertices%s, lip landmarks %s\n", path.c_str(),
                 head->model.neutral.vertex_count(), head->texture.empty() ? "" : ", textured",
                 head->landmarks_from == "geometry"
                     ? "defined on its mouth"
                     : "carried over from the generated face (no mouth opening found)");
    heads.push_back(std::move(*head));
  }
  return heads;
}

Result<std::unique_ptr<LipRegressor>> TrainRegressor(const TrainLipsFlags& f,
                                                     const FaceModel& generic,
                                                     const std::vector<LipHead>& heads) {
  LipDataOptions data;
  data.images = static_cast<int>(f.images);
  data.first_identity = 1000;
  data.vary_appearance = !f.plain;
  data.varied_fraction = f.varied;
  data.occluded_fraction = f.occluded;
  data.far_start_fraction = f.far;
  data.lip_shape_fraction = f.lip_shapes;
  data.weight_noise = f.start_noise;
  data.near_start_fraction = f.near_starts;
  data.barred_occluder_fraction = f.bars;
  data.max_expression_scale = f.expression_scale;
  std::fprintf(stderr, "train-lips: rendering %lld training images...\n",
               static_cast<long long>(f.images));
  auto train = RenderLipTrainingSamples(generic, data);
  for (std::size_t h = 0; h < heads.size(); ++h) {
    LipDataOptions head_data = data;
    head_data.images = static_cast<int>(f.head_images);
    head_data.first_identity = 2000 + 100 * h;
    head_data.vary_appearance = true;
    head_data.varied_fraction = 1.0;
    std::fprintf(stderr, "train-lips: rendering %lld training images of %s...\n",
                 static_cast<long long>(f.head_images), heads[h].name.c_str());
    auto more = RenderLipHeadSamples(heads[h], head_data);
    train.insert(train.end(), std::make_move_iterator(more.begin()),
                 std::make_move_iterator(more.end()));
  }
  LipTrainingOptions options;
  options.stages = static_cast<int>(f.stages);
  options.features.cells = static_cast<int>(f.cells);
  options.ridge = f.ridge;
  options.first_patch_scale = f.patch_scale;
  options.normalise_scale = !f.pixel_units;
  options.near_stages = static_cast<int>(f.near_stages);
  options.near_ridge = f.near_ridge;
  options.edge_verifier = f.edge_verifier;
  options.near_verifier = f.near_verifier;
  return LipRegressor::Train(train, options);
}

// A held-out set: renders with the lips visible, then as many with them hidden.
struct HeldOutSet {
  std::string name;
  std::vector<LipTrainingSample> samples;
};

std::vector<LipTrainingSample> WithHidden(
    const std::function<std::vector<LipTrainingSample>(const LipDataOptions&)>& render,
    LipDataOptions o) {
  auto samples = render(o);
  o.occluded_fraction = 1.0;
  auto hidden = render(o);
  samples.insert(samples.end(), std::make_move_iterator(hidden.begin()),
                 std::make_move_iterator(hidden.end()));
  return samples;
}

// Identities, heads' renders, lighting and noise not used in training.
std::vector<HeldOutSet> RenderHeldOut(const FaceModel& generic, std::int64_t images,
                                      bool near_starts, const std::vector<LipHead>& test_heads) {
  LipDataOptions test;
  test.near_start_fraction = near_starts ? 1.0 : 0.0;
  test.images = static_cast<int>(images);
  test.first_identity = 900000;
  test.starts_per_image = 1;
  auto generated = [&](const LipDataOptions& o) { return RenderLipTrainingSamples(generic, o); };
  std::vector<HeldOutSet> sets;
  sets.push_back({"own appearance", WithHidden(generated, test)});
  test.vary_appearance = true;
  sets.push_back({"varied appearance", WithHidden(generated, test)});
  for (const LipHead& head : test_heads) {
    auto rendered = [&](const LipDataOptions& o) { return RenderLipHeadSamples(head, o); };
    LipDataOptions own = test;
    own.vary_appearance = false;
    own.first_identity = 910000;
    sets.push_back({head.name, WithHidden(rendered, own)});
    own.vary_appearance = true;
    own.first_identity = 920000;
    sets.push_back({head.name + " varied", WithHidden(rendered, own)});
  }
  return sets;
}

void ReportSets(const std::string& name, LipRegressor& reg, const std::vector<HeldOutSet>& sets) {
  for (const HeldOutSet& set : sets) Report(name, set.name, EvaluateLipRegressor(reg, set.samples));
}

// --plot: one row per held-out set, six visible examples each (the mouth, 120 x 90 pixels around
// the true landmarks, drawn twice the size), start blue, result green, truth red, the set's name in
// the first tile.
Status WriteExampleSheet(const std::string& path, LipRegressor& reg,
                         const std::vector<HeldOutSet>& sets) {
  std::vector<Eigen::Vector2f> predicted;
  std::vector<cv::Mat> rows;
  for (const HeldOutSet& set : sets) {
    std::vector<cv::Mat> tiles;
    for (std::size_t i = 0; i < set.samples.size() && tiles.size() < 6; ++i) {
      const LipTrainingSample& s = set.samples[i];
      if (s.lips_hidden) continue;
      cv::Mat image;
      cv::resize(s.color, image, cv::Size(), 2.0, 2.0, cv::INTER_NEAREST);
      reg.Predict(s.color, s.start, &predicted,
                  s.near_start ? LipStart::kTracked : LipStart::kUnknown);
      Eigen::Vector2f centre = Eigen::Vector2f::Zero();
      // Pixel centres are at integer coordinates: pixel p is drawn over [2p, 2p + 2).
      auto at = [](const Eigen::Vector2f& p) {
        return cv::Point(static_cast<int>(std::lround(2.0f * p.x() + 0.5f)),
                         static_cast<int>(std::lround(2.0f * p.y() + 0.5f)));
      };
      for (std::size_t k = 0; k < predicted.size(); ++k) {
        centre += s.truth[k] / static_cast<float>(s.truth.size());
        cv::circle(image, at(s.start[k]), 2, {255, 0, 0}, -1);
        cv::circle(image, at(s.truth[k]), 3, {0, 0, 255}, 1);
        cv::circle(image, at(predicted[k]), 2, {0, 255, 0}, -1);
      }
      const int x = std::clamp(2 * static_cast<int>(centre.x()) - 120, 0, image.cols - 240);
      const int y = std::clamp(2 * static_cast<int>(centre.y()) - 90, 0, image.rows - 180);
      tiles.push_back(image(cv::Rect(x, y, 240, 180)).clone());
    }
    if (tiles.empty()) continue;
    while (tiles.size() < 6) tiles.push_back(cv::Mat::zeros(180, 240, CV_8UC3));
    cv::putText(tiles[0], set.name, {4, 16}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {255, 255, 255}, 1,
                cv::LINE_AA);
    cv::Mat row;
    cv::hconcat(tiles, row);
    rows.push_back(row);
  }
  if (rows.empty()) return Status::Error("--plot: no held-out examples to draw");
  cv::Mat sheet;
  cv::vconcat(rows, sheet);
  std::vector<unsigned char> png;
  cv::imencode(".png", sheet, png);
  return WriteFileAtomically(path, std::string(png.begin(), png.end()));
}

int Fail(const char* program, const std::string& message) {
  std::fprintf(stderr, "%s: %s\n", program, message.c_str());
  return 1;
}

int RunTrainLips(int argc, char** argv) {
  TrainLipsFlags f;
  if (auto exit = ParseTrainLipsFlags(argc, argv, &f)) return *exit;
  const FaceModel generic = GenerateFaceModel();
  Result<std::vector<LipHead>> heads = LoadHeads(generic, f.heads);
  if (!heads.ok()) return Fail(argv[0], heads.message());
  Result<std::vector<LipHead>> test_heads = LoadHeads(generic, f.test_heads);
  if (!test_heads.ok()) return Fail(argv[0], test_heads.message());
  std::vector<std::unique_ptr<LipRegressor>> bases;
  for (const std::string& path : f.baselines) {
    Result<std::unique_ptr<LipRegressor>> loaded = LipRegressor::Load(path);
    if (!loaded.ok()) return Fail(argv[0], loaded.message());
    bases.push_back(std::move(*loaded));
  }
  std::unique_ptr<LipRegressor> trained;
  if (!f.out.empty()) {
    Result<std::unique_ptr<LipRegressor>> reg = TrainRegressor(f, generic, *heads);
    if (!reg.ok()) return Fail(argv[0], reg.message());
    trained = std::move(*reg);
  }
  std::fprintf(stderr, "train-lips: rendering the held-out sets...\n");
  const std::vector<HeldOutSet> sets =
      RenderHeldOut(generic, f.held_out, f.held_out_near, *test_heads);
  std::printf(
      "held-out renders: %lld per set with the lips visible and as many hidden; landmark error "
      "start -> result, confidence\n",
      static_cast<long long>(f.held_out));
  PrintHeader();
  for (std::size_t b = 0; b < bases.size(); ++b)
    ReportSets(std::filesystem::path(f.baselines[b]).stem().string(), *bases[b], sets);
  if (trained) ReportSets("trained", *trained, sets);
  LipRegressor& shown = trained ? *trained : *bases.front();
  Status s = f.plot.empty() ? Status::Ok() : WriteExampleSheet(f.plot, shown, sets);
  if (s.ok() && !f.plot.empty()) std::fprintf(stderr, "train-lips: wrote %s\n", f.plot.c_str());
  if (s.ok() && trained) s = trained->Save(f.out);
  if (!s.ok()) return Fail(argv[0], s.message());
  if (trained) std::fprintf(stderr, "train-lips: wrote %s\n", f.out.c_str());
  return 0;
}

const CommandRegistration kTrainLips{
    {"train-lips", "train the lip landmark regressor on synthetic renders", &RunTrainLips}};

}  // namespace
}  // namespace facecast::capture::face
