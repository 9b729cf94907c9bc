// Fixed-capacity ring buffers for the eligibility-trace queue: newest first, the oldest entry drops
// when a push finds the buffer full. The index arithmetic is shared by the compile-time buffer
// (firmware) and by queues whose storage a caller provides (the learner, whose lambda is a flag).
#pragma once
#include <array>
#include <cstdint>

namespace lander::fw {

class RingIndex {
 public:
  constexpr explicit RingIndex(std::uint32_t capacity = 1) : capacity_(capacity == 0 ? 1 : capacity) {}

  constexpr std::uint32_t capacity() const { return capacity_; }
  constexpr std::uint32_t size() const { return size_; }
  constexpr bool empty() const { return size_ == 0; }
  constexpr bool full() const { return size_ == capacity_; }
  constexpr void clear() { size_ = 0; }

  // Slot of the k-th newest entry, k < size(). A k outside that (a caller's bug) gives the newest
  // entry's slot: every result indexes the storage, whatever k.
  constexpr std::uint32_t slot(std::uint32_t k) const {
    k = k < size_ ? k : 0;
    return head_ >= k ? head_ - k : head_ + capacity_ - k;
  }
  // Slot the next push writes: the oldest entry's slot when full (it drops out).
  constexpr std::uint32_t next_slot() const { return head_ + 1 == capacity_ ? 0 : head_ + 1; }
  // Makes the slot returned by next_slot() the newest entry.
  constexpr void commit_push() {
    head_ = next_slot();
    if (size_ < capacity_) ++size_;
  }
  constexpr std::uint32_t head() const { return head_; }
  constexpr void restore(std::uint32_t head, std::uint32_t size) {
    head_ = head < capacity_ ? head : 0;
    size_ = size <= capacity_ ? size : capacity_;
  }

 private:
  std::uint32_t capacity_;
  std::uint32_t head_ = 0;  // slot of the newest entry
  std::uint32_t size_ = 0;
};

template <class T, std::uint32_t Capacity>
class RingBuffer {
  static_assert(Capacity >= 1, "a ring buffer holds at least one entry");

 public:
  static constexpr std::uint32_t kCapacity = Capacity;

  constexpr std::uint32_t size() const { return index_.size(); }
  constexpr bool empty() const { return index_.empty(); }
  constexpr bool full() const { return index_.full(); }
  constexpr void clear() { index_.clear(); }

  // Pushes a copy of `value` as the newest entry.
  constexpr void push(const T& value) {
    items_[index_.next_slot()] = value;
    index_.commit_push();
  }
  // Storage of the entry the next push creates, for filling in place; then call commit_push().
  constexpr T& next() { return items_[index_.next_slot()]; }
  constexpr void commit_push() { index_.commit_push(); }

  // k = 0 is the newest entry; k < size() (any other k reads the newest entry, never past the storage).
  constexpr T& operator[](std::uint32_t k) { return items_[index_.slot(k)]; }
  constexpr const T& operator[](std::uint32_t k) const { return items_[index_.slot(k)]; }

 private:
  std::array<T, Capacity> items_{};
  RingIndex index_{Capacity};
};

}  // namespace lander::fw
