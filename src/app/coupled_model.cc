// Problem/model = coupled (issue 5, first step): the mesh of the Mesh section carries the elastic
// far field; the Coupling section's core is peridynamic (the materials' laws and their
// Peridynamics keys), blended into the elements over a layer (coupling/coupled_system.h). One
// rank, 3D, Q1 for now. Output: one VTK multiblock per snapshot with the mesh (beta and the cell
// role as cell data) and the particles (beta and tied as point data).
#include "pd_setup.h"
#include "run_model.h"

#include <shard/base/errors.h>
#include <shard/coupling/coupled_system.h>
#include <shard/io/mesh.h>
#include <shard/io/particle_output.h>

#include <deal.II/base/mpi.h>
#include <deal.II/base/utilities.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace shard::app
{
  namespace
  {
    using Eigen::Vector3d;

    class CoupledModel : public RunModel
    {
    public:
      CoupledModel(const io::Input &input_, const MPI_Comm comm_)
        : input(input_)
        , comm(comm_)
        , tria(comm_)
        , probes(input_)
      {
        const std::string &file = input.file;
        if (dealii::Utilities::MPI::n_mpi_processes(comm) > 1)
          throw InputError(file, "Problem/model", "model = coupled runs on one MPI rank for now");
        io::create_mesh(input, tria);
        const auto  &in    = input.peridynamics;
        const double delta = in.delta();

        coupling::Blending blending;
        blending.core    = shape_of(input.coupling.core);
        blending.width   = input.coupling.layer_width * delta;
        blending.profile = coupling::profile_from_name(input.coupling.profile);
        check_core_in_mesh(blending);

        region = coupling::fill_blended_region<3>(tria, blending, in.lattice_spacing, 1.0, 0, delta);
        if (region.particles.size() == 0)
          throw InputError(file, "Coupling", "no lattice point of the mesh cells lies in the core or its layer");
        // The layer must span at least one element: cells that hold particles are no wider than it.
        std::vector<bool> hosts(tria.n_active_cells(), false);
        for (const auto c : region.host_cell)
          hosts[c] = true;
        double widest = 0;
        for (const auto &cell : tria.active_cell_iterators())
          if (hosts[cell->active_cell_index()])
            widest = std::max(widest, cell->diameter() / std::sqrt(3.0));
        if (widest > blending.width * (1 + 1e-9))
          throw InputError(file, "Mesh",
                           "cells of " + std::to_string(widest) + " m in the blended region are coarser than the layer (" +
                             std::to_string(blending.width) + " m, 'Coupling/layer width' horizons): refine the mesh there");

        double stiffest = 0;
        const auto models = pd_material_models(input, stiffest);
        pd::Settings settings = pd_settings(input);
        settings.contact.enabled = false; // one body, no fragments to meet yet
        try
          {
            pd_system = std::make_unique<pd::PeridynamicSystem>(region.particles, settings, models,
                                                                std::vector<pd::RigidBody>{},
                                                                std::vector<pd::ParticleCondition>{}, MPI_COMM_NULL);
            region.assign_roles(pd_system->families());
            pd_system->set_blending(region.beta, region.tied);
          }
        catch (const std::invalid_argument &e)
          {
            throw InputError(file, "Peridynamics", e.what());
          }
        field = std::make_unique<fem::ElasticFarField<3>>(
          input, tria, [this](const unsigned int cell, const dealii::Point<3> &) { return region.fe_weight(cell); });
        coupled = std::make_unique<coupling::CoupledSystem<3>>(*field, *pd_system, region, tria,
                                                               input.coupling.consistent);

        // Free particles start with their material's initial velocity (the nodes, and so the tied
        // particles, have theirs from the far field).
        std::map<int, Expressions> initial;
        for (const auto &m : input.materials)
          initial.emplace(static_cast<int>(m.id),
                          Expressions(m.initial_velocity.empty() ? "0; 0; 0" : m.initial_velocity, 3, false, file,
                                      "Material " + std::to_string(m.id) + "/initial velocity"));
        const auto &p = pd_system->particles();
        for (std::size_t i = 0; i < p.size(); ++i)
          if (!pd_system->is_tied(i))
            {
              const Vector3d v0 = initial.at(p.material[i])(p.position(i), 0.0);
              for (int d = 0; d < 3; ++d)
                pd_system->v[d][i] = v0[d];
            }

        // beta and the cell role on the mesh (beta at the cell centre).
        std::vector<float> beta(tria.n_active_cells()), role(tria.n_active_cells());
        for (const auto &cell : tria.active_cell_iterators())
          {
            const auto c = cell->center();
            beta[cell->active_cell_index()] = static_cast<float>(blending.beta(Vector3d(c[0], c[1], c[2])));
            role[cell->active_cell_index()] = static_cast<float>(region.fe_weight(cell->active_cell_index()));
          }
        field->add_cell_output("beta", beta);
        field->add_cell_output("fe_cell", role);

        mass = field->total_mass();
        for (std::size_t i = 0; i < p.size(); ++i)
          if (!pd_system->is_tied(i))
            mass += pd_system->mass(i);
        bonds = pd_system->totals().bonds;
      }

      time::ExplicitSystem &system() override { return *coupled; }

      void
      report(std::ostream &log) const override
      {
        log << "mesh        " << tria.n_global_active_cells() << " cells, 3D, FE_Q(1), " << field->n_dofs() << " dofs\n"
            << "particles   " << pd_system->size() << " (" << coupled->n_tied() << " tied to the elements), dx "
            << input.peridynamics.lattice_spacing << " m, horizon " << pd_system->settings().delta << " m, " << bonds
            << " bonds\n"
            << "coupling    " << input.coupling.core.kind << " core, layer " << input.coupling.layer_width
            << " horizons, " << input.coupling.profile << " profile, strong tie\n";
        if (input.coupling.consistent)
          {
            const auto &c = coupled->correction();
            log << "weights     consistent: " << c.rows << " node rows, max |gamma - beta| " << c.max_change
                << ", least-squares residual " << c.residual << " after " << c.iterations << " iterations\n";
          }
        log
            << "mass        " << mass << " kg\n";
      }

      void
      summarise(RunSummary &s) const override
      {
        s.cells     = tria.n_global_active_cells();
        s.dofs      = field->n_dofs();
        s.particles = pd_system->size();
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
          << "  \"particles\": " << pd_system->size() << ",\n"
          << "  \"tied_particles\": " << coupled->n_tied() << ",\n"
          << "  \"layer_width_horizons\": " << input.coupling.layer_width << ",\n"
          << "  \"profile\": \"" << input.coupling.profile << "\",\n";
      }

      void record(const double t) override { probes.record(t, field->probe_values()); }
      void flush() const override { probes.flush(); }
      std::string side_files() const override { return probes.side_files(); }

      std::string
      write_snapshot(const std::string &folder, const unsigned int counter, const double t) override
      {
        const std::string mesh = field->write_vtu(folder, counter, t);
        const std::size_t n    = pd_system->size();
        io::ParticleField beta{"beta", 1, std::vector<double>(region.beta.begin(), region.beta.end())};
        io::ParticleField tied{"tied", 1, std::vector<double>(n)};
        for (std::size_t i = 0; i < n; ++i)
          tied.values[i] = pd_system->is_tied(i) ? 1 : 0;
        const auto        pieces = write_particle_pieces(*pd_system, folder, counter, comm, {beta, tied});
        const std::string vtm    = "solution_" + dealii::Utilities::int_to_string(counter, 4) + ".vtm";
        io::write_multiblock_index(folder + "/" + vtm, {{"mesh", {mesh}}, {"particles", pieces}});
        return vtm;
      }

    private:
      const io::Input                                 &input;
      MPI_Comm                                         comm;
      dealii::parallel::distributed::Triangulation<3>  tria;
      coupling::BlendedRegion                          region;
      std::unique_ptr<pd::PeridynamicSystem>           pd_system;
      std::unique_ptr<fem::ElasticFarField<3>>         field;
      std::unique_ptr<coupling::CoupledSystem<3>>      coupled;
      ProbeTable                                       probes;
      double                                           mass  = 0;
      unsigned long                                    bonds = 0;

      void
      check_core_in_mesh(const coupling::Blending &b) const
      {
        Vector3d lo, hi, mlo = Vector3d::Constant(std::numeric_limits<double>::max()), mhi = -mlo;
        b.core.bounding_box(lo, hi);
        for (const auto &v : tria.get_vertices())
          for (int d = 0; d < 3; ++d)
            mlo[d] = std::min(mlo[d], v[d]), mhi[d] = std::max(mhi[d], v[d]);
        const double tol = 1e-9 * (mhi - mlo).norm();
        for (int d = 0; d < 3; ++d)
          if (hi[d] < mlo[d] - tol || lo[d] > mhi[d] + tol)
            throw InputError(input.file, "Coupling", "the peridynamic core lies outside the mesh");
      }
    };
  } // namespace

  std::unique_ptr<RunModel>
  make_coupled_model(const io::Input &input, const MPI_Comm comm)
  {
    return std::make_unique<CoupledModel>(input, comm);
  }
} // namespace shard::app
