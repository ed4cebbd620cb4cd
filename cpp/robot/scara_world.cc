#include "robot/scara_world.h"

#include <btBulletDynamicsCommon.h>

#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyFixedConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>
#include <array>
#include <cmath>
#include <map>
#include <sstream>

#include "common/checks.h"
#include "common/error.h"
#include "robot/kinematics.h"

namespace hrc::robot {
namespace {

// Collision groups: arm links touch only walls; objects touch table, walls, objects.
constexpr int kGroupArm = 1 << 6;
constexpr int kGroupTable = 1 << 7;
constexpr int kGroupObject = 1 << 8;
constexpr int kGroupWall = 1 << 9;
constexpr int kGroupHuman = 1 << 10;
constexpr int kMaskArm = kGroupWall | kGroupHuman;
constexpr int kMaskHuman = kGroupArm;
constexpr int kMaskTable = kGroupObject;
constexpr int kMaskObject = kGroupTable | kGroupObject | kGroupWall;
constexpr int kMaskWall = kGroupArm | kGroupObject;

btVector3 bt(const Eigen::Vector3d& v) { return btVector3(v.x(), v.y(), v.z()); }
Eigen::Vector3d eig(const btVector3& v) { return Eigen::Vector3d(v.x(), v.y(), v.z()); }


void require_box(const Eigen::Vector3d& center, const Eigen::Vector3d& half_extents,
                 double yaw, const char* what) {
  require_finite(center, std::string(what) + " centre [m]");
  require_finite(half_extents, std::string(what) + " half extents [m]");
  if ((half_extents.array() <= 0.0).any()) {
    std::ostringstream os;
    os << what << " half extents (" << half_extents.transpose() << ") must all be > 0 m";
    throw InputError(os.str());
  }
  if (!std::isfinite(yaw)) throw InputError(std::string(what) + " yaw is not finite [rad]");
}

}  // namespace

const char* object_kind_name(ObjectKind kind) {
  switch (kind) {
    case ObjectKind::kBlocks: return "blocks";
    case ObjectKind::kContainer: return "container";
    case ObjectKind::kProduct7: return "product7";
    case ObjectKind::kProduct13: return "product13";
    case ObjectKind::kOther: break;
  }
  return "other";
}

ObjectSize default_object_size(ObjectKind kind) {
  switch (kind) {
    case ObjectKind::kBlocks: return {{0.05, 0.04, 0.02}, 0.40};
    case ObjectKind::kContainer: return {{0.05, 0.05, 0.025}, 0.20};
    case ObjectKind::kProduct7: return {{0.04, 0.04, 0.03}, 0.30};
    case ObjectKind::kProduct13: return {{0.045, 0.045, 0.035}, 0.45};
    case ObjectKind::kOther: break;
  }
  return {{0.03, 0.03, 0.03}, 0.20};
}

struct ScaraWorld::Impl {
  // Declaration order is creation order; members are destroyed in reverse.
  std::unique_ptr<btDefaultCollisionConfiguration> config;
  std::unique_ptr<btCollisionDispatcher> dispatcher;
  std::unique_ptr<btDbvtBroadphase> broadphase;
  std::unique_ptr<btMultiBodyConstraintSolver> solver;
  std::unique_ptr<btMultiBodyDynamicsWorld> world;
  std::vector<std::unique_ptr<btCollisionShape>> shapes;
  std::unique_ptr<btRigidBody> table;
  std::unique_ptr<btMultiBody> arm;
  std::vector<std::unique_ptr<btMultiBodyLinkCollider>> link_colliders;
  std::vector<std::unique_ptr<btRigidBody>> walls;
  // The worker's hand (0) and forearm (1): dynamic bodies driven toward move_human's poses.
  std::array<std::unique_ptr<btDefaultMotionState>, 2> human_motion;
  std::array<std::unique_ptr<btRigidBody>, 2> human;
  std::array<std::pair<btVector3, btVector3>, 2> human_aabbs;  // of the target and the body
  std::array<btTransform, 2> human_target, human_last_target;
  std::array<double, 2> human_dv_max{0.0, 0.0}, human_dw_max{0.0, 0.0};  // per step
  double human_v_max = 0.0;  // [m/s]
  // arm_box() of the arm's state after physics step `box_step` at revision `box_revision`:
  // asked several times a control period, and q, q̇ change only with those two.
  int64_t box_step = -1, box_revision = -1;
  std::pair<Eigen::Vector3d, Eigen::Vector3d> box;

  // Drives each human body toward its target within its force cap: the target's own
  // velocity plus the speed from which the body can still stop on the target, each
  // step's change clamped to F dt / m and τ dt / I (time-optimal pursuit; a deadbeat
  // command overshot by v² / 2a after a large error).
  void drive_human(double dt) {
    const auto pursue = [dt](const btVector3& err, const btVector3& target_v, const btVector3& v,
                             double dv_max, double v_max) {
      const double d = err.length();
      const double to_go = std::min(d / dt, std::sqrt(2.0 * (dv_max / dt) * d));
      btVector3 v_cmd = target_v + (d > 0.0 ? err * (to_go / d) : btVector3(0, 0, 0));
      if (v_cmd.length() > v_max) v_cmd *= v_max / v_cmd.length();
      btVector3 dv = v_cmd - v;
      if (dv.length() > dv_max) dv *= dv_max / dv.length();
      return v + dv;
    };
    const auto rotation = [](const btQuaternion& to, const btQuaternion& from) {
      const btQuaternion q = to * from.inverse();
      btScalar angle = q.getAngle();
      if (angle > SIMD_PI) angle -= SIMD_2_PI;
      return q.getW() > 1.0 - 1e-12 ? btVector3(0, 0, 0) : q.getAxis() * angle;
    };
    for (int h = 0; h < 2; ++h) {
      btRigidBody& b = *human[h];
      const btTransform& now = b.getWorldTransform();
      const btTransform &target = human_target[h], &last = human_last_target[h];
      b.setLinearVelocity(pursue(target.getOrigin() - now.getOrigin(),
                                 (target.getOrigin() - last.getOrigin()) / dt,
                                 b.getLinearVelocity(), human_dv_max[h], human_v_max));
      b.setAngularVelocity(pursue(rotation(target.getRotation(), now.getRotation()),
                                  rotation(target.getRotation(), last.getRotation()) / dt,
                                  b.getAngularVelocity(), human_dw_max[h], BT_LARGE_FLOAT));
    }
  }
  // Places each human body at its target moving as the targets do (no contact possible).
  void place_human(double dt) {
    for (int h = 0; h < 2; ++h) {
      human[h]->setWorldTransform(human_target[h]);
      human_motion[h]->setWorldTransform(human_target[h]);
      human[h]->setLinearVelocity(
          (human_target[h].getOrigin() - human_last_target[h].getOrigin()) / dt);
      human[h]->setAngularVelocity(btVector3(0, 0, 0));
    }
  }
  struct Object {
    ObjectKind kind;
    Eigen::Vector3d half_extents;
    std::unique_ptr<btDefaultMotionState> motion;
    std::unique_ptr<btRigidBody> body;
    double still_s = 0.0;  // time spent below the sleep speeds [s]
  };
  std::map<int, Object> objects;
  std::unique_ptr<btMultiBodyFixedConstraint> grasp;
  int held = -1;
  btVector3 grasp_pivot{0, 0, 0};
  int next_id = 0;
  btAlignedObjectArray<btQuaternion> scratch_q;
  btAlignedObjectArray<btVector3> scratch_m;
  btAlignedObjectArray<btScalar> aba_r;
  btAlignedObjectArray<btVector3> aba_v;
  btAlignedObjectArray<btMatrix3x3> aba_m;
  std::vector<std::pair<btVector3, btVector3>> wall_aabbs;  // (min, max) [m]
  bool colliders_stale = false;  // link colliders lag the joint state after fast steps
  bool last_step_fast = false;
  bool arm_touching = false;     // a manifold on an arm link had contacts after the last full step
  int64_t asleep_revision = -1;  // revision at which every object was seen asleep

  ~Impl() {
    if (grasp) world->removeMultiBodyConstraint(grasp.get());
    grasp.reset();
    for (auto& [id, o] : objects) world->removeRigidBody(o.body.get());
    objects.clear();
    for (auto& w : walls) world->removeRigidBody(w.get());
    walls.clear();
    for (auto& h : human) {
      if (h) world->removeRigidBody(h.get());
      h.reset();
    }
    for (auto& c : link_colliders) world->removeCollisionObject(c.get());
    link_colliders.clear();
    if (arm) world->removeMultiBody(arm.get());
    arm.reset();
    if (table) world->removeRigidBody(table.get());
    table.reset();
    shapes.clear();
    world.reset();
    solver.reset();
    broadphase.reset();
    dispatcher.reset();
    config.reset();
  }

  btCollisionShape* box_shape(const Eigen::Vector3d& half_extents) {
    auto shape = std::make_unique<btBoxShape>(bt(half_extents));
    shape->setMargin(0.001);
    shapes.push_back(std::move(shape));
    return shapes.back().get();
  }

  Object& find(int id) {
    auto it = objects.find(id);
    if (it == objects.end()) {
      throw InputError("no object with id " + std::to_string(id) +
                       " in the world: use an id returned by add_box/add_object");
    }
    return it->second;
  }
};

ScaraWorld::ScaraWorld(const ScaraParams& arm, const std::optional<Eigen::Vector3d>& q0,
                       double dt, double table_height)
    : arm_(arm), dt_(dt), table_height_(table_height), impl_(std::make_unique<Impl>()) {
  arm_.validate();
  if (!std::isfinite(dt) || dt <= 0.0 || dt > 0.01) {
    throw ModelError("physics step dt " + std::to_string(dt) +
                     " s must be in (0, 0.01] s; the controller runs at 1 kHz (dt = 0.001)");
  }
  if (!std::isfinite(table_height) ||
      arm_.base_position.z() - 0.5 * arm_.link_height <= table_height) {
    throw ModelError("the arm plane (base_position.z = " + std::to_string(arm_.base_position.z()) +
                     " m) must lie above the table top (" + std::to_string(table_height) +
                     " m) by more than half the link height");
  }
  const Eigen::Vector3d q_init = q0 ? *q0 : home_joint_angles(arm_);
  require_finite(q_init, "initial joint angles q0 [rad]");

  Impl& w = *impl_;
  w.config = std::make_unique<btDefaultCollisionConfiguration>();
  w.dispatcher = std::make_unique<btCollisionDispatcher>(w.config.get());
  w.broadphase = std::make_unique<btDbvtBroadphase>();
  w.solver = std::make_unique<btMultiBodyConstraintSolver>();
  w.world = std::make_unique<btMultiBodyDynamicsWorld>(w.dispatcher.get(), w.broadphase.get(),
                                                       w.solver.get(), w.config.get());
  w.world->setGravity(btVector3(0, 0, -9.81));

  // Table: a static slab whose top face is at table_height.
  {
    const Eigen::Vector3d half(2.0, 2.0, 0.05);
    btTransform tr;
    tr.setIdentity();
    tr.setOrigin(btVector3(0, 0, table_height - half.z()));
    btRigidBody::btRigidBodyConstructionInfo info(0.0, nullptr, w.box_shape(half));
    info.m_startWorldTransform = tr;
    info.m_friction = 0.6;
    w.table = std::make_unique<btRigidBody>(info);
    w.world->addRigidBody(w.table.get(), kGroupTable, kMaskTable);
  }

  // The arm: fixed base at joint 1's axis, three revolute links about z
  // (paper 001 §V.B: 3-link SCARA). Link frames sit at the links' centres of mass.
  {
    const Eigen::Vector3d& l = arm_.link_length;
    w.arm = std::make_unique<btMultiBody>(kNumJoints, 0.0, btVector3(0, 0, 0), true, false);
    btTransform base;
    base.setIdentity();
    base.setOrigin(bt(arm_.base_position));
    w.arm->setBaseWorldTransform(base);
    for (int i = 0; i < kNumJoints; ++i) {
      const btVector3 parent_com_to_pivot = i == 0 ? btVector3(0, 0, 0)
                                                   : btVector3(0.5 * l(i - 1), 0, 0);
      w.arm->setupRevolute(i, arm_.link_mass(i), bt(arm_.link_inertia.row(i).transpose()),
                           i - 1, btQuaternion::getIdentity(), btVector3(0, 0, 1),
                           parent_com_to_pivot, btVector3(0.5 * l(i), 0, 0), true);
    }
    w.arm->finalizeMultiDof();
    w.arm->setLinearDamping(0.0);
    w.arm->setAngularDamping(0.0);
    w.arm->setHasSelfCollision(false);
    w.arm->setUseGyroTerm(true);
    w.world->addMultiBody(w.arm.get(), kGroupArm, kMaskArm);
    for (int i = 0; i < kNumJoints; ++i) {
      auto col = std::make_unique<btMultiBodyLinkCollider>(w.arm.get(), i);
      col->setCollisionShape(w.box_shape(
          Eigen::Vector3d(0.5 * l(i), 0.5 * arm_.link_width, 0.5 * arm_.link_height)));
      col->setFriction(0.5);
      w.world->addCollisionObject(col.get(), kGroupArm, kMaskArm);
      w.arm->getLink(i).m_collider = col.get();
      w.link_colliders.push_back(std::move(col));
    }
  }
  set_joint_state(q_init, Eigen::Vector3d::Zero());
}

ScaraWorld::~ScaraWorld() = default;

int ScaraWorld::add_wall(const Eigen::Vector3d& center, const Eigen::Vector3d& half_extents,
                         double yaw) {
  ++revision_;
  require_box(center, half_extents, yaw, "wall");
  Impl& w = *impl_;
  btTransform tr(btQuaternion(btVector3(0, 0, 1), yaw), bt(center));
  btRigidBody::btRigidBodyConstructionInfo info(0.0, nullptr, w.box_shape(half_extents));
  info.m_startWorldTransform = tr;
  info.m_friction = 0.5;
  w.walls.push_back(std::make_unique<btRigidBody>(info));
  w.world->addRigidBody(w.walls.back().get(), kGroupWall, kMaskWall);
  btVector3 lo, hi;
  w.walls.back()->getCollisionShape()->getAabb(tr, lo, hi);
  w.wall_aabbs.emplace_back(lo, hi);
  return static_cast<int>(w.walls.size()) - 1;
}

int ScaraWorld::add_box(ObjectKind kind, const Eigen::Vector3d& center,
                        const Eigen::Vector3d& half_extents, double mass, double yaw) {
  ++revision_;
  require_box(center, half_extents, yaw, "box");
  if (!std::isfinite(mass) || mass <= 0.0) {
    throw InputError("box mass " + std::to_string(mass) + " kg must be finite and > 0; "
                     "use add_wall for static boxes");
  }
  Impl& w = *impl_;
  btCollisionShape* shape = w.box_shape(half_extents);
  btVector3 inertia(0, 0, 0);
  shape->calculateLocalInertia(mass, inertia);
  Impl::Object o;
  o.kind = kind;
  o.half_extents = half_extents;
  o.motion = std::make_unique<btDefaultMotionState>(
      btTransform(btQuaternion(btVector3(0, 0, 1), yaw), bt(center)));
  btRigidBody::btRigidBodyConstructionInfo info(mass, o.motion.get(), shape, inertia);
  info.m_friction = 0.6;
  o.body = std::make_unique<btRigidBody>(info);
  w.world->addRigidBody(o.body.get(), kGroupObject, kMaskObject);
  const int id = w.next_id++;
  w.objects.emplace(id, std::move(o));
  return id;
}

int ScaraWorld::add_object(ObjectKind kind, const Eigen::Vector2d& xy, double yaw) {
  if (!xy.allFinite()) throw InputError("object position (x, y) [m] is not finite");
  const ObjectSize size = default_object_size(kind);
  return add_box(kind, Eigen::Vector3d(xy.x(), xy.y(), table_height_ + size.half_extents.z()),
                 size.half_extents, size.mass, yaw);
}

void ScaraWorld::remove_object(int id) {
  ++revision_;
  Impl& w = *impl_;
  Impl::Object& o = w.find(id);
  if (w.held == id) release();
  w.world->removeRigidBody(o.body.get());
  w.objects.erase(id);
}

std::vector<ObjectInfo> ScaraWorld::objects() const {
  std::vector<ObjectInfo> out;
  out.reserve(impl_->objects.size());
  for (const auto& [id, o] : impl_->objects) out.push_back(object(id));
  return out;
}

ObjectInfo ScaraWorld::object(int id) const {
  const Impl::Object& o = impl_->find(id);
  const btTransform& tr = o.body->getWorldTransform();
  ObjectInfo info;
  info.id = id;
  info.kind = o.kind;
  info.position = eig(tr.getOrigin());
  btScalar yaw, pitch, roll;
  tr.getBasis().getEulerZYX(yaw, pitch, roll);
  info.yaw = yaw;
  info.half_extents = o.half_extents;
  info.held = impl_->held == id;
  info.resting = !o.body->isActive();
  return info;
}

void ScaraWorld::set_joint_torque(const Eigen::Vector3d& tau) {
  require_finite(tau, "joint torques tau [N m]");
  tau_ = tau;
}

std::pair<Eigen::Vector3d, Eigen::Vector3d> ScaraWorld::arm_box() const {
  Impl& w = *impl_;
  if (w.box_step == physics_steps_ && w.box_revision == revision_) return w.box;
  // The arm's box grown by how far it can move in a step plus a 2 cm margin.
  const auto pts = joint_points(arm_, q());
  const btMultiBody& mb = *w.arm;
  const double reach = arm_.link_length.sum();
  double speed = 0.0;
  for (int i = 0; i < kNumJoints; ++i) speed += std::abs(mb.getJointVel(i));
  const double grow = 0.5 * std::hypot(arm_.link_width, arm_.link_height) + 0.02 +
                      speed * reach * dt_;
  Eigen::Vector3d lo = pts[0], hi = pts[0];
  for (const auto& p : pts) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  lo.array() -= grow;
  hi.array() += grow;
  w.box_step = physics_steps_;
  w.box_revision = revision_;
  w.box = {lo, hi};
  return w.box;
}

namespace {
bool overlap(const std::pair<Eigen::Vector3d, Eigen::Vector3d>& a, const btVector3& lo,
             const btVector3& hi) {
  return a.first.x() <= hi.x() && a.second.x() >= lo.x() && a.first.y() <= hi.y() &&
         a.second.y() >= lo.y() && a.first.z() <= hi.z() && a.second.z() >= lo.z();
}
}  // namespace

bool ScaraWorld::human_clear() const {
  const Impl& w = *impl_;
  if (!w.human[0]) return true;
  const auto box = arm_box();
  for (const auto& [lo, hi] : w.human_aabbs) {
    if (overlap(box, lo, hi)) return false;
  }
  return true;
}

bool ScaraWorld::contact_free() const {
  const Impl& w = *impl_;
  if (w.held >= 0 || w.arm_touching) return false;
  if (w.asleep_revision != revision_) return false;
  if (w.wall_aabbs.empty() && !w.human[0]) return true;
  const auto box = arm_box();
  for (const auto& [lo, hi] : w.wall_aabbs) {
    if (overlap(box, lo, hi)) return false;
  }
  return human_clear();
}

void ScaraWorld::sync_colliders() const {
  Impl& w = *impl_;
  if (!w.colliders_stale) return;
  w.arm->forwardKinematics(w.scratch_q, w.scratch_m);
  w.arm->updateCollisionObjectWorldTransforms(w.scratch_q, w.scratch_m);
  w.colliders_stale = false;
}

void ScaraWorld::step(int n) {
  if (n < 0) throw InputError("step count " + std::to_string(n) + " must be >= 0");
  Impl& w = *impl_;
  btMultiBody& mb = *w.arm;
  for (int k = 0; k < n; ++k) {
    for (int i = 0; i < kNumJoints; ++i) {
      mb.addJointTorque(i, tau_(i) - arm_.joint_damping(i) * mb.getJointVel(i));
    }
    if (fast_path_ && contact_free()) {
      // What btMultiBodyDynamicsWorld does for a lone, contact-free multibody: gravity,
      // articulated-body dynamics with the velocity update, position update, clear.
      const btVector3 g = w.world->getGravity();
      for (int j = 0; j < kNumJoints; ++j) mb.addLinkForce(j, g * mb.getLinkMass(j));
      const btContactSolverInfo& info = w.world->getSolverInfo();
      w.aba_r.resize(kNumJoints + 1);
      w.aba_v.resize(kNumJoints + 1);
      w.aba_m.resize(kNumJoints + 1);
      mb.computeAccelerationsArticulatedBodyAlgorithmMultiDof(
          dt_, w.aba_r, w.aba_v, w.aba_m, false, info.m_jointFeedbackInWorldSpace,
          info.m_jointFeedbackInJointFrame);
      mb.processDeltaVeeMultiDof2();
      mb.stepPositionsMultiDof(dt_);
      mb.clearForcesAndTorques();
      if (w.human[0]) w.place_human(dt_);
      w.colliders_stale = true;
      w.last_step_fast = true;
      human_force_ = 0.0;
      ++fast_steps_;
    } else {
      sync_colliders();
      if (w.human[0]) w.drive_human(dt_);
      w.world->stepSimulation(dt_, 0, dt_);
      w.last_step_fast = false;
      w.arm_touching = false;
      human_force_ = 0.0;
      btDispatcher* d = w.world->getDispatcher();
      for (int m = 0; m < d->getNumManifolds(); ++m) {
        const btPersistentManifold* man = d->getManifoldByIndexInternal(m);
        if (man->getNumContacts() == 0) continue;
        bool arm = false, human = false;
        for (const auto& c : w.link_colliders) {
          arm = arm || man->getBody0() == c.get() || man->getBody1() == c.get();
        }
        for (const auto& h : w.human) {
          human = human || (h && (man->getBody0() == h.get() || man->getBody1() == h.get()));
        }
        w.arm_touching = w.arm_touching || arm;
        if (!(arm && human)) continue;
        for (int p = 0; p < man->getNumContacts(); ++p) {
          human_force_ += std::abs(man->getContactPoint(p).m_appliedImpulse) / dt_;
        }
      }
      // An object still for 0.2 s is put to sleep (Bullet's own timer waits 2 s).
      bool asleep = true;
      for (auto& [id, o] : w.objects) {
        if (!o.body->isActive()) continue;
        if (id != w.held && o.body->getLinearVelocity().length() < 0.005 &&
            o.body->getAngularVelocity().length() < 0.05) {
          o.still_s += dt_;
          if (o.still_s >= 0.2) {
            o.body->setActivationState(ISLAND_SLEEPING);
            o.body->setLinearVelocity(btVector3(0, 0, 0));
            o.body->setAngularVelocity(btVector3(0, 0, 0));
            o.still_s = 0.0;
            continue;
          }
        } else {
          o.still_s = 0.0;
        }
        asleep = false;
      }
      w.asleep_revision = asleep ? revision_ : -1;
    }
    ++steps_;
    ++physics_steps_;
  }
}

void ScaraWorld::advance_idle(int n) {
  if (n < 0) throw InputError("idle step count " + std::to_string(n) + " must be >= 0");
  steps_ += n;
  // The worker goes on moving: the hand is where it is put (at_rest: it cannot touch).
  if (n > 0 && impl_->human[0]) impl_->place_human(dt_);
}

bool ScaraWorld::at_rest(double qd_tol) const {
  const btMultiBody& mb = *impl_->arm;
  for (int i = 0; i < kNumJoints; ++i) {
    if (std::abs(mb.getJointVel(i)) > qd_tol) return false;
  }
  if (end_effector_contacts() > 0) return false;
  // A held object moves with the gripper stroke, which the physics must follow.
  if (impl_->held >= 0) return false;
  if (!human_clear()) return false;
  for (const auto& [id, o] : impl_->objects) {
    if (o.body->isActive()) return false;
  }
  return true;
}

void ScaraWorld::set_joint_state(const Eigen::Vector3d& q, const Eigen::Vector3d& qd) {
  ++revision_;
  require_finite(q, "joint angles q [rad]");
  require_finite(qd, "joint rates qd [rad/s]");
  Impl& w = *impl_;
  for (int i = 0; i < kNumJoints; ++i) {
    w.arm->setJointPos(i, q(i));
    w.arm->setJointVel(i, qd(i));
  }
  w.arm->forwardKinematics(w.scratch_q, w.scratch_m);
  w.arm->updateCollisionObjectWorldTransforms(w.scratch_q, w.scratch_m);
  w.colliders_stale = false;
  w.arm_touching = true;  // unknown until the next full step looks
}

Eigen::Vector3d ScaraWorld::q() const {
  const btMultiBody& mb = *impl_->arm;
  return {mb.getJointPos(0), mb.getJointPos(1), mb.getJointPos(2)};
}

Eigen::Vector3d ScaraWorld::qd() const {
  const btMultiBody& mb = *impl_->arm;
  return {mb.getJointVel(0), mb.getJointVel(1), mb.getJointVel(2)};
}

Eigen::Vector3d ScaraWorld::y() const { return forward_kinematics(arm_, q()); }

int64_t ScaraWorld::utime() const {
  return static_cast<int64_t>(std::llround(time_s() * 1e6));
}

Eigen::Isometry3d ScaraWorld::link_transform(int i) const {
  if (i < 0 || i >= kNumJoints) {
    throw InputError("link index " + std::to_string(i) + " must be 0, 1 or 2");
  }
  sync_colliders();
  const btTransform& tr = impl_->link_colliders[i]->getWorldTransform();
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  const btMatrix3x3& b = tr.getBasis();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) out.linear()(r, c) = b[r][c];
  }
  out.translation() = eig(tr.getOrigin());
  return out;
}

Eigen::Vector3d ScaraWorld::tool_point_bullet() const {
  return link_transform(kNumJoints - 1) *
         Eigen::Vector3d(0.5 * arm_.link_length(kNumJoints - 1), 0, 0);
}

int ScaraWorld::end_effector_contacts() const {
  if (impl_->last_step_fast) return 0;
  const btCollisionObject* ee = impl_->link_colliders.back().get();
  btDispatcher* d = impl_->world->getDispatcher();
  int count = 0;
  for (int m = 0; m < d->getNumManifolds(); ++m) {
    const btPersistentManifold* man = d->getManifoldByIndexInternal(m);
    if (man->getBody0() != ee && man->getBody1() != ee) continue;
    for (int p = 0; p < man->getNumContacts(); ++p) {
      if (man->getContactPoint(p).getDistance() <= man->getContactProcessingThreshold()) ++count;
    }
  }
  return count;
}

Eigen::Vector3d ScaraWorld::wrench() const {
  if (impl_->last_step_fast) return Eigen::Vector3d::Zero();  // no contact was possible
  const btCollisionObject* ee = impl_->link_colliders.back().get();
  const Eigen::Vector3d tool = tool_point_bullet();
  btDispatcher* d = impl_->world->getDispatcher();
  Eigen::Vector3d force = Eigen::Vector3d::Zero();
  double nz = 0.0;
  for (int m = 0; m < d->getNumManifolds(); ++m) {
    const btPersistentManifold* man = d->getManifoldByIndexInternal(m);
    const bool ee_is_a = man->getBody0() == ee;
    if (!ee_is_a && man->getBody1() != ee) continue;
    const double sign = ee_is_a ? 1.0 : -1.0;  // normalWorldOnB pushes body A away from B
    for (int p = 0; p < man->getNumContacts(); ++p) {
      const btManifoldPoint& cp = man->getContactPoint(p);
      if (cp.getDistance() > man->getContactProcessingThreshold()) continue;
      const Eigen::Vector3d impulse =
          eig(cp.m_normalWorldOnB * cp.m_appliedImpulse +
              cp.m_lateralFrictionDir1 * cp.m_appliedImpulseLateral1 +
              cp.m_lateralFrictionDir2 * cp.m_appliedImpulseLateral2);
      const Eigen::Vector3d f = sign * impulse / dt_;
      const Eigen::Vector3d at = eig(ee_is_a ? cp.getPositionWorldOnA() : cp.getPositionWorldOnB());
      force += f;
      nz += (at - tool).cross(f).z();
    }
  }
  return {force.x(), force.y(), nz};
}

void HumanBodyParams::validate() const {
  const std::pair<const char*, double> fields[] = {
      {"hand_radius_m", hand_radius_m},       {"forearm_radius_m", forearm_radius_m},
      {"forearm_length_m", forearm_length_m}, {"stiffness_n_per_m", stiffness_n_per_m},
      {"damping_n_s_per_m", damping_n_s_per_m}, {"hand_mass_kg", hand_mass_kg},
      {"forearm_mass_kg", forearm_mass_kg},     {"max_push_n", max_push_n},
      {"max_speed_mps", max_speed_mps}};
  for (const auto& [key, v] : fields) {
    if (!(std::isfinite(v) && v > 0.0)) {
      throw ModelError(std::string("HumanBodyParams.") + key + " = " + std::to_string(v) +
                       " must be finite and > 0");
    }
  }
}

void ScaraWorld::add_human(const HumanBodyParams& params) {
  params.validate();
  Impl& w = *impl_;
  if (w.human[0]) throw InputError("add_human: the worker's hand and forearm are already added");
  ++revision_;
  auto hand = std::make_unique<btSphereShape>(params.hand_radius_m);
  auto forearm = std::make_unique<btCapsuleShape>(params.forearm_radius_m, params.forearm_length_m);
  btCollisionShape* shapes[2] = {hand.get(), forearm.get()};
  w.shapes.push_back(std::move(hand));
  w.shapes.push_back(std::move(forearm));
  const btTransform parked(btQuaternion::getIdentity(), btVector3(0, 0, -10.0));
  const double mass[2] = {params.hand_mass_kg, params.forearm_mass_kg};
  for (int h = 0; h < 2; ++h) {
    w.human_motion[h] = std::make_unique<btDefaultMotionState>(parked);
    btVector3 inertia(0, 0, 0);
    shapes[h]->calculateLocalInertia(mass[h], inertia);
    btRigidBody::btRigidBodyConstructionInfo info(mass[h], w.human_motion[h].get(), shapes[h],
                                                  inertia);
    info.m_friction = 0.5;
    w.human[h] = std::make_unique<btRigidBody>(info);
    // The worker holds the arm up: the drive, not gravity, moves it.
    w.human[h]->setFlags(w.human[h]->getFlags() | BT_DISABLE_WORLD_GRAVITY);
    w.human[h]->setGravity(btVector3(0, 0, 0));
    w.human[h]->setActivationState(DISABLE_DEACTIVATION);
    w.human_target[h] = w.human_last_target[h] = parked;
    // One limb: the push is shared by mass, so both bodies accelerate alike and together
    // press with at most max_push_n; the forearm's share also turns it about its middle.
    const double push = params.max_push_n * mass[h] / (mass[0] + mass[1]);
    const double lever = h == 0 ? params.hand_radius_m : 0.5 * params.forearm_length_m;
    w.human_dv_max[h] = push * dt_ / mass[h];
    w.human_v_max = params.max_speed_mps;
    w.human_dw_max[h] = push * lever * dt_ / inertia[inertia.maxAxis()];
    w.human[h]->setContactStiffnessAndDamping(params.stiffness_n_per_m, params.damping_n_s_per_m);
    w.world->addRigidBody(w.human[h].get(), kGroupHuman, kMaskHuman);
    shapes[h]->getAabb(parked, w.human_aabbs[h].first, w.human_aabbs[h].second);
  }
}

bool ScaraWorld::has_human() const { return impl_->human[0] != nullptr; }

Eigen::Vector3d ScaraWorld::hand_position() const {
  if (!impl_->human[0]) throw InputError("hand_position: call add_human first");
  return eig(impl_->human[0]->getWorldTransform().getOrigin());
}

void ScaraWorld::move_human(const Eigen::Vector3d& elbow, const Eigen::Vector3d& wrist,
                            bool teleport) {
  Impl& w = *impl_;
  if (!w.human[0]) throw InputError("move_human: call add_human first");
  require_finite(elbow, "elbow position [m]");
  require_finite(wrist, "wrist position [m]");
  const Eigen::Vector3d along = wrist - elbow;
  // btCapsuleShape lies along its local y axis. Turned from where it was by the least
  // rotation: turned from y each time, its twist flipped as the forearm passed −y.
  const btQuaternion last = teleport ? btQuaternion::getIdentity()
                                     : w.human_target[1].getRotation();
  const btVector3 from = quatRotate(last, btVector3(0, 1, 0));
  const btQuaternion turn = along.norm() > 1e-9
                                ? shortestArcQuat(from, bt(along.normalized())) * last
                                : last;
  const btTransform poses[2] = {btTransform(btQuaternion::getIdentity(), bt(wrist)),
                                btTransform(turn, bt(0.5 * (elbow + wrist)))};
  for (int h = 0; h < 2; ++h) {
    w.human_last_target[h] = teleport ? poses[h] : w.human_target[h];
    w.human_target[h] = poses[h];
    if (teleport) {
      w.human_motion[h]->setWorldTransform(poses[h]);
      w.human[h]->setWorldTransform(poses[h]);
      w.human[h]->setInterpolationWorldTransform(poses[h]);
      w.human[h]->setLinearVelocity(btVector3(0, 0, 0));
      w.human[h]->setAngularVelocity(btVector3(0, 0, 0));
    }
    const btCollisionShape& shape = *w.human[h]->getCollisionShape();
    btVector3 lo, hi;
    shape.getAabb(poses[h], w.human_aabbs[h].first, w.human_aabbs[h].second);
    shape.getAabb(w.human[h]->getWorldTransform(), lo, hi);
    w.human_aabbs[h].first.setMin(lo);
    w.human_aabbs[h].second.setMax(hi);
  }
}

void ScaraWorld::grasp(int id, double max_offset) {
  ++revision_;
  Impl& w = *impl_;
  if (w.held >= 0) {
    throw InputError("already holding object " + std::to_string(w.held) +
                     ": release it before grasping object " + std::to_string(id));
  }
  Impl::Object& o = w.find(id);
  sync_colliders();
  const Eigen::Vector3d tool = tool_point_bullet();
  const btTransform obj_tr = o.body->getWorldTransform();
  const double offset = (eig(obj_tr.getOrigin()) - tool).head<2>().norm();
  if (!(offset <= max_offset)) {
    throw InputError("object " + std::to_string(id) + " is " + std::to_string(offset) +
                     " m from the tool point in xy (limit " + std::to_string(max_offset) +
                     " m): move the tool over the object before grasping");
  }
  const int ee = kNumJoints - 1;
  const btTransform link_tr = w.link_colliders[ee]->getWorldTransform();
  const btTransform rel = link_tr.inverse() * obj_tr;
  w.grasp_pivot = rel.getOrigin();
  w.grasp = std::make_unique<btMultiBodyFixedConstraint>(
      w.arm.get(), ee, o.body.get(), w.grasp_pivot, btVector3(0, 0, 0), rel.getBasis(),
      btMatrix3x3::getIdentity());
  w.grasp->setMaxAppliedImpulse(50.0);
  w.world->addMultiBodyConstraint(w.grasp.get());
  o.body->setActivationState(DISABLE_DEACTIVATION);
  w.held = id;
}

void ScaraWorld::set_grasp_lift(double dz) {
  ++revision_;
  Impl& w = *impl_;
  if (w.held < 0) throw InputError("set_grasp_lift: nothing is held; grasp an object first");
  if (!std::isfinite(dz)) throw InputError("grasp lift dz [m] is not finite");
  w.grasp->setPivotInA(w.grasp_pivot + btVector3(0, 0, dz));
}

void ScaraWorld::release() {
  ++revision_;
  Impl& w = *impl_;
  if (w.held < 0) return;
  w.world->removeMultiBodyConstraint(w.grasp.get());
  w.grasp.reset();
  Impl::Object& o = w.find(w.held);
  o.body->forceActivationState(ACTIVE_TAG);
  o.body->activate(true);
  w.held = -1;
}

int ScaraWorld::held_object() const { return impl_->held; }

}  // namespace hrc::robot

namespace hrc::robot {

int ScaraWorld::num_walls() const { return static_cast<int>(impl_->walls.size()); }

std::vector<int> ScaraWorld::walls_touched(const Eigen::Vector3d& q, double margin,
                                           const std::optional<ToolLoad>& load) const {
  require_finite(q, "joint angles q [rad]");
  if (!std::isfinite(margin)) throw InputError("collision margin [m] is not finite");
  if (load) {  // checked before the arm is moved to q, so a throw leaves it where it was
    require_finite(load->half_extents, "tool load half extents [m]");
    require_finite(load->offset, "tool load offset [m]");
  }
  Impl& w = *impl_;
  btMultiBody& mb = *w.arm;
  const Eigen::Vector3d q_was = this->q();
  for (int i = 0; i < kNumJoints; ++i) mb.setJointPos(i, q(i));
  mb.forwardKinematics(w.scratch_q, w.scratch_m);
  mb.updateCollisionObjectWorldTransforms(w.scratch_q, w.scratch_m);

  std::vector<std::pair<Eigen::Vector3d, btTransform>> boxes;  // (half extents, pose)
  const Eigen::Vector3d& l = arm_.link_length;
  for (int i = 0; i < kNumJoints; ++i) {
    boxes.emplace_back(Eigen::Vector3d(0.5 * l(i), 0.5 * arm_.link_width, 0.5 * arm_.link_height),
                       w.link_colliders[i]->getWorldTransform());
  }
  if (load) {
    const Eigen::Vector3d tool = forward_kinematics(arm_, q);
    const btTransform tool_frame(btQuaternion(btVector3(0, 0, 1), tool.z()),
                                 btVector3(tool.x(), tool.y(), arm_.base_position.z()));
    boxes.emplace_back(load->half_extents,
                       tool_frame * btTransform(btQuaternion::getIdentity(), bt(load->offset)));
  }
  for (int i = 0; i < kNumJoints; ++i) mb.setJointPos(i, q_was(i));
  mb.forwardKinematics(w.scratch_q, w.scratch_m);
  mb.updateCollisionObjectWorldTransforms(w.scratch_q, w.scratch_m);
  w.colliders_stale = false;

  struct Hits : btCollisionWorld::ContactResultCallback {
    const std::vector<std::unique_ptr<btRigidBody>>* walls = nullptr;
    std::vector<bool> hit;
    btScalar addSingleResult(btManifoldPoint&, const btCollisionObjectWrapper* a, int, int,
                             const btCollisionObjectWrapper* b, int, int) override {
      for (size_t k = 0; k < walls->size(); ++k) {
        const btCollisionObject* wall = (*walls)[k].get();
        if (a->getCollisionObject() == wall || b->getCollisionObject() == wall) hit[k] = true;
      }
      return 0;
    }
  } hits;
  hits.walls = &w.walls;
  hits.hit.assign(w.walls.size(), false);
  hits.m_collisionFilterGroup = kGroupArm;
  hits.m_collisionFilterMask = kGroupWall;
  for (const auto& [half, pose] : boxes) {
    const Eigen::Vector3d grown = half.array() + margin;
    if ((grown.array() <= 0.0).any()) {
      throw InputError("collision margin " + std::to_string(margin) +
                       " m shrinks a box to nothing; use a margin above minus its smallest "
                       "half extent");
    }
    btBoxShape shape(bt(grown));
    shape.setMargin(std::min(0.001, grown.minCoeff() * 0.5));
    btCollisionObject probe;
    probe.setCollisionShape(&shape);
    probe.setWorldTransform(pose);
    w.world->contactTest(&probe, hits);
  }
  std::vector<int> out;
  for (size_t k = 0; k < hits.hit.size(); ++k) {
    if (hits.hit[k]) out.push_back(static_cast<int>(k));
  }
  return out;
}

}  // namespace hrc::robot
