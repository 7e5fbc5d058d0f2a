// facecast-capture make-vrm: any ARKit-named glTF head (ours, a scan, an export) as a VRM avatar.
#include <cstdio>
#include <string>

#include "command.h"
#include "facecast/capture/face/vrm_export.h"
#include "facecast/shared/files.h"
#include "facecast/shared/flags.h"

namespace facecast::capture::face {
namespace {

int RunMakeVrm(int argc, char** argv) {
  std::string in, out;
  std::int64_t version = 1;
  bool perfect_sync = false;
  FlagParser flags(
      argv[0], "--avatar HEAD.glb --out OUT.vrm [--vrm 0|1] [--perfect-sync]",
      "Writes OUT.vrm: the head as a VRM 0.x or 1.0 avatar with a humanoid, preset\n"
      "expressions bound to its ARKit-named morph targets and, with --perfect-sync,\n"
      "one custom expression per ARKit target (capture/face/README.md, \"VRM avatars\").");
  flags.AddString("avatar", &in, "HEAD.glb",
                  "a GLB whose face mesh names a jawOpen target in mesh.extras.targetNames",
                  FlagParser::kRequired);
  flags.AddString("out", &out, "OUT.vrm", "the VRM file to write", FlagParser::kRequired);
  flags.AddInt("vrm", &version, "0|1", "VRM 0.x (0) or 1.0 (1); default 1");
  flags.AddBool("perfect-sync", &perfect_sync, "also ARKit \"perfect sync\" custom expressions");
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  if (version != 0 && version != 1) {
    std::fprintf(stderr, "%s: --vrm %lld: expected 0 (VRM 0.x) or 1 (VRM 1.0)\n", argv[0],
                 static_cast<long long>(version));
    return 2;
  }
  Result<std::string> glb = ReadFile(in);
  if (!glb.ok()) {
    std::fprintf(stderr, "%s: %s\n", argv[0], glb.message().c_str());
    return 1;
  }
  VrmExportOptions options;
  options.version = static_cast<int>(version);
  options.perfect_sync = perfect_sync;
  options.title = std::filesystem::path(in).stem().string();
  if (Status s = WriteVrmAvatar(*glb, options, out); !s.ok()) {
    std::fprintf(stderr, "%s: %s: %s\n", argv[0], in.c_str(), s.message().c_str());
    return 1;
  }
  std::fprintf(stderr, "make-vrm: wrote %s (VRM %s)\n", out.c_str(), version == 0 ? "0.x" : "1.0");
  return 0;
}

const CommandRegistration kMakeVrm{
    {"make-vrm", "turn an ARKit-named glTF head into a VRM 0.x or 1.0 avatar", &RunMakeVrm}};

}  // namespace
}  // namespace facecast::capture::face
