// A reactive potential-field controller (Khatib 1986): at each control tick, attraction to a goal
// plus repulsion from the nearest obstacles gives a joint velocity, limited in position, velocity
// and acceleration, and taken only when its motion is certified free.
//
// Attraction: to a joint goal, gain (goal - q); to a timed joint reference r(t) (a trajectory to track,
// reference.hpp), r'(t) + gain (r(t) - q), its clock t running while the arm keeps up with it (moving,
// within tracking_tolerance of r(t)), waiting otherwise, and back up to speed within the arm's
// acceleration limits; to a link pose, the damped least-squares joint
// motion of the task velocity gain (position error, rotation vector error) through the link's
// Jacobian, plus null_gain (rest - q) projected into the Jacobian's (damped) null space.
// Repulsion, as a velocity damper (Faverjon & Tournassoud 1987) that gives way to moving obstacles:
// each robot body nearer than `influence` to its nearest obstacle, and each self pair that near,
// may close on it along their witness points at most at (approach_speed + c) (d - d_s) / (rho - d_s),
// c the speed at which the obstacle's witness point came toward the arm over the last tick (its
// pose change, capped at its speed bound), through the point Jacobians; the velocity is projected
// onto these bounds. So at rho the arm may approach at approach_speed, at d_s it backs off as fast
// as the obstacle comes, and below d_s the pair is pushed apart. d is the clearance less the
// distance the obstacle covers in `anticipation` seconds at c (a fast obstacle pushes the arm back
// before it arrives), and rho the influence, capped for a joint goal at the pair's clearance there
// (goal relief): the goal stays reachable however near obstacles it lies. Motion along an obstacle
// is never held back. The speed bounds themselves enter only the safety rule: an obstacle at rest
// repels as a static one, however fast it may move.
//
// Safety (rule kBackup, the default). A step is taken only if, after it, the arm keeps a certified
// way out: a backup motion free over the next `backup_horizon` seconds against every moving
// obstacle's forward-reachable set (reach.hpp, reach_certifier.hpp). Backups: hold (brake along the
// step's line at the acceleration limits, then rest), dash (speed up along the step's line at the
// acceleration limits for a while, then brake: out of the way along the field's direction; its
// whole line certified by the exact segment check), retreat (brake, then replay the record of
// certified motion backwards toward the haven it started from, record.hpp, then rest there) and
// turn (steer, at the acceleration limits, toward a velocity that takes the robot body nearest a
// moving obstacle out of that obstacle's line or away from it, keep it, then brake: the one backup
// that leaves the step's line; certified piece by piece, each piece's sweep bound by its posed
// distances or, tick by tick, by the exact segment check). The
// step and its stop are certified free of the static obstacles and of self-collision by the exact
// segment check; the record is made of such steps. Candidates, first kept wins: the desired
// velocity, blends of it with the braking velocity, braking alone, each with hold, the dashes, the
// retreat and the turns; the candidates after the first with a backup certified for half the
// horizon are not tried (an evading step would take that one). When none keeps a backup for the
// whole horizon the arm evades (kEvading): the first candidate and backup certified for min(the
// longest available, half the horizon), else the tail of the backup it is committed to, which
// keeps the certificate it was given.
// Rule kStop (the rule before it): a step is taken if its motion and the stop after it are free
// against every obstacle grown by its speed bound times (dt + T), T the stop time; if none is, the
// arm is commanded to rest (kBlocked), the one case where the acceleration limit gives way.
// Rule kNone: the field alone, nothing certified (for comparison).
// Speed and separation monitoring (ISO/TS 15066): the protective separation distance of the
// commanded velocity, v_h (dt + T) + the stop distance of the robot body nearest a moving obstacle
// + padding, v_h that obstacle's speed bound, is reported beside the separation; under kBackup the
// desired velocity is scaled down until it is no more than the separation.
#pragma once

#include <algorithm>
#include <cstdint>
#include <memory>
#include <optional>
#include <unordered_map>
#include <utility>
#include <vector>

#include "planning/inverse_kinematics.hpp"
#include "collision/motion.hpp"
#include "collision/world.hpp"
#include "reactive/reach_certifier.hpp"
#include "reactive/record.hpp"
#include "reactive/reference.hpp"

namespace fieldplan {

enum class ReactiveStatus : int32_t { kMoving = 0, kReached = 1, kBlocked = 2, kLocalMinimum = 3, kEvading = 4 };

// The safety rule a step follows (see above).
enum class ReactiveRule : int32_t { kBackup = 0, kStop = 1, kNone = 2 };

// A joint configuration, a timed joint reference ending at one, or a link pose.
struct ReactiveGoal {
  bool is_pose = false;
  std::vector<double> q;                // joint goal (n_dof): where a reference ends
  std::shared_ptr<const JointReference> reference;  // none: a fixed joint goal
  double joint_tolerance = 1e-3;        // [rad | m] joint goal, every joint
  LinkGoal pose;                        // pose goal
};

// A default-constructed ReactiveOptions holds the defaults of ReactiveController's arguments (which
// reads them from here).
struct ReactiveOptions {
  Scope scope = kScopeAll;
  double padding = 0.0;         // [m] clearance every certified step keeps
  double gain = 2.0;            // [1/s] attraction
  double approach_speed = 0.5;  // [m/s] approach allowed at `influence`
  double influence = 0.15;      // [m] repulsion range
  double safety_distance = 0.01;  // [m] d_s: nearer than this a pair is pushed apart
  double anticipation = 0.25;   // [s] repulsion sees approaching obstacles this much nearer per m/s
  double damping = 0.01;        // [m] damped least squares lambda (pose goals)
  double null_gain = 1.0;       // [1/s] attraction to the rest posture (pose goals)
  double stall_speed = 1e-3;    // [rad/s] below this the field is at rest
  double stall_time = 0.5;      // [s] at rest short of the goal this long: a local minimum
  int64_t max_samples = 1024;   // per certified step
  ReactiveRule rule = ReactiveRule::kBackup;
  double backup_horizon = 1.0;  // [s] a step keeps a backup certified this long (kBackup)
  double tracking_tolerance = 0.05;  // [rad | m] a reference waits while the arm is farther from it
  std::vector<double> lower, upper, max_velocity, max_acceleration, rest;  // per joint
  std::vector<char> movable;                                               // per joint
};

struct ReactiveStep {
  std::vector<double> q, velocity;  // the commanded next configuration and joint velocity
  ReactiveStatus status = ReactiveStatus::kMoving;
  double clearance = 0.0;  // [m] certified lower bound over the step (obstacles where they are now)
  int pair = -1;           // the nearest pair of the scope, -1: none
  double distance = 0.0;   // [m] its signed distance at q
  double position_error = 0.0, orientation_error = 0.0, joint_error = 0.0;  // at q
  double blend = 1.0;      // fraction of the desired velocity the step kept (0: braking or rest)
  double horizon = 0.0;    // [s] the step and the backup after it are certified free this long (kBackup)
  double separation = std::numeric_limits<double>::infinity();  // [m] to the nearest moving obstacle
  double protective_distance = 0.0;  // [m] ISO/TS 15066 protective separation distance of the command
  double speed_scale = 1.0;          // the factor separation monitoring kept of the desired velocity
  int32_t backup = -1;  // the backup the arm is committed to after the step (kBackup): 0 hold,
                        // 1 retreat, 2 dash, 3 turn; -1 none
  int64_t n_boolean = 0, n_distance = 0;
};

class ReactiveController {
 public:
  ReactiveController(std::shared_ptr<const CollisionWorld> world, ReactiveOptions options, ReactiveGoal goal);

  // The step from q (n_dof, within the limits) over dt > 0 [s]. Holds the world's lock.
  ReactiveStep step(const double* q, double dt);

  void set_goal(ReactiveGoal goal);
  // Forgets the commanded velocity (the arm is at rest) and the stall timer.
  void reset();
  const std::vector<double>& velocity() const { return velocity_; }
  // [s] the clock of the goal's reference (0 without one).
  double reference_time() const { return reference_time_; }

 private:
  // desired_ toward the goal from q, over a tick of dt [s] (a reference is fed forward over it).
  void attraction(const PosedWorld& pw, const double* q, double dt, ReactiveStep& out);
  // Each obstacle's motion since the last step, from its pose then and now (the last step's dt).
  void observe_obstacles(double dt);
  // [m/s] the velocity of point p (world) of static body s over the last step, capped at its bound.
  Vec3 obstacle_velocity(int s, Vec3 p) const;
  // The approach-speed bounds of the pairs within reach; sets out's nearest pair and distance.
  void repulsion(PosedWorld& pw, ReactiveStep& out);
  // desired_ projected onto the approach-speed bounds.
  void damp();
  // The self pairs' relief and the robot posed at a joint goal (the caller holds the world's lock).
  void goal_relief();
  // [m] the repulsion range of pair p of the scope (goal relief).
  double relief(int p);
  // [m] min(influence, pair p's least clearance at the joint goal, or along the reference's samples).
  double relief_at_goal(int p);
  double stop_time(const std::vector<double>& v) const;
  // desired_ within the velocity and acceleration limits, slow enough to stop before the position limits.
  void limit(const double* q, double dt);
  // Is the step with velocity v, and the stop after it, certified free (see the header comment)?
  bool certified(const double* q, const std::vector<double>& v, double dt, ReactiveStep& out);
  // Lower bound [m] of every pair's distance along the straight motion q -> end, obstacles grown by
  // their speed bound over `horizon` [s], from the distances repulsion found at q (a body with
  // nothing within its search range counts as at that range).
  double distance_bound(const double* q, const double* end, double horizon);
  // The same with the arm at rest at q: no more than distance_bound of any motion from q.
  double rest_bound(double horizon) const;

  // The backups (rule kBackup). A candidate velocity v is commanded for one tick from q (lead 1), or
  // not (lead 0: the arm brakes from its last command v), then the arm brakes along v's line.
  // kDash: along v's line, speeding up at the acceleration limits for a while, then braking to rest.
  // kTurn: steer toward a velocity out of the nearest moving obstacle's way, keep it, then brake.
  enum class Backup : int32_t { kHold, kRetreat, kDash, kTurn };
  // [s] how long the backup after such a tick stays certified (up to backup_horizon).
  double backup_horizon(const double* q, const std::vector<double>& v, double dt, int lead, Backup kind);
  // A dash after a lead tick at v: the command is f v, f = 1 in the lead tick, then for `cruise`
  // ticks f <- min(F, f + A dt) (F: the velocity limits along the line; A = 1 / stop_time(v): the
  // acceleration limits), then f <- max(0, f - A dt) until rest (as braking does).
  struct Dash {
    double F = 1.0, A = 0.0;
    int cruise = 0;
    // the factor of the next tick's command after one of factor f, `left` cruise ticks to go
    double next(double f, int& left, double dt) const {
      if (left > 0) return --left, std::min(F, f + A * dt);
      return std::max(0.0, f - A * dt);
    }
  };
  Dash dash(const std::vector<double>& v, int cruise) const;
  // The dash's factors' partial sums: dash_at_[k] dt-multiples of v covered after k ticks (the lead
  // tick first) until rest; returns the ticks.
  int dash_path(const Dash& d, double dt);
  // [s] how long the dash after a lead tick at v from q stays clear of the reachable sets (up to
  // `until`), and is its whole line, from q to where it rests, free of the obstacles as they are now
  // and of self-collision (checked only when the horizon beats `beat`; else -inf is returned)?
  double dash_horizon(const double* q, const std::vector<double>& v, double dt, const Dash& d, double beat,
                      ReactiveStep& out);
  // The target velocities of the turns from q (posed in pw): per escape direction e of the robot body
  // nearest a moving obstacle (the witness direction from the obstacle, and its part across the
  // obstacle's estimated velocity), J^T e scaled to the velocity limits; into turn_targets_.
  void turn_targets(PosedWorld& pw);
  // The turn after a lead tick at v from q toward `target`: the configurations from q (turn_q_, one
  // per tick, q first; at rest at the last) and the commands after the lead tick (turn_v_); false
  // when it leaves the position limits.
  bool turn_path(const double* q, const std::vector<double>& v, const double* target, double dt);
  // [s] how long the turn in turn_q_ stays clear of the reachable sets (up to backup_horizon), and
  // is its whole path free of the obstacles as they are now and of self-collision (checked only
  // when the horizon beats `beat`; else -inf is returned)?
  double turn_horizon(const double* q, double dt, double beat, ReactiveStep& out);
  // Is every configuration within margin[m] (per robot body [m]) of `key` free of the obstacles as
  // they are now and of self-collision, by the distances posed at key?
  bool near_free(const double* key, const double* margin, ReactiveStep& out);
  // [s] how long replaying the record backwards from its end, starting t seconds from now, stays
  // certified (up to `until`).
  double retreat_horizon(double t, double dt, double until);
  // [s] window [t0, t1] certified with the arm within margin of configuration `key` (posed here),
  // itself within offset of q (per robot body, [m]).
  double window(const double* key, const double* margin, const double* offset, double t0, double t1);
  // Per robot body: how far its points move [m] along the straight motion a -> b (link rates).
  void line_sweep(const double* a, const double* b, std::vector<double>& out) const;
  // Braking from velocity v at `from` (as the braking velocity does, tick by tick): the ticks until
  // the command is 0 (counting that one), the stop point into `stop`.
  int brake(const double* from, const std::vector<double>& v, double dt, std::vector<double>& stop) const;
  // The factor separation monitoring keeps of the desired velocity, and the protective distance [m]
  // of velocity v from q.
  double protective_distance(const double* q, const std::vector<double>& v, double dt) const;
  double separation_scale(const double* q, double dt) const;
  // The record after this step's command (appended, or popped by a retreat).
  void keep_record(const double* q, double dt, bool popped);

  std::shared_ptr<const CollisionWorld> world_;
  ReactiveOptions o_;
  ReactiveGoal goal_;
  SegmentChecker checker_;
  std::vector<double> velocity_, desired_, candidate_, braking_, end_, task_null_;
  std::vector<double> jac_, body_distance_, self_distance_;
  std::vector<char> locked_;  // joints the pose task leaves out this tick
  std::vector<double> self_relief_;  // [m] repulsion range of each self pair of the scope
  std::unordered_map<int, double> world_relief_;  // world pair -> range, those met since relief_layout_
  uint64_t relief_layout_ = 0;  // the world's obstacle layout world_relief_ was made for
  std::vector<QueryScratch> goal_pose_;  // the robot posed at a joint goal, or along its reference
  // Tracking a reference: its clock [s] and the rate it ran at last step, the rate it runs at this
  // step, its position at the clock and where it is one tick on, the mean velocity between them.
  double reference_time_ = 0.0, reference_rate_ = 0.0, reference_step_rate_ = 0.0;
  std::vector<double> reference_q_, reference_v_, reference_ahead_;
  WarmStarts warm_;                     // GJK warm starts from step to step ...
  std::optional<uint64_t> warm_layout_;  // ... for this world layout (none: empty them first)
  std::vector<double> gradient_, limit_;  // approach-speed bounds g . v <= limit, n_dof per g
  size_t constraints_ = 0;
  double stalled_ = 0.0;  // [s] at rest short of the goal
  // What this step and the one before saw of the obstacles: their poses, the world's obstacle
  // generation and the step's dt; motion_rate_ is 1 / the time between them (0: motion unknown).
  std::vector<Pose> seen_pose_, last_pose_;
  uint64_t seen_generation_ = 0;
  double seen_dt_ = 0.0, motion_rate_ = 0.0;
  // Rule kBackup: the moving obstacles' reachable sets, the certified motion so far, the backup the
  // arm is committed to (`until` [s] on the controller's clock: certified free until then; popping:
  // a retreat replaying the record).
  ReachCertifier reach_;
  MotionRecord record_;
  struct Commitment {
    bool valid = false;
    Backup kind = Backup::kHold;
    bool popping = false;
    double until = 0.0;
    Dash dash;        // kDash: its profile, ...
    double f = 1.0;   // ... the factor of the last command and its cruise ticks to go
    int left = 0;
  } committed_;
  struct Option {
    double blend;
    Backup kind;
    Dash dash;
    double horizon;
    int turn = -1;  // kTurn: its commands in turn_options_
  };
  std::vector<Option> options_;  // an evading step's candidates
  std::vector<double> dash_dir_, dash_at_, dash_unit_, margin_;  // the committed dash's line (its lead velocity)
  // The turns: their target velocities this tick, the one being certified (configurations, commands
  // after the lead tick, per-body travel along it from q), the commands of those an evading step may
  // take, and the committed one's commands with the index of the next.
  std::vector<std::vector<double>> turn_targets_, turn_options_;
  std::vector<double> turn_q_, turn_v_, turn_travel_, committed_turn_;
  size_t committed_turn_at_ = 0;
  double clock_ = 0.0;  // [s] the sum of the steps' dt
  uint64_t record_layout_ = 0;
  std::vector<double> stop_, sweep_, offset_, zero_, popped_;
  std::vector<std::pair<int, int>> pieces_;  // of the record, still to certify
  QueryScratch posed_q_;              // the robot posed at this step's q ...
  const double* posed_key_ = nullptr;  // ... which is here
};

}  // namespace fieldplan
