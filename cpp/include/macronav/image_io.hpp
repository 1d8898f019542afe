/// @file image_io.hpp
/// @brief 8-bit image files (PNG, PGM/PPM, BMP, JPEG...) through OpenCV, with checks that name the file and
/// the problem for missing, empty, truncated or corrupt files.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace macronav {

/// A file that cannot be read or written, or whose contents are corrupt; the message names the file.
class FileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A file that does not exist (a FileError).
class FileNotFound : public FileError {
 public:
  using FileError::FileError;
};

/// An 8-bit image, row-major with interleaved channels: 1 = grey, 3 = RGB, 4 = RGBA.
struct Image8 {
  int rows = 0;
  int cols = 0;
  int channels = 0;
  std::vector<std::uint8_t> data;  ///< rows * cols * channels bytes
};

/// Largest image file read_image() accepts (bytes): larger files are refused before reading.
constexpr long long kMaxImageFileBytes = 256LL << 20;
/// Largest pixel count a PNG or PGM/PPM header may declare (16384 x 16384).
constexpr long long kMaxImagePixels = 1LL << 28;

/// Reads an 8-bit image (colour returned as RGB / RGBA, not OpenCV's BGR). Throws FileNotFound for a missing
/// file and FileError for a path that is not a regular file (directory, FIFO, device such as /dev/zero), a file
/// over kMaxImageFileBytes, a header declaring over kMaxImagePixels pixels, and an empty, truncated (PNG without
/// IEND, PGM/PPM with short pixel data), undecodable or non-8-bit file.
Image8 read_image(const std::string& path);

/// Writes `rows x cols x channels` bytes (channels 1, 3 = RGB or 4 = RGBA) to `path`; the extension picks the
/// format (".png", ".pgm", ".bmp", ...). Throws FileError when the format is unknown, the path exists but is not a
/// regular file (a FIFO would block the write) or the write fails, and
/// InvalidArgument for a bad shape.
void write_image(const std::string& path, const std::uint8_t* data, int rows, int cols, int channels);

}  // namespace macronav
