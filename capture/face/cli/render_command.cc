// facecast-capture render: the synthetic RGB-D camera writes a recorded sequence.
#include <cstdio>
#include <string>

#include "command.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/sequence.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/shared/arkit_curves.h"
#include "facecast/shared/flags.h"

namespace facecast::capture::face {
namespace {

int Fail(const char* program, const std::string& message) {
  std::fprintf(stderr, "%s: %s\n", program, message.c_str());
  return 1;
}

int RunRender(int argc, char** argv) {
  std::string out, curves_path, face_path;
  std::int64_t seed = 1, frames = -1;
  double fps = 30.0, jitter_mm = 0.0, jitter_deg = 0.0, activity = 0.35;
  bool neutral = false, clean = false, generic_deltas = false;
  FlagParser flags(
      argv[0], "--out SEQ_DIR [--curves X.csv] [--seed S] [options]",
      "Renders the synthetic head-mounted RGB-D camera (320x240, 15 cm from the mouth) into a\n"
      "recorded sequence folder (capture/face/README.md), with truth.csv (the 28 weights actually\n"
      "rendered, t + b.<name>) and landmarks.csv (lip landmark pixels). Without --curves a random\n"
      "performance is rendered; --curves takes either ARKit curve format, resampled to --fps.\n"
      "--seed picks the identity (avatar number S of the generated model; 0 = mean face), the\n"
      "lighting and the noise.");
  flags.AddString("out", &out, "SEQ_DIR", "output folder (created)", FlagParser::kRequired);
  flags.AddString("curves", &curves_path, "X.csv",
                  "ARKit curves to perform (Live Link Face or time,<names> CSV)");
  flags.AddInt("seed", &seed, "S", "identity, lighting and noise seed (default 1)");
  flags.AddInt("frames", &frames, "N", "number of frames (default: the curves' duration, or 90)");
  flags.AddDouble("fps", &fps, "HZ", "frame rate (default 30)");
  flags.AddString("face", &face_path, "PATH",
                  "face model (.fcface or ARKit-named .glb; default: the generated one)");
  flags.AddBool("generic-deltas", &generic_deltas,
                "give the person the generic expression deltas (no transfer)");
  flags.AddBool("neutral", &neutral, "render a neutral face (all weights 0), as personalize wants");
  flags.AddBool("noise-free", &clean,
                "no depth noise, holes, drop-outs, image noise or lighting variation");
  flags.AddDouble("jitter-mm", &jitter_mm, "MM",
                  "random head translation per frame, sigma (default 0)");
  flags.AddDouble("jitter-deg", &jitter_deg, "DEG",
                  "random head rotation per frame, sigma (default 0)");
  flags.AddDouble("activity", &activity, "P",
                  "random performance: chance a channel is active (default 0.35)");
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  if (seed < 0) return Fail(argv[0], "--seed: expected a non-negative integer (see --help)");
  if (!(fps > 0.0 && fps <= 1000.0))
    return Fail(argv[0], "--fps: expected a rate in (0, 1000] (see --help)");

  FaceModel face;
  if (face_path.empty()) {
    // The person's expressions: the generic ones transferred onto their face (as personalize models
    // it).
    face = MakeAvatar(GenerateFaceModel(), static_cast<std::uint64_t>(seed),
                      /*transfer_expressions=*/!generic_deltas);
  } else {
    Result<FaceModel> loaded = LoadFaceModelAny(face_path);
    if (!loaded.ok()) return Fail(argv[0], loaded.message());
    face = std::move(*loaded);
    if (!face.identity.empty())
      face = WithIdentity(face, IdentityCoefficients(static_cast<std::uint64_t>(seed),
                                                     static_cast<int>(face.identity.size())));
  }

  std::vector<std::array<float, kChannelCount>> weights;
  if (!curves_path.empty()) {
    Result<ArkitCurves> curves = LoadArkitCurves(curves_path);
    if (!curves.ok()) return Fail(argv[0], curves.message());
    const int n =
        frames > 0 ? static_cast<int>(frames) : static_cast<int>(curves->duration_s() * fps) + 1;
    weights.resize(n);
    for (int f = 0; f < n; ++f) curves->Sample(f / fps, &weights[f]);
    std::fprintf(stderr, "render: %s: %.2f s of curves -> %d frames at %.0f fps\n",
                 curves_path.c_str(), curves->duration_s(), n, fps);
  } else {
    const int n = frames > 0 ? static_cast<int>(frames) : 90;
    weights = neutral ? std::vector<std::array<float, kChannelCount>>(
                            n, std::array<float, kChannelCount>{})
                      : RandomPerformance(static_cast<std::uint64_t>(seed), n, fps, activity);
  }

  SyntheticCameraOptions options;
  options.seed = static_cast<std::uint64_t>(seed) * 1000003 + 11;
  if (clean) {
    options.depth_noise_mm = options.grazing_cos = options.dropout = options.light_variation =
        options.image_noise = 0.0;
  }
  SyntheticCamera camera(face, options);
  Result<std::unique_ptr<SequenceWriter>> writer = SequenceWriter::Create(out, options.intrinsics);
  if (!writer.ok()) return Fail(argv[0], writer.message());
  std::mt19937_64 rng(static_cast<std::uint64_t>(seed) + 99);
  std::normal_distribution<float> gauss(0.0f, 1.0f);
  RgbdFrame frame;
  for (std::size_t f = 0; f < weights.size(); ++f) {
    const double t = f / fps;
    Eigen::Isometry3f motion = Eigen::Isometry3f::Identity();
    if (jitter_mm > 0 || jitter_deg > 0) {
      const float r = static_cast<float>(jitter_deg * 3.14159265358979 / 180.0);
      motion.linear() = (Eigen::AngleAxisf(r * gauss(rng), Eigen::Vector3f::UnitX()) *
                         Eigen::AngleAxisf(r * gauss(rng), Eigen::Vector3f::UnitY()) *
                         Eigen::AngleAxisf(r * gauss(rng), Eigen::Vector3f::UnitZ()))
                            .toRotationMatrix();
      motion.translation() = static_cast<float>(jitter_mm * 0.001) *
                             Eigen::Vector3f(gauss(rng), gauss(rng), gauss(rng));
    }
    camera.Render(weights[f], motion, t, &frame);
    if (Status s = (*writer)->Add(frame); !s.ok()) return Fail(argv[0], s.message());
    (*writer)->AddTruth(t, weights[f]);
    (*writer)->AddLandmarks(t, camera.landmarks());
    if ((f + 1) % 30 == 0 || f + 1 == weights.size())
      std::fprintf(stderr, "render: %zu/%zu frames\r", f + 1, weights.size());
  }
  std::fprintf(stderr, "\n");
  if (Status s = (*writer)->Finish(); !s.ok()) return Fail(argv[0], s.message());
  std::fprintf(stderr, "render: wrote %s (%zu frames, identity %lld)\n", out.c_str(),
               weights.size(), static_cast<long long>(seed));
  return 0;
}

const CommandRegistration kRender{
    {"render", "synthetic RGB-D camera -> recorded sequence folder (with truth.csv)", &RunRender}};

}  // namespace
}  // namespace facecast::capture::face
