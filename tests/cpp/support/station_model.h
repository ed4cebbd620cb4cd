#pragma once
// A cell model written by hand for the runtime tests: one SKT at each work station of the
// default CellLayout, a work-time threshold per station, uniform Markov counts. It stands
// in for a fitted bundle (fitting is Python's job) so the C++ tests can run the cell.
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include <unistd.h>

#include "common/cell.h"

namespace hrc::testing {

inline std::string write_station_model(const std::string& name, double sd = 0.05,
                                       double radius = 3.0) {
  using nlohmann::json;
  const CellLayout layout;
  const int k = 4;  // WS1..WS4
  json skts = json::array();
  for (int s = 0; s < k; ++s) {
    const auto& p = layout.station[static_cast<size_t>(s)];
    skts.push_back({{"mean", {p.x(), p.y(), p.z()}},
                    {"covariance", {{sd * sd, 0, 0}, {0, sd * sd, 0}, {0, 0, sd * sd}}},
                    {"access_radius", radius},
                    {"station", station_name(static_cast<Station>(s))},
                    {"weight", 0.25}});
  }
  const int c = 2;
  json counts = json::array();
  for (int prev = 0; prev <= k; ++prev) {
    json a = json::array();
    for (int cur = 0; cur < k; ++cur) {
      json b = json::array();
      for (int cls = 0; cls < c; ++cls) {
        json n = json::array();
        for (int next = 0; next < k; ++next) n.push_back(next == cur || next == prev ? 0 : 1);
        b.push_back(n);
      }
      a.push_back(b);
    }
    counts.push_back(a);
  }
  json m{{"schema_version", 1},
         {"hrc_version", "test"},
         {"skts", skts},
         {"tracker", {{"hysteresis", 0.15}, {"min_dwell_s", 0.2}, {"max_gap_s", 0.5}}},
         {"work_time", {{"edges", {{1.0}, {5.0}, {0.8}, {0.8}}}, {"hmm", {nullptr, nullptr, nullptr, nullptr}}}},
         {"markov", {{"num_classes", c}, {"smoothing", 1.0}, {"counts", counts}}}};
  // One folder per process: ctest -j runs each test in its own process, and tests of one
  // fixture writing one path raced (a reader saw a half-written cell_model.json).
  const auto dir =
      std::filesystem::path(::testing::TempDir()) / (name + "_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto tmp = dir / "cell_model.json.tmp";
  std::ofstream(tmp) << m.dump();
  std::filesystem::rename(tmp, dir / "cell_model.json");
  return dir.string();
}

}  // namespace hrc::testing
