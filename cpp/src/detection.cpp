// AprilTag tag36h11: the marker image from the family's code, and detection with ViSP.
#include "vsplan/detection.hpp"

#include <visp3/core/vpCameraParameters.h>
#include <visp3/core/vpImage.h>
#include <visp3/detection/vpDetectorAprilTag.h>

#include <cmath>
#include <cstring>
#include <mutex>
#include <string>

#include "visp_convert.hpp"

// ViSP bundles the apriltag library and exports its family constructors from libvisp_detection
// (C++ linkage). The family is read through the apriltag 3 layout of `apriltag_family_t`;
// `family()` checks the fields it can before trusting it.
struct apriltag_family;
apriltag_family* tag36h11_create();
void tag36h11_destroy(apriltag_family* tf);

namespace vsplan {
namespace {

struct FamilyLayout {  // apriltag 3's apriltag_family_t
  std::uint32_t ncodes;
  std::uint64_t* codes;
  int width_at_border;
  int total_width;
  bool reversed_border;
  std::uint32_t nbits;
  std::uint32_t* bit_x;
  std::uint32_t* bit_y;
  std::uint32_t h;
  char* name;
  void* impl;
};

const FamilyLayout& family() {
  static const FamilyLayout* fam = [] {
    const auto* f = reinterpret_cast<const FamilyLayout*>(tag36h11_create());
    if (f == nullptr || f->ncodes != 587 || f->nbits != 36 || f->h != 11 || f->width_at_border != 8 ||
        f->total_width != 10 || f->reversed_border || f->name == nullptr || std::strcmp(f->name, "tag36h11") != 0)
      throw std::runtime_error("tag36h11: ViSP's bundled apriltag family does not have the expected layout "
                               "(apriltag 3: 587 codes of 36 bits, 10 x 10 cells)");
    for (std::uint32_t i = 0; i < f->nbits; ++i)
      if (f->bit_x[i] < 1 || f->bit_x[i] > 6 || f->bit_y[i] < 1 || f->bit_y[i] > 6)
        throw std::runtime_error("tag36h11: a code bit outside the 6 x 6 data cells");
    return f;  // kept for the life of the process
  }();
  return *fam;
}

}  // namespace

int tag36h11_count() { return static_cast<int>(family().ncodes); }
int tag36h11_width() { return family().total_width; }

std::vector<std::uint8_t> tag36h11_image(int id) {
  const FamilyLayout& f = family();
  if (id < 0 || id >= static_cast<int>(f.ncodes))
    throw std::invalid_argument("id: expected a tag36h11 id in [0, " + std::to_string(f.ncodes - 1) + "], got " +
                                std::to_string(id));
  const int w = f.total_width;
  std::vector<std::uint8_t> img(static_cast<size_t>(w) * w, 0);
  // White quiet zone around the black border; data cells white where their code bit is set
  // (most significant bit first), at (bit_x, bit_y) counted from the black border's corner.
  for (int i = 0; i < w; ++i) {
    img[i] = img[static_cast<size_t>(w - 1) * w + i] = 255;
    img[static_cast<size_t>(i) * w] = img[static_cast<size_t>(i) * w + w - 1] = 255;
  }
  const int b = (w - f.width_at_border) / 2;
  const std::uint64_t code = f.codes[id];
  for (std::uint32_t i = 0; i < f.nbits; ++i)
    if ((code >> (f.nbits - 1 - i)) & 1u)
      img[static_cast<size_t>(f.bit_y[i] + b) * w + f.bit_x[i] + b] = 255;
  return img;
}

void TagDetectorSettings::validate() const {
  if (!(decimate >= 1.0) || !std::isfinite(decimate))
    throw std::invalid_argument("decimate: expected a factor >= 1, got " + std::to_string(decimate));
  if (!(blur_sigma >= 0.0) || !std::isfinite(blur_sigma))
    throw std::invalid_argument("blur_sigma: expected a sigma >= 0 pixels, got " + std::to_string(blur_sigma));
  if (threads < 1) throw std::invalid_argument("threads: expected >= 1, got " + std::to_string(threads));
}

struct TagDetector::Impl {
  mutable vpDetectorAprilTag detector{vpDetectorAprilTag::TAG_36h11, vpDetectorAprilTag::HOMOGRAPHY_VIRTUAL_VS};
  vpCameraParameters cam;
  mutable vpImage<unsigned char> image;
  double px = 0, py = 0, u0 = 0, v0 = 0;
};

TagDetector::TagDetector(double tag_size, double px, double py, double u0, double v0,
                         const TagDetectorSettings& settings)
    : impl_(std::make_unique<Impl>()), tag_size_(tag_size) {
  check::positive(tag_size, "tag_size");
  check::positive(px, "px");
  check::positive(py, "py");
  if (!std::isfinite(u0)) throw std::invalid_argument("u0: expected a finite number of pixels");
  if (!std::isfinite(v0)) throw std::invalid_argument("v0: expected a finite number of pixels");
  settings.validate();
  family();  // fail here, not at the first image, if the family cannot be read
  impl_->px = px;
  impl_->py = py;
  impl_->u0 = u0;
  impl_->v0 = v0;
  impl_->detector.setAprilTagQuadDecimate(static_cast<float>(settings.decimate));
  impl_->detector.setAprilTagQuadSigma(static_cast<float>(settings.blur_sigma));
  impl_->detector.setAprilTagNbThreads(settings.threads);
  impl_->detector.setAprilTagRefineEdges(settings.refine_edges);
}

TagDetector::~TagDetector() = default;

std::vector<TagDetection> TagDetector::detect(const std::uint8_t* data, int width, int height, int stride,
                                              int origin_u, int origin_v) const {
  if (data == nullptr) throw std::invalid_argument("image: null");
  if (width < 1 || height < 1)
    throw std::invalid_argument("image: expected at least 1 x 1 pixels, got " + std::to_string(width) + " x " +
                                std::to_string(height));
  if (stride < width) throw std::invalid_argument("image: row stride below the width");
  vpImage<unsigned char>& I = impl_->image;
  if (static_cast<int>(I.getWidth()) != width || static_cast<int>(I.getHeight()) != height)
    I.resize(static_cast<unsigned>(height), static_cast<unsigned>(width));
  for (int r = 0; r < height; ++r)
    std::memcpy(I[r], data + static_cast<size_t>(r) * stride, static_cast<size_t>(width));

  // apriltag's corners put pixel centres at +0.5 (pixel (0, 0) spans [0, 1]); ours are at integer
  // coordinates, as in ViSP's projection. Shift the principal point for the pose, the corners on output.
  const double du = 0.5 - origin_u, dv = 0.5 - origin_v;
  impl_->cam.initPersProjWithoutDistortion(impl_->px, impl_->py, impl_->u0 + du, impl_->v0 + dv);
  std::vector<vpHomogeneousMatrix> poses;
  std::vector<TagDetection> out;
  if (!impl_->detector.detect(I, tag_size_, impl_->cam, poses)) return out;
  const std::vector<int> ids = impl_->detector.getTagsId();
  const std::vector<std::vector<vpImagePoint>> corners = impl_->detector.getTagsCorners();
  // docs/method.md s.1: the measurement is the pose of the target frame; ViSP's tag frame is the
  // printed one turned half a turn about x (y up, z out of the print).
  Mat4 flip = Mat4::Identity();
  flip(1, 1) = flip(2, 2) = -1.0;
  for (size_t k = 0; k < poses.size() && k < ids.size() && k < corners.size(); ++k) {
    TagDetection d;
    d.id = ids[k];
    for (size_t j = 0; j < 4 && j < corners[k].size(); ++j) {
      d.corners(static_cast<Eigen::Index>(j), 0) = corners[k][j].get_u() - du;
      d.corners(static_cast<Eigen::Index>(j), 1) = corners[k][j].get_v() - dv;
    }
    d.cTo = detail::to_eigen(poses[k]) * flip;
    out.push_back(d);
  }
  return out;
}

}  // namespace vsplan
