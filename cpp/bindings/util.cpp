// The thread pool and the buffers kept for large outputs.
#include "bindings/bind.hpp"
#include "bindings/convert.hpp"
#include "util/buffer_pool.hpp"
#include "util/threads.hpp"

namespace fieldplan::bindings {

using namespace nb::literals;

void bind_util(nb::module_& m) {
  m.attr("BLOCK") = kBlock;
  m.attr("KEPT_OUTPUT_MIN_BYTES") = BufferPool::kMinBytes;
  m.attr("KEPT_OUTPUT_MAX_BYTES") = BufferPool::kMaxKeptBytes;
  m.def("kept_output_bytes", [] { return BufferPool::instance().kept_bytes(); },
        "Bytes of freed outputs the core keeps for reuse (outputs from KEPT_OUTPUT_MIN_BYTES on; at most "
        "KEPT_OUTPUT_MAX_BYTES in all).");
  m.def("num_threads", [] { return ThreadPool::instance().size(); }, "Threads a parallel query uses.");
  m.def("set_num_threads", [](int n) {
    expect(n >= 1, "the thread count must be >= 1");
    nb::gil_scoped_release release;
    ThreadPool::instance().resize(n);
  }, "n"_a);
}

}  // namespace fieldplan::bindings
