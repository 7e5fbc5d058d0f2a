// facecast-capture render: the synthetic RGB-D camera writes a recorded sequence.
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <string>
#include <vector>

#include "command.h"
#include "depth_preview.h"
#include "facecast/capture/face/example_rigging.h"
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

struct RenderFlags {
  std::string out, curves_path, face_path, avatar_path;
  std::int64_t seed = 1, frames = -1, frames_per_example = 5;
  double fps = 30.0, jitter_mm = 0.0, jitter_deg = 0.0, activity = 0.35;
  bool neutral = false, clean = false, generic_deltas = false, no_hmd = false, preview = false;
  bool examples = false;
  double seat_mm = 3.0, seat_deg = 3.0;
};

std::optional<int> ParseRenderFlags(int argc, char** argv, RenderFlags* f) {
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
  flags.AddString("out", &f->out, "SEQ_DIR", "output folder (created)", FlagParser::kRequired);
  flags.AddString("curves", &f->curves_path, "X.csv",
                  "ARKit curves to perform (Live Link Face or time,<names> CSV)");
  flags.AddInt("seed", &f->seed, "S", "identity, lighting and noise seed (default 1)");
  flags.AddInt("frames", &f->frames, "N",
               "number of frames (default: the curves' duration, or 90)");
  flags.AddDouble("fps", &f->fps, "HZ", "frame rate (default 30)");
  flags.AddString("face", &f->face_path, "PATH",
                  "face model (.fcface or ARKit-named .glb; default: the generated one)");
  flags.AddString("avatar", &f->avatar_path, "HEAD.glb",
                  "any glTF head with ARKit-named morph targets (per-pixel texture)");
  flags.AddBool("no-hmd", &f->no_hmd, "no headset body: the camera sees the whole face");
  flags.AddDouble(
      "seat-mm", &f->seat_mm, "MM",
      "headset seat offset, uniform +-MM per axis per wearing (default 3; 0 = nominal)");
  flags.AddDouble("seat-deg", &f->seat_deg, "DEG",
                  "headset seat rotation, uniform +-DEG per axis per wearing (default 3)");
  flags.AddBool("generic-deltas", &f->generic_deltas,
                "give the person the generic expression deltas (no transfer)");
  flags.AddBool("neutral", &f->neutral,
                "render a neutral face (all weights 0), as personalize wants");
  flags.AddBool("examples", &f->examples,
                "render enrolment examples instead of a performance: the lower-face prompts "
                "(neutral, each lower channel, a few combinations) each held for "
                "--frames-per-example frames after as many frames of rest (relaxed, the same "
                "wearing), performed imprecisely (prompt x U(0.6, 1) plus a "
                "little bleed into related channels), each its own wearing; writes "
                "SEQ_DIR/prompts.csv for `personalize --examples` (truth.csv: the weights "
                "performed)");
  flags.AddInt("frames-per-example", &f->frames_per_example, "N",
               "--examples: frames each prompt is held (default 5)");
  flags.AddBool("noise-free", &f->clean,
                "no depth noise, holes, drop-outs, image noise or lighting variation");
  flags.AddDouble("jitter-mm", &f->jitter_mm, "MM",
                  "random head translation per frame, sigma (default 0)");
  flags.AddDouble("jitter-deg", &f->jitter_deg, "DEG",
                  "random head rotation per frame, sigma (default 0)");
  flags.AddDouble("activity", &f->activity, "P",
                  "random performance: chance a channel is active (default 0.35)");
  flags.AddBool("preview", &f->preview,
                "also write SEQ_DIR/preview/NNNNNN.png per frame: the depth colour-mapped (near "
                "red, far blue, no measurement black) with a scale in mm, for people; the depth "
                "PNGs stay 16-bit mm");
  if (auto exit = flags.Parse(argc, argv)) return exit;
  if (f->seed < 0) return Fail(argv[0], "--seed: expected a non-negative integer (see --help)");
  if (!(f->fps > 0.0 && f->fps <= 1000.0))
    return Fail(argv[0], "--fps: expected a rate in (0, 1000] (see --help)");
  if (!(f->seat_mm >= 0.0 && f->seat_mm <= 30.0))
    return Fail(argv[0], "--seat-mm: expected millimetres in [0, 30] (see --help)");
  if (!(f->seat_deg >= 0.0 && f->seat_deg <= 30.0))
    return Fail(argv[0], "--seat-deg: expected degrees in [0, 30] (see --help)");
  if (f->examples && (f->neutral || !f->curves_path.empty() || f->frames > 0))
    return Fail(argv[0], "--examples renders the prompts: no --neutral, --curves or --frames");
  if (f->frames_per_example < 1 || f->frames_per_example > 300)
    return Fail(argv[0], "--frames-per-example: expected 1 to 300");
  if (!f->avatar_path.empty() && !f->face_path.empty())
    return Fail(argv[0], "--avatar and --face are alternatives: give one (see --help)");
  return std::nullopt;
}

struct RenderedHead {
  FaceModel face;
  cv::Mat texture;  // Empty: the model's own colours.
};

// The head to render: a glTF avatar, a face model file, or generated avatar number --seed.
Result<RenderedHead> LoadRenderedHead(const RenderFlags& f) {
  RenderedHead head;
  const auto seed = static_cast<std::uint64_t>(f.seed);
  if (!f.avatar_path.empty()) {
    Result<GltfHead> gltf = LoadGltfHead(f.avatar_path);
    if (!gltf.ok()) return gltf.status();
    head.face = std::move(gltf->model);
    head.texture = std::move(gltf->texture);
    int channels = 0;
    for (int c = 0; c < kChannelCount; ++c) channels += head.face.has_expression[c];
    std::fprintf(stderr, "render: %s: %d vertices, %d of %d channels as targets%s%s\n",
                 f.avatar_path.c_str(), head.face.neutral.vertex_count(), channels, kChannelCount,
                 head.texture.empty() ? "" : ", textured", gltf->skinned ? ", skinned" : "");
  } else if (f.face_path.empty()) {
    // The person's expressions: the generic ones transferred onto their face (as personalize models
    // it).
    head.face = MakeAvatar(GenerateFaceModel(), seed, /*transfer_expressions=*/!f.generic_deltas);
  } else {
    Result<FaceModel> loaded = LoadFaceModelAny(f.face_path);
    if (!loaded.ok()) return loaded.status();
    head.face = std::move(*loaded);
    if (!head.face.identity.empty())
      head.face = WithIdentity(
          head.face, IdentityCoefficients(seed, static_cast<int>(head.face.identity.size())));
  }
  return head;
}

// The weights of every frame: --curves resampled to --fps, neutral, or a random performance.
Result<std::vector<std::array<float, kChannelCount>>> Performance(const RenderFlags& f) {
  std::vector<std::array<float, kChannelCount>> weights;
  if (f.curves_path.empty()) {
    const int n = f.frames > 0 ? static_cast<int>(f.frames) : 90;
    if (f.neutral) return std::vector<std::array<float, kChannelCount>>(n);
    return RandomPerformance(static_cast<std::uint64_t>(f.seed), n, f.fps, f.activity);
  }
  Result<ArkitCurves> curves = LoadArkitCurves(f.curves_path);
  if (!curves.ok()) return curves.status();
  const int n = f.frames > 0 ? static_cast<int>(f.frames)
                             : static_cast<int>(curves->duration_s() * f.fps) + 1;
  weights.resize(n);
  for (int i = 0; i < n; ++i) curves->Sample(i / f.fps, &weights[i]);
  std::fprintf(stderr, "render: %s: %.2f s of curves -> %d frames at %.0f fps\n",
               f.curves_path.c_str(), curves->duration_s(), n, f.fps);
  return weights;
}

SyntheticCameraOptions CameraOptions(const RenderFlags& f) {
  SyntheticCameraOptions options;
  options.seed = static_cast<std::uint64_t>(f.seed) * 1000003 + 11;
  if (f.clean) {
    options.depth_noise_mm = options.grazing_cos = options.dropout = options.light_variation =
        options.image_noise = 0.0;
  }
  options.hmd = !f.no_hmd;
  options.seat_mm = f.seat_mm;
  options.seat_deg = f.seat_deg;
  return options;
}

Status WritePreview(const std::filesystem::path& path, const RgbdFrame& frame,
                    double depth_unit_m) {
  std::vector<unsigned char> png;
  if (!cv::imencode(".png", DepthPreview(frame.depth, depth_unit_m), png))
    return Status::Error(path.string() + ": PNG encoding failed");
  return WriteFileAtomically(path, std::string(png.begin(), png.end()));
}

// Every frame rendered (with --jitter-* head motion) into the sequence, and its preview.
Status RenderFrames(const RenderFlags& f, SyntheticCamera& camera, double depth_unit_m,
                    const std::vector<std::array<float, kChannelCount>>& weights,
                    SequenceWriter& writer) {
  std::mt19937_64 rng(static_cast<std::uint64_t>(f.seed) + 99);
  std::normal_distribution<float> gauss(0.0f, 1.0f);
  if (f.preview) {
    std::error_code ec;
    std::filesystem::create_directories(std::filesystem::path(f.out) / "preview", ec);
    if (ec) return Status::Error(f.out + "/preview: cannot create the folder: " + ec.message());
  }
  RgbdFrame frame;
  // In place on a terminal; whole lines at most once a second into a log.
  ProgressLine progress;
  for (std::size_t i = 0; i < weights.size(); ++i) {
    const double t = i / f.fps;
    Eigen::Isometry3f motion = Eigen::Isometry3f::Identity();
    if (f.jitter_mm > 0 || f.jitter_deg > 0) {
      const float r = static_cast<float>(f.jitter_deg * 3.14159265358979 / 180.0);
      motion.linear() = (Eigen::AngleAxisf(r * gauss(rng), Eigen::Vector3f::UnitX()) *
                         Eigen::AngleAxisf(r * gauss(rng), Eigen::Vector3f::UnitY()) *
                         Eigen::AngleAxisf(r * gauss(rng), Eigen::Vector3f::UnitZ()))
                            .toRotationMatrix();
      motion.translation() = static_cast<float>(f.jitter_mm * 0.001) *
                             Eigen::Vector3f(gauss(rng), gauss(rng), gauss(rng));
    }
    camera.Render(weights[i], motion, t, &frame);
    if (Status s = writer.Add(frame); !s.ok()) return s;
    writer.AddTruth(t, weights[i]);
    writer.AddLandmarks(t, camera.landmarks());
    if (f.preview) {
      char name[32];
      std::snprintf(name, sizeof name, "%06zu.png", i);
      Status s = WritePreview(std::filesystem::path(f.out) / "preview" / name, frame, depth_unit_m);
      if (!s.ok()) return s;
    }
    progress.Update("render: %zu/%zu frames", i + 1, weights.size());
  }
  progress.Finish("render: %zu/%zu frames", weights.size(), weights.size());
  return Status::Ok();
}

// The pose the tracker should find (the nominal headset pose composed with this wearing's seat).
Status WriteCameraFromModel(const std::string& out, const SyntheticCamera& camera) {
  std::string pose = "# camera_from_model, 4x4 row-major, metres (model frame -> camera frame)\n";
  const Eigen::Matrix4f m = camera.CameraFromModel().matrix();
  for (int r = 0; r < 4; ++r) {
    char line[160];
    std::snprintf(line, sizeof line, "%.9g %.9g %.9g %.9g\n", m(r, 0), m(r, 1), m(r, 2), m(r, 3));
    pose += line;
  }
  return WriteFileAtomically(std::filesystem::path(out) / "camera_from_model.txt", pose);
}

// --examples: every prompt of LowerFacePrompts() held, performed imprecisely, each its own wearing
// (the camera's seed per example), into one sequence with prompts.csv.
Status RenderExamples(const RenderFlags& f, const RenderedHead& head,
                      const SyntheticCameraOptions& base, SequenceWriter& writer) {
  const std::vector<ExamplePrompt>& prompts = LowerFacePrompts();
  std::mt19937_64 rng(static_cast<std::uint64_t>(f.seed) * 7919 + 5);
  RgbdFrame frame;
  ProgressLine progress;
  int index = 0;
  for (std::size_t i = 0; i < prompts.size(); ++i) {
    const ChannelWeights performed = PerformPrompt(prompts[i], rng);
    SyntheticCameraOptions options = base;
    options.seed = base.seed + 1 + i;
    SyntheticCamera camera(head.face, options);
    if (!head.texture.empty()) camera.SetTexture(head.texture);
    // The rest before the hold (relaxed, the same wearing: what the example's pose is locked
    // on), then the hold.
    for (int k = 0; k < 2 * f.frames_per_example; ++k, ++index) {
      const double t = index / f.fps;
      const ChannelWeights weights = k < f.frames_per_example ? ChannelWeights{} : performed;
      camera.Render(weights, Eigen::Isometry3f::Identity(), t, &frame);
      if (Status s = writer.Add(frame); !s.ok()) return s;
      writer.AddTruth(t, weights);
      writer.AddLandmarks(t, camera.landmarks());
    }
    progress.Update("render: example %zu/%zu (%s)", i + 1, prompts.size(), prompts[i].name.c_str());
  }
  progress.Finish("render: %zu examples", prompts.size());
  return SavePromptsCsv(std::filesystem::path(f.out) / "prompts.csv", prompts,
                        static_cast<int>(f.frames_per_example), /*with_rest=*/true);
}

int RunRender(int argc, char** argv) {
  RenderFlags f;
  if (auto exit = ParseRenderFlags(argc, argv, &f)) return *exit;
  Result<RenderedHead> head = LoadRenderedHead(f);
  if (!head.ok()) return Fail(argv[0], head.message());
  const SyntheticCameraOptions options = CameraOptions(f);
  if (f.examples) {
    Result<std::unique_ptr<SequenceWriter>> writer =
        SequenceWriter::Create(f.out, options.intrinsics);
    if (!writer.ok()) return Fail(argv[0], writer.message());
    Status s = RenderExamples(f, *head, options, **writer);
    if (s.ok()) s = (*writer)->Finish();
    if (!s.ok()) return Fail(argv[0], s.message());
    std::fprintf(stderr, "render: wrote %s (%zu examples of %lld frames, prompts.csv)\n",
                 f.out.c_str(), LowerFacePrompts().size(),
                 static_cast<long long>(f.frames_per_example));
    return 0;
  }
  Result<std::vector<std::array<float, kChannelCount>>> weights = Performance(f);
  if (!weights.ok()) return Fail(argv[0], weights.message());
  SyntheticCamera camera(head->face, options);
  if (!head->texture.empty()) camera.SetTexture(head->texture);
  Result<std::unique_ptr<SequenceWriter>> writer =
      SequenceWriter::Create(f.out, options.intrinsics);
  if (!writer.ok()) return Fail(argv[0], writer.message());
  Status s = RenderFrames(f, camera, options.intrinsics.depth_unit_m, *weights, **writer);
  if (s.ok()) s = (*writer)->Finish();
  if (s.ok()) s = WriteCameraFromModel(f.out, camera);
  if (!s.ok()) return Fail(argv[0], s.message());
  std::fprintf(stderr, "render: wrote %s (%zu frames, identity %lld)\n", f.out.c_str(),
               weights->size(), static_cast<long long>(f.seed));
  if (f.preview) {
    std::fprintf(stderr, "render: wrote %s/preview/*.png (colour-mapped depth, for people)\n",
                 f.out.c_str());
  }
  return 0;
}

const CommandRegistration kRender{
    {"render", "synthetic RGB-D camera -> recorded sequence folder (with truth.csv)", &RunRender}};

}  // namespace
}  // namespace facecast::capture::face
