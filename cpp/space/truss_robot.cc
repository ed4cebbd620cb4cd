#include "space/truss_robot.h"

#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyFixedConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>
#include <btBulletDynamicsCommon.h>

#include <cmath>
#include <sstream>

#include "common/checks.h"
#include "common/error.h"
#include "robot/controller.h"
#include "robot/kinematics.h"

namespace hrc::space {

namespace {

constexpr int kGroupStatic = 1 << 1;
constexpr int kGroupMember = 1 << 2;
constexpr int kLinksPerArm = robot::kNumJoints;

btVector3 bt(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }
Eigen::Vector3d eig(const btVector3& v) { return {v.x(), v.y(), v.z()}; }

double yaw_of(const btTransform& tr) {
  btScalar yaw, pitch, roll;
  tr.getBasis().getEulerZYX(yaw, pitch, roll);
  return yaw;
}

}  // namespace

robot::ScaraParams FreeFlyerParams::default_arm() {
  robot::ScaraParams a;
  a.link_length = Eigen::Vector3d(0.30, 0.25, 0.10);
  a.link_mass = Eigen::Vector3d(3.0, 2.0, 0.8);
  a.link_inertia = robot::ScaraParams::box_inertia(a.link_length, a.link_mass, 0.06, 0.05);
  a.base_position = Eigen::Vector3d::Zero();
  return a;
}

void FreeFlyerParams::validate() const {
  arm.validate();
  gains.validate();
  if (!std::isfinite(base_mass_kg) || base_mass_kg <= 0.0) {
    throw ModelError("FreeFlyerParams.base_mass_kg must be finite and > 0 [kg]");
  }
  if (!base_half_extents.allFinite() || (base_half_extents.array() <= 0.0).any()) {
    throw ModelError("FreeFlyerParams.base_half_extents must be finite and > 0 [m]");
  }
  if (!mount_right.allFinite() || !mount_left.allFinite()) {
    throw ModelError("FreeFlyerParams mounts must be finite [m]");
  }
  if (!std::isfinite(dt) || dt <= 0.0 || dt > 0.01) {
    throw ModelError("FreeFlyerParams.dt " + std::to_string(dt) + " s must be in (0, 0.01]");
  }
}

std::string FreeFlyerParams::to_string() const {
  std::ostringstream os;
  os << "FreeFlyerParams(base_mass_kg=" << base_mass_kg << ", links=("
     << arm.link_length.transpose() << ") m, mount_right=(" << mount_right.transpose()
     << "), mount_left=(" << mount_left.transpose() << "), dt=" << dt << ")";
  return os.str();
}

struct FreeFlyingRobot::Impl {
  std::unique_ptr<btDefaultCollisionConfiguration> config;
  std::unique_ptr<btCollisionDispatcher> dispatcher;
  std::unique_ptr<btBroadphaseInterface> broadphase;
  std::unique_ptr<btMultiBodyConstraintSolver> solver;
  std::unique_ptr<btMultiBodyDynamicsWorld> world;
  std::vector<std::unique_ptr<btCollisionShape>> shapes;
  std::unique_ptr<btMultiBody> mb;
  std::vector<std::unique_ptr<btRigidBody>> statics;
  std::vector<Eigen::Vector2d> static_half;
  struct Member {
    std::unique_ptr<btDefaultMotionState> motion;
    std::unique_ptr<btRigidBody> body;
    double mass = 0.0;
    int arm = -1;  // holding arm, −1 once latched
    std::unique_ptr<btMultiBodyFixedConstraint> grasp;
    std::unique_ptr<btFixedConstraint> latch;
  };
  std::vector<Member> members;
  int berth[2] = {-1, -1};  // static box each arm is berthed on
  Eigen::Vector3d y_ref[2] = {Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  Eigen::Vector3d tau_fixed[2] = {Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  bool controlled[2] = {true, true};
  Eigen::Vector3d q_hold[2] = {Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  int64_t steps = 0;

  ~Impl() {
    for (auto& m : members) {
      if (m.latch) world->removeConstraint(m.latch.get());
      if (m.grasp) world->removeMultiBodyConstraint(m.grasp.get());
    }
    for (auto& m : members) world->removeRigidBody(m.body.get());
    members.clear();
    for (auto& s : statics) world->removeRigidBody(s.get());
    statics.clear();
    if (mb) world->removeMultiBody(mb.get());
    mb.reset();
    world.reset();
    solver.reset();
    broadphase.reset();
    dispatcher.reset();
    config.reset();
  }

  btCollisionShape* box(const Eigen::Vector3d& half) {
    shapes.push_back(std::make_unique<btBoxShape>(bt(half)));
    shapes.back()->setMargin(0.001);
    return shapes.back().get();
  }
};

FreeFlyingRobot::FreeFlyingRobot(const FreeFlyerParams& params, const Eigen::Vector3d& base_pose,
                                 const Eigen::Vector3d& q_right, const Eigen::Vector3d& q_left)
    : params_(params), impl_(std::make_unique<Impl>()) {
  params_.validate();
  require_finite(base_pose, "base pose (x [m], y [m], psi [rad])");
  require_finite(q_right, "right arm joint angles [rad]");
  require_finite(q_left, "left arm joint angles [rad]");
  Impl& w = *impl_;
  w.config = std::make_unique<btDefaultCollisionConfiguration>();
  w.dispatcher = std::make_unique<btCollisionDispatcher>(w.config.get());
  w.broadphase = std::make_unique<btDbvtBroadphase>();
  w.solver = std::make_unique<btMultiBodyConstraintSolver>();
  w.world = std::make_unique<btMultiBodyDynamicsWorld>(w.dispatcher.get(), w.broadphase.get(),
                                                       w.solver.get(), w.config.get());
  w.world->setGravity(btVector3(0, 0, 0));  // paper 001 §II: the frictionless plane
  // Stiff grips: more solver iterations and full error reduction of the constraints.
  w.world->getSolverInfo().m_numIterations = 50;
  w.world->getSolverInfo().m_erp2 = 0.8;

  const Eigen::Vector3d& h = params_.base_half_extents;
  const double m = params_.base_mass_kg;
  const btVector3 base_inertia(m / 3.0 * (h.y() * h.y() + h.z() * h.z()),
                               m / 3.0 * (h.x() * h.x() + h.z() * h.z()),
                               m / 3.0 * (h.x() * h.x() + h.y() * h.y()));
  w.mb = std::make_unique<btMultiBody>(2 * kLinksPerArm, m, base_inertia, false, false);
  btTransform base;
  base.setIdentity();
  base.setOrigin(btVector3(base_pose.x(), base_pose.y(), 0.0));
  base.setRotation(btQuaternion(btVector3(0, 0, 1), base_pose.z()));
  w.mb->setBaseWorldTransform(base);
  const robot::ScaraParams& a = params_.arm;
  for (int arm = 0; arm < 2; ++arm) {
    const Eigen::Vector2d mount = arm == kRightArm ? params_.mount_right : params_.mount_left;
    for (int i = 0; i < kLinksPerArm; ++i) {
      const int link = arm * kLinksPerArm + i;
      const btVector3 parent_to_pivot = i == 0 ? btVector3(mount.x(), mount.y(), 0)
                                               : btVector3(0.5 * a.link_length(i - 1), 0, 0);
      w.mb->setupRevolute(link, a.link_mass(i), bt(a.link_inertia.row(i).transpose()),
                          i == 0 ? -1 : link - 1, btQuaternion::getIdentity(),
                          btVector3(0, 0, 1), parent_to_pivot,
                          btVector3(0.5 * a.link_length(i), 0, 0), true);
    }
  }
  w.mb->finalizeMultiDof();
  w.mb->setLinearDamping(0.0);
  w.mb->setAngularDamping(0.0);
  w.mb->setUseGyroTerm(true);
  w.mb->setHasSelfCollision(false);
  w.world->addMultiBody(w.mb.get());
  for (int i = 0; i < kLinksPerArm; ++i) {
    w.mb->setJointPos(i, q_right(i));
    w.mb->setJointPos(kLinksPerArm + i, q_left(i));
  }
  btAlignedObjectArray<btQuaternion> sq;
  btAlignedObjectArray<btVector3> sm;
  w.mb->forwardKinematics(sq, sm);
  for (int arm = 0; arm < 2; ++arm) w.y_ref[arm] = tool_pose(arm);
}

FreeFlyingRobot::~FreeFlyingRobot() = default;

void FreeFlyingRobot::check_arm(int arm) const {
  if (arm != kRightArm && arm != kLeftArm) {
    throw InputError("arm " + std::to_string(arm) + " must be 0 (right) or 1 (left)");
  }
}

robot::ScaraParams FreeFlyingRobot::arm_in_base(int arm) const {
  robot::ScaraParams a = params_.arm;
  const Eigen::Vector2d mount = arm == kRightArm ? params_.mount_right : params_.mount_left;
  a.base_position = Eigen::Vector3d(mount.x(), mount.y(), 0.0);
  return a;
}

Eigen::Vector3d FreeFlyingRobot::base_pose() const {
  const btTransform tr = impl_->mb->getBaseWorldTransform();
  return {tr.getOrigin().x(), tr.getOrigin().y(), yaw_of(tr)};
}

Eigen::Vector3d FreeFlyingRobot::base_velocity() const {
  const btVector3 v = impl_->mb->getBaseVel(), w = impl_->mb->getBaseOmega();
  return {v.x(), v.y(), w.z()};
}

Eigen::Vector3d FreeFlyingRobot::q(int arm) const {
  check_arm(arm);
  const btMultiBody& mb = *impl_->mb;
  const int o = arm * kLinksPerArm;
  return {mb.getJointPos(o), mb.getJointPos(o + 1), mb.getJointPos(o + 2)};
}

Eigen::Vector3d FreeFlyingRobot::qd(int arm) const {
  check_arm(arm);
  const btMultiBody& mb = *impl_->mb;
  const int o = arm * kLinksPerArm;
  return {mb.getJointVel(o), mb.getJointVel(o + 1), mb.getJointVel(o + 2)};
}

Eigen::Vector3d FreeFlyingRobot::tool_pose(int arm) const {
  check_arm(arm);
  const Eigen::Vector3d b = base_pose();
  const Eigen::Vector3d y = robot::forward_kinematics(arm_in_base(arm), q(arm));
  const Eigen::Rotation2Dd r(b.z());
  const Eigen::Vector2d p = b.head<2>() + r * y.head<2>();
  return {p.x(), p.y(), b.z() + y.z()};
}

Eigen::Vector2d FreeFlyingRobot::tool_point_bullet(int arm) const {
  check_arm(arm);
  const int link = arm * kLinksPerArm + kLinksPerArm - 1;
  const btVector3 p =
      impl_->mb->localPosToWorld(link, btVector3(0.5 * params_.arm.link_length(2), 0, 0));
  return {p.x(), p.y()};
}

Eigen::Matrix3d FreeFlyingRobot::tool_jacobian(int arm) const {
  check_arm(arm);
  Eigen::Matrix3d j = robot::jacobian(arm_in_base(arm), q(arm));
  j.topRows<2>() = Eigen::Rotation2Dd(base_pose().z()).toRotationMatrix() * j.topRows<2>();
  return j;
}

Eigen::Vector2d FreeFlyingRobot::center_of_mass() const {
  const btMultiBody& mb = *impl_->mb;
  Eigen::Vector2d sum = mb.getBaseMass() * eig(mb.getBasePos()).head<2>();
  double mass = mb.getBaseMass();
  for (int i = 0; i < mb.getNumLinks(); ++i) {
    sum += mb.getLinkMass(i) * eig(mb.localPosToWorld(i, btVector3(0, 0, 0))).head<2>();
    mass += mb.getLinkMass(i);
  }
  for (const auto& m : impl_->members) {
    if (m.arm < 0) continue;
    sum += m.mass * eig(m.body->getCenterOfMassPosition()).head<2>();
    mass += m.mass;
  }
  return sum / mass;
}

void FreeFlyingRobot::set_reference(int arm, const Eigen::Vector3d& y_ref) {
  check_arm(arm);
  require_finite(y_ref, "reference y_r (x [m], y [m], alpha [rad])");
  impl_->y_ref[arm] = y_ref;
  impl_->controlled[arm] = true;
}

const Eigen::Vector3d& FreeFlyingRobot::reference(int arm) const {
  check_arm(arm);
  return impl_->y_ref[arm];
}

void FreeFlyingRobot::set_joint_torque(int arm, const Eigen::Vector3d& tau) {
  check_arm(arm);
  require_finite(tau, "joint torques [N m]");
  impl_->tau_fixed[arm] = tau;
  impl_->controlled[arm] = false;
}

void FreeFlyingRobot::step(int n) {
  if (n < 0) throw InputError("step count must be >= 0");
  Impl& w = *impl_;
  const robot::ControllerParams& g = params_.gains;
  for (int k = 0; k < n; ++k) {
    for (int arm = 0; arm < 2; ++arm) {
      const Eigen::Vector3d qd_arm = qd(arm);
      Eigen::Vector3d tau = w.tau_fixed[arm];
      if (w.berth[arm] >= 0) {
        // A berthed arm holds its joints: it is what keeps the base still on the worksite.
        tau = -params_.berth_joint_stiffness * (q(arm) - w.q_hold[arm]) - g.k_d * qd_arm;
      } else if (w.controlled[arm]) {
        // paper 001 §V.B eq. (2) in the world frame.
        tau = -tool_jacobian(arm).transpose() * (g.k_p * (tool_pose(arm) - w.y_ref[arm])) -
              g.k_d * qd_arm;
      }
      for (int i = 0; i < kLinksPerArm; ++i) {
        w.mb->addJointTorque(arm * kLinksPerArm + i,
                             tau(i) - params_.arm.joint_damping(i) * qd_arm(i));
      }
    }
    w.world->stepSimulation(params_.dt, 0, params_.dt);
    ++w.steps;
  }
}

double FreeFlyingRobot::time_s() const { return static_cast<double>(impl_->steps) * params_.dt; }

int FreeFlyingRobot::add_static_box(const Eigen::Vector2d& center,
                                    const Eigen::Vector2d& half_extents, double yaw) {
  if (!center.allFinite() || !half_extents.allFinite() || (half_extents.array() <= 0).any() ||
      !std::isfinite(yaw)) {
    throw InputError("static box: centre, positive half extents [m] and yaw must be finite");
  }
  Impl& w = *impl_;
  btRigidBody::btRigidBodyConstructionInfo info(
      0.0, nullptr, w.box(Eigen::Vector3d(half_extents.x(), half_extents.y(), 0.1)));
  info.m_startWorldTransform =
      btTransform(btQuaternion(btVector3(0, 0, 1), yaw), btVector3(center.x(), center.y(), 0));
  info.m_friction = 0.2;
  w.statics.push_back(std::make_unique<btRigidBody>(info));
  w.world->addRigidBody(w.statics.back().get(), kGroupStatic, kGroupMember);
  w.static_half.push_back(half_extents);
  return static_cast<int>(w.statics.size()) - 1;
}

int FreeFlyingRobot::add_held_member(int arm, const Eigen::Vector2d& half_extents, double mass,
                                     double offset) {
  check_arm(arm);
  if (holding(arm)) throw InputError("the arm already holds a member");
  if (!half_extents.allFinite() || (half_extents.array() <= 0).any() || !(mass > 0.0) ||
      !std::isfinite(offset)) {
    throw InputError("member: positive half extents [m], mass [kg] and a finite offset");
  }
  Impl& w = *impl_;
  const Eigen::Vector3d tool = tool_pose(arm);
  const Eigen::Vector2d c =
      tool.head<2>() + offset * Eigen::Vector2d(std::cos(tool.z()), std::sin(tool.z()));
  Impl::Member m;
  m.mass = mass;
  m.arm = arm;
  btCollisionShape* shape = w.box(Eigen::Vector3d(half_extents.x(), half_extents.y(), 0.015));
  btVector3 inertia;
  shape->calculateLocalInertia(mass, inertia);
  m.motion = std::make_unique<btDefaultMotionState>(
      btTransform(btQuaternion(btVector3(0, 0, 1), tool.z()), btVector3(c.x(), c.y(), 0)));
  btRigidBody::btRigidBodyConstructionInfo info(mass, m.motion.get(), shape, inertia);
  info.m_friction = 0.2;
  m.body = std::make_unique<btRigidBody>(info);
  m.body->setActivationState(DISABLE_DEACTIVATION);
  w.world->addRigidBody(m.body.get(), kGroupMember, kGroupStatic);
  const int link = arm * kLinksPerArm + kLinksPerArm - 1;
  m.grasp = std::make_unique<btMultiBodyFixedConstraint>(
      w.mb.get(), link, m.body.get(), btVector3(0.5 * params_.arm.link_length(2) + offset, 0, 0),
      btVector3(0, 0, 0), btMatrix3x3::getIdentity(), btMatrix3x3::getIdentity());
  m.grasp->setMaxAppliedImpulse(100.0);
  w.world->addMultiBodyConstraint(m.grasp.get());
  w.members.push_back(std::move(m));
  return static_cast<int>(w.members.size()) - 1;
}

Eigen::Vector3d FreeFlyingRobot::member_pose(int member) const {
  if (member < 0 || member >= static_cast<int>(impl_->members.size())) {
    throw InputError("no member " + std::to_string(member));
  }
  const btTransform& tr = impl_->members[member].body->getWorldTransform();
  return {tr.getOrigin().x(), tr.getOrigin().y(), yaw_of(tr)};
}

Eigen::Vector3d FreeFlyingRobot::member_wrench(int member) const {
  member_pose(member);  // range check
  const btRigidBody* body = impl_->members[member].body.get();
  const Eigen::Vector3d centre = eig(body->getCenterOfMassPosition());
  btDispatcher* d = impl_->world->getDispatcher();
  Eigen::Vector3d f = Eigen::Vector3d::Zero();
  double nz = 0.0;
  for (int i = 0; i < d->getNumManifolds(); ++i) {
    const btPersistentManifold* man = d->getManifoldByIndexInternal(i);
    const bool is_a = man->getBody0() == body;
    if (!is_a && man->getBody1() != body) continue;
    for (int p = 0; p < man->getNumContacts(); ++p) {
      const btManifoldPoint& cp = man->getContactPoint(p);
      if (cp.getDistance() > man->getContactProcessingThreshold()) continue;
      const Eigen::Vector3d fi =
          (is_a ? 1.0 : -1.0) *
          eig(cp.m_normalWorldOnB * cp.m_appliedImpulse +
              cp.m_lateralFrictionDir1 * cp.m_appliedImpulseLateral1 +
              cp.m_lateralFrictionDir2 * cp.m_appliedImpulseLateral2) /
          params_.dt;
      const Eigen::Vector3d at = eig(is_a ? cp.getPositionWorldOnA() : cp.getPositionWorldOnB());
      f += fi;
      nz += (at - centre).cross(fi).z();
    }
  }
  return {f.x(), f.y(), nz};
}

void FreeFlyingRobot::berth(int arm, int box, double max_gap) {
  check_arm(arm);
  Impl& w = *impl_;
  if (box < 0 || box >= static_cast<int>(w.statics.size())) {
    throw InputError("no static box " + std::to_string(box) + " to berth on");
  }
  if (w.berth[arm] >= 0) throw InputError("the arm is already berthed");
  const btTransform& tr = w.statics[box]->getWorldTransform();
  const Eigen::Vector3d tool = tool_pose(arm);
  const btVector3 local = tr.inverse() * btVector3(tool.x(), tool.y(), 0);
  const Eigen::Vector2d outside =
      (Eigen::Vector2d(std::abs(local.x()), std::abs(local.y())) - w.static_half[box])
          .cwiseMax(0.0);
  if (!(outside.norm() <= max_gap)) {
    throw InputError("the hand is " + std::to_string(outside.norm()) +
                     " m from the worksite (limit " + std::to_string(max_gap) +
                     " m): bring it closer before berthing");
  }
  // The hand grips the worksite and the arm holds its joints: the base is held fixed to
  // the worksite from now on (Bullet's multibody constraints to a static body did not
  // hold the base against the other arm's reaction).
  w.berth[arm] = box;
  w.mb->setBaseVel(btVector3(0, 0, 0));
  w.mb->setBaseOmega(btVector3(0, 0, 0));
  w.mb->setFixedBase(true);
  w.q_hold[arm] = q(arm);
}

bool FreeFlyingRobot::berthed(int arm) const {
  check_arm(arm);
  return impl_->berth[arm] >= 0;
}

void FreeFlyingRobot::latch(int member, int box) {
  member_pose(member);
  Impl& w = *impl_;
  if (box < 0 || box >= static_cast<int>(w.statics.size())) {
    throw InputError("no static box " + std::to_string(box) + " to latch on");
  }
  Impl::Member& m = w.members[member];
  if (m.latch) throw InputError("member already latched");
  const btTransform frame_b =
      w.statics[box]->getWorldTransform().inverse() * m.body->getWorldTransform();
  m.latch = std::make_unique<btFixedConstraint>(*m.body, *w.statics[box],
                                                btTransform::getIdentity(), frame_b);
  w.world->addConstraint(m.latch.get(), true);
  if (m.grasp) {
    w.world->removeMultiBodyConstraint(m.grasp.get());
    m.grasp.reset();
  }
  m.arm = -1;
}

bool FreeFlyingRobot::holding(int arm) const {
  check_arm(arm);
  for (const auto& m : impl_->members)
    if (m.arm == arm) return true;
  return false;
}

// --- the assembly scenario (paper 001 §III, Fig. 3 scenes i–iii) ----------------------

std::unique_ptr<FreeFlyingRobot> make_assembly_robot(const FreeFlyerParams& params,
                                                     const TrussLayout& layout) {
  params.validate();
  robot::ScaraParams right = params.arm, left = params.arm;
  right.base_position << params.mount_right, 0.0;
  left.base_position << params.mount_left, 0.0;
  return std::make_unique<FreeFlyingRobot>(
      params, Eigen::Vector3d::Zero(), robot::inverse_kinematics(right, layout.right_start, 1),
      robot::inverse_kinematics(left, layout.left_start, 1));
}

TrussResult run_truss_assembly(const FreeFlyerParams& params, double press_force_n) {
  if (!std::isfinite(press_force_n) || press_force_n <= 0.0 || press_force_n > 50.0) {
    throw InputError("press force " + std::to_string(press_force_n) + " N must be in (0, 50]");
  }
  const FreeFlyerParams& p = params;
  const TrussLayout lay;
  std::unique_ptr<FreeFlyingRobot> robot = make_assembly_robot(p, lay);
  FreeFlyingRobot& dut = *robot;

  TrussResult out;
  // The worksite: a beam, the handle the right hand berths on, the node's notch (two
  // slot walls and a bottom) for the member.
  const double member_half_len = lay.member_half.x();
  const double notch_y = lay.notch_y, notch_bottom = lay.notch_bottom, wall = lay.wall;
  auto add = [&](const Eigen::Vector2d& c, const Eigen::Vector2d& h) {
    out.boxes.emplace_back(c.x(), c.y(), h.x(), h.y());
    return dut.add_static_box(c, h);
  };
  add({0.97, 0.0}, {0.05, 0.40});
  const int handle = add(lay.handle_center, lay.handle_half);
  add({0.85, -0.15}, {0.07, 0.012});
  const double slot_off = lay.member_half.y() + lay.clearance + wall;
  add({notch_bottom - 0.06, notch_y + slot_off}, {0.06, wall});
  add({notch_bottom - 0.06, notch_y - slot_off}, {0.06, wall});
  const int bottom = add({notch_bottom + wall, notch_y}, {wall, 0.04});
  out.member_half_extents = lay.member_half;
  const int member =
      dut.add_held_member(kLeftArm, lay.member_half, lay.member_mass_kg, member_half_len);

  int phase = kReach;
  int64_t n = 0;
  auto sample = [&] {
    if (n++ % 10 != 0) return;
    TrussSample s;
    s.t = dut.time_s();
    s.phase = phase;
    s.base = dut.base_pose();
    s.base_velocity = dut.base_velocity();
    s.com = dut.center_of_mass();
    s.tool_right = dut.tool_pose(kRightArm);
    s.tool_left = dut.tool_pose(kLeftArm);
    s.ref_right = dut.reference(kRightArm);
    s.ref_left = dut.reference(kLeftArm);
    s.q_right = dut.q(kRightArm);
    s.q_left = dut.q(kLeftArm);
    s.member = dut.member_pose(member);
    s.member_wrench = dut.member_wrench(member);
    out.samples.push_back(s);
  };
  // Minimum-jerk reference of one arm from where it is to `goal` over `duration` s, then
  // `settle` s holding it.
  auto move = [&](int arm, const Eigen::Vector3d& goal, double duration, double settle) {
    const Eigen::Vector3d start = dut.reference(arm);
    const int steps = static_cast<int>(std::lround(duration / p.dt));
    for (int k = 1; k <= steps; ++k) {
      dut.set_reference(arm, start + robot::minimum_jerk(double(k) / steps)(0) * (goal - start));
      dut.step();
      sample();
    }
    for (int k = 0; k < static_cast<int>(std::lround(settle / p.dt)); ++k) {
      dut.step();
      sample();
    }
  };
  const Eigen::Vector2d com0 = dut.center_of_mass();
  const Eigen::Vector3d base0 = dut.base_pose();
  sample();
  // Scene (i): the right hand reaches the handle; the base recoils (free-floating).
  const Eigen::Vector3d handle_face(lay.handle_center.x() - lay.handle_half.x(),
                                    lay.handle_center.y(), 0.0);
  move(kRightArm, handle_face, 3.0, 1.5);
  for (const auto& s : out.samples)
    out.com_drift_m = std::max(out.com_drift_m, (s.com - com0).norm());
  out.base_drift_m = (dut.base_pose().head<2>() - base0.head<2>()).norm();
  dut.berth(kRightArm, handle);
  out.berthed = true;
  phase = kBerthed;
  move(kRightArm, dut.tool_pose(kRightArm), 0.5, 0.5);
  // Scenes (ii)–(iii): carry the member to the notch, insert, press, latch.
  phase = kCarry;
  const double tool_at_bottom = notch_bottom - 2.0 * member_half_len;
  // Turn the member clear of the node, then line it up 5 cm before the notch.
  move(kLeftArm, Eigen::Vector3d(tool_at_bottom - 0.19, notch_y + 0.10, 0.0), 2.5, 0.5);
  move(kLeftArm, Eigen::Vector3d(tool_at_bottom - 0.17, notch_y, 0.0), 1.5, 1.5);
  phase = kInsert;
  move(kLeftArm, Eigen::Vector3d(tool_at_bottom, notch_y, 0.0), 2.0, 0.5);
  const double push = press_force_n / p.gains.k_p(0, 0);
  move(kLeftArm, Eigen::Vector3d(tool_at_bottom + push, notch_y, 0.0), 0.5, 1.5);
  Eigen::Vector3d measured = Eigen::Vector3d::Zero();
  double expected = 0.0;
  const int avg = 200;
  for (int k = 0; k < avg; ++k) {
    dut.step();
    sample();
    measured += dut.member_wrench(member) / avg;
    expected += p.gains.k_p(0, 0) * (dut.tool_pose(kLeftArm).x() - dut.reference(kLeftArm).x()) /
                avg;
  }
  out.press_force_n = measured.x();
  out.press_force_expected_n = expected;
  dut.latch(member, bottom);
  phase = kLatched;
  move(kLeftArm, Eigen::Vector3d(tool_at_bottom - 0.10, notch_y, 0.0), 1.5, 1.0);
  const Eigen::Vector3d mp = dut.member_pose(member);
  out.installed = std::abs(mp.x() + member_half_len - notch_bottom) < 0.002 &&
                  std::abs(mp.y() - notch_y) < lay.clearance + 1e-3 && !dut.holding(kLeftArm);
  return out;
}

}  // namespace hrc::space
