// The measurement behind capture/face/README.md's "What the lips could add" (issue 9 point 3 / 5):
// the personal model and the true rig of each facecap head tracking facial.csv with oracle
// landmarks (the renders' true landmark pixels plus noise) at several sigmas, with the model's
// landmark vertices as they are and with the oracle correspondence, and with the lip regressor.
// A development tool that prints figures (lips_fit_real_test asserts the robust term's part of it):
// a personalisation and an example rigging per head and wearing, ~50 trackers on the same renders.
//
//   capture_face_lips_fit_sweep [--heads LIST] [--seeds LIST] [--set NAME] [--assets DIR]
#include <algorithm>
#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "facecast/shared/flags.h"
#include "facecast/shared/log.h"
#include "lips_fit_measure.h"
#include "sweep_tool.h"

namespace facecast::capture::face::lipsfit {
namespace {

using sweep_tool::Split;

std::unique_ptr<LipRegressor> CommittedRegressor() {
  const fs::path sdm = fs::path(FACECAST_TEST_SOURCE_DIR) / "assets/face/facecast_lips.sdm";
  Result<std::unique_ptr<LipRegressor>> reg = LipRegressor::Load(sdm);
  if (!reg.ok()) std::fprintf(stderr, "capture_face_lips_fit_sweep: %s\n", reg.message().c_str());
  return reg.ok() ? std::move(*reg) : nullptr;
}

// False when a head could not be built (its loader said why on stderr).
bool Sweep(const char* file, const std::vector<std::uint64_t>& seeds, const std::string& set,
           LipRegressor* regressor, const std::vector<Weights>& performance) {
  for (std::uint64_t seed : seeds) {
    std::fprintf(stderr, "%s wearing %llu: personalising and rigging\n", file,
                 static_cast<unsigned long long>(seed));
    if (set == "precision") {
      // What precision the lips need to help the true rig: white noise every frame against a
      // per-landmark bias held over the take (a regressor's error on one person is partly
      // either), at the sigmas that suit them.
      const Head h = BuildHead(file, seed, /*personal_model=*/false);
      if (!h.ok) return false;
      PersonalFace truth;
      truth.model = h.rig;
      truth.model.landmarks = h.truth_vertices;
      truth.camera_from_model = NominalCameraFromModel(h.rig);
      std::vector<Variant> variants;
      Variant depth;
      depth.name = "true depth";
      depth.model = &truth.model;
      depth.camera_from_model = truth.camera_from_model;
      variants.push_back(depth);
      for (const auto& [noise, bias] : std::vector<std::pair<double, double>>{{0.0, 0.0},
                                                                              {0.25, 0.0},
                                                                              {0.5, 0.0},
                                                                              {1.0, 0.0},
                                                                              {0.0, 0.5},
                                                                              {0.0, 1.0},
                                                                              {0.0, 2.0}}) {
        for (double sigma : {0.5, 1.0, 2.0, 4.0}) {
          Variant v = depth;
          v.lips = Variant::Lips::kOracle;
          v.noise_px = noise;
          v.bias_px = bias;
          v.sigma_px = sigma;
          char name[96];
          std::snprintf(name, sizeof name, "true noise %.2f bias %.1f @%.1f", noise, bias, sigma);
          v.name = name;
          variants.push_back(v);
        }
      }
      // The regressor's held bias calibrated on the personalisation wearing's neutral frames (its
      // offsets from the rig's projection through the true pose, which a lock gives to ~0.1 mm)
      // and taken out of every frame's landmarks.
      PersonalFace posed = truth;
      posed.camera_from_model = h.rig_pose;
      const std::vector<Eigen::Vector2f> calibration = RegressorOffsets(h, posed, *regressor);
      for (const bool calibrated : {false, true}) {
        for (double sigma : {2.0, 4.0, 6.0}) {
          Variant v = depth;
          v.lips = Variant::Lips::kRegressor;
          v.sigma_px = sigma;
          if (calibrated) v.offset = calibration;
          char name[96];
          std::snprintf(name, sizeof name, "true regressor%s @%.0f",
                        calibrated ? " calibrated" : "", sigma);
          v.name = name;
          variants.push_back(v);
        }
      }
      Run(h, performance, seed, regressor, &variants);
      char tag[64];
      std::snprintf(tag, sizeof tag, "%s/%llu", file, static_cast<unsigned long long>(seed));
      for (const Variant& v : variants) Print(tag, v);
      continue;
    }
    const Head h = BuildHead(file, seed);
    if (!h.ok) return false;
    PersonalFace oracle = h.refined;
    oracle.model.landmarks = OracleCorrespondence(h, h.refined);
    PersonalFace adapted = h.refined;
    const LandmarkAdaptation a = AdaptLandmarks(*regressor, h.neutral_frames, h.k, &adapted);
    int same_as_oracle = 0;
    for (std::size_t j = 0; j < oracle.model.landmarks.size(); ++j)
      same_as_oracle += adapted.model.landmarks[j] == oracle.model.landmarks[j];
    std::printf("%s seed %llu: AdaptLandmarks moved %d (%.2f -> %.2f px), %d of 18 = oracle\n",
                file, static_cast<unsigned long long>(seed), a.moved, a.mean_offset_px,
                a.mean_residual_px, same_as_oracle);
    FaceModel truth_model = h.rig;
    truth_model.landmarks = h.truth_vertices;
    PersonalFace truth;
    truth.model = truth_model;
    truth.camera_from_model = NominalCameraFromModel(h.rig);

    std::vector<Variant> variants;
    auto base = [&](const std::string& name, const PersonalFace& face) {
      Variant v;
      v.name = name;
      v.model = &face.model;
      v.camera_from_model = face.camera_from_model;
      return v;
    };
    auto oracle_grid = [&](const std::string& model_name, const PersonalFace& face,
                           const std::vector<Eigen::Vector2f>& offset) {
      variants.push_back(base(model_name + " depth", face));
      for (double noise : {0.0, 1.0, 2.0, 4.0}) {
        for (double sigma : {1.0, 2.0, 4.0, 6.0}) {
          if (sigma < noise) continue;
          Variant v = base("", face);
          v.lips = Variant::Lips::kOracle;
          v.noise_px = noise;
          v.sigma_px = sigma;
          v.offset = offset;
          char name[96];
          std::snprintf(name, sizeof name, "%s oracle %.0fpx @%.0f", model_name.c_str(), noise,
                        sigma);
          v.name = name;
          variants.push_back(v);
        }
      }
    };
    auto regressor_runs = [&](const std::string& model_name, const PersonalFace& face,
                              const std::vector<Eigen::Vector2f>& offset) {
      for (double sigma : {2.0, 4.0, 6.0}) {
        Variant v = base("", face);
        v.lips = Variant::Lips::kRegressor;
        v.sigma_px = sigma;
        v.offset = offset;
        char name[96];
        std::snprintf(name, sizeof name, "%s regressor @%.0f", model_name.c_str(), sigma);
        v.name = name;
        variants.push_back(v);
      }
    };
    if (set == "all") {
      oracle_grid("rigged", h.refined, {});
      oracle_grid("rigged+oraclecorr", oracle, {});
      oracle_grid("rigged+adapted", adapted, {});
      oracle_grid("true", truth, {});
      regressor_runs("rigged", h.refined, {});
      regressor_runs("rigged+adapted", adapted, {});
      regressor_runs("true", truth, {});
    }
    if (set == "robust" || set == "robust2") {
      // robust2: the regressor alone at the sigmas and scales worth a default.
      const bool small = set == "robust2";
      const std::vector<double> sigmas =
          small ? std::vector<double>{4.0, 6.0} : std::vector<double>{2.0, 4.0, 6.0};
      const std::vector<double> scales =
          small ? std::vector<double>{0.0, 2.0, 3.0, 4.0} : std::vector<double>{0.0, 2.0, 4.0, 8.0};
      for (const auto& [model_name, face] :
           std::vector<std::pair<std::string, const PersonalFace*>>{
               {"rigged", &h.refined}, {"rigged+adapted", &adapted}, {"true", &truth}}) {
        variants.push_back(base(model_name + " depth", *face));
        for (double sigma : sigmas) {
          for (double robust : scales) {
            for (const bool oracle_lips : {false, true}) {
              if (oracle_lips && (sigma == 6.0 || small)) continue;
              Variant v = base("", *face);
              v.lips = oracle_lips ? Variant::Lips::kOracle : Variant::Lips::kRegressor;
              v.noise_px = oracle_lips ? 2.0 : 0.0;
              v.sigma_px = sigma;
              v.options.landmark_robust_px = robust;
              char name[96];
              std::snprintf(name, sizeof name, "%s %s @%.0f robust %.0f", model_name.c_str(),
                            oracle_lips ? "oracle 2px" : "regressor", sigma, robust);
              v.name = name;
              variants.push_back(v);
            }
          }
        }
      }
    }
    const PersonalFace rigmotion = WithRigLandmarks(h, h.refined);
    if (set == "all" || set == "motion") {
      oracle_grid("rigged+rigmotion", rigmotion, {});
      regressor_runs("rigged+rigmotion", rigmotion, {});
    }
    if (set == "all" || set == "offsets") {
      oracle_grid("rigged+offset", h.refined, OracleOffsets(h, h.refined));
      oracle_grid("rigged+oraclecorr+offset", oracle, OracleOffsets(h, oracle));
      regressor_runs("rigged+regoffset", h.refined, RegressorOffsets(h, h.refined, *regressor));
      regressor_runs("rigged+adapted+regoffset", adapted, RegressorOffsets(h, adapted, *regressor));
      // How far the regressor's offsets are from the oracle's (its bias on this person).
      const auto ro = RegressorOffsets(h, h.refined, *regressor);
      const auto oo = OracleOffsets(h, h.refined);
      double d = 0.0, m = 0.0;
      for (std::size_t j = 0; j < ro.size(); ++j) d += (ro[j] - oo[j]).norm() / ro.size();
      for (std::size_t j = 0; j < oo.size(); ++j) m += oo[j].norm() / oo.size();
      std::printf("%s seed %llu: oracle offsets %.2f px mean; the regressor's %.2f px from them\n",
                  file, static_cast<unsigned long long>(seed), m, d);
    }
    Run(h, performance, seed, regressor, &variants);
    char tag[64];
    std::snprintf(tag, sizeof tag, "%s/%llu", file, static_cast<unsigned long long>(seed));
    for (const Variant& v : variants) Print(tag, v);
  }
  return true;
}

}  // namespace
}  // namespace facecast::capture::face::lipsfit

int main(int argc, char** argv) {
  using namespace facecast::capture::face;
  using namespace facecast::capture::face::lipsfit;
  std::string heads = "facecap_plain.glb,facecap_head_generic_mit.glb", seeds = "5", set = "all",
              assets;
  facecast::FlagParser flags(
      "capture_face_lips_fit_sweep", "[--heads LIST] [--seeds LIST] [--set NAME] [--assets DIR]",
      "What the lips could add on the real facecap heads: each head personalised through the "
      "headset and rigged from a simulated enrolment, then facial.csv (300 frames) in another "
      "wearing and 30 neutral frames, tracked on the same renders by variants of the landmark "
      "term: oracle landmarks (the head's own landmark vertices through the true pose, plus "
      "noise) at several sigmas, the model's landmark vertices as personalised, the oracle "
      "correspondence, the rig's own landmark motion, and the committed lip regressor. Prints one "
      "line per variant: RMSE, mean correlation, the neutral's largest channel. Progress goes to "
      "stderr. Skips (exit 0, with a message) when the assets folder is absent.");
  flags.AddString("heads", &heads, "LIST",
                  "comma-separated .glb files in ASSETS/gltf/facecap (default both facecap heads)");
  flags.AddString("seeds", &seeds, "LIST", "comma-separated wearings (default 5)");
  flags.AddString("set", &set, "NAME",
                  "the variants: all (default), offsets, motion, robust, robust2 (the regressor at "
                  "the sigmas and robust scales worth a default) or precision (the true rig: white "
                  "noise against a held per-landmark bias, and the regressor calibrated)");
  sweep_tool::AddAssetsFlag(&flags, &assets);
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  facecast::SetLogLevel(facecast::LogLevel::kWarning);
  static const char* const kSets[] = {"all", "offsets", "motion", "robust", "robust2", "precision"};
  if (std::find(std::begin(kSets), std::end(kSets), set) == std::end(kSets)) {
    std::fprintf(stderr,
                 "capture_face_lips_fit_sweep: --set '%s': expected all, offsets, motion, robust, "
                 "robust2 or precision\n",
                 set.c_str());
    return 2;
  }
  if (!sweep_tool::FindAssets("capture_face_lips_fit_sweep", FACECAST_DEFAULT_ASSETS_REF, &assets))
    return 0;
  std::vector<std::uint64_t> seed_list;
  if (!sweep_tool::ParseSeeds("capture_face_lips_fit_sweep", seeds, &seed_list)) return 2;
  const std::vector<std::string> files = Split(heads, ',');
  if (files.empty() || seed_list.empty()) {
    std::fprintf(stderr, "capture_face_lips_fit_sweep: --heads and --seeds need an item each\n");
    return 2;
  }
  for (const std::string& file : files) {
    if (!facecast::capture::face::rigging_test::HaveAssets(file.c_str(), "facial.csv")) {
      std::fprintf(stderr,
                   "capture_face_lips_fit_sweep: %s/gltf/facecap/%s or "
                   "curves/livelinkface/facial.csv: no such file\n",
                   assets.c_str(), file.c_str());
      return 1;
    }
  }
  const std::unique_ptr<LipRegressor> regressor = CommittedRegressor();
  if (regressor == nullptr) return 1;
  const std::vector<Weights> performance = FacialTake();
  for (const std::string& file : files) {
    if (!Sweep(file.c_str(), seed_list, set, regressor.get(), performance)) return 1;
    std::fflush(stdout);
  }
  return 0;
}
