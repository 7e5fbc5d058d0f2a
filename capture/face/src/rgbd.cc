#include "facecast/capture/face/rgbd.h"

#include <cmath>
#include <nlohmann/json.hpp>

#include "facecast/shared/files.h"

namespace facecast::capture::face {

bool CameraIntrinsics::IsValid(std::string* why) const {
  if (width < 8 || height < 8 || width > 8192 || height > 8192) {
    *why = "width and height must be in [8, 8192]";
    return false;
  }
  if (!(fx > 0.0) || !(fy > 0.0) || !std::isfinite(fx) || !std::isfinite(fy)) {
    *why = "fx and fy must be positive";
    return false;
  }
  if (!std::isfinite(cx) || !std::isfinite(cy)) {
    *why = "cx and cy must be finite";
    return false;
  }
  if (!(depth_unit_m > 0.0) || depth_unit_m > 0.1) {
    *why = "depth_unit_m must be in (0, 0.1]";
    return false;
  }
  return true;
}

Status SaveIntrinsics(const CameraIntrinsics& k, const std::filesystem::path& path) {
  nlohmann::ordered_json j;
  j["width"] = k.width;
  j["height"] = k.height;
  j["fx"] = k.fx;
  j["fy"] = k.fy;
  j["cx"] = k.cx;
  j["cy"] = k.cy;
  j["depth_unit_m"] = k.depth_unit_m;
  return WriteFileAtomically(path, j.dump(2) + "\n");
}

Result<CameraIntrinsics> LoadIntrinsics(const std::filesystem::path& path) {
  Result<std::string> text = ReadFile(path);
  if (!text.ok()) return text.status();
  nlohmann::json j = nlohmann::json::parse(*text, nullptr, false);
  if (j.is_discarded() || !j.is_object())
    return Status::Error(path.string() + ": not a JSON object");
  CameraIntrinsics k;
  auto number = [&](const char* field, double* out, bool required) -> Status {
    if (!j.contains(field)) {
      return required ? Status::Error(path.string() + ": field '" + field + "' is missing")
                      : Status::Ok();
    }
    if (!j[field].is_number())
      return Status::Error(path.string() + ": field '" + field + "': expected a number");
    *out = j[field].get<double>();
    return Status::Ok();
  };
  double w = 0, h = 0;
  FACECAST_RETURN_IF_ERROR(number("width", &w, true));
  FACECAST_RETURN_IF_ERROR(number("height", &h, true));
  FACECAST_RETURN_IF_ERROR(number("fx", &k.fx, true));
  FACECAST_RETURN_IF_ERROR(number("fy", &k.fy, true));
  FACECAST_RETURN_IF_ERROR(number("cx", &k.cx, true));
  FACECAST_RETURN_IF_ERROR(number("cy", &k.cy, true));
  FACECAST_RETURN_IF_ERROR(number("depth_unit_m", &k.depth_unit_m, false));
  if (w != std::floor(w) || h != std::floor(h))
    return Status::Error(path.string() + ": width/height must be integers");
  k.width = static_cast<int>(w);
  k.height = static_cast<int>(h);
  std::string why;
  if (!k.IsValid(&why)) return Status::Error(path.string() + ": " + why);
  return k;
}

}  // namespace facecast::capture::face
