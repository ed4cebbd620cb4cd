#pragma once
/// @file One process of the multi-process cell (paper 000 §II, Figs 2-3, over one LCM
/// URL): the components it hosts, following the clock owner's ticks or owning the clock,
/// in lockstep (reproducible) or paced by wall time (as a cell with a camera and a robot
/// runs). `hrc_runtime` is a thin main over run_process().
///
/// Faults end a process with a status, never a hang: the owner names a follower that
/// stopped answering and ends the run for everyone (bus/clock.h); every process then
/// writes its partial summary (TaskSummary::partial, ended) and exits kExitAborted.

#include <cstdint>
#include <string>
#include <vector>

#include "runs/run.h"

namespace hrc::runs {

/// Exit statuses of hrc_runtime.
inline constexpr int kExitOk = 0;
inline constexpr int kExitError = 1;
inline constexpr int kExitBadInput = 2;
/// The run completed but messages were refused (undecodable, stamped beyond the clock,
/// another run's clock): the summary's decode_errors and rejected say where.
inline constexpr int kExitRefusedMessages = 3;
/// The run was ended early: a participant stopped answering (the summary's `ended`).
inline constexpr int kExitAborted = 4;

/// How the owner paces its ticks.
enum class Pacing { kLockstep, kWall };

/// What one process of a run does.
struct ProcessOptions {
  RunConfig config;
  /// Components hosted here (component_names(), "all"), or none: a pure clock owner.
  std::vector<std::string> components{"all"};
  bool clock_owner = false;
  std::vector<std::string> expect;  ///< with clock_owner: the followers to wait for
  std::string name;                 ///< this follower's name; empty: its components joined by +
  int64_t run_id = 0;               ///< 0: the owner draws one, a follower takes the first heard
  Pacing pacing = Pacing::kLockstep;
  int ack_timeout_ms = 10000;   ///< owner: a follower silent this long ends the run
  int idle_timeout_ms = 15000;  ///< follower: no tick this long means the owner is gone
  int hub_wait_ms = 30000;      ///< tcpq://: wait for, and reconnect to, the hub this long
  /// Where the summary goes: "" a text on stderr, "-" JSON on stdout, else a JSON file
  /// (written atomically).
  std::string summary_path;
};

/// Runs one process of the cell; returns its exit status (kExit*). Throws InputError
/// for bad options and Error for failures that are not a participant's silence.
int run_process(const ProcessOptions& options);

/// The summary as the JSON hrc_runtime writes (the same field names as TaskSummary).
std::string summary_json(const TaskSummary& s);

/// Writes summary_json to @p path atomically ("-": stdout; "": a text on stderr).
void write_summary(const std::string& path, const TaskSummary& s);

}  // namespace hrc::runs
