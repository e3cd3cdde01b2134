// What every binding file shares: numpy arrays in and out, and the argument checks whose
// failures reach Python as ValueError (nanobind translates std::invalid_argument).
//
// Arrays come in as C-contiguous float64 / int32 (nanobind converts other dtypes and layouts);
// the Python layer checks shapes and values and words the errors.
#pragma once

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

// numpy's C API is one table of function pointers, filled once by module.cpp (which defines
// FIELDPLAN_IMPORTS_NUMPY) and shared by every binding file through this name.
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#define PY_ARRAY_UNIQUE_SYMBOL fieldplan_ARRAY_API
#ifndef FIELDPLAN_IMPORTS_NUMPY
#define NO_IMPORT_ARRAY
#endif
#include <numpy/arrayobject.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "util/buffer_pool.hpp"
#include "util/math.hpp"

namespace fieldplan::bindings {

namespace nb = nanobind;

using InF = nb::ndarray<const double, nb::c_contig, nb::device::cpu>;
using InI = nb::ndarray<const int32_t, nb::c_contig, nb::device::cpu>;
using OutF = nb::ndarray<double, nb::c_contig, nb::device::cpu>;

// numpy's dtype number of T.
template <class T>
constexpr int numpy_type();
template <>
constexpr int numpy_type<double>() { return NPY_FLOAT64; }
template <>
constexpr int numpy_type<int64_t>() { return NPY_INT64; }
template <>
constexpr int numpy_type<int32_t>() { return NPY_INT32; }
template <>
constexpr int numpy_type<bool>() { return NPY_BOOL; }

// An output array: made as a numpy array (with the GIL held), filled in C++ (the GIL may be
// released meanwhile), then handed over. numpy's array type is used because an array exported by
// nanobind passes through numpy.asarray, a cost comparable to a whole single-pair query. Large
// outputs live in a BufferPool buffer, returned to the pool when the array dies.
template <class T>
class Output {
 public:
  explicit Output(std::initializer_list<size_t> shape) {
    npy_intp dims[NPY_MAXDIMS];
    int nd = 0;
    size_t bytes = sizeof(T);
    for (const size_t n : shape) dims[nd++] = static_cast<npy_intp>(n), bytes *= n;
    if (bytes < BufferPool::kMinBytes) {
      array_ = nb::steal(PyArray_SimpleNew(nd, dims, numpy_type<T>()));
      if (!array_.is_valid()) throw nb::python_error();
      return;
    }
    auto buffer = std::make_unique<Buffer>(BufferPool::instance().take(bytes));
    void* data = buffer->bytes.get();
    nb::capsule owner(buffer.get(), [](void* p) noexcept {
      const std::unique_ptr<Buffer> b(static_cast<Buffer*>(p));
      BufferPool::instance().give(std::move(*b));
    });
    buffer.release();  // the capsule owns it now
    array_ = nb::steal(PyArray_SimpleNewFromData(nd, dims, numpy_type<T>(), data));
    if (!array_.is_valid()) throw nb::python_error();
    if (PyArray_SetBaseObject(numpy_array(), owner.release().ptr()) < 0) throw nb::python_error();
  }
  T* data() { return static_cast<T*>(PyArray_DATA(numpy_array())); }
  nb::object to_numpy() { return std::move(array_); }
  // Read-only, for frozen results.
  nb::object to_frozen() {
    PyArray_CLEARFLAGS(numpy_array(), NPY_ARRAY_WRITEABLE);
    return std::move(array_);
  }

 private:
  PyArrayObject* numpy_array() { return reinterpret_cast<PyArrayObject*>(array_.ptr()); }

  nb::object array_;
};

inline void expect(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument(what);
}
// A literal is made a string only when the check fails (some checks run per value).
inline void expect(bool ok, const char* what) {
  if (!ok) throw std::invalid_argument(what);
}

template <class A>
std::string shape_of(const A& a) {
  std::string s = "(";
  for (size_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

template <class A>
void expect_shape(const A& a, std::initializer_list<int64_t> shape, const char* name) {
  bool ok = a.ndim() == shape.size();
  size_t i = 0;
  for (int64_t s : shape) ok = ok && (s < 0 || static_cast<int64_t>(a.shape(i++)) == s);
  expect(ok, std::string(name) + " has shape " + shape_of(a));
}

inline std::vector<Pose> poses_of(const InF& a, const char* name) {
  expect(a.ndim() == 3 && a.shape(1) >= 3 && a.shape(2) == 4, std::string(name) + " must be (n, 4, 4)");
  std::vector<Pose> out(a.shape(0));
  const size_t stride = a.shape(1) * 4;
  for (size_t i = 0; i < out.size(); ++i) out[i] = pose_from_rows(a.data() + i * stride);
  return out;
}

inline Pose pose_of(const InF& a, const char* name) {
  expect(a.ndim() == 2 && (a.shape(0) == 4 || a.shape(0) == 3) && a.shape(1) == 4, std::string(name) + " must be (4, 4)");
  return pose_from_rows(a.data());
}

inline std::vector<Vec3> points_of(const InF& a, const char* name) {
  expect(a.ndim() == 2 && a.shape(1) == 3, std::string(name) + " must be (n, 3)");
  std::vector<Vec3> out(a.shape(0));
  for (size_t i = 0; i < out.size(); ++i) out[i] = {a.data()[3 * i], a.data()[3 * i + 1], a.data()[3 * i + 2]};
  return out;
}

// points_of, every coordinate checked finite (`what` names them in the error).
inline std::vector<Vec3> finite_points_of(const InF& a, const char* name, const char* what) {
  for (size_t i = 0; i < a.size(); ++i) expect(std::isfinite(a.data()[i]), what);
  return points_of(a, name);
}

// Centres (n, 3) of spheres of radius r, checked: finite, r finite and >= 0.
inline void expect_spheres(const InF& c, double r) {
  expect(std::isfinite(r) && r >= 0.0, "sphere radius must be finite and >= 0");
  expect(c.ndim() == 2 && c.shape(1) == 3, "centres must be (n, 3)");
  expect(std::all_of(c.data(), c.data() + c.size(), [](double v) { return std::isfinite(v); }),
         "sphere centres must be finite");
}

inline std::vector<Vec3> sphere_centres(const InF& c, double r) {
  expect_spheres(c, r);
  return points_of(c, "centres");
}

inline std::vector<int32_t> ints_of(const InI& a) { return std::vector<int32_t>(a.data(), a.data() + a.size()); }
inline std::vector<double> doubles_of(const InF& a) { return std::vector<double>(a.data(), a.data() + a.size()); }

inline nb::object vec3(Vec3 v) {
  Output<double> o({3});
  o.data()[0] = v.x, o.data()[1] = v.y, o.data()[2] = v.z;
  return o.to_numpy();
}

// A read-only (3,) array, for frozen results.
inline nb::object frozen_vec3(Vec3 v) {
  Output<double> o({3});
  o.data()[0] = v.x, o.data()[1] = v.y, o.data()[2] = v.z;
  return o.to_frozen();
}

}  // namespace fieldplan::bindings
