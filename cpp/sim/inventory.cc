#include "sim/inventory.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "common/error.h"

namespace hrc::sim {
namespace {

void require(bool ok, const char* key, double value, const std::string& rule) {
  if (!ok || !std::isfinite(value)) {
    std::ostringstream os;
    os << "cell params: " << key << " = " << value << " is invalid: " << rule;
    throw ModelError(os.str());
  }
}

}  // namespace

void InventoryParams::validate() const {
  require(small_size > 0, "small_size", small_size, "use a block count > 0");
  require(large_size > small_size, "large_size", large_size,
          "use more blocks than small_size (WS3 and WS4 tell them apart by size)");
  require(small_count >= 0, "small_count", small_count, "use a count >= 0");
  require(large_count >= 0, "large_count", large_count, "use a count >= 0");
  require(small_count + large_count > 0, "large_count", large_count,
          "the task needs at least one assembly");
  require(block_capacity >= large_size, "block_capacity", block_capacity,
          "WS1 must hold at least large_size blocks");
  require(initial_blocks >= 0 && initial_blocks <= block_capacity, "initial_blocks",
          initial_blocks, "use 0..block_capacity");
  require(container_capacity >= 1, "container_capacity", container_capacity,
          "WS1 must hold at least one container");
  require(initial_containers >= 0 && initial_containers <= container_capacity,
          "initial_containers", initial_containers, "use 0..container_capacity");
  require(refill_size > 0 && refill_size <= block_capacity, "refill_size", refill_size,
          "use 1..block_capacity");
  require(container_supply > 0 && container_supply <= container_capacity,
          "container_supply", container_supply, "use 1..container_capacity");
  require(product_capacity >= 1, "product_capacity", product_capacity,
          "WS3 and WS4 must hold at least one product");
  require(time_limit > 0.0, "time_limit", time_limit, "use a positive duration [s]");
}

std::string InventoryParams::to_string() const {
  std::ostringstream os;
  os << "InventoryParams(small_size=" << small_size << ", large_size=" << large_size
     << ", small_count=" << small_count << ", large_count=" << large_count
     << ", initial_blocks=" << initial_blocks << ", initial_containers=" << initial_containers
     << ", block_capacity=" << block_capacity << ", container_capacity=" << container_capacity
     << ", refill_size=" << refill_size << ", container_supply=" << container_supply
     << ", product_capacity=" << product_capacity << ", time_limit=" << time_limit << ")";
  return os.str();
}

std::string CellState::to_string() const {
  std::ostringstream os;
  os << "CellState(utime=" << utime << ", blocks_ws1=" << blocks_ws1
     << ", containers_ws1=" << containers_ws1 << ", products_ws3=" << products_ws3
     << ", products_ws4=" << products_ws4 << ", stored=" << stored
     << ", assemblies_made=" << assemblies_made << ", assemblies_total=" << assemblies_total
     << ", achievement_rate=" << achievement_rate
     << ", finished=" << (finished ? "True" : "False") << ")";
  return os.str();
}

// paper 000 §VI.A: achievement = (made + carried to Storage) / (to make + to carry).
double achievement_rate(int assemblies_made, int stored, int assemblies_total) {
  if (assemblies_total <= 0) {
    throw InputError("achievement_rate: assemblies_total = " +
                     std::to_string(assemblies_total) + ": the task must ask for >= 1");
  }
  if (assemblies_made < 0 || assemblies_made > assemblies_total) {
    throw InputError("achievement_rate: assemblies_made = " +
                     std::to_string(assemblies_made) + " must be in 0.." +
                     std::to_string(assemblies_total));
  }
  if (stored < 0 || stored > assemblies_made) {
    throw InputError("achievement_rate: stored = " + std::to_string(stored) +
                     " must be in 0..assemblies_made (" + std::to_string(assemblies_made) +
                     "): only made products can be carried to Storage");
  }
  return static_cast<double>(assemblies_made + stored) / (2.0 * assemblies_total);
}

Inventory::Inventory(const InventoryParams& params, int64_t start_utime)
    : params_(params), start_utime_(start_utime) {
  params_.validate();
  blocks_ws1_ = params_.initial_blocks;
  containers_ws1_ = params_.initial_containers;
  storage_blocks_ = std::max(0, params_.blocks_needed() - params_.initial_blocks);
  storage_containers_ =
      std::max(0, params_.assemblies_total() - params_.initial_containers);
}

bool Inventory::timed_out(int64_t utime) const {
  return static_cast<double>(utime - start_utime_) >= params_.time_limit * 1e6;
}

CellState Inventory::state(int64_t utime) const {
  if (utime < start_utime_) {
    throw InputError("Inventory::state: utime " + std::to_string(utime) +
                     " us is before the task start " + std::to_string(start_utime_) +
                     " us: pass a time at or after the start");
  }
  CellState s;
  s.utime = utime;
  s.blocks_ws1 = blocks_ws1_;
  s.containers_ws1 = containers_ws1_;
  s.products_ws3 = products_ws3_;
  s.products_ws4 = products_ws4_;
  s.stored = stored_;
  s.assemblies_made = assemblies_made();
  s.assemblies_total = params_.assemblies_total();
  s.achievement_rate = achievement_rate(s.assemblies_made, s.stored, s.assemblies_total);
  s.finished = complete() || timed_out(utime);
  return s;
}

int Inventory::blocks_still_needed() const {
  return (params_.small_count - collected_small_) * params_.small_size +
         (params_.large_count - collected_large_) * params_.large_size;
}

int Inventory::containers_still_needed() const {
  return params_.assemblies_total() - collected_small_ - collected_large_;
}

int Inventory::products(Station s) const {
  if (s == Station::kWs3) return products_ws3_;
  if (s == Station::kWs4) return products_ws4_;
  return 0;
}

bool Inventory::possible(Task task) const {
  switch (task) {
    case Task::kWait:
      return true;
    case Task::kRefillBlocks:
      return storage_blocks_ > 0 &&
             blocks_ws1_ + std::min(params_.refill_size, storage_blocks_) <=
                 params_.block_capacity;
    case Task::kSupplyContainer:
      return storage_containers_ > 0 &&
             containers_ws1_ + std::min(params_.container_supply, storage_containers_) <=
                 params_.container_capacity;
    case Task::kRetrieveWs3:
      return products_ws3_ > 0;
    case Task::kRetrieveWs4:
      return products_ws4_ > 0;
  }
  return false;
}

// paper 000 §VI.A: the robot's four tasks, each needed twice in one task.
bool Inventory::useful(Task task) const {
  if (task == Task::kWait || !possible(task)) return false;
  if (task == Task::kRefillBlocks) return blocks_ws1_ < blocks_still_needed();
  if (task == Task::kSupplyContainer) return containers_ws1_ < containers_still_needed();
  return true;
}

std::vector<Task> Inventory::useful_tasks() const {
  std::vector<Task> out;
  for (int n = 1; n <= kNumTasks; ++n) {
    if (useful(static_cast<Task>(n))) out.push_back(static_cast<Task>(n));
  }
  return out;
}

bool Inventory::apply(Task task) {
  if (!possible(task)) return false;
  switch (task) {
    case Task::kWait:
      break;
    case Task::kRefillBlocks: {
      const int n = std::min(params_.refill_size, storage_blocks_);
      storage_blocks_ -= n;
      blocks_ws1_ += n;
      break;
    }
    case Task::kSupplyContainer: {
      const int n = std::min(params_.container_supply, storage_containers_);
      storage_containers_ -= n;
      containers_ws1_ += n;
      break;
    }
    case Task::kRetrieveWs3:
      --products_ws3_;
      ++stored_;
      break;
    case Task::kRetrieveWs4:
      --products_ws4_;
      ++stored_;
      break;
  }
  return true;
}

void Inventory::check_size(int size) const {
  if (size != params_.small_size && size != params_.large_size) {
    throw InputError("assembly size " + std::to_string(size) + " is neither " +
                     std::to_string(params_.small_size) + " nor " +
                     std::to_string(params_.large_size) + " blocks: use one of those");
  }
}

Station Inventory::product_station(int size) const {
  check_size(size);
  return size == params_.small_size ? Station::kWs3 : Station::kWs4;
}

bool Inventory::can_collect(int size) const {
  check_size(size);
  return blocks_ws1_ >= size && containers_ws1_ >= 1;
}

void Inventory::collect(int size) {
  if (!can_collect(size)) {
    throw ModelError("Inventory::collect(" + std::to_string(size) + "): WS1 has " +
                     std::to_string(blocks_ws1_) + " blocks and " +
                     std::to_string(containers_ws1_) +
                     " containers; wait for can_collect() before collecting");
  }
  const bool small = size == params_.small_size;
  if ((small ? collected_small_ : collected_large_) >=
      (small ? params_.small_count : params_.large_count)) {
    throw ModelError("Inventory::collect(" + std::to_string(size) +
                     "): all assemblies of that size are already collected");
  }
  blocks_ws1_ -= size;
  containers_ws1_ -= 1;
  (small ? collected_small_ : collected_large_) += 1;
}

void Inventory::finish_assembly(int size) {
  check_size(size);
  const bool small = size == params_.small_size;
  if ((small ? made_small_ : made_large_) >= (small ? collected_small_ : collected_large_)) {
    throw ModelError("Inventory::finish_assembly(" + std::to_string(size) +
                     "): no collected blocks for it; collect() first");
  }
  (small ? made_small_ : made_large_) += 1;
}

bool Inventory::can_place(int size) const {
  return products(product_station(size)) < params_.product_capacity;
}

void Inventory::place(int size) {
  const bool small = size == params_.small_size;
  if (!can_place(size)) {
    throw ModelError(std::string("Inventory::place: ") + (small ? "WS3" : "WS4") +
                     " is full; wait for can_place() (the robot retrieves products)");
  }
  if ((small ? placed_small_ : placed_large_) >= (small ? made_small_ : made_large_)) {
    throw ModelError("Inventory::place(" + std::to_string(size) +
                     "): no finished product of that size; finish_assembly() first");
  }
  (small ? placed_small_ : placed_large_) += 1;
  (small ? products_ws3_ : products_ws4_) += 1;
}

}  // namespace hrc::sim
