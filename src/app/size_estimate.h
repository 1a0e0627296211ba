// The size of a run before anything is allocated (internal to src/app): particles, bonds,
// cells, dofs and the memory they take, from the input alone, so that `shard check` can report
// it and `shard run` can refuse (exit 2) a problem the machine cannot hold instead of
// allocating until std::bad_alloc or the OOM killer. The per-item byte counts are measured
// (docs/performance.md, "Memory"); the estimate is an upper-bound style figure, not a promise.
#pragma once

#include <shard/io/input.h>

#include <mpi.h>

#include <iosfwd>

namespace shard::app
{
  struct SizeEstimate
  {
    double particles = 0; ///< all ranks
    double bonds     = 0; ///< counted from both ends
    double cells     = 0; ///< active cells after global refinement (local refinement not counted)
    double dofs      = 0;
    double bytes     = 0; ///< per rank (particles are replicated on every rank today)
    double available = 0; ///< memory this rank may use: physical / ranks on the node, ulimit -v
    bool   complete  = true; ///< false if a part could not be estimated before loading (gmsh bodies)
  };

  /// Estimate from the input (collective: counts the ranks on this node).
  SizeEstimate estimate_size(const io::Input &input, MPI_Comm comm);

  /// Throws InputError (exit 2) if the estimate exceeds the available memory, naming the
  /// estimate and the keys that set it.
  void check_size(const io::Input &input, const SizeEstimate &estimate);

  /// "memory      estimate ... of ... available" line of the start-up report.
  void report_size(std::ostream &log, const SizeEstimate &estimate);
} // namespace shard::app
