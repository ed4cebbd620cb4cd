#include "sim/inventory.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include "common/error.h"

namespace hrc::sim {
namespace {

TEST(AchievementRate, HandMadeCases) {
  // paper 000 §VI.A: (made + stored) / (4 + 4).
  EXPECT_DOUBLE_EQ(achievement_rate(0, 0, 4), 0.0);
  EXPECT_DOUBLE_EQ(achievement_rate(4, 4, 4), 1.0);
  EXPECT_DOUBLE_EQ(achievement_rate(4, 2, 4), 0.75);
  EXPECT_DOUBLE_EQ(achievement_rate(3, 1, 4), 0.5);
  EXPECT_DOUBLE_EQ(achievement_rate(1, 0, 4), 0.125);
  EXPECT_DOUBLE_EQ(achievement_rate(1, 1, 1), 1.0);
}

TEST(AchievementRate, RejectsImpossibleCounts) {
  EXPECT_THROW(achievement_rate(5, 0, 4), InputError);
  EXPECT_THROW(achievement_rate(2, 3, 4), InputError);
  EXPECT_THROW(achievement_rate(-1, 0, 4), InputError);
  EXPECT_THROW(achievement_rate(0, 0, 0), InputError);
}

TEST(Inventory, InitialStockAndUsefulTasks) {
  Inventory dut;
  const CellState s = dut.state(0);
  EXPECT_EQ(s.blocks_ws1, 20);
  EXPECT_EQ(s.containers_ws1, 2);
  EXPECT_EQ(s.assemblies_total, 4);
  EXPECT_EQ(dut.storage_blocks(), 20);
  EXPECT_EQ(dut.storage_containers(), 2);
  EXPECT_DOUBLE_EQ(s.achievement_rate, 0.0);
  EXPECT_FALSE(s.finished);
  // WS1 is full and nothing is made yet: nothing for the robot to do.
  EXPECT_TRUE(dut.useful_tasks().empty());
  EXPECT_FALSE(dut.apply(Task::kRefillBlocks));
  EXPECT_FALSE(dut.apply(Task::kRetrieveWs3));
  EXPECT_EQ(dut.blocks_ws1(), 20);
}

TEST(Inventory, OneAssemblyThroughTheCell) {
  Inventory dut;
  ASSERT_TRUE(dut.can_collect(13));
  dut.collect(13);
  EXPECT_EQ(dut.blocks_ws1(), 7);
  EXPECT_EQ(dut.containers_ws1(), 1);
  // 7 blocks + 10 fit in 20 and the worker still needs 27: refill is useful.
  EXPECT_TRUE(dut.useful(Task::kRefillBlocks));
  // One container left but three still needed: supply is useful.
  EXPECT_TRUE(dut.useful(Task::kSupplyContainer));
  dut.finish_assembly(13);
  EXPECT_DOUBLE_EQ(dut.state(1).achievement_rate, 1.0 / 8.0);
  EXPECT_EQ(dut.product_station(13), Station::kWs4);
  ASSERT_TRUE(dut.can_place(13));
  dut.place(13);
  EXPECT_EQ(dut.products(Station::kWs4), 1);
  EXPECT_FALSE(dut.can_place(13));  // WS4 holds one product at a time
  EXPECT_TRUE(dut.can_place(7));
  EXPECT_TRUE(dut.useful(Task::kRetrieveWs4));
  EXPECT_FALSE(dut.useful(Task::kRetrieveWs3));
  EXPECT_TRUE(dut.apply(Task::kRetrieveWs4));
  EXPECT_EQ(dut.stored(), 1);
  EXPECT_EQ(dut.products(Station::kWs4), 0);
  EXPECT_DOUBLE_EQ(dut.state(2).achievement_rate, 2.0 / 8.0);
}

TEST(Inventory, WorkerStepsOutOfOrderAreModelErrors) {
  Inventory dut;
  EXPECT_THROW(dut.finish_assembly(7), ModelError);  // nothing collected
  EXPECT_THROW(dut.place(7), ModelError);            // nothing made
  EXPECT_THROW(dut.can_collect(8), InputError);      // no such assembly size
  dut.collect(7);
  dut.collect(7);
  EXPECT_THROW(dut.collect(7), ModelError);  // both small ones already collected
  EXPECT_THROW(dut.collect(13), ModelError);  // 6 blocks, no container left
  EXPECT_THROW(dut.state(-1), InputError);
}

TEST(Inventory, TimeLimitFinishesTheTask) {
  InventoryParams p;
  p.time_limit = 300.0;
  Inventory dut(p, 1'000'000);
  EXPECT_FALSE(dut.state(1'000'000 + 299'999'999).finished);
  EXPECT_TRUE(dut.state(1'000'000 + 300'000'000).finished);
}

TEST(InventoryParams, ValidateNamesTheField) {
  InventoryParams p;
  p.large_size = 5;
  try {
    p.validate();
    FAIL() << "expected ModelError";
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("large_size"), std::string::npos) << e.what();
  }
  p = InventoryParams();
  p.initial_blocks = 25;
  EXPECT_THROW(Inventory{p}, ModelError);
  p = InventoryParams();
  p.time_limit = std::nan("");
  EXPECT_THROW(p.validate(), ModelError);
}

// Every assembly order with a robot that does each useful task as soon as it can, and one
// that delays: the robot ends up doing each of its four tasks exactly twice (§VI.A), and
// no order reaches a state where the worker waits for a task that is impossible.
TEST(Inventory, EveryOrderNeedsEachRobotTaskTwiceAndNeverDeadlocks) {
  std::vector<int> order{7, 7, 13, 13};
  std::sort(order.begin(), order.end());
  int orders = 0;
  do {
    for (bool eager : {true, false}) {
      Inventory dut;
      std::array<int, kNumTasks + 1> done{};
      auto robot = [&](bool all) {
        for (Task t : dut.useful_tasks()) {
          ASSERT_TRUE(dut.apply(t));
          ++done[static_cast<int>(t)];
          if (!all) return;
        }
      };
      for (int size : order) {
        for (int guard = 0; !dut.can_collect(size); ++guard) {
          ASSERT_LT(guard, 10) << "worker stuck at WS1";
          ASSERT_FALSE(dut.useful_tasks().empty()) << "dead end before collecting " << size;
          robot(false);
        }
        dut.collect(size);
        if (eager) robot(true);
        dut.finish_assembly(size);
        for (int guard = 0; !dut.can_place(size); ++guard) {
          ASSERT_LT(guard, 10);
          robot(false);
        }
        dut.place(size);
        if (eager) robot(true);
      }
      while (!dut.useful_tasks().empty()) robot(false);
      EXPECT_TRUE(dut.complete());
      for (int n = 1; n <= kNumTasks; ++n) EXPECT_EQ(done[n], 2) << "task " << n;
      EXPECT_DOUBLE_EQ(dut.state(0).achievement_rate, 1.0);
    }
    ++orders;
  } while (std::next_permutation(order.begin(), order.end()));
  EXPECT_EQ(orders, 6);
}

}  // namespace
}  // namespace hrc::sim
