// load_cell_model: a known bundle read back field by field; every malformed field named.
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
      for (int cls = 0; cls < 2; ++cls) b.push_back({p + c, cls + 1.0});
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

std::string expect_model_error(const json& j) {
  try {
    parse_cell_model(j.dump());
  } catch (const ModelError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no ModelError for " << j.dump();
  return "";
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
  // counts[p][c][cls] = {p + c, cls + 1}
  for (int p = 0; p < 3; ++p)
    for (int c = 0; c < 2; ++c)
      for (int cls = 0; cls < 2; ++cls) {
        EXPECT_DOUBLE_EQ(dut.count(p, c, cls, 0), p + c);
        EXPECT_DOUBLE_EQ(dut.count(p, c, cls, 1), cls + 1.0);
      }
  EXPECT_THROW(dut.count(3, 0, 0, 0), InputError);
  EXPECT_NE(dut.to_string().find("skts=2"), std::string::npos);
}

TEST(CellModelTest, MissingDirectoryIsAnInputError) {
  EXPECT_THROW(load_cell_model("/nonexistent/bundle"), InputError);
}

TEST(CellModelTest, NewerSchemaIsRejected) {
  auto j = valid_model();
  j["schema_version"] = kSchemaVersion + 1;
  const auto msg = expect_model_error(j);
  EXPECT_NE(msg.find("schema_version"), std::string::npos);
  EXPECT_NE(msg.find("newer"), std::string::npos);
}

TEST(CellModelTest, EachBadFieldIsNamed) {
  struct Case {
    std::function<void(json&)> spoil;
    std::string field;
  };
  const std::vector<Case> cases{
      {[](json& j) { j.erase("skts"); }, "'skts'"},
      {[](json& j) { j["skts"] = json::array(); }, "'skts'"},
      {[](json& j) { j["skts"][0]["mean"] = {1.0, 2.0}; }, "skts[0].mean"},
      {[](json& j) { j["skts"][1]["mean"][2] = "x"; }, "skts[1].mean[2]"},
      {[](json& j) { j["skts"][0]["covariance"][0][0] = -1.0; }, "skts[0].covariance"},
      {[](json& j) { j["skts"][0]["covariance"][0][1] = 0.5; }, "skts[0].covariance"},
      {[](json& j) { j["skts"][1]["access_radius"] = 0.0; }, "skts[1].access_radius"},
      {[](json& j) { j["skts"][0]["station"] = "WS9"; }, "skts[0].station"},
      {[](json& j) { j["tracker"].erase("max_gap_s"); }, "tracker.max_gap_s"},
      {[](json& j) { j["tracker"]["hysteresis"] = -0.1; }, "tracker.hysteresis"},
      {[](json& j) { j["work_time"]["edges"] = {{0.8}}; }, "work_time.edges"},
      {[](json& j) { j["work_time"]["edges"][0] = {0.8, 2.0}; }, "work_time.edges[0]"},
      {[](json& j) { j["work_time"]["edges"][1][0] = -1.0; }, "work_time.edges[1]"},
      {[](json& j) { j["work_time"]["hmm"][0]["startprob"] = {0.5, 0.6}; },
       "work_time.hmm[0].startprob"},
      {[](json& j) { j["work_time"]["hmm"][0]["transmat"][1] = {0.5, 0.4}; },
       "work_time.hmm[0].transmat[1]"},
      {[](json& j) { j["work_time"]["hmm"][0]["vars"][0] = 0.0; }, "work_time.hmm[0].vars"},
      {[](json& j) { j["markov"]["num_classes"] = 0; }, "markov.num_classes"},
      {[](json& j) { j["markov"]["counts"][2][1].erase(1); }, "markov.counts[2][1]"},
      {[](json& j) { j["markov"]["counts"][0][0][0][1] = -2.0; }, "markov.counts[0][0][0][1]"},
      {[](json& j) { j["markov"]["counts"].erase(0); }, "markov.counts"},
  };
  for (const auto& c : cases) {
    auto j = valid_model();
    c.spoil(j);
    const auto msg = expect_model_error(j);
    EXPECT_NE(msg.find(c.field), std::string::npos) << "message: " << msg;
  }
  EXPECT_THROW(parse_cell_model("{not json"), ModelError);
}

}  // namespace
}  // namespace hrc::model
