#include "planning/planner.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <shared_mutex>

#include <time.h>

#include "planning/checks.hpp"
#include "planning/joint_path.hpp"
#include "planning/nearest.hpp"
#include "planning/shortcut.hpp"

namespace fieldplan {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

using Clock = std::chrono::steady_clock;

// The calling thread's CPU time [s]: a stage's cost without the time it waited for a core.
double thread_seconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

// Nodes (configurations) with parent links; nearest neighbours by a SIMD scan (NearestSet). An
// edge (node to its parent) is certified when added, or later (lazy, see Planner::rrt_connect); a
// node cut off by an edge found in collision is dead, with all below it.
class Tree {
 public:
  Tree(const double* root, int n) : n_(n), scan_(n) { add(root, -1); }
  int add(const double* q, int parent, bool certified = true) {
    q_.insert(q_.end(), q, q + n_);
    scan_.add(q);
    parent_.push_back(parent);
    goal_tried_.push_back(0);
    certified_.push_back(certified);
    dead_.push_back(0);
    eager_.push_back(0);
    return size() - 1;
  }
  int size() const { return static_cast<int>(parent_.size()); }
  const double* at(int i) const { return &q_[static_cast<size_t>(i) * n_]; }
  int parent(int i) const { return parent_[i]; }
  // The live node nearest q; `certified_only`: among those whose edges to the root are all certified.
  int nearest(const double* q, bool certified_only = false) const {
    const char* skip = dead_.data();
    if (certified_only) {  // skipped: dead, or some edge to the root not certified
      skip_.assign(size(), 0);
      for (int i = 0; i < size(); ++i)
        skip_[i] = dead_[i] || (i > 0 && (!certified_[i] || skip_[parent_[i]]));
      skip = skip_.data();
    }
    const int best = scan_.nearest(q, skip);
    return best < 0 ? 0 : best;
  }
  // Nodes from the root to node i.
  std::vector<int> chain(int i) const {
    std::vector<int> out;
    for (; i >= 0; i = parent_[i]) out.push_back(i);
    std::reverse(out.begin(), out.end());
    return out;
  }
  // Configurations from the root to node i.
  std::vector<double> branch(int i) const {
    std::vector<double> out;
    for (int k : chain(i)) out.insert(out.end(), at(k), at(k) + n_);
    return out;
  }
  bool certified(int i) const { return certified_[i]; }
  bool eager(int i) const { return eager_[i]; }
  void certify(int i) { certified_[i] = 1; }
  // Node i's edge collides: i and every node below it die (children come after their parents),
  // and edges from its parent are certified when made from now on.
  void cut(int i) {
    eager_[parent_[i]] = 1;
    dead_[i] = 1;
    for (int k = i + 1; k < size(); ++k)
      if (dead_[parent_[k]]) dead_[k] = 1;
  }
  // Whether node i's straight segment to the goal was tried (each node is tried once).
  bool tried(int i) const { return goal_tried_[i]; }
  void mark_tried(int i) { goal_tried_[i] = 1; }

 private:
  int n_;
  std::vector<double> q_;
  NearestSet scan_;
  std::vector<int> parent_;
  std::vector<char> goal_tried_, certified_, dead_, eager_;
  mutable std::vector<char> skip_;
};

class Budget {
 public:
  Budget(double seconds, int64_t max_iterations)
      : start_(Clock::now()),
        deadline_(start_ + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds))),
        max_(max_iterations) {}
  // Counts one iteration; true when the budget is spent.
  bool tick() {
    ++iterations;
    return out();
  }
  bool out() const { return iterations >= max_ || late(); }
  bool late() const { return Clock::now() >= deadline_; }
  double elapsed() const { return std::chrono::duration<double>(Clock::now() - start_).count(); }
  int64_t iterations = 0;

 private:
  Clock::time_point start_, deadline_;
  int64_t max_;
};

class Planner {
 public:
  Planner(const CollisionWorld& w, Scope scope, double padding, const double* start, const double* goal,
          const double* lower, const double* upper, const std::vector<char>& movable, const std::vector<Vec3>& centroid,
          const PlanOptions& o)
      : w_(w),
        scope_(scope),
        padding_(padding),
        n_(w.kin.n_dof),
        start_(start, start + n_),
        goal_(goal, goal + n_),
        lo_(lower, lower + n_),
        hi_(upper, upper + n_),
        movable_(movable.empty() ? std::vector<char>(n_, 1) : movable),
        centroid_(centroid),
        o_(o),
        budget_(o.time_limit, o.max_iterations),
        checks_(w, scope, padding, o.max_samples),
        rng_(o.seed),
        tree_(start, n_) {}

  PlanOutcome run() {
    PlanOutcome out;
    stage(out, PlanStage::kEnds);
    const double limit = padding_ + kContactTol;
    QueryScratch& s = thread_scratch(w_);
    for (int which = 0; which < 2; ++which) {  // start, then goal
      pose_chunk<1>(w_, s, which ? goal_.data() : start_.data(), 1);
      const Nearest nr = PosedWorld(w_, s, 1, 0).nearest(scope_, w_.unit_rates.data(), w_.unit_rmax.data(), 0.0, true, false);
      ++checks_.n_distance;
      if (nr.score <= limit) {
        out.status = which ? PlanStatus::kGoalInCollision : PlanStatus::kStartInCollision;
        out.collision_pair = nr.pair;
        out.collision_distance = nr.score;
        return finish_counts(out);
      }
    }
    stage(out, PlanStage::kStraight);
    if (start_ == goal_ || checks_.free(start_.data(), goal_.data(), true)) {
      std::vector<double> path = start_;
      path.insert(path.end(), goal_.begin(), goal_.end());
      out.how = "straight";
      return success(out, path);
    }
    stage(out, PlanStage::kDescent);
    tree_.mark_tried(0);  // the start's segment to the goal was checked above
    std::vector<double> path;
    if (o_.descent) {
      field_ = make_field(w_, scope_, padding_, goal_.data(), o_.field, lo_.data(), hi_.data(), centroid_, movable_);
      if (field_search(path)) {
        out.how = "descent";
        return success(out, path);
      }
    }
    stage(out, PlanStage::kSampling);
    if (o_.sampling && !budget_.out() && rrt_connect(path)) {
      out.used_sampling = true;
      out.how = "sampling";
      return success(out, path);
    }
    out.status = budget_.out() ? PlanStatus::kBudgetExhausted : PlanStatus::kLocalMinimum;
    out.out_of_time = budget_.late();
    out.path = tree_.branch(tree_.nearest(goal_.data(), true));
    return finish_counts(out);
  }

 private:
  double field(const double* q, double* grad) { return evaluate_field(w_, field_, q, grad, thread_scratch(w_)); }

  void clip(double* q) const {
    for (int i = 0; i < n_; ++i) q[i] = std::min(std::max(q[i], lo_[i]), hi_[i]);
  }

  // Ends the running stage (its time and queries go to it) and starts `next`.
  void stage(PlanOutcome& out, PlanStage next) {
    const double now = thread_seconds();
    const int64_t queries = checks_.n_boolean + checks_.n_distance;
    if (stage_ >= 0 && stage_ < kStageCount) {
      out.stage_seconds[stage_] += now - stage_began_;
      out.stage_queries[stage_] += queries - stage_queries_;
    }
    stage_ = static_cast<int>(next);
    stage_began_ = now;
    stage_queries_ = queries;
  }

  PlanOutcome& finish_counts(PlanOutcome& out) {
    stage(out, PlanStage::kCount);
    out.iterations = budget_.iterations;
    out.n_boolean = checks_.n_boolean;
    out.n_distance = checks_.n_distance;
    out.minima_met = minima_met_;
    out.minima_escaped = minima_escaped_;
    out.minima = minima_points_;
    out.wall_time = budget_.elapsed();
    return out;
  }

  PlanOutcome& success(PlanOutcome& out, const std::vector<double>& path) {
    LazyPath P(path, n_);
    P.drop_repeats();
    out.raw_length = path_length(P.waypoints(), n_);
    stage(out, PlanStage::kShortcut);
    if (o_.smoothing && P.size() > 2)
      P = shortcut(checks_, P.waypoints(), n_, o_.shortcut_attempts, 0.01, rng_, [this] { return budget_.late(); });
    // Every edge was certified when it was made; the clearance pass certifies the shortcuts still
    // lazy, and one in collision gives way to the stretch it replaced.
    stage(out, PlanStage::kClearance);
    for (;;) {
      const ClearanceBounds c = path_clearance(checks_.checker, w_, scope_, P.waypoints().data(), P.size(),
                                               o_.clearance_tol, padding_, P.verified().data());
      checks_.n_boolean += c.n_boolean;
      checks_.n_distance += c.n_distance;
      if (c.failed >= 0) {
        P.expand(c.failed);
        continue;
      }
      out.clearance_lower = c.lower;
      out.clearance_upper = c.upper;
      break;
    }
    P.drop_repeats();
    out.path = P.waypoints();
    out.status = PlanStatus::kSuccess;
    return finish_counts(out);
  }

  // The path through node i when its straight segment to the goal is free (each node tried once).
  bool try_goal(int i, std::vector<double>& path) {
    if (tree_.tried(i)) return false;
    tree_.mark_tried(i);
    if (!checks_.free(tree_.at(i), goal_.data(), true)) return false;
    path = tree_.branch(tree_.add(goal_.data(), i));
    return true;
  }

  enum class Descent { kGoal, kMinimum, kBudget };

  // Descends from node i; on kMinimum, i is the node where descent stopped.
  Descent descend(int& i, std::vector<double>& path) {
    std::vector<double> q(tree_.at(i), tree_.at(i) + n_), g(n_), q_new(n_), g_new(n_);
    double U = field(q.data(), g.data());
    double alpha = o_.step_size;
    std::vector<std::vector<double>> trail = {q};
    for (int steps = 0;;) {
      if (budget_.tick()) return Descent::kBudget;
      if (distance_between(q.data(), goal_.data(), n_) <= o_.connect_radius && steps % o_.connect_every == 0 &&
          try_goal(i, path))
        return Descent::kGoal;
      double gn = 0.0;
      for (double x : g) gn += x * x;
      gn = std::sqrt(gn);
      if (gn <= 1e-12) return Descent::kMinimum;
      const double step = std::min(alpha, o_.step_size);
      for (int d = 0; d < n_; ++d) q_new[d] = q[d] - (step / gn) * g[d];
      clip(q_new.data());
      const double U_new = field(q_new.data(), g_new.data());
      if (U_new < U && checks_.free(q.data(), q_new.data())) {
        i = tree_.add(q_new.data(), i);
        q.swap(q_new);
        g.swap(g_new);
        U = U_new;
        alpha = std::min(o_.step_size, alpha * 2.0);
        ++steps;
        trail.push_back(q);
        const size_t w = o_.stall_window;
        if (trail.size() > w &&
            distance_between(trail.back().data(), trail[trail.size() - 1 - w].data(), n_) < 0.5 * o_.step_size)
          return Descent::kMinimum;  // no net progress: an oscillation
      } else {
        alpha *= 0.5;
        if (alpha < o_.min_step) return Descent::kMinimum;
      }
    }
  }

  // A certified random walk of `length` steps from node i; returns the last node.
  int random_walk(int i, int length) {
    std::vector<double> d(n_), q_new(n_);
    for (int k = 0; k < length; ++k) {
      if (budget_.tick()) break;
      const double* q = tree_.at(i);
      for (int attempt = 0; attempt < 4; ++attempt) {
        double len = 0.0;
        for (int j = 0; j < n_; ++j) {
          d[j] = movable_[j] ? rng_.normal() : 0.0;
          len += d[j] * d[j];
        }
        const double scale = o_.walk_step / std::max(std::sqrt(len), 1e-12);
        for (int j = 0; j < n_; ++j) q_new[j] = q[j] + d[j] * scale;
        clip(q_new.data());
        if (checks_.free(q, q_new.data())) {
          i = tree_.add(q_new.data(), i);
          break;
        }
      }
    }
    return i;
  }

  // Descent with random-walk escapes: a path, or false (trapped or out of budget).
  bool field_search(std::vector<double>& path) {
    struct Minimum {
      int node;
      double U;
    };
    std::vector<Minimum> minima;
    std::vector<double> g(n_);
    double best_U = kInf;
    int failures = 0, consecutive = 0, node = 0;
    for (;;) {
      int m = node;
      const Descent kind = descend(m, path);
      if (kind == Descent::kGoal) {
        if (!minima.empty()) ++minima_escaped_;
        return true;
      }
      if (kind == Descent::kBudget) return false;
      const double U = field(tree_.at(m), g.data());
      bool distinct = true;
      for (const Minimum& k : minima) distinct = distinct && distance_between(tree_.at(m), tree_.at(k.node), n_) >= o_.step_size;
      if (distinct) {
        ++minima_met_;
        minima_points_.insert(minima_points_.end(), tree_.at(m), tree_.at(m) + n_);
      }
      if (!minima.empty()) {
        if (distinct && U < best_U - 1e-9) {
          ++minima_escaped_;
          consecutive = 0;
        } else {
          ++failures;
          ++consecutive;
        }
      }
      minima.push_back({m, U});
      best_U = std::min(best_U, U);
      if (try_goal(m, path)) {  // the goal may be reachable straight from a minimum
        ++minima_escaped_;
        return true;
      }
      if (failures >= o_.escape_attempts) return false;
      int base;
      if (consecutive >= o_.backtrack_after) {  // back to an earlier minimum, or the start
        const int64_t pick = rng_.below(static_cast<int64_t>(minima.size()) + 1);
        base = pick == 0 ? 0 : minima[pick - 1].node;
        consecutive = 0;
      } else {
        base = std::min_element(minima.begin(), minima.end(), [](const Minimum& a, const Minimum& b) { return a.U < b.U; })->node;
      }
      // walks get longer while they keep falling back into known minima
      node = random_walk(base, o_.random_walk_length * (1 << std::min(failures, 5)));
      if (budget_.out()) return false;
    }
  }

  void sample(double* q) {
    for (int i = 0; i < n_; ++i) {
      if (!movable_[i]) {
        q[i] = start_[i];
        continue;
      }
      const double lo = std::isfinite(lo_[i]) ? lo_[i] : start_[i] - o_.sampling_bounds;
      const double hi = std::isfinite(hi_[i]) ? hi_[i] : start_[i] + o_.sampling_bounds;
      q[i] = lo + rng_.uniform() * (hi - lo);
    }
  }

  double rrt_range() const {
    if (o_.rrt_range > 0.0) return o_.rrt_range;
    double s = 0.0;
    for (int i = 0; i < n_; ++i) {
      if (!movable_[i]) continue;
      const double lo = std::isfinite(lo_[i]) ? lo_[i] : -o_.sampling_bounds;
      const double hi = std::isfinite(hi_[i]) ? hi_[i] : o_.sampling_bounds;
      s += (hi - lo) * (hi - lo);
    }
    // Short edges: a certified check costs about length x rate / clearance, and long edges in
    // clutter mostly end in collision (OMPL's default is 0.2 of the diagonal).
    return 0.04 * std::sqrt(s);
  }

  enum class Extend { kReached, kAdvanced, kTrapped };

  // One RRT step of tree t towards target from its nearest node (`nearest`: known, else -1); j:
  // the new (or reached) node. Lazy: only the new node and the edge's middle are checked, the edge
  // is certified once it lies on a connection; from a node that lost an edge so, edges are
  // certified at once.
  Extend extend(Tree& t, const double* target, double step, int& j, int nearest = -1) {
    const int i = nearest >= 0 ? nearest : t.nearest(target);
    const double* q = t.at(i);
    const double dist = distance_between(q, target, n_);
    if (dist == 0.0) {
      j = i;
      return Extend::kReached;
    }
    std::vector<double>& q_new = extend_q_;  // no allocation per extension
    q_new.assign(target, target + n_);
    const bool reached = dist <= step;
    if (!reached)
      for (int d = 0; d < n_; ++d) q_new[d] = q[d] + (target[d] - q[d]) * (step / dist);
    const bool eager = t.eager(i);
    if (!(eager ? checks_.free(q, q_new.data()) : checks_.screen(q, q_new.data()))) return Extend::kTrapped;
    j = t.add(q_new.data(), i, eager);
    return reached ? Extend::kReached : Extend::kAdvanced;
  }

  Extend connect(Tree& t, const double* target, double step, int& j) {
    for (int from = -1;; from = j) {  // a node advanced towards the target is the tree's nearest to it
      if (budget_.tick()) return Extend::kTrapped;
      const Extend e = extend(t, target, step, j, from);
      if (e != Extend::kAdvanced) return e;
    }
  }

  // Certifies the edges from t's root to node i not certified yet; the first in collision is cut
  // off its tree (false).
  bool certify_branch(Tree& t, int i) {
    for (int k : t.chain(i)) {
      if (t.certified(k)) continue;
      if (!checks_.free(t.at(t.parent(k)), t.at(k), true)) {
        t.cut(k);
        return false;
      }
      t.certify(k);
    }
    return true;
  }

  // Bidirectional RRT-Connect between the explored tree and a tree grown from the goal.
  bool rrt_connect(std::vector<double>& path) {
    const double step = rrt_range();
    Tree goal_tree(goal_.data(), n_);
    Tree* ta = &tree_;
    Tree* tb = &goal_tree;
    bool a_is_start = true;
    std::vector<double> q_rand(n_);
    while (!budget_.tick()) {
      sample(q_rand.data());
      int j = -1;
      if (extend(*ta, q_rand.data(), step, j) != Extend::kTrapped) {
        int k = -1;
        std::vector<double>& q_new = connect_q_;
        q_new.assign(ta->at(j), ta->at(j) + n_);
        if (connect(*tb, q_new.data(), step, k) == Extend::kReached && certify_branch(*ta, j) &&
            certify_branch(*tb, k)) {
          std::vector<double> pa = ta->branch(j), pb = tb->branch(k);
          if (!a_is_start) std::swap(pa, pb);
          path = pa;  // then pb reversed, without its last node (= pa's)
          for (size_t r = pb.size() / n_ - 1; r-- > 0;) path.insert(path.end(), pb.begin() + r * n_, pb.begin() + (r + 1) * n_);
          return true;
        }
      }
      std::swap(ta, tb);
      a_is_start = !a_is_start;
    }
    return false;
  }

  const CollisionWorld& w_;
  Scope scope_;
  double padding_;
  int n_;
  std::vector<double> start_, goal_, lo_, hi_;
  std::vector<char> movable_;
  std::vector<Vec3> centroid_;
  PlanOptions o_;
  Budget budget_;
  Checks checks_;
  Random rng_;
  Tree tree_;
  Field field_;
  int minima_met_ = 0, minima_escaped_ = 0;
  std::vector<double> minima_points_;
  std::vector<double> extend_q_, connect_q_;  // the RRT loop's working configurations
  int stage_ = -1;  // the running stage (-1: none yet)
  double stage_began_ = 0.0;
  int64_t stage_queries_ = 0;
};

}  // namespace

PlanOutcome plan(const CollisionWorld& w, Scope scope, double padding, const double* start, const double* goal,
                 const double* lower, const double* upper, const std::vector<char>& movable,
                 const std::vector<Vec3>& centroid, const PlanOptions& options) {
  std::shared_lock<std::shared_mutex> lock(w.mutex);
  QueryScratch& s = thread_scratch(w);
  s.warm_starts.clear();  // a plan depends on its inputs alone
  const WarmStartScope warm(s, s.warm_starts);
  return Planner(w, scope, padding, start, goal, lower, upper, movable, centroid, options).run();
}

}  // namespace fieldplan
