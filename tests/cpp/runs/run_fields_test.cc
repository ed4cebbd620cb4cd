// The RunConfig field table: each entry points at its own member, options parse by type.
#include "runs/run_fields.h"

#include <gtest/gtest.h>

#include <set>

#include "common/error.h"

namespace hrc::runs {
namespace {

TEST(RunFieldsTest, NamesAndFlagsAreUniqueAndFindable) {
  std::set<std::string> names, flags;
  for (const auto& f : run_config_fields()) {
    EXPECT_TRUE(names.insert(f.name).second) << f.name;
    EXPECT_TRUE(flags.insert(f.flag).second) << f.flag;
    EXPECT_EQ(field_by_flag(f.flag), &f);
  }
  EXPECT_EQ(field_by_flag("--no-such-option"), nullptr);
  EXPECT_STREQ(field_by_flag("--tick-us")->name, "tick_us");
  EXPECT_STREQ(field_by_flag("--tick-us")->type(), "int");
  EXPECT_STREQ(field_by_flag("--duration")->type(), "float");
  EXPECT_STREQ(field_by_flag("--no-early-stop")->type(), "bool");
  EXPECT_STREQ(field_by_flag("--profile")->type(), "map");
  EXPECT_EQ(field_by_flag("--tick-us")->default_text(), "10000");
  EXPECT_EQ(field_by_flag("--profile")->default_text(), "average");
  EXPECT_EQ(field_by_flag("--model")->default_text(), "");
}

TEST(RunFieldsTest, EachOptionSetsItsOwnMember) {
  RunConfig c;
  set_from_text(c, *field_by_flag("--tick-us"), "20000");
  set_from_text(c, *field_by_flag("--decision-period"), "1.25");
  set_from_text(c, *field_by_flag("--seed"), "18446744073709551615");
  set_from_text(c, *field_by_flag("--model"), "/m");
  EXPECT_EQ(c.tick_us, 20000);
  EXPECT_DOUBLE_EQ(c.decision_period_s, 1.25);
  EXPECT_EQ(c.seed, 18446744073709551615ULL);
  EXPECT_EQ(c.model_dir, "/m");
  const RunConfig d;
  EXPECT_EQ(c.task_index, d.task_index);  // the others untouched
  EXPECT_DOUBLE_EQ(c.duration_s, d.duration_s);
  EXPECT_DOUBLE_EQ(c.skeleton_rate_hz, d.skeleton_rate_hz);
}

TEST(RunFieldsTest, TextOfTheWrongTypeNamesTheOption) {
  RunConfig c;
  const auto message = [&](const char* flag, const char* text) -> std::string {
    try {
      set_from_text(c, *field_by_flag(flag), text);
    } catch (const InputError& e) {
      return e.what();
    }
    return "accepted";
  };
  EXPECT_EQ(message("--tick-us", "fast"), "--tick-us needs an integer, got 'fast'");
  EXPECT_EQ(message("--task-index", "1.5"), "--task-index needs an integer, got '1.5'");
  EXPECT_EQ(message("--seed", "-3"), "--seed needs an integer, got '-3'");
  EXPECT_EQ(message("--duration", "10s"), "--duration needs a number, got '10s'");
  EXPECT_EQ(message("--duration", ""), "--duration needs a number, got ''");
  EXPECT_EQ(c.tick_us, RunConfig{}.tick_us);
}

}  // namespace
}  // namespace hrc::runs
