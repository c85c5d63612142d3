#pragma once
// An uninitialised array of doubles for arrays of tens to hundreds of MB
// that are written once and then read many times (the Allan phase). A fresh
// 80 MB vector costs 20,000 first-touch page faults in 4 KiB pages, a
// quarter of a second here: far more than the arithmetic. Large arrays are
// aligned to 2 MiB and advised as huge pages where the kernel offers them
// on request (transparent_hugepage = madvise), which cuts the faults 500-fold.

#include <cstddef>
#include <vector>

namespace ratebench {

// Reserves room for `count` doubles in an empty-or-short vector and advises
// the untouched reservation as huge pages (the same first-touch saving for
// arrays that grow by push_back, such as a log's columns).
void reserve_large(std::vector<double>& v, size_t count);

class LargeArray {
 public:
  LargeArray() = default;
  explicit LargeArray(size_t count);  // contents indeterminate: write before reading
  ~LargeArray();
  LargeArray(const LargeArray&) = delete;
  LargeArray& operator=(const LargeArray&) = delete;
  LargeArray(LargeArray&& other) noexcept;
  LargeArray& operator=(LargeArray&& other) noexcept;

  double* data() { return data_; }
  const double* data() const { return data_; }
  size_t size() const { return size_; }
  double& operator[](size_t i) { return data_[i]; }
  const double& operator[](size_t i) const { return data_[i]; }

 private:
  double* data_ = nullptr;
  size_t size_ = 0;
  bool huge_ = false;
};

}  // namespace ratebench
