#include "reactive/reactive.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <shared_mutex>
#include <stdexcept>
#include <string>

#include "planning/jacobian.hpp"

namespace fieldplan {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// Blends of the desired velocity with braking tried after the desired one fails.
constexpr double kBlends[] = {1.0, 0.5, 0.25, 0.0};
// [m] damping of the null-space projector: small, so the rest posture barely leaks into the task
// (the leak is lambda^2 / (sigma^2 + lambda^2) of it along each task direction of gain sigma).
constexpr double kNullDamping = 1e-4;
// Projection passes over the approach-speed bounds (the nearest few interact little).
constexpr int kDamperPasses = 3;
// [rad | m] a joint this near a limit counts as at it; rounds of leaving such joints out.
constexpr double kLimitBand = 1e-3;
constexpr int kLimitRounds = 3;
// [m] below a distance found, for its error (GJK's is below 1e-12 + 1e-10 of the distance)
constexpr double kDistanceSlack = 1e-9;
// [m] a retreat's record is certified in pieces along which no robot body point moves farther.
constexpr double kChunkSweep = 0.08;
// Windows a retreat's check may take (each poses a configuration); past them the retreat counts as
// certified only as far as it got.
constexpr int kRetreatWindows = 24;
// Ticks each backup window is widened by on both sides (the braking tick count's rounding).
constexpr int kWindowSlack = 4;
// Configurations of a reference, evenly spaced in time, at which its relief is taken.
constexpr int kReferenceSamples = 32;
// [m] how far separation monitoring looks for the nearest moving obstacle.
constexpr double kSeparationRange = 2.0;
// [s] how long the dashes speed up (or keep their speed) before braking.
constexpr double kDashes[] = {0.1, 0.2, 0.4};
// An evading arm takes the first step (by progress) whose backup is certified this fraction of
// backup_horizon, or as long as any is when none is.
constexpr double kEnoughHorizon = 0.5;
// Windows a dash's check may take; past them it counts as certified only as far as it got.
constexpr int kDashWindows = 16;
// [s] how long a turn steers toward (and keeps) its target velocity before braking.
constexpr double kTurnSeconds = 0.4;
// Windows a turn's check against the reachable sets may take (as kDashWindows), and pieces its
// static check may pose or segments it may check exactly; past those it is not certified.
constexpr int kTurnWindows = 24;
constexpr int kTurnStaticChecks = 96;
// The part of the witness direction across a moving obstacle's velocity is a turn's direction only
// when it is at least this long (a unit witness direction; shorter: the body is nearly in its line
// ahead or behind, and the side to step to is ill-defined).
constexpr double kTurnAcross = 0.05;

// The horizon [s], up to H, a backup of `ticks` ticks of dt [s] is certified for against the
// reachable sets, piece by piece in time order: `piece_end(a)` is the last tick of the piece from
// tick a, `check(a, b, t0, t1)` the time [s] the window over ticks a..b (times t0..t1) certifies up
// to; after at most `budget` pieces the backup counts as certified as far as it got. Once all are
// certified, `rest(t0)` certifies the backup at rest at its end from t0 to H.
template <class PieceEnd, class Check, class Rest>
double piecewise_horizon(int ticks, int budget, double dt, double H, PieceEnd piece_end, Check check, Rest rest) {
  const double slack = kWindowSlack * dt;
  double h = 0.0;
  int a = 0;
  while (a < ticks && h < H) {
    const int b = piece_end(a);
    if (budget-- == 0) return h;
    const double t0 = std::max(0.0, a * dt - slack), t1 = std::min(H, b * dt + slack);
    const double got = check(a, b, t0, t1);
    if (got < t1) return std::max(h, got);
    h = b * dt;
    a = b;
  }
  return h < H ? rest(std::max(0.0, ticks * dt - slack)) : h;
}

void expect_joints(const std::vector<double>& v, int n, const char* what) {
  if (static_cast<int>(v.size()) != n) throw std::invalid_argument(std::string(what) + " must have n_dof values");
}

}  // namespace

// [s] to stop from joint velocity v, braking along the same line at the acceleration limits.
double ReactiveController::stop_time(const std::vector<double>& v) const {
  double t = 0.0;
  for (size_t i = 0; i < v.size(); ++i) t = std::max(t, std::fabs(v[i]) / o_.max_acceleration[i]);
  return t;
}

ReactiveController::ReactiveController(std::shared_ptr<const CollisionWorld> world, ReactiveOptions options,
                                       ReactiveGoal goal)
    : world_(std::move(world)),
      o_(std::move(options)),
      checker_(*world_, o_.scope, o_.padding, o_.max_samples) {
  const int n = world_->kin.n_dof;
  expect_joints(o_.lower, n, "lower");
  expect_joints(o_.upper, n, "upper");
  expect_joints(o_.max_velocity, n, "max_velocity");
  expect_joints(o_.max_acceleration, n, "max_acceleration");
  expect_joints(o_.rest, n, "rest");
  if (o_.movable.empty()) o_.movable.assign(n, 1);
  if (static_cast<int>(o_.movable.size()) != n) throw std::invalid_argument("movable must have n_dof entries");
  for (int i = 0; i < n; ++i)
    if (!(o_.max_velocity[i] > 0.0) || !(o_.max_acceleration[i] > 0.0) || !std::isfinite(o_.max_velocity[i]) ||
        !std::isfinite(o_.max_acceleration[i]))
      throw std::invalid_argument("velocity and acceleration limits must be finite and > 0");
  velocity_.assign(n, 0.0);
  set_goal(std::move(goal));
}

void ReactiveController::set_goal(ReactiveGoal goal) {
  const int n = world_->kin.n_dof;
  if (goal.is_pose) {
    if (goal.pose.link < 0 || goal.pose.link >= world_->kin.n_links)
      throw std::invalid_argument("goal link out of range");
  } else {
    expect_joints(goal.q, n, "goal");
    if (goal.reference && goal.reference->n_dof() != n) throw std::invalid_argument("reference must have n_dof joints");
  }
  goal_ = std::move(goal);
  stalled_ = 0.0;
  reference_time_ = reference_rate_ = 0.0;
  reference_q_.assign(n, 0.0);
  reference_v_.assign(n, 0.0);
  reference_ahead_.assign(n, 0.0);
  std::shared_lock<std::shared_mutex> lock(world_->mutex);
  goal_relief();
}

void ReactiveController::goal_relief() {
  const CollisionWorld& w = *world_;
  const int ns = w.n_self(o_.scope);
  self_relief_.assign(ns, o_.influence);
  world_relief_.clear();
  relief_layout_ = w.layout;
  if (goal_.is_pose) return;
  // a reference is sampled evenly in time, its end included: the pairs it passes near repel only
  // within their least clearance there, so the arm tracks it as it was planned
  const int K = goal_.reference ? kReferenceSamples : 1;
  goal_pose_.resize(K);
  std::vector<double> q(w.kin.n_dof), v(w.kin.n_dof);
  for (int k = 0; k < K; ++k) {
    if (goal_.reference) goal_.reference->sample(goal_.reference->duration() * k / (K - 1), q.data(), v.data());
    goal_pose_[k].fit(w);
    pose_chunk<1>(w, goal_pose_[k], goal_.reference ? q.data() : goal_.q.data(), 1);
  }
  for (int p = 0; p < ns; ++p) self_relief_[p] = relief_at_goal(p);
}

double ReactiveController::relief_at_goal(int p) {
  double least = o_.influence + o_.padding;
  for (QueryScratch& posed : goal_pose_) {
    PosedWorld goal(*world_, posed, 1, 0);
    least = std::min(least, goal.pair_distance(o_.scope, p, least).distance);
  }
  return std::max(0.0, std::min(o_.influence, least - o_.padding));
}

double ReactiveController::relief(int p) {
  // A pair nearer than `influence` at a joint goal repels only within its goal clearance (as the
  // planner's field), so the goal stays a rest point; moving obstacles keep the whole influence.
  // World pairs are evaluated when repulsion first meets them after a layout change: a point
  // cloud replaced every tick gives new pairs every tick, of which repulsion uses a few.
  const CollisionWorld& w = *world_;
  const int ns = w.n_self(o_.scope);
  if (p < ns) return self_relief_[p];
  if (goal_.is_pose || w.static_speed[w.world_pairs[p - ns].b] > 0.0) return o_.influence;
  if (relief_layout_ != w.layout) world_relief_.clear(), relief_layout_ = w.layout;
  const auto known = world_relief_.find(p);
  if (known != world_relief_.end()) return known->second;
  return world_relief_[p] = relief_at_goal(p);
}

void ReactiveController::reset() {
  std::fill(velocity_.begin(), velocity_.end(), 0.0);
  stalled_ = 0.0;
  seen_pose_.clear();
  warm_layout_.reset();
  reach_.forget();
  record_.stop();
  committed_.valid = false;
}

void ReactiveController::attraction(const PosedWorld& pw, const double* q, double dt, ReactiveStep& out) {
  const KinematicTree& k = world_->kin;
  const int n = k.n_dof;
  if (!goal_.is_pose) {
    const JointReference* r = goal_.reference.get();
    if (r) {
      // The reference's clock runs at a rate s in [0, 1] (see step): 0 while the arm is farther than
      // the tolerance from it, else back up toward 1 no faster than lets the arm's joints, moving
      // at s times the reference's velocity, keep to half their acceleration limits.
      r->sample(reference_time_, reference_q_.data(), reference_v_.data());
      double lag = 0.0, ramp = kInf;
      for (int i = 0; i < n; ++i) {
        if (!o_.movable[i]) continue;
        lag = std::max(lag, std::fabs(reference_q_[i] - q[i]));
        if (reference_v_[i] != 0.0) ramp = std::min(ramp, 0.5 * o_.max_acceleration[i] / std::fabs(reference_v_[i]));
      }
      const bool keeps_up = lag <= o_.tracking_tolerance && reference_time_ < r->duration();
      reference_step_rate_ = keeps_up ? std::min(1.0, reference_rate_ + ramp * dt) : 0.0;
      // fed forward: the reference's mean velocity over the tick, so a tick moving by it lands on
      // the reference's next sample (its velocity at the tick's start would lag by a dt^2 / 2)
      r->sample(reference_time_ + reference_step_rate_ * dt, reference_ahead_.data(), reference_v_.data());
      for (int i = 0; i < n; ++i) reference_v_[i] = (reference_ahead_[i] - reference_q_[i]) / dt;
    }
    double worst = 0.0;
    for (int i = 0; i < n; ++i) {
      if (!o_.movable[i]) continue;
      const double e = goal_.q[i] - q[i];
      desired_[i] = r ? reference_v_[i] + o_.gain * (reference_q_[i] - q[i]) : o_.gain * e;
      worst = std::max(worst, std::fabs(e));
    }
    out.joint_error = worst;
    if (worst <= goal_.joint_tolerance && (!r || reference_time_ >= r->duration())) out.status = ReactiveStatus::kReached;
    return;
  }
  const LinkGoal& g = goal_.pose;
  const Pose T = pw.link_pose(g.link);
  const Vec3 p = T.translation();
  const GoalError e = goal_error(T, g);
  const Vec3 ep = e.position, eo = e.rotation;
  out.position_error = norm(ep);
  out.orientation_error = norm(eo);
  if (e.within(g)) out.status = ReactiveStatus::kReached;
  const int rows = g.orientation ? 6 : 3;
  jac_.resize(6 * static_cast<size_t>(n));
  frame_jacobian(k, pw, g.link, p, jac_.data());
  const double task[6] = {o_.gain * ep.x, o_.gain * ep.y, o_.gain * ep.z,
                          o_.gain * eo.x, o_.gain * eo.y, o_.gain * eo.z};
  std::vector<double>& back = candidate_;  // scratch until the candidates are formed
  back.resize(n);
  locked_.assign(o_.movable.begin(), o_.movable.end());
  for (int i = 0; i < n; ++i) locked_[i] = !locked_[i];
  // A joint at a limit that the task drives further out leaves the task, which is solved again
  // by the others (else the damped solution stalls against the limit).
  for (int round = 0; round < kLimitRounds; ++round) {
    for (int r = 0; r < rows; ++r)
      for (int i = 0; i < n; ++i)
        if (locked_[i]) jac_[r * n + i] = 0.0;
    damped_least_squares(jac_.data(), rows, n, o_.damping, task, desired_.data());
    // the rest posture, in what the task leaves free: v0 - J+ J v0
    task_null_.assign(n, 0.0);
    double jv[6] = {0, 0, 0, 0, 0, 0};
    for (int i = 0; i < n; ++i) {
      if (locked_[i]) continue;
      const double v0 = o_.null_gain * (o_.rest[i] - q[i]);
      task_null_[i] = v0;
      for (int r = 0; r < rows; ++r) jv[r] += jac_[r * n + i] * v0;
    }
    damped_least_squares(jac_.data(), rows, n, kNullDamping, jv, back.data());
    bool more = false;
    for (int i = 0; i < n; ++i) {
      desired_[i] += task_null_[i] - back[i];
      if (locked_[i]) continue;
      const bool out_hi = q[i] >= o_.upper[i] - kLimitBand && desired_[i] > 0.0;
      const bool out_lo = q[i] <= o_.lower[i] + kLimitBand && desired_[i] < 0.0;
      if (out_hi || out_lo) locked_[i] = 1, more = true;
    }
    if (!more) break;
  }
}

void ReactiveController::observe_obstacles(double dt) {
  const CollisionWorld& w = *world_;
  const size_t O = w.obstacles.size();
  const bool known = seen_generation_ == w.generation && seen_pose_.size() == O && seen_dt_ > 0.0;
  motion_rate_ = known ? 1.0 / seen_dt_ : 0.0;
  last_pose_.swap(seen_pose_);
  seen_pose_.resize(O);
  for (size_t o = 0; o < O; ++o) seen_pose_[o] = w.obstacles[o].pose;
  seen_generation_ = w.generation;
  seen_dt_ = dt;
}

Vec3 ReactiveController::obstacle_velocity(int s, Vec3 p) const {
  const CollisionWorld& w = *world_;
  const int o = w.static_obstacle[s];
  const double bound = w.obstacles[o].speed;
  if (motion_rate_ == 0.0 || bound == 0.0) return {};
  const Pose& now = w.obstacles[o].pose;  // p moved here from where the last tick's pose put it
  const Vec3 v = motion_rate_ * (p - last_pose_[o].apply(now.rotate_inv(p - now.translation())));
  const double speed = norm(v);
  return speed > bound ? (bound / speed) * v : v;
}

void ReactiveController::repulsion(PosedWorld& pw, ReactiveStep& out) {
  const CollisionWorld& w = *world_;
  const KinematicTree& k = w.kin;
  const size_t n = static_cast<size_t>(k.n_dof);
  const double cutoff = o_.influence + o_.padding;
  const double look = o_.anticipation * w.max_static_speed;  // fast obstacles are seen farther
  out.distance = kInf;
  // Along a pair's witness direction u the arm approaches at g . v, g = J_a(p_a)^T u - J_b(p_b)^T u,
  // and the obstacle at c = -u . (its witness point's velocity, as last seen). The pair may close at
  // most at (approach_speed + c) (d - d_s) / (rho - d_s): at rho the arm may still approach at
  // approach_speed, at d_s it gives way as fast as the obstacle comes.
  constraints_ = 0;
  auto bound = [&](int p, double d, double clearance, Vec3 obstacle_velocity, int la, Vec3 pa, int lb, Vec3 pb,
                   Vec3 centre_a) {
    const double rho = relief(p);
    if (o_.approach_speed == 0.0 || !(rho > 0.0)) return;  // a pair touching at its goal does not repel
    const Vec3 u = separation_direction(pa, pb, d, centre_a);  // from a toward b
    if (norm2(u) == 0.0) return;
    const double closing = std::max(0.0, -dot(u, obstacle_velocity));  // [m/s] the obstacle's approach
    clearance -= o_.anticipation * closing;
    if (!(clearance < rho)) return;
    const double ds = std::min(o_.safety_distance, 0.5 * rho);
    const size_t c = constraints_++;
    if (gradient_.size() < (c + 1) * n) gradient_.resize((c + 1) * n), limit_.resize(c + 1);
    double* g = gradient_.data() + c * n;
    std::fill(g, g + n, 0.0);
    add_jacobian_transpose(k, pw, la, pa, u, 1.0, g);
    if (lb >= 0) add_jacobian_transpose(k, pw, lb, pb, u, -1.0, g);
    limit_[c] = (o_.approach_speed + closing) * (clearance - ds) / (rho - ds) - closing;
  };
  const int Bm = w.robot.size();
  body_distance_.assign(Bm, cutoff + look);
  if (o_.scope != kScopeSelf) {
    const int offset = w.n_self(o_.scope);
    for (int m = 0; m < Bm; ++m) {
      if (!w.has_world[m]) continue;
      const Nearest nr = pw.body_nearest(m, cutoff + look);
      if (nr.pair < 0) continue;
      const double d = nr.score;
      body_distance_[m] = d;
      if (d < out.distance) out.distance = d, out.pair = offset + nr.pair;
      const int s = w.world_pairs[nr.pair].b;
      const Vec3 centre = pw.link_pose(w.body_link[m]).apply(w.robot.bodies[m].centre);
      bound(offset + nr.pair, d, d - o_.padding, obstacle_velocity(s, nr.pb), w.body_link[m], nr.pa, -1, nr.pb,
            centre);
    }
  }
  self_distance_.assign(w.n_self(o_.scope), cutoff);
  for (int p = 0; p < w.n_self(o_.scope); ++p) {
    const DistanceResult r = pw.pair_distance(o_.scope, p, cutoff);
    if (r.status == DistanceStatus::kAbove) continue;
    self_distance_[p] = r.distance;
    if (r.distance < out.distance) out.distance = r.distance, out.pair = p;
    const BodyPair bp = w.self_pairs[p];
    const Vec3 centre = pw.link_pose(w.body_link[bp.a]).apply(w.robot.bodies[bp.a].centre);
    bound(p, r.distance, r.distance - o_.padding, Vec3{}, w.body_link[bp.a], r.pa, w.body_link[bp.b], r.pb, centre);
  }
}

void ReactiveController::damp() {
  const int n = world_->kin.n_dof;
  for (int pass = 0; pass < kDamperPasses; ++pass) {
    bool changed = false;
    for (size_t c = 0; c < constraints_; ++c) {
      const double* g = gradient_.data() + c * n;
      double gv = 0.0, gg = 0.0;
      for (int i = 0; i < n; ++i) {
        const double gi = o_.movable[i] ? g[i] : 0.0;
        gv += gi * desired_[i];
        gg += gi * gi;
      }
      if (gv <= limit_[c] || !(gg > 0.0)) continue;
      const double f = (gv - limit_[c]) / gg;
      for (int i = 0; i < n; ++i)
        if (o_.movable[i]) desired_[i] -= f * g[i];
      changed = true;
    }
    if (!changed) break;
  }
}

void ReactiveController::limit(const double* q, double dt) {
  const int n = world_->kin.n_dof;
  double scale = 1.0;  // one factor for all joints keeps the direction
  for (int i = 0; i < n; ++i)
    if (std::fabs(desired_[i]) > o_.max_velocity[i]) scale = std::min(scale, o_.max_velocity[i] / std::fabs(desired_[i]));
  for (int i = 0; i < n; ++i) {
    double v = o_.movable[i] ? desired_[i] * scale : 0.0;
    const double a = o_.max_acceleration[i];
    // slow enough to stop before a position limit
    if (std::isfinite(o_.upper[i])) v = std::min(v, std::sqrt(2.0 * a * std::max(0.0, o_.upper[i] - q[i])));
    if (std::isfinite(o_.lower[i])) v = std::max(v, -std::sqrt(2.0 * a * std::max(0.0, q[i] - o_.lower[i])));
    desired_[i] = std::clamp(v, velocity_[i] - a * dt, velocity_[i] + a * dt);
  }
}

bool ReactiveController::certified(const double* q, const std::vector<double>& v, double dt, ReactiveStep& out) {
  const CollisionWorld& w = *world_;
  const int n = w.kin.n_dof;
  const double stop = stop_time(v);
  // the distances repulsion found at q settle some steps without a query
  const double needed = o_.padding + kContactTol + kDistanceSlack;
  if (stop == 0.0) {  // at rest: free while the obstacles move for dt?
    const double horizon = o_.rule == ReactiveRule::kStop ? dt : 0.0;
    if (rest_bound(horizon) > needed) return true;
    QueryScratch& s = thread_scratch(w);
    pose_chunk<1>(w, s, q, 1);
    PosedWorld posed(w, s, 1, 0);
    posed.set_horizon(horizon);
    ++out.n_boolean;
    return !posed.any_collision(o_.scope, o_.padding);
  }
  end_.resize(n);
  const double reach = dt + 0.5 * stop;
  for (int i = 0; i < n; ++i) {
    end_[i] = q[i] + v[i] * reach;
    if (end_[i] < o_.lower[i] || end_[i] > o_.upper[i]) return false;
  }
  // rule kStop grows the moving obstacles by their speed bounds over the motion; under kBackup their
  // reachable sets are the backups' business, and the motion is checked against them as they are
  const double horizon = o_.rule == ReactiveRule::kStop ? dt + stop : 0.0;
  if (rest_bound(horizon) > needed && distance_bound(q, end_.data(), horizon) > needed) return true;
  // the time at t along q -> end is at most (dt + stop) t: constant speed, then braking (convex in t)
  checker_.set_horizon(horizon);
  const SegmentResult r = checker_.check(q, end_.data());
  out.n_boolean += r.n_boolean;
  out.n_distance += r.n_distance;
  return r.free;
}

double ReactiveController::rest_bound(double horizon) const {
  const CollisionWorld& w = *world_;
  const double grown = w.max_static_speed * horizon;
  double bound = kInf;
  if (o_.scope != kScopeSelf)
    for (int m = 0; m < w.robot.size(); ++m)
      if (w.has_world[m]) bound = std::min(bound, body_distance_[m] - grown);
  for (double d : self_distance_) bound = std::min(bound, d);
  return bound;
}

double ReactiveController::distance_bound(const double* q, const double* end, double horizon) {
  const CollisionWorld& w = *world_;
  const double grown = w.max_static_speed * horizon;
  double bound = kInf;
  const std::vector<double>& rate = checker_.body_rates(q, end);  // [m] over the motion
  if (o_.scope != kScopeSelf)
    for (int m = 0; m < w.robot.size(); ++m)
      if (w.has_world[m]) bound = std::min(bound, body_distance_[m] - rate[m] - grown);
  for (int p = 0; p < w.n_self(o_.scope); ++p) {
    const BodyPair bp = w.self_pairs[p];
    bound = std::min(bound, self_distance_[p] - rate[bp.a] - rate[bp.b]);
  }
  return bound;
}

void ReactiveController::line_sweep(const double* a, const double* b, std::vector<double>& out) const {
  const CollisionWorld& w = *world_;
  const int n = w.kin.n_dof, L = w.kin.n_links;
  out.assign(w.robot.size(), 0.0);
  for (int m = 0; m < w.robot.size(); ++m) {
    const int l = w.body_link[m];
    double s = 0.0;
    for (int i = 0; i < n; ++i) s += std::fabs(b[i] - a[i]) * w.link_rates[static_cast<size_t>(i) * L + l];
    out[m] = s;
  }
}

int ReactiveController::brake(const double* from, const std::vector<double>& v, double dt,
                              std::vector<double>& stop) const {
  const int n = world_->kin.n_dof;
  const double T0 = stop_time(v);
  stop.assign(from, from + n);
  double f = 1.0;
  int ticks = 0;
  while (f > 0.0) {  // as the braking velocity: keep 1 - dt / T of the command while T > dt
    const double T = f * T0;
    f = T > dt ? f * (1.0 - dt / T) : 0.0;
    for (int i = 0; i < n; ++i) stop[i] += f * v[i] * dt;
    ++ticks;
  }
  return ticks;
}

double ReactiveController::window(const double* key, const double* margin, const double* offset, double t0,
                                  double t1) {
  if (t1 <= t0) return t1;
  const double clearance = o_.padding + kContactTol + kDistanceSlack;
  const CollisionWorld& w = *world_;
  double until = t1;
  if (reach_.any_undirected()) {
    PosedWorld at_q(w, posed_q_, 1, 0);
    until = reach_.undirected_window(at_q, margin, offset, clearance, t0, t1);
  }
  if (until <= t0 || !reach_.any_directed()) return until;
  QueryScratch* s = &posed_q_;  // q is posed once a tick
  const bool at_q = key == posed_key_;
  if (!at_q) {
    s = &thread_scratch(w);
    pose_chunk<1>(w, *s, key, 1);
  }
  PosedWorld pw(w, *s, 1, 0);
  return reach_.directed_window(pw, margin, clearance, t0, until, at_q);
}

double ReactiveController::backup_horizon(const double* q, const std::vector<double>& v, double dt, int lead,
                                          Backup kind) {
  const int n = world_->kin.n_dof, B = world_->robot.size();
  const double H = o_.backup_horizon, slack = kWindowSlack * dt;
  end_.resize(n);
  for (int i = 0; i < n; ++i) end_[i] = q[i] + lead * v[i] * dt;
  const int ticks = brake(end_.data(), v, dt, stop_);
  line_sweep(q, stop_.data(), sweep_);  // q -> q + lead v dt -> the stop: one straight line
  // on the line: the lead tick, braking (and, retreating, the way back to q along it)
  const double t_line = (kind == Backup::kHold ? 1 : 2) * (lead + ticks) * dt;
  zero_.assign(B, 0.0);
  // first, the whole backup as near q: within the line's sweep, and the record's as far as the
  // retreat gets by H (cheap, and enough while the obstacles are far)
  offset_ = sweep_;
  if (kind == Backup::kRetreat) {
    const int K = record_.segments();
    const int back = std::clamp(K - static_cast<int>(std::ceil((H - t_line + slack) / dt)), 0, K);
    for (int m = 0; m < B; ++m) offset_[m] = std::max(offset_[m], record_.sweep(K)[m] - record_.sweep(back)[m]);
  }
  if (window(q, offset_.data(), zero_.data(), 0.0, H) >= H) return H;
  const double line_end = std::min(H, t_line + slack);
  const double h = window(q, sweep_.data(), zero_.data(), 0.0, line_end);
  if (h < line_end || line_end >= H) return h;
  if (kind == Backup::kRetreat) return retreat_horizon(t_line, dt, H);
  return window(stop_.data(), zero_.data(), sweep_.data(), std::max(0.0, t_line - slack), H);
}

ReactiveController::Dash ReactiveController::dash(const std::vector<double>& v, int cruise) const {
  Dash d;
  d.cruise = cruise;
  d.F = kInf;
  for (size_t i = 0; i < v.size(); ++i)
    if (v[i] != 0.0) d.F = std::min(d.F, o_.max_velocity[i] / std::fabs(v[i]));
  d.F = std::max(1.0, d.F);
  const double T = stop_time(v);
  d.A = T > 0.0 ? 1.0 / T : 0.0;
  return d;
}

int ReactiveController::dash_path(const Dash& d, double dt) {
  dash_at_.assign(1, 0.0);
  double f = 1.0;
  int left = d.cruise;
  while (f > 0.0) {
    dash_at_.push_back(dash_at_.back() + f * dt);
    f = d.next(f, left, dt);
  }
  return static_cast<int>(dash_at_.size()) - 1;
}

double ReactiveController::dash_horizon(const double* q, const std::vector<double>& v, double dt, const Dash& d,
                                        double beat, ReactiveStep& out) {
  const CollisionWorld& w = *world_;
  const int n = w.kin.n_dof, B = w.robot.size();
  const double H = o_.backup_horizon;
  if (!(d.A > 0.0)) return -kInf;
  const int ticks = dash_path(d, dt);
  const double far = dash_at_[ticks];
  end_.resize(n);
  for (int i = 0; i < n; ++i) {
    end_[i] = q[i] + far * v[i];
    if (end_[i] < o_.lower[i] || end_[i] > o_.upper[i]) return -kInf;
  }
  std::vector<double> key(n);
  for (int i = 0; i < n; ++i) key[i] = q[i] + v[i];
  line_sweep(q, key.data(), dash_unit_);  // per unit of the factor's sum: linear along the line
  double most = 0.0;
  for (double u : dash_unit_) most = std::max(most, u);
  zero_.assign(B, 0.0);
  margin_.resize(B);
  offset_.resize(B);
  double h = H;
  for (int m = 0; m < B; ++m) margin_[m] = far * dash_unit_[m];
  if (window(q, margin_.data(), zero_.data(), 0.0, H) < H) {
    // pieces of the line along which no body point moves farther than kChunkSweep, in time order
    auto piece_end = [&](int a) {
      int b = a + 1;
      while (b < ticks && (dash_at_[b + 1] - dash_at_[a]) * most <= kChunkSweep) ++b;
      return b;
    };
    auto check = [&](int a, int b, double t0, double t1) {
      const double mid = 0.5 * (dash_at_[a] + dash_at_[b]), half = 0.5 * (dash_at_[b] - dash_at_[a]);
      for (int i = 0; i < n; ++i) key[i] = q[i] + mid * v[i];
      for (int m = 0; m < B; ++m) margin_[m] = half * dash_unit_[m], offset_[m] = mid * dash_unit_[m];
      return window(key.data(), margin_.data(), offset_.data(), t0, t1);
    };
    auto rest = [&](double t0) {  // at rest at the line's end
      for (int m = 0; m < B; ++m) offset_[m] = far * dash_unit_[m];
      return window(end_.data(), zero_.data(), offset_.data(), t0, H);
    };
    h = piecewise_horizon(ticks, kDashWindows, dt, H, piece_end, check, rest);
  }
  if (!(h > beat)) return -kInf;
  // the whole line, statically and against self-collision (the moving obstacles as they are now)
  const double needed = o_.padding + kContactTol + kDistanceSlack;
  if (rest_bound(0.0) > needed && distance_bound(q, end_.data(), 0.0) > needed) return h;
  checker_.set_horizon(0.0);
  const SegmentResult r = checker_.check(q, end_.data());
  out.n_boolean += r.n_boolean;
  out.n_distance += r.n_distance;
  return r.free ? h : -kInf;
}

void ReactiveController::turn_targets(PosedWorld& pw) {
  turn_targets_.clear();
  const Separation& sep = reach_.separation();
  if (sep.body < 0) return;
  const CollisionWorld& w = *world_;
  const KinematicTree& k = w.kin;
  const int n = k.n_dof, m = sep.body, o = sep.obstacle;
  // the witness points of the nearest moving obstacle's nearest body
  DistanceResult best;
  best.distance = kInf;
  const Vec3 c = pw.body_centre(m);
  for (int s = w.obstacle_begin[o]; s < w.obstacle_begin[o + 1]; ++s) {
    if (w.world_pair(s, m) < 0) continue;
    // bounding spheres first: a sensor's cloud is many bodies, of which a few are near
    if (norm(c - w.static_centre[s]) - pw.body_radius(m) - w.static_radius[s] > std::min(best.distance, sep.distance + 1e-6))
      continue;
    const DistanceResult d = pw.shifted_distance(m, s, Vec3{}, std::min(best.distance, sep.distance + 1e-6));
    if (d.status != DistanceStatus::kAbove && d.distance < best.distance) best = d;
  }
  if (!std::isfinite(best.distance)) return;
  const Vec3 gap = best.pa - best.pb;  // from the obstacle toward the arm
  const double len = norm(gap);
  if (!(len > 0.0)) return;
  const Vec3 away = (1.0 / len) * gap;
  Vec3 dirs[2];
  int count = 0;
  const ObstacleReach& r = reach_.reach(o);
  const double speed = norm(r.velocity);
  if (r.directed && speed > 0.0) {  // out of the obstacle's line first: it keeps coming along it
    const Vec3 u = (1.0 / speed) * r.velocity;
    const Vec3 across = away - dot(away, u) * u;
    if (norm(across) >= kTurnAcross) dirs[count++] = (1.0 / norm(across)) * across;
  }
  dirs[count++] = away;
  for (int d = 0; d < count; ++d) {
    std::vector<double> g(n, 0.0);
    add_jacobian_transpose(k, pw, w.body_link[m], best.pa, dirs[d], 1.0, g.data());
    double scale = kInf;
    for (int i = 0; i < n; ++i) {
      if (!o_.movable[i]) g[i] = 0.0;
      if (g[i] != 0.0) scale = std::min(scale, o_.max_velocity[i] / std::fabs(g[i]));
    }
    if (!std::isfinite(scale)) continue;
    for (double& gi : g) gi *= scale;
    turn_targets_.push_back(std::move(g));
  }
}

bool ReactiveController::turn_path(const double* q, const std::vector<double>& v, const double* target, double dt) {
  const int n = world_->kin.n_dof;
  turn_q_.assign(q, q + n);
  turn_v_.clear();
  std::vector<double> u(v), at(q, q + n);
  auto advance = [&](const std::vector<double>& vel) {
    for (int i = 0; i < n; ++i) {
      at[i] += vel[i] * dt;
      if (at[i] < o_.lower[i] || at[i] > o_.upper[i]) return false;
    }
    turn_q_.insert(turn_q_.end(), at.begin(), at.end());
    return true;
  };
  if (!advance(u)) return false;  // the lead tick
  const int steer = static_cast<int>(std::lround(kTurnSeconds / dt));
  for (int t = 0; t < steer; ++t) {  // toward the target, each joint at its acceleration limit
    for (int i = 0; i < n; ++i) {
      const double a = o_.max_acceleration[i] * dt;
      u[i] += std::clamp(target[i] - u[i], -a, a);
    }
    turn_v_.insert(turn_v_.end(), u.begin(), u.end());
    if (!advance(u)) return false;
  }
  // then brake along the last command's line, as the braking velocity does, to rest
  const double T0 = stop_time(u);
  double f = 1.0;
  std::vector<double> vel(n);
  while (f > 0.0) {
    const double T = f * T0;
    f = T > dt ? f * (1.0 - dt / T) : 0.0;
    for (int i = 0; i < n; ++i) vel[i] = f * u[i];
    turn_v_.insert(turn_v_.end(), vel.begin(), vel.end());
    if (!advance(vel)) return false;
  }
  return true;
}

bool ReactiveController::near_free(const double* key, const double* margin, ReactiveStep& out) {
  const CollisionWorld& w = *world_;
  const double needed = o_.padding + kContactTol + kDistanceSlack;
  QueryScratch& s = thread_scratch(w);
  pose_chunk<1>(w, s, key, 1);
  PosedWorld pw(w, s, 1, 0);
  if (o_.scope != kScopeSelf)
    for (int m = 0; m < w.robot.size(); ++m) {
      if (!w.has_world[m]) continue;
      const double cutoff = margin[m] + needed;
      ++out.n_distance;
      const Nearest nr = pw.body_nearest(m, cutoff);
      if (nr.pair >= 0 && nr.score <= cutoff) return false;
    }
  for (int p = 0; p < w.n_self(o_.scope); ++p) {
    const BodyPair bp = w.self_pairs[p];
    const double cutoff = margin[bp.a] + margin[bp.b] + needed;
    const DistanceResult r = pw.pair_distance(o_.scope, p, cutoff);
    if (r.status == DistanceStatus::kAbove) continue;
    ++out.n_distance;
    if (r.distance <= cutoff) return false;
  }
  return true;
}

double ReactiveController::turn_horizon(const double* q, double dt, double beat, ReactiveStep& out) {
  const CollisionWorld& w = *world_;
  const int n = w.kin.n_dof, B = w.robot.size();
  const double H = o_.backup_horizon;
  const int K = static_cast<int>(turn_q_.size() / n) - 1;  // configurations 0..K, the K-th at rest
  auto Q = [&](int j) { return turn_q_.data() + static_cast<size_t>(j) * n; };
  // travel_[j * B + m]: the most body m's points move along the path from q to configuration j
  turn_travel_.assign(static_cast<size_t>(K + 1) * B, 0.0);
  for (int j = 0; j < K; ++j) {
    line_sweep(Q(j), Q(j + 1), sweep_);
    for (int m = 0; m < B; ++m) turn_travel_[(j + 1) * B + m] = turn_travel_[j * B + m] + sweep_[m];
  }
  auto travel = [&](int j, int m) { return turn_travel_[static_cast<size_t>(j) * B + m]; };
  auto spread = [&](int a, int b) {
    double most = 0.0;
    for (int m = 0; m < B; ++m) most = std::max(most, travel(b, m) - travel(a, m));
    return most;
  };
  // pieces a..b of at most kChunkSweep of body travel; margin_: about configuration mid, offset_:
  // mid's from q (bounded by the travel along the path)
  auto piece = [&](int a, int b, int mid) {
    margin_.resize(B);
    offset_.resize(B);
    for (int m = 0; m < B; ++m) {
      margin_[m] = std::max(travel(b, m) - travel(mid, m), travel(mid, m) - travel(a, m));
      offset_[m] = travel(mid, m);
    }
  };
  zero_.assign(B, 0.0);
  margin_.resize(B);
  for (int m = 0; m < B; ++m) margin_[m] = travel(K, m);
  double h = H;
  if (window(q, margin_.data(), zero_.data(), 0.0, H) < H) {
    auto piece_end = [&](int a) {
      int b = a + 1;
      while (b < K && spread(a, b + 1) <= kChunkSweep) ++b;
      return b;
    };
    auto check = [&](int a, int b, double t0, double t1) {
      const int mid = (a + b) / 2;
      piece(a, b, mid);
      return window(Q(mid), margin_.data(), offset_.data(), t0, t1);
    };
    auto rest = [&](double t0) {  // at rest at the path's end
      for (int m = 0; m < B; ++m) offset_[m] = travel(K, m);
      return window(Q(K), zero_.data(), offset_.data(), t0, H);
    };
    h = piecewise_horizon(K, kTurnWindows, dt, H, piece_end, check, rest);
  }
  if (!(h > beat)) return -kInf;
  // the whole path, statically and against self-collision (the moving obstacles as they are now):
  // first as near q (the distances repulsion found there), then piece by piece by the distances
  // posed at each piece's middle, a piece too near halved down to single ticks, each of which is a
  // straight motion checked exactly
  const double needed = o_.padding + kContactTol + kDistanceSlack;
  {
    double bound = kInf;
    if (o_.scope != kScopeSelf)
      for (int m = 0; m < B; ++m)
        if (w.has_world[m]) bound = std::min(bound, body_distance_[m] - travel(K, m));
    for (int p = 0; p < w.n_self(o_.scope); ++p) {
      const BodyPair bp = w.self_pairs[p];
      bound = std::min(bound, self_distance_[p] - travel(K, bp.a) - travel(K, bp.b));
    }
    if (bound > needed) return h;
  }
  int budget = kTurnStaticChecks;
  int a = 0;
  checker_.set_horizon(0.0);
  while (a < K) {
    int b = a + 1;
    while (b < K && spread(a, b + 1) <= kChunkSweep) ++b;
    pieces_.assign(1, {a, b});
    while (!pieces_.empty()) {
      const auto [lo, hi] = pieces_.back();
      pieces_.pop_back();
      if (budget-- == 0) return -kInf;
      if (hi - lo == 1) {
        const SegmentResult r = checker_.check(Q(lo), Q(hi));
        out.n_boolean += r.n_boolean;
        out.n_distance += r.n_distance;
        if (!r.free) return -kInf;
        continue;
      }
      const int mid = (lo + hi) / 2;
      piece(lo, hi, mid);
      if (near_free(Q(mid), margin_.data(), out)) continue;
      pieces_.push_back({lo, mid});
      pieces_.push_back({mid, hi});
    }
    a = b;
  }
  return h;
}

double ReactiveController::retreat_horizon(double t, double dt, double until) {
  const int B = world_->robot.size();
  const double slack = kWindowSlack * dt;
  const int K = record_.segments();
  std::vector<double>& margin = sweep_;
  margin.resize(B);
  offset_.resize(B);
  auto spread = [&](int a, int b) {  // the most a body point moves along the record from R_a to R_b
    double most = 0.0;
    for (int m = 0; m < B; ++m) most = std::max(most, record_.sweep(b)[m] - record_.sweep(a)[m]);
    return most;
  };
  // Pieces R_j .. R_e of the record, replayed from R_e at time t: first as far back as no body point
  // moves more than kChunkSweep; a piece not certified whole is halved (its later half replayed first)
  // down to single segments.
  int e = K, budget = kRetreatWindows;
  while (e > 0 && t < until) {
    int j = e - 1;
    while (j > 0 && spread(j - 1, e) <= kChunkSweep) --j;
    pieces_.assign(1, {j, e});
    while (!pieces_.empty() && t < until) {
      const auto [lo, hi] = pieces_.back();
      pieces_.pop_back();
      const int mid = (lo + hi) / 2;
      for (int m = 0; m < B; ++m) {
        margin[m] = std::max(record_.sweep(hi)[m] - record_.sweep(mid)[m], record_.sweep(mid)[m] - record_.sweep(lo)[m]);
        offset_[m] = record_.sweep(K)[m] - record_.sweep(mid)[m];  // along the record from q
      }
      if (budget-- == 0) return t;
      const double t0 = std::max(0.0, t - slack), t_end = t + (hi - lo) * dt, end = std::min(until, t_end + slack);
      const double h = window(record_.config(mid), margin.data(), offset_.data(), t0, end);
      if (h >= end) {
        t = t_end;
        continue;
      }
      if (hi - lo == 1) return h;
      pieces_.push_back({lo, mid});  // replayed second
      pieces_.push_back({mid, hi});  // replayed first
    }
    e = j;
  }
  if (t >= until) return until;
  zero_.assign(B, 0.0);
  for (int m = 0; m < B; ++m) offset_[m] = record_.sweep(K)[m] - record_.sweep(0)[m];
  return window(record_.config(0), zero_.data(), offset_.data(), std::max(0.0, t - slack), until);
}

double ReactiveController::protective_distance(const double* q, const std::vector<double>& v, double dt) const {
  const int n = world_->kin.n_dof;
  const double T = stop_time(v);
  std::vector<double> end(q, q + n), sweep;
  for (int i = 0; i < n; ++i) end[i] += v[i] * (dt + 0.5 * T);
  line_sweep(q, end.data(), sweep);
  const Separation& sep = reach_.separation();
  const double robot = sep.body >= 0 ? sweep[sep.body] : *std::max_element(sweep.begin(), sweep.end());
  const double vh = sep.obstacle >= 0 ? reach_.reach(sep.obstacle).speed : reach_.max_speed();
  return vh * (dt + T) + robot + o_.padding;
}

double ReactiveController::separation_scale(const double* q, double dt) const {
  const Separation& sep = reach_.separation();
  if (sep.body < 0) return 1.0;
  const int n = world_->kin.n_dof;
  const double T = stop_time(desired_);
  if (!(T > 0.0)) return 1.0;
  std::vector<double> end(q, q + n), sweep;
  for (int i = 0; i < n; ++i) end[i] += desired_[i] * (dt + 0.5 * T);
  line_sweep(q, end.data(), sweep);
  // S_p(s) for s desired_: v_h (dt + s T) + s sigma (dt + s T / 2) / (dt + T / 2) + padding
  const double sigma = sweep[sep.body], vh = reach_.reach(sep.obstacle).speed;
  const double a = sigma * 0.5 * T / (dt + 0.5 * T), b = vh * T + sigma * dt / (dt + 0.5 * T);
  const double c = vh * dt + o_.padding - sep.distance;
  if (a + b + c <= 0.0) return 1.0;
  if (c >= 0.0) return 0.0;
  return a > 0.0 ? (-b + std::sqrt(b * b - 4.0 * a * c)) / (2.0 * a) : -c / b;
}

void ReactiveController::keep_record(const double* q, double dt, bool popped) {
  if (popped) {
    record_.pop();
    return;
  }
  std::vector<double>& to = popped_;
  const int n = world_->kin.n_dof;
  to.resize(n);
  for (int i = 0; i < n; ++i) to[i] = q[i] + candidate_[i] * dt;
  record_.append(*world_, candidate_.data(), dt, to.data());
}

ReactiveStep ReactiveController::step(const double* q, double dt) {
  if (!(dt > 0.0) || !std::isfinite(dt)) throw std::invalid_argument("dt must be a finite time > 0 s");
  const CollisionWorld& w = *world_;
  const int n = w.kin.n_dof;
  std::shared_lock<std::shared_mutex> lock(w.mutex);
  if (warm_layout_ != w.layout) {  // new bodies behind the pair ids
    warm_.clear();
    warm_layout_ = w.layout;
  }
  const WarmStartScope warm(thread_scratch(w), warm_);
  reach_.observe(w, seen_dt_);
  observe_obstacles(dt);
  const bool backup = o_.rule == ReactiveRule::kBackup;
  if (backup && (!record_.started() || record_layout_ != w.layout || !record_.at_end(q) ||
                 (record_.segments() > 0 && record_.dt() != dt))) {
    // a new haven: the record (and what was certified from it) does not hold from here
    record_.restart(w, q);
    record_layout_ = w.layout;
    committed_.valid = false;
  }
  ReactiveStep out;
  desired_.assign(n, 0.0);
  {
    QueryScratch& s = thread_scratch(w);
    pose_chunk<1>(w, s, q, 1);
    PosedWorld pw(w, s, 1, 0);
    attraction(pw, q, dt, out);
    repulsion(pw, out);
    reach_.measure(pw, kSeparationRange);
  }
  if (backup && (reach_.any_directed() || reach_.any_undirected())) {
    posed_q_.fit(w);
    pose_chunk<1>(w, posed_q_, q, 1);
    posed_key_ = q;
  }
  turn_options_.clear();
  bool aimed = false;  // the turns' targets are found when a candidate first needs them
  damp();
  double desired_speed = 0.0;
  for (int i = 0; i < n; ++i) {
    if (!o_.movable[i]) desired_[i] = 0.0;
    desired_speed = std::max(desired_speed, std::fabs(desired_[i]));
  }
  limit(q, dt);
  if (backup) {  // speed and separation monitoring
    out.speed_scale = separation_scale(q, dt);
    if (out.speed_scale < 1.0) {
      for (int i = 0; i < n; ++i) desired_[i] *= out.speed_scale;
      limit(q, dt);
    }
  }
  // braking along the line of the last command, as fast as the acceleration limits allow
  const double stop = stop_time(velocity_);
  const double keep = stop > dt ? 1.0 - dt / stop : 0.0;
  braking_.resize(n);
  for (int i = 0; i < n; ++i) braking_[i] = keep * velocity_[i];
  const double H = o_.backup_horizon;
  bool found = false, popped = false;
  Backup kind = Backup::kHold;
  Dash chosen_dash;
  // when none is for H, every step and backup certified for some time, in the order of progress
  // (larger blend first; hold, dashes, retreat)
  options_.clear();
  double best = -kInf;  // the longest of them
  const double enough = kEnoughHorizon * H;
  auto consider = [&](double blend, Backup k, const Dash& d, double h, int turn = -1) {
    if (h > -kInf) options_.push_back({blend, k, d, h, turn});
    best = std::max(best, h);
  };
  candidate_.resize(n);
  for (double blend : kBlends) {
    for (int i = 0; i < n; ++i) candidate_[i] = braking_[i] + blend * (desired_[i] - braking_[i]);
    if (o_.rule == ReactiveRule::kNone || certified(q, candidate_, dt, out)) {
      out.blend = blend;
      if (!backup) {
        found = true;
        break;
      }
      const double h = backup_horizon(q, candidate_, dt, 1, Backup::kHold);
      if (h >= H) {
        found = true, kind = Backup::kHold, out.horizon = h;
        break;
      }
      consider(blend, Backup::kHold, Dash{}, h);
      // dashes along the candidate's line, the shortest first; one that could not be chosen is not
      // checked statically: below both the longest so far and `enough`, or, once an option of this
      // blend is certified for `enough`, short of H (only a whole horizon would then be taken)
      for (double seconds : kDashes) {
        const Dash d = dash(candidate_, static_cast<int>(std::lround(seconds / dt)));
        const double beat = best >= enough ? std::nextafter(H, 0.0) : std::min(best, enough);
        const double r = dash_horizon(q, candidate_, dt, d, beat, out);
        if (r >= H) {
          found = true, kind = Backup::kDash, chosen_dash = d, out.horizon = r;
          break;
        }
        consider(blend, Backup::kDash, d, r);
      }
      if (found) break;
      // a retreat is tried after the desired step and after braking (it costs a walk along the record)
      const double r = blend == 1.0 || blend == 0.0 ? backup_horizon(q, candidate_, dt, 1, Backup::kRetreat) : -kInf;
      if (r >= H) {
        found = true, kind = Backup::kRetreat, out.horizon = r;
        break;
      }
      consider(blend, Backup::kRetreat, Dash{}, r);
      // the turns, after the desired step and after braking (each a walk along its path)
      if ((blend == 1.0 || blend == 0.0) && !aimed) {
        aimed = true;
        QueryScratch& s = thread_scratch(w);
        pose_chunk<1>(w, s, q, 1);
        PosedWorld pw(w, s, 1, 0);
        turn_targets(pw);
      }
      if (blend == 1.0 || blend == 0.0)
        for (const std::vector<double>& target : turn_targets_) {
          if (!turn_path(q, candidate_, target.data(), dt)) continue;
          const double beat = best >= enough ? std::nextafter(H, 0.0) : std::min(best, enough);
          const double t = turn_horizon(q, dt, beat, out);
          if (t >= H) {
            found = true, kind = Backup::kTurn, out.horizon = t;
            committed_turn_ = turn_v_;
            break;
          }
          if (t > -kInf) turn_options_.push_back(turn_v_);
          consider(blend, Backup::kTurn, Dash{}, t, t > -kInf ? static_cast<int>(turn_options_.size()) - 1 : -1);
        }
      if (found) break;
      // lazily: a blend with a backup certified for `enough` is the one the evading step takes, so
      // the smaller blends are not tried
      if (best >= enough) break;
    }
  }
  if (found && backup) {
    committed_ = {true, kind, false, clock_ + out.horizon, chosen_dash, 1.0, chosen_dash.cruise};
    if (kind == Backup::kDash) dash_dir_ = candidate_;
    committed_turn_at_ = 0;  // kTurn: committed_turn_ holds its commands
  } else if (backup) {
    // evading: the step, or the committed backup's tail, certified longest; the tail keeps its
    // certificate (its motion is the backup of its kind from here, or the record's replay)
    const bool replaying = committed_.valid && committed_.kind == Backup::kRetreat && committed_.popping;
    double tail = committed_.valid ? committed_.until - clock_ : -kInf;
    if (replaying) tail = std::max(tail, retreat_horizon(0.0, dt, H));
    // the first option in the order of progress certified for `enough`, or as long as any is
    const double need = std::min(std::max(best, tail), enough);
    const Option* pick = nullptr;
    for (const Option& op : options_)
      if (op.horizon >= need) {
        pick = &op;
        break;
      }
    const bool keep_tail = pick == nullptr && tail > -kInf;
    if (pick != nullptr || keep_tail) {
      found = true;
      out.status = ReactiveStatus::kEvading;
      out.horizon = std::max(0.0, keep_tail ? tail : pick->horizon);
      const Backup chosen = keep_tail ? committed_.kind : pick->kind;
      const double blend = keep_tail ? 0.0 : pick->blend;
      const Dash chosen_d = keep_tail ? committed_.dash : pick->dash;
      const bool pop = (keep_tail && replaying) || (chosen == Backup::kRetreat && blend == 0.0 && stop_time(velocity_) == 0.0);
      out.blend = blend;
      if (pop) {
        const int K = record_.segments();
        popped = K > 0;
        for (int i = 0; i < n; ++i) candidate_[i] = popped ? -record_.velocity(K - 1)[i] : 0.0;
      } else if (keep_tail && chosen == Backup::kDash) {  // the dash's next command
        committed_.f = committed_.dash.next(committed_.f, committed_.left, dt);
        for (int i = 0; i < n; ++i) candidate_[i] = committed_.f * dash_dir_[i];
      } else if (keep_tail && chosen == Backup::kTurn) {  // the turn's next command (at rest after it)
        const size_t at = committed_turn_at_ * n;
        for (int i = 0; i < n; ++i) candidate_[i] = at + n <= committed_turn_.size() ? committed_turn_[at + i] : 0.0;
        ++committed_turn_at_;
      } else {
        for (int i = 0; i < n; ++i) candidate_[i] = braking_[i] + blend * (desired_[i] - braking_[i]);
      }
      bool at_rest = true;
      for (int i = 0; i < n; ++i) at_rest = at_rest && candidate_[i] == 0.0;
      if (keep_tail && (chosen == Backup::kDash || chosen == Backup::kTurn)) {
        committed_.popping = false;
      } else {
        committed_ = {true, chosen, chosen == Backup::kRetreat && blend == 0.0 && (pop || at_rest),
                      clock_ + out.horizon, chosen_d, 1.0, chosen_d.cruise};
        if (chosen == Backup::kDash) dash_dir_ = candidate_;
        if (chosen == Backup::kTurn) committed_turn_ = turn_options_[pick->turn], committed_turn_at_ = 0;
      }
    }
  }
  if (!found) {
    std::fill(candidate_.begin(), candidate_.end(), 0.0);
    out.blend = 0.0;
    out.status = ReactiveStatus::kBlocked;
    committed_.valid = false;
  }
  out.backup = backup && committed_.valid ? static_cast<int32_t>(committed_.kind) : -1;
  out.velocity = candidate_;
  out.q.resize(n);
  if (popped) {
    const double* back = record_.config(record_.segments() - 1);
    out.q.assign(back, back + n);
  } else {
    for (int i = 0; i < n; ++i) out.q[i] = q[i] + candidate_[i] * dt;
  }
  out.clearance = distance_bound(q, out.q.data(), 0.0);
  out.separation = reach_.separation().distance;
  out.protective_distance = protective_distance(q, candidate_, dt);
  if (out.status == ReactiveStatus::kMoving) {
    stalled_ = desired_speed < o_.stall_speed ? stalled_ + dt : 0.0;
    if (stalled_ >= o_.stall_time) out.status = ReactiveStatus::kLocalMinimum;
  } else if (out.status == ReactiveStatus::kReached) {
    stalled_ = 0.0;
  }
  if (backup) keep_record(q, dt, popped);
  velocity_ = candidate_;
  clock_ += dt;
  // the reference waits for an arm held back (evading, blocked, or slowed past the tolerance)
  if (goal_.reference) {
    reference_rate_ = out.status == ReactiveStatus::kMoving ? reference_step_rate_ : 0.0;
    reference_time_ = std::min(goal_.reference->duration(), reference_time_ + reference_rate_ * dt);
  }
  posed_key_ = nullptr;
  return out;
}

}  // namespace fieldplan
