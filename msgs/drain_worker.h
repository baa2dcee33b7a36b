// A thread that empties a telemetry queue off the control tick: it calls drain() every poll
// period until stopped, and once more after the stop so nothing queued before it is left behind.
// Start-up and shut-down only (start allocates the thread and the callable).
#pragma once

#include <atomic>
#include <chrono>
#include <functional>
#include <thread>

namespace suture::msgs {

class DrainWorker {
 public:
  DrainWorker() = default;
  DrainWorker(const DrainWorker&) = delete;
  DrainWorker& operator=(const DrainWorker&) = delete;
  ~DrainWorker() { stop(); }

  // false when already running.
  bool start(std::function<void()> drain, int poll_ms) {
    if (thread_.joinable()) return false;
    stop_.store(false, std::memory_order_release);
    const auto period = std::chrono::milliseconds(poll_ms > 0 ? poll_ms : 1);
    thread_ = std::thread([this, drain = std::move(drain), period] {
      while (!stop_.load(std::memory_order_acquire)) {
        drain();
        std::this_thread::sleep_for(period);
      }
      drain();
    });
    return true;
  }
  void stop() {
    if (!thread_.joinable()) return;
    stop_.store(true, std::memory_order_release);
    thread_.join();
  }
  bool running() const { return thread_.joinable(); }

 private:
  std::thread thread_;
  std::atomic<bool> stop_{false};
};

}  // namespace suture::msgs
