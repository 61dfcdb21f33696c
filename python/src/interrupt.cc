// Interruptible: long work with the GIL released, Ctrl-C honoured (bindings.h).
#include <chrono>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <thread>

#include "bindings.h"

namespace tiltopt::python {

void Interruptible::Run(const std::function<void()>& work) {
  std::mutex mutex;
  std::condition_variable finished;
  bool done = false;
  std::exception_ptr failure;
  {
    py::gil_scoped_release release;
    std::thread worker([&] {
      try {
        work();
      } catch (...) {
        failure = std::current_exception();  // rethrown below, with the GIL held
      }
      std::lock_guard<std::mutex> lock(mutex);
      done = true;
      finished.notify_one();
    });
    std::unique_lock<std::mutex> lock(mutex);
    while (!finished.wait_for(lock, std::chrono::milliseconds(20), [&] { return done; })) {
      if (type_) continue;  // already stopping: let the work wind down
      lock.unlock();
      {
        py::gil_scoped_acquire gil;
        // Python's own SIGINT handler only sets a flag; its KeyboardInterrupt is raised here,
        // on the thread that called us (signals are handled on the main thread only).
        if (PyErr_CheckSignals() != 0) {
          PyObject *type = nullptr, *value = nullptr, *trace = nullptr;
          PyErr_Fetch(&type, &value, &trace);
          PyErr_NormalizeException(&type, &value, &trace);
          type_ = py::reinterpret_steal<py::object>(type);
          value_ = py::reinterpret_steal<py::object>(value);
          trace_ = py::reinterpret_steal<py::object>(trace);
          stop_.store(true);
        }
      }
      lock.lock();
    }
    lock.unlock();
    worker.join();
  }
  if (failure) std::rethrow_exception(failure);
}

void Interruptible::Reraise(const char* name, const py::object& value) {
  if (name != nullptr && value_) py::setattr(value_, name, value);
  PyErr_Restore(type_.release().ptr(), value_.release().ptr(), trace_.release().ptr());
  throw py::error_already_set();
}

}  // namespace tiltopt::python
