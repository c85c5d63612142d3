#include "ratebench/core/large_array.h"

#include <cstdint>
#include <cstdlib>
#include <new>
#include <utility>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace ratebench {

namespace {
constexpr size_t kHugePage = size_t{2} << 20;
}

LargeArray::LargeArray(size_t count) : size_(count) {
  const size_t bytes = count * sizeof(double);
  if (bytes < kHugePage) {
    data_ = static_cast<double*>(::operator new(bytes == 0 ? 1 : bytes));
    return;
  }
  const size_t rounded = (bytes + kHugePage - 1) / kHugePage * kHugePage;
  void* p = std::aligned_alloc(kHugePage, rounded);
  if (!p) throw std::bad_alloc();
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  (void)::madvise(p, rounded, MADV_HUGEPAGE);  // advice only: without huge pages it is slower, not wrong
#endif
  data_ = static_cast<double*>(p);
  huge_ = true;
}

void reserve_large(std::vector<double>& v, size_t count) {
  if (count <= v.capacity()) return;
  v.reserve(count);
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  // The 2 MiB-aligned interior of the new block (the allocator's pages are 4 KiB aligned).
  const auto begin = reinterpret_cast<uintptr_t>(v.data() + v.size());
  const auto end = reinterpret_cast<uintptr_t>(v.data() + v.capacity());
  const uintptr_t first = (begin + kHugePage - 1) / kHugePage * kHugePage, last = end / kHugePage * kHugePage;
  if (last > first) (void)::madvise(reinterpret_cast<void*>(first), last - first, MADV_HUGEPAGE);
#endif
}

LargeArray::~LargeArray() {
  if (huge_) {
    std::free(data_);
  } else {
    ::operator delete(data_);
  }
}

LargeArray::LargeArray(LargeArray&& other) noexcept
    : data_(std::exchange(other.data_, nullptr)),
      size_(std::exchange(other.size_, 0)),
      huge_(std::exchange(other.huge_, false)) {}

LargeArray& LargeArray::operator=(LargeArray&& other) noexcept {
  if (this != &other) {
    LargeArray gone(std::move(*this));
    data_ = std::exchange(other.data_, nullptr);
    size_ = std::exchange(other.size_, 0);
    huge_ = std::exchange(other.huge_, false);
  }
  return *this;
}

}  // namespace ratebench
