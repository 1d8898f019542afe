#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include <sys/stat.h>

#include "macronav/image_io.hpp"

using namespace macronav;

namespace {
std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("macronav_h3_" + name)).string();
}
}  // namespace

TEST(ImageIo, RoundTripGreyAndRgb) {
  std::vector<std::uint8_t> rgb(6 * 5 * 3);
  for (std::size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<std::uint8_t>(i * 37 % 256);
  const std::string png = temp_path("rgb.png"), pgm = temp_path("g.pgm");
  write_image(png, rgb.data(), 6, 5, 3);
  Image8 back = read_image(png);
  EXPECT_EQ(back.rows, 6);
  EXPECT_EQ(back.cols, 5);
  EXPECT_EQ(back.channels, 3);
  EXPECT_EQ(back.data, rgb);  // RGB order preserved (no BGR swap leaks out)
  write_image(pgm, rgb.data(), 6, 15, 1);
  Image8 g = read_image(pgm);
  EXPECT_EQ(g.channels, 1);
  EXPECT_EQ(g.data, rgb);
  std::remove(png.c_str());
  std::remove(pgm.c_str());
}

TEST(ImageIo, ErrorsNameFileAndProblem) {
  EXPECT_THROW(read_image(temp_path("does_not_exist.png")), FileNotFound);
  std::vector<std::uint8_t> px(64 * 64, 200);
  const std::string png = temp_path("t.png");
  write_image(png, px.data(), 64, 64, 1);
  std::ifstream in(png, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  in.close();
  std::ofstream(png, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size() / 2));
  try {
    read_image(png);
    FAIL() << "no exception";
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find(png), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos);
  }
  std::ofstream(png, std::ios::binary) << "P5\n64 64\n255\nshort";
  EXPECT_THROW(read_image(png), FileError);
  std::ofstream(png, std::ios::binary) << "";
  EXPECT_THROW(read_image(png), FileError);
  std::remove(png.c_str());
  EXPECT_THROW(write_image(temp_path("x.nosuchformat"), px.data(), 8, 8, 1), FileError);
  EXPECT_THROW(write_image(temp_path("x.png"), px.data(), 8, 8, 2), std::invalid_argument);
}

namespace {
void expect_file_error(const std::string& path, const std::string& fragment) {
  try {
    read_image(path);
    ADD_FAILURE() << path << ": expected a FileError";
  } catch (const FileNotFound&) {
    ADD_FAILURE() << path << ": FileNotFound, expected FileError";
  } catch (const FileError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    EXPECT_NE(msg.find(fragment), std::string::npos) << msg;
  }
}
}  // namespace

TEST(ImageIo, RefusesNonRegularAndOversizedFiles) {
  expect_file_error(std::filesystem::temp_directory_path().string(), "not a regular file");
  expect_file_error("/dev/zero", "not a regular file");  // would otherwise be read forever
  // A tiny PGM whose header declares 1e6 x 1e6 pixels is refused before any decoding.
  const std::string big = temp_path("huge_header.pgm");
  {
    std::ofstream out(big, std::ios::binary);
    out << "P5\n1000000 1000000\n255\n" << std::string(16, '\0');
  }
  expect_file_error(big, "more than the limit");
  std::remove(big.c_str());
  EXPECT_THROW(read_image(temp_path("missing_dir/none.png")), FileNotFound);
  // Writing never blocks on a FIFO nor replaces a directory.
  const std::string fifo = temp_path("fifo.png");
  std::remove(fifo.c_str());
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const std::uint8_t px[4] = {0, 1, 2, 3};
  EXPECT_THROW(write_image(fifo, px, 2, 2, 1), FileError);
  std::remove(fifo.c_str());
  EXPECT_THROW(write_image(std::filesystem::temp_directory_path().string(), px, 2, 2, 1), FileError);
}
