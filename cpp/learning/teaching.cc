#include "learning/teaching.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <sstream>
#include <tuple>

#include "common/error.h"
#include "learning/binary_io.h"

namespace hrc::learning {

namespace {

constexpr char kMagic[8] = {'H', 'R', 'C', 'J', 'R', 'N', 'L', '\0'};
constexpr size_t kHeaderBytes = 32;
constexpr size_t kRecordBytes = 48;
const char* const kKind = "teaching journal";

std::vector<unsigned char> header(int num_states, int num_actions) {
  std::vector<unsigned char> b(kMagic, kMagic + 8);
  binary::put<uint32_t>(&b, kJournalVersion);
  binary::put<uint32_t>(&b, static_cast<uint32_t>(num_states));
  binary::put<uint32_t>(&b, static_cast<uint32_t>(num_actions));
  binary::put<uint32_t>(&b, 0);
  binary::put<uint64_t>(&b, binary::fnv1a64(b.data(), b.size()));
  return b;
}

std::vector<unsigned char> encode(const TaughtStep& s) {
  std::vector<unsigned char> b;
  b.reserve(kRecordBytes);
  binary::put<int64_t>(&b, s.utime);
  binary::put<int64_t>(&b, s.decision_id);
  binary::put<int32_t>(&b, s.state);
  binary::put<int32_t>(&b, s.action);
  binary::put<int32_t>(&b, s.next_state);
  binary::put<int32_t>(&b, s.taught);
  binary::put<uint8_t>(&b, s.revision ? 1 : 0);
  for (int i = 0; i < 7; ++i) binary::put<uint8_t>(&b, 0);
  binary::put<uint64_t>(&b, binary::fnv1a64(b.data(), b.size()));
  return b;
}

/// Decodes the record at @p p; false if its checksum fails.
bool decode(const unsigned char* p, TaughtStep* s) {
  size_t pos = 0;
  s->utime = binary::get<int64_t>(p, &pos);
  s->decision_id = binary::get<int64_t>(p, &pos);
  s->state = binary::get<int32_t>(p, &pos);
  s->action = binary::get<int32_t>(p, &pos);
  s->next_state = binary::get<int32_t>(p, &pos);
  s->taught = binary::get<int32_t>(p, &pos);
  s->revision = binary::get<uint8_t>(p, &pos) != 0;
  pos += 7;
  const uint64_t sum = binary::get<uint64_t>(p, &pos);
  return sum == binary::fnv1a64(p, kRecordBytes - 8);
}

std::string where(const std::string& path, size_t index) {
  return "teaching journal '" + path + "' record " + std::to_string(index) + " (byte " +
         std::to_string(kHeaderBytes + index * kRecordBytes) + ")";
}

}  // namespace

std::string TaughtStep::to_string() const {
  std::ostringstream os;
  os << "TaughtStep(utime=" << utime << ", decision_id=" << decision_id << ", state=" << state
     << ", action=" << action << ", next_state=" << next_state << ", taught=" << taught
     << (revision ? ", revision" : "") << ")";
  return os.str();
}

TeachingJournal::TeachingJournal(std::string path, int num_states, int num_actions,
                                 bool writable)
    : path_(std::move(path)), num_states_(num_states), num_actions_(num_actions) {
  if (num_states <= 0 || num_actions <= 0) {
    throw InputError("a teaching journal needs positive state and action counts");
  }
  const int flags = writable ? (O_RDWR | O_CREAT | O_APPEND | O_CLOEXEC) : (O_RDONLY | O_CLOEXEC);
  fd_ = ::open(path_.c_str(), flags, 0644);
  if (fd_ < 0) {
    if (!writable && errno == ENOENT) return;  // nothing taught yet
    binary::io_fail(writable ? "open or create" : "open", kKind, path_);
  }
  struct stat st {};
  if (::fstat(fd_, &st) != 0) binary::io_fail("stat", kKind, path_);
  std::vector<unsigned char> bytes(static_cast<size_t>(st.st_size));
  size_t got = 0;
  while (got < bytes.size()) {
    const ssize_t n = ::pread(fd_, bytes.data() + got, bytes.size() - got, static_cast<off_t>(got));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) binary::io_fail("read", kKind, path_);
    got += static_cast<size_t>(n);
  }
  const std::vector<unsigned char> want = header(num_states, num_actions);
  if (bytes.size() < kHeaderBytes) {
    if (!bytes.empty() && std::memcmp(bytes.data(), kMagic, std::min<size_t>(8, bytes.size())) != 0) {
      throw ModelError("'" + path_ + "' is not a teaching journal (no HRCJRNL header); "
                       "pass the journal a training run wrote, or a new path");
    }
    // Empty, or a header cut short while the journal was created: start it afresh.
    if (!writable) {
      torn_bytes_ = static_cast<int64_t>(bytes.size());
      return;
    }
    if (::ftruncate(fd_, 0) != 0) binary::io_fail("truncate", kKind, path_);
    torn_bytes_ = static_cast<int64_t>(bytes.size());
    binary::write_all(fd_, want.data(), want.size(), kKind, path_);
    if (::fsync(fd_) != 0) binary::io_fail("fsync", kKind, path_);
    binary::fsync_directory_of(path_);
    return;
  }
  if (std::memcmp(bytes.data(), kMagic, 8) != 0) {
    throw ModelError("'" + path_ + "' is not a teaching journal (no HRCJRNL header); "
                     "pass the journal a training run wrote, or a new path");
  }
  size_t pos = 8;
  const uint32_t version = binary::get<uint32_t>(bytes.data(), &pos);
  if (version > kJournalVersion) {
    throw ModelError("teaching journal '" + path_ + "' has version " + std::to_string(version) +
                     "; this build reads up to " + std::to_string(kJournalVersion) +
                     ": update hrc");
  }
  if (std::memcmp(bytes.data(), want.data(), kHeaderBytes) != 0) {
    pos = 12;
    const uint32_t s = binary::get<uint32_t>(bytes.data(), &pos);
    const uint32_t a = binary::get<uint32_t>(bytes.data(), &pos);
    throw ModelError("teaching journal '" + path_ + "' is for " + std::to_string(s) +
                     " states x " + std::to_string(a) + " actions, not " +
                     std::to_string(num_states) + " x " + std::to_string(num_actions) +
                     " (or its header is damaged): it belongs to another cell model; "
                     "use the model it was trained with or a new journal path");
  }
  const size_t body = bytes.size() - kHeaderBytes;
  const size_t records = body / kRecordBytes;
  size_t keep = records;
  for (size_t i = 0; i < records; ++i) {
    TaughtStep s;
    if (!decode(bytes.data() + kHeaderBytes + i * kRecordBytes, &s)) {
      if (i + 1 == records) {
        keep = i;  // the last write was cut short: never accepted
        break;
      }
      throw ModelError(where(path_, i) + " fails its checksum and " +
                       std::to_string(records - i - 1) +
                       " records follow it: the file is damaged, not just cut short. Records "
                       "0.." + std::to_string(i) + " are intact; keep a copy, then cut the file "
                       "to its first " + std::to_string(kHeaderBytes + i * kRecordBytes) +
                       " bytes to keep them");
    }
    if (s.state < 0 || s.state >= num_states || s.next_state < 0 ||
        s.next_state >= num_states || s.action < 0 || s.action >= num_actions ||
        s.taught < -1 || s.taught >= num_actions) {
      throw ModelError(where(path_, i) + " holds " + s.to_string() +
                       ", outside the journal's state space");
    }
    steps_.push_back(s);
  }
  const size_t good = kHeaderBytes + keep * kRecordBytes;
  torn_bytes_ = static_cast<int64_t>(bytes.size() - good);
  if (writable && torn_bytes_ > 0) {
    if (::ftruncate(fd_, static_cast<off_t>(good)) != 0) binary::io_fail("truncate", kKind, path_);
    if (::fsync(fd_) != 0) binary::io_fail("fsync", kKind, path_);
  }
}

TeachingJournal::~TeachingJournal() {
  if (fd_ >= 0) ::close(fd_);
}

void TeachingJournal::append(const TaughtStep& step, bool durable) {
  if (fd_ < 0) {
    throw InputError("teaching journal '" + path_ + "' was opened read-only");
  }
  const std::vector<unsigned char> rec = encode(step);
  binary::write_all(fd_, rec.data(), rec.size(), kKind, path_);
  if (durable && ::fdatasync(fd_) != 0) binary::io_fail("fsync", kKind, path_);
  steps_.push_back(step);
}

FeedbackLearner::FeedbackLearner(int num_states, int num_actions, const QLearningParams& params,
                                 double reward)
    : learner_(num_states, num_actions, params, 0,
               params.gamma < 1.0 ? reward / (1.0 - params.gamma) : 0.0),
      reward_(reward) {
  if (!(reward > 0.0) || !std::isfinite(reward)) {
    throw ModelError("the feedback reward must be a positive finite number");
  }
  if (!(params.gamma < 1.0)) {
    throw ModelError("learning from feedback needs gamma < 1 (paper 000: 0.9)");
  }
}

void FeedbackLearner::teach(int state, int wrong, int right, int next_state) {
  learner_.update(state, wrong, -reward_, next_state);
  learner_.update(state, right, reward_, next_state);
}

void FeedbackLearner::apply(const TaughtStep& step) {
  const int na = num_actions();
  q().check_state(step.state);
  q().check_state(step.next_state);
  q().check_action(step.action);
  if (step.taught < -1 || step.taught >= na) {
    throw InputError("invalid task number " + std::to_string(step.taught) +
                     " taught: enter one of 0.." + std::to_string(na - 1));
  }
  ++steps_;
  if (step.revision) {
    auto it = by_decision_.find(step.decision_id);
    if (it == by_decision_.end()) {
      throw InputError("a revision of decision " + std::to_string(step.decision_id) +
                       ", which was never taught or rewarded: revise a decision of this run");
    }
    Applied& a = it->second;
    const int before = a.taught >= 0 ? a.taught : a.action;
    const int after = step.taught >= 0 ? step.taught : a.action;
    ++taught_;
    if (before == after) return;
    teach(a.state, before, after, a.next_state);
    if (before != a.action) {
      --transitions_[{a.state, before, a.next_state}];
      --taught_in_[{a.state, before}];
    }
    if (after != a.action) {
      ++transitions_[{a.state, after, a.next_state}];
      ++taught_in_[{a.state, after}];
    }
    a.taught = step.taught;
    return;
  }
  ++transitions_[{step.state, step.action, step.next_state}];
  if (step.taught < 0 || step.taught == step.action) {
    learner_.update(step.state, step.action, reward_, step.next_state);
  } else {
    ++taught_;
    teach(step.state, step.action, step.taught, step.next_state);
    ++transitions_[{step.state, step.taught, step.next_state}];
    ++taught_in_[{step.state, step.taught}];
  }
  by_decision_[step.decision_id] = {step.state, step.action, step.next_state, step.taught};
}

void FeedbackLearner::replay(const TeachingJournal& journal) {
  if (journal.num_states() != num_states() || journal.num_actions() != num_actions()) {
    throw ModelError("teaching journal '" + journal.path() + "' does not fit this learner");
  }
  for (const auto& s : journal.steps()) apply(s);
}

bool FeedbackLearner::visited(int state) const {
  q().check_state(state);
  auto it = transitions_.lower_bound({state, 0, 0});
  for (; it != transitions_.end() && std::get<0>(it->first) == state; ++it) {
    if (it->second > 0) return true;
  }
  return false;
}

std::vector<int> FeedbackLearner::taught_actions(int state) const {
  q().check_state(state);
  std::vector<int> out;
  for (auto it = taught_in_.lower_bound({state, 0}); it != taught_in_.end() && it->first.first == state;
       ++it) {
    if (it->second > 0) out.push_back(it->first.second);
  }
  return out;
}

int FeedbackLearner::greedy_action(int state) const {
  q().check_state(state);
  int best = -1;
  for (auto it = transitions_.lower_bound({state, 0, 0});
       it != transitions_.end() && std::get<0>(it->first) == state; ++it) {
    const int a = std::get<1>(it->first);
    if (it->second <= 0) continue;
    if (best < 0 || q().value(state, a) > q().value(state, best)) best = a;
  }
  return best;
}

Mdp FeedbackLearner::mdp() const {
  Mdp m(num_states(), num_actions());
  std::map<std::pair<int, int>, int64_t> totals;
  for (const auto& [key, n] : transitions_) {
    if (n > 0) totals[{std::get<0>(key), std::get<1>(key)}] += n;
  }
  for (const auto& [key, n] : transitions_) {
    if (n <= 0) continue;
    const auto [s, a, s2] = key;
    const double p = static_cast<double>(n) / static_cast<double>(totals[{s, a}]);
    m.set_transition(s, a, s2, p, q().value(s, a));
  }
  m.validate();
  return m;
}

}  // namespace hrc::learning
