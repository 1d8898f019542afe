// Internal (not installed): reading a whole input file with the checks every file reader of the core needs.
#pragma once

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "macronav/image_io.hpp"

namespace macronav::detail {

/// The bytes of the regular file `path`, read whole. Throws FileNotFound when it does not exist, and FileError
/// (naming the file) when it is not a regular file (a directory, FIFO, device such as /dev/zero, socket), is larger
/// than `max_bytes`, or cannot be read. A FIFO is opened without blocking, so it is refused rather than waited on.
inline std::vector<std::uint8_t> read_regular_file(const std::string& path, std::size_t max_bytes) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    if (errno == ENOENT) throw FileNotFound(path + ": no such file");
    throw FileError(path + ": cannot open (" + std::strerror(errno) + ")");
  }
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) throw FileError(path + ": cannot stat (" + std::strerror(errno) + ")");
  if (!S_ISREG(st.st_mode)) throw FileError(path + ": not a regular file");
  if (st.st_size < 0 || static_cast<std::uint64_t>(st.st_size) > max_bytes)
    throw FileError(path + ": file of " + std::to_string(st.st_size) + " bytes exceeds the limit of " +
                    std::to_string(max_bytes) + " bytes");
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(st.st_size));
  std::size_t got = 0;
  while (got < bytes.size()) {
    const ssize_t k = ::read(fd, bytes.data() + got, bytes.size() - got);
    if (k < 0 && errno == EINTR) continue;
    if (k < 0) throw FileError(path + ": read failed (" + std::strerror(errno) + ")");
    if (k == 0) break;  // shrank while reading
    got += static_cast<std::size_t>(k);
  }
  bytes.resize(got);
  return bytes;
}

}  // namespace macronav::detail
