// Insertion of particles at run time (issue 14; docs/architecture.md, "Particle fields").
//
// The system is rebuilt around the new particle set rather than patched: every owned particle
// packs its state fields (the registry's `state` role) and the ids of the neighbours of its broken
// bonds into a record; the identities of the old and the new particles are partitioned along the
// Morton curve again (pd::morton_partition, ties by id), so the global order is the one a system
// built whole from the same particles has; the records travel to the new owners; the halo, the
// families, the bond lengths and every derived field are rebuilt (build_layout,
// initialise_particles, the same functions as the set-up), and the records are unpacked. A
// particle whose family changed keeps its state but has its shape tensor rebuilt at the next
// step, from its new family and its restored broken bonds. The ghosts then receive their owners'
// state records (Halo::exchange_records). Migration (repartition: the current positions as the
// key) and rebalancing (rebalance: the last partition's keys, split by cost) use the same path.
#include <shard/pd/halo.h>
#include <shard/pd/partition.h>
#include <shard/pd/system.h>

#include "../contact/contact_list.h"

#include <algorithm>
#include <cstring>
#include <stdexcept>
#include <unordered_map>

namespace shard::pd
{
  namespace
  {
    template <typename T>
    void
    put(std::vector<char> &out, const T &value)
    {
      const auto *b = reinterpret_cast<const char *>(&value);
      out.insert(out.end(), b, b + sizeof(T));
    }
    template <typename T>
    T
    get(const char *&in)
    {
      T value;
      std::memcpy(&value, in, sizeof(T));
      in += sizeof(T);
      return value;
    }
  } // namespace

  std::size_t
  PeridynamicSystem::insert(const Particles &added, const std::vector<std::int64_t> &added_ids,
                            const std::function<void(std::size_t)> &initialise)
  {
    unsigned long moved = 0;
    return rebuild(added, added_ids, initialise, PartitionKey::reference, moved);
  }

  std::size_t
  PeridynamicSystem::adopt(const Particles &owned, const std::vector<std::int64_t> &owned_ids,
                           const std::function<void(std::size_t)> &initialise)
  {
    unsigned long moved = 0;
    return rebuild(owned, owned_ids, initialise, PartitionKey::given, moved);
  }

  std::size_t
  PeridynamicSystem::repartition()
  {
    unsigned long moved = 0;
    rebuild(Particles(), {}, {}, PartitionKey::current, moved,
            cfg.rebalance_imbalance > 0 ? PartitionSplit::cost : PartitionSplit::count);
    ++n_repartitions;
    n_migrated += moved;
    return moved;
  }

  std::int64_t
  PeridynamicSystem::cost(const std::size_t i) const
  {
    std::int64_t intact = 0;
    for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
      intact += fam.bond_state[b] ? 1 : 0;
    const auto broken = static_cast<std::int64_t>(fam.family_size(i)) - intact;
    return particle_cost + intact_bond_cost * intact + broken_bond_cost * broken;
  }

  double
  PeridynamicSystem::imbalance() const
  {
    if (!halo)
      return 1.0;
    long long mine = 0;
    for (std::size_t i = own_lo; i < own_hi; ++i)
      mine += cost(i);
    std::vector<long long> all(halo->n_ranks());
    if (MPI_Allgather(&mine, 1, MPI_LONG_LONG, all.data(), 1, MPI_LONG_LONG, halo->communicator()) != MPI_SUCCESS)
      throw std::runtime_error("peridynamics: MPI_Allgather of the rank costs failed");
    long long most = 0, total = 0;
    for (const long long c : all)
      most = std::max(most, c), total += c;
    return total > 0 ? static_cast<double>(most) * static_cast<double>(all.size()) / static_cast<double>(total) : 1.0;
  }

  std::size_t
  PeridynamicSystem::rebalance()
  {
    unsigned long moved = 0;
    const double  before = imbalance();
    rebuild(Particles(), {}, {}, PartitionKey::stored, moved, PartitionSplit::cost);
    ++balanced.rebalances;
    balanced.moved += moved;
    balanced.before = before;
    balanced.after  = imbalance();
    return moved;
  }

  std::size_t
  PeridynamicSystem::rebuild(const Particles &added, const std::vector<std::int64_t> &added_ids,
                             const std::function<void(std::size_t)> &initialise, const PartitionKey key,
                             unsigned long &moved, const PartitionSplit split)
  {
    if (added_ids.size() != added.size())
      throw std::invalid_argument("peridynamics: insert needs one id per new particle");
    const bool given = key == PartitionKey::given;
    if ((!beta.empty() || !tied.empty()) && !given)
      throw std::logic_error("peridynamics: a coupled system (blending weights, tie) keeps the mesh's partition: "
                             "only adopt rebuilds it");
    const MPI_Comm comm  = halo ? halo->communicator() : MPI_COMM_NULL;
    const int      ranks = halo ? halo->n_ranks() : 1;
    const int      me    = halo ? halo->rank() : 0;
    const bool     keyed = !partition_key[0].empty();

    // The union of the owned and the new particles' identities, with the positions to order by
    // (given: `added` is the new owned set, every record stays on this rank).
    Particles                 all;
    std::vector<std::int64_t> all_ids;
    std::vector<double>       keys;
    for (std::size_t i = own_lo; i < own_hi && !given; ++i)
      {
        all.add(p.position(i), p.volume[i], p.body[i], p.material[i]);
        all_ids.push_back(ids[i]);
        for (int d = 0; d < 3; ++d)
          keys.push_back(key == PartitionKey::reference ? all.position(all.size() - 1)[d] :
                         key == PartitionKey::current   ? all.position(all.size() - 1)[d] + u[d][i] :
                                                          partition_key[d][i]);
      }
    for (std::size_t k = 0; k < added.size() && !given; ++k)
      {
        all.add(added.position(k), added.volume[k], added.body[k], added.material[k]);
        all_ids.push_back(added_ids[k]);
        for (int d = 0; d < 3; ++d)
          keys.push_back(added.position(k)[d]);
      }
    // The weights of a split by cost (a new particle: its particle term, its family is not built).
    const bool                weighted = !given && !partition_weight.empty() && split != PartitionSplit::count;
    std::vector<std::int64_t> weights;
    if (weighted)
      {
        for (std::size_t i = own_lo; i < own_hi; ++i)
          weights.push_back(split == PartitionSplit::stored ? partition_weight[i] : cost(i));
        weights.resize(all.size(), particle_cost);
      }
    unsigned long  n_added = added.size();
    OwnedParticles next;
    if (given)
      {
        // Every owned particle must be in the new set (by id); the others are new.
        std::unordered_map<std::int64_t, std::size_t> old_of;
        old_of.reserve(own_hi - own_lo);
        for (std::size_t i = own_lo; i < own_hi; ++i)
          old_of.emplace(ids[i], i);
        std::size_t kept = 0;
        for (const auto id : added_ids)
          kept += old_of.count(id);
        if (kept != own_hi - own_lo)
          throw std::logic_error("peridynamics: adopt dropped " + std::to_string(own_hi - own_lo - kept) +
                                 " owned particles (a particle set may only grow)");
        n_added         = added.size() - kept;
        next.particles  = added;
        next.ids        = added_ids;
        for (std::size_t k = 0; k < added.size(); ++k)
          for (int d = 0; d < 3; ++d)
            next.keys.push_back(added.position(k)[d]);
        for (std::size_t i = own_lo; i < own_hi; ++i)
          for (int d = 0; d < 3; ++d)
            keys.push_back(d == 0 ? p.x[i] : d == 1 ? p.y[i] : p.z[i]);
      }
    if (halo)
      n_added = halo->sum(n_added);
    if (!given)
      next = morton_partition(comm, all, all_ids, cfg.delta, &keys, weighted ? &weights : nullptr);
    std::vector<std::int64_t>().swap(weights);
    all = Particles();
    std::vector<std::int64_t>().swap(all_ids);

    // Records of the owned particles, to their new owners: id, state fields, family size, the ids
    // of the neighbours of the broken bonds.
    std::vector<std::vector<char>> out(ranks);
    unsigned long                  leaving = 0;
    for (std::size_t i = own_lo; i < own_hi; ++i)
      {
        const int to = given ? me : halo ? next.owner(Eigen::Vector3d(keys[3 * (i - own_lo)], keys[3 * (i - own_lo) + 1],
                                                         keys[3 * (i - own_lo) + 2]),
                                         ids[i]) :
                              0;
        leaving += to != me ? 1 : 0;
        auto &o = out[to];
        put(o, ids[i]);
        fields.pack(FieldRole::state, i, o);
        std::uint32_t broken = 0;
        for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
          broken += fam.bond_state[b] ? 0 : 1;
        put(o, static_cast<std::uint32_t>(fam.family_size(i)));
        put(o, broken);
        for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
          if (!fam.bond_state[b])
            put(o, ids[fam.neighbours[b]]);
      }
    std::vector<char> records;
    if (halo)
      {
        records = send_bytes(comm, out);
        moved   = halo->sum(leaving);
      }
    else
      records.swap(out[0]);
    std::vector<std::vector<char>>().swap(out);
    std::vector<double>().swap(keys);

    // The new layout, every field at its initial value, the derived fields from the set-up.
    p = std::move(next.particles);
    build_layout(comm, std::move(next.ids));
    initialise_particles();
    ++n_layouts;

    // The records onto their particles.
    std::unordered_map<std::int64_t, std::size_t> local_of;
    local_of.reserve(p.size());
    for (std::size_t i = 0; i < p.size(); ++i)
      local_of.emplace(ids[i], i);
    std::vector<std::uint8_t>  restored(p.size(), 0);
    std::vector<std::int64_t>  broken_ids;
    const std::size_t          record = fields.record_bytes(FieldRole::state);
    for (const char *in = records.data(), *end = records.data() + records.size(); in < end;)
      {
        const auto id = get<std::int64_t>(in);
        const auto it = local_of.find(id);
        if (it == local_of.end() || !is_owned(it->second))
          throw std::logic_error("peridynamics: insert sent a particle's record to a rank that does not own it");
        const std::size_t i = it->second;
        in                  = fields.unpack(FieldRole::state, i, in);
        const auto family_size = get<std::uint32_t>(in);
        const auto broken      = get<std::uint32_t>(in);
        broken_ids.resize(broken);
        for (auto &b : broken_ids)
          b = get<std::int64_t>(in);
        std::sort(broken_ids.begin(), broken_ids.end());
        for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
          fam.bond_state[b] = std::binary_search(broken_ids.begin(), broken_ids.end(), ids[fam.neighbours[b]]) ? 0 : 1;
        if (family_size != fam.family_size(i))
          dirty[i] = 1; // K from the new family at the next step
        restored[i] = 1;
      }
    std::vector<char>().swap(records);

    // The positions this partition ordered by (the key of the next one is compared with them).
    if (keyed && key != PartitionKey::stored)
      for (std::size_t i = own_lo; i < own_hi; ++i)
        for (int d = 0; d < 3; ++d)
          partition_key[d][i] = next.keys[3 * (i - own_lo) + d];
    // The weights it split by (1: by count), so that a restart splits the same way.
    if (!partition_weight.empty())
      for (std::size_t i = own_lo; i < own_hi; ++i)
        partition_weight[i] = weighted ? next.weights[i - own_lo] : 1;

    // The new particles' own state, then every ghost from its owner.
    for (std::size_t i = own_lo; i < own_hi; ++i)
      if (!restored[i])
        {
          if (initialise)
            initialise(i);
          if (contact)
            for (int d = 0; d < 3; ++d)
              contact->y_at_build[d][i] = (d == 0 ? p.x[i] : d == 1 ? p.y[i] : p.z[i]) + u[d][i];
        }
    if (halo)
      {
        std::vector<char> all_records(p.size() * record);
        std::vector<char> one;
        for (std::size_t i = own_lo; i < own_hi; ++i)
          {
            one.clear();
            fields.pack(FieldRole::state, i, one);
            std::memcpy(all_records.data() + i * record, one.data(), record);
          }
        halo->exchange_records(all_records.data(), record);
        for (std::size_t i = 0; i < p.size(); ++i)
          if (!is_owned(i))
            fields.unpack(FieldRole::state, i, all_records.data() + i * record);
      }

    // beta came back with the records (a coupled system): the stabilisation it scales.
    if (!beta.empty())
      for (std::size_t i = 0; i < p.size(); ++i)
        scale_stabilisation(i);
    // An adoption is followed by the coupled model's weight correction, which reads K: the shape
    // tensors of the families that changed now, not at the next step.
    if (given)
      for (std::size_t i = own_lo; i < own_hi; ++i)
        if (dirty[i])
          rebuild_shape(i);

    // The contact list of the new set, from the positions of the last build (the new particles':
    // their current ones).
    if (contact)
      {
        auto &c = *contact;
        c.ghost_first.clear(), c.ghost_second.clear(), c.ghost_distance.clear(), c.ghost_stiffness.clear();
        if (halo)
          halo->clear_contact_ghosts();
        if (halo && c.ghosts_active)
          build_contact_ghosts(c.y_at_build[0].data(), c.y_at_build[1].data(), c.y_at_build[2].data());
        build_contact_pairs();
      }
    return n_added;
  }
} // namespace shard::pd
