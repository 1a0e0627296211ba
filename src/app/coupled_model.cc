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
#include <shard/io/output.h>
#include <shard/io/particle_output.h>
#include <shard/pd/force_model.h>
#include <shard/pd/halo.h>
#include <shard/materials/material.h>

#include <deal.II/base/mpi.h>
#include <deal.II/base/utilities.h>
#include <deal.II/grid/grid_tools.h>
#include <deal.II/grid/grid_tools_cache.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <set>
#include <sstream>
#include <unordered_map>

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
        , region_table(input_.output_folder + "/region.csv",
                       {"time", "pd_cells", "particles", "tied_particles", "bonds", "dofs"})
      {
        const std::string &file = input.file;
        io::create_mesh(input, tria, restart.empty() ? "" : checkpoint_mesh_file(restart));
        check_lattice_extent();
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
        if (input.coupling.adaptivity.enabled)
          set_up_growth(restart);

        fill_region();
        // (A restart's mesh is the checkpoint's, refined as the run left it: refining it now would
        // leave the saved vectors without their cells.)
        if (input.coupling.adaptivity.enabled && input.coupling.adaptivity.refinement && restart.empty())
          refine_at_set_up();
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
                             number_text(blending.width) + " m, 'Coupling/layer width' horizons): refine the mesh there" +
                             (input.coupling.adaptivity.enabled && input.coupling.adaptivity.refinement ?
                                " (Coupling/adaptivity refinement refines no cell with a loaded face: keep the core a "
                                "layer width and a horizon from such a coarse cell)" :
                                ""));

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
        if (n_element_cells() == 0)
          {
            if (restart.empty() || !input.coupling.adaptivity.enabled)
              throw InputError(file, "Coupling",
                               "the core and its layer leave no cell to the elements (every cell is peridynamic): use "
                               "Problem/model = pd, or a smaller core");
            // A grown core that covers the mesh: the checkpoint's roles follow (restore_roles); the
            // far field is built with elements everywhere until then.
            region.set_roles(std::vector<std::uint8_t>(tria.n_active_cells(), 1), *pd_system);
            pd_system->set_tied(region.tied);
          }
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
        if (restart.empty())
          add_region_row(0.0);
      }

      time::ExplicitSystem &system() override { return stepper; }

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
        if (input.coupling.adaptivity.enabled)
          {
            const auto &a = input.coupling.adaptivity;
            log << "adaptivity  every " << a.interval << " steps: cells join the core at";
            if (a.tension_fraction > 0)
              log << " " << a.tension_fraction << " T,";
            if (a.strength_fraction > 0)
              log << " " << a.strength_fraction << " of the intact strength,";
            if (a.stress > 0)
              log << " " << a.stress << " Pa,";
            if (a.damage_distance > 0)
              log << " damage within " << a.damage_distance << " horizons of the edge,";
            log << " margin " << (a.margin >= 0 ? number_text(a.margin) + " m" : std::string("auto")) << "\n";
          }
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
          << (input.coupling.adaptivity.enabled ?
                "  \"growth\": {\"events\": " + std::to_string(growth.events) + ", \"converted_cells\": " +
                  std::to_string(growth.converted_cells) + ", \"particles_added\": " +
                  std::to_string(growth.particles_added) + ", \"conversion_energy\": " +
                  number_text(growth.conversion_energy) + ", \"refinements\": " + std::to_string(growth.refinements) +
                  ", \"refined_cells\": " + std::to_string(growth.refined_cells) + ", \"refinement_energy\": " +
                  number_text(growth.refinement_energy) + ", \"rebalances\": " + std::to_string(growth.rebalances) +
                  ", \"rebalance_energy\": " + number_text(growth.rebalance_energy) + "},\n" :
                std::string())
          << region_json(*history);
        const auto &now = coupled->phase_times(), &past = earlier_phases;
        j << "  \"phases\": {\"pd_forces\": " << now.pd + past.pd << ", \"fe_forces\": " << now.fe + past.fe
          << ", \"tie\": " << now.tie + past.tie << ", \"consistency_correction\": " << now.correction + past.correction
          << "},\n";
      }

      /// The particle system's columns; with adaptivity, the growth's: cells converted so far,
      /// particles and bonds now, the energy the conversions changed (E after - E before, summed:
      /// total_energy - conversion_energy is what an elastic run conserves; refinements and
      /// rebalances book theirs there too), the tied particles with a broken bond (the margin must
      /// keep them at 0), the cells refined ahead of the core so far, and the linear momentum of
      /// the whole model (the rebalances depend on the rank count: run.json has them).
      std::vector<std::string>
      history_columns() const override
      {
        auto c = history->columns();
        if (input.coupling.adaptivity.enabled)
          c.insert(c.end(), {"converted_cells", "particles", "bonds", "conversion_energy", "damaged_tied", "refined_cells",
                             "momentum_x", "momentum_y", "momentum_z"});
        return c;
      }
      std::vector<double>
      history_values() const override
      {
        auto v = history->values();
        if (input.coupling.adaptivity.enabled)
          {
            unsigned long damaged = 0;
            for (std::size_t i = pd_system->owned_begin(); i < pd_system->owned_end(); ++i)
              damaged += pd_system->is_tied(i) && pd_system->local_damage(i) > 0 ? 1 : 0;
            v.insert(v.end(), {static_cast<double>(growth.converted_cells), static_cast<double>(n_particles),
                               static_cast<double>(history->last().bonds), growth.conversion_energy,
                               static_cast<double>(dealii::Utilities::MPI::sum(damaged, comm)),
                               static_cast<double>(growth.refined_cells)});
            // The nodes' (their lumped mass carries the tied particles') and the free particles' and
            // rigid bodies': what a conversion or a refinement must not change.
            const auto     nodes = field->momentum();
            const Vector3d P     = pd_system->momentum() + Vector3d(nodes[0], nodes[1], nodes[2]);
            v.insert(v.end(), {P[0], P[1], P[2]});
          }
        return v;
      }

      void
      record(const double t) override
      {
        auto values = field->probe_values();
        probes_from_particles(values);
        probes.record(t, values);
      }
      void
      flush() const override
      {
        probes.flush();
        if (dealii::Utilities::MPI::this_mpi_process(comm) == 0)
          region_table.flush();
      }
      std::string side_files() const override { return probes.side_files() + ", region.csv"; }
      std::vector<std::size_t> table_rows() const override { return {probes.n_rows(), region_table.n_rows()}; }
      void
      restore_tables(const std::vector<std::size_t> &rows) override
      {
        probes.restore(rows.at(0));
        if (dealii::Utilities::MPI::this_mpi_process(comm) == 0)
          region_table.restore(rows.size() > 1 ? rows[1] : 0);
      }

      std::vector<double>
      save_checkpoint(const std::string &folder) override
      {
        pd_system->save_checkpoint(folder);
        if (input.coupling.adaptivity.enabled)
          {
            bool ok = true;
            if (dealii::Utilities::MPI::this_mpi_process(comm) == 0)
              ok = save_growth(folder + "/growth.txt");
            if (dealii::Utilities::MPI::logical_or(!ok, comm)) // the same error on every rank
              throw OutputError("cannot write " + folder + "/growth.txt");
          }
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
        // The uninterrupted run's partition came from the cell work of the region of its first
        // growth.partition_boxes boxes (the deck's region, or the one of its last refinement or
        // rebalance): the whole grown core's weights would give another partition.
        const auto grown = blending.grown;
        if (grown && growth.partition_boxes < growth.boxes.size())
          {
            blending.grown = growth.partition_boxes == 0 ? nullptr :
                                                           std::make_shared<coupling::BoxUnion>(
                                                             std::vector<std::array<Vector3d, 2>>(
                                                               growth.boxes.begin(),
                                                               growth.boxes.begin() + static_cast<long>(growth.partition_boxes)),
                                                             blending.width + input.peridynamics.delta());
            fill_region();
          }
        balance.before = partition_by_work();
        blending.grown = grown;
        fill_region();
        field->finish_repartition();
        build_from_checkpoint(folder);
        balance.after = work_spread();
      }

      /// On a far field moved to another mesh or partition (its vectors carried, the region
      /// filled for it): the particles, tie and totals built as at a restart, and the particle
      /// checkpoint in `folder` read back (collective).
      void
      build_from_checkpoint(const std::string &folder)
      {
        build_particles();
        // The roles came with the far field's cells (a refined cell's children take their
        // parent's): the region and tied flags take them before the tie is built.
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
                                                              ranks > 1 ? comm : MPI_COMM_NULL, region.ids);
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
        field->add_cell_output("beta", beta_output());
        field->add_cell_output("fe_cell", role_output());

        mass        = total_mass();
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

      /// beta at the cell centres as cell data.
      std::vector<float>
      beta_output() const
      {
        std::vector<float> beta(tria.n_active_cells());
        for (const auto &cell : tria.active_cell_iterators())
          if (!cell->is_artificial())
            beta[cell->active_cell_index()] = static_cast<float>(blending.beta(vec<dim>(cell->center())));
        return beta;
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

      // ---- Growth of the core (Coupling/adaptivity; issue 15, docs/theory.md Sec. 16) ----------

      /// The growth's state: replicated on every rank (the boxes are the core's additions, each
      /// lower and upper corner), saved in a checkpoint's growth.txt.
      struct Growth
      {
        std::vector<std::array<Vector3d, 2>> boxes;
        unsigned long steps = 0, events = 0, converted_cells = 0, particles_added = 0;
        unsigned long refinements = 0, refined_cells = 0, rebalances = 0;
        /// The boxes (a prefix of `boxes`) of the region whose cell work made the current partition
        /// (0: the deck's region): a restart partitions by it, as the run did.
        std::size_t   partition_boxes = 0;
        double        conversion_energy = 0; ///< of conversions, refinements and rebalances [J]
        double        refinement_energy = 0, rebalance_energy = 0; ///< their shares (run.json)
        double        wave_speed        = 0; ///< the largest longitudinal speed of the materials [m/s]
        bool          covered           = false; ///< the core reached every cell (warned once)
        double        mesh_extent       = 0;     ///< the diagonal of the mesh's bounding box [m]
        std::map<unsigned int, std::shared_ptr<const materials::Material>> laws; ///< by material id
        std::vector<std::array<Vector3d, 2>> loaded; ///< bounding boxes of the cells with a loaded face (replicated)
        std::vector<std::array<Vector3d, 2>> loaded_coarse; ///< of those wider than the layer
      } growth;

      /// The boxes of every rank's `mine` (per box and axis: lower, upper) on every rank (collective).
      std::vector<std::array<Vector3d, 2>>
      gathered_boxes(const std::vector<double> &mine) const
      {
        std::vector<std::array<Vector3d, 2>> boxes;
        for (const auto &part : dealii::Utilities::MPI::all_gather(comm, mine))
          for (std::size_t q = 0; q + 5 < part.size(); q += 6)
            boxes.push_back({{Vector3d(part[q], part[q + 2], part[q + 4]), Vector3d(part[q + 1], part[q + 3], part[q + 5])}});
        return boxes;
      }

      /// Cut `box` back so that it keeps `gap` from each box of `keep_off` (along the axis and side
      /// that cost the least); false if nothing is left. The core then never comes within the
      /// layer width of a cell with a loaded face: the layer stays in elements before it.
      static bool
      clip_box(std::array<Vector3d, 2> &box, const std::vector<std::array<Vector3d, 2>> &keep_off, const double gap)
      {
        for (const auto &f : keep_off)
          {
            Vector3d separation = Vector3d::Zero();
            for (unsigned int d = 0; d < dim; ++d)
              separation[d] = std::max({0.0, f[0][d] - box[1][d], box[0][d] - f[1][d]});
            if (separation.norm() >= gap)
              continue;
            double best = std::numeric_limits<double>::max();
            int    axis = -1, side = 0;
            for (unsigned int d = 0; d < dim; ++d)
              {
                const double upper = f[0][d] - gap, lower = f[1][d] + gap; // the new hi or lo
                if (upper > box[0][d] && box[1][d] - upper < best)
                  best = box[1][d] - upper, axis = static_cast<int>(d), side = 1;
                if (lower < box[1][d] && lower - box[0][d] < best)
                  best = lower - box[0][d], axis = static_cast<int>(d), side = 0;
              }
            if (axis < 0)
              return false;
            if (side == 1)
              box[1][axis] = std::min(box[1][axis], f[0][axis] - gap);
            else
              box[0][axis] = std::max(box[0][axis], f[1][axis] + gap);
          }
        return true;
      }

      /// The criterion's laws and wave speed; at a restart the grown core of the checkpoint
      /// (before the region is filled: the particles of a restart are those of the grown core).
      void
      set_up_growth(const std::string &restart)
      {
        // Every material of the mesh's cells may receive particles in the layer (beta < 1): its
        // force model must support blending, checked now (a growth on some ranks only could not
        // report it).
        {
          std::vector<unsigned int> ids;
          for (const auto &cell : tria.active_cell_iterators())
            if (cell->is_locally_owned() && std::find(ids.begin(), ids.end(), cell->material_id()) == ids.end())
              ids.push_back(cell->material_id());
          double     stiffest = 0;
          const auto models   = pd_material_models(input, stiffest);
          for (const auto &part : dealii::Utilities::MPI::all_gather(comm, ids))
            for (const auto id : part)
              for (const auto &m : models)
                if (m.id == static_cast<int>(id) && !pd::create_force_model(m.force_model)->supports_blending())
                  throw InputError(input.file, "Material " + std::to_string(id) + "/Peridynamics/model",
                                   "Coupling/adaptivity can put any mesh cell into the layer, and " + m.force_model +
                                     " particles cannot be blended (beta < 1): expected correspondence");
        }
        {
          Vector3d lo, hi;
          mesh_box(lo, hi);
          growth.mesh_extent = (hi - lo).norm();
        }
        for (const auto &m : input.materials)
          {
            growth.laws[m.id] = make_law(m, input.file);
            const double K = growth.laws[m.id]->reference_bulk_modulus(), G = growth.laws[m.id]->reference_shear_modulus();
            const double rho = growth.laws[m.id]->density();
            if (K > 0 && G > 0 && rho > 0)
              growth.wave_speed = std::max(growth.wave_speed, std::sqrt((K + 4.0 * G / 3.0) / rho));
          }
        // Cells with a loaded face are never refined: a coarse one (wider than the layer, the
        // set-up's rule) can hold no particle, so the growth keeps the layer and the skirt (a
        // horizon) from it.
        std::vector<double> fine, coarse;
        for (const auto &cell : tria.active_cell_iterators())
          if (cell->is_locally_owned() && loaded_cell(cell))
            {
              const auto bb   = cell->bounding_box();
              auto      &mine = cell->diameter() / std::sqrt(3.0) > blending.width * (1 + 1e-9) ? coarse : fine;
              for (unsigned int d = 0; d < 3; ++d)
                mine.push_back(d < dim ? bb.lower_bound(d) : 0.0), mine.push_back(d < dim ? bb.upper_bound(d) : 0.0);
            }
        growth.loaded        = gathered_boxes(fine);
        growth.loaded_coarse = gathered_boxes(coarse);
        if (restart.empty())
          return;
        const std::string file = restart + "/growth.txt";
        std::ifstream     in(file);
        std::string       line;
        std::size_t       n = 0;
        auto              number = [&](double &x) {
          std::string word;
          if (!(in >> word))
            return false;
          char *end = nullptr;
          x         = std::strtod(word.c_str(), &end);
          return end != word.c_str() && *end == '\0' && std::isfinite(x);
        };
        double values[6] = {0, 0, 0, 0, 0, 0};
        // Version 1 (before the refinement ahead of the core) has no refinement line.
        const bool first = std::getline(in, line) && (line == "shard growth 1" || line == "shard growth 2");
        bool       ok    = first &&
                  static_cast<bool>(in >> growth.steps >> growth.events >> growth.converted_cells >>
                                    growth.particles_added) &&
                  (line == "shard growth 1" || static_cast<bool>(in >> growth.refinements >> growth.refined_cells >>
                                                                 growth.rebalances >> growth.partition_boxes)) &&
                  number(growth.conversion_energy) &&
                  (line == "shard growth 1" || (number(growth.refinement_energy) && number(growth.rebalance_energy))) &&
                  static_cast<bool>(in >> n) && n < (std::size_t(1) << 32) &&
                  growth.partition_boxes <= n;
        for (std::size_t b = 0; b < n && ok; ++b)
          {
            for (double &x : values)
              ok = ok && number(x);
            growth.boxes.push_back({{Vector3d(values[0], values[1], values[2]), Vector3d(values[3], values[4], values[5])}});
          }
        if (!ok)
          throw InputError(file, "", "unreadable checkpoint: the grown core of Coupling/adaptivity is missing or cut");
        if (!growth.boxes.empty())
          blending.grown = std::make_shared<coupling::BoxUnion>(growth.boxes, blending.width + input.peridynamics.delta());
      }

      /// Rank 0: growth.txt of a checkpoint folder (the driver makes the folder atomic). False if
      /// it could not be written.
      bool
      save_growth(const std::string &file) const
      {
        std::ostringstream out;
        out << "shard growth 2\n"
            << growth.steps << " " << growth.events << " " << growth.converted_cells << " " << growth.particles_added << "\n"
            << growth.refinements << " " << growth.refined_cells << " " << growth.rebalances << " "
            << growth.partition_boxes << "\n"
            << std::hexfloat << growth.conversion_energy << " " << growth.refinement_energy << " "
            << growth.rebalance_energy << "\n"
            << growth.boxes.size() << "\n";
        for (const auto &b : growth.boxes)
          out << b[0][0] << " " << b[0][1] << " " << b[0][2] << " " << b[1][0] << " " << b[1][1] << " " << b[1][2] << "\n";
        std::ofstream f(file);
        f << out.str();
        return static_cast<bool>(f.flush());
      }

      /// The integrator's end of step (CoupledSystem's hook): a growth check every interval.
      void
      after_step(const double t, const double dt)
      {
        if (++growth.steps % input.coupling.adaptivity.interval == 0)
          grow(t, dt);
      }

      /// The growth's stress test of a stress of material `id`: its largest principal stress against
      /// the tension fraction of the law's tensile limit, its von Mises stress against the strength
      /// fraction of the intact yield strength at its pressure, or either against the absolute stress.
      bool
      stressed(const Eigen::Matrix3d &sigma, const unsigned int id) const
      {
        const auto  &a        = input.coupling.adaptivity;
        const double largest  = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(sigma, Eigen::EigenvaluesOnly).eigenvalues().maxCoeff();
        const double mises    = materials::von_mises(sigma);
        const double pressure = -sigma.trace() / 3.0;
        const auto   law      = growth.laws.find(id);
        const double T        = law != growth.laws.end() ? law->second->tensile_limit() : std::numeric_limits<double>::quiet_NaN();
        const double Y = law != growth.laws.end() ? law->second->intact_yield_strength(pressure) : std::numeric_limits<double>::quiet_NaN();
        return (a.stress > 0 && (largest >= a.stress || mises >= a.stress)) ||
               (a.tension_fraction > 0 && std::isfinite(T) && T > 0 && largest >= a.tension_fraction * T) ||
               (a.strength_fraction > 0 && std::isfinite(Y) && Y > 0 && mises >= a.strength_fraction * Y);
      }

      /// The boxes this rank's cells ask the core to grow by (per voxel of flagged cells, below):
      /// an element cell whose centre stress passes the test (stressed),
      /// a cell holding a free particle of the target whose stress passes it (the stress in the
      /// core's PD cells, as it nears the core's edge from inside), and, widened by the damage
      /// distance, a cell holding a damaged particle (a broken bond or law damage). Each box is
      /// widened by the margin; one already inside the core (its corners at distance 0) is left out.
      std::vector<double>
      flagged_boxes(const double margin) const
      {
        const auto               &a = input.coupling.adaptivity;
        constexpr std::uint8_t    by_stress = 1, by_damage = 2;
        std::vector<std::uint8_t> flag(tria.n_active_cells(), 0);
        const auto                stresses = field->cell_centre_stresses();
        for (const auto &cell : tria.active_cell_iterators())
          {
            const auto c = cell->active_cell_index();
            if (!cell->is_locally_owned() || !region.fe_cell[c] || !std::isfinite(stresses[c][0]))
              continue;
            const auto     &v = stresses[c];
            Eigen::Matrix3d sigma;
            sigma << v[0], v[3], v[5], v[3], v[1], v[4], v[5], v[4], v[2];
            if (stressed(sigma, cell->material_id()))
              flag[c] |= by_stress;
          }
        for (std::size_t i = pd_system->owned_begin(); i < pd_system->owned_end(); ++i)
          {
            const auto c = region.host_cell[i];
            if (c == coupling::BlendedRegion::no_cell)
              continue; // a projectile
            if (!(flag[c] & by_stress) && !pd_system->is_tied(i) && !pd_system->is_fragment(i) &&
                stressed(pd_system->stress(i), static_cast<unsigned int>(pd_system->particles().material[i])))
              flag[c] |= by_stress;
            if (a.damage_distance > 0 && !(flag[c] & by_damage))
              {
                const double D = pd_system->material_damage(i);
                if (pd_system->local_damage(i) > 0 || (std::isfinite(D) && D > 0))
                  flag[c] |= by_damage;
              }
          }
        // The flagged cells by voxels of edge g (half the margin, at least a cell): one box per
        // occupied voxel and kind, the voxel widened by the margin (and the damage distance) plus
        // the largest flagged cell's size, so that it holds every flagged cell's widened box. The
        // boxes stay few however fine the mesh (a box per cell made 30,000 boxes on a refined plate,
        // and a fill of the region scanned them all).
        double extent = 0;
        for (const auto &cell : tria.active_cell_iterators())
          if (flag[cell->active_cell_index()])
            {
              const auto bb = cell->bounding_box();
              for (unsigned int d = 0; d < dim; ++d)
                extent = std::max(extent, bb.upper_bound(d) - bb.lower_bound(d));
            }
        const double g = std::max(0.5 * margin, extent);
        std::set<std::array<long long, 4>> voxels; // index, kind
        for (const auto &cell : tria.active_cell_iterators())
          if (const auto f = flag[cell->active_cell_index()])
            {
              std::array<long long, 4> key{{0, 0, 0, f & by_damage ? 1 : 0}};
              for (unsigned int d = 0; d < dim; ++d)
                key[d] = static_cast<long long>(std::floor(cell->center()[d] / g));
              voxels.insert(key);
            }
        std::vector<double> mine;
        const double        reach = a.damage_distance * input.peridynamics.delta();
        for (const auto &key : voxels)
          {
            const double widen = margin + extent + (key[3] ? reach : 0.0);
            std::array<Vector3d, 2> box{{Vector3d::Zero(), Vector3d::Zero()}};
            for (unsigned int d = 0; d < dim; ++d)
              box[0][d] = key[d] * g - widen, box[1][d] = (key[d] + 1) * g + widen;
            if (!clip_box(box, growth.loaded, blending.width * (1 + 1e-9)) ||
                !clip_box(box, growth.loaded_coarse, (blending.width + input.peridynamics.delta()) * (1 + 1e-9)))
              continue;
            bool inside = true;
            for (unsigned int k = 0; k < (1u << dim) && inside; ++k)
              {
                Vector3d x = Vector3d::Zero();
                for (unsigned int d = 0; d < dim; ++d)
                  x[d] = box[(k >> d) & 1][d];
                inside = blending.distance(x) <= 0;
              }
            if (!inside)
              for (int d = 0; d < 3; ++d)
                mine.push_back(box[0][d]), mine.push_back(box[1][d]);
          }
        return mine;
      }

      /// One growth check (collective, at the end of a step): the flagged boxes join the core;
      /// the region is filled again for it (the lattice points the larger core adds get particles
      /// on the same lattice, tied first, with the element field's u, v and its strain as their
      /// law state), beta follows the larger core, the tie and the consistent weights of the
      /// touched cells are rebuilt, then the cells whose particles and families all have beta = 1
      /// lose their elements (CoupledSystem::rebuild). The energy the change makes is booked.
      void
      grow(const double t, const double dt)
      {
        const auto  &a      = input.coupling.adaptivity;
        const double delta  = input.peridynamics.delta();
        // (no farther than the mesh's extent: a box beyond it adds nothing)
        const double margin = std::min(a.margin >= 0 ? a.margin : growth.wave_speed * a.interval * dt + blending.width + delta,
                                       growth.mesh_extent);
        std::vector<std::array<Vector3d, 2>> added;
        std::set<std::array<double, 6>>      seen; // two ranks can flag the same voxel
        for (const auto &box : gathered_boxes(flagged_boxes(margin)))
          if (seen.insert(std::array<double, 6>{{box[0][0], box[0][1], box[0][2], box[1][0], box[1][1], box[1][2]}}).second)
            added.push_back(box);
        if (added.empty())
          return;
        if (a.refinement)
          {
            // The cells the grown core will fill, and those a margin beyond (the next growths'),
            // are refined first, on the current region; the boxes stay valid (they are geometry).
            std::vector<std::array<Vector3d, 2>> zone = added;
            for (auto &box : zone)
              box[0].array() -= margin, box[1].array() += margin;
            if (flag_coarse_cells(zone) > 0)
              rebuild_model(&zone, t, dt);
          }
        const double e_before = coupled->energies().total();
        coupled->sync_tied();
        // The current particles' beta by id (owned), and the current roles.
        std::unordered_map<std::int64_t, double> old_beta;
        for (std::size_t i = pd_system->owned_begin(); i < pd_system->owned_end(); ++i)
          old_beta.emplace(pd_system->particle_id(i), pd_system->energy_weight(i));
        const std::vector<std::uint8_t> roles_before = region.fe_cell;
        growth.boxes.insert(growth.boxes.end(), added.begin(), added.end());
        blending.grown = std::make_shared<coupling::BoxUnion>(growth.boxes, blending.width + delta);
        coupling::BlendedRegion current = std::move(region);
        fill_region();

        // Cells with new particles or a new beta are touched; a PD cell that receives particles
        // gets its elements back first (its new particles are tied, from the field).
        std::vector<std::uint8_t> touched(tria.n_active_cells(), 0), roles = roles_before;
        unsigned long             n_new = 0;
        for (std::size_t k = 0; k < region.ids.size(); ++k)
          {
            const auto c = region.host_cell[k];
            if (c == coupling::BlendedRegion::no_cell)
              continue;
            const auto it = old_beta.find(region.ids[k]);
            if (it == old_beta.end())
              {
                touched[c] = 1, roles[c] = 1, ++n_new;
              }
            else if (it->second != region.beta[k])
              touched[c] = 1;
          }
        const bool any = dealii::Utilities::MPI::logical_or(
          std::any_of(touched.begin(), touched.end(), [](const std::uint8_t x) { return x != 0; }), comm);
        if (!any)
          {
            region = std::move(current); // the boxes changed no particle: the core is larger, the region the same
            return;
          }
        ++growth.events;
        // A new layout only where particles are added (or the order differs: never for the fill).
        bool same = region.ids.size() == pd_system->owned_end() - pd_system->owned_begin();
        for (std::size_t k = 0; k < region.ids.size() && same; ++k)
          same = region.ids[k] == pd_system->particle_id(pd_system->owned_begin() + k);
        if (dealii::Utilities::MPI::logical_or(!same, comm))
          pd_system->adopt(region.particles, region.ids);
        region.localise(*pd_system);
        {
          // The weights of a tied particle depend on its neighbours' beta and family too: the
          // element cells of the particles bonded to a new or changed one are touched as well (a
          // PD cell has no weights; marking one put the nodes of its faces into the solve, whose
          // least squares then diverged on the plate impact of bench/adaptive_vs_static.sh).
          std::vector<double> changed(pd_system->size(), 0.0);
          for (std::size_t i = pd_system->owned_begin(); i < pd_system->owned_end(); ++i)
            {
              const auto it = old_beta.find(pd_system->particle_id(i));
              changed[i]    = it == old_beta.end() || it->second != region.beta[i] ? 1.0 : 0.0;
            }
          if (pd_system->distributed())
            pd_system->decomposition()->exchange({{changed.data(), nullptr, 1}});
          const auto &fam = pd_system->families();
          for (std::size_t i = pd_system->owned_begin(); i < pd_system->owned_end(); ++i)
            if (const auto c = region.host_cell[i]; c != coupling::BlendedRegion::no_cell && !touched[c] && roles[c])
              for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
                if (changed[fam.neighbours[b]] != 0)
                  {
                    touched[c] = 1;
                    break;
                  }
        }
        region.set_roles(roles, *pd_system);
        pd_system->reblend(region.beta, region.tied);
        coupled->rebuild(region, coupling::CorrectionScope::changed_cells, &touched);
        // The new particles' law state from the element field at them.
        for (std::size_t k = 0; k < coupled->n_tied(); ++k)
          {
            const auto i = static_cast<std::size_t>(coupled->tied_particle(k));
            if (!old_beta.count(pd_system->particle_id(i)))
              pd_system->start_deformed(i, coupled->interpolated_deformation_gradient(k), t);
          }
        // The conversion: cells whose particles and their families have beta = 1 lose their elements.
        region.assign_roles(*pd_system);
        {
          // A cell with a loaded boundary face keeps its elements (the condition acts on them).
          auto kept = region.fe_cell;
          for (const auto &cell : tria.active_cell_iterators())
            if (cell->is_locally_owned() && loaded_cell(cell))
              kept[cell->active_cell_index()] = 1;
          region.set_roles(kept, *pd_system);
        }
        if (n_element_cells() == 0)
          {
            // The core covers the mesh: the last elements stay (a far field without dofs is not one).
            region.set_roles(roles, *pd_system);
            if (!growth.covered && dealii::Utilities::MPI::this_mpi_process(comm) == 0)
              std::cerr << "shard: warning: at t = " << t
                        << " s the grown core covers the whole mesh; its cells keep their elements (a pd model "
                           "would be cheaper)\n";
            growth.covered = true;
          }
        unsigned long converted = 0;
        for (const auto &cell : tria.active_cell_iterators())
          if (cell->is_locally_owned())
            converted += roles_before[cell->active_cell_index()] && !region.fe_cell[cell->active_cell_index()] ? 1 : 0;
        coupled->rebuild(region);
        // The forces of the new configuration (no time passes: the laws do not advance), and its energy.
        coupled->compute_accelerations(t);
        field->refresh_energies();
        const double e_after = coupled->energies().total();
        growth.conversion_energy += e_after - e_before;
        growth.converted_cells += dealii::Utilities::MPI::sum(converted, comm);
        growth.particles_added += dealii::Utilities::MPI::sum(n_new, comm);
        finish_growth(t, dt);
        if (a.rebalance > 0 && input.coupling.partition_by_work && dealii::Utilities::MPI::n_mpi_processes(comm) > 1 &&
            work_spread() > a.rebalance)
          {
            rebuild_model(nullptr, t, dt);
            ++growth.rebalances;
          }
      }

      // ---- Refinement ahead of the core and rebalancing (Coupling/adaptivity; Sec. 16) --------

      /// A cell wider than the refinement's target: its largest edge (of its bounding box) above
      /// Coupling/adaptivity cell size, by default the layer width (then the set-up's rule, the
      /// diameter over sqrt 3 no wider than the layer, holds after refinement).
      bool
      too_coarse(const typename dealii::Triangulation<dim>::active_cell_iterator &cell) const
      {
        const double target = input.coupling.adaptivity.cell_size > 0 ? input.coupling.adaptivity.cell_size : blending.width;
        const auto   bb     = cell->bounding_box();
        double       edge   = 0;
        for (unsigned int d = 0; d < dim; ++d)
          edge = std::max(edge, bb.upper_bound(d) - bb.lower_bound(d));
        return edge > target * (1 + 1e-9);
      }

      /// Set the refine flag of this rank's cells that are too coarse and hold a particle of the
      /// current region, or reach within the layer width and a horizon of a box of `zone` (their
      /// bounding boxes overlap); never a cell with a loaded face (its condition's nodes stay).
      /// Returns the number flagged over the ranks (collective).
      unsigned long
      flag_coarse_cells(const std::vector<std::array<Vector3d, 2>> &zone)
      {
        std::vector<std::uint8_t> hosts(tria.n_active_cells(), 0);
        for (const auto c : region.host_cell)
          if (c != coupling::BlendedRegion::no_cell)
            hosts[c] = 1;
        const double  reach = blending.width + input.peridynamics.delta();
        unsigned long n     = 0;
        for (const auto &cell : tria.active_cell_iterators())
          {
            if (!cell->is_locally_owned() || !too_coarse(cell) || loaded_cell(cell))
              continue;
            bool near = hosts[cell->active_cell_index()] != 0;
            const auto bb = cell->bounding_box();
            for (std::size_t b = 0; b < zone.size() && !near; ++b)
              {
                bool overlap = true;
                for (unsigned int d = 0; d < dim; ++d)
                  overlap = overlap && bb.lower_bound(d) <= zone[b][1][d] + reach && bb.upper_bound(d) >= zone[b][0][d] - reach;
                near = overlap;
              }
            if (near)
              cell->set_refine_flag(), ++n;
          }
        return dealii::Utilities::MPI::sum(n, comm);
      }

      /// At set-up (no state yet): halve the cells of the region that are too coarse until none is
      /// (collective).
      void
      refine_at_set_up()
      {
        for (unsigned int round = 0; flag_coarse_cells({}) > 0; ++round)
          {
            if (round == max_refinement_rounds)
              throw InputError(input.file, "Coupling/adaptivity refinement",
                               "the cells of the core are still wider than the layer after " +
                                 std::to_string(max_refinement_rounds) + " halvings: the mesh is far too coarse for " +
                                 "the lattice (or the layer too thin)");
            tria.execute_coarsening_and_refinement();
            fill_region();
          }
      }
      static constexpr unsigned int max_refinement_rounds = 12;

      /// Build the model again on a refined or repartitioned mesh, between two steps (collective).
      /// The particle system is saved as a checkpoint to a temporary folder of the output folder;
      /// the far field's u, v, a and applied force go with their cells (deal.II's SolutionTransfer:
      /// on refined cells the field is the same function, so the elements' momentum is kept);
      /// with `zone`, the flagged cells are refined (one level per round, flagged again by
      /// flag_coarse_cells on `zone` until none is), the partition following the cell work when
      /// the run partitions by work; without, the mesh is partitioned by work (a rebalance). The
      /// region, particles and tie are built as at a restart and the checkpoint read back; the
      /// weights are the saved ones (the refined cells hold no tied particle, and the hanging
      /// nodes' constraints keep the coarse hat functions at the tied cells' nodes). No force pass
      /// follows (CoupledSystem::resume: the tie's forces from the saved particle forces, the far
      /// field's accelerations again only on a refined mesh), so a rebalance changes nothing but
      /// the order of sums. The energy the far field's lumped mass changes is booked with the
      /// conversions (run.json: refinement_energy, rebalance_energy).
      void
      rebuild_model(const std::vector<std::array<Vector3d, 2>> *zone, const double t, const double dt)
      {
        const double      e_before = coupled->energies().total();
        const std::string folder   = input.output_folder + "/.shard_rebuild";
        const bool        root     = dealii::Utilities::MPI::this_mpi_process(comm) == 0;
        std::string       error;
        if (root)
          {
            std::error_code ec;
            std::filesystem::remove_all(folder, ec);
            if (!std::filesystem::create_directories(folder, ec) || ec)
              error = "cannot make the temporary folder " + folder + (ec ? ": " + ec.message() : "");
          }
        if (const auto message = dealii::Utilities::MPI::broadcast(comm, error, 0); !message.empty())
          throw OutputError(message);
        pd_system->save_checkpoint(folder);
        MPI_Barrier(comm); // every rank's file is written before any is read
        const bool weighted = input.coupling.partition_by_work && dealii::Utilities::MPI::n_mpi_processes(comm) > 1;
        field->prepare_repartition();
        const auto &phases = coupled->phase_times();
        earlier_phases.pd += phases.pd, earlier_phases.fe += phases.fe, earlier_phases.tie += phases.tie;
        earlier_phases.correction += phases.correction;
        coupled.reset(); // they refer to the particles
        history.reset();
        pd_system.reset();
        if (zone)
          for (unsigned int round = 0;; ++round)
            {
              // Refined cells hold no particle of the current region: their children weigh as
              // element cells.
              const auto                   work = cell_work();
              boost::signals2::connection connection;
              if (weighted)
                connection = tria.signals.weight.connect(
                  [&work](const typename dealii::Triangulation<dim>::cell_iterator &cell,
                          const typename dealii::Triangulation<dim>::CellStatus status) -> unsigned int {
                    return status != dealii::Triangulation<dim>::CELL_REFINE && cell->is_active() ?
                             work[cell->active_cell_index()] :
                             element_cell_cost;
                  });
              unsigned long flagged = 0;
              for (const auto &cell : tria.active_cell_iterators())
                flagged += cell->is_locally_owned() && cell->refine_flag_set() ? 1 : 0;
              growth.refined_cells += dealii::Utilities::MPI::sum(flagged, comm);
              tria.execute_coarsening_and_refinement();
              connection.disconnect();
              fill_region(); // the far field's set-up reads the region's cell roles (none yet: weight 1)
              field->finish_repartition();
              if (round + 1 == max_refinement_rounds || flag_coarse_cells(*zone) == 0)
                break;
              field->prepare_repartition();
            }
        else
          {
            partition_by_work();
            fill_region();
            field->finish_repartition();
          }
        growth.partition_boxes = growth.boxes.size();
        build_from_checkpoint(folder);
        MPI_Barrier(comm); // every rank has read every file
        if (root)
          {
            std::error_code ec;
            std::filesystem::remove_all(folder, ec); // a leftover is harmless: the next rebuild clears it
          }
        if (zone)
          ++growth.refinements;
        balance.after = work_spread();
        coupled->resume(t, zone != nullptr);
        field->refresh_energies();
        const double change = coupled->energies().total() - e_before;
        growth.conversion_energy += change;
        (zone ? growth.refinement_energy : growth.rebalance_energy) += change;
        history->values(); // its last() figures, for run.json
        const double stable = coupled->stable_time_step();
        if (stable < dt * (1 - 1e-12))
          throw NumericalError("the refined mesh's stable time step " + number_text(stable) +
                               " s is below the step in use " + number_text(dt) +
                               " s: lower Time/safety factor, or start with a mesh as fine as the layer width "
                               "near the core");
      }

      /// The totals, outputs and checks after a growth.
      void
      finish_growth(const double t, const double dt)
      {
        field->set_cell_output("beta", beta_output());
        field->set_cell_output("fe_cell", role_output());
        n_particles = pd_system->global_size();
        n_tied      = dealii::Utilities::MPI::sum(coupled->n_tied(), comm);
        bonds       = pd_system->totals().bonds;
        mass        = total_mass();
        probe_particle.clear();
        add_region_row(t);
        const double stable = coupled->stable_time_step();
        if (stable < dt * (1 - 1e-12))
          throw NumericalError("the grown core's stable time step " + number_text(stable) +
                               " s is below the step in use " + number_text(dt) +
                               " s (a material of the new cells is stiffer): lower Time/safety factor or start "
                               "with those cells in the core");
      }

      /// The elements' mass and the free particles' (collective) [kg].
      double
      total_mass() const
      {
        double free_mass = 0;
        for (std::size_t i = pd_system->owned_begin(); i < pd_system->owned_end(); ++i)
          if (!pd_system->is_tied(i))
            free_mass += pd_system->mass(i);
        return field->total_mass() + dealii::Utilities::MPI::sum(free_mass, comm);
      }

      /// Cells with elements (FE cells) over the ranks (collective).
      unsigned long
      n_element_cells() const
      {
        unsigned long n = 0;
        for (const auto &cell : tria.active_cell_iterators())
          if (cell->is_locally_owned())
            n += region.fe_weight(cell->active_cell_index()) > 0 ? 1 : 0;
        return dealii::Utilities::MPI::sum(n, comm);
      }

      /// A row of region.csv: PD cells, particles, tied particles, bonds and dofs now.
      void
      add_region_row(const double t)
      {
        unsigned long pd_cells = 0;
        for (const auto &cell : tria.active_cell_iterators())
          if (cell->is_locally_owned())
            pd_cells += region.fe_cell[cell->active_cell_index()] ? 0 : 1;
        pd_cells = dealii::Utilities::MPI::sum(pd_cells, comm);
        const unsigned long intact = pd_system->totals().bonds;
        region_table.add_row({t, static_cast<double>(pd_cells), static_cast<double>(pd_system->global_size()),
                              static_cast<double>(dealii::Utilities::MPI::sum(coupled->n_tied(), comm)),
                              static_cast<double>(intact), static_cast<double>(field->n_dofs())});
      }

      /// Lattice ids pack the lattice index per axis (coupling::lattice_id): the mesh must span
      /// fewer lattice spacings than they hold (collective).
      void
      check_lattice_extent() const
      {
        Vector3d lo, hi;
        mesh_box(lo, hi);
        const double limit = dim == 2 ? double(1 << 26) : double(1 << 17);
        for (unsigned int d = 0; d < dim; ++d)
          if ((hi[d] - lo[d]) / input.peridynamics.lattice_spacing + 2 >= limit)
            throw InputError(input.file, "Peridynamics/lattice spacing",
                             "the mesh spans " + number_text((hi[d] - lo[d]) / input.peridynamics.lattice_spacing) +
                               " lattice spacings along axis " + std::to_string(d) + "; a coupled run allows fewer than " +
                               number_text(limit - 2));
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
      io::CsvTable                                     region_table; ///< region.csv (rank 0)
      std::unique_ptr<PdHistory>                       history;
      double                                           mass  = 0;
      unsigned long                                    bonds = 0;
      struct
      {
        double before = 0, after = 0; ///< work spread by cells and with cell weights (0: not partitioned by work)
      } balance;
      std::size_t                                      n_particles = 0, n_tied = 0, n_hanging = 0; ///< over the ranks
      unsigned long                                    pre_cracked = 0; ///< bonds cut by the pre-cracks
      typename coupling::CoupledSystem<dim>::PhaseTimes earlier_phases; ///< of the systems rebuild_model replaced

      /// What the integrator advances: the coupled system of the moment (a refinement or a
      /// rebalance builds it again between two steps, so the integrator cannot hold it), and with
      /// adaptivity the growth check at the end of a step.
      class Stepper : public time::ExplicitSystem
      {
      public:
        explicit Stepper(CoupledModel &m)
          : model(m)
        {}
        double stable_time_step() const override { return model.coupled->stable_time_step(); }
        void   kick(const double h) override { model.coupled->kick(h); }
        void   apply_kinematic_conditions(const double t, const double dt) override { model.coupled->apply_kinematic_conditions(t, dt); }
        void   drift(const double dt) override { model.coupled->drift(dt); }
        void   update_ghosts() override { model.coupled->update_ghosts(); }
        void   compute_accelerations(const double t) override { model.coupled->compute_accelerations(t); }
        void
        finish_step(const double t, const double dt) override
        {
          model.coupled->finish_step(t, dt);
          if (dt > 0 && model.input.coupling.adaptivity.enabled)
            model.after_step(t, dt);
        }
        bool           state_is_finite() const override { return model.coupled->state_is_finite(); }
        time::Energies energies() const override { return model.coupled->energies(); }

      private:
        CoupledModel &model;
      } stepper{*this};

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
              region.ids.push_back(coupling::projectile_id_base + static_cast<std::int64_t>(i));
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

      /// A cell with a face on a boundary that carries a condition (not free).
      bool
      loaded_cell(const typename dealii::Triangulation<dim>::active_cell_iterator &cell) const
      {
        for (const auto f : cell->face_indices())
          if (cell->face(f)->at_boundary())
            for (const auto &b : input.boundaries)
              if (b.id == cell->face(f)->boundary_id() && b.type != io::BoundaryType::free)
                return true;
        return false;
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
