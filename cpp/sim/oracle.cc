#include "sim/oracle.h"

#include <algorithm>

namespace hrc::sim {

std::vector<Task> Oracle::allowed(const Inventory& inventory, const WorkerTruth& worker) const {
  std::vector<Task> out;
  if (worker.phase == Phase::kIdle) return out;
  for (Task t : inventory.useful_tasks()) {
    const Station s = task_station(t);
    const bool waited_for = worker.phase == Phase::kWaiting && t == worker.waiting_for;
    // paper 000 §IV: tasks at the worker's current and next work area may conflict.
    const bool conflict = (worker.current_station && *worker.current_station == s) ||
                          (worker.next_station && *worker.next_station == s);
    if (waited_for || !conflict) out.push_back(t);
  }
  return out;
}

Task Oracle::decide(const Inventory& inventory, const WorkerTruth& worker) const {
  const std::vector<Task> ok = allowed(inventory, worker);
  auto has = [&](Task t) { return std::find(ok.begin(), ok.end(), t) != ok.end(); };
  if (worker.phase == Phase::kWaiting && has(worker.waiting_for)) return worker.waiting_for;
  for (Task t : {Task::kRetrieveWs3, Task::kRetrieveWs4, Task::kRefillBlocks,
                 Task::kSupplyContainer}) {
    if (has(t)) return t;
  }
  return Task::kWait;
}

bool Oracle::acceptable(Task robot_task, const Inventory& inventory,
                        const WorkerTruth& worker) const {
  const std::vector<Task> ok = allowed(inventory, worker);
  if (robot_task == Task::kWait) return ok.empty();
  return std::find(ok.begin(), ok.end(), robot_task) != ok.end();
}

}  // namespace hrc::sim
