#include "rasterizer.h"

#include <algorithm>
#include <cmath>

namespace facecast::capture::face {

void Rasterize(const Pinhole& cam, const std::vector<Eigen::Vector3f>& positions,
               const std::vector<Eigen::Vector3f>& normals,
               const std::vector<Eigen::Vector3f>& colors,
               const std::vector<std::uint32_t>& indices, RasterOutput* out,
               const std::vector<Eigen::Vector2f>* uvs, const cv::Mat* texture) {
  const bool textured =
      uvs != nullptr && texture != nullptr && !texture->empty() && uvs->size() == positions.size();
  out->depth_m.create(cam.height, cam.width, CV_32F);
  out->color.create(cam.height, cam.width, CV_32FC3);
  out->normal_z.create(cam.height, cam.width, CV_32F);
  out->triangle.create(cam.height, cam.width, CV_32S);
  out->depth_m.setTo(0.0f);
  out->color.setTo(cv::Scalar::all(0.0));
  out->normal_z.setTo(0.0f);
  out->triangle.setTo(-1);
  constexpr float kNear = 0.01f;
  for (std::size_t t = 0; t + 2 < indices.size(); t += 3) {
    const std::uint32_t ia = indices[t], ib = indices[t + 1], ic = indices[t + 2];
    const Eigen::Vector3f& A = positions[ia];
    const Eigen::Vector3f& B = positions[ib];
    const Eigen::Vector3f& C = positions[ic];
    if (A.z() < kNear || B.z() < kNear || C.z() < kNear) continue;
    const float ax = static_cast<float>(cam.fx * A.x() / A.z() + cam.cx),
                ay = static_cast<float>(cam.fy * A.y() / A.z() + cam.cy);
    const float bx = static_cast<float>(cam.fx * B.x() / B.z() + cam.cx),
                by = static_cast<float>(cam.fy * B.y() / B.z() + cam.cy);
    const float cx = static_cast<float>(cam.fx * C.x() / C.z() + cam.cx),
                cy = static_cast<float>(cam.fy * C.y() / C.z() + cam.cy);
    // Counter-clockwise in the model is clockwise in an image whose y points down: keep area < 0.
    const float area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax);
    if (area >= 0.0f) continue;
    const int x0 = std::max(0, static_cast<int>(std::floor(std::min({ax, bx, cx}))));
    const int x1 = std::min(cam.width - 1, static_cast<int>(std::ceil(std::max({ax, bx, cx}))));
    const int y0 = std::max(0, static_cast<int>(std::floor(std::min({ay, by, cy}))));
    const int y1 = std::min(cam.height - 1, static_cast<int>(std::ceil(std::max({ay, by, cy}))));
    if (x0 > x1 || y0 > y1) continue;
    const float inv_area = 1.0f / area;
    const float iza = 1.0f / A.z(), izb = 1.0f / B.z(), izc = 1.0f / C.z();
    for (int y = y0; y <= y1; ++y) {
      float* depth = out->depth_m.ptr<float>(y);
      cv::Vec3f* color = out->color.ptr<cv::Vec3f>(y);
      float* nz = out->normal_z.ptr<float>(y);
      int* tri = out->triangle.ptr<int>(y);
      const float py = static_cast<float>(y);
      for (int x = x0; x <= x1; ++x) {
        const float px = static_cast<float>(x);
        // Barycentric weights (pixel centres at integer coordinates, as the intrinsics assume).
        float wa = ((bx - px) * (cy - py) - (by - py) * (cx - px)) * inv_area;
        float wb = ((cx - px) * (ay - py) - (cy - py) * (ax - px)) * inv_area;
        float wc = 1.0f - wa - wb;
        if (wa < 0.0f || wb < 0.0f || wc < 0.0f) continue;
        const float iz = wa * iza + wb * izb + wc * izc;
        const float z = 1.0f / iz;
        if (depth[x] != 0.0f && depth[x] <= z) continue;
        // Perspective-correct attribute weights.
        const float pa = wa * iza * z, pb = wb * izb * z, pc = wc * izc * z;
        depth[x] = z;
        tri[x] = static_cast<int>(t / 3);
        Eigen::Vector3f col = pa * colors[ia] + pb * colors[ib] + pc * colors[ic];
        if (textured) {
          const Eigen::Vector2f uv = pa * (*uvs)[ia] + pb * (*uvs)[ib] + pc * (*uvs)[ic];
          const float fu = uv.x() - std::floor(uv.x()), fv = uv.y() - std::floor(uv.y());
          const int tx = std::min(texture->cols - 1, static_cast<int>(fu * texture->cols));
          const int ty = std::min(texture->rows - 1, static_cast<int>(fv * texture->rows));
          const cv::Vec3f& texel = texture->at<cv::Vec3f>(ty, tx);
          col = col.cwiseProduct(Eigen::Vector3f(texel[0], texel[1], texel[2]));
        }
        color[x] = cv::Vec3f(col.x(), col.y(), col.z());
        Eigen::Vector3f n = (pa * normals[ia] + pb * normals[ib] + pc * normals[ic]).normalized();
        Eigen::Vector3f ray(static_cast<float>((px - cam.cx) / cam.fx),
                            static_cast<float>((py - cam.cy) / cam.fy), 1.0f);
        nz[x] = std::abs(n.dot(ray.normalized()));
      }
    }
  }
}

}  // namespace facecast::capture::face
