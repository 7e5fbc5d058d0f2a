// facecast-capture compare-rig: the project's transferred expressions against a real rig's own.
#include <cstdio>
#include <string>

#include "command.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/rig_comparison.h"
#include "facecast/shared/cli.h"
#include "facecast/shared/files.h"
#include "facecast/shared/flags.h"

namespace facecast::capture::face {
namespace {

int RunCompareRig(int argc, char** argv) {
  std::string rig_path, face_path, out;
  std::int64_t frames = 10;
  bool fit_scale = false, headset = false;
  double identity_limit_sd = 0.0;
  FlagParser flags(
      argv[0],
      "--rig HEAD.glb [--face GENERIC.fcface] [--frames N] [--fit-scale] [--headset] [--out "
      "TABLE.txt]",
      "Treats an ARKit rig (any glTF head with ARKit-named morph targets, e.g. facecap) as a\n"
      "user: renders its neutral with the synthetic camera, personalises the generic model to it\n"
      "(identity fit, refinement, deformation transfer) and compares, for each of the 20 "
      "lower-face\n"
      "channels, the rig's own target with the transferred one over the vertices the camera sees:\n"
      "RMS displacement of the rig and of ours, RMS and largest vertex error, error / rig, and "
      "the\n"
      "cosine between the two displacement fields (1 = same direction), the single factor k that\n"
      "brings ours closest to the rig's and the error/rig left after it (shape, not magnitude).\n"
      "Millimetres, camera frame.");
  flags.AddString("rig", &rig_path, "HEAD.glb", "the rig (.glb/.gltf or .fcface)",
                  FlagParser::kRequired);
  flags.AddString("face", &face_path, "GENERIC.fcface",
                  "generic model with identity basis (default: generated)");
  flags.AddInt("frames", &frames, "N", "neutral frames rendered (default 10)");
  flags.AddBool("fit-scale", &fit_scale,
                "personalise with a global scale fitted too (personalize --fit-scale)");
  flags.AddDouble("identity-limit-sd", &identity_limit_sd, "K",
                  "personalise with every identity coefficient held within K sd (personalize "
                  "--identity-limit-sd; default 0 = none)");
  flags.AddBool("headset", &headset,
                "render the neutral through the headset body (hidden above its rim, as a headset "
                "camera sees it) instead of the whole face");
  flags.AddString("out", &out, "TABLE.txt", "also write the table here (atomically)");
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  if (frames < 1 || frames > 1000) return Fail(argv[0], "--frames: expected 1 to 1000");
  Result<FaceModel> rig = LoadFaceModelAny(rig_path);
  if (!rig.ok()) return Fail(argv[0], rig.message());
  FaceModel generic;
  if (face_path.empty()) {
    generic = GenerateFaceModel();
  } else {
    Result<FaceModel> loaded = LoadFaceModelAny(face_path);
    if (!loaded.ok()) return Fail(argv[0], loaded.message());
    generic = std::move(*loaded);
  }
  if (generic.identity.empty())
    return Fail(argv[0], "the generic model has no identity basis (use a generated .fcface)");
  RigComparisonOptions options;
  options.frames = static_cast<int>(frames);
  options.personalize.fit_scale = fit_scale;
  options.headset = headset;
  options.personalize.identity_limit_sd = identity_limit_sd;
  Result<RigComparison> comparison = CompareWithRig(generic, *rig, options);
  if (!comparison.ok()) return Fail(argv[0], rig_path + ": " + comparison.message());
  const std::string table = FormatRigComparison(*comparison);
  std::fputs(table.c_str(), stdout);
  if (!out.empty()) {
    if (Status s = WriteFileAtomically(out, table); !s.ok()) return Fail(argv[0], s.message());
  }
  return 0;
}

const CommandRegistration kCompareRig{
    {"compare-rig",
     "transferred expressions vs a real ARKit rig's own targets, per lower channel (mm)",
     &RunCompareRig}};

}  // namespace
}  // namespace facecast::capture::face
