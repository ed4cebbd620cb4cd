// load_cell_model: a known bundle read back field by field (the malformed ones are in
// bad_bundles_test.cc).
#include "model/bundle.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

namespace hrc::model {
namespace {

using nlohmann::json;

// A valid two-SKT, two-class model.
json valid_model() {
  json counts = json::array();
  for (int p = 0; p < 3; ++p) {
    json a = json::array();
    for (int c = 0; c < 2; ++c) {
      json b = json::array();
      for (int cls = 0; cls < 2; ++cls) {
        b.push_back({c == 0 ? 0.0 : p + 1.0, c == 1 ? 0.0 : cls + 1.0});  // none to itself
      }
      a.push_back(b);
    }
    counts.push_back(a);
  }
  return json{
      {"schema_version", 1},
      {"hrc_version", "0.1.0"},
      {"skts",
       {{{"mean", {-0.4, 0.2, 0.8}},
         {"covariance", {{0.01, 0.0, 0.0}, {0.0, 0.02, 0.0}, {0.0, 0.0, 0.03}}},
         {"access_radius", 2.5},
         {"station", "WS1"},
         {"weight", 0.6}},
        {{"mean", {0.0, -0.1, 0.8}},
         {"covariance", {{0.01, 0.001, 0.0}, {0.001, 0.01, 0.0}, {0.0, 0.0, 0.01}}},
         {"access_radius", 3.0},
         {"station", nullptr},
         {"weight", 0.4}}}},
      {"tracker", {{"hysteresis", 0.15}, {"min_dwell_s", 0.2}, {"max_gap_s", 0.5}}},
      {"work_time",
       {{"edges", {{0.8}, {1.5}}},
        {"hmm",
         {{{"startprob", {0.5, 0.5}},
           {"transmat", {{0.9, 0.1}, {0.2, 0.8}}},
           {"means", {0.1, 1.2}},
           {"vars", {0.04, 0.09}}},
          nullptr}}}},
      {"markov", {{"num_classes", 2}, {"smoothing", 1.0}, {"counts", counts}}}};
}

TEST(CellModelTest, ReadsEveryFieldOfAKnownBundle) {
  const auto dir = std::filesystem::path(::testing::TempDir()) / "cell_model_test_bundle";
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "cell_model.json") << valid_model().dump(2);
  const CellModel dut = load_cell_model(dir.string());
  ASSERT_EQ(dut.num_skts(), 2);
  EXPECT_EQ(dut.schema_version, 1);
  EXPECT_EQ(dut.hrc_version, "0.1.0");
  EXPECT_DOUBLE_EQ(dut.skts[0].mean.x(), -0.4);
  EXPECT_DOUBLE_EQ(dut.skts[1].covariance(0, 1), 0.001);
  EXPECT_DOUBLE_EQ(dut.skts[1].access_radius, 3.0);
  EXPECT_EQ(dut.skts[0].station, Station::kWs1);
  EXPECT_FALSE(dut.skts[1].station.has_value());
  EXPECT_DOUBLE_EQ(dut.tracker.hysteresis, 0.15);
  EXPECT_DOUBLE_EQ(dut.tracker.max_gap_s, 0.5);
  EXPECT_EQ(dut.work_time_edges[1], std::vector<double>{1.5});
  ASSERT_TRUE(dut.work_time_hmm[0].has_value());
  EXPECT_DOUBLE_EQ(dut.work_time_hmm[0]->transmat(1, 0), 0.2);
  EXPECT_FALSE(dut.work_time_hmm[1].has_value());
  EXPECT_EQ(dut.markov_num_classes, 2);
  // counts[p][0][cls] = {0, cls + 1}, counts[p][1][cls] = {p + 1, 0}
  for (int p = 0; p < 3; ++p)
    for (int cls = 0; cls < 2; ++cls) {
      EXPECT_DOUBLE_EQ(dut.count(p, 0, cls, 1), cls + 1.0);
      EXPECT_DOUBLE_EQ(dut.count(p, 1, cls, 0), p + 1.0);
      EXPECT_DOUBLE_EQ(dut.count(p, 0, cls, 0), 0.0);
    }
  EXPECT_THROW(dut.count(3, 0, 0, 0), InputError);
  EXPECT_NE(dut.to_string().find("skts=2"), std::string::npos);
}

TEST(CellModelTest, MissingDirectoryIsAnInputError) {
  EXPECT_THROW(load_cell_model("/nonexistent/bundle"), InputError);
}

}  // namespace
}  // namespace hrc::model
