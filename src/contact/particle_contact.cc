// Particle-particle contact of the peridynamic system (a Verlet pair list from a cell search,
// contact ghosts across ranks after large motion). Member functions of PeridynamicSystem, kept
// apart from the bond force passes of src/pd/system.cc.
#include <shard/pd/halo.h>
#include <shard/pd/system.h>

#include "contact_list.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>

namespace shard::pd
{
  using Eigen::Vector3d;
  using contact_detail::HashedCells;
  using contact_detail::repulsion;

  // Short-range repulsion between particles of different bodies and unbonded particles of one
  // body (Silling & Askari 2005; LAMMPS PERI; Peridigm's short-range force contact):
  // |f| = k_c V_i V_j (d - r) / delta for r < d, d = r_c (or min(0.9 |xi|, r_c) when bonded
  // pairs are included, as LAMMPS does), k_c = factor x max(c_i, c_j).
  void
  PeridynamicSystem::contact_forces()
  {
    if (!contact)
      return;
    auto &c = *contact;
    const std::size_t n = p.size();
    // Displacement check and rebuild. The first build is decided by the build count, the same on
    // every rank (a rank may hold no particle at all, so its arrays' sizes say nothing).
    bool rebuild = c.builds == 0 || c.y_at_build[0].size() != n;
    if (!rebuild && (c.checks++ % std::max(1u, cfg.contact.search_interval)) == 0)
      {
        const double limit2 = 0.25 * c.skin * c.skin;
        for (std::size_t i = own_lo; i < own_hi && !rebuild; ++i)
          {
            const double dx = u[0][i] + p.x[i] - c.y_at_build[0][i], dy = u[1][i] + p.y[i] - c.y_at_build[1][i],
                         dz = u[2][i] + p.z[i] - c.y_at_build[2][i];
            rebuild = dx * dx + dy * dy + dz * dz > limit2;
          }
        if (halo)
          rebuild = halo->any(rebuild);
      }
    const double *cx = current[0].data(), *cy = current[1].data(), *cz = current[2].data();
    if (rebuild && halo)
      {
        // The fixed reference halo holds every partner within the cut-off of an owned particle
        // while no particle has moved more than delta / 2 (halo width delta + cut-off). Beyond
        // that, the contact ghosts of the current configuration complete it.
        double umax2 = 0;
        for (std::size_t i = own_lo; i < own_hi; ++i)
          umax2 = std::max(umax2, u[0][i] * u[0][i] + u[1][i] * u[1][i] + u[2][i] * u[2][i]);
        umax2 = -halo->min(-umax2);
        c.ghosts_active = std::sqrt(umax2) > 0.5 * cfg.delta;
        if (c.ghosts_active)
          build_contact_ghosts(cx, cy, cz);
        else
          {
            halo->clear_contact_ghosts();
            c.ghost_first.clear(), c.ghost_second.clear(), c.ghost_distance.clear(), c.ghost_stiffness.clear();
          }
      }
    else if (halo && c.ghosts_active)
      halo->exchange_contact({cx, cy, cz}, c.ghost_current);
    if (rebuild)
      {
        ++c.builds;
        for (int d = 0; d < 3; ++d)
          c.y_at_build[d].resize(n);
        for (std::size_t i = 0; i < n; ++i)
          {
            c.y_at_build[0][i] = p.x[i] + u[0][i];
            c.y_at_build[1][i] = p.y[i] + u[1][i];
            c.y_at_build[2][i] = p.z[i] + u[2][i];
          }
        build_contact_pairs();
      }

    // Per pair and step: one distance test against the pair's contact distance d (from the
    // reference distance when bonded pairs count, fixed at the list build); a bonded pair is
    // skipped while its bond is intact unless bonded pairs count.
    double       energy = 0;
    const bool   bonded = cfg.contact.bonded_pairs;
    const double inv_delta = 1.0 / cfg.delta;
    for (std::size_t k = 0; k < c.first.size(); ++k)
      {
        if (!bonded && c.bond[k] >= 0 && fam.bond_state[c.bond[k]])
          continue;
        const auto   i = c.first[k], j = c.second[k];
        const double d = c.distance[k];
        const double bx = cx[j] - cx[i], by = cy[j] - cy[i], bz = cz[j] - cz[i];
        double       g = 0, e = 0;
        if (!repulsion(bx * bx + by * by + bz * bz, d, c.stiffness[k], inv_delta, g, e))
          continue;
        if (!halo)
          {
            f[0][i] -= g * bx, f[1][i] -= g * by, f[2][i] -= g * bz;
            f[0][j] += g * bx, f[1][j] += g * by, f[2][j] += g * bz;
            energy += e;
            continue;
          }
        // Each rank applies the pair to its owned ends; the owner of the lower index books the
        // energy.
        if (is_owned(i))
          {
            f[0][i] -= g * bx, f[1][i] -= g * by, f[2][i] -= g * bz;
            energy += e;
          }
        if (is_owned(j))
          f[0][j] += g * bx, f[1][j] += g * by, f[2][j] += g * bz;
      }
    // Pairs of an owned particle with a contact ghost (never bonded: farther apart than the
    // reference halo); the end of lower global index books the energy.
    for (std::size_t k = 0; k < c.ghost_first.size(); ++k)
      {
        const auto    i = c.ghost_first[k];
        const double *q = c.ghost_current.data() + 3 * c.ghost_second[k];
        const double  d = c.ghost_distance[k];
        const double  bx = q[0] - cx[i], by = q[1] - cy[i], bz = q[2] - cz[i];
        double        g = 0, e = 0;
        if (!repulsion(bx * bx + by * by + bz * bz, d, c.ghost_stiffness[k], inv_delta, g, e))
          continue;
        f[0][i] -= g * bx, f[1][i] -= g * by, f[2][i] -= g * bz;
        if (global_index(i) < halo->contact_ghost_global(c.ghost_second[k]))
          energy += e;
      }
    contact_energy = energy;
  }

  void
  PeridynamicSystem::build_contact_pairs()
  {
    auto             &c = *contact;
    const std::size_t n = p.size();
    c.first.clear(), c.second.clear(), c.bond.clear(), c.distance.clear(), c.stiffness.clear();
    const double h = c.cutoff;
    HashedCells  cells(h, n);
    for (std::size_t i = 0; i < n; ++i)
      cells.insert(static_cast<std::int32_t>(i), c.y_at_build[0][i], c.y_at_build[1][i], c.y_at_build[2][i]);
    std::vector<std::int32_t> near, candidates;
    for (std::size_t i = 0; i < n; ++i)
      {
        cells.candidates(c.y_at_build[0][i], c.y_at_build[1][i], c.y_at_build[2][i], near);
        candidates.clear();
        for (const auto j : near)
          if (static_cast<std::size_t>(j) > i && (is_owned(i) || is_owned(j)))
            {
              const double dx = c.y_at_build[0][j] - c.y_at_build[0][i], dy = c.y_at_build[1][j] - c.y_at_build[1][i],
                           dz = c.y_at_build[2][j] - c.y_at_build[2][i];
              if (dx * dx + dy * dy + dz * dz <= h * h)
                candidates.push_back(j);
            }
        for (const auto j : candidates)
          {
            // The bond i -> j if they share a family (families are sorted by index); seen
            // from an owned end (a ghost's bond states are not kept on this rank).
            std::int32_t bond = -1;
            if (p.body[i] == p.body[j])
              {
                const std::size_t  from = is_owned(i) ? i : static_cast<std::size_t>(j);
                const std::int32_t to   = is_owned(i) ? j : static_cast<std::int32_t>(i);
                const auto begin = fam.neighbours.begin() + fam.offsets[from];
                const auto end   = fam.neighbours.begin() + fam.offsets[from + 1];
                const auto it    = std::lower_bound(begin, end, to);
                if (it != end && *it == to)
                  bond = static_cast<std::int32_t>(it - fam.neighbours.begin());
              }
            // d = r_c, or min(0.9 |xi|, r_c) for pairs of one body when bonded pairs count
            // (LAMMPS: all pairs, from the creation positions).
            double d = c.radius;
            if (cfg.contact.bonded_pairs && p.body[i] == p.body[j])
              d = std::min(0.9 * (p.position(j) - p.position(i)).norm(), c.radius);
            c.first.push_back(static_cast<std::int32_t>(i));
            c.second.push_back(j);
            c.bond.push_back(bond);
            c.distance.push_back(d);
            c.stiffness.push_back(cfg.contact.stiffness_factor * std::max(bond_scale[i], bond_scale[j]) *
                                  p.volume[i] * p.volume[j]);
          }
      }
  }

  // The contact ghosts and their pairs with the owned particles (collective): static data and
  // current positions from the owners, then a cell search over the ghosts within the cut-off.
  void
  PeridynamicSystem::build_contact_ghosts(const double *cx, const double *cy, const double *cz)
  {
    auto             &c = *contact;
    const std::size_t n = p.size();
    halo->build_contact_ghosts(cx, cy, cz, c.cutoff);
    std::vector<double> body(n);
    for (std::size_t i = 0; i < n; ++i)
      body[i] = p.body[i];
    halo->exchange_contact({p.x.data(), p.y.data(), p.z.data(), p.volume.data(), bond_scale.data(), body.data()},
                           c.ghost_static);
    halo->exchange_contact({cx, cy, cz}, c.ghost_current);
    c.ghost_first.clear(), c.ghost_second.clear(), c.ghost_distance.clear(), c.ghost_stiffness.clear();
    const std::size_t m = halo->n_contact_ghosts();
    if (m == 0)
      return;
    const double h = c.cutoff;
    HashedCells  cells(h, m);
    for (std::size_t k = 0; k < m; ++k)
      cells.insert(static_cast<std::int32_t>(k), c.ghost_current[3 * k], c.ghost_current[3 * k + 1],
                   c.ghost_current[3 * k + 2]);
    std::vector<std::int32_t> near, candidates;
    for (std::size_t i = own_lo; i < own_hi; ++i)
      {
        cells.candidates(cx[i], cy[i], cz[i], near);
        candidates.clear();
        for (const auto k : near)
          {
            const double *q  = c.ghost_current.data() + 3 * k;
            const double  dx = q[0] - cx[i], dy = q[1] - cy[i], dz = q[2] - cz[i];
            if (dx * dx + dy * dy + dz * dz <= h * h)
              candidates.push_back(k);
          }
        for (const auto k : candidates)
          {
            const double *s = c.ghost_static.data() + 6 * k;
            // The same contact distance rule as the local pairs (reference distance for bonded
            // pairs of one body; a contact ghost is beyond the horizon, so never bonded).
            double d = c.radius;
            if (cfg.contact.bonded_pairs && p.body[i] == static_cast<int>(s[5]))
              d = std::min(0.9 * (Vector3d(s[0], s[1], s[2]) - p.position(i)).norm(), c.radius);
            c.ghost_first.push_back(static_cast<std::int32_t>(i));
            c.ghost_second.push_back(k);
            c.ghost_distance.push_back(d);
            c.ghost_stiffness.push_back(cfg.contact.stiffness_factor * std::max(bond_scale[i], s[4]) * p.volume[i] *
                                        s[3]);
          }
      }
  }
} // namespace shard::pd
