// AprilTag detection: the tag36h11 image decodes to its own id, and the pose of a tag in an
// image rendered here by ray casting (pixel centres at integer coordinates, 4 x 4 supersampling)
// comes back as the pose it was rendered at, in the printed tag frame (x right, y down, z into
// the print) - the half turn about x of ViSP's own tag frame undone.
#include <gtest/gtest.h>

#include "expect_invalid.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <vector>

#include "vsplan/detection.hpp"

namespace vsplan {
namespace {

using test_support::expect_invalid;

constexpr double kPx = 400, kPy = 400, kU0 = 319.5, kV0 = 239.5;
constexpr int kW = 640, kH = 480;

// The grey image of tag `id` (black square of side s) at pose cTo, on a mid-grey background.
std::vector<std::uint8_t> render(int id, double s, const Mat4& cTo) {
  const std::vector<std::uint8_t> cells = tag36h11_image(id);
  const int n = tag36h11_width();
  const double cell = s / 8.0;
  const Mat4 oTc = cTo.inverse();
  const Vec3 c = oTc.topRightCorner<3, 1>();
  const Mat3 R = oTc.topLeftCorner<3, 3>();
  std::vector<std::uint8_t> img(static_cast<size_t>(kW) * kH);
  constexpr int kSub = 4;
  for (int v = 0; v < kH; ++v)
    for (int u = 0; u < kW; ++u) {
      double sum = 0;
      for (int a = 0; a < kSub; ++a)
        for (int b = 0; b < kSub; ++b) {
          const double uu = u - 0.5 + (a + 0.5) / kSub, vv = v - 0.5 + (b + 0.5) / kSub;
          const Vec3 d = R * Vec3((uu - kU0) / kPx, (vv - kV0) / kPy, 1.0);
          double g = 128;
          if (std::abs(d.z()) > 1e-12) {
            const double lam = -c.z() / d.z();
            if (lam > 0) {
              const Vec3 p = c + lam * d;
              const int col = static_cast<int>(std::floor(p.x() / cell + n / 2.0));
              const int row = static_cast<int>(std::floor(p.y() / cell + n / 2.0));
              if (col >= 0 && col < n && row >= 0 && row < n) g = cells[static_cast<size_t>(row) * n + col];
            }
          }
          sum += g;
        }
      img[static_cast<size_t>(v) * kW + u] = static_cast<std::uint8_t>(std::lround(sum / (kSub * kSub)));
    }
  return img;
}

Mat4 pose(const Vec3& rotvec, const Vec3& t) {
  Mat4 T = Mat4::Identity();
  if (rotvec.norm() > 0) T.topLeftCorner<3, 3>() = Eigen::AngleAxisd(rotvec.norm(), rotvec.normalized()).toRotationMatrix();
  T.topRightCorner<3, 1>() = t;
  return T;
}

TEST(Tag36h11, ImageHasBorderAndCode) {
  EXPECT_EQ(tag36h11_count(), 587);
  EXPECT_EQ(tag36h11_width(), 10);
  const auto img = tag36h11_image(0);
  ASSERT_EQ(img.size(), 100u);
  for (int i = 0; i < 10; ++i) {
    EXPECT_EQ(img[i], 255);                    // quiet zone
    EXPECT_EQ(img[10 + 1 + (i % 8)], 0);       // black border, row 1
  }
  int white = 0;
  for (auto p : img) white += p == 255;
  EXPECT_GT(white, 36);                        // the ring plus some data bits
  EXPECT_NE(tag36h11_image(0), tag36h11_image(1));
  expect_invalid([] { tag36h11_image(587); }, "id");
  expect_invalid([] { tag36h11_image(-1); }, "id");
}

TEST(TagDetector, FrontalTagDecodesAndIsUpright) {
  const double s = 0.08;
  const Mat4 cTo = pose(Vec3::Zero(), Vec3(0.01, -0.02, 0.4));
  const auto img = render(7, s, cTo);
  TagDetector det(s, kPx, kPy, kU0, kV0);
  const auto found = det.detect(img.data(), kW, kH, kW);
  ASSERT_EQ(found.size(), 1u);
  EXPECT_EQ(found[0].id, 7);
  // The printed frame: R = I for an upright print facing the camera (ViSP's frame is Rx(pi) of it).
  EXPECT_LT((found[0].cTo.topLeftCorner<3, 3>() - Mat3::Identity()).norm(), 0.05);   // a frontal tag: tilt is the weak direction
  EXPECT_LT((found[0].cTo.topRightCorner<3, 1>() - cTo.topRightCorner<3, 1>()).norm(), 1e-3);
}

TEST(TagDetector, PoseMatchesWithinAPixel) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> r(-0.5, 0.5);
  const double s = 0.06;
  TagDetector det(s, kPx, kPy, kU0, kV0);
  for (int k = 0; k < 6; ++k) {
    const Mat4 cTo = pose(Vec3(0.6 * r(rng), 0.6 * r(rng), 3.0 * r(rng)), Vec3(0.1 * r(rng), 0.08 * r(rng), 0.3 + 0.2 * (r(rng) + 0.5)));
    const auto img = render(3, s, cTo);
    const auto found = det.detect(img.data(), kW, kH, kW);
    ASSERT_EQ(found.size(), 1u) << "pose " << k;
    EXPECT_EQ(found[0].id, 3);
    const Mat4 E = cTo.inverse() * found[0].cTo;
    const double depth = cTo(2, 3);
    // A pixel at this depth is depth / px metres: the position within ~1 px worth sideways.
    EXPECT_LT((E.topRightCorner<2, 1>().norm()), 0.5 * depth / kPx) << "pose " << k;
    EXPECT_LT(std::abs(Eigen::AngleAxisd(Mat3(E.topLeftCorner<3, 3>())).angle()), 0.05) << "pose " << k;
    // Corner j is the projection of the black square's corner j (order and pixel convention).
    const double cx[4] = {-1, 1, 1, -1}, cy[4] = {1, 1, -1, -1};
    Eigen::Vector2d mean_err = Eigen::Vector2d::Zero();
    for (int j = 0; j < 4; ++j) {
      const Eigen::Vector4d P = cTo * Eigen::Vector4d(cx[j] * s / 2, cy[j] * s / 2, 0, 1);
      const Eigen::Vector2d uv(kU0 + kPx * P.x() / P.z(), kV0 + kPy * P.y() / P.z());
      const Eigen::Vector2d err = found[0].corners.row(j).transpose() - uv;
      EXPECT_LT(err.norm(), 0.5) << "pose " << k << " corner " << j;
      mean_err += err / 4;
    }
    EXPECT_LT(mean_err.norm(), 0.25) << "pose " << k;   // no half-pixel shift
  }
}

TEST(TagDetector, WindowOfTheImageGivesTheSamePose) {
  const double s = 0.06;
  const Mat4 cTo = pose(Vec3(0.2, -0.1, 0.4), Vec3(0.05, 0.03, 0.35));
  const auto img = render(9, s, cTo);
  TagDetector det(s, kPx, kPy, kU0, kV0);
  const auto full = det.detect(img.data(), kW, kH, kW);
  ASSERT_EQ(full.size(), 1u);
  const int ou = static_cast<int>(full[0].corners.col(0).minCoeff()) - 30;
  const int ov = static_cast<int>(full[0].corners.col(1).minCoeff()) - 30;
  const int w = 200, h = 180;
  ASSERT_GE(ou, 0);
  ASSERT_GE(ov, 0);
  const auto win = det.detect(img.data() + static_cast<size_t>(ov) * kW + ou, w, h, kW, ou, ov);
  ASSERT_EQ(win.size(), 1u);
  EXPECT_LT((win[0].corners - full[0].corners).cwiseAbs().maxCoeff(), 1e-3);   // apriltag works in float
  EXPECT_LT((win[0].cTo - full[0].cTo).cwiseAbs().maxCoeff(), 1e-5);
}

TEST(TagDetector, EmptyImageFindsNothing) {
  std::vector<std::uint8_t> img(static_cast<size_t>(kW) * kH, 128);
  TagDetector det(0.05, kPx, kPy, kU0, kV0);
  EXPECT_TRUE(det.detect(img.data(), kW, kH, kW).empty());
}

TEST(TagDetector, BadInputNamesIt) {
  expect_invalid([] { TagDetector(0.0, kPx, kPy, kU0, kV0); }, "tag_size");
  expect_invalid([] { TagDetector(0.05, -1, kPy, kU0, kV0); }, "px");
  TagDetectorSettings s;
  s.decimate = 0.5;
  expect_invalid([&] { TagDetector(0.05, kPx, kPy, kU0, kV0, s); }, "decimate");
  TagDetector det(0.05, kPx, kPy, kU0, kV0);
  std::vector<std::uint8_t> img(16, 0);
  expect_invalid([&] { det.detect(img.data(), 4, 4, 3); }, "stride");
  expect_invalid([&] { det.detect(nullptr, 4, 4, 4); }, "image");
}

}  // namespace
}  // namespace vsplan
