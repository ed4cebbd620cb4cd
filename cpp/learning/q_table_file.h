#pragma once
/// @file Q-tables on disk: written atomically (temp file, fsync, rename, fsync of the
/// directory) with a schema version and a checksum, so nothing the worker taught is lost
/// when a process dies mid-write (DESIGN "Decisions").
///
/// Format, little-endian: magic "HRCQTAB\0" (8 bytes), uint32 schema version, uint32
/// reserved (0), int64 num_states, int64 num_actions, int64 episodes, int64 updates,
/// num_states × num_actions float64 values row-major, uint64 FNV-1a 64 checksum of every
/// preceding byte.

#include <cstdint>
#include <string>

#include "learning/q_learning.h"

namespace hrc::learning {

/// The schema version this build writes and the newest it reads.
inline constexpr uint32_t kQTableSchemaVersion = 1;

/// A Q-table with the learning progress that goes with it.
struct QTableRecord {
  QTable table{1, 1};
  int64_t episodes = 0;  ///< episodes completed when saved
  int64_t updates = 0;   ///< Q updates done when saved
};

/// Writes `record` to `path` atomically. Throws ModelError naming the path and the
/// system error if any step fails (the old file, if any, is then left intact).
void save_q_table(const std::string& path, const QTableRecord& record);

/// Saves the learner's table, episode and update counts.
void save_q_table(const std::string& path, const QLearning& learner);

/// Reads a file written by save_q_table. Throws ModelError if it cannot be opened, is
/// not a Q-table file, was written by a newer schema, is truncated or too long, fails
/// its checksum, or holds non-finite values; the message names the problem.
QTableRecord load_q_table(const std::string& path);

/// Loads a file into `learner` (table, episodes; sizes must match).
void load_q_table(const std::string& path, QLearning* learner);

}  // namespace hrc::learning
