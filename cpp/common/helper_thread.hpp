#pragma once
/// Fork-join of two tasks over the calling thread and one persistent helper thread.
#include <atomic>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <thread>
#include <type_traits>
#include <utility>
#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace ea {

/// One spin-wait step: the x86 pause hint (yield elsewhere).
inline void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
  _mm_pause();
#else
  std::this_thread::yield();
#endif
}

/// One persistent helper thread that runs one task at a time for its owner. run(main, side) runs
/// side() on the helper and main() on the caller, and returns once both have finished. Either side
/// busy-waits briefly for the other (pause-spinning for kPauseOnlyMicroseconds, then spinning with
/// std::this_thread::yield() up to kSpinMicroseconds, so other runnable threads get the core),
/// then sleeps on a condition variable, so an idle owner costs no CPU. If the helper has not picked side() up by the time main() returns (a
/// loaded machine, a freshly woken or, after fork(), absent helper), the caller runs side() itself:
/// a call never waits for the helper to be scheduled. One caller at a time (the owner serialises).
///
/// Back-off (issue 16): a run is a strike when the helper did not take side(), or the caller then
/// waited for it longer than side() ran on it (it started side() more than main()'s duration late:
/// the other core is busy, and running side() here would have been faster).
/// After kStrikes consecutive strikes the next kBackoffRuns runs execute main() then side() on the
/// caller without waking the helper; then it is tried again. So with the other core taken the
/// helper costs (almost) nothing; results never depend on where side() ran.
class HelperThread {
 public:
  /// How long either side busy-waits before blocking, microseconds.
  static constexpr int kSpinMicroseconds = 100;
  /// Initial part of the busy-wait without yielding, microseconds.
  static constexpr int kPauseOnlyMicroseconds = 10;
  /// Consecutive unhelpful runs before backing off.
  static constexpr int kStrikes = 3;
  /// Runs executed on the caller alone after kStrikes strikes.
  static constexpr int kBackoffRuns = 256;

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
    if (backoff_ > 0) {  // backing off: both here, main first (see the class comment)
      --backoff_;
      ++runs_backed_off_;
      std::exception_ptr main_error;
      try {
        main();
      } catch (...) {
        main_error = std::current_exception();
      }
      std::exception_ptr side_error;
      try {
        side();
      } catch (...) {
        side_error = std::current_exception();
      }
      if (main_error) std::rethrow_exception(main_error);
      if (side_error) std::rethrow_exception(side_error);
      return;
    }
    using SideFn = std::remove_reference_t<Side>;
    const long before = tasks_on_helper();
    post(+[](void* ctx) { (*static_cast<SideFn*>(ctx))(); }, const_cast<void*>(static_cast<const void*>(&side)));
    std::exception_ptr main_error;
    try {
      main();
    } catch (...) {
      main_error = std::current_exception();
    }
    const auto t1 = now_ns();
    std::exception_ptr side_error = join();
    record(tasks_on_helper() != before, last_task_ns_, now_ns() - t1);
    if (main_error) std::rethrow_exception(main_error);
    if (side_error) std::rethrow_exception(side_error);
  }

  /// Number of side() tasks the helper thread (not the caller) has run so far.
  long tasks_on_helper() const { return tasks_on_helper_.load(std::memory_order_relaxed); }
  /// Runs executed on the caller alone because of the back-off.
  long runs_backed_off() const { return runs_backed_off_; }

 private:
  enum State : int { kIdle, kPosted, kRunning, kDone };
  using Task = void (*)(void*);
  void post(Task task, void* ctx);
  /// Waits for (or takes over) the posted task; returns its exception, if any.
  std::exception_ptr join();
  void loop();
  static long long now_ns();
  /// Back-off bookkeeping of one run: did the helper take side(), how long side() ran on it, how
  /// long the caller waited in join() after main() (nanoseconds).
  void record(bool on_helper, long long side_ns, long long wait_ns);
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
  long long last_task_ns_ = 0;  // wall time of the helper's last side() (written before kDone)
  int strikes_ = 0;           // consecutive unhelpful runs (caller side only)
  int backoff_ = 0;           // runs left to execute on the caller alone
  long runs_backed_off_ = 0;
  std::thread thread_;
};

}  // namespace ea
