#pragma once
/// @file The skilled operator of paper 000 §VI.B step (1), who runs the robot by remote
/// control during the demonstrations, and the judge of which feedback a worker should give.

#include <vector>

#include "common/cell.h"
#include "sim/inventory.h"
#include "sim/worker.h"

namespace hrc::sim {

/// Chooses the robot task a skilled operator would run now, from the cell and the
/// worker's true state. Stateless and deterministic.
class Oracle {
 public:
  /// Robot tasks that are useful now and safe: not at the station the worker works at,
  /// nor at the one they go to next (paper 000 §IV, safety first). The one exception is
  /// the task the worker is waiting for with the hand at rest. In task-number order.
  std::vector<Task> allowed(const Inventory& inventory, const WorkerTruth& worker) const;

  /// The task to run now, 0 (wait) if none is allowed: the one the worker waits for
  /// first, then retrieving a product (a full WS3 / WS4 blocks the worker soonest), then
  /// refilling blocks, then supplying a container.
  Task decide(const Inventory& inventory, const WorkerTruth& worker) const;

  /// Whether a robot's choice is one the operator would accept (any allowed task, or
  /// waiting when nothing is allowed); feedback "should" be given when it is not.
  bool acceptable(Task robot_task, const Inventory& inventory, const WorkerTruth& worker) const;
};

}  // namespace hrc::sim
