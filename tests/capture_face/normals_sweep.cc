// The samples' normals on the true rigs (capture/face/README.md, "Measured": the tables of neutral,
// linear and exact normals): each facecap head (or our own generated person K, "avatarK")
// rendered through the headset performing a Live Link take (default the range-of-motion take) and
// tracked with itself by every variant on the same renders, depth alone
// (linearisation_measure.h, the measurement the slow true_rig_rom_test asserts on).
//
//   capture_face_normals_sweep [--variants LIST] [--heads LIST] [--seeds LIST] [--take CSV|neutral]
//       [--frames N] [--activity A] [--windows] [--assets DIR]
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "facecast/capture/face/face_generator.h"
#include "facecast/shared/arkit_curves.h"
#include "facecast/shared/flags.h"
#include "facecast/shared/log.h"
#include "linearisation_measure.h"
#include "sweep_tool.h"

int main(int argc, char** argv) {
  using namespace facecast;
  using namespace facecast::capture::face;
  using namespace facecast::capture::face::linearisation_test;
  using sweep_tool::Split;
  std::string variant_spec = "neutral;linear;exact",
              heads = "facecap_plain.glb,facecap_head_generic_mit.glb", seeds = "6",
              take = "alex_rom_3.csv", assets;
  std::int64_t frames_flag = 0;
  double activity = 0.35;
  bool windows = false;
  facecast::FlagParser flags(
      "capture_face_normals_sweep",
      "[--variants LIST] [--heads LIST] [--seeds LIST] [--take CSV|neutral] [--frames N] "
      "[--activity A] [--windows] [--assets DIR]",
      "The depth samples' normals on the true rigs: each head rendered through the headset "
      "performing the take (wearing SEED) and tracked with itself, depth alone, by every variant "
      "on the same renders. Prints per head, wearing and variant: RMSE and mean correlation, the "
      "frame residual, the pose error, how far the normals turn and how far the linear model is "
      "off. Skips (exit 0, with a message) when the assets folder is absent.");
  flags.AddString(
      "variants", &variant_spec, "LIST",
      "';'-separated TrackerOptions::sample_normals values (neutral, linear, exact), "
      "each optionally '+corr' (correctives on, 48 modes); default neutral;linear;exact");
  flags.AddString("heads", &heads, "LIST",
                  "comma-separated .glb files in ASSETS/gltf/facecap, or avatarK (our generated "
                  "person K performing a random take); default both facecap heads");
  flags.AddString("seeds", &seeds, "LIST", "comma-separated wearings (default 6)");
  flags.AddString("take", &take, "CSV",
                  "a Live Link take in ASSETS/curves/livelinkface (default alex_rom_3.csv, at 10 "
                  "fps; others at 30), or 'neutral': 60 neutral frames scored by their largest "
                  "channel");
  flags.AddInt("frames", &frames_flag, "N", "frames (default 1344 for the ROM take, else 300)");
  flags.AddDouble("activity", &activity, "A", "avatarK's random take's activity (default 0.35)");
  flags.AddBool("windows", &windows, "also print each 100-frame window's RMSE per variant");
  sweep_tool::AddAssetsFlag(&flags, &assets);
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  facecast::SetLogLevel(facecast::LogLevel::kWarning);
  if (!sweep_tool::FindAssets("capture_face_normals_sweep", FACECAST_DEFAULT_ASSETS_REF, &assets))
    return 0;
  std::vector<std::uint64_t> seed_list;
  if (!sweep_tool::ParseSeeds("capture_face_normals_sweep", seeds, &seed_list)) return 2;
  std::vector<Variant> variants;
  for (const std::string& item : Split(variant_spec, ';')) {
    Variant v;
    v.name = item;
    const std::vector<std::string> parts = Split(item, '+');
    v.options.sample_normals = parts.empty() ? "" : parts[0];
    for (std::size_t i = 1; i < parts.size(); ++i) {
      if (parts[i] != "corr") {
        std::fprintf(stderr,
                     "capture_face_normals_sweep: --variants item '%s': '+%s' is not "
                     "known (only '+corr')\n",
                     item.c_str(), parts[i].c_str());
        return 2;
      }
      v.options.correctives.basis_size = 48;
    }
    if (std::string why; !v.options.IsValid(&why)) {
      std::fprintf(stderr, "capture_face_normals_sweep: --variants item '%s': %s\n", item.c_str(),
                   why.c_str());
      return 2;
    }
    variants.push_back(v);
  }
  if (variants.empty() || seed_list.empty() || Split(heads, ',').empty()) {
    std::fprintf(stderr,
                 "capture_face_normals_sweep: --variants, --heads and --seeds each need "
                 "an item (see --help)\n");
    return 2;
  }
  const bool rom = take == "alex_rom_3.csv";
  const int frames = frames_flag > 0 ? static_cast<int>(frames_flag) : rom ? 1344 : 300;
  // "neutral": 60 frames of the neutral face, scored by the largest channel's mean.
  const bool still = take == "neutral";
  const std::vector<Weights> w = still ? std::vector<Weights>(60, Weights{})
                                       : LiveLinkTake(take.c_str(), rom ? 10.0 : 30.0, frames);
  if (w.empty()) return 1;  // LiveLinkTake() said why.
  for (const std::string& file : Split(heads, ',')) {
    const bool ours = file.rfind("avatar", 0) == 0;
    Result<FaceModel> rig =
        ours ? Result<FaceModel>(MakeAvatar(Generic(), std::atoi(file.c_str() + 6), true))
             : LoadFaceModelAny(AssetsRef() / "gltf/facecap" / file);
    if (!rig.ok()) {
      std::fprintf(stderr, "capture_face_normals_sweep: %s\n", rig.message().c_str());
      return 1;
    }
    const std::vector<Weights> own =
        ours ? RandomPerformance(std::atoi(file.c_str() + 6), frames, 30.0, activity)
             : std::vector<Weights>();
    for (const std::uint64_t s : seed_list) {
      std::fprintf(stderr, "%s wearing %llu: tracking %zu variants\n", file.c_str(),
                   static_cast<unsigned long long>(s), variants.size());
      const std::vector<Weights>& truth_all = ours ? own : w;
      const std::vector<VariantFigures> fig = TrackVariants(*rig, truth_all, s, variants, true);
      for (std::size_t i = 0; i < fig.size(); ++i) {
        PrintVariant(file.c_str(), s, take.c_str(), variants[i], fig[i]);
        if (!still) continue;
        double largest = 0.0;
        for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
          double mean = 0.0;
          for (const Weights& e : fig[i].estimates) mean += e[c] / fig[i].estimates.size();
          largest = std::max(largest, mean);
        }
        std::printf("  neutral's largest channel %.3f\n", largest);
      }
      if (windows)
        for (std::size_t a = 0; a + 100 <= truth_all.size(); a += 100) {
          std::printf("  frames %zu-%zu:", a, a + 99);
          const std::vector<Weights> truth(truth_all.begin() + a, truth_all.begin() + a + 100);
          for (const VariantFigures& v : fig) {
            const std::vector<Weights> e(v.estimates.begin() + a, v.estimates.begin() + a + 100);
            std::printf(" %.4f", ScoreLowerFace(truth, e, 0.01).rmse);
          }
          std::printf("\n");
        }
      std::fflush(stdout);
    }
  }
  return 0;
}
