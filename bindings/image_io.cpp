// Bindings for macronav/image_io.hpp: 8-bit image files through OpenCV, so Python needs no opencv-python.
#include "macronav/image_io.hpp"

#include <functional>

#include "bind_common.hpp"

namespace macronav::bind {

// Shared with the occupancy3d bindings (.bt files).
std::string path_arg(const py::handle& obj, const char* name);
/// Runs f, turning FileNotFound into FileNotFoundError and other FileErrors into ValueError.
void translating_file_errors(const std::function<void()>& f);

std::string path_arg(const py::handle& obj, const char* name) {
  try {
    return py::str(py::module_::import("os").attr("fspath")(obj)).cast<std::string>();
  } catch (const py::error_already_set&) {
    throw py::type_error(std::string(name) + ": expected a str or os.PathLike path");
  }
}

void translating_file_errors(const std::function<void()>& f) {
  try {
    f();
  } catch (const FileNotFound& e) {
    PyErr_SetString(PyExc_FileNotFoundError, e.what());
    throw py::error_already_set();
  } catch (const FileError& e) {
    throw py::value_error(e.what());
  }
}

void bind_image_io(py::module_& m) {
  m.def(
      "read_image",
      [](py::object path) {
        const std::string p = path_arg(path, "path");
        Image8 img;
        translating_file_errors([&] {
          py::gil_scoped_release release;
          img = read_image(p);
        });
        std::vector<py::ssize_t> shape = {img.rows, img.cols};
        if (img.channels > 1) shape.push_back(img.channels);
        py::array_t<std::uint8_t> out(shape);
        std::memcpy(out.mutable_data(), img.data.data(), img.data.size());
        return out;
      },
      py::arg("path"),
      "Reads an 8-bit image: uint8 (H, W) grey, (H, W, 3) RGB or (H, W, 4) RGBA. FileNotFoundError for a missing "
      "file, ValueError naming the file for an empty, truncated, corrupt or non-8-bit one.");
  m.def(
      "write_image",
      [](py::object path, py::object image) {
        const std::string p = path_arg(path, "path");
        py::array a = as_ndarray(image, "image");
        if (!has_dtype<std::uint8_t>(a))
          throw py::type_error("image: expected dtype uint8, got " + dtype_name(a));
        if (!(a.flags() & py::array::c_style))
          throw py::value_error("image: expected a C-contiguous array (use numpy.ascontiguousarray)");
        int channels = 1;
        if (a.ndim() == 3) {
          channels = static_cast<int>(a.shape(2));
          if (channels != 1 && channels != 3 && channels != 4)
            throw py::value_error("image: expected 1, 3 (RGB) or 4 (RGBA) channels, got " + std::to_string(channels));
        } else if (a.ndim() != 2) {
          throw py::value_error("image: expected shape (H, W) or (H, W, C), got " + std::to_string(a.ndim()) + "-D");
        }
        if (a.shape(0) <= 0 || a.shape(1) <= 0) throw py::value_error("image: must be non-empty");
        const auto* data = static_cast<const std::uint8_t*>(a.data());
        const int rows = static_cast<int>(a.shape(0)), cols = static_cast<int>(a.shape(1));
        translating_file_errors([&] {
          py::gil_scoped_release release;
          write_image(p, data, rows, cols, channels);
        });
      },
      py::arg("path"), py::arg("image"),
      "Writes a uint8 image (H, W) grey, (H, W, 3) RGB or (H, W, 4) RGBA; the extension picks the format. "
      "ValueError naming the file when the format is unknown or the write fails.");
}

}  // namespace macronav::bind
