// User-facing errors. An InputError is bad input (file, key, what was expected): the shard
// command prints it and exits with code 2. A NumericalError is a blow-up detected during a run
// (non-finite state): exit code 3, the output already written is kept intact.
#pragma once

#include <stdexcept>
#include <string>

namespace shard
{
  class InputError : public std::runtime_error
  {
  public:
    /// @param file  the input or mesh file the problem is in (may be empty)
    /// @param key   the parameter key, e.g. "Material 1/density" (may be empty)
    /// @param what  what is wrong and what was expected
    InputError(const std::string &file, const std::string &key, const std::string &what);

    const std::string file;
    const std::string key;
    const std::string reason; ///< `what` as given, without file and key
  };

  class NumericalError : public std::runtime_error
  {
  public:
    using std::runtime_error::runtime_error;
  };

  /// An output file could not be written (disk full, quota, file size limit, read-only or
  /// vanished folder): exit code 4, with the file and the system's reason.
  class OutputError : public std::runtime_error
  {
  public:
    using std::runtime_error::runtime_error;
  };

  /// A run stopped by SIGINT or SIGTERM after writing what it had (exit code 128 + signal).
  class Interrupted : public std::runtime_error
  {
  public:
    Interrupted(const std::string &what, const int signal_)
      : std::runtime_error(what)
      , signal(signal_)
    {}
    const int signal;
  };

  /// Exit codes of the shard command.
  namespace exit_code
  {
    inline constexpr int success         = 0;
    inline constexpr int runtime_failure = 1;
    inline constexpr int bad_input       = 2;
    inline constexpr int blow_up         = 3;
    inline constexpr int output_failure  = 4;
    /// 128 + signal number (130 for SIGINT, 143 for SIGTERM), as a shell reports a killed job.
    inline constexpr int interrupted_base = 128;
  } // namespace exit_code
} // namespace shard
