#include <shard/pd/halo.h>

#include <algorithm>
#include <cmath>
#include <cstring>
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

  namespace
  {
    /// A candidate ghost on the wire.
    struct Candidate
    {
      std::int64_t global;
      double       x, y, z, volume;
      std::int32_t body, material;
    };
  } // namespace

  Halo::Halo(const MPI_Comm comm_, const Particles &owned, const double width)
    : comm(comm_)
  {
    if (!(width > 0))
      throw std::invalid_argument("peridynamics halo: the width must be positive");
    check(MPI_Comm_rank(comm, &my_rank), "MPI_Comm_rank");
    check(MPI_Comm_size(comm, &size), "MPI_Comm_size");

    // Contiguous ranges of the global order, one per rank, of the ranks' owned counts.
    const unsigned long long mine = owned.size();
    std::vector<unsigned long long> counts(size);
    check(MPI_Allgather(&mine, 1, MPI_UNSIGNED_LONG_LONG, counts.data(), 1, MPI_UNSIGNED_LONG_LONG, comm),
          "MPI_Allgather");
    starts.assign(size + 1, 0);
    for (int r = 0; r < size; ++r)
      starts[r + 1] = starts[r] + static_cast<std::int64_t>(counts[r]);
    global_count = static_cast<std::size_t>(starts[size]);
    if (global_count > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()))
      throw std::invalid_argument("peridynamics halo: too many particles for int32 indices");
    const std::int64_t first = starts[my_rank];

    // Every rank's owned bounding box (empty: lo > hi).
    std::vector<double> box(6 * size);
    {
      double b[6] = {std::numeric_limits<double>::max(), std::numeric_limits<double>::max(),
                     std::numeric_limits<double>::max(), -std::numeric_limits<double>::max(),
                     -std::numeric_limits<double>::max(), -std::numeric_limits<double>::max()};
      for (std::size_t i = 0; i < owned.size(); ++i)
        {
          const double q[3] = {owned.x[i], owned.y[i], owned.z[i]};
          for (int d = 0; d < 3; ++d)
            b[d] = std::min(b[d], q[d]), b[3 + d] = std::max(b[3 + d], q[d]);
        }
      check(MPI_Allgather(b, 6, MPI_DOUBLE, box.data(), 6, MPI_DOUBLE, comm), "MPI_Allgather");
    }

    // Candidates: each rank sends the owned particles inside another rank's box grown by
    // `width` to it (neighbour ranks only have any).
    std::vector<std::vector<Candidate>> out(size);
    for (std::size_t i = 0; i < owned.size(); ++i)
      {
        const double q[3] = {owned.x[i], owned.y[i], owned.z[i]};
        for (int r = 0; r < size; ++r)
          {
            if (r == my_rank)
              continue;
            bool near = true;
            for (int d = 0; d < 3; ++d)
              near = near && q[d] >= box[6 * r + d] - width && q[d] <= box[6 * r + 3 + d] + width;
            if (near)
              out[r].push_back({first + static_cast<std::int64_t>(i), q[0], q[1], q[2], owned.volume[i],
                                owned.body[i], owned.material[i]});
          }
      }
    std::vector<Candidate> in;
    {
      std::vector<int> sc(size), sd(size + 1, 0), rc(size), rd(size + 1, 0);
      for (int r = 0; r < size; ++r)
        {
          if (out[r].size() * sizeof(Candidate) > static_cast<std::size_t>(std::numeric_limits<int>::max() / 2))
            throw std::runtime_error("peridynamics halo: more than 1 GB of ghost candidates for one rank");
          sc[r] = static_cast<int>(out[r].size() * sizeof(Candidate));
        }
      check(MPI_Alltoall(sc.data(), 1, MPI_INT, rc.data(), 1, MPI_INT, comm), "MPI_Alltoall");
      for (int r = 0; r < size; ++r)
        sd[r + 1] = sd[r] + sc[r], rd[r + 1] = rd[r] + rc[r];
      std::vector<Candidate> flat(static_cast<std::size_t>(sd[size]) / sizeof(Candidate));
      for (int r = 0; r < size; ++r)
        std::copy(out[r].begin(), out[r].end(), flat.begin() + sd[r] / static_cast<int>(sizeof(Candidate)));
      std::vector<std::vector<Candidate>>().swap(out);
      in.resize(static_cast<std::size_t>(rd[size]) / sizeof(Candidate));
      check(MPI_Alltoallv(flat.data(), sc.data(), sd.data(), MPI_BYTE, in.data(), rc.data(), rd.data(), MPI_BYTE, comm),
            "MPI_Alltoallv");
    }

    // Ghosts: the candidates within `width` of an owned particle (cell list of cell size width
    // over the candidates), in global order.
    std::vector<Candidate> ghosts;
    if (owned.size() > 0 && !in.empty())
      {
        auto cell = [&](const double q) { return static_cast<long long>(std::floor(q / width)); };
        auto key  = [](const long long a, const long long b, const long long c) {
          return (a * 73856093LL) ^ (b * 19349663LL) ^ (c * 83492791LL);
        };
        std::unordered_map<long long, std::vector<std::int32_t>> cells;
        for (std::size_t j = 0; j < in.size(); ++j)
          cells[key(cell(in[j].x), cell(in[j].y), cell(in[j].z))].push_back(static_cast<std::int32_t>(j));
        std::vector<std::uint8_t> keep(in.size(), 0);
        const double              w2 = width * width;
        for (std::size_t i = 0; i < owned.size(); ++i)
          {
            const long long ci = cell(owned.x[i]), cj = cell(owned.y[i]), ck = cell(owned.z[i]);
            for (long long a = -1; a <= 1; ++a)
              for (long long b = -1; b <= 1; ++b)
                for (long long c = -1; c <= 1; ++c)
                  {
                    const auto it = cells.find(key(ci + a, cj + b, ck + c));
                    if (it == cells.end())
                      continue;
                    for (const auto j : it->second)
                      if (!keep[j])
                        {
                          const double dx = in[j].x - owned.x[i], dy = in[j].y - owned.y[i], dz = in[j].z - owned.z[i];
                          if (dx * dx + dy * dy + dz * dz <= w2)
                            keep[j] = 1;
                        }
                  }
          }
        for (std::size_t j = 0; j < in.size(); ++j)
          if (keep[j])
            ghosts.push_back(in[j]);
      }
    std::vector<Candidate>().swap(in);
    std::sort(ghosts.begin(), ghosts.end(), [](const Candidate &a, const Candidate &b) { return a.global < b.global; });

    // The local set: owned and ghosts merged in global order.
    const auto   split = std::lower_bound(ghosts.begin(), ghosts.end(), first,
                                          [](const Candidate &g, const std::int64_t v) { return g.global < v; });
    auto add_ghost = [&](const Candidate &g) {
      global_of_local.push_back(g.global);
      local_set.add(Eigen::Vector3d(g.x, g.y, g.z), g.volume, g.body, g.material);
    };
    global_of_local.reserve(owned.size() + ghosts.size());
    for (auto g = ghosts.begin(); g != split; ++g)
      add_ghost(*g);
    own_lo = global_of_local.size();
    for (std::size_t i = 0; i < owned.size(); ++i)
      {
        global_of_local.push_back(first + static_cast<std::int64_t>(i));
        local_set.add(owned.position(i), owned.volume[i], owned.body[i], owned.material[i]);
      }
    own_hi = global_of_local.size();
    for (auto g = split; g != ghosts.end(); ++g)
      add_ghost(*g);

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
  Halo::take_local_particles()
  {
    return std::move(local_set);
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
  Halo::exchange_records(char *records, const std::size_t bytes) const
  {
    std::vector<int> scount(send_to.size()), sdispl(send_to.size()), rcount(receive_from.size()),
      rdispl(receive_from.size());
    std::size_t total_s = 0, total_r = 0;
    for (std::size_t k = 0; k < send_to.size(); ++k)
      sdispl[k] = static_cast<int>(total_s), scount[k] = static_cast<int>(send_to[k].size() * bytes),
      total_s += scount[k];
    for (std::size_t k = 0; k < receive_from.size(); ++k)
      rdispl[k] = static_cast<int>(total_r), rcount[k] = static_cast<int>(receive_from[k].size() * bytes),
      total_r += rcount[k];
    if (total_s > static_cast<std::size_t>(std::numeric_limits<int>::max()) ||
        total_r > static_cast<std::size_t>(std::numeric_limits<int>::max()))
      throw std::runtime_error("peridynamics halo: more than 2 GB of ghost records at once");
    std::vector<char> sbuf(std::max<std::size_t>(total_s, 1)), rbuf(std::max<std::size_t>(total_r, 1));
    for (std::size_t k = 0; k < send_to.size(); ++k)
      for (std::size_t m = 0; m < send_to[k].size(); ++m)
        std::memcpy(sbuf.data() + sdispl[k] + m * bytes, records + std::size_t(send_to[k][m]) * bytes, bytes);
    check(MPI_Neighbor_alltoallv(sbuf.data(), scount.data(), sdispl.data(), MPI_BYTE, rbuf.data(), rcount.data(),
                                 rdispl.data(), MPI_BYTE, graph),
          "MPI_Neighbor_alltoallv");
    for (std::size_t k = 0; k < receive_from.size(); ++k)
      for (std::size_t m = 0; m < receive_from[k].size(); ++m)
        std::memcpy(records + std::size_t(receive_from[k][m]) * bytes, rbuf.data() + rdispl[k] + m * bytes, bytes);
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
