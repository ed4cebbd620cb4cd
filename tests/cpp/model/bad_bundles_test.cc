// The shared bundle cases (tests/data/make_bad_bundles.py; tests/python/test_model.py reads
// the same files): the good bundle loads, each bad one is refused with its message.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "common/error.h"
#include "model/bundle.h"

namespace hrc::model {
namespace {

const std::string kData = HRC_TEST_DATA_DIR;

std::string read(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in) << "cannot read " << path;
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(BadBundlesTest, TheGoodBundleLoads) {
  const CellModel m = load_cell_model(kData + "/good_bundle");
  EXPECT_EQ(m.num_skts(), 3);
  EXPECT_EQ(m.markov_num_classes, 3);
  EXPECT_EQ(m.hrc_version, "0.1.0");
  EXPECT_DOUBLE_EQ(m.tracker.max_gap_s, 0.5);
  EXPECT_DOUBLE_EQ(m.skts[1].covariance(0, 1), 0.001);
  EXPECT_FALSE(m.work_time_hmm[1].has_value());
  EXPECT_DOUBLE_EQ(m.count(0, 1, 0, 1), 0.0);  // no self-transition
  EXPECT_DOUBLE_EQ(m.count(3, 2, 1, 0), 1.0 + (3 + 1 + 0) % 3);
}

TEST(BadBundlesTest, EachBadBundleIsRefusedWithItsMessage) {
  const auto index = nlohmann::json::parse(read(kData + "/bad_bundles/index.json"));
  ASSERT_GE(index.size(), 40u);
  for (const auto& [name, fragment] : index.items()) {
    SCOPED_TRACE(name);
    const auto text = read(kData + "/bad_bundles/" + name + ".json");
    try {
      parse_cell_model(text);
      ADD_FAILURE() << name << ".json was accepted";
    } catch (const ModelError& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(fragment.get<std::string>()), std::string::npos) << msg;
      EXPECT_NE(msg.find("hrc fit"), std::string::npos) << "says what to do: " << msg;
    }
  }
}

}  // namespace
}  // namespace hrc::model
