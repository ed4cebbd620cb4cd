#include "learning/q_table_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cstdint>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <vector>

#include "common/error.h"
#include "learning/binary_io.h"

namespace hrc::learning {

namespace {

constexpr char kMagic[8] = {'H', 'R', 'C', 'Q', 'T', 'A', 'B', '\0'};
constexpr size_t kHeaderBytes = 8 + 4 + 4 + 8 * 4;
constexpr size_t kChecksumBytes = 8;

using binary::fnv1a64;
using binary::put;

template <typename T>
T get(const std::vector<unsigned char>& in, size_t* pos) {
  return binary::get<T>(in.data(), pos);
}

[[noreturn]] void io_fail(const std::string& what, const std::string& path) {
  binary::io_fail(what, "Q-table file", path);
}

void write_all(int fd, const std::vector<unsigned char>& bytes, const std::string& path) {
  binary::write_all(fd, bytes.data(), bytes.size(), "Q-table file", path);
}

}  // namespace

void save_q_table(const std::string& path, const QTableRecord& record) {
  const QTable& t = record.table;
  if (record.episodes < 0 || record.updates < 0) {
    throw InputError("Q-table record has a negative episode or update count");
  }
  std::vector<unsigned char> bytes;
  bytes.reserve(kHeaderBytes + 8 * t.values().size() + kChecksumBytes);
  bytes.insert(bytes.end(), kMagic, kMagic + 8);
  put<uint32_t>(&bytes, kQTableSchemaVersion);
  put<uint32_t>(&bytes, 0);
  put<int64_t>(&bytes, t.num_states());
  put<int64_t>(&bytes, t.num_actions());
  put<int64_t>(&bytes, record.episodes);
  put<int64_t>(&bytes, record.updates);
  for (int s = 0; s < t.num_states(); ++s) {
    for (int a = 0; a < t.num_actions(); ++a) put<double>(&bytes, t.values()(s, a));
  }
  put<uint64_t>(&bytes, fnv1a64(bytes.data(), bytes.size()));

  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) io_fail("create", tmp);
  try {
    write_all(fd, bytes, tmp);
    if (::fsync(fd) != 0) io_fail("fsync", tmp);
  } catch (...) {
    ::close(fd);
    ::unlink(tmp.c_str());
    throw;
  }
  if (::close(fd) != 0) {
    ::unlink(tmp.c_str());
    io_fail("close", tmp);
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const int saved = errno;
    ::unlink(tmp.c_str());
    errno = saved;
    io_fail("rename into", path);
  }
  binary::fsync_directory_of(path);  // make the rename durable
}

void save_q_table(const std::string& path, const QLearning& learner) {
  save_q_table(path, QTableRecord{learner.q_table(), learner.episodes(),
                                  learner.num_updates()});
}

QTableRecord load_q_table(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw ModelError("cannot open Q-table file '" + path + "': " + std::strerror(errno));
  }
  const std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)),
                                         std::istreambuf_iterator<char>());
  const std::string where = "Q-table file '" + path + "'";
  if (bytes.size() < 8 || std::memcmp(bytes.data(), kMagic, 8) != 0) {
    throw ModelError(where + " is not a Q-table file (bad magic); pass a file written by "
                             "save_q_table");
  }
  if (bytes.size() < kHeaderBytes + kChecksumBytes) {
    throw ModelError(where + " is truncated: " + std::to_string(bytes.size()) +
                     " bytes is shorter than the header; the file is incomplete");
  }
  size_t pos = 8;
  const uint32_t version = get<uint32_t>(bytes, &pos);
  if (version > kQTableSchemaVersion) {
    throw ModelError(where + " has schema version " + std::to_string(version) +
                     ", newer than this build reads (" +
                     std::to_string(kQTableSchemaVersion) + "); upgrade hrc to load it");
  }
  if (version == 0) throw ModelError(where + " has invalid schema version 0");
  get<uint32_t>(bytes, &pos);
  const int64_t num_states = get<int64_t>(bytes, &pos);
  const int64_t num_actions = get<int64_t>(bytes, &pos);
  const int64_t episodes = get<int64_t>(bytes, &pos);
  const int64_t updates = get<int64_t>(bytes, &pos);
  constexpr int64_t kMaxEntries = int64_t{1} << 32;
  if (num_states <= 0 || num_actions <= 0 || num_states > kMaxEntries / num_actions ||
      num_states > INT32_MAX || num_actions > INT32_MAX || episodes < 0 || updates < 0) {
    throw ModelError(where + " has an invalid header (" + std::to_string(num_states) +
                     " states, " + std::to_string(num_actions) +
                     " actions); the file is corrupt");
  }
  const size_t expected = kHeaderBytes + 8 * static_cast<size_t>(num_states * num_actions) +
                          kChecksumBytes;
  if (bytes.size() < expected) {
    throw ModelError(where + " is truncated: " + std::to_string(bytes.size()) +
                     " bytes, expected " + std::to_string(expected) + " for " +
                     std::to_string(num_states) + " x " + std::to_string(num_actions) +
                     " values; the file is incomplete");
  }
  if (bytes.size() > expected) {
    throw ModelError(where + " has " + std::to_string(bytes.size() - expected) +
                     " trailing bytes after the checksum; the file is corrupt");
  }
  size_t check_pos = expected - kChecksumBytes;
  const uint64_t stored = get<uint64_t>(bytes, &check_pos);
  if (stored != fnv1a64(bytes.data(), expected - kChecksumBytes)) {
    throw ModelError(where + " fails its checksum; the file is corrupt — restore a backup "
                             "or retrain");
  }
  Eigen::MatrixXd q(num_states, num_actions);
  for (int64_t s = 0; s < num_states; ++s) {
    for (int64_t a = 0; a < num_actions; ++a) q(s, a) = get<double>(bytes, &pos);
  }
  if (!q.allFinite()) {
    throw ModelError(where + " holds NaN or infinite Q-values; the table is unusable");
  }
  return QTableRecord{QTable(q), episodes, updates};
}

void load_q_table(const std::string& path, QLearning* learner) {
  if (learner == nullptr) throw InputError("load_q_table: learner is null");
  QTableRecord record = load_q_table(path);
  try {
    learner->set_q_table(record.table);
  } catch (const InputError& e) {
    throw ModelError("Q-table file '" + path + "': " + e.what());
  }
  learner->set_episodes(record.episodes);
  learner->set_num_updates(record.updates);
}

}  // namespace hrc::learning
