// The parts of the module fieldplan._core, one per room of the core; module.cpp calls them in
// the rooms' order, so a part may use the types and enums bound by the parts before it.
#pragma once

#include <nanobind/nanobind.h>

namespace fieldplan::bindings {

void bind_util(nanobind::module_& m);       // util.cpp: the thread pool, kept output buffers
void bind_robot(nanobind::module_& m);      // robot.cpp: KinematicTree
void bind_geometry(nanobind::module_& m);   // geometry.cpp: BodySet, hulls, single-pair queries
void bind_collision(nanobind::module_& m);  // collision.cpp: CollisionWorld and its queries
void bind_planning(nanobind::module_& m);   // planning.cpp: Field, plans, shortcuts, poses
void bind_reactive(nanobind::module_& m);   // reactive.cpp: ReactiveController

}  // namespace fieldplan::bindings
