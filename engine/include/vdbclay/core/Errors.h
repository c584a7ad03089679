// Typed exceptions thrown by the engine. Library code never terminates the process: every
// failure is one of these, and the Python module maps them to ValueError, OSError and MemoryError.
#pragma once

#include <stdexcept>
#include <string>

namespace vdbclay {

/// Base of every error the engine throws.
class Error : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// An argument was out of range, non-finite or of the wrong shape (Python: ValueError).
class InvalidArgument : public Error {
public:
    using Error::Error;
};

/// A file could not be read or written, or its content is not a valid clay (Python: OSError).
class IoError : public Error {
public:
    using Error::Error;
};

/// An operation would allocate more than the configured memory budget (Python: MemoryError).
class BudgetExceeded : public Error {
public:
    using Error::Error;
};

/// A call that the object's present state does not allow, such as sculpting a clay while a
/// scene step deforms it, or stepping a scene from inside its own step (Python: RuntimeError).
class StateError : public Error {
public:
    using Error::Error;
};

} // namespace vdbclay
