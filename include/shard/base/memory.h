// The memory a rank may use, and what a mesh cell costs: shared by the size estimate of a run
// (src/app/size_estimate.cc) and the mesh's refinement guard (src/io/mesh.cc).
#pragma once

#include <mpi.h>

namespace shard
{
  /// Bytes per active Q1 cell with the assembled operator, from peak resident memory over runs of
  /// growing size on one rank (bench/memory.sh; docs/performance.md "Memory": ~7000-8300 B), rounded
  /// up: an estimate to refuse the impossible, not a bound to the byte.
  constexpr double bytes_per_mesh_cell = 10000;

  /// The memory this rank may use: the node's physical memory over the ranks on the node
  /// (MPI_COMM_TYPE_SHARED), bounded by ulimit -v and -d (collective over `comm`). 0 if unknown.
  double available_bytes_per_rank(MPI_Comm comm);
} // namespace shard
