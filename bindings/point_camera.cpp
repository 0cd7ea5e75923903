#include "vsplan/point_camera.hpp"

#include "bindings.hpp"

#include <cmath>
#include <memory>

namespace vsplan::py_bindings {

namespace {

Vec6 to_pose6(py::handle z, const std::string& name) { return to_vec(z, name, 6); }

int to_pixels_count(py::handle obj, const std::string& name) {
  if (!py::isinstance<py::int_>(obj) && !(py::isinstance<py::float_>(obj) && obj.cast<double>() == std::floor(obj.cast<double>())))
    throw std::invalid_argument(name + ": expected a whole number of pixels, got " + std::string(py::str(obj)));
  const double v = obj.cast<double>();
  if (!(v >= 1 && v < 1e9)) throw std::invalid_argument(name + ": expected >= 1 pixel, got " + std::string(py::str(obj)));
  return static_cast<int>(v);
}

}  // namespace

void bind_point_camera(py::module_& m) {
  py::class_<CameraIntrinsics>(m, "CameraIntrinsics",
                               R"doc(Pinhole intrinsics of an undistorted image, in pixels.

u = u0 + px x / z, v = v0 + py y / z; pixel centres run over u in [0, width - 1] and
v in [0, height - 1].)doc")
      .def(py::init([](double px, double py_, double u0, double v0, py::object width, py::object height) {
             CameraIntrinsics k(px, py_, u0, v0, to_pixels_count(width, "width"), to_pixels_count(height, "height"));
             k.validate();
             return k;
           }),
           py::arg("px"), py::arg("py"), py::arg("u0"), py::arg("v0"), py::arg("width"), py::arg("height"),
           "Focal lengths px, py and principal point u0, v0 (pixels, > 0); image width and height (pixels, >= 1).")
      .def_readonly("px", &CameraIntrinsics::px, "Focal length along u, pixels.")
      .def_readonly("py", &CameraIntrinsics::py, "Focal length along v, pixels.")
      .def_readonly("u0", &CameraIntrinsics::u0, "Principal point u, pixels.")
      .def_readonly("v0", &CameraIntrinsics::v0, "Principal point v, pixels.")
      .def_readonly("width", &CameraIntrinsics::width, "Image width, pixels.")
      .def_readonly("height", &CameraIntrinsics::height, "Image height, pixels.")
      .def("__repr__", [](const CameraIntrinsics& k) {
        return "CameraIntrinsics(px=" + std::to_string(k.px) + ", py=" + std::to_string(k.py) + ", u0=" + std::to_string(k.u0) +
               ", v0=" + std::to_string(k.v0) + ", width=" + std::to_string(k.width) + ", height=" + std::to_string(k.height) + ")";
      });

  py::class_<PointCamera, Camera, std::shared_ptr<PointCamera>>(m, "PointCamera",
                          R"doc(A camera on the tool frame that sees n >= 4 known target points.

It measures the same pose6 as EyeInHandCamera (measure, measurement_jacobian, noise_cov and
visible are those of Camera; they raise ValueError saying which point is where when the target
is not visible); its noise covariance is that of a pose
estimated from pixels with independent N(0, pixel_std^2) noise, pixel_std^2 (G'G)^-1 with
G = d pixels / d pose6 (a full 6x6); the target is visible when every point is in front of the
camera and inside the image by margin_px.)doc")
      .def(py::init([](py::object hand_eye, const CameraIntrinsics& intrinsics, py::object points, double pixel_std,
                       double margin_px) {
             return std::make_shared<PointCamera>(to_transform(hand_eye, "hand_eye"), intrinsics,
                                                  to_mat(points, "points", -1, 3), pixel_std, margin_px);
           }),
           py::arg("hand_eye"), py::arg("intrinsics"), py::arg("points"), py::arg("pixel_std"), py::arg("margin_px") = 0.0,
           "hand_eye = eTc (4, 4); points (n, 3) in the target frame, m, n >= 4, not collinear; pixel_std > 0 and\n"
           "margin_px >= 0, pixels.")
      .def_static("square_marker", &PointCamera::square_marker, py::arg("side"),
                  "(4, 3) corners of a square of that side (m), centred on the target origin, z = 0.")
      .def_property_readonly("intrinsics", &PointCamera::intrinsics, "The CameraIntrinsics.")
      .def_property_readonly("points", &PointCamera::points, "(n, 3) target points in the target frame, m.")
      .def_property_readonly("pixel_std", &PointCamera::pixel_std, "Pixel noise std, pixels.")
      .def_property_readonly("margin_px", &PointCamera::margin_px, "Visibility margin inside the image, pixels.")
      .def(
          "pixels",
          [](const PointCamera& c, const Robot& r, py::object q, py::object target) {
            return c.pixels(r, to_vec(q, "q", r.dof()), to_transform(target, "target"));
          },
          py::arg("robot"), py::arg("q"), py::arg("target"), "(n, 2) pixels (u, v) of the target points at q.")
      .def(
          "estimate_pose",
          [](const PointCamera& c, py::object pixels, py::object guess) {
            const Mat uv = to_mat(pixels, "pixels", c.num_points(), 2);
            std::optional<Vec6> g;
            if (!guess.is_none()) g = to_pose6(guess, "guess");
            py::gil_scoped_release release;
            return c.estimate_pose(uv, g);
          },
          py::arg("pixels"), py::arg("guess") = py::none(),
          "pose6 (6,) of cTo from the points' pixels (n, 2), by ViSP vpPose: Lagrange or Dementhon, then\n"
          "virtual visual servoing (also from guess, a pose6, when given; the smaller residual wins).")
      .def(
          "track_pose",
          [](const PointCamera& c, py::object pixels, py::object guess) {
            const Mat uv = to_mat(pixels, "pixels", c.num_points(), 2);
            const Vec6 g = to_pose6(guess, "guess");
            py::gil_scoped_release release;
            return c.track_pose(uv, g);
          },
          py::arg("pixels"), py::arg("guess"),
          "pose6 (6,) of cTo from the points' pixels (n, 2) by virtual visual servoing from guess alone (a pose6),\n"
          "as a tracker refines its last estimate: no linear initialisation, so no flip to a planar marker's\n"
          "mirror pose. The simulated measurement uses it from the true pose. RuntimeError if it fails.")
      .def(
          "project", [](const PointCamera& c, py::object z) { return c.project(to_pose6(z, "z")); }, py::arg("z"),
          "(n, 2) pixels of the points at the pose6 z of cTo; NaN for a point behind the camera.")
      .def(
          "visible_at", [](const PointCamera& c, py::object z) { return c.visible_at(to_pose6(z, "z")); }, py::arg("z"),
          "Whether the target is visible at the pose6 z of cTo.")
      .def(
          "visibility_problem", [](const PointCamera& c, py::object z) { return c.visibility_problem(to_pose6(z, "z")); },
          py::arg("z"), "Why the target is not visible at the pose6 z of cTo, or '' when it is.")
      .def(
          "pixel_jacobian", [](const PointCamera& c, py::object z) { return c.pixel_jacobian(to_pose6(z, "z")); },
          py::arg("z"), "G = d[u_1 v_1 ... u_n v_n] / d pose6 (2n, 6) at z, from ViSP's point interaction matrices.")
      .def(
          "noise_cov_at", [](const PointCamera& c, py::object z) { return c.noise_cov_at(to_pose6(z, "z")); }, py::arg("z"),
          "pixel_std^2 (G'G)^-1 (6, 6) at the pose6 z of cTo (no image-bounds check).")
      .def(
          "bias_at", [](const PointCamera& c, py::object z) { return c.bias_at(to_pose6(z, "z")); }, py::arg("z"),
          "(6,) second-order bias of the least-squares pose estimated from noisy pixels at the pose6 z of cTo\n"
          "(m, rad; docs/method.md s.9.1): -(pixel_std^2 / 2) (G'G)^-1 G' v, v_i = tr((G'G)^-1 Hess_i).")
      .def("__repr__", [](const PointCamera& c) {
        return "PointCamera(points=" + std::to_string(c.num_points()) + ", pixel_std=" + std::to_string(c.pixel_std()) +
               ", margin_px=" + std::to_string(c.margin_px()) + ")";
      });
}

}  // namespace vsplan::py_bindings
