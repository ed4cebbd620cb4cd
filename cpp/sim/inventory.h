#pragma once
/// @file Inventory and achievement of the assembly task of paper 000 §VI.A.
///
/// One task: the worker makes four assemblies (two of 7 blocks, two of 13) in an order of
/// their choosing; for each they collect the blocks and an empty container at WS1,
/// assemble at WS2 and carry a 7-block product to WS3 or a 13-block product to WS4. The
/// robot refills blocks and empty containers at WS1 and retrieves products from WS3 and
/// WS4 to Storage.
///
/// Initial stock (the default InventoryParams), chosen so that the robot has to do each of its
/// four tasks exactly twice, as §VI.A says: WS1 starts with 20 blocks (capacity 20) and 2
/// empty containers (capacity 2); Storage holds the other 20 blocks and 2 containers; a
/// refill brings 10 blocks and is possible only when the 10 fit (WS1 holds <= 10), a
/// container supply brings 1. WS3 and WS4 hold one product each, so the worker carrying
/// the second product of a size waits until the robot has retrieved the first. With these
/// numbers every assembly order runs without a dead end (the cell tests enumerate them).

#include <cstdint>
#include <string>
#include <vector>

#include "common/cell.h"

namespace hrc::sim {

/// Stock, capacities and goal of the task. Plain parameters; validate() checks them.
struct InventoryParams : StockCapacities {
  int small_size = 7;        ///< blocks in a small assembly (goes to WS3)
  int large_size = 13;       ///< blocks in a large assembly (goes to WS4)
  int small_count = 2;       ///< small assemblies per task
  int large_count = 2;       ///< large assemblies per task
  int initial_blocks = 20;   ///< blocks at WS1 when the task starts
  int initial_containers = 2;  ///< empty containers at WS1 when the task starts
  int product_capacity = 1;  ///< products WS3 (and WS4) hold at once
  double time_limit = 300.0;  ///< task time limit [s] (§VI.A: about 5 minutes)

  /// Throws ModelError naming the field if a value is out of range or the stock cannot
  /// cover the assemblies.
  void validate() const;
  std::string to_string() const;

  int assemblies_total() const { return small_count + large_count; }
  int blocks_needed() const { return small_count * small_size + large_count * large_size; }
};

/// The cell's inventory and progress; the fields of lcmtypes/hrc/cell_state_t.lcm.
struct CellState {
  int64_t utime = 0;          ///< [us]
  int blocks_ws1 = 0;         ///< blocks available at WS1
  int containers_ws1 = 0;     ///< empty containers available at WS1
  int products_ws3 = 0;       ///< finished 7-block products waiting at WS3
  int products_ws4 = 0;       ///< finished 13-block products waiting at WS4
  int stored = 0;             ///< products carried to Storage by the robot
  int assemblies_made = 0;    ///< assemblies finished by the worker
  int assemblies_total = 4;   ///< assemblies the task asks for
  double achievement_rate = 0.0;  ///< (made + stored) / (2 * total) [-]
  bool finished = false;      ///< task over (all stored or time out)

  std::string to_string() const;
};

/// Task achievement rate of paper 000 §VI.A: (assemblies made + assemblies carried to
/// Storage) / (2 * assemblies asked for). Throws InputError for counts out of range.
double achievement_rate(int assemblies_made, int stored, int assemblies_total);

/// The cell's inventory during one task. Deterministic: no randomness, no clock; time
/// enters only as the utime given to state().
class Inventory {
 public:
  /// A fresh task that starts at `start_utime` [us]; throws ModelError for bad params.
  explicit Inventory(const InventoryParams& params = InventoryParams(), int64_t start_utime = 0);

  const InventoryParams& params() const { return params_; }
  int64_t start_utime() const { return start_utime_; }

  /// Snapshot at `utime` [us]; `finished` once all products are stored or the time
  /// limit has passed. Throws InputError if utime is before the task start.
  CellState state(int64_t utime) const;
  /// Whether the time limit has passed at `utime` [us].
  bool timed_out(int64_t utime) const;
  /// All products made and carried to Storage.
  bool complete() const { return stored_ == params_.assemblies_total(); }

  // --- the robot's tasks (paper 000 §IV) ---
  /// Whether the robot can physically do `task` now (stock in Storage and room at WS1,
  /// or a product to retrieve). Wait is always possible.
  bool possible(Task task) const;
  /// Whether `task` is possible and advances the task: blocks / containers only while
  /// the worker still needs more than WS1 holds. Wait is never useful.
  bool useful(Task task) const;
  /// The useful robot tasks, in task-number order.
  std::vector<Task> useful_tasks() const;
  /// Effect of a robot task when it completes; returns false (and changes nothing) if
  /// the task was not possible. Wait does nothing and returns true.
  bool apply(Task task);

  // --- the worker's steps ---
  /// Whether WS1 has `size` blocks and an empty container. Throws InputError for a
  /// size that is neither small_size nor large_size.
  bool can_collect(int size) const;
  /// Take `size` blocks and a container from WS1; throws ModelError if not there.
  void collect(int size);
  /// An assembly of `size` blocks is finished at WS2; throws ModelError if its blocks
  /// were never collected.
  void finish_assembly(int size);
  /// Whether the product station for `size` (WS3 for small, WS4 for large) has room.
  bool can_place(int size) const;
  /// Put a finished product of `size` down at WS3 / WS4; throws ModelError if full or
  /// no such product was made.
  void place(int size);

  /// The station a product of `size` goes to (WS3 small, WS4 large).
  Station product_station(int size) const;

  int blocks_ws1() const { return blocks_ws1_; }
  int containers_ws1() const { return containers_ws1_; }
  int products(Station s) const;
  int stored() const { return stored_; }
  int assemblies_made() const { return made_small_ + made_large_; }
  int storage_blocks() const { return storage_blocks_; }
  int storage_containers() const { return storage_containers_; }
  /// Blocks the worker has still to collect for the remaining assemblies.
  int blocks_still_needed() const;
  /// Containers the worker has still to collect.
  int containers_still_needed() const;

 private:
  void check_size(int size) const;

  InventoryParams params_;
  int64_t start_utime_;
  int blocks_ws1_;
  int containers_ws1_;
  int storage_blocks_;
  int storage_containers_;
  int collected_small_ = 0;
  int collected_large_ = 0;
  int made_small_ = 0;
  int made_large_ = 0;
  int placed_small_ = 0;
  int placed_large_ = 0;
  int products_ws3_ = 0;
  int products_ws4_ = 0;
  int stored_ = 0;
};

}  // namespace hrc::sim
