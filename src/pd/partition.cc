#include <shard/pd/partition.h>

#include <algorithm>
#include <limits>
#include <stdexcept>
#include <string>

namespace shard::pd
{
  namespace
  {
    /// One particle on the wire (plain bytes: the same layout on every rank of one run).
    struct Record
    {
      std::uint64_t code;
      std::int64_t  id;
      double        x, y, z, volume;
      double        kx, ky, kz; ///< the key position
      std::int64_t  weight;     ///< the cost the ranges balance (1 without weights)
      std::int32_t  body, material;

      bool
      operator<(const Record &o) const
      {
        return code < o.code || (code == o.code && id < o.id);
      }
    };

    void
    check(const int code, const char *what)
    {
      if (code != MPI_SUCCESS)
        throw std::runtime_error(std::string("particle partition: ") + what + " failed");
    }

    /// Send `out[r]` to rank r (all ranks), the received records in rank order.
    std::vector<Record>
    send_records(const MPI_Comm comm, const std::vector<std::vector<Record>> &out)
    {
      const int size = static_cast<int>(out.size());
      std::vector<long long> send_n(size), recv_n(size);
      for (int r = 0; r < size; ++r)
        send_n[r] = static_cast<long long>(out[r].size() * sizeof(Record));
      check(MPI_Alltoall(send_n.data(), 1, MPI_LONG_LONG, recv_n.data(), 1, MPI_LONG_LONG, comm), "MPI_Alltoall");
      std::vector<int> sc(size), sd(size + 1, 0), rc(size), rd(size + 1, 0);
      for (int r = 0; r < size; ++r)
        {
          if (sd[r] + send_n[r] > std::numeric_limits<int>::max() || rd[r] + recv_n[r] > std::numeric_limits<int>::max())
            throw std::runtime_error("particle partition: more than 2 GB to exchange at once");
          sc[r] = static_cast<int>(send_n[r]), rc[r] = static_cast<int>(recv_n[r]);
          sd[r + 1] = sd[r] + sc[r], rd[r + 1] = rd[r] + rc[r];
        }
      std::vector<Record> flat(static_cast<std::size_t>(sd[size]) / sizeof(Record)),
        in(static_cast<std::size_t>(rd[size]) / sizeof(Record));
      for (int r = 0; r < size; ++r)
        std::copy(out[r].begin(), out[r].end(), flat.begin() + sd[r] / static_cast<int>(sizeof(Record)));
      check(MPI_Alltoallv(flat.data(), sc.data(), sd.data(), MPI_BYTE, in.data(), rc.data(), rd.data(), MPI_BYTE, comm),
            "MPI_Alltoallv");
      return in;
    }
  } // namespace

  static int
  range_owner(const long long inclusive, const long long total, const int size)
  {
    // The largest r with total r < size inclusive (inclusive >= 1): r <= (size inclusive - 1) / total.
    return static_cast<int>(std::min<long long>(size - 1, (size * inclusive - 1) / total));
  }

  OwnedParticles
  morton_partition(const MPI_Comm comm, const Particles &mine, const std::vector<std::int64_t> &ids, const double cell,
                   const std::vector<double> *keys, const std::vector<std::int64_t> *weights)
  {
    if (ids.size() != mine.size())
      throw std::invalid_argument("particle partition: one generation number per particle is needed");
    if (keys && keys->size() != 3 * mine.size())
      throw std::invalid_argument("particle partition: three key coordinates per particle are needed");
    if (weights && weights->size() != mine.size())
      throw std::invalid_argument("particle partition: one weight per particle is needed");
    if (weights)
      for (const auto w : *weights)
        if (w < 1 || w > max_partition_weight)
          throw std::invalid_argument("particle partition: a weight is " + std::to_string(w) + ", not in 1.." +
                                      std::to_string(max_partition_weight));
    auto key = [&](const std::size_t i) {
      return keys ? Eigen::Vector3d((*keys)[3 * i], (*keys)[3 * i + 1], (*keys)[3 * i + 2]) : mine.position(i);
    };
    if (!(cell > 0))
      throw std::invalid_argument("particle partition: the cell size must be positive");
    int size = 1, rank = 0;
    if (comm != MPI_COMM_NULL)
      {
        check(MPI_Comm_size(comm, &size), "MPI_Comm_size");
        check(MPI_Comm_rank(comm, &rank), "MPI_Comm_rank");
      }

    // The curve's origin: the lower corner of all particles.
    double lo[3] = {std::numeric_limits<double>::max(), std::numeric_limits<double>::max(),
                    std::numeric_limits<double>::max()};
    for (std::size_t i = 0; i < mine.size(); ++i)
      {
        const Eigen::Vector3d k = key(i);
        lo[0] = std::min(lo[0], k[0]), lo[1] = std::min(lo[1], k[1]), lo[2] = std::min(lo[2], k[2]);
      }
    if (size > 1)
      check(MPI_Allreduce(MPI_IN_PLACE, lo, 3, MPI_DOUBLE, MPI_MIN, comm), "MPI_Allreduce");
    const Eigen::Vector3d origin(lo[0], lo[1], lo[2]);

    std::vector<Record> local(mine.size());
    for (std::size_t i = 0; i < mine.size(); ++i)
      {
        const Eigen::Vector3d k = key(i);
        local[i] = {morton_code(k, origin, cell), ids[i], mine.x[i], mine.y[i], mine.z[i], mine.volume[i], k[0], k[1], k[2],
                    weights ? (*weights)[i] : 1, mine.body[i], mine.material[i]};
      }
    std::sort(local.begin(), local.end());

    if (size > 1)
      {
        // Splitters from up to 64 regular samples per rank.
        const std::size_t   per_rank = std::min<std::size_t>(64, local.size());
        std::vector<Record> samples;
        for (std::size_t k = 0; k < per_rank; ++k)
          samples.push_back(local[(2 * k + 1) * local.size() / (2 * per_rank)]);
        int n_samples = static_cast<int>(samples.size() * sizeof(Record));
        std::vector<int> counts(size), displs(size + 1, 0);
        check(MPI_Allgather(&n_samples, 1, MPI_INT, counts.data(), 1, MPI_INT, comm), "MPI_Allgather");
        for (int r = 0; r < size; ++r)
          displs[r + 1] = displs[r] + counts[r];
        std::vector<Record> all(static_cast<std::size_t>(displs[size]) / sizeof(Record));
        check(MPI_Allgatherv(samples.data(), n_samples, MPI_BYTE, all.data(), counts.data(), displs.data(), MPI_BYTE,
                             comm),
              "MPI_Allgatherv");
        std::sort(all.begin(), all.end());
        std::vector<Record> splitters;
        for (int r = 1; r < size && !all.empty(); ++r)
          splitters.push_back(all[r * all.size() / size]);

        // Buckets: rank r takes the keys in [splitter r-1, splitter r).
        std::vector<std::vector<Record>> out(size);
        for (const auto &rec : local)
          out[std::upper_bound(splitters.begin(), splitters.end(), rec) - splitters.begin()].push_back(rec);
        std::vector<Record>().swap(local);
        local = send_records(comm, out);
        std::sort(local.begin(), local.end());

        // The exact ranges: the records at global positions [start, start + n) move to the ranks
        // whose ranges they fall in (order kept: a rank's part is contiguous). A record of
        // inclusive prefix weight W_g (its own weight and all before it, over all ranks; W the
        // total) goes to the largest r with W r < p W_g: the ranges split the cumulative weight
        // into p equal shares, each rank's cost within one weight of W / p. With unit weights
        // (no weights given) W_g = g + 1 and W = n, and W r < p (g + 1) is floor(n r / p) <= g:
        // the count ranges n r / p .. n (r + 1) / p. Integer sums: exact, so the split is the
        // same on every rank and whatever the records' distribution before the sort.
        long long n = 0, start = 0, total = 0;
        for (const auto &rec : local)
          n += rec.weight;
        check(MPI_Exscan(&n, &start, 1, MPI_LONG_LONG, MPI_SUM, comm), "MPI_Exscan");
        if (rank == 0)
          start = 0;
        check(MPI_Allreduce(&n, &total, 1, MPI_LONG_LONG, MPI_SUM, comm), "MPI_Allreduce");
        if (total > std::numeric_limits<long long>::max() / size)
          throw std::runtime_error("particle partition: the total weight overflows");
        for (auto &o : out)
          std::vector<Record>().swap(o);
        long long inclusive = start;
        for (const auto &rec : local)
          {
            inclusive += rec.weight;
            out[range_owner(inclusive, total, size)].push_back(rec);
          }
        std::vector<Record>().swap(local);
        local = send_records(comm, out);
      }

    OwnedParticles result;
    long long      n = static_cast<long long>(local.size()), first = 0, total = n;
    if (size > 1)
      {
        check(MPI_Exscan(&n, &first, 1, MPI_LONG_LONG, MPI_SUM, comm), "MPI_Exscan");
        if (rank == 0)
          first = 0;
        check(MPI_Allreduce(&n, &total, 1, MPI_LONG_LONG, MPI_SUM, comm), "MPI_Allreduce");
      }
    result.first  = first;
    result.global = total;
    result.origin = origin;
    result.cell   = cell;
    auto &p       = result.particles;
    for (const auto &rec : local)
      {
        p.add(Eigen::Vector3d(rec.x, rec.y, rec.z), rec.volume, rec.body, rec.material);
        result.ids.push_back(rec.id);
        result.cost += rec.weight;
        if (weights)
          result.weights.push_back(rec.weight);
        if (keys)
          result.keys.insert(result.keys.end(), {rec.kx, rec.ky, rec.kz});
      }
    // Every rank's first key, for owner().
    const std::uint64_t code = local.empty() ? 0 : local.front().code;
    const std::int64_t  id   = local.empty() ? 0 : local.front().id;
    const int           has  = local.empty() ? 0 : 1;
    std::vector<std::uint64_t> codes(size, code);
    std::vector<std::int64_t>  idv(size, id);
    std::vector<int>           hasv(size, has);
    if (size > 1)
      {
        check(MPI_Allgather(&code, 1, MPI_UINT64_T, codes.data(), 1, MPI_UINT64_T, comm), "MPI_Allgather");
        check(MPI_Allgather(&id, 1, MPI_INT64_T, idv.data(), 1, MPI_INT64_T, comm), "MPI_Allgather");
        check(MPI_Allgather(&has, 1, MPI_INT, hasv.data(), 1, MPI_INT, comm), "MPI_Allgather");
      }
    for (int r = 0; r < size; ++r)
      if (hasv[r])
        {
          result.first_code.push_back(codes[r]);
          result.first_id.push_back(idv[r]);
          result.first_rank.push_back(r);
        }
    return result;
  }

  int
  OwnedParticles::owner(const Eigen::Vector3d &r, const std::int64_t id) const
  {
    const std::uint64_t code = morton_code(r, origin, cell);
    // The last rank whose first key is not above (code, id).
    int owner = first_rank.empty() ? 0 : first_rank.front();
    for (std::size_t k = 0; k < first_rank.size(); ++k)
      if (first_code[k] < code || (first_code[k] == code && first_id[k] <= id))
        owner = first_rank[k];
      else
        break;
    return owner;
  }

  std::vector<char>
  send_bytes(const MPI_Comm comm, const std::vector<std::vector<char>> &out)
  {
    const int size = static_cast<int>(out.size());
    std::vector<int> sc(size), sd(size + 1, 0), rc(size), rd(size + 1, 0);
    for (int r = 0; r < size; ++r)
      {
        if (out[r].size() > static_cast<std::size_t>(std::numeric_limits<int>::max() / 2))
          throw std::runtime_error("particle partition: more than 1 GB to send to one rank");
        sc[r] = static_cast<int>(out[r].size());
      }
    check(MPI_Alltoall(sc.data(), 1, MPI_INT, rc.data(), 1, MPI_INT, comm), "MPI_Alltoall");
    for (int r = 0; r < size; ++r)
      sd[r + 1] = sd[r] + sc[r], rd[r + 1] = rd[r] + rc[r];
    std::vector<char> flat(std::max(sd[size], 1)), in(std::max(rd[size], 1));
    for (int r = 0; r < size; ++r)
      std::copy(out[r].begin(), out[r].end(), flat.begin() + sd[r]);
    check(MPI_Alltoallv(flat.data(), sc.data(), sd.data(), MPI_BYTE, in.data(), rc.data(), rd.data(), MPI_BYTE, comm),
          "MPI_Alltoallv");
    in.resize(static_cast<std::size_t>(rd[size]));
    return in;
  }
} // namespace shard::pd
