// Worker processes for work that calls HDF5: the library serialises every call of a process
// behind one global lock, so threads that read HDF5 files scale only as far as the work outside
// HDF5 allows; separate processes each have their own library and scale with the cores.
//
// run_in_workers() forks `jobs` workers. They take items from a shared counter, run work(i),
// which returns the result as bytes, and send the bytes back through a pipe; the parent hands
// each to done(i, bytes) as it arrives, in completion order. A worker that dies (a signal, an
// exit without finishing) fails only the item it was working on, with a reason saying how it
// died; the other workers carry on with the rest. Items no worker completed or failed (every
// worker died) are reported as not done, for the caller to run itself.
//
// Preconditions: the caller is the only thread of the process using HDF5 or holding locks the
// work needs (fork copies just the calling thread), and work() does not throw. Workers end with
// _exit: no atexit handlers or static destructors run in them.
//
// Not here: what the work is, or encoding results (the caller's bytes are opaque).
#pragma once

#include <cstddef>
#include <functional>
#include <string>
#include <vector>

namespace pipeline {

struct WorkerFailure {
  std::size_t index = 0;
  std::string reason;
};

struct WorkerRun {
  bool forked = false;                  // false: no worker could be started (nothing was run)
  std::vector<WorkerFailure> failures;  // items whose worker died
  std::vector<std::size_t> not_done;    // items neither done nor failed
};

WorkerRun run_in_workers(std::size_t n_items, unsigned jobs,
                         const std::function<std::string(std::size_t)>& work,
                         const std::function<void(std::size_t, std::string&&)>& done);

}  // namespace pipeline
