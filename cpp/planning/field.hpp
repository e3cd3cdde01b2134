// The workspace potential: attraction to a goal in joint space, repulsion from every checked
// pair closer than its influence clearance (Khatib), and repulsion from the joint limits.
//
//   U = 0.5 xi |q - goal|^2 + sum_p bump(d_p; rho_p, eps_p, eta) + sum_i bump(s_i; m_i, e_i, kappa)
//   bump(d; rho, eps, g) = 0.5 g (1/d - 1/rho)^2 for eps < d < rho, continued by its tangent below
//   eps (finite in contact and in penetration), 0 from rho on.
//
// d_p is pair p's clearance (signed distance - padding) [m]; s_i the distance of q_i to a finite
// limit. The gradient of a pair term follows its witness points: d d_p / d q = u . (J_b(p_b) -
// J_a(p_a)), u the unit vector along which moving b away from a increases d_p; obstacles do not
// move. Goal relief caps each rho_p (and each limit margin) at the goal's own clearance, so the
// goal is the field's global minimum.
#pragma once

#include <cstdint>
#include <vector>

#include "collision/queries.hpp"
#include "collision/world.hpp"

namespace fieldplan {

// A default-constructed FieldGains holds the defaults of WorkspaceField's arguments (which reads
// them from here); the floor is 0.05 x the influence.
struct FieldGains {
  double attractive = 1.0;        // xi [1/rad^2]
  double repulsive = 1.0;         // eta [m^2]
  double influence = 0.1;         // rho0 [m]
  double floor = 0.005;           // eps [m]
  double limit = 0.01;            // kappa [rad^2]
  double limit_margin = 0.1;      // [rad | m]
  bool goal_relief = true;
};

struct Field {
  Scope scope = kScopeAll;
  double padding = 0.0;
  FieldGains gains;
  std::vector<double> goal;                 // (n_dof,)
  std::vector<double> influence, eps;       // per pair of the scope; influence 0: no repulsion
  std::vector<double> reach;                // per robot body: the largest influence of its world pairs
  std::vector<double> lo, hi;               // finite joint limits (0 where infinite)
  std::vector<double> margin_lo, margin_hi;  // per joint; 0: no repulsion from that limit
  std::vector<double> eps_lo, eps_hi;
  std::vector<Vec3> centroid;               // per robot body, its frame: the side of touching witnesses
  std::vector<char> movable;                // per joint: joints outside it get no gradient
};

// A field for goal (n_dof) with gains; pair influences from the goal's pair clearances when
// goal_relief. lower/upper: joint limits (+-inf when unlimited); movable: per joint (empty: all).
Field make_field(const CollisionWorld& w, Scope scope, double padding, const double* goal, const FieldGains& gains,
                 const double* lower, const double* upper, std::vector<Vec3> centroid, std::vector<char> movable);

// Value of the field at q (n_dof), and its gradient into grad (n_dof). `repulsion_only`: the pair
// terms alone. Holds no lock: the caller holds the world's.
double evaluate_field(const CollisionWorld& w, const Field& f, const double* q, double* grad, QueryScratch& s,
                      bool repulsion_only = false);

}  // namespace fieldplan
