// Checkpoint and restart of the peridynamic system (docs/architecture.md, "Checkpoints").
//
// One file per rank, pd.<rank>.bin, written into a folder the caller makes atomic (the run
// driver writes a temporary folder and renames it when every rank is done):
//   header   magic "SHARDPD\0", format version, ranks, rank, global particle count, the layout
//            of the state fields (ParticleFields::layout), the law-state stride
//   scalars  the energies this rank accumulated (dissipated by bonds and thinned families,
//            stabilisation / PMB / contact energy of the last step, support and body-force work,
//            |work|), the replicated values (time of the last force evaluation, the contact
//            list's check and build counters and whether contact ghosts are active, the number of
//            repartitions and of particles they moved, the rebalancing counters: rebalances,
//            particles moved, steps, imbalance before and after the last, the work of
//            the prescribed rigid bodies) and every rigid body's position, velocity, force,
//            penalty energy and work
//   records  per owned particle: its reference position and body (the identity of a particle on
//            any number of ranks: the coupled model's global numbering follows the partition),
//            its state fields, and the reference positions of the neighbours of its broken bonds
//   trailer  a 64-bit FNV-1a hash of everything before it
// Restoring reads every file, each rank keeping the records of the particles it holds (owned and
// ghosts: a ghost gets its owner's values, as after the step's exchanges). On the same rank
// count the partition is the same (a function of the input and the rank count), each rank takes
// its own accumulated energies and the run continues bit-identically; on another, rank 0 takes
// their sum. The contact pair list (and the contact ghosts) are rebuilt from the
// positions of their last build (a state field), so the next steps see the same list.
#include <shard/base/errors.h>
#include <shard/pd/halo.h>
#include <shard/pd/system.h>

#include "../contact/contact_list.h"

#include <algorithm>
#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>
#include <unordered_map>

namespace shard::pd
{
  namespace
  {
    constexpr char          magic[8]       = {'S', 'H', 'A', 'R', 'D', 'P', 'D', '\0'};
    constexpr std::uint32_t format_version = 3; // 2: the repartition counters; 3: rebalancing

    std::uint64_t
    fnv1a(const char *data, const std::size_t n)
    {
      std::uint64_t h = 1469598103934665603ull;
      for (std::size_t k = 0; k < n; ++k)
        {
          h ^= static_cast<unsigned char>(data[k]);
          h *= 1099511628211ull;
        }
      return h;
    }

    struct Writer
    {
      std::vector<char> buffer;
      template <typename T>
      void
      put(const T &value)
      {
        const auto *b = reinterpret_cast<const char *>(&value);
        buffer.insert(buffer.end(), b, b + sizeof(T));
      }
      void
      put(const std::string &s)
      {
        put(static_cast<std::uint64_t>(s.size()));
        buffer.insert(buffer.end(), s.begin(), s.end());
      }
    };

    struct Reader
    {
      std::string       path;
      std::vector<char> buffer;
      std::size_t       at = 0, end = 0;

      [[noreturn]] void
      fail(const std::string &why) const
      {
        throw InputError(path, "", "unreadable checkpoint: " + why);
      }
      void
      need(const std::size_t n) const
      {
        if (n > end - at)
          fail("the file is truncated (" + std::to_string(buffer.size()) + " bytes)");
      }
      template <typename T>
      T
      get()
      {
        need(sizeof(T));
        T value;
        std::memcpy(&value, buffer.data() + at, sizeof(T));
        at += sizeof(T);
        return value;
      }
      std::string
      get_string()
      {
        const auto n = get<std::uint64_t>();
        need(n);
        std::string s(buffer.data() + at, n);
        at += n;
        return s;
      }
      const char *
      take(const std::size_t n)
      {
        need(n);
        const char *p = buffer.data() + at;
        at += n;
        return p;
      }
    };

    std::string
    file_of(const std::string &folder, const int rank)
    {
      return folder + "/pd." + std::to_string(rank) + ".bin";
    }

    /// Read a whole file and check its hash.
    Reader
    open(const std::string &path)
    {
      Reader        r;
      r.path = path;
      std::ifstream in(path, std::ios::binary);
      if (!in)
        throw InputError(path, "", "the checkpoint file is missing or cannot be read");
      r.buffer.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
      if (r.buffer.size() < sizeof magic + sizeof(std::uint64_t))
        r.fail("the file is truncated (" + std::to_string(r.buffer.size()) + " bytes)");
      if (std::memcmp(r.buffer.data(), magic, sizeof magic) != 0)
        r.fail("not a shard peridynamic checkpoint (wrong magic number)");
      r.end = r.buffer.size() - sizeof(std::uint64_t);
      std::uint64_t stored;
      std::memcpy(&stored, r.buffer.data() + r.end, sizeof stored);
      if (stored != fnv1a(r.buffer.data(), r.end))
        r.fail("the content does not match its checksum (truncated or corrupted)");
      r.at = sizeof magic;
      return r;
    }

    /// The accumulated scalars of one rank, in file order.
    constexpr unsigned int n_partials = 9;

    /// A particle's identity in a checkpoint: its reference position (bit for bit: lattice
    /// points are computed the same way on any rank) and body.
    struct Key
    {
      double       x, y, z;
      std::int64_t body; // 64 bits: the key has no padding bytes
      bool         operator==(const Key &o) const { return x == o.x && y == o.y && z == o.z && body == o.body; }
      bool         operator<(const Key &o) const
      {
        return x != o.x ? x < o.x : y != o.y ? y < o.y : z != o.z ? z < o.z : body < o.body;
      }
    };
    struct KeyHash
    {
      std::size_t
      operator()(const Key &k) const
      {
        std::uint64_t h = 1469598103934665603ull, bits;
        for (const double v : {k.x, k.y, k.z})
          {
            std::memcpy(&bits, &v, sizeof bits);
            h = (h ^ bits) * 1099511628211ull;
          }
        return static_cast<std::size_t>(h ^ static_cast<std::uint64_t>(k.body));
      }
    };
  } // namespace

  void
  PeridynamicSystem::save_checkpoint(const std::string &folder) const
  {
    const int rank  = halo ? halo->rank() : 0;
    const int ranks = halo ? halo->n_ranks() : 1;
    Writer    w;
    w.buffer.insert(w.buffer.end(), magic, magic + sizeof magic);
    w.put(format_version);
    w.put(static_cast<std::int32_t>(ranks));
    w.put(static_cast<std::int32_t>(rank));
    w.put(static_cast<std::uint64_t>(global_size()));
    w.put(fields.layout(FieldRole::state));
    w.put(static_cast<std::uint32_t>(state_stride));
    // Per-rank partial sums (n_partials), then replicated values.
    for (const double x : {dissipated_bonds, dissipated_family, strain_energy_stab, strain_energy_hourglass,
                           strain_energy_bonds, support_work, work_magnitude, body_force_work, contact_energy})
      w.put(x);
    w.put(last_time);
    w.put(static_cast<std::uint8_t>(initialised));
    w.put(rigid_work_magnitude);
    w.put(static_cast<std::uint64_t>(contact ? contact->checks : 0));
    w.put(static_cast<std::uint64_t>(contact ? contact->builds : 0));
    w.put(static_cast<std::uint8_t>(contact && contact->ghosts_active));
    w.put(static_cast<std::uint64_t>(n_repartitions));
    w.put(static_cast<std::uint64_t>(n_migrated));
    w.put(static_cast<std::uint64_t>(balanced.rebalances));
    w.put(static_cast<std::uint64_t>(balanced.moved));
    w.put(static_cast<std::uint64_t>(balanced.step));
    w.put(balanced.before);
    w.put(balanced.after);
    w.put(static_cast<std::uint32_t>(rigid.size()));
    for (const auto &r : rigid)
      {
        for (const auto *v : {&r.position, &r.velocity, &r.force})
          for (int d = 0; d < 3; ++d)
            w.put((*v)[d]);
        w.put(r.contact_energy);
        w.put(r.work);
      }
    w.put(static_cast<std::uint64_t>(own_hi - own_lo));
    for (std::size_t i = own_lo; i < own_hi; ++i)
      {
        w.put(Key{p.x[i], p.y[i], p.z[i], p.body[i]});
        fields.pack(FieldRole::state, i, w.buffer);
        std::uint32_t broken = 0;
        for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
          broken += fam.bond_state[b] ? 0 : 1;
        w.put(broken);
        for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
          if (!fam.bond_state[b])
            {
              const auto j = fam.neighbours[b];
              w.put(Key{p.x[j], p.y[j], p.z[j], p.body[j]});
            }
      }
    w.put(fnv1a(w.buffer.data(), w.buffer.size()));

    const std::string path = file_of(folder, rank);
    std::ofstream     out(path, std::ios::binary | std::ios::trunc);
    out.write(w.buffer.data(), static_cast<std::streamsize>(w.buffer.size()));
    out.close();
    bool ok = static_cast<bool>(out);
    if (halo)
      ok = halo->all(ok);
    if (!ok)
      throw OutputError("cannot write the checkpoint file '" + path + "' (disk full or quota?)");
  }

  void
  PeridynamicSystem::load_checkpoint(const std::string &folder)
  {
    const int   rank  = halo ? halo->rank() : 0;
    const int   ranks = halo ? halo->n_ranks() : 1;
    std::string error; // collective decision: every rank throws, or none
    try
      {
        // The rank count of the checkpoint, from the header of rank 0's file.
        int saved_ranks = 0;
        {
          Reader r = open(file_of(folder, 0));
          (void)r.get<std::uint32_t>();
          saved_ranks = r.get<std::int32_t>();
          if (saved_ranks < 1)
            r.fail("its rank count is " + std::to_string(saved_ranks));
        }
        const bool same_partition = saved_ranks == ranks;

        // Identity -> local index.
        const std::size_t                             n = p.size();
        std::unordered_map<Key, std::size_t, KeyHash> local;
        local.reserve(n);
        for (std::size_t i = 0; i < n; ++i)
          if (!local.emplace(Key{p.x[i], p.y[i], p.z[i], p.body[i]}, i).second)
            throw InputError(folder, "", "two particles of one body share a reference position: no checkpoint can "
                                         "tell them apart");
        std::vector<std::uint8_t> loaded(n, 0);
        std::vector<std::pair<Key, std::size_t>> family; // of one particle, sorted by key

        const std::size_t record = fields.record_bytes(FieldRole::state);
        const std::string layout = fields.layout(FieldRole::state);
        double            partial_sum[n_partials] = {};
        // Every file: the ghosts' records are in their owners' files. (Each rank reads the whole
        // checkpoint; with a distributed particle set, owned records and a halo exchange will do.)
        for (int file = 0; file < saved_ranks; ++file)
          {
            const bool mine = same_partition ? file == rank : file == 0; // its scalars are this rank's
            Reader r = open(file_of(folder, file));
            if (const auto version = r.get<std::uint32_t>(); version != format_version)
              r.fail("format version " + std::to_string(version) + ", this shard reads version " +
                     std::to_string(format_version));
            if (r.get<std::int32_t>() != saved_ranks || r.get<std::int32_t>() != file)
              r.fail("its rank count or rank number does not match the other files of the checkpoint");
            if (const auto g = r.get<std::uint64_t>(); g != global_size())
              r.fail("it holds a problem of " + std::to_string(g) + " particles, this input has " +
                     std::to_string(global_size()));
            if (r.get_string() != layout || r.get<std::uint32_t>() != state_stride)
              r.fail("its particle fields differ from this build's (" + layout + ")");
            for (unsigned int k = 0; k < n_partials; ++k)
              {
                const double x = r.get<double>();
                if (mine || !same_partition)
                  partial_sum[k] += x;
              }
            const double        time        = r.get<double>();
            const bool          init        = r.get<std::uint8_t>() != 0;
            const double        rigid_work  = r.get<double>();
            const std::uint64_t checks      = r.get<std::uint64_t>();
            const std::uint64_t builds      = r.get<std::uint64_t>();
            const bool          ghosts      = r.get<std::uint8_t>() != 0;
            const std::uint64_t partitions  = r.get<std::uint64_t>();
            const std::uint64_t migrants    = r.get<std::uint64_t>();
            Balance             saved_balance;
            saved_balance.rebalances = r.get<std::uint64_t>();
            saved_balance.moved      = r.get<std::uint64_t>();
            saved_balance.step       = r.get<std::uint64_t>();
            saved_balance.before     = r.get<double>();
            saved_balance.after      = r.get<double>();
            const auto          n_rigid     = r.get<std::uint32_t>();
            if (n_rigid != rigid.size())
              r.fail("it has " + std::to_string(n_rigid) + " rigid bodies, this input " + std::to_string(rigid.size()));
            for (auto &b : rigid)
              {
                Eigen::Vector3d values[3];
                for (auto &v : values)
                  for (int d = 0; d < 3; ++d)
                    v[d] = r.get<double>();
                const double energy = r.get<double>(), work = r.get<double>();
                if (mine)
                  b.position = values[0], b.velocity = values[1], b.force = values[2], b.contact_energy = energy,
                  b.work = work;
              }
            if (mine)
              {
                last_time            = time;
                initialised          = init;
                rigid_work_magnitude = rigid_work;
                if (contact)
                  contact->checks = checks, contact->builds = builds, contact->ghosts_active = ghosts;
                n_repartitions = partitions;
                n_migrated     = migrants;
                balanced       = saved_balance;
              }
            const auto n_records = r.get<std::uint64_t>();
            for (std::uint64_t k = 0; k < n_records; ++k)
              {
                const auto  key    = r.get<Key>();
                const char *data   = r.take(record);
                const auto  broken = r.get<std::uint32_t>();
                const char *bonds  = r.take(broken * sizeof(Key));
                const auto  it     = local.find(key);
                if (it == local.end())
                  continue;
                const auto i = it->second;
                fields.unpack(FieldRole::state, i, data);
                loaded[i] = 1;
                if (!is_owned(i))
                  continue; // a ghost's bonds are its owner's business
                const auto first = fam.offsets[i], last = fam.offsets[i + 1];
                std::fill(fam.bond_state.begin() + first, fam.bond_state.begin() + last, std::uint8_t{1});
                if (broken == 0)
                  continue;
                family.clear();
                for (auto b = first; b < last; ++b)
                  {
                    const auto j = fam.neighbours[b];
                    family.emplace_back(Key{p.x[j], p.y[j], p.z[j], p.body[j]}, b);
                  }
                std::sort(family.begin(), family.end());
                for (std::uint32_t k = 0; k < broken; ++k)
                  {
                    Key neighbour;
                    std::memcpy(&neighbour, bonds + k * sizeof(Key), sizeof(Key));
                    const auto f = std::lower_bound(family.begin(), family.end(), std::make_pair(neighbour, std::size_t{0}),
                                                    [](const auto &a, const auto &b) { return a.first < b.first; });
                    if (f == family.end() || !(f->first == neighbour))
                      r.fail("a broken bond of the particle at (" + std::to_string(key.x) + ", " + std::to_string(key.y) +
                             ", " + std::to_string(key.z) + ") joins no particle of its family in this input");
                    fam.bond_state[f->second] = 0;
                  }
              }
          }
        for (std::size_t i = 0; i < n; ++i)
          if (!loaded[i])
            throw InputError(folder, "",
                             "the checkpoint has no record of the particle at (" + std::to_string(p.x[i]) + ", " +
                               std::to_string(p.y[i]) + ", " + std::to_string(p.z[i]) +
                               "): it was written for another problem");
        // The accumulated energies: each rank its own on the same partition, else rank 0 all.
        const bool   keep = same_partition || rank == 0;
        const double *s   = partial_sum;
        dissipated_bonds        = keep ? s[0] : 0;
        dissipated_family       = keep ? s[1] : 0;
        strain_energy_stab      = keep ? s[2] : 0;
        strain_energy_hourglass = keep ? s[3] : 0;
        strain_energy_bonds       = keep ? s[4] : 0;
        support_work            = keep ? s[5] : 0;
        work_magnitude          = keep ? s[6] : 0;
        body_force_work         = keep ? s[7] : 0;
        contact_energy          = keep ? s[8] : 0;
      }
    catch (const InputError &e)
      {
        error = e.what();
      }
    const bool failed = halo ? halo->any(!error.empty()) : !error.empty();
    if (failed)
      throw InputError("", "", error.empty() ? "another rank could not read the checkpoint in '" + folder + "'" : error);

    // The partition of the last repartition (migration) or rebalance: the order the run had and
    // its split points (the saved keys and weights), which rebuilds the contact list too.
    if (!partition_key[0].empty())
      {
        unsigned long moved = 0;
        rebuild(Particles(), {}, {}, PartitionKey::stored, moved, PartitionSplit::stored);
        return;
      }
    // The contact list as it was built: from the positions of its last build.
    if (contact && contact->builds > 0)
      {
        auto &c = *contact;
        if (halo && c.ghosts_active)
          build_contact_ghosts(c.y_at_build[0].data(), c.y_at_build[1].data(), c.y_at_build[2].data());
        build_contact_pairs();
      }
  }
} // namespace shard::pd
