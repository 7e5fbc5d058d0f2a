// The on-the-fly correctives' sweep on the real facecap heads (../shared/assets-ref): each head,
// personalised through the headset and rigged from the simulated enrolment, then a Live Link take
// in another wearing and a neutral after it, tracked by every variant on the same renders
// (correctives_measure.h, the measurement the slow correctives_real_test asserts on). Prints one
// line of figures per head, wearing and variant; the README's correctives tables come from it.
//
//   capture_face_correctives_sweep [--heads LIST] [--seeds LIST] [--take CSV] [--variants SPEC]
//       [--fps F] [--frames N] [--channels] [--assets DIR]
#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "correctives_measure.h"
#include "facecast/shared/flags.h"
#include "facecast/shared/log.h"
#include "sweep_tool.h"

namespace {

using facecast::FlagParser;
using facecast::Result;
using facecast::Status;
using facecast::capture::face::correctives_test::Variant;
using facecast::capture::face::sweep_tool::Split;

bool ParseNumber(const std::string& text, double* out) {
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, *out);
  return ec == std::errc() && ptr == end;
}

// One --variants item:
// "[rig:]BASIS[:PRIOR[:MEMORY[:UPDATE[:NEUTRAL_ONLY[:APART[:APPLY_NEUTRAL]]]]]]" or "rig" alone
// (the true rig, correctives off). Fields left out keep TrackerOptions' defaults.
Result<Variant> ParseVariant(const std::string& item) {
  Variant v;
  v.name = item;
  std::string rest = item;
  if (item == "rig" || item.rfind("rig:", 0) == 0) {
    v.true_rig = true;
    rest = item.size() > 4 ? item.substr(4) : "0";
  }
  static const char* const kFields[] = {"basis",        "prior", "memory",       "update",
                                        "neutral_only", "apart", "apply_neutral"};
  const std::vector<std::string> fields = Split(rest, ':');
  if (fields.empty() || fields.size() > 7)
    return Status::Error("--variants item '" + item + "': expected 1 to 7 ':'-separated numbers");
  auto& c = v.options.correctives;
  double f[7] = {0,
                 c.prior_frames,
                 c.memory_frames,
                 static_cast<double>(c.update_frames),
                 c.neutral_only ? 1.0 : 0.0,
                 c.apart_from_expressions ? 1.0 : 0.0,
                 c.apply_neutral ? 1.0 : 0.0};
  for (std::size_t i = 0; i < fields.size(); ++i) {
    if (!ParseNumber(fields[i], &f[i]))
      return Status::Error("--variants item '" + item + "': field " + std::to_string(i + 1) + " (" +
                           kFields[i] + ") is '" + fields[i] + "', expected a number");
  }
  if (f[0] < 0 || f[0] != static_cast<int>(f[0]))
    return Status::Error("--variants item '" + item +
                         "': basis must be a whole number of modes (0 = correctives off)");
  c.basis_size = static_cast<int>(f[0]);
  c.prior_frames = f[1];
  c.memory_frames = f[2];
  c.update_frames = static_cast<int>(f[3]);
  c.neutral_only = f[4] != 0;
  c.apart_from_expressions = f[5] != 0;
  c.apply_neutral = f[6] != 0;
  // Now, not after minutes of personalising and rigging.
  if (std::string why; !c.IsValid(&why))
    return Status::Error("--variants item '" + item + "': " + why);
  return v;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace facecast::capture::face;
  using namespace facecast::capture::face::correctives_test;
  std::string heads = "facecap_plain.glb,facecap_head_generic_mit.glb", seeds = "5",
              take = "facial.csv", variant_spec, assets;
  double fps = 0;
  std::int64_t frames = 0;
  bool channels = false;
  FlagParser flags(
      "capture_face_correctives_sweep",
      "[--heads LIST] [--seeds LIST] [--take CSV] [--variants SPEC] [--fps F] [--frames N] "
      "[--channels] [--assets DIR]",
      "On-the-fly correctives on the real facecap heads: each head personalised through the "
      "headset and rigged from a simulated enrolment (wearing SEED, the enrolment SEED + 500), "
      "then the take in another wearing (SEED + 1) and 60 neutral frames, tracked on depth alone "
      "by every variant on the same renders. Prints, per head, wearing and variant: RMSE and mean "
      "correlation over the moving channels, the neutral's largest channel after the take, the "
      "correctives' size and the frame residual. Progress goes to stderr. Skips (exit 0, with a "
      "message) when the assets folder is absent.");
  flags.AddString("heads", &heads, "LIST",
                  "comma-separated .glb files in ASSETS/gltf/facecap (default both facecap heads)");
  flags.AddString("seeds", &seeds, "LIST", "comma-separated wearings (default 5)");
  flags.AddString("take", &take, "CSV",
                  "a Live Link take in ASSETS/curves/livelinkface (default facial.csv)");
  flags.AddString("variants", &variant_spec, "SPEC",
                  "';'-separated tracker variants, each [rig:]BASIS[:PRIOR[:MEMORY[:UPDATE[:"
                  "NEUTRAL_ONLY[:APART[:APPLY_NEUTRAL]]]]]] (BASIS 0 = correctives off; 'rig' = "
                  "the true rig instead of the rigged model; fields left out keep the tracker's "
                  "defaults); default 0;48;rig;rig:48");
  flags.AddDouble("fps", &fps, "F",
                  "the take's sampling rate (default 30; alex_rom_3.csv 10, its capture rate)");
  flags.AddInt("frames", &frames, "N",
               "frames of the take (default: facial.csv 300, alex_rom_3.csv 1344, otherwise the "
               "whole take)");
  flags.AddBool("channels", &channels, "also print each variant's per-channel table");
  sweep_tool::AddAssetsFlag(&flags, &assets);
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  facecast::SetLogLevel(facecast::LogLevel::kWarning);

  if (!sweep_tool::FindAssets("capture_face_correctives_sweep", FACECAST_DEFAULT_ASSETS_REF,
                              &assets))
    return 0;

  std::vector<Variant> variants;
  if (variant_spec.empty()) {
    variants = OffAndOn();
  } else {
    for (const std::string& item : Split(variant_spec, ';')) {
      Result<Variant> v = ParseVariant(item);
      if (!v.ok()) {
        std::fprintf(stderr, "capture_face_correctives_sweep: %s (see --help)\n",
                     v.message().c_str());
        return 2;
      }
      variants.push_back(*v);
    }
  }
  const std::vector<std::string> files = Split(heads, ',');
  std::vector<std::uint64_t> seed_list;
  if (!sweep_tool::ParseSeeds("capture_face_correctives_sweep", seeds, &seed_list)) return 2;
  if (variants.empty() || files.empty() || seed_list.empty()) {
    std::fprintf(stderr,
                 "capture_face_correctives_sweep: --variants, --heads and --seeds each need at "
                 "least one item (see --help)\n");
    return 2;
  }
  if (fps < 0 || frames < 0) {
    std::fprintf(stderr, "capture_face_correctives_sweep: --fps and --frames must be positive\n");
    return 2;
  }
  // Every file first, so that a typo fails now and not after minutes of another head.
  const std::filesystem::path take_path =
      std::filesystem::path(assets) / "curves/livelinkface" / take;
  Result<facecast::ArkitCurves> curves = facecast::LoadArkitCurves(take_path);
  if (!curves.ok()) {
    // The loader's message names the file.
    std::fprintf(stderr, "capture_face_correctives_sweep: --take %s: %s\n", take.c_str(),
                 curves.message().c_str());
    return 1;
  }
  for (const std::string& file : files) {
    std::error_code ec;
    const std::filesystem::path p = std::filesystem::path(assets) / "gltf/facecap" / file;
    if (!std::filesystem::is_regular_file(p, ec)) {
      std::fprintf(stderr,
                   "capture_face_correctives_sweep: %s: no such head (--heads names .glb files "
                   "in %s/gltf/facecap)\n",
                   p.c_str(), assets.c_str());
      return 1;
    }
  }
  const bool rom = take == "alex_rom_3.csv";
  if (fps == 0) fps = rom ? 10.0 : 30.0;
  if (frames == 0) {
    frames = take == "facial.csv" ? 300
             : rom                ? 1344
                                  : static_cast<std::int64_t>(curves->duration_s() * fps) + 1;
  }
  std::printf(
      "correctives sweep: %zu heads x %zu wearings x %zu variants, %s, %lld frames at %g "
      "fps, then 60 neutral frames\n",
      files.size(), seed_list.size(), variants.size(), take.c_str(), static_cast<long long>(frames),
      fps);
  MeasureReport report;
  report.channels = channels;
  report.progress = stderr;
  for (const std::string& file : files) {
    for (const std::uint64_t seed : seed_list) {
      Result<std::vector<RealFigures>> fig = MeasureRealHead(
          file.c_str(), seed, take.c_str(), fps, static_cast<int>(frames), variants, report);
      if (!fig.ok()) {
        std::fprintf(stderr, "capture_face_correctives_sweep: %s seed %llu: %s\n", file.c_str(),
                     static_cast<unsigned long long>(seed), fig.message().c_str());
        return 1;
      }
      std::fflush(stdout);
    }
  }
  return 0;
}
