// Counts heap allocations made by the calling thread, so tests can prove a code path allocates
// nothing. Linked into every test and benchmark binary (test/support/alloc_counter.cpp replaces
// malloc, calloc, realloc, posix_memalign, aligned_alloc and every operator new).
#pragma once

#include <cstdint>

namespace suture::test_support {

// Allocations by this thread since it started.
uint64_t allocation_count();
// False in sanitizer builds, where the sanitizer owns malloc and nothing is counted.
bool allocation_counting_active();

class AllocationScope {
 public:
  AllocationScope() : start_(allocation_count()) {}
  uint64_t allocations() const { return allocation_count() - start_; }

 private:
  uint64_t start_;
};

}  // namespace suture::test_support
