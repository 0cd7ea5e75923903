#include "vsplan/detection.hpp"

#include "bindings.hpp"

namespace vsplan::py_bindings {

void bind_detection(py::module_& m) {
  m.def(
      "tag36h11_image",
      [](int id) {
        const std::vector<std::uint8_t> cells = tag36h11_image(id);
        const py::ssize_t w = tag36h11_width();
        py::array_t<std::uint8_t> a({w, w});
        std::copy(cells.begin(), cells.end(), a.mutable_data());
        return a;
      },
      py::arg("id"),
      "The tag36h11 marker ``id`` as (10, 10) uint8 cells, 255 white, 0 black, rows top to bottom as\n"
      "printed; the outer ring is the white quiet zone and the black square is the inner 8 x 8 cells\n"
      "(the detector's tag size is that square's side).");
  m.def("tag36h11_count", &tag36h11_count, "Number of markers in the tag36h11 family.");

  py::class_<TagDetection>(m, "TagDetection", "One detected AprilTag (vsplan.TagDetector.detect).")
      .def_readonly("id", &TagDetection::id)
      .def_readonly("corners", &TagDetection::corners, "(4, 2) corner pixels (u, v), in the detector's order.")
      .def_readonly("cTo", &TagDetection::cTo,
                    "(4, 4) pose of the tag frame as printed (x right, y down, z into the print) in the camera frame, m.")
      .def("__repr__", [](const TagDetection& d) {
        return "TagDetection(id=" + std::to_string(d.id) + ", z=" + std::to_string(d.cTo(2, 3)) + " m)";
      });

  py::class_<TagDetector>(m, "TagDetector",
                          "A tag36h11 detector (ViSP vpDetectorAprilTag) for one undistorted pinhole camera and one tag side.")
      .def(py::init([](double tag_size, double px, double py, double u0, double v0, double decimate, double blur_sigma,
                       int threads, bool refine_edges) {
             TagDetectorSettings s;
             s.decimate = decimate;
             s.blur_sigma = blur_sigma;
             s.threads = threads;
             s.refine_edges = refine_edges;
             return std::make_unique<TagDetector>(tag_size, px, py, u0, v0, s);
           }),
           py::arg("tag_size"), py::arg("px"), py::arg("py"), py::arg("u0"), py::arg("v0"), py::arg("decimate") = 1.0,
           py::arg("blur_sigma") = 0.0, py::arg("threads") = 1, py::arg("refine_edges") = true,
           "Parameters\n----------\ntag_size : float\n    Side of the black square, m.\npx, py, u0, v0 : float\n"
           "    Focal lengths and principal point, pixels.\ndecimate : float\n    Quad detection on an image decimated by "
           "this factor (>= 1).\nblur_sigma : float\n    Gaussian blur before quad detection, pixels (0: none).\n"
           "threads : int\n    Detector threads.\nrefine_edges : bool\n    Refine the corners on the full image.")
      .def_property_readonly("tag_size", &TagDetector::tag_size, "Side of the black square, m.")
      .def(
          "detect",
          [](const TagDetector& d, py::object image, std::pair<int, int> origin) {
            py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast> a;
            try {
              a = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>::ensure(image);
            } catch (const py::error_already_set&) {
            }
            if (!a || a.ndim() != 2)
              throw std::invalid_argument("image: expected a 2-D uint8 grey image (height, width)" +
                                          std::string(a ? ", got " + std::to_string(a.ndim()) + "-D" : ""));
            const int h = static_cast<int>(a.shape(0)), w = static_cast<int>(a.shape(1));
            std::vector<TagDetection> out;
            {
              py::gil_scoped_release release;
              out = d.detect(a.data(), w, h, w, origin.first, origin.second);
            }
            return out;
          },
          py::arg("image"), py::arg("origin") = std::pair<int, int>(0, 0),
          "Every tag36h11 marker in a grey (height, width) uint8 image: a list of TagDetection.\n\n"
          "``origin`` (u, v): where the image's top-left pixel lies in the camera's full image, when the image\n"
          "is a window of it; corners and poses are then in the full image's terms.");
}

}  // namespace vsplan::py_bindings
