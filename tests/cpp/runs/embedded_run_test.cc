// EmbeddedRun: a whole task in one process, deterministic for a seed.
#include "runs/run.h"

#include <gtest/gtest.h>

#include <fstream>
#include <iterator>

#include "support/station_model.h"

namespace hrc::runs {
namespace {

std::string read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

RunConfig rule_based_config(uint64_t seed, const std::string& log) {
  RunConfig c;
  c.seed = seed;
  c.mode = selection::Mode::kRuleBased;
  c.model_dir = testing::write_station_model("embedded_run_model");
  c.duration_s = 60.0;
  c.log_path = log;
  return c;
}

TEST(EmbeddedRunTest, OperatorRunWithoutModelMovesTheCell) {
  RunConfig c;
  c.mode = selection::Mode::kOperator;
  c.seed = 3;
  c.profile = {{"base", "skilled"}};
  c.duration_s = 300.0;
  EmbeddedRun dut(c);
  const TaskSummary s = dut.run();
  std::cerr << s.to_string() << "\n";
  EXPECT_GT(s.robot_tasks_done, 0);
  // The operator commands only tasks the cell can do, and the robot's Bullet world follows
  // the cell: every task finds its object and a free place.
  EXPECT_EQ(s.robot_tasks_failed, 0);
  EXPECT_EQ(s.robot_tasks_refused, 0);
  EXPECT_GT(s.assemblies_made, 0);
  EXPECT_GT(s.achievement_rate, 0.0);
  EXPECT_EQ(s.decode_errors, 0);
  EXPECT_GT(s.messages.at(bus::kChannelSkeleton).published, 0);
  EXPECT_EQ(s.messages.count(bus::kChannelAccess), 0u);  // no model: no recognizer
}

TEST(EmbeddedRunTest, SameSeedSameLogBytesDifferentSeedDifferent) {
  const std::string dir = ::testing::TempDir();
  const auto a = EmbeddedRun(rule_based_config(11, dir + "/a.lcmlog")).run();
  const auto b = EmbeddedRun(rule_based_config(11, dir + "/b.lcmlog")).run();
  const auto c = EmbeddedRun(rule_based_config(12, dir + "/c.lcmlog")).run();
  const std::string la = read_bytes(dir + "/a.lcmlog");
  ASSERT_GT(la.size(), 1000u);
  EXPECT_EQ(la, read_bytes(dir + "/b.lcmlog"));
  EXPECT_NE(la, read_bytes(dir + "/c.lcmlog"));
  EXPECT_EQ(a.decisions, b.decisions);
  EXPECT_EQ(a.logged_events, b.logged_events);
  EXPECT_GT(a.messages.at(bus::kChannelAccess).published, 0);
  EXPECT_GT(a.messages.at(bus::kChannelTaskEstimate).published, 0);
  EXPECT_GT(a.decisions, 0);
  std::cerr << a.to_string() << "\n" << c.to_string() << "\n";
}

}  // namespace
}  // namespace hrc::runs
