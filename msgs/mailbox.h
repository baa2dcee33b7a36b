// The latest value of a message, handed from the thread that receives it to the control tick
// without a lock, a system call or an allocation: a sequence lock over a trivially copyable T.
//
// One writer (the bus's receive thread) calls write(); readers (the tick) call read(), which
// retries while a write is in progress and so always returns a whole message, never a mix of
// two. A reader never blocks the writer; a write takes a copy of T.
#pragma once

#include <atomic>
#include <cstdint>
#include <cstring>
#include <type_traits>

namespace suture::msgs {

template <class T>
class Mailbox {
  static_assert(std::is_trivially_copyable<T>::value, "Mailbox holds plain messages");

 public:
  void write(const T& value) {
    const uint64_t s = sequence_.load(std::memory_order_relaxed);
    sequence_.store(s + 1, std::memory_order_relaxed);  // odd: writing
    std::atomic_thread_fence(std::memory_order_release);
    std::memcpy(&value_, &value, sizeof(T));
    sequence_.store(s + 2, std::memory_order_release);
  }

  // false while nothing was ever written. Returns the newest complete value.
  bool read(T* out) const {
    for (;;) {
      const uint64_t before = sequence_.load(std::memory_order_acquire);
      if (before == 0) return false;
      if (before & 1) continue;
      std::memcpy(out, &value_, sizeof(T));
      std::atomic_thread_fence(std::memory_order_acquire);
      if (sequence_.load(std::memory_order_relaxed) == before) return true;
    }
  }

  // How many values were written (a reader can tell a new one from the one it has).
  uint64_t writes() const { return sequence_.load(std::memory_order_acquire) / 2; }
  void clear() { sequence_.store(0, std::memory_order_release); }

 private:
  std::atomic<uint64_t> sequence_{0};
  T value_{};
};

}  // namespace suture::msgs
