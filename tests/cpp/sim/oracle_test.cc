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
  Cell cell;
  Oracle dut;
  EXPECT_EQ(dut.decide(cell, truth(Phase::kMoving, std::nullopt, Station::kWs1)), Task::kWait);
  EXPECT_TRUE(dut.acceptable(Task::kWait, cell, truth(Phase::kMoving, std::nullopt,
                                                      Station::kWs1)));
  EXPECT_FALSE(dut.acceptable(Task::kRefillBlocks, cell,
                              truth(Phase::kMoving, std::nullopt, Station::kWs1)));
}

TEST(Oracle, NeverWorksAtTheWorkersCurrentOrNextStation) {
  Cell cell;
  cell.collect(13);  // WS1: 7 blocks, 1 container -> refill and supply useful
  cell.finish_assembly(13);
  cell.place(13);  // WS4 full -> retrieve useful
  Oracle dut;
  // Worker at WS2, going to WS1 next: only WS4 is safe.
  EXPECT_EQ(dut.decide(cell, truth(Phase::kWorking, Station::kWs2, Station::kWs1)),
            Task::kRetrieveWs4);
  // Worker at WS4, next WS1: nothing safe.
  EXPECT_EQ(dut.decide(cell, truth(Phase::kWorking, Station::kWs4, Station::kWs1)),
            Task::kWait);
  EXPECT_TRUE(dut.acceptable(Task::kWait, cell,
                             truth(Phase::kWorking, Station::kWs4, Station::kWs1)));
  // Worker at WS2, next WS4: WS1 tasks, blocks before containers.
  EXPECT_EQ(dut.decide(cell, truth(Phase::kWorking, Station::kWs2, Station::kWs4)),
            Task::kRefillBlocks);
  EXPECT_TRUE(dut.acceptable(Task::kSupplyContainer, cell,
                             truth(Phase::kWorking, Station::kWs2, Station::kWs4)));
  EXPECT_FALSE(dut.acceptable(Task::kRetrieveWs4, cell,
                              truth(Phase::kWorking, Station::kWs2, Station::kWs4)));
  EXPECT_FALSE(dut.acceptable(Task::kWait, cell,
                              truth(Phase::kWorking, Station::kWs2, Station::kWs4)));
  // A worker waiting at rest for the supply gets it even though WS1 is their next station.
  EXPECT_EQ(dut.decide(cell, truth(Phase::kWaiting, std::nullopt, Station::kWs1,
                                   Task::kSupplyContainer)),
            Task::kSupplyContainer);
}

TEST(Oracle, SweepNeverPicksAConflictingOrUselessTask) {
  Oracle dut;
  for (const char* name : {"average", "close_skts", "late_error"}) {
    for (int seed = 0; seed < 4; ++seed) {
      SimulatedWorker worker(profile(name), 300 + seed);
      int decisions = 0;
      testing::run_with_perfect_robot(
          worker, 0, CellParams(), 10.0, 1.0 / 30.0,
          [&](const SimulatedWorker& w, const Cell& cell) {
            const WorkerTruth t = w.truth();
            const Task task = dut.decide(cell, t);
            if (task == Task::kWait) return;
            ++decisions;
            EXPECT_TRUE(cell.useful(task));
            const Station s = task_station(task);
            if (t.phase != Phase::kWaiting) {
              EXPECT_NE(t.current_station, s);
              EXPECT_NE(t.next_station, s);
            }
            EXPECT_TRUE(dut.acceptable(task, cell, t));
          });
      EXPECT_GT(decisions, 0);
    }
  }
}

}  // namespace
}  // namespace hrc::sim
