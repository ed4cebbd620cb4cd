#pragma once
/// @file Reading the cell-model bundle (docs/cell_model.md) in C++: the SKTs, tracker
/// thresholds, work-time classes and HMMs, and the conditional Markov counts the online
/// components are built from (paper 000 §III.B-C).

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "common/cell.h"
#include "skt/access_tracker.h"

namespace hrc::model {

/// The newest cell_model.json schema this reader understands.
inline constexpr int kSchemaVersion = 1;

// Plausibility bounds of a cell in a room: a bundle outside them is damaged or not in
// metres and seconds, whatever its types say. The one validator of the bundle (Python's
// reader calls it through hrc_cpp._core.model.validate_cell_model).
inline constexpr double kMinSktSdM = 1e-3;        ///< smallest SKT standard deviation [m]
inline constexpr double kMaxSktSdM = 2.0;         ///< largest SKT standard deviation [m]
inline constexpr double kMaxSktCentreM = 10.0;    ///< largest |SKT mean| [m]
inline constexpr double kMaxAccessRadius = 10.0;  ///< Mahalanobis; 99.99 % of a 3D Gaussian is 4.4
inline constexpr double kMaxHysteresis = 1.0;     ///< exit radius at most twice the access one
inline constexpr double kMaxTrackerS = 3600.0;    ///< tracker times are below an hour [s]
inline constexpr double kMaxWorkTimeS = 86400.0;  ///< a work-time class edge is below a day [s]
inline constexpr double kProbabilityTolerance = 1e-6;  ///< |sum of a distribution - 1|

/// One Spatial-Knowledge-Tag: a 3D Gaussian ellipsoid (paper 000 §III.B).
struct SktModel {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();            ///< cell frame [m]
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();  ///< [m^2]
  double access_radius = 0.0;          ///< Mahalanobis access radius [-]
  std::optional<hrc::Station> station;  ///< station it sits at; none for real data
  double weight = 0.0;                  ///< mixture weight [-]
};

/// A Gaussian HMM of log work time at one SKT (hmmlearn GaussianHMM, diag, 1 feature).
struct WorkTimeHmm {
  Eigen::VectorXd startprob;  ///< (S) [-]
  Eigen::MatrixXd transmat;   ///< (S, S), rows sum to 1 [-]
  Eigen::VectorXd means;      ///< (S) [log s]
  Eigen::VectorXd vars;       ///< (S) [log s ^2]
};

/// The contents of cell_model.json.
struct CellModel {
  int schema_version = kSchemaVersion;
  std::string hrc_version;
  std::vector<SktModel> skts;
  skt::TrackerParams tracker;  ///< the "tracker" section
  /// work_time.edges[k]: ascending class edges of SKT k [s]; the first is the
  /// human-error threshold (paper 000 §III.C).
  std::vector<std::vector<double>> work_time_edges;
  std::vector<std::optional<WorkTimeHmm>> work_time_hmm;  ///< per SKT, none if unfitted
  int markov_num_classes = 0;     ///< C
  double markov_smoothing = 1.0;  ///< additive smoothing of the counts [-]
  /// markov.counts flattened row-major, shape (K + 1, K, C, K).
  std::vector<double> markov_counts;

  /// Number of SKTs, K.
  int num_skts() const { return static_cast<int>(skts.size()); }
  /// markov.counts[prev][cur][cls][next]; prev == K means none.
  double count(int prev, int cur, int cls, int next) const;
  /// Checks shapes and ranges; throws ModelError naming the field.
  void validate() const;
  /// One line: K, C, version.
  std::string to_string() const;
};

/// Reads DIR/cell_model.json. Throws ModelError naming the missing, mistyped, misshapen
/// or out-of-range field, or a schema_version newer than kSchemaVersion; and
/// InputError if the file cannot be read.
CellModel load_cell_model(const std::string& dir);

/// Parses the text of a cell_model.json (same checks as load_cell_model).
CellModel parse_cell_model(const std::string& json_text);

/// Checks the text of a cell_model.json without keeping the model; throws as
/// parse_cell_model does.
void validate_cell_model(const std::string& json_text);

}  // namespace hrc::model
