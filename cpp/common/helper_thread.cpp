#include "common/helper_thread.hpp"

#include <unistd.h>

#include <chrono>

namespace ea {

HelperThread::HelperThread() : owner_pid_(static_cast<long>(::getpid())), thread_([this] { loop(); }) {}

HelperThread::~HelperThread() {
  stop_.store(true);
  { const std::lock_guard<std::mutex> lock(mutex_); }
  posted_.notify_one();
  if (static_cast<long>(::getpid()) == owner_pid_) {
    thread_.join();
  } else {
    thread_.detach();  // fork()ed child: the helper thread was not copied
  }
}

template <typename Ready>
bool HelperThread::spin_until(Ready&& ready) const {
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  const auto polite = start + std::chrono::microseconds(kPauseOnlyMicroseconds);
  const auto deadline = start + std::chrono::microseconds(kSpinMicroseconds);
  for (;;) {
    for (int i = 0; i < 32; ++i) {
      if (ready()) return true;
      cpu_relax();
    }
    const auto now = Clock::now();
    if (now >= deadline) return ready();
    if (now >= polite) std::this_thread::yield();  // let other runnable threads have this core
  }
}

long long HelperThread::now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

void HelperThread::record(bool on_helper, long long side_ns, long long wait_ns) {
  if (on_helper && wait_ns <= side_ns) {
    strikes_ = 0;
    return;
  }
  if (++strikes_ >= kStrikes) {
    strikes_ = 0;
    backoff_ = kBackoffRuns;
  }
}

void HelperThread::post(Task task, void* ctx) {
  task_ = task;
  ctx_ = ctx;
  error_ = nullptr;
  state_.store(kPosted, std::memory_order_release);
  { const std::lock_guard<std::mutex> lock(mutex_); }  // pairs with the helper's predicate check
  posted_.notify_one();
}

std::exception_ptr HelperThread::join() {
  int expected = kPosted;
  if (state_.compare_exchange_strong(expected, kIdle, std::memory_order_acq_rel)) {
    // Not picked up: run it here.
    std::exception_ptr error;
    try {
      task_(ctx_);
    } catch (...) {
      error = std::current_exception();
    }
    return error;
  }
  auto done = [this] { return state_.load(std::memory_order_acquire) == kDone; };
  if (!spin_until(done)) {
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, done);
  }
  state_.store(kIdle, std::memory_order_relaxed);
  return std::exchange(error_, nullptr);
}

void HelperThread::loop() {
  auto wake = [this] { return stop_.load(std::memory_order_acquire) || state_.load(std::memory_order_acquire) == kPosted; };
  for (;;) {
    if (!spin_until(wake)) {
      std::unique_lock<std::mutex> lock(mutex_);
      posted_.wait(lock, wake);
    }
    if (stop_.load(std::memory_order_acquire)) return;
    int expected = kPosted;
    if (!state_.compare_exchange_strong(expected, kRunning, std::memory_order_acq_rel)) continue;  // taken back
    const long long t0 = now_ns();
    try {
      task_(ctx_);
    } catch (...) {
      error_ = std::current_exception();
    }
    last_task_ns_ = now_ns() - t0;
    tasks_on_helper_.fetch_add(1, std::memory_order_relaxed);
    state_.store(kDone, std::memory_order_release);
    { const std::lock_guard<std::mutex> lock(mutex_); }
    done_.notify_one();
  }
}

}  // namespace ea
