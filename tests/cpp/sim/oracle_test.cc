#include "sim/oracle.h"

#include <gtest/gtest.h>

#include "harness.h"

namespace hrc::sim {
namespace {

WorkerTruth truth(Phase phase, std::optional<Station> current, std::optional<Station> next,
                  Task waiting_for = Task::kWait) {
  WorkerTruth w;
  w.phase = phase;
  w.current_station = current;
  w.next_station = next;
  w.waiting_for = waiting_for;
  return w;
}

TEST(Oracle, WaitsWhenNothingIsUseful) {
  Inventory inventory;
  Oracle dut;
  EXPECT_EQ(dut.decide(inventory, truth(Phase::kMoving, std::nullopt, Station::kWs1)), Task::kWait);
  EXPECT_TRUE(
      dut.acceptable(Task::kWait, inventory, truth(Phase::kMoving, std::nullopt, Station::kWs1)));
  EXPECT_FALSE(dut.acceptable(Task::kRefillBlocks, inventory,
                              truth(Phase::kMoving, std::nullopt, Station::kWs1)));
}

TEST(Oracle, NeverWorksAtTheWorkersCurrentOrNextStation) {
  Inventory inventory;
  inventory.collect(13);  // WS1: 7 blocks, 1 container -> refill and supply useful
  inventory.finish_assembly(13);
  inventory.place(13);  // WS4 full -> retrieve useful
  Oracle dut;
  // Worker at WS2, going to WS1 next: only WS4 is safe.
  EXPECT_EQ(dut.decide(inventory, truth(Phase::kWorking, Station::kWs2, Station::kWs1)),
            Task::kRetrieveWs4);
  // Worker at WS4, next WS1: nothing safe.
  EXPECT_EQ(dut.decide(inventory, truth(Phase::kWorking, Station::kWs4, Station::kWs1)),
            Task::kWait);
  EXPECT_TRUE(
      dut.acceptable(Task::kWait, inventory, truth(Phase::kWorking, Station::kWs4, Station::kWs1)));
  // Worker at WS2, next WS4: WS1 tasks, blocks before containers.
  EXPECT_EQ(dut.decide(inventory, truth(Phase::kWorking, Station::kWs2, Station::kWs4)),
            Task::kRefillBlocks);
  EXPECT_TRUE(dut.acceptable(Task::kSupplyContainer, inventory,
                             truth(Phase::kWorking, Station::kWs2, Station::kWs4)));
  EXPECT_FALSE(dut.acceptable(Task::kRetrieveWs4, inventory,
                              truth(Phase::kWorking, Station::kWs2, Station::kWs4)));
  EXPECT_FALSE(
      dut.acceptable(Task::kWait, inventory, truth(Phase::kWorking, Station::kWs2, Station::kWs4)));
  // A worker waiting at rest for the supply gets it even though WS1 is their next station.
  EXPECT_EQ(dut.decide(inventory,
                       truth(Phase::kWaiting, std::nullopt, Station::kWs1, Task::kSupplyContainer)),
            Task::kSupplyContainer);
}

TEST(Oracle, SweepNeverPicksAConflictingOrUselessTask) {
  Oracle dut;
  for (const char* name : {"average", "close_skts", "late_error"}) {
    for (int seed = 0; seed < 4; ++seed) {
      SimulatedWorker worker(profile(name), 300 + seed);
      int decisions = 0;
      testing::run_with_perfect_robot(worker, 0, InventoryParams(), 10.0, 1.0 / 30.0,
                                      [&](const SimulatedWorker& w, const Inventory& inventory) {
                                        const WorkerTruth t = w.truth();
                                        const Task task = dut.decide(inventory, t);
                                        if (task == Task::kWait) return;
                                        ++decisions;
                                        EXPECT_TRUE(inventory.useful(task));
                                        const Station s = task_station(task);
                                        if (t.phase != Phase::kWaiting) {
                                          EXPECT_NE(t.current_station, s);
                                          EXPECT_NE(t.next_station, s);
                                        }
                                        EXPECT_TRUE(dut.acceptable(task, inventory, t));
                                      });
      EXPECT_GT(decisions, 0);
    }
  }
}

}  // namespace
}  // namespace hrc::sim
