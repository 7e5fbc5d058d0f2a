// Example rigging's options and oracles on our own person and on the real heads
// (capture/face/README.md, "Keeping corrections band by band" and "Measured"): each variant rigs
// our generated person 5001 (personalised through the headset, enrolment seed SEED, a held-out
// random performance tracked in wearing 5004) or a facecap head (example_rigging_measure.h's
// MeasureHead: personalised in wearing SEED, enrolment SEED + 500, `facial.csv` in wearing SEED +
// 1), and prints RMSE / mean correlation of the unrigged, the rigged and the true model. Never
// run as a test (it asserts nothing): the README's session-8 table was taken with it.
//
//   capture_face_rigging_sweep [--variants LIST] [--heads LIST] [--seeds LIST] [--assets DIR]
//
// --lowerdown (why a b0 nearer the rig tracks mouthLowerDown worse; `--lowerdown --heads
// facecap_plain.glb --seeds 25 --variants "default;limit_sd=4"`, plain 25 / plain 35 / mit 25,
// default -> identity_limit_sd 4): in facial.csv's 300 frames lowerDown is the jaw's copy
// (correlation 1.00; 0.043-0.32, one jaw opening). The default rigged model reads a jawOpen-only
// render as lowerDownL 2.50 / 2.18 / 1.08 x the jaw (true rig 0.00-0.02), within 4 sd 0.28 /
// 0.45 / 0.63: the default's lowerDown correlation (0.97 / 0.98 / 0.94; the true rig's
// 0.84 / 0.90 / 0.94) is mostly that leak. Within 4 sd it reads as the true rig does, mostly 0
// (97% / 74% / 50% of frames; true rig 56% / 55% / 43%). A lowerDown-only render reads with
// slope 0.92-1.04 in every model; the targets are no nearer collinear. On the whole alex_rom_3
// (`--take alex_rom_3.csv --fps 10 --frames 1344`, lowerDown apart from the jaw), plain 25:
// lowerDown L/R 0.52 / 0.52 -> 0.51 / 0.48 (true rig 0.62), RMSE 0.1109 -> 0.1105, but mean
// correlation 0.843 -> 0.765: rollLower 0.56 -> 0.14, stretchLeft 0.96 -> 0.71, funnel 0.86 ->
// 0.68, rollUpper 0.86 -> 0.68, frowns 0.92 / 0.93 -> 0.81 / 0.81. (A window from 90 s starts the
// lock on an open mouth: its figures are not comparable.)
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <string>
#include <vector>

#include "example_rigging_measure.h"
#include "facecast/shared/files.h"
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
  PersonalizeOptions personalize;  // limit_sd: identity_limit_sd (the facecap heads only).
  bool held_poses = false;         // Oracle: every example's pose held at the renderer's.
  bool performed = false;          // Oracle: the weights held at the performed ones.
  bool noise_free = false;         // Oracle: no depth noise nor dropout (the 1 mm steps remain).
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
    } else if (key == "limit_sd") {
      v->personalize.identity_limit_sd = x;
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
  return v->options.IsValid(why) && v->personalize.IsValid(why);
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

// --- mouthLowerDown diagnosis (--lowerdown): why a b0 nearer the rig tracks it worse ---------

// The vertices of `m` a depth camera at `camera_from_model` sees: facing it (normal . ray <= -0.2)
// and projecting inside the image. The headset's rim is not applied: the lower face is below it.
std::vector<int> SeenVertices(const FaceModel& m, const Eigen::Isometry3f& camera_from_model,
                              const CameraIntrinsics& k) {
  std::vector<int> seen;
  for (int v = 0; v < m.neutral.vertex_count(); ++v) {
    const Eigen::Vector3f p = camera_from_model * m.neutral.positions[v];
    const Eigen::Vector3f n = camera_from_model.linear() * m.neutral.normals[v];
    if (p.z() <= 0.0f || n.dot(p.normalized()) > -0.2f) continue;
    const double u = k.fx * p.x() / p.z() + k.cx, w = k.fy * p.y() / p.z() + k.cy;
    if (u < 0 || w < 0 || u > k.width - 1 || w > k.height - 1) continue;
    seen.push_back(v);
  }
  return seen;
}

// Channel c's displacements along b0's normals over `seen`: what point-to-plane residuals see.
Eigen::VectorXd NormalField(const FaceModel& m, const std::vector<int>& seen, int c) {
  Eigen::VectorXd f(static_cast<Eigen::Index>(seen.size()));
  for (std::size_t i = 0; i < seen.size(); ++i)
    f[static_cast<Eigen::Index>(i)] =
        m.neutral.normals[seen[i]].cast<double>().dot(m.expressions[c][seen[i]].cast<double>());
  return f;
}

// How collinear mouthLowerDownLeft's target is with the others in `m`, as the tracker sees them:
// cosines with the channels it could trade weight with, and the part of it no combination of the
// other 19 lower channels explains (|residual| / |field| of the least-squares fit; 0 = in their
// span, 1 = orthogonal to it) with the three largest coefficients of that fit.
void PrintBasis(const char* what, const FaceModel& m, const Eigen::Isometry3f& camera_from_model,
                const CameraIntrinsics& k) {
  const std::vector<int> seen = SeenVertices(m, camera_from_model, k);
  const int ld = *ChannelIndex("mouthLowerDownLeft");
  const Eigen::VectorXd d = NormalField(m, seen, ld);
  std::printf(
      "  basis %-11s (%zu seen vertices): |lowerDownL| along normals %.2f mm RMS; cosine with",
      what, seen.size(), 1000 * d.norm() / std::sqrt(std::max<double>(1, d.size())));
  const char* partners[] = {"mouthLowerDownRight", "jawOpen",          "mouthClose",
                            "mouthRollLower",      "mouthStretchLeft", "mouthFrownLeft",
                            "mouthPressLeft",      "mouthFunnel",      "mouthUpperUpLeft"};
  for (const char* name : partners) {
    const Eigen::VectorXd f = NormalField(m, seen, *ChannelIndex(name));
    const double den = d.norm() * f.norm();
    std::printf(" %s %+.2f", name, den > 0 ? d.dot(f) / den : 0.0);
  }
  Eigen::MatrixXd others(d.size(), kLowerChannelCount - 1);
  std::vector<int> columns;
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    if (c == ld) continue;
    others.col(static_cast<Eigen::Index>(columns.size())) = NormalField(m, seen, c);
    columns.push_back(c);
  }
  const Eigen::VectorXd x = others.colPivHouseholderQr().solve(d);
  const double left = (d - others * x).norm() / std::max(1e-12, d.norm());
  std::vector<int> order(columns.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::sort(order.begin(), order.end(),
            [&](int a, int b) { return std::abs(x[a]) > std::abs(x[b]); });
  std::printf("; outside the others' span %.2f (fit", left);
  for (int i = 0; i < 3; ++i)
    std::printf(" %+.2f %s", x[order[i]], std::string(kChannels[columns[order[i]]].name).c_str());
  std::printf(")\n");
}

// Per tracked model, mouthLowerDown L/R against the truth: bias, RMSE, correlation, gain (slope of
// the estimate on the truth), the neutral's reading, and the performed channel its error follows
// most (correlation of the error with that channel's truth).
void PrintTracking(const char* what, const std::vector<Weights>& truth,
                   const std::vector<Weights>& estimate, const std::vector<Weights>& still) {
  for (const char* name : {"mouthLowerDownLeft", "mouthLowerDownRight"}) {
    const int c = *ChannelIndex(name);
    const std::size_t n = truth.size();
    auto corr = [&](auto a, auto b) {
      double ma = 0, mb = 0;
      for (std::size_t f = 0; f < n; ++f) ma += a(f) / n, mb += b(f) / n;
      double va = 0, vb = 0, cov = 0;
      for (std::size_t f = 0; f < n; ++f)
        va += (a(f) - ma) * (a(f) - ma), vb += (b(f) - mb) * (b(f) - mb),
            cov += (a(f) - ma) * (b(f) - mb);
      return std::array<double, 3>{va > 0 && vb > 0 ? cov / std::sqrt(va * vb) : 0.0,
                                   va > 0 ? cov / va : 0.0, mb - ma};
    };
    const auto t = [&](std::size_t f) { return static_cast<double>(truth[f][c]); };
    const auto e = [&](std::size_t f) { return static_cast<double>(estimate[f][c]); };
    const auto err = [&](std::size_t f) { return e(f) - t(f); };
    double rmse = 0.0, neutral = 0.0, at_zero = 0.0;
    for (std::size_t f = 0; f < n; ++f) at_zero += (e(f) < 1e-3 ? 1.0 : 0.0) / n;
    for (std::size_t f = 0; f < n; ++f) rmse += err(f) * err(f) / n;
    for (const Weights& w : still) neutral += w[c] / still.size();
    const auto te = corr(t, e);
    int follows = c;
    double best = 0.0;
    for (int o = kFirstLowerChannel; o < kChannelCount; ++o) {
      double mo = 0.0, vo = 0.0;
      for (std::size_t f = 0; f < n; ++f) mo += truth[f][o] / n;
      for (std::size_t f = 0; f < n; ++f) vo += (truth[f][o] - mo) * (truth[f][o] - mo) / n;
      if (o == c || std::sqrt(vo) <= 0.01) continue;  // Only the channels that move.
      const auto r = corr([&](std::size_t f) { return static_cast<double>(truth[f][o]); }, err);
      if (std::abs(r[0]) > std::abs(best)) best = r[0], follows = o;
    }
    const auto own = corr(t, err);
    std::printf(
        "  track %-11s %s: bias %+.3f RMSE %.3f corr %.2f gain %.2f, at 0 in %.0f%% of frames; "
        "neutral %.3f; error vs own truth %+.2f, vs %s truth %+.2f\n",
        what, name, te[2], std::sqrt(rmse), te[0], te[1], 100 * at_zero, neutral, own[0],
        std::string(kChannels[follows].name).c_str(), best);
  }
}

// MeasureHead (example_rigging_measure.h) with the variant's PersonalizeOptions, and the
// diagnosis above; writes the traces of lowerDown L/R and jawOpen to `trace` when given.
void PrintProbes(const FaceModel& rig, const std::vector<const PersonalFace*>& faces,
                 const std::vector<std::string>& names, std::uint64_t seed);

struct Take {
  std::string file = "facial.csv";
  double start_s = 0.0, fps = 30.0;
  std::int64_t frames = 300;
};
void RunHeadLowerDown(const std::string& file, std::uint64_t seed, const Variant& v,
                      const Take& take, const std::string& trace) {
  Result<FaceModel> rig = LoadFaceModelAny(AssetsRef() / "gltf/facecap" / file);
  Result<ArkitCurves> curves = LoadArkitCurves(AssetsRef() / "curves/livelinkface" / take.file);
  if (!rig.ok() || !curves.ok()) {
    std::fprintf(stderr, "%s: %s\n", file.c_str(),
                 (rig.ok() ? curves.message() : rig.message()).c_str());
    return;
  }
  SyntheticCamera camera(*rig, Headset(seed));
  const Eigen::Isometry3f rig_pose = camera.CameraFromModel();
  std::vector<RgbdFrame> frames(10);
  for (std::size_t f = 0; f < frames.size(); ++f)
    camera.Render({}, Eigen::Isometry3f::Identity(), f / 30.0, &frames[f]);
  const cv::Mat neutral_depth = MedianDepthImage(frames);
  Result<PersonalizeResult> personal =
      Personalize(Generic(), DepthPoints(frames, camera.intrinsics()), v.personalize);
  if (!personal.ok()) {
    std::fprintf(stderr, "%s: %s\n", file.c_str(), personal.message().c_str());
    return;
  }
  std::vector<Weights> performed;
  CameraIntrinsics k;
  std::vector<RiggingExample> examples = Enrol(*rig, seed + 500, &performed, &k);
  examples.push_back(NeutralExample(neutral_depth));
  PersonalFace refined = personal->face;
  Result<ExampleRiggingResult> rigged =
      RigFromExamples(k, examples, refined.camera_from_model, v.options, &refined.model);
  if (!rigged.ok()) {
    std::fprintf(stderr, "%s: %s\n", file.c_str(), rigged.message().c_str());
    return;
  }
  double max_sd = 0.0;
  for (double a : personal->face.identity) max_sd = std::max(max_sd, std::abs(a));
  std::printf("%s seed %llu [%s]: identity largest |a| %.1f sd;", file.c_str(),
              static_cast<unsigned long long>(seed), v.name.c_str(), max_sd);
  for (double a : personal->face.identity) std::printf(" %+.1f", a);
  std::printf("\n");
  PrintAgainstRig(*rig, rig_pose, k, personal->face, refined);
  PersonalFace true_rig;
  true_rig.model = *rig;
  true_rig.camera_from_model = NominalCameraFromModel(*rig);
  PrintBasis("transferred", personal->face.model, personal->face.camera_from_model, k);
  PrintBasis("refined", refined.model, refined.camera_from_model, k);
  PrintBasis("true rig", *rig, rig_pose, k);
  const std::vector<const PersonalFace*> faces = {&personal->face, &refined, &true_rig};
  const auto still = TrackAll(*rig, faces, std::vector<Weights>(30, Weights{}), seed);
  std::vector<Weights> performance(static_cast<std::size_t>(take.frames));
  for (std::size_t f = 0; f < performance.size(); ++f)
    curves->Sample(take.start_s + f / take.fps, &performance[f]);
  std::printf("  take %s from %.1f s, %lld frames at %.0f fps\n", take.file.c_str(), take.start_s,
              static_cast<long long>(take.frames), take.fps);
  const auto estimates = TrackAll(*rig, faces, performance, seed + 1);
  if (still.size() != 3 || estimates.size() != 3) return;
  const char* names[] = {"transferred", "refined", "true rig"};
  PrintWeightRecovery(examples, performed, *rigged);
  std::printf("  rigging: magnitude refined/transferred lowerDown L/R %.2f / %.2f, jawOpen %.2f\n",
              rigged->magnitude_ratio[*ChannelIndex("mouthLowerDownLeft")],
              rigged->magnitude_ratio[*ChannelIndex("mouthLowerDownRight")],
              rigged->magnitude_ratio[*ChannelIndex("jawOpen")]);
  PrintProbes(*rig, faces, {names[0], names[1], names[2]}, seed + 1);
  for (int i = 0; i < 3; ++i) {
    const LowerFaceScore s = ScoreLowerFace(performance, estimates[i], 0.01);
    std::printf("  %-11s RMSE %.4f, mean correlation %.3f over %d\n", names[i], s.rmse,
                s.correlation, s.moving);
    PrintTracking(names[i], performance, estimates[i], still[i]);
  }
  PrintChannels("refined", performance, estimates[1]);
  PrintChannels("transferred", performance, estimates[0]);
  if (trace.empty()) return;
  std::string csv = "frame";
  for (const char* ch : {"mouthLowerDownLeft", "mouthLowerDownRight", "jawOpen"})
    for (const char* m : {"truth", "transferred", "refined", "true_rig"})
      csv += std::string(",") + ch + "." + m;
  csv += "\n";
  for (std::size_t f = 0; f < performance.size(); ++f) {
    csv += std::to_string(f);
    for (const char* ch : {"mouthLowerDownLeft", "mouthLowerDownRight", "jawOpen"}) {
      const int c = *ChannelIndex(ch);
      char cell[64];
      std::snprintf(cell, sizeof cell, ",%.4f,%.4f,%.4f,%.4f", performance[f][c],
                    estimates[0][f][c], estimates[1][f][c], estimates[2][f][c]);
      csv += cell;
    }
    csv += "\n";
  }
  const fs::path out = fs::path(trace) /
                       (fs::path(file).stem().string() + "_" + fs::path(take.file).stem().string() +
                        "_seed" + std::to_string(seed) + "_limit" +
                        std::to_string(static_cast<int>(v.personalize.identity_limit_sd)) + ".csv");
  if (Status s = WriteFileAtomically(out, csv); !s.ok())
    std::fprintf(stderr, "%s: %s\n", out.string().c_str(), s.message().c_str());
  else
    std::printf("  trace: %s\n", out.string().c_str());
  std::fflush(stdout);
}

// Isolated probes of `faces`, the rig rendered in wearing `seed`.
void PrintProbes(const FaceModel& rig, const std::vector<const PersonalFace*>& faces,
                 const std::vector<std::string>& names, std::uint64_t seed) {
  // Isolated probes, lowerDown L+R alone from 0 to 0.4,
  // and jawOpen alone from 0 to 0.3 (40 frames each): the slope of each model's lowerDown L and
  // jawOpen estimates on the stimulus separates a target the tracker cannot read from weight the
  // jaw takes.
  for (const char* stimulus : {"mouthLowerDownLeft", "jawOpen"}) {
    const bool lower = std::string(stimulus) != "jawOpen";
    std::vector<Weights> probe(40, Weights{});
    for (std::size_t f = 0; f < probe.size(); ++f) {
      const float x = (lower ? 0.4f : 0.3f) * f / (probe.size() - 1);
      if (lower) {
        probe[f][*ChannelIndex("mouthLowerDownLeft")] = x;
        probe[f][*ChannelIndex("mouthLowerDownRight")] = x;
      } else {
        probe[f][*ChannelIndex("jawOpen")] = x;
      }
    }
    const auto read = TrackAll(rig, faces, probe, seed);
    if (read.size() != faces.size()) return;
    std::printf("  probe %s%s alone:", stimulus, lower ? "+Right" : "");
    const int sc = *ChannelIndex(stimulus);
    for (std::size_t i = 0; i < faces.size(); ++i) {
      std::printf(" %s", names[i].c_str());
      for (const char* out : {"mouthLowerDownLeft", "jawOpen", "mouthRollLower", "mouthClose"}) {
        const int oc = *ChannelIndex(out);
        double mx = 0, my = 0, sxx = 0, sxy = 0;
        for (std::size_t f = 0; f < probe.size(); ++f)
          mx += probe[f][sc] / probe.size(), my += read[i][f][oc] / probe.size();
        for (std::size_t f = 0; f < probe.size(); ++f)
          sxx += (probe[f][sc] - mx) * (probe[f][sc] - mx),
              sxy += (probe[f][sc] - mx) * (read[i][f][oc] - my);
        std::printf(" %s %+.2f", out, sxy / sxx);
      }
      // Where the stimulus first reads: a dead zone says the model wants the channel below its
      // 0 bound at rest.
      double onset = NAN;
      for (std::size_t f = 0; f < probe.size() && std::isnan(onset); ++f)
        if (read[i][f][sc] >= 0.02f) onset = probe[f][sc];
      std::printf(", reads >= 0.02 from %.2f", onset);
      std::printf(";");
    }
    std::printf("\n");
  }
}

// Which half of the within-4-sd model makes the dead zone: b0 or B. Both personalisations
// (default and identity_limit_sd 4) rigged as the variant says, then the hybrids (the two share
// the generic topology): limited b0 with the default's B, and the default's b0 with the limited B
// (each hybrid in its b0's pose), probed and tracked on the take.
void RunHybrid(const std::string& file, std::uint64_t seed, const Variant& v, const Take& take) {
  Result<FaceModel> rig = LoadFaceModelAny(AssetsRef() / "gltf/facecap" / file);
  Result<ArkitCurves> curves = LoadArkitCurves(AssetsRef() / "curves/livelinkface" / take.file);
  if (!rig.ok() || !curves.ok()) return;
  SyntheticCamera camera(*rig, Headset(seed));
  std::vector<RgbdFrame> frames(10);
  for (std::size_t f = 0; f < frames.size(); ++f)
    camera.Render({}, Eigen::Isometry3f::Identity(), f / 30.0, &frames[f]);
  const cv::Mat neutral_depth = MedianDepthImage(frames);
  std::array<PersonalFace, 2> rigged_faces;
  for (int l = 0; l < 2; ++l) {
    PersonalizeOptions po = v.personalize;
    po.identity_limit_sd = l == 0 ? 0.0 : 4.0;
    Result<PersonalizeResult> personal =
        Personalize(Generic(), DepthPoints(frames, camera.intrinsics()), po);
    if (!personal.ok()) return;
    std::vector<Weights> performed;
    CameraIntrinsics k;
    std::vector<RiggingExample> examples = Enrol(*rig, seed + 500, &performed, &k);
    examples.push_back(NeutralExample(neutral_depth));
    rigged_faces[l] = personal->face;
    Result<ExampleRiggingResult> r = RigFromExamples(k, examples, rigged_faces[l].camera_from_model,
                                                     v.options, &rigged_faces[l].model);
    if (!r.ok()) return;
  }
  PersonalFace b0_limited = rigged_faces[1], b0_default = rigged_faces[0];
  b0_limited.model.expressions = rigged_faces[0].model.expressions;
  b0_default.model.expressions = rigged_faces[1].model.expressions;
  const std::vector<const PersonalFace*> faces = {&rigged_faces[0], &rigged_faces[1], &b0_limited,
                                                  &b0_default};
  const std::vector<std::string> names = {"default", "limit4", "b0-limit4+B-default",
                                          "b0-default+B-limit4"};
  std::printf("%s seed %llu hybrids [%s]:\n", file.c_str(), static_cast<unsigned long long>(seed),
              v.name.c_str());
  PrintProbes(*rig, faces, names, seed + 1);
  const auto still = TrackAll(*rig, faces, std::vector<Weights>(30, Weights{}), seed);
  std::vector<Weights> performance(static_cast<std::size_t>(take.frames));
  for (std::size_t f = 0; f < performance.size(); ++f)
    curves->Sample(take.start_s + f / take.fps, &performance[f]);
  const auto estimates = TrackAll(*rig, faces, performance, seed + 1);
  if (still.size() != faces.size() || estimates.size() != faces.size()) return;
  for (std::size_t i = 0; i < faces.size(); ++i) {
    const LowerFaceScore s = ScoreLowerFace(performance, estimates[i], 0.01);
    std::printf("  %-20s RMSE %.4f, mean correlation %.3f over %d\n", names[i].c_str(), s.rmse,
                s.correlation, s.moving);
    PrintTracking(names[i].c_str(), performance, estimates[i], still[i]);
  }
  std::fflush(stdout);
}

void RunHead(const std::string& file, std::uint64_t seed, const Variant& v) {
  if (v.held_poses || v.performed || v.noise_free) {
    std::fprintf(stderr, "%s: the oracles are for the own person only; skipped\n", file.c_str());
    return;
  }
  if (v.personalize.identity_limit_sd != 0.0) {
    std::fprintf(stderr, "%s [%s]: limit_sd is measured with --lowerdown only; skipped\n",
                 file.c_str(), v.name.c_str());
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
  std::string variant_spec = "default;shrink=0", heads = "own", seeds = "5002", assets, trace;
  bool lowerdown = false, hybrid = false;
  Take take;
  facecast::FlagParser flags(
      "capture_face_rigging_sweep",
      "[--variants LIST] [--heads LIST] [--seeds LIST] [--assets DIR] [--lowerdown [--trace DIR]]",
      "Example rigging's options and oracles: each variant rigs our person 5001 ('own': "
      "personalised through the headset, enrolled with seed SEED, a held-out random performance "
      "tracked) or a facecap head (personalised in wearing SEED, enrolled with SEED + 500, "
      "facial.csv in wearing SEED + 1), and prints RMSE / mean correlation of the unrigged, "
      "rigged and true model. Skips the facecap heads (with a message) when the assets folder is "
      "absent. --lowerdown diagnoses mouthLowerDown on the facecap heads instead (README, \"Why "
      "the transfer does not grow with mit\"): the identity fit, each model's lowerDown target "
      "against the others' as the camera sees them (cosines, the part outside their span), and "
      "its tracking (bias, gain, the neutral, the channel its error follows).");
  flags.AddString(
      "variants", &variant_spec, "LIST",
      "';'-separated variants, each 'default' or comma-separated key=number: shrink, "
      "bands, ratio, probes, floor_mm, smooth, anchor, free_scale, rings, min_weight, "
      "iterations, rests_neutral, quantile (ExampleRiggingOptions), limit_sd (with --lowerdown: "
      "PersonalizeOptions::identity_limit_sd), and for 'own' the oracles "
      "held (the renderer's poses), performed (the performed weights), clean "
      "(noise-free enrolment); default 'default;shrink=0' (the evidence test on, the "
      "default, and off)");
  flags.AddString("heads", &heads, "LIST",
                  "comma-separated: own, or .glb files in ASSETS/gltf/facecap (default own)");
  flags.AddString("seeds", &seeds, "LIST", "comma-separated seeds (default 5002)");
  flags.AddBool("lowerdown", &lowerdown,
                "the mouthLowerDown diagnosis on the facecap heads (variants may set limit_sd, "
                "PersonalizeOptions::identity_limit_sd)");
  flags.AddBool("hybrid", &hybrid,
                "with --lowerdown: instead, swap b0 and B between the default and the within-4-sd "
                "model (which half makes lowerDown's dead zone)");
  flags.AddString("trace", &trace, "DIR",
                  "with --lowerdown: write DIR/HEAD_seedS_limitK.csv, the lowerDown L/R and "
                  "jawOpen traces (truth, transferred, refined, true rig)");
  flags.AddString("take", &take.file, "CSV",
                  "with --lowerdown: the Live Link take in ASSETS/curves/livelinkface (default "
                  "facial.csv)");
  flags.AddDouble("start-s", &take.start_s, "S", "with --lowerdown: the take's first second (0)");
  flags.AddDouble("fps", &take.fps, "FPS", "with --lowerdown: frames per second of the take (30)");
  flags.AddInt("frames", &take.frames, "N", "with --lowerdown: frames tracked (300)");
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
      for (const Variant& v : variants) {
        if (head == "own")
          RunOwn(seed, v);
        else if (lowerdown)
          hybrid ? RunHybrid(head, seed, v, take) : RunHeadLowerDown(head, seed, v, take, trace);
        else
          RunHead(head, seed, v);
      }
  }
  return 0;
}
