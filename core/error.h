// Error types used across softcam (STYLE C7).
//
//  - Invariants use SOFTCAM_CHECK (core/check.h): a broken invariant is a bug.
//  - Recoverable failures throw one of the exceptions below, with the file and the cause in the
//    message. The CLI maps them to exit codes (DECISIONS D20): UsageError -> 2, the others -> 1.
#pragma once

#include <stdexcept>
#include <string>

namespace softcam {

/// Base of every error softcam reports to a user.
class Error : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// A file is missing, unreadable or unwritable.
class IoError : public Error {
public:
    using Error::Error;
};

/// An I/O failure that may pass (a server down or overloaded, a network failure): the tile cache
/// retries such a tile later, with backoff, instead of giving it up (issue 8).
class TransientIoError : public IoError {
public:
    using IoError::IoError;
};
/// A file's contents are corrupt, hostile, truncated or unsupported.
class FormatError : public Error {
public:
    using Error::Error;
};

/// A value given by the user (flag, view string, option combination) is invalid.
class UsageError : public Error {
public:
    using Error::Error;
};

}  // namespace softcam
