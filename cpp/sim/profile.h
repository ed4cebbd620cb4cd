#pragma once
/// @file Worker profiles for the simulated study of paper 000 §VI: how fast, how
/// reproducibly and how carefully a simulated worker does the assembly task, including
/// the habits behind the three failure causes of §VI.B.

#include <map>
#include <string>
#include <utility>
#include <vector>

#include "common/cell.h"

namespace hrc::sim {

/// A lognormal distribution given by its median and the standard deviation of its log.
struct Lognormal {
  double median = 1.0;  ///< median of the variable (its unit is the field's) [s] or [-]
  double spread = 0.2;  ///< standard deviation of ln(x) [-]; 0 gives the median always

  /// Throws ModelError naming `name` if median <= 0 or spread < 0 or either is not finite.
  void validate(const std::string& name) const;
};

/// How one simulated worker behaves. Plain parameters; validate() checks them.
/// Dwell (work) times follow paper 000 §VI.A: collecting at WS1, assembling at WS2 (13
/// blocks take longer than 7), placing products at WS3 / WS4.
struct WorkerProfile {
  std::string name = "custom";  ///< profile name (for reports)

  // --- motion ---
  double hand_speed = 0.7;      ///< mean wrist speed of a reach [m/s]
  double reach_time_min = 0.5;  ///< shortest reach duration [s]
  double reach_jitter = 0.15;   ///< spread of ln(reach duration) [-]
  double lift_height = 0.08;    ///< peak height of a reach above the straight line [m]
  double tremor = 0.004;        ///< sd of the wrist's small motion while dwelling [m]

  // --- dwell (work) times, paper 000 §VI.A ---
  Lognormal dwell_ws1{4.0, 0.25};        ///< collect blocks and a container at WS1 [s]
  Lognormal dwell_ws2_small{25.0, 0.2};  ///< assemble 7 blocks at WS2 [s]
  Lognormal dwell_ws2_large{42.0, 0.2};  ///< assemble 13 blocks at WS2 [s]
  Lognormal dwell_place{2.0, 0.25};      ///< put a product down at WS3 / WS4 [s]

  // --- observation ---
  double wrist_noise = 0.01;    ///< sd of camera noise on every joint [m]
  double dropout_rate = 0.0;    ///< probability a frame loses the skeleton (NaN) [-]

  // --- reproducibility (cause 1, paper 000 §VI.B) ---
  double station_offset = 0.02;  ///< sd of the per-task offset of each work position [m]
  double visit_scatter = 0.015;  ///< sd of the per-visit scatter of a work position [m]
  int demo_tasks = 8;            ///< tasks of the demonstration phase (§VI.B step (1))
  double drift_per_task = 0.0;   ///< systematic offset added per task after the demos [m]
  double drift_max = 0.0;        ///< cap of that systematic offset [m]
  double scatter_after_demo = 1.0;  ///< factor on visit_scatter after the demos [-]

  // --- human error (cause 3, paper 000 §III.C, §VI.B) ---
  double error_rate = 0.05;  ///< probability that a visit is redone [-]
  /// Length of the aborted visit as a fraction of that station's median dwell [-].
  /// Well below 1 the error is shorter than a work-time threshold; near 1 (cause 3) it
  /// is longer than the threshold and looks like real work.
  Lognormal error_dwell_fraction{0.15, 0.3};
  double error_leave_distance = 0.15;  ///< how far the wrist leaves before returning [m]

  // --- false access between close SKTs (cause 2, paper 000 §VI.B) ---
  double pass_over_prob = 0.0;  ///< probability a reach passes over the station nearest its path
  double pass_over_radius = 0.20;  ///< a station this close to the path may be passed over [m]
  Lognormal pass_over_linger{0.6, 0.3};  ///< pause above the passed station [s]
  double neighbour_rest_prob = 0.0;  ///< probability a WS2 dwell includes a rest at the nearest station
  Lognormal neighbour_rest{2.0, 0.3};  ///< length of that rest [s]

  // --- feedback (paper 000 §V.B, §VI.A) ---
  double notice_prob = 0.85;      ///< probability a wrong robot action is noticed [-]
  Lognormal notice_delay{2.5, 0.3};  ///< from the robot's decision to the typed number [s]
  /// A robot that waits while the worker waits for it is judged after this long [s].
  double wait_patience_s = 3.0;
  /// A robot that waits while a task is needed but the worker is busy elsewhere is judged
  /// after this long: a worker notices an idle robot late when it does not hold them up [s].
  double idle_patience_s = 30.0;
  double mistype_prob = 0.1;      ///< probability the typed number is a wrong task [-]
  double revise_prob = 0.5;       ///< probability a mistyped number is corrected later [-]
  Lognormal revise_delay{30.0, 0.4};  ///< from the mistyped number to its correction [s]
  double answer_prob = 0.9;       ///< probability the worker answers a robot that asks [-]

  /// Throws ModelError naming the field and the allowed range for any bad value.
  void validate() const;
  /// One line per field, `key = value`, in the keys parse_profile() accepts.
  std::string to_string() const;

  /// Every numeric field by its key (`hand_speed`, `dwell_ws1.median`, ...).
  std::map<std::string, double> to_map() const;
};

/// The profiles shipped with hrc, by name: `skilled`, `average`, `slow`, `small_skt`
/// (cause 1), `close_skts` (cause 2), `late_error` (cause 3), `careless`.
const std::map<std::string, WorkerProfile>& profiles();

/// The shipped profile `name`; throws InputError listing the names if there is none.
WorkerProfile profile(const std::string& name);

/// A profile from key/value pairs (a TOML table): key `base` names the shipped profile to
/// start from (default `average`), `name` renames it, every other key is a numeric field
/// as to_string() prints it. Throws InputError naming an unknown key or an unparsable
/// value, and ModelError (from validate()) naming a field out of range.
WorkerProfile parse_profile(const std::map<std::string, std::string>& kv);

}  // namespace hrc::sim
