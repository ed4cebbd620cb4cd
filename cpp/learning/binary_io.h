#pragma once
/// @file Little-endian encoding, checksums and durable writes shared by the learning
/// files (Q-tables, the teaching journal). Internal to hrc::learning.

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "common/error.h"

namespace hrc::learning::binary {

/// FNV-1a 64 of @p n bytes.
inline uint64_t fnv1a64(const unsigned char* data, size_t n) {
  uint64_t h = 0xcbf29ce484222325ULL;
  for (size_t i = 0; i < n; ++i) {
    h ^= data[i];
    h *= 0x100000001b3ULL;
  }
  return h;
}

/// Appends @p value little-endian.
template <typename T>
void put(std::vector<unsigned char>* out, T value) {
  unsigned char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  if constexpr (__BYTE_ORDER__ == __ORDER_BIG_ENDIAN__) std::reverse(bytes, bytes + sizeof(T));
  out->insert(out->end(), bytes, bytes + sizeof(T));
}

/// Reads a little-endian value at @p *pos and advances it (the caller checks the size).
template <typename T>
T get(const unsigned char* in, size_t* pos) {
  unsigned char bytes[sizeof(T)];
  std::memcpy(bytes, in + *pos, sizeof(T));
  if constexpr (__BYTE_ORDER__ == __ORDER_BIG_ENDIAN__) std::reverse(bytes, bytes + sizeof(T));
  *pos += sizeof(T);
  T value;
  std::memcpy(&value, bytes, sizeof(T));
  return value;
}

/// Throws ModelError "cannot WHAT KIND 'PATH': strerror; check ...".
[[noreturn]] inline void io_fail(const std::string& what, const std::string& kind,
                                 const std::string& path) {
  throw ModelError("cannot " + what + " " + kind + " '" + path + "': " + std::strerror(errno) +
                   "; check the directory exists and is writable");
}

/// Writes every byte to @p fd, retrying on EINTR.
inline void write_all(int fd, const unsigned char* data, size_t n, const std::string& kind,
                      const std::string& path) {
  size_t done = 0;
  while (done < n) {
    const ssize_t w = ::write(fd, data + done, n - done);
    if (w < 0) {
      if (errno == EINTR) continue;
      io_fail("write", kind, path);
    }
    done += static_cast<size_t>(w);
  }
}

/// The directory part of @p path ("." when there is none).
inline std::string directory_of(const std::string& path) {
  const auto slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

/// fsync of @p path's directory, so a create or rename in it is durable (best effort on
/// filesystems without it).
inline void fsync_directory_of(const std::string& path) {
  const int dir = ::open(directory_of(path).c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir >= 0) {
    ::fsync(dir);
    ::close(dir);
  }
}

}  // namespace hrc::learning::binary
