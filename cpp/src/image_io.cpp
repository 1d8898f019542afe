#include "macronav/image_io.hpp"

#include <cctype>
#include <cstring>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sys/stat.h>

#include "file_bytes.hpp"
#include "macronav/grid.hpp"

namespace macronav {

namespace {

[[noreturn]] void fail(const std::string& path, const std::string& problem) { throw FileError(path + ": " + problem); }

void check_pixels(const std::string& path, long long width, long long height) {
  if (width > kMaxImagePixels || height > kMaxImagePixels || width * height > kMaxImagePixels)
    fail(path, "image header declares " + std::to_string(width) + " x " + std::to_string(height) +
                   " pixels, more than the limit of " + std::to_string(kMaxImagePixels));
}

// Parses the header of a binary PNM (P5 grey / P6 colour) file and checks that the pixel data is complete.
void check_pnm(const std::string& path, const std::vector<std::uint8_t>& bytes) {
  const bool colour = bytes[1] == '6';
  std::size_t pos = 2;
  long long fields[3];
  for (long long& field : fields) {
    while (pos < bytes.size()) {  // whitespace and comments
      if (bytes[pos] == '#') {
        while (pos < bytes.size() && bytes[pos] != '\n') ++pos;
      } else if (std::isspace(bytes[pos])) {
        ++pos;
      } else {
        break;
      }
    }
    if (pos >= bytes.size() || !std::isdigit(bytes[pos])) fail(path, "truncated or malformed PNM header");
    field = 0;
    while (pos < bytes.size() && std::isdigit(bytes[pos]) && field < (1LL << 40)) field = field * 10 + (bytes[pos++] - '0');
  }
  if (fields[0] <= 0 || fields[1] <= 0 || fields[2] <= 0 || fields[2] > 65535)
    fail(path, "malformed PNM header (width, height and maxval must be positive)");
  check_pixels(path, fields[0], fields[1]);
  ++pos;  // the single whitespace byte after maxval
  const long long need = fields[0] * fields[1] * (colour ? 3 : 1) * (fields[2] > 255 ? 2 : 1);
  const long long have = static_cast<long long>(bytes.size()) - static_cast<long long>(pos);
  if (have < need)
    fail(path, "truncated PNM file: expected " + std::to_string(need) + " bytes of pixel data, found " +
                   std::to_string(have < 0 ? 0 : have));
}

}  // namespace

Image8 read_image(const std::string& path) {
  // Regular files only (a directory, FIFO or device such as /dev/zero is refused, never waited on or read
  // forever), and never more than kMaxImageFileBytes into memory.
  std::vector<std::uint8_t> bytes = detail::read_regular_file(path, static_cast<std::size_t>(kMaxImageFileBytes));
  if (bytes.empty()) fail(path, "empty file");
  static const std::uint8_t kPngMagic[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (bytes.size() >= 8 && std::memcmp(bytes.data(), kPngMagic, 8) == 0) {
    if (bytes.size() < 20 || std::memcmp(bytes.data() + bytes.size() - 8, "IEND", 4) != 0)
      fail(path, "truncated PNG file (no IEND chunk at the end)");
    if (bytes.size() >= 24 && std::memcmp(bytes.data() + 12, "IHDR", 4) == 0) {
      const auto be32 = [&](std::size_t at) {
        return (static_cast<long long>(bytes[at]) << 24) | (static_cast<long long>(bytes[at + 1]) << 16) |
               (static_cast<long long>(bytes[at + 2]) << 8) | static_cast<long long>(bytes[at + 3]);
      };
      check_pixels(path, be32(16), be32(20));
    }
  } else if (bytes.size() >= 2 && bytes[0] == 'P' && (bytes[1] == '5' || bytes[1] == '6')) {
    check_pnm(path, bytes);
  }
  cv::Mat img;
  try {
    img = cv::imdecode(cv::Mat(1, static_cast<int>(bytes.size()), CV_8U, bytes.data()), cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    fail(path, std::string("cannot decode image (") + e.what() + ")");
  }
  if (img.empty()) fail(path, "corrupt or unrecognised image data");
  if (img.depth() != CV_8U) fail(path, "only 8-bit images are supported");
  Image8 out;
  out.rows = img.rows;
  out.cols = img.cols;
  out.channels = img.channels();
  if (out.channels == 3)
    cv::cvtColor(img, img, cv::COLOR_BGR2RGB);
  else if (out.channels == 4)
    cv::cvtColor(img, img, cv::COLOR_BGRA2RGBA);
  else if (out.channels != 1)
    fail(path, "unsupported channel count " + std::to_string(out.channels));
  if (!img.isContinuous()) img = img.clone();
  out.data.assign(img.data, img.data + img.total() * img.elemSize());
  return out;
}

void write_image(const std::string& path, const std::uint8_t* data, int rows, int cols, int channels) {
  if (rows <= 0 || cols <= 0) throw InvalidArgument("write_image: image must be non-empty");
  if (channels != 1 && channels != 3 && channels != 4)
    throw InvalidArgument("write_image: channels must be 1, 3 or 4, got " + std::to_string(channels));
  // Never write into a FIFO (the write would block until someone reads), a device or a directory.
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode))
    fail(path, "exists and is not a regular file (directory, FIFO or device); not written");
  cv::Mat src(rows, cols, CV_8UC(channels), const_cast<std::uint8_t*>(data));
  cv::Mat img;
  if (channels == 3)
    cv::cvtColor(src, img, cv::COLOR_RGB2BGR);
  else if (channels == 4)
    cv::cvtColor(src, img, cv::COLOR_RGBA2BGRA);
  else
    img = src;
  bool ok = false;
  try {
    ok = cv::imwrite(path, img);
  } catch (const cv::Exception& e) {
    fail(path, std::string("cannot write image (") + e.what() + ")");
  }
  if (!ok) fail(path, "cannot write image (unknown extension or unwritable path)");
}

}  // namespace macronav
