// A vector with inline storage for at most N elements: it never touches the heap and reports
// overflow instead of growing, so it can hold contact sets, frame queues and the like on the
// real-time path.
#pragma once

#include <cassert>
#include <cstddef>
#include <new>
#include <type_traits>
#include <utility>

namespace stride::core {

template <class T, std::size_t N>
class FixedVector {
 public:
  using value_type = T;
  using size_type = std::size_t;
  using iterator = T*;
  using const_iterator = const T*;

  FixedVector() noexcept = default;

  FixedVector(const FixedVector& other) noexcept(std::is_nothrow_copy_constructible_v<T>) {
    for (const T& v : other) unchecked_emplace(v);
  }
  FixedVector(FixedVector&& other) noexcept(std::is_nothrow_move_constructible_v<T>) {
    for (T& v : other) unchecked_emplace(std::move(v));
  }
  FixedVector& operator=(const FixedVector& other) noexcept(
      std::is_nothrow_copy_constructible_v<T>) {
    if (this != &other) {
      clear();
      for (const T& v : other) unchecked_emplace(v);
    }
    return *this;
  }
  FixedVector& operator=(FixedVector&& other) noexcept(std::is_nothrow_move_constructible_v<T>) {
    if (this != &other) {
      clear();
      for (T& v : other) unchecked_emplace(std::move(v));
    }
    return *this;
  }
  ~FixedVector() { clear(); }

  // False (and nothing added) when full.
  [[nodiscard]] bool push_back(const T& value) { return emplace_back(value) != nullptr; }
  [[nodiscard]] bool push_back(T&& value) { return emplace_back(std::move(value)) != nullptr; }

  // The new element, or nullptr (and nothing constructed) when full.
  template <class... Args>
  [[nodiscard]] T* emplace_back(Args&&... args) {
    if (size_ == N) return nullptr;
    return unchecked_emplace(std::forward<Args>(args)...);
  }

  void pop_back() noexcept {
    assert(size_ > 0);
    --size_;
    data()[size_].~T();
  }

  void clear() noexcept {
    // Destroy in reverse order of construction, as std::vector does.
    while (size_ > 0) pop_back();
  }

  T& operator[](size_type i) noexcept {
    assert(i < size_);
    return data()[i];
  }
  const T& operator[](size_type i) const noexcept {
    assert(i < size_);
    return data()[i];
  }
  T& front() noexcept { return (*this)[0]; }
  const T& front() const noexcept { return (*this)[0]; }
  T& back() noexcept { return (*this)[size_ - 1]; }
  const T& back() const noexcept { return (*this)[size_ - 1]; }

  T* data() noexcept { return std::launder(reinterpret_cast<T*>(storage_)); }
  const T* data() const noexcept { return std::launder(reinterpret_cast<const T*>(storage_)); }

  iterator begin() noexcept { return data(); }
  iterator end() noexcept { return data() + size_; }
  const_iterator begin() const noexcept { return data(); }
  const_iterator end() const noexcept { return data() + size_; }

  size_type size() const noexcept { return size_; }
  static constexpr size_type capacity() noexcept { return N; }
  bool empty() const noexcept { return size_ == 0; }
  bool full() const noexcept { return size_ == N; }

 private:
  template <class... Args>
  T* unchecked_emplace(Args&&... args) {
    T* p = ::new (static_cast<void*>(storage_ + size_ * sizeof(T))) T(std::forward<Args>(args)...);
    ++size_;  // after construction, so a throwing constructor leaves the vector unchanged
    return p;
  }

  // At least one byte so that N == 0 still compiles.
  alignas(T) std::byte storage_[N > 0 ? N * sizeof(T) : 1];
  size_type size_ = 0;
};

}  // namespace stride::core
