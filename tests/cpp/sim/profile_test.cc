#include "sim/profile.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "common/error.h"

namespace hrc::sim {
namespace {

std::string error_of(const WorkerProfile& p) {
  try {
    p.validate();
  } catch (const ModelError& e) {
    return e.what();
  }
  return "";
}

TEST(Profiles, ShippedSetIsCompleteAndValid) {
  for (const char* name : {"skilled", "average", "slow", "small_skt", "close_skts",
                           "late_error", "careless", "fast_reach"}) {
    SCOPED_TRACE(name);
    const WorkerProfile p = profile(name);
    EXPECT_EQ(p.name, name);
    EXPECT_NO_THROW(p.validate());
    EXPECT_GT(p.dwell_ws2_large.median, p.dwell_ws2_small.median);
  }
  EXPECT_EQ(profiles().size(), 8u);
  EXPECT_THROW(profile("nobody"), InputError);
}

TEST(WorkerProfile, ValidateNamesTheBadField) {
  WorkerProfile p = profile("average");
  p.hand_speed = -0.1;
  EXPECT_NE(error_of(p).find("hand_speed"), std::string::npos) << error_of(p);
  p = profile("average");
  p.notice_prob = 1.5;
  EXPECT_NE(error_of(p).find("notice_prob"), std::string::npos);
  p = profile("average");
  p.error_rate = std::nan("");
  EXPECT_NE(error_of(p).find("error_rate"), std::string::npos);
  p = profile("average");
  p.error_rate = 1.0;
  EXPECT_NE(error_of(p).find("error_rate"), std::string::npos);
  p = profile("average");
  p.dwell_ws2_large.median = p.dwell_ws2_small.median;
  EXPECT_NE(error_of(p).find("dwell_ws2_large.median"), std::string::npos);
  p = profile("average");
  p.dwell_ws1.spread = -1.0;
  EXPECT_NE(error_of(p).find("dwell_ws1.spread"), std::string::npos);
  p = profile("average");
  p.demo_tasks = -2;
  EXPECT_NE(error_of(p).find("demo_tasks"), std::string::npos);
  p = profile("average");
  p.wrist_noise = INFINITY;
  EXPECT_NE(error_of(p).find("wrist_noise"), std::string::npos);
}

TEST(WorkerProfile, ParseStartsFromABaseAndOverrides) {
  const WorkerProfile p = parse_profile({{"base", "slow"},
                                         {"name", "subject_3"},
                                         {"hand_speed", "0.55"},
                                         {"dwell_ws2_large.median", "61.5"},
                                         {"demo_tasks", "4"}});
  EXPECT_EQ(p.name, "subject_3");
  EXPECT_DOUBLE_EQ(p.hand_speed, 0.55);
  EXPECT_DOUBLE_EQ(p.dwell_ws2_large.median, 61.5);
  EXPECT_EQ(p.demo_tasks, 4);
  EXPECT_DOUBLE_EQ(p.dwell_ws1.median, profile("slow").dwell_ws1.median);
  EXPECT_EQ(parse_profile({}).name, "average");
}

TEST(WorkerProfile, ParseErrorsNameTheKey) {
  auto message = [](const std::map<std::string, std::string>& kv) -> std::string {
    try {
      parse_profile(kv);
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_THROW(parse_profile({{"hand_sped", "1"}}), InputError);
  EXPECT_NE(message({{"hand_sped", "1"}}).find("hand_sped"), std::string::npos);
  EXPECT_THROW(parse_profile({{"tremor", "abc"}}), InputError);
  EXPECT_NE(message({{"tremor", "abc"}}).find("tremor"), std::string::npos);
  EXPECT_THROW(parse_profile({{"tremor", "0.1x"}}), InputError);
  EXPECT_THROW(parse_profile({{"demo_tasks", "2.5"}}), InputError);
  EXPECT_THROW(parse_profile({{"base", "nobody"}}), InputError);
  EXPECT_THROW(parse_profile({{"notice_prob", "2"}}), ModelError);
  EXPECT_NE(message({{"notice_prob", "2"}}).find("notice_prob"), std::string::npos);
}

TEST(WorkerProfile, MapAndStringRoundTrip) {
  for (const auto& [name, p] : profiles()) {
    std::map<std::string, std::string> kv{{"base", "average"}, {"name", name}};
    for (const auto& [key, v] : p.to_map()) {
      char buf[64];
      std::snprintf(buf, sizeof buf, "%.17g", v);
      kv[key] = buf;
    }
    const WorkerProfile q = parse_profile(kv);
    EXPECT_EQ(q.to_map(), p.to_map()) << name;
    EXPECT_EQ(q.to_string(), p.to_string()) << name;
    EXPECT_NE(p.to_string().find("error_dwell_fraction.median"), std::string::npos);
  }
}

}  // namespace
}  // namespace hrc::sim
