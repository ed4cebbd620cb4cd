// What a run reports and accepts: access accuracy by hand, the run configuration's checks.
#include <gtest/gtest.h>

#include <cmath>
#include <optional>
#include <vector>

#include "runs/run.h"

namespace hrc::runs {
namespace {

TEST(AccessAccuracyTest, KnownAnswer) {
  using sim::WorkInterval;
  const std::vector<std::optional<Station>> stations{Station::kWs1, Station::kWs2, std::nullopt};
  const std::vector<WorkInterval> truth{{Station::kWs1, 0, 100, false, 7},
                                        {Station::kWs2, 200, 300, false, 7},
                                        {Station::kWs1, 400, 500, true, 7},
                                        {Station::kWs3, 600, 700, false, 7},  // no SKT there
                                        {Station::kWs2, 800, 900, false, 7}};
  const std::vector<skt::AccessInterval> rec{{0, 50, 120},    // WS1 visit 1
                                             {0, 210, 250},   // wrong station for visit 2
                                             {1, 300, 310},   // touches visit 2's end
                                             {2, 400, 500},   // station-less SKT
                                             {1, 950, 990}};  // after visit 5
  const AccessAccuracy a = access_accuracy(truth, rec, stations);
  EXPECT_EQ(a.visits, 4);
  EXPECT_EQ(a.recognized, 2);
  EXPECT_DOUBLE_EQ(a.rate(), 0.5);
  EXPECT_TRUE(std::isnan(access_accuracy({}, rec, stations).rate()));
  EXPECT_THROW(access_accuracy(truth, {{7, 0, 1}}, stations), InputError);
}

TEST(RunConfigTest, ValidateNamesTheField) {
  RunConfig c;
  auto msg = [&]() -> std::string {
    try {
      c.validate();
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(msg().find("model_dir"), std::string::npos);
  c.mode = selection::Mode::kOperator;
  EXPECT_EQ(msg(), "");
  c.tick_us = 1500;  // not a multiple of the 1 ms control period
  EXPECT_NE(msg().find("tick_us"), std::string::npos);
  c.tick_us = 10000;
  c.lcm_url = "localhost";
  EXPECT_NE(msg().find("lcm_url"), std::string::npos);
  c.lcm_url = "memq://";
  c.profile = {{"base", "nobody"}};
  EXPECT_NE(msg().find("nobody"), std::string::npos);
  c.profile = {{"base", "average"}};
  c.duration_s = std::nan("");
  EXPECT_NE(msg().find("duration_s"), std::string::npos);
}

TEST(RunModeTest, NamesMeanTheEnumAndNothingElse) {
  EXPECT_EQ(selection::mode_from_name("after_learning"), selection::Mode::kAfterLearning);
  EXPECT_EQ(selection::mode_from_name("operator"), selection::Mode::kOperator);
  for (selection::Mode m : selection::kRunModes) {
    EXPECT_EQ(selection::mode_from_name(selection::mode_name(m)), m);
  }
  EXPECT_STREQ(selection::mode_name(selection::kRunModes[0]), "operator");  // the study's order
  EXPECT_THROW(selection::mode_from_name("telepathy"), ModelError);
  EXPECT_THROW(selection::mode_from_name("Operator"), ModelError);
  EXPECT_THROW(selection::mode_from_name(""), ModelError);
}

}  // namespace
}  // namespace hrc::runs
