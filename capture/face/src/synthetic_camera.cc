#include "facecast/capture/face/synthetic_camera.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>

#include "facecast/capture/face/tracker.h"
#include "rasterizer.h"

namespace facecast::capture::face {

struct SyntheticCamera::Impl {
  RasterOutput raster;
};

bool SyntheticCameraOptions::IsValid(std::string* why) const {
  if (!intrinsics.IsValid(why)) return false;
  if (!(distance_m > 0.02 && distance_m < 5.0)) {
    *why = "distance_m must be in (0.02, 5)";
    return false;
  }
  if (!(seat_mm >= 0.0 && seat_mm <= 30.0) || !(seat_deg >= 0.0 && seat_deg <= 30.0)) {
    *why = "seat_mm and seat_deg must be in [0, 30]";
    return false;
  }
  if (depth_noise_mm < 0 || grazing_cos < 0 || grazing_cos >= 1 || dropout < 0 || dropout >= 1 ||
      light_variation < 0 || light_variation > 1 || image_noise < 0) {
    *why = "noise, grazing, dropout and lighting parameters out of range";
    return false;
  }
  if (!(ambient >= 0 && diffuse >= 0 && specular >= 0 && shininess >= 1 && gain > 0 &&
        saturation >= 0 && saturation <= 1 && blur_px >= 0 && blur_px <= 10) ||
      !light_dir_head.allFinite()) {
    *why =
        "appearance out of range: ambient, diffuse, specular >= 0, shininess >= 1, gain > 0, "
        "saturation in [0, 1], blur_px in [0, 10]";
    return false;
  }
  return true;
}

std::vector<std::array<float, kChannelCount>> RandomPerformance(std::uint64_t seed, int frames,
                                                                double fps, double activity) {
  std::vector<std::array<float, kChannelCount>> out(frames);
  std::mt19937_64 rng(seed * 7919 + 17);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double duration = frames / fps;
  for (int c = 0; c < kChannelCount; ++c) {
    const double amplitude = kChannels[c].region == Region::kUpperFace ? 0.33 : 1.0;
    std::vector<double> key_t = {0.0}, key_v = {0.0};
    while (key_t.back() <= duration) {
      key_t.push_back(key_t.back() + 0.4 + 0.6 * u(rng));
      key_v.push_back(u(rng) < activity ? amplitude * u(rng) : 0.0);
    }
    std::size_t k = 0;
    for (int f = 0; f < frames; ++f) {
      const double t = f / fps;
      while (k + 2 < key_t.size() && key_t[k + 1] <= t) ++k;
      const double s = std::clamp((t - key_t[k]) / (key_t[k + 1] - key_t[k]), 0.0, 1.0);
      const double w = 0.5 - 0.5 * std::cos(3.14159265358979323846 * s);
      out[f][c] = static_cast<float>(key_v[k] + w * (key_v[k + 1] - key_v[k]));
    }
  }
  const int jaw = *ChannelIndex("jawOpen"), close = *ChannelIndex("mouthClose");
  for (auto& w : out) w[close] = std::min(w[close], w[jaw]);
  return out;
}

SyntheticCamera::SyntheticCamera(const FaceModel& model, const SyntheticCameraOptions& options)
    : model_(model), options_(options), rng_(options.seed), impl_(std::make_unique<Impl>()) {
  std::string why;
  FACECAST_CHECK(options.IsValid(&why));
  head_ = FindHeadFrame(model_);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  const float v = static_cast<float>(options.light_variation);
  // Light from above-front, direction and gain varying per sequence (model frame, towards the
  // light).
  light_dir_ =
      Eigen::Vector3f(0.3f * u(rng_) * v * 2.0f, 0.5f + 0.3f * u(rng_) * v, 1.0f).normalized();
  light_gain_ = 1.0f + 0.5f * v * u(rng_);
  if (options.light_dir_head.squaredNorm() > 0.0f) light_dir_ = options.light_dir_head.normalized();
  light_dir_ = (head_.model_from_head.linear() * light_dir_).normalized();
  // The seat is drawn after the light so that a camera without one renders as it always did.
  if (options.seat_mm > 0.0 || options.seat_deg > 0.0) {
    const float mm = static_cast<float>(options.seat_mm * 0.001);
    const float rad = static_cast<float>(options.seat_deg * 3.14159265358979323846 / 180.0);
    const float rx = rad * u(rng_), ry = rad * u(rng_), rz = rad * u(rng_);
    seat_.linear() = (Eigen::AngleAxisf(rx, Eigen::Vector3f::UnitX()) *
                      Eigen::AngleAxisf(ry, Eigen::Vector3f::UnitY()) *
                      Eigen::AngleAxisf(rz, Eigen::Vector3f::UnitZ()))
                         .toRotationMatrix();
    const float tx = mm * u(rng_), ty = mm * u(rng_), tz = mm * u(rng_);
    seat_.translation() = Eigen::Vector3f(tx, ty, tz);
  }
  camera_from_model_ = NominalCameraFromHead(head_, options.distance_m, seat_);
  // The headset body in the seated head frame: above the rim, as wide as a headset, from behind the
  // face to 6 cm in front of the nose tip (short of the camera, which hangs further out).
  hmd_box_ = Eigen::AlignedBox3f(
      Eigen::Vector3f(-0.11f, head_.rim_up_m, -0.12f),
      Eigen::Vector3f(0.11f, head_.rim_up_m + 0.12f, head_.nose_tip_head.z() + 0.06f));
  box_from_camera_ = (head_.model_from_head * seat_).inverse() * camera_from_model_.inverse();
  const std::size_t n = model_.neutral.positions.size();
  deformed_.resize(n);
  cam_pos_.resize(n);
  cam_nrm_.resize(n);
  shaded_.resize(n);
}

SyntheticCamera::~SyntheticCamera() = default;

void SyntheticCamera::SetTexture(const cv::Mat& linear_rgb) {
  FACECAST_CHECK(linear_rgb.empty() || linear_rgb.type() == CV_32FC3);
  texture_ = linear_rgb;
}

namespace {

// Entry distance of the ray o + t d (t > 0) into `box`, and the outward normal of the face it
// enters through; false when it misses or starts inside.
bool RayEntersBox(const Eigen::AlignedBox3f& box, const Eigen::Vector3f& o,
                  const Eigen::Vector3f& d, float* t_enter, Eigen::Vector3f* normal) {
  float t0 = 0.0f, t1 = std::numeric_limits<float>::max();
  int axis = -1;
  float sign = 0.0f;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-12f) {
      if (o[a] < box.min()[a] || o[a] > box.max()[a]) return false;
      continue;
    }
    float near = (box.min()[a] - o[a]) / d[a], far = (box.max()[a] - o[a]) / d[a];
    float s = -1.0f;
    if (near > far) std::swap(near, far), s = 1.0f;
    if (near > t0) t0 = near, axis = a, sign = s;
    t1 = std::min(t1, far);
    if (t0 > t1) return false;
  }
  if (axis < 0) return false;  // The camera is inside the box.
  *t_enter = t0;
  *normal = Eigen::Vector3f::Zero();
  (*normal)[axis] = sign;
  return true;
}

}  // namespace

void SyntheticCamera::Render(const std::array<float, kChannelCount>& weights,
                             const Eigen::Isometry3f& head_motion, double time_s, RgbdFrame* out) {
  const FaceMesh& mesh = model_.neutral;
  const std::size_t n = mesh.positions.size();
  deformed_ = mesh.positions;
  for (int c = 0; c < kChannelCount; ++c) {
    const float w = std::clamp(weights[c], 0.0f, 1.0f);
    if (w == 0.0f || !model_.has_expression[c]) continue;
    for (std::size_t v = 0; v < n; ++v) deformed_[v] += w * model_.expressions[c][v];
  }
  for (auto& p : deformed_) p = head_motion * p;
  std::vector<Eigen::Vector3f> normals;
  ComputeNormals(deformed_, mesh.indices, &normals);
  // Lighting drifts slowly within a sequence.
  const float drift = 1.0f + 0.08f * static_cast<float>(options_.light_variation) *
                                 std::sin(static_cast<float>(time_s) * 0.7f);
  const float ambient = static_cast<float>(options_.ambient);
  const float diffuse_gain = static_cast<float>(options_.diffuse);
  const float specular = static_cast<float>(options_.specular);
  const float shininess = static_cast<float>(options_.shininess);
  const Eigen::Vector3f eye = camera_from_model_.inverse().translation();  // Model frame.
  for (std::size_t v = 0; v < n; ++v) {
    cam_pos_[v] = camera_from_model_ * deformed_[v];
    cam_nrm_[v] = camera_from_model_.linear() * normals[v];
    const float diffuse = std::max(0.0f, normals[v].dot(light_dir_));
    shaded_[v] = mesh.colors[v] * (ambient + diffuse_gain * diffuse) * light_gain_ * drift;
    if (specular > 0.0f && diffuse > 0.0f) {
      const Eigen::Vector3f half = ((eye - deformed_[v]).normalized() + light_dir_).normalized();
      const float highlight =
          specular * std::pow(std::max(0.0f, normals[v].dot(half)), shininess) * light_gain_;
      shaded_[v] += Eigen::Vector3f::Constant(highlight);
    }
  }
  Pinhole cam;
  const CameraIntrinsics& k = options_.intrinsics;
  cam.width = k.width;
  cam.height = k.height;
  cam.fx = k.fx;
  cam.fy = k.fy;
  cam.cx = k.cx;
  cam.cy = k.cy;
  RasterOutput& r = impl_->raster;
  const bool textured = !texture_.empty() && mesh.uvs.size() == n;
  Rasterize(cam, cam_pos_, cam_nrm_, shaded_, mesh.indices, &r, textured ? &mesh.uvs : nullptr,
            textured ? &texture_ : nullptr);
  if (options_.hmd) {
    // The headset body hides what lies behind it; its matte dark underside shows in front.
    const Eigen::Matrix3f rot = box_from_camera_.linear();
    const Eigen::Vector3f origin = box_from_camera_.translation();
    for (int y = 0; y < k.height; ++y) {
      float* z = r.depth_m.ptr<float>(y);
      float* nz = r.normal_z.ptr<float>(y);
      cv::Vec3f* col = r.color.ptr<cv::Vec3f>(y);
      for (int x = 0; x < k.width; ++x) {
        const Eigen::Vector3f ray((x - k.cx) / k.fx, (y - k.cy) / k.fy, 1.0f);
        float t = 0.0f;
        Eigen::Vector3f normal;
        if (!RayEntersBox(hmd_box_, origin, rot * ray, &t, &normal)) continue;
        if (z[x] > 0.0f && z[x] <= t) continue;
        z[x] = t;  // The camera ray has unit z, so t is the depth along the optical axis.
        nz[x] = std::abs(normal.dot((rot * ray).normalized()));
        const float shade = 0.04f + 0.04f * nz[x];
        col[x] = cv::Vec3f(shade, shade, shade * 1.1f);
      }
    }
  }

  const cv::Vec3f background(0.10f, 0.10f, 0.12f);
  if (options_.blur_px > 0.0) {
    // The lens blurs the background into the face's edge too, so fill it in first.
    for (int y = 0; y < k.height; ++y) {
      const float* z = r.depth_m.ptr<float>(y);
      cv::Vec3f* col = r.color.ptr<cv::Vec3f>(y);
      for (int x = 0; x < k.width; ++x) {
        if (z[x] <= 0.0f) col[x] = background;
      }
    }
    cv::GaussianBlur(r.color, r.color, cv::Size(0, 0), options_.blur_px);
  }
  const bool blurred = options_.blur_px > 0.0;
  const float gain = static_cast<float>(options_.gain);
  const float saturation = static_cast<float>(options_.saturation);

  out->time_s = time_s;
  out->depth.create(k.height, k.width, CV_16UC1);
  out->color.create(k.height, k.width, CV_8UC3);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const double max_steps = 65535.0;
  for (int y = 0; y < k.height; ++y) {
    const float* z = r.depth_m.ptr<float>(y);
    const float* nz = r.normal_z.ptr<float>(y);
    const cv::Vec3f* col = r.color.ptr<cv::Vec3f>(y);
    std::uint16_t* d = out->depth.ptr<std::uint16_t>(y);
    cv::Vec3b* bgr = out->color.ptr<cv::Vec3b>(y);
    for (int x = 0; x < k.width; ++x) {
      // Colour: background a dim grey-blue; 8-bit with noise, BGR.
      cv::Vec3f c = z[x] > 0.0f || blurred ? col[x] : background;
      if (gain != 1.0f) c *= gain;
      if (saturation != 1.0f) {
        const float grey = 0.2126f * c[0] + 0.7152f * c[1] + 0.0722f * c[2];  // Linear luminance.
        c = cv::Vec3f(grey, grey, grey) + saturation * (c - cv::Vec3f(grey, grey, grey));
      }
      for (int ch = 0; ch < 3; ++ch) {
        double value =
            255.0 * std::pow(std::clamp(static_cast<double>(c[2 - ch]), 0.0, 1.0), 1.0 / 2.2);
        if (options_.image_noise > 0) value += options_.image_noise * gauss(rng_);
        bgr[x][ch] = static_cast<std::uint8_t>(std::clamp(std::lround(value), 0L, 255L));
      }
      // Depth: holes at grazing angles and random drop-outs, noise ~ z^2, quantised.
      double depth = z[x];
      if (depth <= 0.0 || nz[x] < options_.grazing_cos ||
          (options_.dropout > 0 && uniform(rng_) < options_.dropout)) {
        d[x] = 0;
        continue;
      }
      if (options_.depth_noise_mm > 0) {
        const double s = depth / 0.15;
        depth += 0.001 * options_.depth_noise_mm * s * s * gauss(rng_);
      }
      d[x] = static_cast<std::uint16_t>(
          std::clamp(std::round(depth / k.depth_unit_m), 0.0, max_steps));
    }
  }
  landmarks_.clear();
  for (std::int32_t l : model_.landmarks) {
    const Eigen::Vector3f& p = cam_pos_[l];
    landmarks_.emplace_back(static_cast<float>(k.fx * p.x() / p.z() + k.cx),
                            static_cast<float>(k.fy * p.y() / p.z() + k.cy));
  }
}

}  // namespace facecast::capture::face
