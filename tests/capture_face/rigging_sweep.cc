// Example rigging's options and oracles on our own person and on the real heads
// (capture/face/README.md, "Keeping corrections band by band" and "Measured"): each variant rigs
// our generated person 5001 (personalised through the headset, enrolment seed SEED, a held-out
// random performance tracked in wearing 5004) or a facecap head (example_rigging_measure.h's
// MeasureHead: personalised in wearing SEED, enrolment SEED + 500, `facial.csv` in wearing SEED +
// 1), and prints RMSE / mean correlation of the unrigged, the rigged and the true model. Never
// run as a test (it asserts nothing): the README's session-8 table was taken with it.
//
//   capture_face_rigging_sweep [--variants LIST] [--heads LIST] [--seeds LIST] [--assets DIR]
#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <string>
#include <vector>

#include "example_rigging_measure.h"
#include "facecast/shared/flags.h"
#include "facecast/shared/log.h"
#include "sweep_tool.h"

namespace {

using namespace facecast;
using namespace facecast::capture::face;
using namespace facecast::capture::face::rigging_test;

struct Variant {
  std::string name;
  ExampleRiggingOptions options;
  bool held_poses = false;  // Oracle: every example's pose held at the renderer's.
  bool performed = false;   // Oracle: the weights held at the performed ones.
  bool noise_free = false;  // Oracle: no depth noise nor dropout (the 1 mm steps remain).
};

bool Number(const std::string& text, double* out) {
  const char* end = text.data() + text.size();
  const auto [ptr, e] = std::from_chars(text.data(), end, *out);
  return e == std::errc() && ptr == end;
}

// "key=value,key=value" (or "default") onto a variant; false with `why` for a bad item.
bool ParseVariant(const std::string& item, Variant* v, std::string* why) {
  v->name = item;
  if (item == "default") return true;
  for (const std::string& kv : sweep_tool::Split(item, ',')) {
    const std::size_t eq = kv.find('=');
    double x = 0.0;
    if (eq == std::string::npos || !Number(kv.substr(eq + 1), &x)) {
      *why = "'" + kv + "' is not key=number";
      return false;
    }
    const std::string key = kv.substr(0, eq);
    ExampleRiggingOptions& o = v->options;
    if (key == "shrink") {
      o.shrink_to_evidence = x != 0.0;
    } else if (key == "bands") {
      o.evidence_bands = static_cast<int>(x);
    } else if (key == "ratio") {
      o.evidence_band_ratio = x;
    } else if (key == "probes") {
      o.evidence_probes = static_cast<int>(x);
    } else if (key == "floor_mm") {
      o.floor_m = x / 1000.0;
    } else if (key == "smooth") {
      o.smoothness = x;
    } else if (key == "anchor") {
      o.anchor = x;
    } else if (key == "free_scale") {
      o.free_scale = x != 0.0;
    } else if (key == "rings") {
      o.free_rings = static_cast<int>(x);
    } else if (key == "min_weight") {
      o.min_weight = x;
    } else if (key == "iterations") {
      o.iterations = static_cast<int>(x);
    } else if (key == "rests_neutral") {
      o.rests_as_neutral_examples = x != 0.0;
    } else if (key == "quantile") {
      o.floor_quantile = x;
    } else if (key == "held") {
      v->held_poses = x != 0.0;
    } else if (key == "performed") {
      v->performed = x != 0.0;
    } else if (key == "clean") {
      v->noise_free = x != 0.0;
    } else {
      *why = "'" + key + "' is not a known key (see --help)";
      return false;
    }
  }
  return v->options.IsValid(why);
}

void RunOwn(std::uint64_t seed, const Variant& v) {
  Result<OwnPersonEnrolment> own = PersonaliseAndEnrolOwnPerson(seed, v.noise_free);
  if (!own.ok()) {
    std::fprintf(stderr, "own person: %s\n", own.message().c_str());
    return;
  }
  std::vector<RiggingExample> examples = own->examples;
  ExampleRiggingOptions o = v.options;
  if (v.performed) {
    for (std::size_t e = 0; e < examples.size(); ++e) examples[e].prompt = own->performed[e];
    o.prompted_alternations = o.iterations + 1;
  }
  if (v.held_poses) {
    // RigFromExamples adds no rests when the poses are held: add them here, in their hold's pose.
    o.held_poses = own->true_poses;
    const std::size_t n = examples.size();
    for (std::size_t e = 0; e < n && o.rests_as_neutral_examples; ++e) {
      if (examples[e].rest_depth.empty()) continue;
      RiggingExample rest;
      rest.name = examples[e].name + " (rest)";
      rest.depth = rest.rest_depth = examples[e].rest_depth;
      examples.push_back(rest);
      o.held_poses.push_back(own->true_poses[e]);
    }
  }
  PersonalFace refined = own->personal.face;
  const std::clock_t start = std::clock();
  Result<ExampleRiggingResult> rig =
      RigFromExamples(own->k, examples, refined.camera_from_model, o, &refined.model);
  const double cpu = static_cast<double>(std::clock() - start) / CLOCKS_PER_SEC;
  if (!rig.ok()) {
    std::fprintf(stderr, "own person: %s\n", rig.message().c_str());
    return;
  }
  const auto [before, after, exact] = ScoreOwnPerson(own->person, own->personal.face, refined);
  double kept = 0.0;
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c)
    kept += rig->correction_kept[c] / kLowerChannelCount;
  std::printf(
      "own5001 enrol %llu [%s]: RMSE / corr unrigged %.4f / %.3f, rigged %.4f / %.3f (d %+.4f / "
      "%+.3f), true %.4f / %.3f; residual %.3f -> %.3f mm, floor %.3f mm, kept b0 %.2f channels "
      "%.2f, %.1f s\n",
      static_cast<unsigned long long>(seed), v.name.c_str(), before.rmse, before.correlation,
      after.rmse, after.correlation, after.rmse - before.rmse,
      after.correlation - before.correlation, exact.rmse, exact.correlation,
      1000 * rig->residual_m.front(), 1000 * rig->residual_m.back(), 1000 * rig->floor_m,
      rig->neutral_correction_kept, kept, cpu);
  std::fflush(stdout);
}

void RunHead(const std::string& file, std::uint64_t seed, const Variant& v) {
  if (v.held_poses || v.performed || v.noise_free) {
    std::fprintf(stderr, "%s: the oracles are for the own person only; skipped\n", file.c_str());
    return;
  }
  const HeadFigures fig = MeasureHead(file.c_str(), seed, "facial.csv", 30.0, 300, v.options);
  if (!fig.ok) return;
  std::printf(
      "%s seed %llu [%s]: RMSE / corr / neutral unrigged %.4f / %.3f / %.3f, rigged %.4f / %.3f "
      "/ %.3f, true rig %.4f / %.3f / %.3f\n",
      file.c_str(), static_cast<unsigned long long>(seed), v.name.c_str(), fig.model[0].score.rmse,
      fig.model[0].score.correlation, fig.model[0].neutral_max, fig.model[1].score.rmse,
      fig.model[1].score.correlation, fig.model[1].neutral_max, fig.model[2].score.rmse,
      fig.model[2].score.correlation, fig.model[2].neutral_max);
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  std::string variant_spec = "default;shrink=0", heads = "own", seeds = "5002", assets;
  facecast::FlagParser flags(
      "capture_face_rigging_sweep",
      "[--variants LIST] [--heads LIST] [--seeds LIST] [--assets DIR]",
      "Example rigging's options and oracles: each variant rigs our person 5001 ('own': "
      "personalised through the headset, enrolled with seed SEED, a held-out random performance "
      "tracked) or a facecap head (personalised in wearing SEED, enrolled with SEED + 500, "
      "facial.csv in wearing SEED + 1), and prints RMSE / mean correlation of the unrigged, "
      "rigged and true model. Skips the facecap heads (with a message) when the assets folder is "
      "absent.");
  flags.AddString(
      "variants", &variant_spec, "LIST",
      "';'-separated variants, each 'default' or comma-separated key=number: shrink, "
      "bands, ratio, probes, floor_mm, smooth, anchor, free_scale, rings, min_weight, "
      "iterations, rests_neutral, quantile (ExampleRiggingOptions), and for 'own' the oracles "
      "held (the renderer's poses), performed (the performed weights), clean "
      "(noise-free enrolment); default 'default;shrink=0' (the evidence test on, the "
      "default, and off)");
  flags.AddString("heads", &heads, "LIST",
                  "comma-separated: own, or .glb files in ASSETS/gltf/facecap (default own)");
  flags.AddString("seeds", &seeds, "LIST", "comma-separated seeds (default 5002)");
  sweep_tool::AddAssetsFlag(&flags, &assets);
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  facecast::SetLogLevel(facecast::LogLevel::kWarning);
  std::vector<std::uint64_t> seed_list;
  if (!sweep_tool::ParseSeeds("capture_face_rigging_sweep", seeds, &seed_list)) return 2;
  std::vector<Variant> variants;
  for (const std::string& item : sweep_tool::Split(variant_spec, ';')) {
    Variant v;
    if (std::string why; !ParseVariant(item, &v, &why)) {
      std::fprintf(stderr, "capture_face_rigging_sweep: --variants item '%s': %s\n", item.c_str(),
                   why.c_str());
      return 2;
    }
    variants.push_back(v);
  }
  const std::vector<std::string> head_list = sweep_tool::Split(heads, ',');
  if (variants.empty() || seed_list.empty() || head_list.empty()) {
    std::fprintf(stderr,
                 "capture_face_rigging_sweep: --variants, --heads and --seeds each need an item "
                 "(see --help)\n");
    return 2;
  }
  bool have_assets = true;
  for (const std::string& head : head_list) {
    if (head == "own") continue;
    have_assets =
        sweep_tool::FindAssets("capture_face_rigging_sweep", FACECAST_DEFAULT_ASSETS_REF, &assets);
    break;
  }
  for (const std::string& head : head_list) {
    if (head != "own" && !have_assets) continue;
    for (const std::uint64_t seed : seed_list)
      for (const Variant& v : variants) head == "own" ? RunOwn(seed, v) : RunHead(head, seed, v);
  }
  return 0;
}
