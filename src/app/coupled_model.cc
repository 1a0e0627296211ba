// Problem/model = coupled (issue 5): the mesh of the Mesh section is the target and carries the
// elastic far field (a material with an inelastic law gives the elements its reference elastic
// constants: the far field must stay elastic); the Coupling section's core is peridynamic (the
// materials' laws and their Peridynamics keys), blended into the elements over a layer
// (coupling/coupled_system.h). Body sections are peridynamic projectiles (free particles, beta =
// 1, body ids 1, 2, ... in input order; the target is body 0) and Rigid body sections rigid
// ones; contact is the Peridynamics section's. Q1, 2D (plane strain, per unit thickness) or 3D.
// MPI: the particles of a cell belong to the rank that owns the cell (coupling/coupled_system.h);
// the projectiles' particles to the last rank. Output: one VTK multiblock per snapshot with the
// mesh (beta and the cell role as cell data; one piece per rank) and the particles (beta and
// tied as point data; one piece per rank).
#include "pd_setup.h"
#include "run_model.h"

#include <shard/base/errors.h>
#include <shard/base/format.h>
#include <shard/coupling/coupled_system.h>
#include <shard/io/mesh.h>
#include <shard/io/particle_output.h>

#include <deal.II/base/mpi.h>
#include <deal.II/base/utilities.h>
#include <deal.II/grid/grid_tools.h>
#include <deal.II/grid/grid_tools_cache.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace shard::app
{
  namespace
  {
    using Eigen::Vector3d;

    template <int dim>
    Vector3d
    vec(const dealii::Point<dim> &p)
    {
      Vector3d x = Vector3d::Zero();
      for (unsigned int d = 0; d < dim; ++d)
        x[d] = p[d];
      return x;
    }

    template <int dim>
    class CoupledModel : public RunModel
    {
    public:
      CoupledModel(const io::Input &input_, const MPI_Comm comm_, const std::string &restart)
        : input(input_)
        , comm(comm_)
        , tria(comm_)
        , probes(input_)
      {
        const std::string &file = input.file;
        io::create_mesh(input, tria, restart.empty() ? "" : checkpoint_mesh_file(restart));
        const unsigned int ranks = dealii::Utilities::MPI::n_mpi_processes(comm);
        const double delta = input.peridynamics.delta();

        blending.width   = input.coupling.layer_width * delta;
        blending.profile = coupling::profile_from_name(input.coupling.profile);
        if (input.coupling.core.kind == "material")
          blending.cells = core_cells(blending.width + delta);
        else
          {
            blending.core = shape_of(input.coupling.core);
            check_core_in_mesh(blending);
          }

        fill_region();
        // The layer must span at least one element: cells that hold particles are no wider than it.
        std::vector<bool> hosts(tria.n_active_cells(), false);
        std::size_t       in_cells = 0;
        for (const auto c : region.host_cell)
          if (c != coupling::BlendedRegion::no_cell)
            hosts[c] = true, ++in_cells;
        if (dealii::Utilities::MPI::sum(in_cells, comm) == 0)
          throw InputError(file, "Coupling", "no lattice point of the mesh cells lies in the core or its layer");
        double widest = 0;
        for (const auto &cell : tria.active_cell_iterators())
          if (hosts[cell->active_cell_index()])
            widest = std::max(widest, cell->diameter() / std::sqrt(3.0));
        widest = dealii::Utilities::MPI::max(widest, comm);
        if (widest > blending.width * (1 + 1e-9))
          throw InputError(file, "Mesh",
                           "cells of " + number_text(widest) + " m in the blended region are coarser than the layer (" +
                             number_text(blending.width) + " m, 'Coupling/layer width' horizons): refine the mesh there");

        // The partition balances the work, not the cells: a cell with particles costs far more per
        // step than one with elements only. On a fresh run the mesh is partitioned again with cell
        // weights and the region filled again; a restart (deal.II's load partitions by cells) moves
        // to the same partition after its state is read (load_checkpoint).
        if (ranks > 1 && restart.empty() && input.coupling.partition_by_work)
          {
            balance.before = partition_by_work();
            fill_region();
            balance.after = work_spread();
          }

        build_particles();
        collective_check(comm, [this] { check_boundaries_on_elements(); });
        // PD cells get no elements (FE_Nothing): no dofs, mass or stiffness there.
        field = std::make_unique<fem::ElasticFarField<dim>>(
          input, tria, reference_materials(input),
          [this](const unsigned int cell, const dealii::Point<dim> &) { return region.fe_weight(cell); },
          region.fe_cell);
        build_coupling();

        // Free particles start with their material's initial velocity (the nodes, and so the tied
        // particles, have theirs from the far field).
        std::map<int, Expressions> initial;
        for (const auto &m : input.materials)
          initial.emplace(static_cast<int>(m.id),
                          Expressions(m.initial_velocity.empty() ? (dim == 3 ? "0; 0; 0" : "0; 0") : m.initial_velocity, dim, false, file,
                                      "Material " + std::to_string(m.id) + "/initial velocity"));
        std::vector<Expressions> body_velocity;
        for (const auto &b : input.bodies)
          body_velocity.emplace_back(b.initial_velocity, dim, false, file, "Body " + b.name + "/initial velocity");
        const auto &p = pd_system->particles();
        for (std::size_t i = 0; i < p.size(); ++i)
          if (!pd_system->is_tied(i))
            {
              const Vector3d v0 = p.body[i] > 0 ? body_velocity[p.body[i] - 1](p.position(i), 0.0) :
                                                  initial.at(p.material[i])(p.position(i), 0.0);
              for (int d = 0; d < 3; ++d)
                pd_system->v[d][i] = v0[d];
            }
        finish_set_up();
      }

      time::ExplicitSystem &system() override { return *coupled; }

      void
      report(std::ostream &log) const override
      {
        log << "mesh        " << tria.n_global_active_cells() << " cells, " << dim << "D, FE_Q(1), " << field->n_dofs() << " dofs\n"
            << "particles   " << n_particles << " (" << n_tied << " tied to the elements), dx "
            << input.peridynamics.lattice_spacing << " m, horizon " << pd_system->settings().delta << " m, " << bonds
            << " bonds\n"
            << "coupling    " << input.coupling.core.kind << " core, layer " << input.coupling.layer_width
            << " horizons, " << input.coupling.profile << " profile, strong tie";
        if (n_hanging > 0)
          log << ", " << n_hanging << " hanging dofs of tied cells passed to their masters";
        log << "\n";
        if (input.coupling.consistent)
          {
            const auto &c = coupled->correction();
            log << "weights     consistent: " << c.rows << " node rows, max |gamma - beta| " << c.max_change
                << ", least-squares residual " << c.residual << " after " << c.iterations << " iterations\n";
          }
        if (balance.before > 0)
          log << "partition   by work: largest / mean rank work " << balance.before << " by cells, " << balance.after
              << " with cell weights\n";
        report_pre_cracks(log, input, pre_cracked);
        log
            << "mass        " << mass << " kg\n";
      }

      void
      summarise(RunSummary &s) const override
      {
        s.cells     = tria.n_global_active_cells();
        s.dofs      = field->n_dofs();
        s.particles = n_particles;
        s.bonds     = bonds;
        s.mass      = mass;
        s.h_min     = std::min(field->minimum_cell_size(), input.peridynamics.lattice_spacing);
      }

      void
      describe_json(std::ostream &j) const override
      {
        j << "  \"model\": \"coupled\",\n"
          << "  \"cells\": " << tria.n_global_active_cells() << ",\n"
          << "  \"dofs\": " << field->n_dofs() << ",\n"
          << "  \"particles\": " << n_particles << ",\n"
          << "  \"tied_particles\": " << n_tied << ",\n"
          << "  \"layer_width_horizons\": " << input.coupling.layer_width << ",\n"
          << "  \"profile\": \"" << input.coupling.profile << "\",\n"
          << "  \"broken_bonds\": " << history->last().broken_bonds << ",\n"
          << region_json(*history);
        const auto &p = coupled->phase_times();
        j << "  \"phases\": {\"pd_forces\": " << p.pd << ", \"fe_forces\": " << p.fe << ", \"tie\": " << p.tie
          << ", \"consistency_correction\": " << p.correction << "},\n";
      }

      std::vector<std::string> history_columns() const override { return history->columns(); }
      std::vector<double>      history_values() const override { return history->values(); }

      void
      record(const double t) override
      {
        auto values = field->probe_values();
        probes_from_particles(values);
        probes.record(t, values);
      }
      void flush() const override { probes.flush(); }
      std::string side_files() const override { return probes.side_files(); }
      std::vector<std::size_t> table_rows() const override { return {probes.n_rows()}; }
      void restore_tables(const std::vector<std::size_t> &rows) override { probes.restore(rows.at(0)); }

      std::vector<double>
      save_checkpoint(const std::string &folder) override
      {
        pd_system->save_checkpoint(folder);
        return field->save_checkpoint(checkpoint_mesh_file(folder));
      }
      void
      load_checkpoint(const std::string &folder, const std::vector<double> &scalars) override
      {
        pd_system->load_checkpoint(folder);
        restore_roles(folder);
        field->load_checkpoint(scalars);
        if (dealii::Utilities::MPI::n_mpi_processes(comm) > 1 && input.coupling.partition_by_work)
          move_to_work_partition(folder);
      }

      /// The cell roles of the checkpoint (a rebuild may have changed them during the run) and the
      /// saved weights, from the particles just read (before the far field's vectors: they have
      /// the saved dofs).
      void
      restore_roles(const std::string &folder)
      {
        bool changed = false;
        try
          {
            changed = coupled->restore(region);
          }
        catch (const std::invalid_argument &e) // the same on every rank
          {
            throw InputError(folder + "/pd." + std::to_string(dealii::Utilities::MPI::this_mpi_process(comm)), "tied",
                             e.what());
          }
        if (changed)
          {
            field->set_cell_output("fe_cell", role_output());
            probe_particle.clear(); // the tied flags choose the probes' particles
          }
      }

      /// A restart with the partition by work: deal.II's load partitioned the mesh by cells, and
      /// the state read on it. The far field's vectors move with their cells to the partition of
      /// the cell weights, which is the uninterrupted run's (p4est's weighted partition depends on
      /// the weights along the curve only, and they come from the deck's region); the region and
      /// particles are built there as a fresh run builds them and read again from the checkpoint.
      /// So a restart on the same rank count continues bit for bit.
      void
      move_to_work_partition(const std::string &folder)
      {
        field->prepare_repartition();
        coupled.reset(); // it refers to the particles
        history.reset();
        pd_system.reset();
        balance.before = partition_by_work();
        fill_region();
        field->finish_repartition();
        build_particles();
        // The roles came with the far field's cells: the region and tied flags take them before the
        // tie is built.
        std::vector<std::uint8_t> roles = region.fe_cell;
        bool                      differ = false;
        for (const auto &cell : field->get_dof_handler().active_cell_iterators())
          if (cell->is_locally_owned())
            {
              const auto c = cell->active_cell_index();
              roles[c]     = field->is_element_cell(cell) ? 1 : 0;
              differ       = differ || roles[c] != region.fe_cell[c];
            }
        if (dealii::Utilities::MPI::logical_or(differ, comm))
          {
            region.set_roles(roles, *pd_system);
            pd_system->set_tied(region.tied);
          }
        build_coupling();
        finish_set_up();
        pd_system->load_checkpoint(folder);
        restore_roles(folder);
        balance.after = work_spread();
      }

      /// The region of this rank's cells, from the lattice, and on the last rank the projectiles.
      void
      fill_region()
      {
        const auto &in = input.peridynamics;
        region = coupling::fill_blended_region<dim>(tria, blending, in.lattice_spacing, 1.0, 0, in.delta());
        projectile_names = add_projectiles();
      }

      /// The particle system of the region (collective): its checks, the blending and pre-cracks.
      void
      build_particles()
      {
        const std::string &file     = input.file;
        const auto        &in       = input.peridynamics;
        const unsigned int ranks    = dealii::Utilities::MPI::n_mpi_processes(comm);
        double             stiffest = 0;
        const auto         models   = pd_material_models(input, stiffest);
        // This rank's particles are its region (its mesh cells, and on the last rank the
        // projectiles): the global order is the ranks' regions in rank order.
        pd::Settings settings = pd_settings(input);
        // The particle system's checks look at this rank's particles: a failure on one rank is
        // raised on every rank (its halo, the only collective, is built before them), as an
        // InputError of the Peridynamics section.
        auto peridynamics_check = [&](const std::function<void()> &f) {
          collective_check(comm, [&] {
            try
              {
                f();
              }
            catch (const std::invalid_argument &e)
              {
                throw InputError(file, "Peridynamics", e.what());
              }
          });
        };
        peridynamics_check([&] {
          pd_system = std::make_unique<pd::PeridynamicSystem>(region.particles, settings, models,
                                                              rigid_bodies_of(input, stiffest),
                                                              std::vector<pd::ParticleCondition>{},
                                                              ranks > 1 ? comm : MPI_COMM_NULL);
        });
        collective_check(comm, [&] {
          check_bodies_apart(pd_system->particles(), pd_system->owned_begin(), pd_system->owned_end(),
                             projectile_names, input.file, in.lattice_spacing);
        });
        region.localise(*pd_system); // internal invariants only: no input can fail here
        region.assign_roles(*pd_system);
        peridynamics_check([&] { pd_system->set_blending(region.beta, region.tied); });
        pre_cracked = apply_pre_cracks(input, *pd_system, 1); // collective: the same error on every rank
      }

      /// The tie of the particles to the far field and its consistent weights.
      void
      build_coupling()
      {
        try
          {
            coupled = std::make_unique<coupling::CoupledSystem<dim>>(*field, *pd_system, region, tria,
                                                                   input.coupling.consistent);
          }
        catch (const std::invalid_argument &e)
          {
            throw InputError(input.file, "Mesh", e.what());
          }
      }

      /// The cell outputs, totals and history of a built model.
      void
      finish_set_up()
      {
        // beta and the cell role on the mesh (beta at the cell centre).
        std::vector<float> beta(tria.n_active_cells());
        for (const auto &cell : tria.active_cell_iterators())
          beta[cell->active_cell_index()] = static_cast<float>(blending.beta(vec<dim>(cell->center())));
        field->add_cell_output("beta", beta);
        field->add_cell_output("fe_cell", role_output());

        double free_mass = 0;
        for (std::size_t i = pd_system->owned_begin(); i < pd_system->owned_end(); ++i)
          if (!pd_system->is_tied(i))
            free_mass += pd_system->mass(i);
        mass        = field->total_mass() + dealii::Utilities::MPI::sum(free_mass, comm);
        n_particles = pd_system->global_size();
        n_tied      = dealii::Utilities::MPI::sum(coupled->n_tied(), comm);
        n_hanging   = dealii::Utilities::MPI::sum(coupled->n_hanging(), comm);
        history     = std::make_unique<PdHistory>(input, *pd_system);
        bonds       = history->last().bonds;
        probe_particle.clear(); // a new particle system
      }

      /// The estimated work per step of a cell, in the particle system's cost units (half an intact
      /// bond, pd::PeridynamicSystem::cost): its elements, element_cell_cost (the phases of the
      /// mpi.v11 coupled decks' run.json: about 1.2 us per element cell per step, against about
      /// 20 ns per bond), and its particles, each particle_cost plus intact_bond_cost per member of
      /// its full family (the lattice points within a horizon; nothing is broken at set-up). Per
      /// active cell of this rank, from the current region.
      std::vector<unsigned int>
      cell_work() const
      {
        using System              = pd::PeridynamicSystem;
        const double r            = input.peridynamics.delta() / input.peridynamics.lattice_spacing;
        const double family       = dim == 3 ? 4.0 / 3.0 * M_PI * r * r * r : M_PI * r * r;
        const auto   particle     = static_cast<unsigned int>(
          std::lround(static_cast<double>(System::particle_cost) + static_cast<double>(System::intact_bond_cost) * family));
        std::vector<unsigned int> work(tria.n_active_cells(), element_cell_cost);
        for (const auto c : region.host_cell)
          if (c != coupling::BlendedRegion::no_cell)
            work[c] += particle;
        return work;
      }
      static constexpr unsigned int element_cell_cost = 120; ///< about 60 intact bonds

      /// Largest over mean of the ranks' work in `work` (collective).
      double
      work_spread(const std::vector<unsigned int> &work) const
      {
        unsigned long mine = 0;
        for (const auto &cell : tria.active_cell_iterators())
          if (cell->is_locally_owned())
            mine += work[cell->active_cell_index()];
        const unsigned long most = dealii::Utilities::MPI::max(mine, comm), total = dealii::Utilities::MPI::sum(mine, comm);
        return total > 0 ? static_cast<double>(most) * dealii::Utilities::MPI::n_mpi_processes(comm) / total : 1.0;
      }
      double work_spread() const { return work_spread(cell_work()); }

      /// Partition the mesh again with p4est cell weights (Triangulation::signals.weight, then
      /// repartition) from cell_work of the current region (collective; whatever is built on the
      /// mesh must be rebuilt or carried). Returns the work spread before.
      double
      partition_by_work()
      {
        const auto   work   = cell_work();
        const double before = work_spread(work);
        auto         connection = tria.signals.weight.connect(
          [&work](const typename dealii::Triangulation<dim>::cell_iterator &cell,
                  const typename dealii::Triangulation<dim>::CellStatus) -> unsigned int {
            return cell->is_active() ? work[cell->active_cell_index()] : element_cell_cost;
          });
        tria.repartition();
        connection.disconnect();
        return before;
      }

      /// The cell roles as cell data (1 FE cell, 0 PD cell).
      std::vector<float>
      role_output() const
      {
        std::vector<float> role(tria.n_active_cells());
        for (std::size_t c = 0; c < role.size(); ++c)
          role[c] = static_cast<float>(region.fe_weight(static_cast<unsigned int>(c)));
        return role;
      }

      std::string
      write_snapshot(const std::string &folder, const unsigned int counter, const double t) override
      {
        const std::string mesh = field->write_vtu(folder, counter, t);
        const std::size_t lo = pd_system->owned_begin(), n = pd_system->owned_end() - lo;
        io::ParticleField beta{"beta", 1, std::vector<double>(region.beta.begin() + lo, region.beta.begin() + lo + n)};
        io::ParticleField tied{"tied", 1, std::vector<double>(n)};
        for (std::size_t k = 0; k < n; ++k)
          tied.values[k] = pd_system->is_tied(lo + k) ? 1 : 0;
        const auto        pieces = write_particle_pieces(*pd_system, folder, counter, comm, {beta, tied});
        const std::string vtm    = "solution_" + dealii::Utilities::int_to_string(counter, 4) + ".vtm";
        if (dealii::Utilities::MPI::this_mpi_process(comm) == 0)
          io::write_multiblock_index(folder + "/" + vtm, {{"mesh", {mesh}}, {"particles", pieces}});
        return vtm;
      }

    private:
      const io::Input                                 &input;
      MPI_Comm                                         comm;
      dealii::parallel::distributed::Triangulation<dim> tria;
      coupling::Blending                               blending;
      coupling::BlendedRegion                          region;
      std::vector<std::string>                         projectile_names; ///< of the bodies add_projectiles added
      std::unique_ptr<pd::PeridynamicSystem>           pd_system;
      std::unique_ptr<fem::ElasticFarField<dim>>       field;
      std::unique_ptr<coupling::CoupledSystem<dim>>    coupled;
      ProbeTable                                       probes;
      std::unique_ptr<PdHistory>                       history;
      double                                           mass  = 0;
      unsigned long                                    bonds = 0;
      struct
      {
        double before = 0, after = 0; ///< work spread by cells and with cell weights (0: not partitioned by work)
      } balance;
      std::size_t                                      n_particles = 0, n_tied = 0, n_hanging = 0; ///< over the ranks
      unsigned long                                    pre_cracked = 0; ///< bonds cut by the pre-cracks

      /// Each material's elastic constants and density for the elements: an inelastic law (JH-2,
      /// Johnson-Cook) gives its reference moduli, the far field stays elastic.
      static fem::MaterialTable
      reference_materials(const io::Input &in)
      {
        fem::MaterialTable table = fem::elastic_materials(in, dim);
        for (const auto &m : in.materials)
          if (m.model != "elastic")
            {
              const auto   law = make_law(m, in.file);
              const double K = law->reference_bulk_modulus(), G = law->reference_shear_modulus();
              if (!(K > 0 && G > 0))
                throw InputError(in.file, "Material " + std::to_string(m.id) + "/model",
                                 "model = " + m.model + " has no elastic constants for the far field");
              table[m.id] = fem::make_elastic_material(law->density(), K, G, dim, in.plane_stress);
            }
        return table;
      }

      /// A probe in a PD cell (no elements there) reads the free particle nearest to it in the
      /// reference configuration (ties by the smaller id, so every rank count picks the same one):
      /// its u, v and Cauchy stress. Collective; valid on rank 0 as probe_values. The particle is
      /// found once per particle layout (find_probe_particles).
      void
      probes_from_particles(std::vector<fem::ProbeValues> &values) const
      {
        if (probe_particle.size() != values.size() || probe_layout != pd_system->layout_version())
          find_probe_particles(values.size());
        for (unsigned int k = 0; k < values.size(); ++k)
          {
            if (field->probe_in_element(k))
              continue;
            std::array<double, 12> packed{};
            if (const auto mine = probe_particle[k]; mine != no_particle)
              {
                const Eigen::Matrix3d s = pd_system->stress(mine);
                for (int d = 0; d < 3; ++d)
                  packed[d] = pd_system->u[d][mine], packed[3 + d] = pd_system->v[d][mine];
                const double voigt[6] = {s(0, 0), s(1, 1), s(2, 2), s(0, 1), s(1, 2), s(0, 2)};
                for (int c = 0; c < 6; ++c)
                  packed[6 + c] = voigt[c];
              }
            MPI_Allreduce(MPI_IN_PLACE, packed.data(), 12, MPI_DOUBLE, MPI_SUM, comm);
            for (int d = 0; d < 3; ++d)
              values[k].u[d] = packed[d], values[k].v[d] = packed[3 + d];
            for (int c = 0; c < 6; ++c)
              values[k].stress[c] = packed[6 + c];
          }
      }

      /// For each probe in a PD cell, the owned particle it reads on this rank (no_particle on the
      /// other ranks). Collective: every rank searches its owned free particles, and the nearest
      /// over ranks (then the smallest id) wins.
      void
      find_probe_particles(const std::size_t n) const
      {
        const auto &p = pd_system->particles();
        probe_particle.assign(n, no_particle);
        probe_layout = pd_system->layout_version();
        for (unsigned int k = 0; k < n; ++k)
          {
            if (field->probe_in_element(k))
              continue;
            const Vector3d at(input.probes[k].location[0], input.probes[k].location[1],
                              dim == 3 ? input.probes[k].location[2] : 0.0);
            double       best = std::numeric_limits<double>::max();
            std::int64_t id   = std::numeric_limits<std::int64_t>::max();
            std::size_t  mine = 0;
            for (std::size_t i = pd_system->owned_begin(); i < pd_system->owned_end(); ++i)
              {
                if (pd_system->is_tied(i))
                  continue;
                const double       d = (p.position(i) - at).norm();
                const std::int64_t g = pd_system->global_index(i);
                if (d < best || (d == best && g < id))
                  best = d, id = g, mine = i;
              }
            const double nearest = dealii::Utilities::MPI::min(best, comm);
            const auto   chosen  = dealii::Utilities::MPI::min(best == nearest ? id : std::numeric_limits<std::int64_t>::max(), comm);
            if (best == nearest && id == chosen && best < std::numeric_limits<double>::max())
              probe_particle[k] = mine;
          }
      }
      static constexpr std::size_t no_particle = std::numeric_limits<std::size_t>::max();
      /// Per probe, the particle find_probe_particles chose on this rank, and the particle layout it
      /// holds for (a change of cell roles at run time must clear it: the tied flags choose).
      mutable std::vector<std::size_t> probe_particle;
      mutable unsigned long            probe_layout = 0;

      /// The Body sections: free particles of body 1, 2, ... (beta = 1, no host cell), which must not
      /// overlap the target's mesh cells at the start (collective); the last rank takes them. Returns
      /// the body names by body index (target first) for check_bodies_apart.
      std::vector<std::string>
      add_projectiles()
      {
        const auto &in = input.peridynamics;
        std::vector<std::string> names{"target (the mesh)"};
        pd::Particles            bodies;
        for (std::size_t b = 0; b < input.bodies.size(); ++b)
          {
            const auto &body = input.bodies[b];
            std::size_t added = 0;
            try
              {
                added = pd::fill_shape(bodies, shape_of(body.shape), in.lattice_spacing, pd::LatticeAlignment::centred,
                                       static_cast<int>(b + 1), static_cast<int>(body.material_id), dim, 1.0);
              }
            catch (const std::exception &e)
              {
                throw InputError(input.file, "Body " + body.name, e.what());
              }
            if (added == 0)
              throw InputError(input.file, "Body " + body.name + "/shape",
                               "no lattice point of spacing " + number_text(in.lattice_spacing) + " m lies in the shape");
            names.push_back(body.name);
          }
        if (bodies.size() == 0)
          return names;
        collective_check(comm, [&] { check_projectiles_outside(bodies, names); });
        if (dealii::Utilities::MPI::this_mpi_process(comm) + 1 == dealii::Utilities::MPI::n_mpi_processes(comm))
          for (std::size_t i = 0; i < bodies.size(); ++i)
            {
              region.particles.add(bodies.position(i), bodies.volume[i], bodies.body[i], bodies.material[i]);
              region.host_cell.push_back(coupling::BlendedRegion::no_cell);
              region.beta.push_back(1.0);
            }
        return names;
      }

      /// A projectile particle inside one of this rank's mesh cells overlaps the target (also where
      /// it has no particles). The mesh's bounding box first: deal.II's search for a point outside
      /// the mesh is slow (it was 20 s for 785 points above a 21,600-cell plate).
      void
      check_projectiles_outside(const pd::Particles &bodies, const std::vector<std::string> &names) const
      {
        dealii::GridTools::Cache<dim> cache(tria);
        Vector3d                      lo, hi;
        mesh_box(lo, hi);
        for (std::size_t i = 0; i < bodies.size(); ++i)
          {
            const Vector3d x = bodies.position(i);
            if ((x.array() < lo.array()).any() || (x.array() > hi.array()).any())
              continue;
            const auto found =
              dealii::GridTools::find_active_cell_around_point(cache, point(x));
            if (found.first.state() == dealii::IteratorState::valid && !found.first->is_artificial())
              throw InputError(input.file, "Body " + names[bodies.body[i]],
                               "overlaps the target mesh at the start (a particle at " + number_text(x[0]) + ", " +
                                 number_text(x[1]) + ", " + number_text(x[2]) + " lies in a cell)");
          }
      }

      /// The core of Coupling/shape = material: the bounding boxes of the cells of those material ids.
      std::shared_ptr<const coupling::BoxUnion>
      core_cells(const double reach) const
      {
        const auto &ids = input.coupling.material_ids;
        std::vector<double> mine; // the boxes of this rank's cells: lower, upper
        for (const auto &cell : tria.active_cell_iterators())
          if (cell->is_locally_owned() && std::find(ids.begin(), ids.end(), cell->material_id()) != ids.end())
            {
              const auto bb = cell->bounding_box();
              for (unsigned int d = 0; d < 3; ++d)
                mine.push_back(d < dim ? bb.lower_bound(d) : 0.0);
              for (unsigned int d = 0; d < 3; ++d)
                mine.push_back(d < dim ? bb.upper_bound(d) : 0.0);
            }
        std::vector<std::array<Vector3d, 2>> boxes;
        for (const auto &part : dealii::Utilities::MPI::all_gather(comm, mine))
          for (std::size_t q = 0; q + 5 < part.size(); q += 6)
            boxes.push_back({{Vector3d(part[q], part[q + 1], part[q + 2]), Vector3d(part[q + 3], part[q + 4], part[q + 5])}});
        if (boxes.empty())
          throw InputError(input.file, "Coupling/material ids", "no cell of the mesh has one of these material ids");
        return std::make_shared<coupling::BoxUnion>(std::move(boxes), reach);
      }

      /// A loaded boundary must lie on elements: the faces of PD cells carry no element, and their
      /// particles are free, so a condition there would act on inert nodes only.
      void
      check_boundaries_on_elements() const
      {
        for (const auto &cell : tria.active_cell_iterators())
          if (cell->is_locally_owned() && region.fe_weight(cell->active_cell_index()) == 0)
            for (const auto f : cell->face_indices())
              if (cell->face(f)->at_boundary())
                for (const auto &b : input.boundaries)
                  if (b.id == cell->face(f)->boundary_id() && b.type != io::BoundaryType::free)
                    throw InputError(input.file, "Boundary " + std::to_string(b.id),
                                     "its faces touch the peridynamic core (cells without elements, free "
                                     "particles), where the condition would act on nothing; keep the core and its "
                                     "layer away from loaded boundaries");
      }

      static dealii::Point<dim>
      point(const Vector3d &x)
      {
        dealii::Point<dim> p;
        for (unsigned int d = 0; d < dim; ++d)
          p[d] = x[d];
        return p;
      }

      /// The bounding box of the mesh's vertices over all ranks (they differ where refinement moved
      /// vertices onto a curved boundary); the third components 0 in 2D. Collective.
      void
      mesh_box(Vector3d &lo, Vector3d &hi) const
      {
        lo = hi = Vector3d::Zero();
        for (unsigned int d = 0; d < dim; ++d)
          lo[d] = std::numeric_limits<double>::max(), hi[d] = -lo[d];
        for (const auto &v : tria.get_vertices())
          for (unsigned int d = 0; d < dim; ++d)
            lo[d] = std::min(lo[d], v[d]), hi[d] = std::max(hi[d], v[d]);
        for (unsigned int d = 0; d < dim; ++d)
          lo[d] = dealii::Utilities::MPI::min(lo[d], comm), hi[d] = dealii::Utilities::MPI::max(hi[d], comm);
      }

      void
      check_core_in_mesh(const coupling::Blending &b) const
      {
        Vector3d lo, hi, mlo, mhi;
        b.core.bounding_box(lo, hi);
        mesh_box(mlo, mhi);
        const double tol = 1e-9 * (mhi - mlo).norm();
        for (unsigned int d = 0; d < dim; ++d)
          if (hi[d] < mlo[d] - tol || lo[d] > mhi[d] + tol)
            throw InputError(input.file, "Coupling", "the peridynamic core lies outside the mesh");
      }
    };
  } // namespace

  std::unique_ptr<RunModel>
  make_coupled_model(const io::Input &input, const MPI_Comm comm, const std::string &restart)
  {
    if (input.dimension == 2)
      return std::make_unique<CoupledModel<2>>(input, comm, restart);
    return std::make_unique<CoupledModel<3>>(input, comm, restart);
  }
} // namespace shard::app
