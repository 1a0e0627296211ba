#include <shard/pd/halo.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <unordered_map>

namespace shard::pd
{
  namespace
  {
    void
    check(const int code, const char *what)
    {
      if (code != MPI_SUCCESS)
        throw std::runtime_error(std::string("peridynamics halo: ") + what + " failed");
    }
  } // namespace

  Halo::Halo(const MPI_Comm comm_, const Particles &global, const double width,
             const std::vector<std::size_t> &partition)
    : comm(comm_)
  {
    if (!(width > 0))
      throw std::invalid_argument("peridynamics halo: the width must be positive");
    check(MPI_Comm_rank(comm, &my_rank), "MPI_Comm_rank");
    check(MPI_Comm_size(comm, &size), "MPI_Comm_size");
    const std::size_t n = global.size();
    global_count        = n;
    if (n > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()))
      throw std::invalid_argument("peridynamics halo: too many particles for int32 indices");

    // Contiguous ranges of the global (Morton) order, balanced by count, or as given.
    starts.resize(size + 1);
    if (partition.empty())
      for (int r = 0; r <= size; ++r)
        starts[r] = static_cast<std::int64_t>(n) * r / size;
    else
      {
        if (partition.size() != static_cast<std::size_t>(size))
          throw std::invalid_argument("peridynamics halo: the partition needs one count per rank");
        starts[0] = 0;
        for (int r = 0; r < size; ++r)
          starts[r + 1] = starts[r] + static_cast<std::int64_t>(partition[r]);
        if (starts[size] != static_cast<std::int64_t>(n))
          throw std::invalid_argument("peridynamics halo: the partition's counts do not add up to the particles");
      }
    const std::int64_t first = starts[my_rank], last = starts[my_rank + 1];

    // Ghosts: non-owned particles within `width` of an owned one (cell list of cell size width
    // over the particles inside the owned bounding box grown by width).
    std::vector<std::uint8_t> keep(n, 0);
    for (std::int64_t i = first; i < last; ++i)
      keep[i] = 1;
    if (last > first)
      {
        double lo[3] = {std::numeric_limits<double>::max(), std::numeric_limits<double>::max(),
                        std::numeric_limits<double>::max()};
        double hi[3] = {-lo[0], -lo[1], -lo[2]};
        for (std::int64_t i = first; i < last; ++i)
          {
            const double q[3] = {global.x[i], global.y[i], global.z[i]};
            for (int d = 0; d < 3; ++d)
              lo[d] = std::min(lo[d], q[d]), hi[d] = std::max(hi[d], q[d]);
          }
        auto cell = [&](const double q) { return static_cast<long long>(std::floor(q / width)); };
        auto key  = [](const long long a, const long long b, const long long c) {
          return (a * 73856093LL) ^ (b * 19349663LL) ^ (c * 83492791LL);
        };
        std::unordered_map<long long, std::vector<std::int32_t>> cells;
        for (std::size_t j = 0; j < n; ++j)
          {
            const double q[3] = {global.x[j], global.y[j], global.z[j]};
            bool         near = true;
            for (int d = 0; d < 3; ++d)
              near = near && q[d] >= lo[d] - width && q[d] <= hi[d] + width;
            if (near && !keep[j])
              cells[key(cell(q[0]), cell(q[1]), cell(q[2]))].push_back(static_cast<std::int32_t>(j));
          }
        const double w2 = width * width;
        for (std::int64_t i = first; i < last; ++i)
          {
            const long long ci = cell(global.x[i]), cj = cell(global.y[i]), ck = cell(global.z[i]);
            for (long long a = -1; a <= 1; ++a)
              for (long long b = -1; b <= 1; ++b)
                for (long long c = -1; c <= 1; ++c)
                  {
                    const auto it = cells.find(key(ci + a, cj + b, ck + c));
                    if (it == cells.end())
                      continue;
                    for (const auto j : it->second)
                      if (keep[j] != 2)
                        {
                          const double dx = global.x[j] - global.x[i], dy = global.y[j] - global.y[i],
                                       dz = global.z[j] - global.z[i];
                          if (dx * dx + dy * dy + dz * dz <= w2)
                            keep[j] = 2;
                        }
                  }
          }
      }
    for (std::size_t j = 0; j < n; ++j)
      if (keep[j])
        global_of_local.push_back(static_cast<std::int64_t>(j));
    own_lo = static_cast<std::size_t>(std::lower_bound(global_of_local.begin(), global_of_local.end(), first) -
                                      global_of_local.begin());
    own_hi = own_lo + static_cast<std::size_t>(last - first);

    // Ghosts grouped by owner; each owner learns which of its particles to send where.
    std::vector<std::vector<std::int64_t>> wanted(size);
    std::vector<std::vector<std::int32_t>> ghosts_of(size);
    for (std::size_t k = 0; k < global_of_local.size(); ++k)
      {
        if (k >= own_lo && k < own_hi)
          continue;
        const auto g     = global_of_local[k];
        const int  owner = static_cast<int>(std::upper_bound(starts.begin(), starts.end(), g) - starts.begin()) - 1;
        wanted[owner].push_back(g);
        ghosts_of[owner].push_back(static_cast<std::int32_t>(k));
      }
    std::vector<int> want_count(size), give_count(size), want_displ(size + 1, 0), give_displ(size + 1, 0);
    for (int r = 0; r < size; ++r)
      want_count[r] = static_cast<int>(wanted[r].size());
    check(MPI_Alltoall(want_count.data(), 1, MPI_INT, give_count.data(), 1, MPI_INT, comm), "MPI_Alltoall");
    for (int r = 0; r < size; ++r)
      want_displ[r + 1] = want_displ[r] + want_count[r], give_displ[r + 1] = give_displ[r] + give_count[r];
    std::vector<std::int64_t> want_flat(want_displ[size]), give_flat(give_displ[size]);
    for (int r = 0; r < size; ++r)
      std::copy(wanted[r].begin(), wanted[r].end(), want_flat.begin() + want_displ[r]);
    check(MPI_Alltoallv(want_flat.data(), want_count.data(), want_displ.data(), MPI_INT64_T, give_flat.data(),
                        give_count.data(), give_displ.data(), MPI_INT64_T, comm),
          "MPI_Alltoallv");
    for (int r = 0; r < size; ++r)
      {
        if (!ghosts_of[r].empty())
          {
            sources.push_back(r);
            receive_from.push_back(ghosts_of[r]);
          }
        if (give_count[r] > 0)
          {
            destinations.push_back(r);
            std::vector<std::int32_t> list;
            for (int k = give_displ[r]; k < give_displ[r + 1]; ++k)
              list.push_back(static_cast<std::int32_t>(own_lo + (give_flat[k] - first)));
            send_to.push_back(std::move(list));
          }
      }
    int dummy = 0;
    check(MPI_Dist_graph_create_adjacent(comm, static_cast<int>(sources.size()),
                                         sources.empty() ? &dummy : sources.data(), MPI_UNWEIGHTED,
                                         static_cast<int>(destinations.size()),
                                         destinations.empty() ? &dummy : destinations.data(), MPI_UNWEIGHTED,
                                         MPI_INFO_NULL, 0, &graph),
          "MPI_Dist_graph_create_adjacent");
  }

  Halo::~Halo()
  {
    int finalized = 0;
    MPI_Finalized(&finalized);
    if (!finalized && graph != MPI_COMM_NULL)
      MPI_Comm_free(&graph);
  }

  Particles
  Halo::local_particles(const Particles &global) const
  {
    Particles p;
    for (const auto g : global_of_local)
      p.add(global.position(g), global.volume[g], global.body[g], global.material[g]);
    return p;
  }

  void
  Halo::exchange(const std::vector<Field> &fields) const
  {
    unsigned int stride = 0;
    for (const auto &f : fields)
      stride += f.stride;
    auto pack = [&](const std::int32_t i, double *out) {
      for (const auto &f : fields)
        for (unsigned int c = 0; c < f.stride; ++c)
          *out++ = f.values ? f.values[std::size_t(i) * f.stride + c] : double(f.bytes[std::size_t(i) * f.stride + c]);
    };
    auto unpack = [&](const std::int32_t i, const double *in) {
      for (const auto &f : fields)
        for (unsigned int c = 0; c < f.stride; ++c)
          {
            if (f.values)
              f.values[std::size_t(i) * f.stride + c] = *in++;
            else
              f.bytes[std::size_t(i) * f.stride + c] = static_cast<std::uint8_t>(*in++);
          }
    };
    std::vector<int> scount(send_to.size()), sdispl(send_to.size()), rcount(receive_from.size()),
      rdispl(receive_from.size());
    int total_s = 0, total_r = 0;
    for (std::size_t k = 0; k < send_to.size(); ++k)
      sdispl[k] = total_s, scount[k] = static_cast<int>(send_to[k].size() * stride), total_s += scount[k];
    for (std::size_t k = 0; k < receive_from.size(); ++k)
      rdispl[k] = total_r, rcount[k] = static_cast<int>(receive_from[k].size() * stride), total_r += rcount[k];
    std::vector<double> sbuf(std::max(total_s, 1)), rbuf(std::max(total_r, 1));
    for (std::size_t k = 0; k < send_to.size(); ++k)
      for (std::size_t m = 0; m < send_to[k].size(); ++m)
        pack(send_to[k][m], sbuf.data() + sdispl[k] + m * stride);
    check(MPI_Neighbor_alltoallv(sbuf.data(), scount.data(), sdispl.data(), MPI_DOUBLE, rbuf.data(), rcount.data(),
                                 rdispl.data(), MPI_DOUBLE, graph),
          "MPI_Neighbor_alltoallv");
    for (std::size_t k = 0; k < receive_from.size(); ++k)
      for (std::size_t m = 0; m < receive_from[k].size(); ++m)
        unpack(receive_from[k][m], rbuf.data() + rdispl[k] + m * stride);
  }

  void
  Halo::accumulate(double *values, const unsigned int stride) const
  {
    // Ghosts travel back along the exchange's routes: to each source rank its ghosts' values,
    // from each destination rank the values at the particles sent to it.
    std::vector<std::vector<double>> out(sources.size()), in(destinations.size());
    std::vector<MPI_Request>         requests;
    requests.reserve(sources.size() + destinations.size());
    constexpr int tag = 4711;
    for (std::size_t k = 0; k < destinations.size(); ++k)
      {
        in[k].resize(send_to[k].size() * stride);
        requests.emplace_back();
        check(MPI_Irecv(in[k].data(), static_cast<int>(in[k].size()), MPI_DOUBLE, destinations[k], tag, comm,
                        &requests.back()),
              "MPI_Irecv");
      }
    for (std::size_t k = 0; k < sources.size(); ++k)
      {
        for (const auto i : receive_from[k])
          for (unsigned int c = 0; c < stride; ++c)
            out[k].push_back(values[std::size_t(i) * stride + c]);
        requests.emplace_back();
        check(MPI_Isend(out[k].data(), static_cast<int>(out[k].size()), MPI_DOUBLE, sources[k], tag, comm,
                        &requests.back()),
              "MPI_Isend");
      }
    check(MPI_Waitall(static_cast<int>(requests.size()), requests.data(), MPI_STATUSES_IGNORE), "MPI_Waitall");
    for (std::size_t k = 0; k < destinations.size(); ++k)
      for (std::size_t m = 0; m < send_to[k].size(); ++m)
        for (unsigned int c = 0; c < stride; ++c)
          values[std::size_t(send_to[k][m]) * stride + c] += in[k][m * stride + c];
    for (std::size_t i = 0; i < global_of_local.size(); ++i)
      if (i < own_lo || i >= own_hi)
        for (unsigned int c = 0; c < stride; ++c)
          values[i * stride + c] = 0;
  }

  void
  Halo::build_contact_ghosts(const double *cx, const double *cy, const double *cz, const double cell)
  {
    if (!(cell > 0))
      throw std::invalid_argument("peridynamics halo: the contact cell size must be positive");
    auto index = [&](const double q) { return static_cast<long long>(std::floor(q / cell)); };
    auto key   = [](const long long a, const long long b, const long long c) {
      return static_cast<std::int64_t>((a * 73856093LL) ^ (b * 19349663LL) ^ (c * 83492791LL));
    };
    // The occupied cells of every rank (hashed keys: a collision only sends a particle too many).
    std::vector<std::int64_t> mine;
    mine.reserve(own_hi - own_lo);
    for (std::size_t i = own_lo; i < own_hi; ++i)
      mine.push_back(key(index(cx[i]), index(cy[i]), index(cz[i])));
    std::sort(mine.begin(), mine.end());
    mine.erase(std::unique(mine.begin(), mine.end()), mine.end());
    const int        m = static_cast<int>(mine.size());
    std::vector<int> counts(size), displs(size + 1, 0);
    check(MPI_Allgather(&m, 1, MPI_INT, counts.data(), 1, MPI_INT, comm), "MPI_Allgather");
    for (int r = 0; r < size; ++r)
      displs[r + 1] = displs[r] + counts[r];
    std::vector<std::int64_t> all(std::max(displs[size], 1));
    check(MPI_Allgatherv(mine.data(), m, MPI_INT64_T, all.data(), counts.data(), displs.data(), MPI_INT64_T, comm),
          "MPI_Allgatherv");

    // Owned particles next to another rank's cells, unless that rank holds them as ghosts already.
    contact_send.assign(size, {});
    std::vector<std::uint8_t> already(own_hi - own_lo);
    for (int r = 0; r < size; ++r)
      {
        if (r == my_rank || counts[r] == 0)
          continue;
        std::fill(already.begin(), already.end(), 0);
        for (std::size_t k = 0; k < destinations.size(); ++k)
          if (destinations[k] == r)
            for (const auto i : send_to[k])
              already[i - own_lo] = 1;
        const auto begin = all.begin() + displs[r], end = all.begin() + displs[r + 1]; // sorted
        for (std::size_t i = own_lo; i < own_hi; ++i)
          {
            if (already[i - own_lo])
              continue;
            const long long a = index(cx[i]), b = index(cy[i]), c = index(cz[i]);
            bool            near = false;
            for (long long da = -1; da <= 1 && !near; ++da)
              for (long long db = -1; db <= 1 && !near; ++db)
                for (long long dc = -1; dc <= 1 && !near; ++dc)
                  near = std::binary_search(begin, end, key(a + da, b + db, c + dc));
            if (near)
              contact_send[r].push_back(static_cast<std::int32_t>(i));
          }
      }
    std::vector<int> scount(size), rcount(size), sdispl(size + 1, 0), rdispl(size + 1, 0);
    for (int r = 0; r < size; ++r)
      scount[r] = static_cast<int>(contact_send[r].size());
    check(MPI_Alltoall(scount.data(), 1, MPI_INT, rcount.data(), 1, MPI_INT, comm), "MPI_Alltoall");
    for (int r = 0; r < size; ++r)
      sdispl[r + 1] = sdispl[r] + scount[r], rdispl[r + 1] = rdispl[r] + rcount[r];
    std::vector<std::int64_t> sbuf(std::max(sdispl[size], 1));
    for (int r = 0; r < size; ++r)
      for (std::size_t k = 0; k < contact_send[r].size(); ++k)
        sbuf[sdispl[r] + k] = global_of_local[contact_send[r][k]];
    contact_global.assign(rdispl[size], 0);
    std::vector<std::int64_t> rbuf(std::max(rdispl[size], 1));
    check(MPI_Alltoallv(sbuf.data(), scount.data(), sdispl.data(), MPI_INT64_T, rbuf.data(), rcount.data(),
                        rdispl.data(), MPI_INT64_T, comm),
          "MPI_Alltoallv");
    // Owned ranges are contiguous in the global order and each list is in local (= global)
    // order, so the concatenation in rank order is sorted.
    std::copy(rbuf.begin(), rbuf.begin() + rdispl[size], contact_global.begin());
    contact_receive_count = rcount;
  }

  void
  Halo::clear_contact_ghosts()
  {
    contact_global.clear();
    contact_send.assign(size, {});
    contact_receive_count.assign(size, 0);
  }

  void
  Halo::exchange_contact(const std::vector<const double *> &fields, std::vector<double> &out) const
  {
    const int        nf = static_cast<int>(fields.size());
    std::vector<int> scount(size, 0), rcount(size, 0), sdispl(size + 1, 0), rdispl(size + 1, 0);
    for (int r = 0; r < size; ++r)
      {
        scount[r] = r < static_cast<int>(contact_send.size()) ? static_cast<int>(contact_send[r].size()) * nf : 0;
        rcount[r] = r < static_cast<int>(contact_receive_count.size()) ? contact_receive_count[r] * nf : 0;
        sdispl[r + 1] = sdispl[r] + scount[r], rdispl[r + 1] = rdispl[r] + rcount[r];
      }
    std::vector<double> sbuf(std::max(sdispl[size], 1));
    for (int r = 0; r < static_cast<int>(contact_send.size()); ++r)
      for (std::size_t k = 0; k < contact_send[r].size(); ++k)
        for (int f = 0; f < nf; ++f)
          sbuf[sdispl[r] + k * nf + f] = fields[f][contact_send[r][k]];
    out.resize(std::max(rdispl[size], 1));
    check(MPI_Alltoallv(sbuf.data(), scount.data(), sdispl.data(), MPI_DOUBLE, out.data(), rcount.data(),
                        rdispl.data(), MPI_DOUBLE, comm),
          "MPI_Alltoallv");
    out.resize(rdispl[size]);
  }

  double
  Halo::min(const double x) const
  {
    double out = x;
    check(MPI_Allreduce(&x, &out, 1, MPI_DOUBLE, MPI_MIN, comm), "MPI_Allreduce");
    return out;
  }

  bool
  Halo::any(const bool x) const
  {
    int in = x ? 1 : 0, out = 0;
    check(MPI_Allreduce(&in, &out, 1, MPI_INT, MPI_LOR, comm), "MPI_Allreduce");
    return out != 0;
  }

  bool
  Halo::all(const bool x) const
  {
    int in = x ? 1 : 0, out = 0;
    check(MPI_Allreduce(&in, &out, 1, MPI_INT, MPI_LAND, comm), "MPI_Allreduce");
    return out != 0;
  }

  unsigned long
  Halo::sum(const unsigned long x) const
  {
    unsigned long out = 0;
    check(MPI_Allreduce(&x, &out, 1, MPI_UNSIGNED_LONG, MPI_SUM, comm), "MPI_Allreduce");
    return out;
  }

  std::vector<double>
  Halo::sum(const std::vector<double> &partial) const
  {
    const int           m = static_cast<int>(partial.size());
    std::vector<double> all(static_cast<std::size_t>(m) * size);
    if (m == 0)
      return {};
    check(MPI_Allgather(partial.data(), m, MPI_DOUBLE, all.data(), m, MPI_DOUBLE, comm), "MPI_Allgather");
    std::vector<double> out(all.begin(), all.begin() + m);
    for (int r = 1; r < size; ++r)
      for (int k = 0; k < m; ++k)
        out[k] += all[static_cast<std::size_t>(r) * m + k];
    return out;
  }

  void
  Halo::ordered_sum(std::vector<double> &acc, const std::function<void(std::vector<double> &)> &add) const
  {
    const int m = static_cast<int>(acc.size());
    if (my_rank > 0)
      check(MPI_Recv(acc.data(), m, MPI_DOUBLE, my_rank - 1, 4141, comm, MPI_STATUS_IGNORE), "MPI_Recv");
    add(acc);
    if (my_rank + 1 < size)
      check(MPI_Send(acc.data(), m, MPI_DOUBLE, my_rank + 1, 4141, comm), "MPI_Send");
    check(MPI_Bcast(acc.data(), m, MPI_DOUBLE, size - 1, comm), "MPI_Bcast");
  }
} // namespace shard::pd
