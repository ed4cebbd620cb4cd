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

// The JSON of a value, cut short for a message.
std::string shown(const json& j) {
  const auto s = j.dump();
  return s.size() <= 40 ? s : s.substr(0, 37) + "...";
}

const json& need(const json& j, const std::string& key, const std::string& path) {
  if (!j.is_object()) {
    fail(path.empty() ? "(top level)" : path.substr(0, path.size() - 1),
         "must be an object, got " + shown(j));
  }
  if (!j.contains(key)) fail(path + key, "is missing");
  return j.at(key);
}

double number(const json& j, const std::string& field) {
  if (!j.is_number()) fail(field, "must be a number, got " + shown(j));
  const double v = j.get<double>();
  if (!std::isfinite(v)) fail(field, "must be finite");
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

std::string fmt(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

// lo <= v <= hi, else a failure naming the range (unit: appended to the numbers).
void within(double v, double lo, double hi, const std::string& field, const std::string& unit) {
  if (!(v >= lo && v <= hi)) {
    fail(field, "is " + fmt(v) + (unit.empty() ? "" : " " + unit) + ", must be in [" + fmt(lo) +
                    ", " + fmt(hi) + "]");
  }
}

// lo < v <= hi.
void within_open_low(double v, double lo, double hi, const std::string& field,
                     const std::string& unit) {
  if (!(v > lo && v <= hi)) {
    fail(field, "is " + fmt(v) + (unit.empty() ? "" : " " + unit) + ", must be in (" + fmt(lo) +
                    ", " + fmt(hi) + "]");
  }
}

void check_distribution(const Eigen::VectorXd& p, const std::string& field) {
  if (!p.allFinite() || (p.array() < 0.0).any() ||
      std::abs(p.sum() - 1.0) > kProbabilityTolerance) {
    fail(field, "must be non-negative and sum to 1 (a row-stochastic probability)");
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
  if (schema_version < 1) fail("schema_version", "must be >= 1");
  if (hrc_version.empty()) fail("hrc_version", "must be a non-empty string");
  if (k == 0) fail("skts", "must hold at least one SKT");
  for (int i = 0; i < k; ++i) {
    const auto f = "skts[" + std::to_string(i) + "]";
    const auto& s = skts[i];
    if (!s.mean.allFinite()) fail(f + ".mean", "must be finite");
    if (s.mean.norm() > kMaxSktCentreM) {
      fail(f + ".mean", "is " + fmt(s.mean.norm()) + " m from the cell origin, more than " +
                            fmt(kMaxSktCentreM) + " m: the bundle is not in metres");
    }
    if (!s.covariance.allFinite()) fail(f + ".covariance", "must be finite");
    const double scale = s.covariance.cwiseAbs().maxCoeff();
    if ((s.covariance - s.covariance.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale) {
      fail(f + ".covariance", "must be symmetric");
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(s.covariance, Eigen::EigenvaluesOnly);
    const auto& ev = eig.eigenvalues();  // ascending
    if (!(ev(0) > 0.0)) fail(f + ".covariance", "must be positive definite");
    if (std::sqrt(ev(0)) < kMinSktSdM || std::sqrt(ev(2)) > kMaxSktSdM) {
      fail(f + ".covariance", "has standard deviations " + fmt(std::sqrt(ev(0))) + ".." +
                                  fmt(std::sqrt(ev(2))) + " m, outside [" + fmt(kMinSktSdM) +
                                  ", " + fmt(kMaxSktSdM) +
                                  "] m of an SKT in a cell: the bundle is not in metres");
    }
    within_open_low(s.access_radius, 0.0, kMaxAccessRadius, f + ".access_radius", "");
    within(s.weight, 0.0, 1.0, f + ".weight", "");
  }
  within(tracker.hysteresis, 0.0, kMaxHysteresis, "tracker.hysteresis", "");
  const double min_dwell_s = tracker.min_dwell_s, max_gap_s = tracker.max_gap_s;
  if (!(min_dwell_s >= 0.0 && min_dwell_s < kMaxTrackerS)) {
    fail("tracker.min_dwell_s", "is " + fmt(min_dwell_s) + ", must be in [0, " +
                                    fmt(kMaxTrackerS) + ") s");
  }
  if (!(max_gap_s > 0.0 && max_gap_s < kMaxTrackerS)) {
    fail("tracker.max_gap_s", "is " + fmt(max_gap_s) + ", must be in (0, " +
                                  fmt(kMaxTrackerS) + ") s");
  }
  if (!(tracker.exit_speed_mps > 0.0)) {
    fail("tracker.exit_speed_mps", "is " + fmt(tracker.exit_speed_mps) +
                                       ", must be > 0 m/s (leave it out for no exit gate)");
  }
  if (!(tracker.speed_window_s >= 0.0 && tracker.speed_window_s < skt::kMaxSpeedWindowS)) {
    fail("tracker.speed_window_s", "is " + fmt(tracker.speed_window_s) + ", must be in [0, " +
                                       fmt(skt::kMaxSpeedWindowS) + ") s");
  }
  // The first edge is the human-error threshold (paper 000 §III.C): at least two classes.
  if (markov_num_classes < 2) fail("markov.num_classes", "must be >= 2");
  if (static_cast<int>(work_time_edges.size()) != k) {
    fail("work_time.edges", "must have one row per SKT (" + std::to_string(k) + ")");
  }
  for (int i = 0; i < k; ++i) {
    const auto& e = work_time_edges[i];
    const auto f = "work_time.edges[" + std::to_string(i) + "]";
    if (static_cast<int>(e.size()) != markov_num_classes - 1) {
      fail(f, "must have markov.num_classes - 1 = " + std::to_string(markov_num_classes - 1) +
                  " edges, has " + std::to_string(e.size()));
    }
    for (size_t j = 0; j < e.size(); ++j) {
      within_open_low(e[j], 0.0, kMaxWorkTimeS, f + "[" + std::to_string(j) + "]", "s");
      if (j > 0 && !(e[j] > e[j - 1])) fail(f, "must be strictly ascending [s]");
    }
  }
  if (static_cast<int>(work_time_hmm.size()) != k) {
    fail("work_time.hmm", "must have one entry (or null) per SKT (" + std::to_string(k) + ")");
  }
  for (int i = 0; i < k; ++i) {
    if (!work_time_hmm[i]) continue;
    const auto f = "work_time.hmm[" + std::to_string(i) + "].";
    const auto& h = *work_time_hmm[i];
    const auto s = h.startprob.size();
    if (s < 1) fail(f + "startprob", "must have at least one state");
    check_distribution(h.startprob, f + "startprob");
    if (h.transmat.rows() != s || h.transmat.cols() != s) {
      fail(f + "transmat", "must be " + std::to_string(s) + "x" + std::to_string(s));
    }
    for (Eigen::Index r = 0; r < s; ++r) {
      check_distribution(h.transmat.row(r).transpose(), f + "transmat[" + std::to_string(r) + "]");
    }
    if (h.means.size() != s || !h.means.allFinite()) {
      fail(f + "means", "must be " + std::to_string(s) + " finite numbers [log s]");
    }
    if (h.vars.size() != s || !h.vars.allFinite() || !(h.vars.array() > 0.0).all()) {
      fail(f + "vars", "must be " + std::to_string(s) + " positive numbers [log s ^2]");
    }
  }
  if (!(std::isfinite(markov_smoothing) && markov_smoothing >= 0.0)) {
    fail("markov.smoothing", "must be a finite number >= 0");
  }
  const int c = markov_num_classes;
  const size_t want = static_cast<size_t>(k + 1) * k * c * k;
  if (markov_counts.size() != want) fail("markov.counts", "must have shape (K + 1, K, C, K)");
  for (int p = 0; p <= k; ++p) {
    for (int cur = 0; cur < k; ++cur) {
      for (int cls = 0; cls < c; ++cls) {
        for (int next = 0; next < k; ++next) {
          const double n = count(p, cur, cls, next);
          const auto f = "markov.counts[" + std::to_string(p) + "][" + std::to_string(cur) +
                         "][" + std::to_string(cls) + "][" + std::to_string(next) + "]";
          if (!(std::isfinite(n) && n >= 0.0)) fail(f, "must be a finite count >= 0");
          // paper 000 §III.C: the chain runs over SKT visits, and a visit never follows
          // itself (repeated accesses of one SKT are one visit).
          if (next == cur && n != 0.0) {
            fail(f, "is " + fmt(n) + ": a self-transition, which must be 0 (merge repeated "
                                     "accesses of one SKT into one visit when counting)");
          }
        }
      }
    }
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
  // The deepest field is markov.counts[p][c][k][n] (depth 5); far deeper is no cell model.
  constexpr int kMaxDepth = 64;
  const json::parser_callback_t depth_guard = [](int depth, json::parse_event_t, json&) {
    if (depth > kMaxDepth) {
      throw ModelError("cell_model.json: JSON nested too deeply to be a cell model; "
                       "re-run hrc fit");
    }
    return true;
  };
  try {
    j = json::parse(json_text, depth_guard);
  } catch (const json::parse_error& e) {
    throw ModelError(std::string("cell_model.json: not valid JSON (") + e.what() +
                     "); re-run hrc fit");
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
  const auto& hv = need(j, "hrc_version", "");
  if (!hv.is_string()) fail("hrc_version", "must be a string, got " + shown(hv));
  m.hrc_version = hv.get<std::string>();
  if (j.contains("source") && !j["source"].is_object()) fail("source", "must be an object");

  const auto& skts = need(j, "skts", "");
  if (!skts.is_array() || skts.empty()) fail("skts", "must be a non-empty array");
  for (size_t i = 0; i < skts.size(); ++i) {
    const auto f = "skts[" + std::to_string(i) + "].";
    SktModel s;
    s.mean = vector_of(need(skts[i], "mean", f), f + "mean", 3);
    s.covariance = matrix_of(need(skts[i], "covariance", f), f + "covariance", 3, 3);
    s.access_radius = number(need(skts[i], "access_radius", f), f + "access_radius");
    if (skts[i].contains("station")) s.station = station_of(skts[i]["station"], f + "station");
    if (skts[i].contains("weight")) s.weight = number(skts[i]["weight"], f + "weight");
    m.skts.push_back(s);
  }
  const int k = m.num_skts();

  const auto& tr = need(j, "tracker", "");
  m.tracker.hysteresis = number(need(tr, "hysteresis", "tracker."), "tracker.hysteresis");
  m.tracker.min_dwell_s = number(need(tr, "min_dwell_s", "tracker."), "tracker.min_dwell_s");
  m.tracker.max_gap_s = number(need(tr, "max_gap_s", "tracker."), "tracker.max_gap_s");
  // Optional (past the paper): absent or null is no exit gate.
  if (tr.contains("exit_speed_mps") && !tr["exit_speed_mps"].is_null()) {
    m.tracker.exit_speed_mps = number(tr["exit_speed_mps"], "tracker.exit_speed_mps");
  }
  if (tr.contains("speed_window_s")) {
    m.tracker.speed_window_s = number(tr["speed_window_s"], "tracker.speed_window_s");
  }

  const auto& mk = need(j, "markov", "");
  const auto& nc = need(mk, "num_classes", "markov.");
  if (!nc.is_number_integer() || nc.get<int>() < 1) {
    fail("markov.num_classes", "must be an integer >= 1");
  }
  m.markov_num_classes = nc.get<int>();
  m.markov_smoothing = number(need(mk, "smoothing", "markov."), "markov.smoothing");
  const int c = m.markov_num_classes;
  const auto& counts = need(mk, "counts", "markov.");
  const std::vector<int> shape{k + 1, k, c, k};
  // Walk the nested (K + 1, K, C, K) array, checking each level's length.
  std::function<void(const json&, size_t, const std::string&)> walk =
      [&](const json& a, size_t level, const std::string& f) {
        if (level == shape.size()) {
          m.markov_counts.push_back(number(a, f));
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
    h.transmat = matrix_of(need(hmms[i], "transmat", f), f + "transmat", s, s);
    h.means = vector_of(need(hmms[i], "means", f), f + "means", s);
    h.vars = vector_of(need(hmms[i], "vars", f), f + "vars", s);
    m.work_time_hmm.emplace_back(std::move(h));
  }
  m.validate();
  return m;
}

void validate_cell_model(const std::string& json_text) { parse_cell_model(json_text); }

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
