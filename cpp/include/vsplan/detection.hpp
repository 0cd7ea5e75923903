// AprilTag markers: the tag36h11 image (its code bits, for printing or rendering a target) and
// a detector that turns a grey image into tag poses (ViSP's vpDetectorAprilTag inside the source).
//
// Tag frame, as printed: origin at the centre of the black square, x along the image columns
// (left to right as printed), y along the rows (top to bottom), z into the print, away from a
// camera that reads it. A camera looking at an upright print therefore sees cTo with R = I.
// (ViSP's own tag frame is this one turned half a turn about x; the detector converts.)
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "vsplan/common.hpp"

namespace vsplan {

/// The tag36h11 marker `id` as cells, row-major, `tag36h11_width()` x `tag36h11_width()` bytes:
/// 255 white, 0 black; the outer ring of cells is the white quiet zone, the next ring the black
/// border; the black square is 8 of the 10 cells wide. Throws std::invalid_argument unless
/// 0 <= id < tag36h11_count().
VSPLAN_EXPORT std::vector<std::uint8_t> tag36h11_image(int id);
/// Number of markers in the family (587).
VSPLAN_EXPORT int tag36h11_count();
/// Cells across a marker image including its white quiet zone (10).
VSPLAN_EXPORT int tag36h11_width();

/// Settings of the detector (vpDetectorAprilTag / apriltag's detector parameters).
struct VSPLAN_EXPORT TagDetectorSettings {
  /// Quad detection on an image decimated by this factor (>= 1); 1 = full resolution.
  double decimate = 1.0;
  /// Gaussian blur sigma, pixels, before quad detection (0 = none); helps on noisy images.
  double blur_sigma = 0.0;
  /// Worker threads of the detector (>= 1).
  int threads = 1;
  /// Refine the corners on the full image after a decimated detection.
  bool refine_edges = true;
  /// Throws std::invalid_argument naming the field.
  void validate() const;
};

/// One detected marker.
struct VSPLAN_EXPORT TagDetection {
  int id = -1;
  /// Corners in pixels (u, v; pixel centres at integer coordinates), one row each: the printed
  /// tag's corners (-s/2, +s/2), (+s/2, +s/2), (+s/2, -s/2), (-s/2, -s/2) in its frame (x, y).
  Eigen::Matrix<double, 4, 2> corners = Eigen::Matrix<double, 4, 2>::Zero();
  /// Pose of the tag frame (as printed, see above) in the camera frame, m.
  Mat4 cTo = Mat4::Identity();
};

/// A tag36h11 detector for one pinhole camera (undistorted) and one tag side.
/// Not thread-safe: one per thread.
class VSPLAN_EXPORT TagDetector {
 public:
  /// \param tag_size side of the black square, m (> 0).
  /// \param px, py focal lengths, pixels; \param u0, v0 principal point, pixels.
  TagDetector(double tag_size, double px, double py, double u0, double v0,
              const TagDetectorSettings& settings = TagDetectorSettings());
  ~TagDetector();
  TagDetector(const TagDetector&) = delete;
  TagDetector& operator=(const TagDetector&) = delete;

  /// Every tag36h11 marker in a grey image (row-major, `stride` bytes a row, stride >= width).
  /// The image may be a window of the camera's image whose top-left pixel is (origin_u, origin_v)
  /// there; corners and poses are in the full camera image's terms.
  std::vector<TagDetection> detect(const std::uint8_t* image, int width, int height, int stride, int origin_u = 0,
                                   int origin_v = 0) const;

  double tag_size() const { return tag_size_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  double tag_size_;
};

}  // namespace vsplan
