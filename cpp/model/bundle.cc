#include "model/bundle.h"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <sstream>

#include "common/error.h"

namespace hrc::model {
namespace {

using nlohmann::json;

[[noreturn]] void fail(const std::string& field, const std::string& what) {
  throw ModelError("cell_model.json: field '" + field + "' " + what +
                   " (see docs/cell_model.md; refit with `hrc fit`)");
}

const json& need(const json& j, const std::string& key, const std::string& path) {
  if (!j.is_object() || !j.contains(key)) fail(path + key, "is missing");
  return j.at(key);
}

double number(const json& j, const std::string& field) {
  if (!j.is_number()) fail(field, "must be a number");
  const double v = j.get<double>();
  if (!std::isfinite(v)) fail(field, "must be finite");
  return v;
}

double number_min(const json& j, const std::string& field, double lo) {
  const double v = number(j, field);
  if (v < lo) fail(field, "must be >= " + std::to_string(lo) + ", got " + std::to_string(v));
  return v;
}

Eigen::VectorXd vector_of(const json& j, const std::string& field, int size = -1) {
  if (!j.is_array()) fail(field, "must be an array");
  if (size >= 0 && static_cast<int>(j.size()) != size) {
    fail(field, "must have " + std::to_string(size) + " entries, has " +
                    std::to_string(j.size()));
  }
  Eigen::VectorXd v(static_cast<Eigen::Index>(j.size()));
  for (size_t i = 0; i < j.size(); ++i) {
    v(static_cast<Eigen::Index>(i)) = number(j[i], field + "[" + std::to_string(i) + "]");
  }
  return v;
}

Eigen::MatrixXd matrix_of(const json& j, const std::string& field, int rows, int cols) {
  if (!j.is_array() || static_cast<int>(j.size()) != rows) {
    fail(field, "must be a " + std::to_string(rows) + "x" + std::to_string(cols) + " array");
  }
  Eigen::MatrixXd m(rows, cols);
  for (int r = 0; r < rows; ++r) {
    m.row(r) = vector_of(j[r], field + "[" + std::to_string(r) + "]", cols).transpose();
  }
  return m;
}

void check_distribution(const Eigen::VectorXd& p, const std::string& field) {
  if ((p.array() < 0.0).any() || std::abs(p.sum() - 1.0) > 1e-6) {
    fail(field, "must be non-negative and sum to 1");
  }
}

std::optional<Station> station_of(const json& j, const std::string& field) {
  if (j.is_null()) return std::nullopt;
  if (!j.is_string()) fail(field, "must be a station name or null");
  const auto s = j.get<std::string>();
  for (int i = 0; i < kNumStations; ++i) {
    if (s == station_name(static_cast<Station>(i))) return static_cast<Station>(i);
  }
  fail(field, "is '" + s + "'; use WS1, WS2, WS3, WS4, Storage or null");
}

}  // namespace

double CellModel::count(int prev, int cur, int cls, int next) const {
  const int k = num_skts();
  const int c = markov_num_classes;
  if (prev < 0 || prev > k || cur < 0 || cur >= k || cls < 0 || cls >= c || next < 0 ||
      next >= k) {
    throw InputError("markov count index out of range: prev " + std::to_string(prev) +
                     ", cur " + std::to_string(cur) + ", class " + std::to_string(cls) +
                     ", next " + std::to_string(next) + " with K = " + std::to_string(k) +
                     ", C = " + std::to_string(c));
  }
  return markov_counts[((static_cast<size_t>(prev) * k + cur) * c + cls) * k + next];
}

void CellModel::validate() const {
  const int k = num_skts();
  if (schema_version > kSchemaVersion) {
    fail("schema_version", "is " + std::to_string(schema_version) +
                               ", newer than this reader's " +
                               std::to_string(kSchemaVersion) + ": upgrade hrc");
  }
  if (k == 0) fail("skts", "must hold at least one SKT");
  for (int i = 0; i < k; ++i) {
    const auto f = "skts[" + std::to_string(i) + "]";
    const auto& s = skts[i];
    if (!s.mean.allFinite()) fail(f + ".mean", "must be finite");
    if (!(s.covariance - s.covariance.transpose()).isZero(1e-9)) {
      fail(f + ".covariance", "must be symmetric");
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(s.covariance, Eigen::EigenvaluesOnly);
    if (!(eig.eigenvalues().array() > 0.0).all()) {
      fail(f + ".covariance", "must be positive definite");
    }
    if (!(s.access_radius > 0.0)) fail(f + ".access_radius", "must be > 0");
  }
  if (!(tracker.hysteresis >= 0.0)) fail("tracker.hysteresis", "must be >= 0");
  if (!(tracker.min_dwell_s >= 0.0)) fail("tracker.min_dwell_s", "must be >= 0");
  if (!(tracker.max_gap_s >= 0.0)) fail("tracker.max_gap_s", "must be >= 0");
  if (static_cast<int>(work_time_edges.size()) != k) {
    fail("work_time.edges", "must have one row per SKT (" + std::to_string(k) + ")");
  }
  for (int i = 0; i < k; ++i) {
    const auto& e = work_time_edges[i];
    const auto f = "work_time.edges[" + std::to_string(i) + "]";
    if (static_cast<int>(e.size()) != markov_num_classes - 1) {
      fail(f, "must have markov.num_classes - 1 = " + std::to_string(markov_num_classes - 1) +
                  " edges");
    }
    for (size_t j = 0; j < e.size(); ++j) {
      if (!(e[j] > 0.0) || (j > 0 && !(e[j] > e[j - 1]))) {
        fail(f, "must be positive and strictly ascending [s]");
      }
    }
  }
  if (static_cast<int>(work_time_hmm.size()) != k) {
    fail("work_time.hmm", "must have one entry (or null) per SKT");
  }
  if (markov_num_classes < 1) fail("markov.num_classes", "must be >= 1");
  if (!(markov_smoothing >= 0.0)) fail("markov.smoothing", "must be >= 0");
  const size_t want = static_cast<size_t>(k + 1) * k * markov_num_classes * k;
  if (markov_counts.size() != want) fail("markov.counts", "must have shape (K + 1, K, C, K)");
  for (double c : markov_counts) {
    if (!(c >= 0.0)) fail("markov.counts", "must be non-negative");
  }
}

std::string CellModel::to_string() const {
  std::ostringstream os;
  os << "CellModel(schema_version=" << schema_version << ", skts=" << num_skts()
     << ", classes=" << markov_num_classes << ", hrc_version='" << hrc_version << "')";
  return os.str();
}

CellModel parse_cell_model(const std::string& json_text) {
  json j;
  try {
    j = json::parse(json_text);
  } catch (const json::parse_error& e) {
    throw ModelError(std::string("cell_model.json is not valid JSON: ") + e.what());
  }
  if (!j.is_object()) fail("(top level)", "must be an object");
  CellModel m;
  const auto& ver = need(j, "schema_version", "");
  if (!ver.is_number_integer()) fail("schema_version", "must be an integer");
  m.schema_version = ver.get<int>();
  if (m.schema_version > kSchemaVersion) {
    fail("schema_version", "is " + std::to_string(m.schema_version) +
                               ", newer than this reader's " +
                               std::to_string(kSchemaVersion) + ": upgrade hrc");
  }
  if (m.schema_version < 1) fail("schema_version", "must be >= 1");
  if (j.contains("hrc_version") && j["hrc_version"].is_string()) {
    m.hrc_version = j["hrc_version"].get<std::string>();
  }

  const auto& skts = need(j, "skts", "");
  if (!skts.is_array() || skts.empty()) fail("skts", "must be a non-empty array");
  for (size_t i = 0; i < skts.size(); ++i) {
    const auto f = "skts[" + std::to_string(i) + "].";
    SktModel s;
    s.mean = vector_of(need(skts[i], "mean", f), f + "mean", 3);
    s.covariance = matrix_of(need(skts[i], "covariance", f), f + "covariance", 3, 3);
    s.access_radius = number(need(skts[i], "access_radius", f), f + "access_radius");
    if (skts[i].contains("station")) s.station = station_of(skts[i]["station"], f + "station");
    if (skts[i].contains("weight")) s.weight = number_min(skts[i]["weight"], f + "weight", 0.0);
    m.skts.push_back(s);
  }
  const int k = m.num_skts();

  const auto& tr = need(j, "tracker", "");
  auto& t = m.tracker;
  t.hysteresis = number_min(need(tr, "hysteresis", "tracker."), "tracker.hysteresis", 0.0);
  t.min_dwell_s = number_min(need(tr, "min_dwell_s", "tracker."), "tracker.min_dwell_s", 0.0);
  t.max_gap_s = number_min(need(tr, "max_gap_s", "tracker."), "tracker.max_gap_s", 0.0);

  const auto& mk = need(j, "markov", "");
  const auto& nc = need(mk, "num_classes", "markov.");
  if (!nc.is_number_integer() || nc.get<int>() < 1) {
    fail("markov.num_classes", "must be an integer >= 1");
  }
  m.markov_num_classes = nc.get<int>();
  m.markov_smoothing = number_min(need(mk, "smoothing", "markov."), "markov.smoothing", 0.0);
  const int c = m.markov_num_classes;
  const auto& counts = need(mk, "counts", "markov.");
  const std::vector<int> shape{k + 1, k, c, k};
  // Walk the nested (K + 1, K, C, K) array, checking each level's length.
  std::function<void(const json&, size_t, const std::string&)> walk =
      [&](const json& a, size_t level, const std::string& f) {
        if (level == shape.size()) {
          m.markov_counts.push_back(number_min(a, f, 0.0));
          return;
        }
        if (!a.is_array() || static_cast<int>(a.size()) != shape[level]) {
          fail(f, "must have length " + std::to_string(shape[level]) +
                      " (counts shape is (K + 1, K, C, K) = (" + std::to_string(k + 1) + ", " +
                      std::to_string(k) + ", " + std::to_string(c) + ", " + std::to_string(k) +
                      "))");
        }
        for (size_t i = 0; i < a.size(); ++i) walk(a[i], level + 1, f + "[" + std::to_string(i) + "]");
      };
  walk(counts, 0, "markov.counts");

  const auto& wt = need(j, "work_time", "");
  const auto& edges = need(wt, "edges", "work_time.");
  if (!edges.is_array() || static_cast<int>(edges.size()) != k) {
    fail("work_time.edges", "must have one row per SKT (" + std::to_string(k) + ")");
  }
  for (int i = 0; i < k; ++i) {
    const auto f = "work_time.edges[" + std::to_string(i) + "]";
    const Eigen::VectorXd e = vector_of(edges[i], f, c - 1);
    m.work_time_edges.emplace_back(e.data(), e.data() + e.size());
  }
  const auto& hmms = need(wt, "hmm", "work_time.");
  if (!hmms.is_array() || static_cast<int>(hmms.size()) != k) {
    fail("work_time.hmm", "must have one entry (or null) per SKT (" + std::to_string(k) + ")");
  }
  for (int i = 0; i < k; ++i) {
    const auto f = "work_time.hmm[" + std::to_string(i) + "].";
    if (hmms[i].is_null()) {
      m.work_time_hmm.emplace_back(std::nullopt);
      continue;
    }
    WorkTimeHmm h;
    h.startprob = vector_of(need(hmms[i], "startprob", f), f + "startprob");
    const int s = static_cast<int>(h.startprob.size());
    if (s < 1) fail(f + "startprob", "must have at least one state");
    check_distribution(h.startprob, f + "startprob");
    h.transmat = matrix_of(need(hmms[i], "transmat", f), f + "transmat", s, s);
    for (int r = 0; r < s; ++r) {
      check_distribution(h.transmat.row(r).transpose(), f + "transmat[" + std::to_string(r) + "]");
    }
    h.means = vector_of(need(hmms[i], "means", f), f + "means", s);
    h.vars = vector_of(need(hmms[i], "vars", f), f + "vars", s);
    if (!(h.vars.array() > 0.0).all()) fail(f + "vars", "must be positive");
    m.work_time_hmm.emplace_back(std::move(h));
  }
  m.validate();
  return m;
}

CellModel load_cell_model(const std::string& dir) {
  const std::string path = dir + "/cell_model.json";
  std::ifstream in(path);
  if (!in) {
    throw InputError("cannot read " + path +
                     ": pass the directory of a cell-model bundle (hrc fit writes one)");
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_cell_model(ss.str());
}

}  // namespace hrc::model
