#pragma once
/// Fork-join of two tasks over the calling thread and one persistent helper thread.
#include <atomic>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <thread>
#include <type_traits>
#include <utility>

namespace ea {

/// One persistent helper thread that runs one task at a time for its owner. run(main, side) runs
/// side() on the helper and main() on the caller, and returns once both have finished. Either side
/// busy-waits briefly for the other (pause-spinning for kPauseOnlyMicroseconds, then spinning with
/// std::this_thread::yield() up to kSpinMicroseconds, so other runnable threads get the core),
/// then sleeps on a condition variable, so an idle owner costs no CPU. If the helper has not picked side() up by the time main() returns (a
/// loaded machine, a freshly woken or, after fork(), absent helper), the caller runs side() itself:
/// a call never waits for the helper to be scheduled. One caller at a time (the owner serialises).
class HelperThread {
 public:
  /// How long either side busy-waits before blocking, microseconds.
  static constexpr int kSpinMicroseconds = 100;
  /// Initial part of the busy-wait without yielding, microseconds.
  static constexpr int kPauseOnlyMicroseconds = 10;

  HelperThread();
  /// Stops and joins the helper (detaches it in a fork()ed child, where it does not exist).
  ~HelperThread();
  HelperThread(const HelperThread&) = delete;
  HelperThread& operator=(const HelperThread&) = delete;

  /// Runs main() here and side() concurrently (on the helper, or here after main() when the helper
  /// has not started it). Both always run to completion; then main()'s exception is rethrown if it
  /// threw, else side()'s.
  template <typename Main, typename Side>
  void run(Main&& main, Side&& side) {
    using SideFn = std::remove_reference_t<Side>;
    post(+[](void* ctx) { (*static_cast<SideFn*>(ctx))(); }, const_cast<void*>(static_cast<const void*>(&side)));
    std::exception_ptr main_error;
    try {
      main();
    } catch (...) {
      main_error = std::current_exception();
    }
    std::exception_ptr side_error = join();
    if (main_error) std::rethrow_exception(main_error);
    if (side_error) std::rethrow_exception(side_error);
  }

  /// Number of side() tasks the helper thread (not the caller) has run so far.
  long tasks_on_helper() const { return tasks_on_helper_.load(std::memory_order_relaxed); }

 private:
  enum State : int { kIdle, kPosted, kRunning, kDone };
  using Task = void (*)(void*);
  void post(Task task, void* ctx);
  /// Waits for (or takes over) the posted task; returns its exception, if any.
  std::exception_ptr join();
  void loop();
  template <typename Ready>
  bool spin_until(Ready&& ready) const;

  std::atomic<int> state_{kIdle};
  std::atomic<bool> stop_{false};
  std::atomic<long> tasks_on_helper_{0};
  Task task_ = nullptr;
  void* ctx_ = nullptr;
  std::exception_ptr error_;
  std::mutex mutex_;
  std::condition_variable posted_, done_;
  long owner_pid_ = 0;
  std::thread thread_;
};

}  // namespace ea
