#pragma once
// A worker alone with a perfect robot: the oracle picks each robot task, which takes a
// fixed time and then changes the cell. Shared by the sim tests.

#include <array>
#include <cstdint>
#include <functional>

#include "sim/inventory.h"
#include "sim/oracle.h"
#include "sim/profile.h"
#include "sim/worker.h"

namespace hrc::sim::testing {

struct RunResult {
  CellState final_state;
  double seconds = 0.0;                   ///< until the cell finished [s]
  std::array<int, kNumTasks + 1> done{};  ///< robot tasks completed, by number
  int waits_for_ws1 = 0;                  ///< frames the worker waited for WS1 supplies
};

inline RunResult run_with_perfect_robot(
    SimulatedWorker& worker, int task_index, const InventoryParams& params = InventoryParams(),
    double robot_task_s = 10.0, double dt = 1.0 / 30.0,
    const std::function<void(const SimulatedWorker&, const Inventory&)>& on_frame = {}) {
  Inventory inventory(params, 0);
  worker.begin_task(task_index, inventory, 0);
  Oracle oracle;
  RunResult r;
  Task busy = Task::kWait;
  int64_t busy_until = 0;
  while (!inventory.state(worker.utime()).finished) {
    const int64_t now = worker.utime();
    if (busy != Task::kWait && now >= busy_until) {
      if (inventory.apply(busy)) ++r.done[static_cast<int>(busy)];
      busy = Task::kWait;
    }
    if (busy == Task::kWait) {
      const Task t = oracle.decide(inventory, worker.truth());
      if (t != Task::kWait) {
        busy = t;
        busy_until = now + static_cast<int64_t>(robot_task_s * 1e6);
      }
    }
    worker.step(dt, inventory);
    const WorkerTruth truth = worker.truth();
    if (truth.phase == Phase::kWaiting &&
        (truth.waiting_for == Task::kRefillBlocks ||
         truth.waiting_for == Task::kSupplyContainer)) {
      ++r.waits_for_ws1;
    }
    if (on_frame) on_frame(worker, inventory);
  }
  r.final_state = inventory.state(worker.utime());
  r.seconds = static_cast<double>(worker.utime()) * 1e-6;
  return r;
}

}  // namespace hrc::sim::testing
