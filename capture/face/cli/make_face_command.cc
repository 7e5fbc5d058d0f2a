// facecast-capture make-face: writes the project's generated face model and avatars.
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "command.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/gltf_avatar.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/capture/face/vrm_export.h"
#include "facecast/shared/files.h"
#include "facecast/shared/flags.h"

namespace facecast::capture::face {
namespace {

// A noise-free view of `model` from `distance_m` in front of the mouth.
cv::Mat View(const FaceModel& model, const std::array<float, kChannelCount>& weights,
             double distance_m, int size, double focal, float lift_m) {
  SyntheticCameraOptions o;
  o.intrinsics.width = o.intrinsics.height = size;
  o.intrinsics.fx = o.intrinsics.fy = focal;
  o.intrinsics.cx = o.intrinsics.cy = (size - 1) / 2.0;
  o.distance_m = distance_m;
  o.depth_noise_mm = 0.0;
  o.grazing_cos = 0.0;
  o.dropout = 0.0;
  o.light_variation = 0.0;
  o.image_noise = 0.0;
  SyntheticCamera camera(model, o);
  RgbdFrame frame;
  Eigen::Isometry3f motion = Eigen::Isometry3f::Identity();
  motion.translation().y() = -lift_m;  // Brings a point lift_m above the mouth to the image centre.
  camera.Render(weights, motion, 0.0, &frame);
  return frame.color;
}

// DIR/facecast_face_NAME_preview.png: the face, then one tile per channel at full weight.
Status WritePreview(const FaceModel& model, const std::string& path) {
  constexpr int kTile = 200;
  constexpr int kColumns = 6;
  const int rows = (kChannelCount + 1 + kColumns - 1) / kColumns;
  cv::Mat sheet(rows * kTile, kColumns * kTile, CV_8UC3, cv::Scalar::all(0));
  for (int t = 0; t <= kChannelCount; ++t) {
    std::array<float, kChannelCount> w{};
    if (t > 0) w[t - 1] = 1.0f;
    const bool face = t == 0;
    const bool upper = t > 0 && kChannels[t - 1].region == Region::kUpperFace;
    cv::Mat tile = face    ? View(model, w, 0.55, kTile, 450.0, 0.0f)
                   : upper ? View(model, w, 0.30, kTile, 450.0, 0.055f)
                           : View(model, w, 0.30, kTile, 600.0, 0.0f);
    cv::putText(tile, face ? std::string("neutral") : std::string(kChannels[t - 1].name), {4, 14},
                cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(255, 255, 255), 1);
    tile.copyTo(sheet(cv::Rect((t % kColumns) * kTile, (t / kColumns) * kTile, kTile, kTile)));
  }
  std::vector<unsigned char> png;
  if (!cv::imencode(".png", sheet, png)) return Status::Error(path + ": PNG encoding failed");
  return WriteFileAtomically(path, std::string(png.begin(), png.end()));
}

int RunMakeFace(int argc, char** argv) {
  std::string out;
  std::vector<std::string> avatars;
  FlagParser flags(
      argv[0],
      "--out DIR [--identity K] [--avatar NAME=K ...] [--preview] [--vrm 0|1 ...] "
      "[--perfect-sync]",
      "Generates the face model deterministically and writes DIR/facecast_face.fcface (mean\n"
      "face, 28 generic expressions, identity model) and one glTF avatar per --avatar:\n"
      "DIR/facecast_face_NAME.glb with identity number K (0 = mean face): the face with its 28\n"
      "channel targets, plus eyes and lids, brows, teeth, tongue, hair, neck and shoulders\n"
      "(capture/face/README.md, \"glTF avatars\"). With --vrm V, also\n"
      "DIR/facecast_face_NAME_vrmV.vrm: the avatar as VRM 0.x (V = 0) or 1.0 (V = 1), with a\n"
      "humanoid and preset expressions (capture/face/README.md, \"VRM avatars\").");
  flags.AddString("out", &out, "DIR", "output folder (created when missing)",
                  FlagParser::kRequired);
  flags.AddStringList("avatar", &avatars, "NAME=K", "avatars to write (default: a=1 b=2)");
  std::int64_t identity = -1;
  flags.AddInt("identity", &identity, "K", "also write DIR/facecast_face_K.glb, avatar number K");
  bool preview = false;
  flags.AddBool("preview", &preview,
                "also write DIR/facecast_face_NAME_preview.png (face + every channel)");
  std::vector<std::string> vrm_versions;
  flags.AddStringList("vrm", &vrm_versions, "0|1",
                      "also write DIR/facecast_face_NAME_vrmV.vrm, VRM 0.x (0) or 1.0 (1)");
  bool perfect_sync = false;
  flags.AddBool("perfect-sync", &perfect_sync,
                "the VRM files also carry ARKit \"perfect sync\" custom expressions");
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  for (const std::string& v : vrm_versions) {
    if (v != "0" && v != "1") {
      std::fprintf(stderr, "%s: --vrm '%s': expected 0 (VRM 0.x) or 1 (VRM 1.0)\n", argv[0],
                   v.c_str());
      return 2;
    }
  }
  if (avatars.empty()) avatars = {"a=1", "b=2"};
  if (identity >= 0) avatars.push_back(std::to_string(identity) + "=" + std::to_string(identity));

  // Like render and simulate: a missing folder is made, and one that cannot be says why.
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec || !std::filesystem::is_directory(out)) {
    std::fprintf(stderr, "%s: --out %s: cannot create the output folder: %s\n", argv[0],
                 out.c_str(), ec ? ec.message().c_str() : "a file of that name is in the way");
    return 1;
  }

  std::fprintf(stderr, "make-face: generating the face model...\n");
  const FaceModel model = GenerateFaceModel();
  std::fprintf(stderr, "make-face: %d vertices, %d triangles, %zu identity components\n",
               model.neutral.vertex_count(), model.neutral.triangle_count(), model.identity.size());
  const std::string model_path = out + "/facecast_face.fcface";
  if (Status s = SaveFaceModel(model, model_path); !s.ok()) {
    std::fprintf(stderr, "%s: %s\n", argv[0], s.message().c_str());
    return 1;
  }
  std::fprintf(stderr, "make-face: wrote %s\n", model_path.c_str());
  for (const std::string& spec : avatars) {
    const auto eq = spec.find('=');
    std::uint64_t k = 0;
    try {
      if (eq == std::string::npos || eq == 0) throw std::invalid_argument("no =");
      std::size_t used = 0;
      k = std::stoull(spec.substr(eq + 1), &used);
      if (used != spec.size() - eq - 1) throw std::invalid_argument("junk");
    } catch (const std::exception&) {
      std::fprintf(
          stderr, "%s: --avatar '%s': expected NAME=K with K a non-negative integer (see --help)\n",
          argv[0], spec.c_str());
      return 2;
    }
    const std::string name = spec.substr(0, eq);
    const std::string path = out + "/facecast_face_" + name + ".glb";
    Result<std::string> glb = EncodeProjectAvatar(model, name, k);
    if (Status s = glb.ok() ? WriteFileAtomically(path, *glb) : glb.status(); !s.ok()) {
      std::fprintf(stderr, "%s: %s\n", argv[0], s.message().c_str());
      return 1;
    }
    std::fprintf(stderr, "make-face: wrote %s (identity %llu)\n", path.c_str(),
                 static_cast<unsigned long long>(k));
    for (const std::string& v : vrm_versions) {
      VrmExportOptions vrm;
      vrm.version = v == "0" ? 0 : 1;
      vrm.perfect_sync = perfect_sync;
      vrm.title = "facecast_face_" + name;
      const std::string vrm_path = out + "/facecast_face_" + name + "_vrm" + v + ".vrm";
      const Status s = WriteVrmAvatar(*glb, vrm, vrm_path);
      if (!s.ok()) {
        std::fprintf(stderr, "%s: %s\n", argv[0], s.message().c_str());
        return 1;
      }
      std::fprintf(stderr, "make-face: wrote %s\n", vrm_path.c_str());
    }
    if (preview) {
      const std::string png = out + "/facecast_face_" + name + "_preview.png";
      if (Status s = WritePreview(MakeAvatar(model, k), png); !s.ok()) {
        std::fprintf(stderr, "%s: %s\n", argv[0], s.message().c_str());
        return 1;
      }
      std::fprintf(stderr, "make-face: wrote %s\n", png.c_str());
    }
  }
  return 0;
}

const CommandRegistration kMakeFace{
    {"make-face", "generate the face model (.fcface) and glTF avatars (deterministic)",
     &RunMakeFace}};

}  // namespace
}  // namespace facecast::capture::face
