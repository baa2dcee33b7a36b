// A fixed-capacity single-producer / single-consumer ring of slots, allocated at start-up: how a
// control tick hands work to a publishing thread without a lock, a system call or an
// allocation. The producer fills a slot in place (acquire, then commit); a full ring refuses
// (acquire returns null, counted as dropped) so the producer never waits.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>

namespace suture::msgs {

template <class T>
class SpscRing {
 public:
  // Start-up: capacity rounded up to a power of two (at least 2).
  void reset(uint32_t capacity) {
    uint32_t n = 2;
    while (n < capacity && n < (1u << 24)) n <<= 1;
    slots_.reset(new T[n]());
    mask_ = n - 1;
    head_ = tail_ = 0;
    dropped_ = 0;
  }
  bool allocated() const { return slots_ != nullptr; }

  // Producer: the next free slot (its old contents), or null when full.
  T* acquire() {
    const uint64_t head = head_.load(std::memory_order_relaxed);
    if (head - tail_.load(std::memory_order_acquire) > mask_) {
      dropped_.fetch_add(1, std::memory_order_relaxed);
      return nullptr;
    }
    return &slots_[head & mask_];
  }
  // Producer: publishes the slot acquire() returned.
  void commit() { head_.store(head_.load(std::memory_order_relaxed) + 1, std::memory_order_release); }

  // Consumer: the oldest committed slot, or null when empty; release() frees it.
  const T* peek() const {
    const uint64_t tail = tail_.load(std::memory_order_relaxed);
    return tail == head_.load(std::memory_order_acquire) ? nullptr : &slots_[tail & mask_];
  }
  void release() { tail_.store(tail_.load(std::memory_order_relaxed) + 1, std::memory_order_release); }

  uint64_t dropped() const { return dropped_.load(std::memory_order_relaxed); }
  uint32_t capacity() const { return mask_ + 1; }

 private:
  std::unique_ptr<T[]> slots_;
  uint32_t mask_ = 0;
  std::atomic<uint64_t> head_{0};
  std::atomic<uint64_t> tail_{0};
  std::atomic<uint64_t> dropped_{0};
};

}  // namespace suture::msgs
