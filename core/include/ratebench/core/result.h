#pragma once
// Errors as values. Bad user input and instrument faults are not exceptions:
// a function that can meet them returns Result<T>, whose error says what went
// wrong in terms the user can act on (file, line, column, register, field).
// The kind is the process's exit status (docs/contracts.md).

#include <cassert>
#include <string>
#include <utility>
#include <variant>

namespace ratebench {

// A failed test or limit (exit status 1) is a measured FAIL, a result and not
// an error, so it has no kind here.
enum class ErrorKind {
  kBadInput = 2,  // bad input or usage: a file, a field, an argument
  kFault = 3,     // an instrument, protocol or I/O fault
};

struct Error {
  ErrorKind kind = ErrorKind::kBadInput;
  std::string message;
  // An interlock, an e-stop, a controller fault or a tripped watchdog: the
  // table stopped for a reason a person must look at, so a procedure group's
  // `retry` does not repeat it without an operator's acknowledgement.
  bool motion_fault = false;

  static Error bad_input(std::string message) { return {ErrorKind::kBadInput, std::move(message)}; }
  static Error fault(std::string message) { return {ErrorKind::kFault, std::move(message)}; }
  static Error motion(std::string message) { return {ErrorKind::kFault, std::move(message), true}; }
  int exit_code() const { return static_cast<int>(kind); }
};

template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : v_(std::move(value)) {}      // NOLINT: implicit by design
  Result(Error error) : v_(std::move(error)) {}  // NOLINT: implicit by design

  bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }

  T& value() & {
    assert(ok());
    return std::get<0>(v_);
  }
  const T& value() const& {
    assert(ok());
    return std::get<0>(v_);
  }
  T&& value() && {
    assert(ok());
    return std::get<0>(std::move(v_));
  }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

  const Error& error() const {
    assert(!ok());
    return std::get<1>(v_);
  }

 private:
  std::variant<T, Error> v_;
};

// Result<void>: success or an error.
class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(Error error) : error_(std::move(error)), ok_(false) {}  // NOLINT: implicit by design
  static Status success() { return {}; }

  bool ok() const { return ok_; }
  explicit operator bool() const { return ok_; }
  const Error& error() const {
    assert(!ok_);
    return error_;
  }

 private:
  Error error_;
  bool ok_ = true;
};

}  // namespace ratebench

// Early return on error, for functions that return a Result or a Status:
//   RB_TRY(table, connect_table(bench));   // declares `table` on success
//   RB_CHECK(table->stop(0));
#define RB_TRY(var, expr)                           \
  auto var##_result_ = (expr);                      \
  if (!var##_result_) return var##_result_.error(); \
  auto var = std::move(*var##_result_)
#define RB_CHECK(expr) \
  if (::ratebench::Status rb_status_ = (expr); !rb_status_) return rb_status_.error()
