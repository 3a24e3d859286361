// Result<T, E>: a value or an error, for real-time paths where exceptions are not allowed
// (std::expected is C++23, not in g++ 12). No allocation, no exceptions; reading the wrong
// alternative is a programming error caught by an assert in debug builds.
//   Result<Frame, CanError> read_frame();
//   if (auto r = read_frame()) use(*r); else count(r.error());
//   Status<CanError> send(...);  // Result<void, E>: success or an error
#pragma once

#include <cassert>
#include <type_traits>
#include <utility>
#include <variant>

namespace stride::core {

// Wraps an error so that it converts to a Result unambiguously (even when T and E convert to
// each other): return Unexpected{CanError::kTimeout};
template <class E>
struct Unexpected {
  E error;
};
template <class E>
Unexpected(E) -> Unexpected<E>;

template <class T, class E>
class [[nodiscard]] Result {
  static_assert(!std::is_reference_v<T> && !std::is_reference_v<E>);

 public:
  Result(const T& value) : v_(std::in_place_index<0>, value) {}        // NOLINT: implicit by design
  Result(T&& value) : v_(std::in_place_index<0>, std::move(value)) {}  // NOLINT
  template <class G>
  Result(Unexpected<G> e) : v_(std::in_place_index<1>, std::move(e.error)) {}  // NOLINT

  bool has_value() const noexcept { return v_.index() == 0; }
  explicit operator bool() const noexcept { return has_value(); }

  T& value() & noexcept {
    assert(has_value());
    return *std::get_if<0>(&v_);
  }
  const T& value() const& noexcept {
    assert(has_value());
    return *std::get_if<0>(&v_);
  }
  T&& value() && noexcept {
    assert(has_value());
    return std::move(*std::get_if<0>(&v_));
  }
  T& operator*() & noexcept { return value(); }
  const T& operator*() const& noexcept { return value(); }
  T* operator->() noexcept { return &value(); }
  const T* operator->() const noexcept { return &value(); }

  const E& error() const noexcept {
    assert(!has_value());
    return *std::get_if<1>(&v_);
  }

  template <class U>
  T value_or(U&& fallback) const& {
    return has_value() ? value() : static_cast<T>(std::forward<U>(fallback));
  }

 private:
  std::variant<T, E> v_;
};

// Success or an error.
template <class E>
class [[nodiscard]] Result<void, E> {
 public:
  Result() noexcept = default;
  template <class G>
  Result(Unexpected<G> e) : error_(std::move(e.error)), ok_(false) {}  // NOLINT

  bool has_value() const noexcept { return ok_; }
  explicit operator bool() const noexcept { return ok_; }
  const E& error() const noexcept {
    assert(!ok_);
    return error_;
  }

 private:
  E error_{};
  bool ok_ = true;
};

template <class E>
using Status = Result<void, E>;

}  // namespace stride::core
