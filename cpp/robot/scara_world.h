#pragma once
/// @file The Bullet world of the cell: table, walls and obstacles, movable objects and
/// the 3-link SCARA arm as a fixed-base btMultiBody with revolute joints about z
/// (paper 001 §V.B). Physics runs at the control rate (1 kHz by default).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "robot/params.h"

namespace hrc::robot {

/// What a movable object is (paper 000 §VI.A): a tray of blocks, an empty container,
/// a finished 7- or 13-block product in its container, or anything else.
enum class ObjectKind : int { kBlocks = 0, kContainer = 1, kProduct7 = 2, kProduct13 = 3, kOther = 4 };

/// Name of an object kind ("blocks", "container", "product7", "product13", "other").
const char* object_kind_name(ObjectKind kind);

/// Default half extents [m] and mass [kg] of an object of a kind.
struct ObjectSize {
  Eigen::Vector3d half_extents;  ///< [m]
  double mass;                   ///< [kg]
};
/// The size the cell's objects have.
ObjectSize default_object_size(ObjectKind kind);

/// A movable object as the world sees it now.
struct ObjectInfo {
  int id = -1;                              ///< handle returned by add_box/add_object
  ObjectKind kind = ObjectKind::kOther;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< centre, cell frame [m]
  double yaw = 0.0;                         ///< rotation about z [rad]
  Eigen::Vector3d half_extents = Eigen::Vector3d::Zero();  ///< [m]
  bool held = false;                        ///< attached to the end effector
  bool resting = false;                     ///< asleep in Bullet (not moving)
};

/// The worker's hand and forearm in the Bullet world: driven dynamic bodies (a sphere at
/// the wrist, a capsule from the elbow to the wrist) that touch only the arm, with the
/// hand's contact stiffness (ISO/TS 15066 Annex A: 75 N/mm) so a contact's force is the
/// spring force Bullet's solver finds, not an assumption. Each body has Annex A's
/// effective mass and follows its target pose with a drive of at most `max_push_n`: a
/// real hand is stopped by a rigid arm, it cannot push through it with kilonewtons.
struct HumanBodyParams {
  double hand_radius_m = 0.06;             ///< [m]
  double forearm_radius_m = 0.04;          ///< [m]
  double forearm_length_m = 0.27;          ///< elbow to wrist [m]
  double stiffness_n_per_m = 75000.0;      ///< contact stiffness [N/m]
  double damping_n_s_per_m = 20.0;         ///< contact damping [N s/m]
  double hand_mass_kg = 0.6;               ///< Annex A, hand and fingers [kg]
  double forearm_mass_kg = 2.0;            ///< Annex A, lower arm and wrist [kg]
  /// Largest force the worker's drive applies to hand and forearm together, shared by
  /// mass [N]: Annex A's quasi-static hand limit, the onset of pain, past which a worker
  /// does not press a hand on an edge.
  double max_push_n = 140.0;
  /// Fastest the drive moves the hand [m/s], catching up included: a worker's hand is
  /// no faster than v_h (SafetyParams::human_speed_mps, which the robot passes in).
  double max_speed_mps = 3.2;

  /// Throws ModelError naming the first invalid field.
  void validate() const;
};

/// A box carried rigidly at the tool (e.g. a held truss component), for collision queries.
struct ToolLoad {
  Eigen::Vector3d half_extents{0.01, 0.01, 0.01};      ///< [m]
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();    ///< centre in the tool frame (x along α) [m]
};

/// Owns the Bullet world (btMultiBodyDynamicsWorld with btMultiBodyConstraintSolver and
/// a dbvt broadphase) and everything in it. Non-copyable; parts are destroyed in
/// reverse creation order. Collision filtering is lean: arm links collide only with
/// walls/obstacles, objects with the table, walls and each other; the table never
/// touches the arm (the arm plane is above it).
class ScaraWorld {
 public:
  /// A world with the table top at `table_height` [m] and the arm at rest at joint
  /// angles `q0` [rad] (default: home_joint_angles(arm)). `dt` is the physics step [s].
  /// Throws ModelError for invalid parameters or an arm plane below the table,
  /// InputError for a non-finite q0.
  explicit ScaraWorld(const ScaraParams& arm = ScaraParams{},
                      const std::optional<Eigen::Vector3d>& q0 = std::nullopt, double dt = 1e-3,
                      double table_height = 0.80);
  ~ScaraWorld();
  ScaraWorld(const ScaraWorld&) = delete;
  ScaraWorld& operator=(const ScaraWorld&) = delete;

  /// Adds a static box (wall or obstacle) centred at `center` [m] with `half_extents`
  /// [m], rotated by `yaw` [rad] about z; it collides with the arm and the objects.
  /// Returns its index among the walls.
  int add_wall(const Eigen::Vector3d& center, const Eigen::Vector3d& half_extents,
               double yaw = 0.0);
  /// Number of walls (static boxes) added.
  int num_walls() const;
  /// Adds a movable box of `mass` [kg]; returns its object id.
  int add_box(ObjectKind kind, const Eigen::Vector3d& center, const Eigen::Vector3d& half_extents,
              double mass, double yaw = 0.0);
  /// Adds an object of a kind's default size resting on the table at `xy` [m].
  int add_object(ObjectKind kind, const Eigen::Vector2d& xy, double yaw = 0.0);
  /// Removes an object (released first if held). Throws InputError for an unknown id.
  void remove_object(int id);
  /// All movable objects, by increasing id.
  std::vector<ObjectInfo> objects() const;
  /// One object; throws InputError for an unknown id.
  ObjectInfo object(int id) const;

  /// Joint torques τ [N m] applied (zero-order hold) over the following steps, on top
  /// of the joint damping −b q̇. Throws InputError if not finite.
  void set_joint_torque(const Eigen::Vector3d& tau);
  /// Advances the physics by n steps of dt. Throws InputError for n < 0.
  /// When no contact is possible (nothing held, every object asleep, every wall's box
  /// farther from the arm's box than a safety margin) a step runs only the arm's own
  /// Bullet dynamics — btMultiBody's articulated-body algorithm and position update,
  /// exactly what btMultiBodyDynamicsWorld does for it — and skips collision detection
  /// and the constraint solver, which would find nothing.
  void step(int n = 1);
  /// Enables or disables the contact-free fast path of step (on by default).
  void set_fast_path(bool enabled) { fast_path_ = enabled; }
  bool fast_path() const { return fast_path_; }
  /// Physics steps that took the contact-free fast path.
  int64_t fast_step_count() const { return fast_steps_; }
  /// Advances the clock by n steps without stepping the physics; the worker's hand and
  /// forearm are placed where move_human put them. Only exact when the world is at rest
  /// (see at_rest); the controller uses it while the arm idles.
  void advance_idle(int n);
  /// True when every joint rate is below `qd_tol` [rad/s], the end effector touches
  /// nothing, nothing is held, every object is asleep and the worker's hand and forearm
  /// cannot reach the arm within a step (human_clear).
  bool at_rest(double qd_tol) const;
  /// True when the worker's hand and forearm (where they are and where they are put) are
  /// outside the arm's box grown by a step's motion and 2 cm, or there is no worker.
  bool human_clear() const;

  /// Sets the joint state (q [rad], q̇ [rad/s]) and updates the link transforms.
  void set_joint_state(const Eigen::Vector3d& q, const Eigen::Vector3d& qd);
  /// Joint angles [rad].
  Eigen::Vector3d q() const;
  /// Joint rates [rad/s].
  Eigen::Vector3d qd() const;
  /// Tool pose (x [m], y [m], α [rad]) by forward kinematics of q.
  Eigen::Vector3d y() const;
  /// The commanded joint torques being applied [N m].
  const Eigen::Vector3d& tau() const { return tau_; }
  /// Contact wrench of the environment on the end effector (fx [N], fy [N], nz [N m],
  /// moment about the tool point) over the last physics step: the sum over the end
  /// effector's contact points of (normal + friction impulses) / dt.
  Eigen::Vector3d wrench() const;
  /// Number of contact points on the end effector after the last step.
  int end_effector_contacts() const;
  /// Link i's frame (centre of mass, orientation) from Bullet [m].
  Eigen::Isometry3d link_transform(int i) const;
  /// The tool point from Bullet's link-3 transform [m] (for checks against kinematics).
  Eigen::Vector3d tool_point_bullet() const;

  /// Attaches object `id` to the end effector with a btMultiBodyFixedConstraint at the
  /// current relative pose. Throws InputError if already holding, the id is unknown, or
  /// the object's centre is more than `max_offset` [m] from the tool point in xy.
  void grasp(int id, double max_offset = 0.02);
  /// Raises the held object by dz [m] relative to its pose at grasp (the gripper's
  /// vertical stroke); throws InputError if nothing is held or dz is not finite.
  void set_grasp_lift(double dz);
  /// Detaches the held object; it falls onto what is under it. No-op if not holding.
  void release();
  /// Id of the held object, or −1.
  int held_object() const;

  /// Adds the worker's hand and forearm (once; throws InputError if already added) parked
  /// out of reach until move_human places them.
  void add_human(const HumanBodyParams& params = HumanBodyParams{});
  /// Sets the target of the hand (`wrist`) and the forearm (elbow → wrist) [m] for the
  /// next physics step; their drives (at most HumanBodyParams::max_push_n) move them
  /// there unless the arm is in the way. `teleport` places them at rest. Throws InputError before add_human or for a
  /// non-finite point.
  void move_human(const Eigen::Vector3d& elbow, const Eigen::Vector3d& wrist,
                  bool teleport = false);
  /// True once add_human was called.
  bool has_human() const;
  /// Where the Bullet hand is [m]: move_human's wrist, unless the arm holds it back.
  Eigen::Vector3d hand_position() const;
  /// Normal force between the arm and the hand/forearm over the last physics step: the
  /// sum of the contact points' normal impulses / dt [N] (0 after a contact-free step).
  double human_contact_force() const { return human_force_; }
  /// Indices of the walls that the arm's link boxes posed at joint angles `q` [rad], and
  /// `load` carried at the tool, touch when every box is grown by `margin` [m] (negative
  /// shrinks them, to ignore grazing contact): Bullet contact tests of each box against
  /// the walls. The joint state is left as it was. Throws InputError for a non-finite q
  /// or margin, or a margin that shrinks a box to nothing.
  std::vector<int> walls_touched(const Eigen::Vector3d& q, double margin = 0.0,
                                 const std::optional<ToolLoad>& load = std::nullopt) const;

  /// Physics step [s].
  double dt() const { return dt_; }
  /// Simulated time [s] since construction.
  double time_s() const { return static_cast<double>(steps_) * dt_; }
  /// Simulated time [us].
  int64_t utime() const;
  /// Steps taken, physics or idle.
  int64_t step_count() const { return steps_; }
  /// Counts changes made from outside the physics (objects, walls, joint state,
  /// grasp); the controller's idle skip re-checks rest when it changes.
  int64_t revision() const { return revision_; }
  /// Steps that ran the physics.
  int64_t physics_step_count() const { return physics_steps_; }
  /// The arm's parameters.
  const ScaraParams& params() const { return arm_; }
  /// Height of the table top [m].
  double table_height() const { return table_height_; }

 private:
  struct Impl;
  ScaraParams arm_;
  double dt_;
  double table_height_;
  Eigen::Vector3d tau_ = Eigen::Vector3d::Zero();
  int64_t steps_ = 0;
  int64_t physics_steps_ = 0;
  int64_t revision_ = 0;
  int64_t fast_steps_ = 0;
  bool fast_path_ = true;
  double human_force_ = 0.0;
  bool contact_free() const;
  /// The arm's bounding box [m] grown by a step's motion and a 2 cm margin.
  std::pair<Eigen::Vector3d, Eigen::Vector3d> arm_box() const;
  void sync_colliders() const;
  std::unique_ptr<Impl> impl_;
};

}  // namespace hrc::robot
