// Two error channels (../shared/STYLE.md): FACECAST_CHECK for programmer errors, which abort, and
// Status / Result<T> for everything the world can do to us (a file, a flag, a packet), which
// return.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <string>
#include <utility>
#include <variant>

namespace facecast {

// Ok, or an error with a message that names what was wrong and where (file, line, field).
class [[nodiscard]] Status {
 public:
  Status() = default;
  static Status Ok() { return {}; }
  static Status Error(std::string message) { return Status(std::move(message)); }

  bool ok() const { return !failed_; }
  const std::string& message() const { return message_; }

 private:
  explicit Status(std::string message) : failed_(true), message_(std::move(message)) {}
  bool failed_ = false;
  std::string message_;
};

// A value, or the Status that explains why there is none.
template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : state_(std::move(value)) {}  // NOLINT: implicit by design, like std::expected.
  Result(Status error) : state_(std::move(error)) {}  // NOLINT

  bool ok() const { return std::holds_alternative<T>(state_); }
  const Status& status() const {
    static const Status kOk;
    return ok() ? kOk : std::get<Status>(state_);
  }
  const std::string& message() const { return status().message(); }
  T& value() & { return std::get<T>(state_); }
  const T& value() const& { return std::get<T>(state_); }
  T&& value() && { return std::get<T>(std::move(state_)); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

 private:
  std::variant<T, Status> state_;
};

[[noreturn]] inline void CheckFailed(const char* condition, const char* file, int line) {
  std::fprintf(stderr, "%s:%d: FACECAST_CHECK failed: %s\n", file, line, condition);
  std::abort();
}

}  // namespace facecast

// A contract violation: a bug in the caller, never a reaction to input.
#define FACECAST_CHECK(condition) \
  ((condition) ? static_cast<void>(0) : ::facecast::CheckFailed(#condition, __FILE__, __LINE__))

// Returns the Status of an expression from the enclosing function when it is an error.
#define FACECAST_RETURN_IF_ERROR(expr)                   \
  do {                                                   \
    ::facecast::Status facecast_status_ = (expr);        \
    if (!facecast_status_.ok()) return facecast_status_; \
  } while (0)
