// KinematicTree: FK and point Jacobians of many configurations.
#include <nanobind/stl/optional.h>

#include <optional>

#include "bindings/bind.hpp"
#include "bindings/convert.hpp"
#include "robot/kinematics.hpp"
#include "robot/kinematics_batch.hpp"

namespace fieldplan::bindings {

using namespace nb::literals;

namespace {

KinematicTree make_tree(const InI& order, const InI& parent, const InI& kind, const InI& qidx, const InF& origin,
                        const InF& axis, const InF& mult, const InF& offset, int n_dof) {
  KinematicTree k;
  k.n_links = static_cast<int>(order.size());
  k.n_dof = n_dof;
  k.order = ints_of(order);
  k.parent = ints_of(parent);
  k.kind = ints_of(kind);
  k.qidx = ints_of(qidx);
  k.origin = poses_of(origin, "origin");
  k.axis = points_of(axis, "axis");
  k.mult = doubles_of(mult);
  k.offset = doubles_of(offset);
  k.validate();
  return k;
}

// Link poses of Q into `out`, or (None) into a new array, which is returned.
nb::object fk(const KinematicTree& k, const InF& Q, std::optional<OutF> out, int threads, bool stream) {
  const int64_t N = Q.ndim() == 2 ? static_cast<int64_t>(Q.shape(0)) : -1;
  expect_shape(Q, {N, k.n_dof}, "Q");
  std::optional<Output<double>> poses;
  if (out)
    expect_shape(*out, {N, k.n_links, 4, 4}, "out");
  else
    poses.emplace(std::initializer_list<size_t>{static_cast<size_t>(N), static_cast<size_t>(k.n_links), 4, 4});
  double* data = out ? out->data() : poses->data();
  const bool aligned = reinterpret_cast<uintptr_t>(data) % 16 == 0;
  {
    nb::gil_scoped_release release;
    fk_batch(k, Q.data(), N, threads, stream && aligned, data);
  }
  return poses ? poses->to_numpy() : nb::none();
}

nb::tuple points_and_jacobians(const KinematicTree& k, const InF& Q, const InI& links, const InF& points, int threads) {
  const int64_t N = Q.ndim() == 2 ? static_cast<int64_t>(Q.shape(0)) : -1;
  expect_shape(Q, {N, k.n_dof}, "Q");
  const int K = static_cast<int>(links.size());
  expect(points.ndim() == 3 && (points.shape(0) == 1 || static_cast<int64_t>(points.shape(0)) == N) &&
             points.shape(1) == static_cast<size_t>(K) && points.shape(2) == 3,
         "points must be (1 | N, K, 3)");
  for (int i = 0; i < K; ++i) expect(links.data()[i] >= 0 && links.data()[i] < k.n_links, "link index out of range");
  Output<double> pos({static_cast<size_t>(N), static_cast<size_t>(K), 3});
  Output<double> jac({static_cast<size_t>(N), static_cast<size_t>(K), 3, static_cast<size_t>(k.n_dof)});
  {
    nb::gil_scoped_release release;
    point_jacobian_batch(k, Q.data(), N, links.data(), K, points.data(), points.shape(0) == 1, threads, pos.data(),
                         jac.data());
  }
  return nb::make_tuple(pos.to_numpy(), jac.to_numpy());
}

}  // namespace

void bind_robot(nb::module_& m) {
  // The codes of the `kind` array a KinematicTree is built from.
  nb::enum_<JointKind>(m, "JointKind")
      .value("FIXED", kFixed)
      .value("REVOLUTE", kRevolute)
      .value("PRISMATIC", kPrismatic);

  nb::class_<KinematicTree>(m, "KinematicTree")
      .def(nb::new_(&make_tree), "order"_a, "parent"_a, "kind"_a, "qidx"_a, "origin"_a, "axis"_a, "mult"_a,
           "offset"_a, "n_dof"_a)
      .def_ro("n_links", &KinematicTree::n_links)
      .def_ro("n_dof", &KinematicTree::n_dof)
      .def("fk", &fk, "Q"_a, "out"_a.none(), "threads"_a, "stream"_a)
      .def("points_and_jacobians", &points_and_jacobians, "Q"_a, "links"_a, "points"_a, "threads"_a);
}

}  // namespace fieldplan::bindings
