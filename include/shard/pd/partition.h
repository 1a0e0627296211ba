// The particle partition of a distributed peridynamic body without a global copy (issue 14).
//
// The global order of the particles is the Morton order of their cells (edge `cell`, from the
// lower corner of all particles), ties broken by a rank-independent generation number (the
// order in which one rank would have generated them: pd::Sieve, or a lattice index). Each rank
// owns one contiguous range of that order, of n r / p .. n (r + 1) / p, as the replicated set did,
// or, given a weight (cost) per particle, the range whose cumulative weight is its share W / p of
// the total W (rebalancing: the same order, other split points).
// The ranks' particles are put in that order by a parallel sample sort: sort locally, choose
// p - 1 splitters from regular samples of every rank, exchange the buckets (MPI_Alltoallv), merge,
// then shift the ends between ranks to the exact ranges. Nothing a rank holds grows with the
// whole set but the samples (at most 64 per rank).
#pragma once

#include <shard/pd/particles.h>

#include <mpi.h>

#include <cstdint>
#include <vector>

namespace shard::pd
{
  struct OwnedParticles
  {
    Particles                 particles;  ///< this rank's range of the global order, in that order
    std::vector<std::int64_t> ids;        ///< their generation numbers
    std::vector<double>       keys;       ///< their key positions (3 each) when keys were given
    std::vector<std::int64_t> weights;    ///< their weights when weights were given
    std::int64_t              cost   = 0; ///< the sum of this rank's weights (its count without weights)
    std::int64_t              first  = 0; ///< global index of particles[0]
    std::int64_t              global = 0; ///< number of particles over all ranks

    /// The rank that owns the particle of key position r (its reference position, or the key
    /// given to morton_partition) and generation number id.
    int owner(const Eigen::Vector3d &r, std::int64_t id) const;

    // The curve and every rank's first key (code, id); ranks without particles have none.
    Eigen::Vector3d              origin = Eigen::Vector3d::Zero();
    double                       cell   = 0;
    std::vector<std::uint64_t>   first_code;
    std::vector<std::int64_t>    first_id;
    std::vector<int>             first_rank;
  };

  /// The largest weight morton_partition takes (the sums stay exact in 64 bits up to 2^43 / p
  /// particles).
  constexpr std::int64_t max_partition_weight = std::int64_t(1) << 20;

  /// Collective over `comm` (or local if it is MPI_COMM_NULL or has one rank): the particles of
  /// every rank's `mine`, with their generation numbers `ids` (distinct over all ranks), sorted
  /// along the Morton curve over cells of edge `cell` (ties by id) and split into contiguous
  /// ranges balanced by count; this rank's range. On one rank: `mine` permuted by morton_order
  /// when the ids increase with the index.
  /// `keys` (optional, 3 per particle: x, y, z): the positions the curve orders by instead of the
  /// reference positions (migration: the current ones); the particles keep their reference data.
  /// `weights` (optional, one per particle, integers in 1..max_partition_weight): the ranges split
  /// the cumulative weight along the same order instead of the count: the particle whose
  /// inclusive prefix weight is W_g goes to the largest r with W r < p W_g (W the total), so
  /// rank r's cost is within one particle's weight of W / p; unit weights give the count ranges.
  /// Integer sums: every rank computes the same split points, whatever the input distribution.
  OwnedParticles morton_partition(MPI_Comm comm, const Particles &mine, const std::vector<std::int64_t> &ids,
                                  double cell, const std::vector<double> *keys = nullptr,
                                  const std::vector<std::int64_t> *weights = nullptr);

  /// Collective: send out[r] (bytes) to rank r; the bytes received, in rank order.
  std::vector<char> send_bytes(MPI_Comm comm, const std::vector<std::vector<char>> &out);
} // namespace shard::pd
