// The Python module fieldplan._core. The files of cpp/bindings/ are the only ones that know
// Python; each binds one room of the core (see bind.hpp). Batch calls release the GIL while
// they compute.
#define FIELDPLAN_IMPORTS_NUMPY  // this file fills numpy's C API table for all of them
#include "bindings/convert.hpp"

#include "bindings/bind.hpp"

NB_MODULE(_core, m) {
  if (PyArray_ImportNumPyAPI() < 0) throw nanobind::python_error();
  m.doc() = "fieldplan's compiled core: kinematics, convex bodies, GJK/EPA, collision queries, motion checks.";
  using namespace fieldplan::bindings;
  bind_util(m);
  bind_robot(m);
  bind_geometry(m);
  bind_collision(m);
  bind_planning(m);
  bind_reactive(m);
}
