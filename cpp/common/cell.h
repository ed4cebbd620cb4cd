#pragma once
/// @file The assembly cell of paper 000 §VI.A: stations, robot task numbers, layout.
/// Shared by the simulated worker, the robot, the selector and the runtime.

#include <Eigen/Core>
#include <array>
#include <string>

#include "common/error.h"

namespace hrc {

/// Places in the cell. WS1 block supply, WS2 assembly, WS3 7-block products,
/// WS4 13-block products, Storage (robot only).
enum class Station : int { kWs1 = 0, kWs2 = 1, kWs3 = 2, kWs4 = 3, kStorage = 4 };
inline constexpr int kNumStations = 5;

/// The robot's tasks; the numbers are what the worker types as feedback (§V.B) and
/// equal the robot_cmd_t constants.
enum class Task : int {
  kWait = 0,
  kRefillBlocks = 1,     ///< blocks from Storage to WS1
  kSupplyContainer = 2,  ///< an empty container from Storage to WS1
  kRetrieveWs3 = 3,      ///< a 7-block product from WS3 to Storage
  kRetrieveWs4 = 4,      ///< a 13-block product from WS4 to Storage
};
inline constexpr int kNumTasks = 4;  ///< tasks 1..kNumTasks; 0 is wait

inline const char* station_name(Station s) {
  static constexpr const char* kNames[] = {"WS1", "WS2", "WS3", "WS4", "Storage"};
  return kNames[static_cast<int>(s)];
}

inline const char* task_name(Task t) {
  static constexpr const char* kNames[] = {"wait", "refill_blocks", "supply_container",
                                           "retrieve_ws3", "retrieve_ws4"};
  return kNames[static_cast<int>(t)];
}

/// The task a worker's number means; throws InputError for anything else.
inline Task task_from_number(int number) {
  if (number < 0 || number > kNumTasks) {
    throw InputError("invalid task number " + std::to_string(number) +
                     ": enter 0 (wait), 1 (refill blocks), 2 (supply container), "
                     "3 (retrieve from WS3) or 4 (retrieve from WS4)");
  }
  return static_cast<Task>(number);
}

/// The station where a task works with the worker (the pick or place that is not
/// Storage); wait has none and returns Storage.
inline Station task_station(Task t) {
  switch (t) {
    case Task::kRefillBlocks:
    case Task::kSupplyContainer:
      return Station::kWs1;
    case Task::kRetrieveWs3:
      return Station::kWs3;
    case Task::kRetrieveWs4:
      return Station::kWs4;
    case Task::kWait:
      break;
  }
  return Station::kStorage;
}

/// What WS1 holds and what one refill or supply brings (paper 000 §VI.A): what decides
/// whether the robot can run tasks 1 and 2 at all. The simulated inventory and the
/// production selector share these.
struct StockCapacities {
  int block_capacity = 20;     ///< most blocks WS1 holds
  int container_capacity = 2;  ///< most empty containers WS1 holds
  int refill_size = 10;        ///< blocks one refill brings (task 1)
  int container_supply = 1;    ///< containers one supply brings (task 2)
};

/// Geometry of the cell in the cell frame [m]: x right, y away from the worker, z up.
/// The worker stands at y < 0 facing +y; the SCARA arm's base is across the table.
struct CellLayout {
  /// Work position of each station on the table top (x, y, z) [m].
  std::array<Eigen::Vector3d, kNumStations> station{
      Eigen::Vector3d(-0.40, 0.20, 0.80),   // WS1
      Eigen::Vector3d(0.00, -0.10, 0.80),   // WS2
      Eigen::Vector3d(0.40, 0.20, 0.80),    // WS3
      Eigen::Vector3d(0.30, -0.05, 0.80),   // WS4
      Eigen::Vector3d(0.00, 1.00, 0.80)};   // Storage
  Eigen::Vector3d robot_base{0.0, 0.60, 0.80};  ///< SCARA joint 1 axis on the table [m]
  double table_height = 0.80;                   ///< [m]

  const Eigen::Vector3d& position(Station s) const {
    return station[static_cast<int>(s)];
  }
};

}  // namespace hrc
