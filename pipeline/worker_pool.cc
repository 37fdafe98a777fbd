#include "pipeline/worker_pool.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdint>
#include <cstring>
#include <new>

namespace pipeline {
namespace {

// Message from a worker: a header, then `length` bytes of payload.
enum class MessageType : std::uint8_t { kStarted = 1, kDone = 2 };

struct Header {
  MessageType type;
  std::uint64_t index;
  std::uint64_t length;
};
constexpr std::size_t kHeaderSize = 1 + 8 + 8;

bool write_all(int fd, const void* data, std::size_t size) {
  const auto* bytes = static_cast<const unsigned char*>(data);
  while (size > 0) {
    const ssize_t n = ::write(fd, bytes, size);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    bytes += n;
    size -= static_cast<std::size_t>(n);
  }
  return true;
}

bool send(int fd, MessageType type, std::uint64_t index, const std::string& payload) {
  unsigned char header[kHeaderSize];
  header[0] = static_cast<unsigned char>(type);
  const std::uint64_t length = payload.size();
  std::memcpy(header + 1, &index, 8);
  std::memcpy(header + 9, &length, 8);
  return write_all(fd, header, kHeaderSize) && write_all(fd, payload.data(), payload.size());
}

[[noreturn]] void worker_main(int fd, std::atomic<std::uint64_t>& next, std::size_t n_items,
                              const std::function<std::string(std::size_t)>& work) {
  for (std::uint64_t i = next.fetch_add(1); i < n_items; i = next.fetch_add(1)) {
    if (!send(fd, MessageType::kStarted, i, {})) ::_exit(3);
    if (!send(fd, MessageType::kDone, i, work(static_cast<std::size_t>(i)))) ::_exit(3);
  }
  ::close(fd);
  ::_exit(0);
}

struct Worker {
  pid_t pid = -1;
  int fd = -1;
  std::string buffer;
  bool in_progress = false;
  std::uint64_t current = 0;
};

std::string describe(int status) {
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    return std::string("killed by signal ") + std::to_string(sig) + " (" + ::strsignal(sig) + ")";
  }
  if (WIFEXITED(status)) return "exited with code " + std::to_string(WEXITSTATUS(status));
  return "ended abnormally";
}

}  // namespace

WorkerRun run_in_workers(std::size_t n_items, unsigned jobs,
                         const std::function<std::string(std::size_t)>& work,
                         const std::function<void(std::size_t, std::string&&)>& done) {
  WorkerRun run;
  std::vector<bool> finished(n_items, false);
  void* shared = ::mmap(nullptr, sizeof(std::atomic<std::uint64_t>), PROT_READ | PROT_WRITE,
                        MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  if (shared == MAP_FAILED) {
    for (std::size_t i = 0; i < n_items; ++i) run.not_done.push_back(i);
    return run;
  }
  static_assert(std::atomic<std::uint64_t>::is_always_lock_free);
  auto* next = new (shared) std::atomic<std::uint64_t>(0);

  std::vector<Worker> workers;
  for (unsigned j = 0; j < jobs; ++j) {
    int fds[2];
    if (::pipe2(fds, O_CLOEXEC) != 0) break;
    const pid_t pid = ::fork();
    if (pid < 0) {
      ::close(fds[0]);
      ::close(fds[1]);
      break;
    }
    if (pid == 0) {
      ::close(fds[0]);
      for (const Worker& w : workers) ::close(w.fd);
      worker_main(fds[1], *next, n_items, work);
    }
    ::close(fds[1]);
    Worker w;
    w.pid = pid;
    w.fd = fds[0];
    workers.push_back(std::move(w));
  }
  run.forked = !workers.empty();

  std::size_t open = workers.size();
  std::vector<pollfd> polls;
  char chunk[1 << 16];
  while (open > 0) {
    polls.clear();
    for (const Worker& w : workers) {
      if (w.fd >= 0) polls.push_back(pollfd{w.fd, POLLIN, 0});
    }
    if (::poll(polls.data(), polls.size(), -1) < 0) {
      if (errno == EINTR) continue;
      break;
    }
    for (const pollfd& p : polls) {
      if (p.revents == 0) continue;
      Worker* w = nullptr;
      for (Worker& candidate : workers) {
        if (candidate.fd == p.fd) w = &candidate;
      }
      const ssize_t n = ::read(w->fd, chunk, sizeof chunk);
      if (n < 0 && errno == EINTR) continue;
      if (n > 0) {
        w->buffer.append(chunk, static_cast<std::size_t>(n));
        // Complete messages.
        std::size_t at = 0;
        while (w->buffer.size() - at >= kHeaderSize) {
          Header h;
          h.type = static_cast<MessageType>(w->buffer[at]);
          std::memcpy(&h.index, w->buffer.data() + at + 1, 8);
          std::memcpy(&h.length, w->buffer.data() + at + 9, 8);
          if (w->buffer.size() - at - kHeaderSize < h.length) break;
          if (h.index < n_items) {
            if (h.type == MessageType::kStarted) {
              w->in_progress = true;
              w->current = h.index;
            } else {
              w->in_progress = false;
              finished[h.index] = true;
              done(static_cast<std::size_t>(h.index),
                   w->buffer.substr(at + kHeaderSize, static_cast<std::size_t>(h.length)));
            }
          }
          at += kHeaderSize + static_cast<std::size_t>(h.length);
        }
        w->buffer.erase(0, at);
        continue;
      }
      // End of the worker's output: it finished or died.
      ::close(w->fd);
      w->fd = -1;
      --open;
      int status = 0;
      while (::waitpid(w->pid, &status, 0) < 0 && errno == EINTR) {
      }
      const bool clean = WIFEXITED(status) && WEXITSTATUS(status) == 0;
      if (w->in_progress && !finished[w->current]) {
        finished[w->current] = true;
        run.failures.push_back({static_cast<std::size_t>(w->current),
                                "the worker process reading it " +
                                    (clean ? std::string("stopped") : describe(status))});
      }
    }
  }
  ::munmap(shared, sizeof(std::atomic<std::uint64_t>));
  for (std::size_t i = 0; i < n_items; ++i) {
    if (!finished[i]) run.not_done.push_back(i);
  }
  return run;
}

}  // namespace pipeline
