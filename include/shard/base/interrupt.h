// Clean interruption of a run by SIGINT (Ctrl-C) or SIGTERM (a batch system's time limit).
// While an InterruptGuard lives, the first such signal only sets a flag; the run loop polls
// it once a step (agreed over the MPI ranks), writes what it has (history.csv, run.json with
// status "interrupted") and exits with 128 + the signal number. The handler resets itself, so
// a second signal ends the process at once, as a user pressing Ctrl-C twice expects.
#pragma once

#include <mpi.h>

namespace shard
{
  class InterruptGuard
  {
  public:
    InterruptGuard();  ///< install the handlers (the previous ones are kept)
    ~InterruptGuard(); ///< restore the previous handlers; a caught signal stays pending
    InterruptGuard(const InterruptGuard &)            = delete;
    InterruptGuard &operator=(const InterruptGuard &) = delete;

    /// The signal caught on any rank (collective when comm has more than one rank), or 0.
    static int pending(MPI_Comm comm);
    /// The signal caught on this rank, or 0 (not collective).
    static int pending_here();
    /// "SIGINT", "SIGTERM" or "signal N".
    static const char *name(int signal);
  };
} // namespace shard
