// MPI domain decomposition of the peridynamic region (issue 4, "Parallel").
//
// Each rank owns one contiguous range of a global particle order (the Morton order of the all-PD
// model, pd/partition.h; the mesh partition's rank order in the coupled model), and no rank holds
// the global set. A rank keeps its owned particles plus ghosts: the particles of other ranks whose
// reference position lies within `width` (delta + contact cut-off) of an owned particle. They are
// found without a global copy: the ranks' owned bounding boxes are gathered, every rank sends
// the owned particles inside another rank's box grown by `width` to it, and the receiver keeps
// those within `width` of one of its own (a cell list). The local arrays hold owned and ghosts
// merged in GLOBAL index order, so that the owned particles are one contiguous local range
// [owned_begin, owned_end) and every family is summed in the same order as on one rank; with
// current ghost values the owned particles then evolve bit for bit as in a one-rank run.
//
// Exchange: the owner of each ghost sends the requested fields (MPI_Neighbor_alltoallv over a
// distributed-graph communicator of the ranks that share ghosts). Reductions: min / logical /
// integer ones by MPI_Allreduce (exact); sums of doubles either by gathering the per-rank partial
// sums and adding them in rank order (identical on every rank, round-off apart from one rank),
// or, where a sum feeds back into the dynamics (the contact force on a free rigid body), by
// continuing one running sum through the ranks in order (bit-identical to one rank, because the
// owned ranges are contiguous in the global order).
#pragma once

#include <shard/pd/fields.h>
#include <shard/pd/particles.h>

#include <mpi.h>

#include <cstdint>
#include <functional>
#include <vector>

namespace shard::pd
{
  class Halo
  {
  public:
    /// Collective over `comm`. `owned`: this rank's particles, the range of the global order
    /// that follows the lower ranks' (global index = the lower ranks' counts + local index);
    /// `width` the halo width [m] in the reference configuration.
    Halo(MPI_Comm comm, const Particles &owned, double width);
    ~Halo();
    Halo(const Halo &) = delete;
    Halo &operator=(const Halo &) = delete;

    /// The owned particles and the ghosts of this rank, in global index order (once: the halo
    /// keeps no copy afterwards).
    Particles take_local_particles();

    MPI_Comm     communicator() const { return comm; }
    int          rank() const { return my_rank; }
    int          n_ranks() const { return size; }
    std::size_t  n_global() const { return global_count; }
    std::size_t  n_local() const { return global_of_local.size(); }
    std::size_t  owned_begin() const { return own_lo; }
    std::size_t  owned_end() const { return own_hi; }
    std::size_t  n_ghosts() const { return n_local() - (own_hi - own_lo); }
    std::int64_t global_index(std::size_t local) const { return global_of_local[local]; }
    /// Global index range [first, last) owned by rank r.
    std::int64_t range_begin(int r) const { return starts[r]; }

    /// One field to exchange: `stride` values per local particle (doubles or bytes).
    using Field = FieldView;
    /// Overwrite the ghost entries of the fields with the owners' values (collective).
    void exchange(const std::vector<Field> &fields) const;
    /// The same for records of `bytes` bytes per local particle (records + i * bytes).
    void exchange_records(char *records, std::size_t bytes) const;
    /// The transpose of exchange: add the ghost entries of `values` (`stride` per local particle)
    /// to their owners' entries, in the order of the neighbour ranks, and zero them (collective).
    void accumulate(double *values, unsigned int stride) const;

    /// Contact ghosts of the current configuration (collective; at every contact-list rebuild
    /// once particles have moved so far that the reference ghosts may miss a contact partner):
    /// the particles owned by other ranks, not already local here, that lie in or next to a cell
    /// (edge `cell`, current positions) holding an owned particle of this rank. `cx, cy, cz` are
    /// the current positions of the local particles. The ghosts are numbered 0..n-1 in global order.
    void build_contact_ghosts(const double *cx, const double *cy, const double *cz, double cell);
    /// Forget the contact ghosts (local; every rank must agree, as for the build).
    void         clear_contact_ghosts();
    std::size_t  n_contact_ghosts() const { return contact_global.size(); }
    std::int64_t contact_ghost_global(std::size_t k) const { return contact_global[k]; }
    /// The owners' values of `fields` (one value per local particle each) at the contact ghosts:
    /// out[k * fields.size() + f] (collective).
    void exchange_contact(const std::vector<const double *> &fields, std::vector<double> &out) const;

    double        min(double x) const;
    bool          any(bool x) const;
    bool          all(bool x) const;
    unsigned long sum(unsigned long x) const;
    /// Sums of doubles: the per-rank partial sums added in rank order (the same on every rank).
    std::vector<double> sum(const std::vector<double> &partial) const;
    /// One running sum through the ranks in order: rank r receives `acc` from rank r - 1,
    /// calls add(acc) to continue it over its owned particles, passes it on; the last rank's
    /// result is broadcast. Bit-identical to the one-rank loop over the global order.
    void ordered_sum(std::vector<double> &acc, const std::function<void(std::vector<double> &)> &add) const;

  private:
    MPI_Comm                  comm = MPI_COMM_NULL;
    MPI_Comm                  graph = MPI_COMM_NULL; ///< neighbour ranks (distributed graph)
    int                       my_rank = 0, size = 1;
    std::size_t               global_count = 0;
    std::vector<std::int64_t> starts;          ///< size + 1 range starts of the global order
    std::vector<std::int64_t> global_of_local; ///< sorted
    Particles                 local_set;       ///< until take_local_particles
    std::size_t               own_lo = 0, own_hi = 0;
    // Per neighbour (the order of the graph's sources / destinations): local indices.
    std::vector<int>                       sources, destinations;
    std::vector<std::vector<std::int32_t>> receive_from, send_to;
    // Contact ghosts: global indices (sorted), and per rank the local indices sent / counts received.
    std::vector<std::int64_t>              contact_global;
    std::vector<std::vector<std::int32_t>> contact_send;
    std::vector<int>                       contact_receive_count;
  };
} // namespace shard::pd
