#include "space/replan.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>

#include "common/error.h"
#include "robot/controller.h"
#include "robot/kinematics.h"

namespace hrc::space {

namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr double kGraze = 0.001;  ///< contact shallower than this is not a collision [m]
constexpr double kWallHalfHeight = 0.05;  ///< static bodies span the arm plane ±5 cm [m]
constexpr double kNotchDepth = 0.04;  ///< depth of the notch's side walls [m]

/// The component: a 0.10 m bar, 0.02 m wide, from the tool point along the hand.
robot::ToolLoad component_bar() {
  return {Eigen::Vector3d(0.05, 0.01, 0.02), Eigen::Vector3d(0.05, 0.0, 0.0)};
}

/// A node's notch for a component inserted at hand pose `node`: a bottom across the
/// component's tip and two side walls leaving `clearance` [m] each side (corners
/// "planed off to insert the component easily", paper 001 §III).
void add_notch(ReplanScene* scene, const Eigen::Vector3d& node, double clearance) {
  const Eigen::Vector2d u(std::cos(node.z()), std::sin(node.z()));
  const Eigen::Vector2d n(-u.y(), u.x());
  const double reach = scene->component.offset.x() + scene->component.half_extents.x();
  const double half_gap = scene->component.half_extents.y() + clearance;
  const Eigen::Vector2d tip = node.head<2>() + reach * u;
  scene->boxes.push_back({tip + 0.015 * u, Eigen::Vector2d(0.015, half_gap + 0.03), node.z(),
                          "notch_bottom"});
  for (const double side : {-1.0, 1.0}) {
    scene->boxes.push_back({tip - 0.5 * kNotchDepth * u + side * (half_gap + 0.015) * n,
                            Eigen::Vector2d(0.5 * kNotchDepth, 0.015), node.z(), "notch_side"});
  }
}

struct SceneWorld {
  robot::ScaraWorld world;
  int bottom = -1;
  SceneWorld(const ReplanScene& scene, const robot::ScaraParams& arm) : world(arm) {
    for (const SceneBox& b : scene.boxes) {
      const int i = world.add_wall(
          Eigen::Vector3d(b.center.x(), b.center.y(), arm.base_position.z()),
          Eigen::Vector3d(b.half_extents.x(), b.half_extents.y(), kWallHalfHeight), b.yaw);
      if (b.role == "notch_bottom") bottom = i;
    }
  }
};

bool contains(const std::vector<int>& v, int x) {
  return std::find(v.begin(), v.end(), x) != v.end();
}

/// The component's tip lies between the notch's side walls (where the latch catches it).
bool tip_in_notch(const SceneWorld& sw, const ReplanScene& scene, const Eigen::Vector3d& q) {
  const Eigen::Vector3d hand = robot::forward_kinematics(sw.world.params(), q);
  const double reach = scene.component.offset.x() + scene.component.half_extents.x();
  const Eigen::Vector2d tip = hand.head<2>() + reach * Eigen::Vector2d(std::cos(hand.z()),
                                                                       std::sin(hand.z()));
  const double a = scene.true_node.z();
  const Eigen::Vector2d u(std::cos(a), std::sin(a)), n(-u.y(), u.x());
  const Eigen::Vector2d rel = tip - (scene.true_node.head<2>() + reach * u);
  return std::abs(rel.dot(n)) <= scene.notch_clearance && rel.dot(u) >= -kNotchDepth;
}


/// (blocked, goal) of joint angles q, by Bullet contact tests (see replan.h).
std::pair<bool, bool> classify(const SceneWorld& sw, const ReplanScene& scene,
                               const Eigen::Vector3d& q) {
  const std::vector<int> links = sw.world.walls_touched(q, -kGraze);
  const std::vector<int> all = sw.world.walls_touched(q, -kGraze, scene.component);
  for (const int w : all) {
    if (w != sw.bottom) return {true, false};
  }
  if (contains(links, sw.bottom)) return {true, false};
  // Under force control the hand stops where the component meets the bottom: a pose up to
  // one lattice step past the first contact is that contact; deeper is a collision.
  robot::ToolLoad back = scene.component;
  back.offset.x() -= scene.spacing.head<2>().minCoeff() - 2.0 * kGraze;
  if (contains(sw.world.walls_touched(q, -kGraze, back), sw.bottom)) return {true, false};
  const bool touching = contains(sw.world.walls_touched(q, kGraze, scene.component), sw.bottom);
  return {false, touching && tip_in_notch(sw, scene, q)};
}

}  // namespace


Eigen::Vector3d ReplanScene::pose(const std::array<int, 3>& cell) const {
  Eigen::Vector3d p = center;
  for (int k = 0; k < 3; ++k) p(k) += spacing(k) * (cell[k] - (shape[k] - 1) / 2);
  return p;
}

std::string ReplanScene::to_string() const {
  std::ostringstream os;
  os << "ReplanScene(case " << case_number << ", " << shape[0] << "x" << shape[1] << "x"
     << shape[2] << " states, spacing " << spacing(0) << " m / " << spacing(2) / kDeg
     << " deg, " << boxes.size() << " bodies)";
  return os.str();
}

ReplanScene make_scene(int case_number, uint64_t seed, double measurement_error_m) {
  if (!(measurement_error_m >= 0.0) || !std::isfinite(measurement_error_m)) {
    throw InputError("measurement error [m] must be finite and >= 0");
  }
  ReplanScene s;
  s.case_number = case_number;
  s.component = component_bar();
  if (case_number == 1) {
    // paper 001 §IV.B case 1: 9³ states, 0.02 m and 2.0° per cell; vision's error.
    s.shape = {9, 9, 9};
    s.spacing = Eigen::Vector3d(0.02, 0.02, 2.0 * kDeg);
    s.true_node = Eigen::Vector3d(0.0, 1.05, 90.0 * kDeg);
    std::mt19937_64 rng(seed);
    // Planar error with Rayleigh-distributed magnitude of the given mean.
    std::normal_distribution<double> e(0.0, measurement_error_m / std::sqrt(M_PI / 2.0));
    s.measured_node = s.true_node;
    s.measured_node.x() += e(rng);
    s.measured_node.y() += e(rng);
    s.center = s.measured_node;
    add_notch(&s, s.true_node, s.notch_clearance);
    s.start_cell = {1, 0, 7};
  } else if (case_number == 2 || case_number == 3) {
    // paper 001 §IV.B cases 2–3: 15³ states, 0.05 m and 10° per cell.
    s.shape = {15, 15, 15};
    s.spacing = Eigen::Vector3d(0.05, 0.05, 10.0 * kDeg);
    s.center = Eigen::Vector3d(0.0, 1.0, 90.0 * kDeg);
    s.true_node = s.measured_node = Eigen::Vector3d(0.15, 1.20, 90.0 * kDeg);
    add_notch(&s, s.true_node, s.notch_clearance);
    s.start_cell = {3, 2, 4};
    if (case_number == 2) {
      // The diagonal element attached in step 3 lies across the planned approach.
      s.boxes.push_back({Eigen::Vector2d(-0.06, 1.02), Eigen::Vector2d(0.16, 0.012),
                         -35.0 * kDeg, "diagonal"});
    } else {
      // Unexpected obstacles interfering with the arm's motion.
      s.boxes.push_back({Eigen::Vector2d(-0.05, 1.12), Eigen::Vector2d(0.04, 0.04), 0.0,
                         "obstacle"});
      s.boxes.push_back({Eigen::Vector2d(0.40, 1.05), Eigen::Vector2d(0.05, 0.03),
                         20.0 * kDeg, "obstacle"});
      s.boxes.push_back({Eigen::Vector2d(0.05, 0.90), Eigen::Vector2d(0.10, 0.02),
                         0.0, "obstacle"});
    }
  } else {
    throw InputError("re-planning case " + std::to_string(case_number) +
                     " does not exist: use 1, 2 or 3 (paper 001 §IV.B)");
  }
  return s;
}

ReplanTable build_table(const ReplanScene& scene, const robot::ScaraParams& arm) {
  const SceneWorld sw(scene, arm);
  ReplanTable t = build_lattice_table(
      scene.shape, [&](const std::array<int, 3>& cell) { return scene.pose(cell); }, arm,
      [&](const Eigen::Vector3d& q, const Eigen::Vector3d&) { return classify(sw, scene, q); });
  if (std::find(t.goal.begin(), t.goal.end(), true) == t.goal.end()) {
    throw ModelError("no lattice state puts the component in the notch: " +
                     scene.to_string() + "; move the lattice or widen the notch");
  }
  return t;
}

ReplanResult run_replan(const ReplanScene& scene, const learning::QLearningParams& q_params,
                        const learning::EpisodeRunnerParams& runner, uint64_t seed,
                        const learning::ProgressCallback& progress,
                        const robot::ScaraParams& arm) {
  ReplanResult r;
  r.scene = scene;
  r.table = build_table(scene, arm);
  learning::LatticeEnvironment env(scene.shape, r.table.blocked, r.table.goal,
                                   scene.goal_reward, r.table.blocked_moves);
  learning::QLearning learner(env.num_states(), env.num_actions(), q_params, seed);
  r.run = learning::run_q_learning(env, learner, runner, seed ^ 0x9e3779b97f4a7c15ULL,
                                   progress);
  r.q = learner.q_table().values();
  // The failed pose, or the start state nearest to it if the goal cannot be reached
  // from there.
  int start = env.start_states().front(), best = std::numeric_limits<int>::max();
  for (const int s : env.start_states()) {
    const std::array<int, 3> c = env.cell(s);
    int d = 0;
    for (int k = 0; k < 3; ++k) d += std::abs(c[k] - scene.start_cell[k]);
    if (d < best) {
      best = d;
      start = s;
    }
  }
  r.path = learning::greedy_path(env, learner.q_table(), start, env.num_states());
  return r;
}

Execution execute_path(const ReplanScene& scene, const ReplanTable& table,
                       const std::vector<int>& path, const robot::ScaraParams& arm,
                       double seconds_per_step, double sample_period_s) {
  if (path.empty()) throw InputError("execute_path needs a path of at least one state");
  for (const int s : path) {
    if (s < 0 || s >= static_cast<int>(table.pose.size()) || table.unreachable[s]) {
      throw InputError("path state " + std::to_string(s) + " is not a reachable lattice state");
    }
  }
  SceneWorld sw(scene, arm);
  robot::ScaraWorld& world = sw.world;
  world.set_joint_state(table.joints[path.front()], Eigen::Vector3d::Zero());
  robot::TaskSpaceController ctl(arm, robot::ControllerParams{});
  ctl.set_reference(table.pose[path.front()]);
  const int every = std::max(1, static_cast<int>(std::lround(sample_period_s / world.dt())));
  Execution ex;
  auto sample = [&](int waypoint) {
    if (world.step_count() % every != 0) return;
    ex.samples.push_back({world.utime(), world.q(), world.qd(), ctl.tau(), world.y(),
                          ctl.y_ref(), world.wrench(), waypoint});
  };
  for (size_t k = 1; k < path.size(); ++k) {
    ctl.move_to(table.pose[path[k]], seconds_per_step, robot::PathShape::kLinear);
    while (ctl.motion_active()) {
      ctl.step(world);
      sample(static_cast<int>(k));
    }
  }
  const int settle = static_cast<int>(0.5 / world.dt());
  for (int i = 0; i < settle; ++i) {
    ctl.step(world);
    sample(static_cast<int>(path.size()) - 1);
  }
  ex.final_pose_error = (world.y() - table.pose[path.back()]).head<2>().norm();
  ex.in_notch = classify(sw, scene, world.q()).second;
  return ex;
}

PaperRow paper_table1(int case_number) {
  switch (case_number) {
    case 1: return {729, 33666, 1041, 3.0};
    case 2: return {3375, 238092, 854, 15.0};
    case 3: return {3375, 154043, 886, 25.0};
    default: break;
  }
  throw InputError("paper 001 Table 1 has cases 1, 2 and 3, not " + std::to_string(case_number));
}

}  // namespace hrc::space
