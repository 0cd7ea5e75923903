#include "vsplan/files.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdint>
#include <cstring>
#include <stdexcept>

namespace vsplan {

std::string read_regular_file(const std::string& path, const std::string& what, std::size_t max_bytes) {
  // O_NONBLOCK: opening a FIFO must not wait for a writer; it is refused below.
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    const int e = errno;
    if (e == ENOENT || e == ENOTDIR) throw std::invalid_argument(path + ": no such " + what + " file");
    throw std::invalid_argument(path + ": cannot read the " + what + " file: " + std::strerror(e));
  }
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) throw std::invalid_argument(path + ": cannot read the " + what + " file: " + std::strerror(errno));
  if (S_ISDIR(st.st_mode)) throw std::invalid_argument(path + ": is a folder, not a " + what + " file");
  if (!S_ISREG(st.st_mode))
    throw std::invalid_argument(path + ": not a regular file (a device, pipe or socket); expected a " + what + " file");
  const auto too_large = [&] {
    const std::string limit = max_bytes >= (std::size_t{1} << 20) ? std::to_string(max_bytes >> 20) + " MiB"
                                                                   : std::to_string(max_bytes) + " bytes";
    return std::invalid_argument(path + ": " + what + " file too large: more than " + limit);
  };
  if (static_cast<std::uint64_t>(st.st_size) > max_bytes) throw too_large();
  std::string out;
  char buf[65536];
  while (true) {
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw std::invalid_argument(path + ": cannot read the " + what + " file: " + std::strerror(errno));
    }
    if (n == 0) break;
    out.append(buf, static_cast<std::size_t>(n));
    if (out.size() > max_bytes) throw too_large();
  }
  return out;
}

void check_utf8(const std::string& text, const std::string& path, const std::string& what) {
  const auto byte = [&](std::size_t k) { return static_cast<unsigned char>(text[k]); };
  for (std::size_t i = 0; i < text.size();) {
    const unsigned char c = byte(i);
    std::size_t n = c < 0x80 ? 1 : (c >> 5) == 0x6 ? 2 : (c >> 4) == 0xE ? 3 : (c >> 3) == 0x1E ? 4 : 0;
    bool ok = n > 0 && i + n <= text.size() && !(n == 2 && c < 0xC2);
    for (std::size_t k = 1; ok && k < n; ++k) ok = (byte(i + k) & 0xC0) == 0x80;
    if (!ok) {
      std::size_t line = 1;
      for (std::size_t k = 0; k < i; ++k) line += text[k] == '\n';
      char hex[8];
      std::snprintf(hex, sizeof hex, "0x%02x", c);
      const bool utf16 = text.size() >= 2 && ((byte(0) == 0xFF && byte(1) == 0xFE) || (byte(0) == 0xFE && byte(1) == 0xFF));
      throw std::invalid_argument(path + ": line " + std::to_string(line) + ": the " + what + " file is not UTF-8 text (byte " +
                                  hex + " at offset " + std::to_string(i) + ")" +
                                  (utf16 ? " (it looks like UTF-16: save it as UTF-8)" : ""));
    }
    i += n;
  }
}

}  // namespace vsplan
