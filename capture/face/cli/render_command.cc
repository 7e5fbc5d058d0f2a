// facecast-capture render: the synthetic RGB-D camera writes a recorded sequence.
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "command.h"
#include "depth_preview.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/gltf_avatar.h"
#include "facecast/capture/face/sequence.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/shared/arkit_curves.h"
#include "facecast/shared/cli.h"
#include "facecast/shared/files.h"
#include "facecast/shared/flags.h"
#include "facecast/shared/progress.h"

namespace facecast::capture::face {
namespace {

int RunRender(int argc, char** argv) {
  std::string out, curves_path, face_path, avatar_path;
  std::int64_t seed = 1, frames = -1;
  double fps = 30.0, jitter_mm = 0.0, jitter_deg = 0.0, activity = 0.35;
  bool neutral = false, clean = false, generic_deltas = false, no_hmd = false, preview = false;
  double seat_mm = 3.0, seat_deg = 3.0;
  FlagParser flags(
      argv[0], "--out SEQ_DIR [--curves X.csv] [--seed S] [options]",
      "Renders the synthetic head-mounted RGB-D camera (320x240, 15 cm from the mouth) into a\n"
      "recorded sequence folder (capture/face/README.md), with truth.csv (the 28 weights actually\n"
      "rendered, t + b.<name>) and landmarks.csv (lip landmark pixels). Without --curves a random\n"
      "performance is rendered; --curves takes either ARKit curve format, resampled to --fps.\n"
      "--seed picks the identity (avatar number S of the generated model; 0 = mean face), the\n"
      "lighting, the noise and the headset's seat. --avatar HEAD.glb renders any glTF head with\n"
      "ARKit-named morph targets instead (textures, node transforms, skins and scale honoured; "
      "the\n"
      "headset pose found from the head's own geometry; its own targets driven by the weights).\n"
      "Every render models the headset body, which hides the face above its lower rim at about\n"
      "mid-nose (--no-hmd shows the whole face), seated a few mm and degrees differently per\n"
      "wearing (--seat-mm, --seat-deg; per seed). SEQ_DIR/camera_from_model.txt holds the pose.");
  flags.AddString("out", &out, "SEQ_DIR", "output folder (created)", FlagParser::kRequired);
  flags.AddString("curves", &curves_path, "X.csv",
                  "ARKit curves to perform (Live Link Face or time,<names> CSV)");
  flags.AddInt("seed", &seed, "S", "identity, lighting and noise seed (default 1)");
  flags.AddInt("frames", &frames, "N", "number of frames (default: the curves' duration, or 90)");
  flags.AddDouble("fps", &fps, "HZ", "frame rate (default 30)");
  flags.AddString("face", &face_path, "PATH",
                  "face model (.fcface or ARKit-named .glb; default: the generated one)");
  flags.AddString("avatar", &avatar_path, "HEAD.glb",
                  "any glTF head with ARKit-named morph targets (per-pixel texture)");
  flags.AddBool("no-hmd", &no_hmd, "no headset body: the camera sees the whole face");
  flags.AddDouble(
      "seat-mm", &seat_mm, "MM",
      "headset seat offset, uniform +-MM per axis per wearing (default 3; 0 = nominal)");
  flags.AddDouble("seat-deg", &seat_deg, "DEG",
                  "headset seat rotation, uniform +-DEG per axis per wearing (default 3)");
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
  flags.AddBool("preview", &preview,
                "also write SEQ_DIR/preview/NNNNNN.png per frame: the depth colour-mapped (near "
                "red, far blue, no measurement black) with a scale in mm, for people; the depth "
                "PNGs stay 16-bit mm");
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  if (seed < 0) return Fail(argv[0], "--seed: expected a non-negative integer (see --help)");
  if (!(fps > 0.0 && fps <= 1000.0))
    return Fail(argv[0], "--fps: expected a rate in (0, 1000] (see --help)");

  if (!(seat_mm >= 0.0 && seat_mm <= 30.0))
    return Fail(argv[0], "--seat-mm: expected millimetres in [0, 30] (see --help)");
  if (!(seat_deg >= 0.0 && seat_deg <= 30.0))
    return Fail(argv[0], "--seat-deg: expected degrees in [0, 30] (see --help)");
  if (!avatar_path.empty() && !face_path.empty())
    return Fail(argv[0], "--avatar and --face are alternatives: give one (see --help)");

  FaceModel face;
  cv::Mat texture;
  if (!avatar_path.empty()) {
    Result<GltfHead> head = LoadGltfHead(avatar_path);
    if (!head.ok()) return Fail(argv[0], head.message());
    face = std::move(head->model);
    texture = std::move(head->texture);
    int channels = 0;
    for (int c = 0; c < kChannelCount; ++c) channels += face.has_expression[c];
    std::fprintf(stderr, "render: %s: %d vertices, %d of %d channels as targets%s%s\n",
                 avatar_path.c_str(), face.neutral.vertex_count(), channels, kChannelCount,
                 texture.empty() ? "" : ", textured", head->skinned ? ", skinned" : "");
  } else if (face_path.empty()) {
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
  options.hmd = !no_hmd;
  options.seat_mm = seat_mm;
  options.seat_deg = seat_deg;
  SyntheticCamera camera(face, options);
  if (!texture.empty()) camera.SetTexture(texture);
  Result<std::unique_ptr<SequenceWriter>> writer = SequenceWriter::Create(out, options.intrinsics);
  if (!writer.ok()) return Fail(argv[0], writer.message());
  std::mt19937_64 rng(static_cast<std::uint64_t>(seed) + 99);
  std::normal_distribution<float> gauss(0.0f, 1.0f);
  if (preview) {
    std::error_code ec;
    std::filesystem::create_directories(std::filesystem::path(out) / "preview", ec);
    if (ec) return Fail(argv[0], out + "/preview: cannot create the folder: " + ec.message());
  }
  RgbdFrame frame;
  // In place on a terminal; whole lines at most once a second into a log.
  ProgressLine progress;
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
    if (preview) {
      char name[32];
      std::snprintf(name, sizeof name, "%06zu.png", f);
      const std::filesystem::path path = std::filesystem::path(out) / "preview" / name;
      std::vector<unsigned char> png;
      if (!cv::imencode(".png", DepthPreview(frame.depth, options.intrinsics.depth_unit_m), png))
        return Fail(argv[0], path.string() + ": PNG encoding failed");
      if (Status s = WriteFileAtomically(path, std::string(png.begin(), png.end())); !s.ok())
        return Fail(argv[0], s.message());
    }
    progress.Update("render: %zu/%zu frames", f + 1, weights.size());
  }
  progress.Finish("render: %zu/%zu frames", weights.size(), weights.size());
  if (Status s = (*writer)->Finish(); !s.ok()) return Fail(argv[0], s.message());
  // The pose the tracker should find (the nominal headset pose composed with this wearing's seat).
  std::string pose = "# camera_from_model, 4x4 row-major, metres (model frame -> camera frame)\n";
  const Eigen::Matrix4f m = camera.CameraFromModel().matrix();
  for (int r = 0; r < 4; ++r) {
    char line[160];
    std::snprintf(line, sizeof line, "%.9g %.9g %.9g %.9g\n", m(r, 0), m(r, 1), m(r, 2), m(r, 3));
    pose += line;
  }
  if (Status s = WriteFileAtomically(std::filesystem::path(out) / "camera_from_model.txt", pose);
      !s.ok())
    return Fail(argv[0], s.message());
  std::fprintf(stderr, "render: wrote %s (%zu frames, identity %lld)\n", out.c_str(),
               weights.size(), static_cast<long long>(seed));
  if (preview) {
    std::fprintf(stderr, "render: wrote %s/preview/*.png (colour-mapped depth, for people)\n",
                 out.c_str());
  }
  return 0;
}

const CommandRegistration kRender{
    {"render", "synthetic RGB-D camera -> recorded sequence folder (with truth.csv)", &RunRender}};

}  // namespace
}  // namespace facecast::capture::face
