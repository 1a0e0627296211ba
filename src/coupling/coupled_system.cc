#include <shard/coupling/coupled_system.h>
#include <shard/io/mesh.h>
#include <shard/pd/halo.h>

#include <deal.II/base/mpi.h>
#include <deal.II/distributed/tria_base.h>

#include <deal.II/base/quadrature.h>
#include <deal.II/fe/fe_values.h>
#include <deal.II/base/quadrature_lib.h>
#include <deal.II/base/symmetric_tensor.h>

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/QR>
#include <Eigen/Sparse>

#include <algorithm>
#include <chrono>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <stdexcept>
#include <string>

namespace shard::coupling
{
  using namespace dealii;

  namespace
  {
    template <int dim>
    Eigen::Vector3d
    to_eigen(const Point<dim> &p)
    {
      Eigen::Vector3d x = Eigen::Vector3d::Zero();
      for (unsigned int d = 0; d < dim; ++d)
        x[d] = p[d];
      return x;
    }

    /// A lattice point of the region: beta > 0, or within `skirt` (a horizon) of beta > 0. The
    /// skirt (beta = 0: no mass, no energy) completes the families of the particles that carry
    /// energy, so that their force under a uniform stress is the layer's sigma grad beta and
    /// nothing else.
    bool
    in_region(const Blending &blending, const Eigen::Vector3d &x, const double skirt)
    {
      return blending.beta(x) > 0 || blending.distance(x) < blending.width + skirt;
    }

  } // namespace

  void
  BlendedRegion::assign_roles(const pd::Families &families)
  {
    fe_cell.assign(cell_in_layer.begin(), cell_in_layer.end());
    std::vector<std::uint8_t> has_particles(cell_in_layer.size(), 0);
    for (std::size_t i = 0; i < beta.size(); ++i)
      {
        if (host_cell[i] == no_cell)
          continue; // a projectile's particle: free
        has_particles[host_cell[i]] = 1;
        bool layer = beta[i] < 1;
        for (auto b = families.offsets[i]; b < families.offsets[i + 1] && !layer; ++b)
          layer = beta[families.neighbours[b]] < 1;
        if (layer)
          fe_cell[host_cell[i]] = 1;
      }
    for (std::size_t k = 0; k < fe_cell.size(); ++k)
      if (!has_particles[k])
        fe_cell[k] = 1; // no particles: the elements carry it
    tied.resize(beta.size());
    for (std::size_t i = 0; i < beta.size(); ++i)
      tied[i] = host_cell[i] == no_cell ? 0 : fe_cell[host_cell[i]];
  }

  void
  BlendedRegion::assign_roles(const pd::PeridynamicSystem &pd)
  {
    if (host_cell.size() != pd.size())
      throw std::invalid_argument("coupled model: the region is not in the particle system's numbering");
    assign_roles(pd.families());
    if (pd.distributed())
      pd.decomposition()->exchange({{nullptr, tied.data(), 1}});
  }

  void
  BlendedRegion::set_roles(const std::vector<std::uint8_t> &roles, const pd::PeridynamicSystem &pd)
  {
    if (roles.size() != cell_in_layer.size())
      throw std::invalid_argument("coupled model: one role per active cell expected");
    if (host_cell.size() != pd.size())
      throw std::invalid_argument("coupled model: the region is not in the particle system's numbering");
    // A PD cell's particles are free: beta = 1 for each and for every neighbour (assign_roles'
    // rule); a cell it made FE for that reason cannot become PD.
    const auto &families = pd.families();
    bool        layer    = false;
    for (std::size_t i = pd.owned_begin(); i < pd.owned_end() && !layer; ++i)
      {
        if (host_cell[i] == no_cell || roles[host_cell[i]])
          continue;
        layer = beta[i] < 1;
        for (auto b = families.offsets[i]; b < families.offsets[i + 1] && !layer; ++b)
          layer = beta[families.neighbours[b]] < 1;
      }
    const MPI_Comm comm = pd.distributed() ? pd.decomposition()->communicator() : MPI_COMM_SELF;
    if (dealii::Utilities::MPI::logical_or(layer, comm)) // the same error on every rank
      throw std::invalid_argument("coupled model: a cell with particles of the layer (beta < 1, or a bond to one) "
                                  "must keep its elements");
    fe_cell = roles;
    tied.resize(host_cell.size());
    for (std::size_t i = 0; i < host_cell.size(); ++i)
      tied[i] = host_cell[i] == no_cell ? 0 : fe_cell[host_cell[i]];
    if (pd.distributed())
      pd.decomposition()->exchange({{nullptr, tied.data(), 1}});
  }

  void
  BlendedRegion::localise(const pd::PeridynamicSystem &pd)
  {
    if (!pd.distributed())
      return;
    const std::size_t n = pd.size(), lo = pd.owned_begin();
    if (pd.owned_end() - lo != host_cell.size())
      throw std::invalid_argument("coupled model: the particle system does not own this rank's region");
    std::vector<unsigned int> cells(n, no_cell);
    std::vector<double>       b(n, 0.0);
    for (std::size_t i = lo; i < pd.owned_end(); ++i)
      {
        cells[i] = host_cell[i - lo];
        b[i]     = beta[i - lo];
      }
    pd.decomposition()->exchange({{b.data(), nullptr, 1}}); // the ghosts' beta from their owners
    host_cell = std::move(cells);
    beta      = std::move(b);
    particles = pd.particles();
    ids.resize(n);
    for (std::size_t i = 0; i < n; ++i)
      ids[i] = pd.particle_id(i);
  }

  std::int64_t
  lattice_id(const std::array<long long, 3> &index, const int dim)
  {
    const int       bits = dim == 2 ? 26 : 17;
    const long long n    = 1LL << bits;
    for (int d = 0; d < dim; ++d)
      if (index[d] < 0 || index[d] >= n)
        throw std::invalid_argument("coupled model: the mesh spans more than " + std::to_string(n) +
                                    " lattice spacings along an axis (a lattice index " + std::to_string(index[d]) +
                                    "): coarsen the lattice or shrink the mesh");
    return static_cast<std::int64_t>(index[0]) + (static_cast<std::int64_t>(index[1]) << bits) +
           (dim == 3 ? static_cast<std::int64_t>(index[2]) << (2 * bits) : 0);
  }

  template <int dim>
  BlendedRegion
  fill_blended_region(const Triangulation<dim> &tria, const Blending &blending, const double dx,
                      const double thickness, const int body, const double skirt)
  {
    BlendedRegion r;
    r.blending = blending;
    const std::array<double, 3> lo = io::lower_corner<dim>(tria);
    const double          t = dim == 2 ? thickness : 1.0;
    auto position = [&](const std::array<long long, 3> &index) {
      Eigen::Vector3d x = Eigen::Vector3d::Zero();
      for (unsigned int d = 0; d < dim; ++d)
        x[d] = lo[d] + (index[d] + 0.5) * dx;
      return x;
    };
    r.cell_in_layer.assign(tria.n_active_cells(), 0);
    for (const auto &cell : tria.active_cell_iterators())
      if (cell->is_locally_owned())
        {
          bool in_layer = false;
          for (const auto v : cell->vertex_indices())
            in_layer = in_layer || blending.beta(to_eigen<dim>(cell->vertex(v))) < 1;
          r.cell_in_layer[cell->active_cell_index()] = in_layer ? 1 : 0;
        }
    // The cells with a lattice point in the region (a geometric property, the same on every
    // partition) share out their points (centred lattice from the mesh's lower corner).
    const auto cells = io::claim_lattice_points<dim>(
      tria, lo.data(), dx, 0.5,
      [&](const typename Triangulation<dim>::active_cell_iterator &, const std::vector<std::array<long long, 3>> &points) {
        return std::any_of(points.begin(), points.end(),
                           [&](const auto &index) { return in_region(blending, position(index), skirt); });
      });
    for (const auto &[cell, mine] : cells)
      {
        const double volume = cell->measure() * t;
        const double share  = mine.empty() ? 0.0 : volume / static_cast<double>(mine.size());
        for (const auto &index : mine)
          {
            const Eigen::Vector3d x = position(index);
            if (!in_region(blending, x, skirt))
              continue;
            r.particles.add(x, share, body, static_cast<int>(cell->material_id()));
            r.host_cell.push_back(cell->active_cell_index());
            r.beta.push_back(blending.beta(x));
            r.ids.push_back(lattice_id(index, dim));
          }
      }
    return r;
  }

  template <int dim>
  CoupledSystem<dim>::CoupledSystem(fem::ElasticFarField<dim> &fe_, pd::PeridynamicSystem &pd_,
                                    const BlendedRegion &region, const Triangulation<dim> &tria,
                                    const bool consistent)
    : fe(fe_)
    , pd(pd_)
    , comm(tria.get_communicator())
  {
    if ((Utilities::MPI::n_mpi_processes(comm) > 1) != pd.distributed())
      throw std::invalid_argument("coupled model: the mesh and the particles must be distributed over the same ranks");
    const auto &dof_handler = fe.get_dof_handler();
    const auto &fe_sys      = dof_handler.get_fe(0);
    if (fe_sys.degree != 1)
      throw std::invalid_argument("coupled model: the tie lumps particle mass with Q1 shape functions; "
                                  "set 'Finite elements/degree = 1'");
    // A check that fails on some ranks only must stop every rank before the next collective.
    auto agree = [this](const std::string &problem) {
      if (Utilities::MPI::logical_or(!problem.empty(), comm))
        throw std::invalid_argument(problem.empty() ? "coupled model: the set-up failed on another rank" : problem);
    };
    agree(region.host_cell.size() != pd.size() ? "coupled model: the particle system does not hold the blended region" : "");
    n_cell_dofs = fe_sys.n_dofs_per_cell();
    component.resize(n_cell_dofs);
    for (unsigned int k = 0; k < n_cell_dofs; ++k)
      component[k] = fe_sys.system_to_component_index(k).first;

    this->consistent = consistent;
    build_tie(region);
    if (consistent && Utilities::MPI::sum(tied_index.size(), comm) > 0)
      {
        const auto start = std::chrono::steady_clock::now();
        correct_subtraction_weights(region);
        times.correction = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      }
    interpolate_tied();
  }

  template <int dim>
  void
  CoupledSystem<dim>::build_tie(const BlendedRegion &region)
  {
    auto agree = [this](const std::string &problem) {
      if (Utilities::MPI::logical_or(!problem.empty(), comm))
        throw std::invalid_argument(problem.empty() ? "coupled model: the set-up failed on another rank" : problem);
    };
    const auto &dof_handler = fe.get_dof_handler();
    const auto &fe_sys      = dof_handler.get_fe(0);
    const auto &tria        = dof_handler.get_triangulation();
    tied_index.clear(), dofs.clear(), shape.clear(), gradient.clear(), weight.clear(), lambda.clear(), mu.clear();
    hanging.clear();
    owned_hanging = 0;
    const auto &correction = pd.weight_corrections(); // dw of the consistency correction, 0 before it
    std::vector<typename DoFHandler<dim>::active_cell_iterator> by_index(tria.n_active_cells());
    for (const auto &cell : dof_handler.active_cell_iterators())
      by_index[cell->active_cell_index()] = cell;
    std::map<unsigned int, std::vector<std::int32_t>> per_cell;
    std::string                                       problem;
    for (std::size_t i = 0; i < pd.size(); ++i)
      {
        if (pd.is_tied(i) != (region.tied[i] != 0))
          problem = "coupled model: the particle system's tied flags differ from the region's";
        else if (pd.is_tied(i) && pd.is_owned(i))
          per_cell[region.host_cell[i]].push_back(static_cast<std::int32_t>(i));
      }

    std::vector<types::global_dof_index> cell_dofs(n_cell_dofs);
    std::set<types::global_dof_index>    hanging_dofs;
    for (const auto &[index, particles] : per_cell)
      {
        const auto             &cell = by_index[index];
        if (!problem.empty())
          break;
        if (!cell->is_locally_owned())
          {
            problem = "coupled model: a tied particle's cell is not owned by its rank";
            break;
          }
        if (!fe.is_element_cell(cell))
          {
            problem = "coupled model: a tied particle lies in a cell without elements";
            break;
          }
        std::vector<Point<dim>> unit(particles.size());
        try
          {
            for (std::size_t m = 0; m < particles.size(); ++m)
              {
                Point<dim>            x;
                const Eigen::Vector3d y = pd.particles().position(particles[m]);
                for (unsigned int d = 0; d < dim; ++d)
                  x[d] = y[d];
                unit[m] = fe.get_mapping().transform_real_to_unit_cell(cell, x);
              }
          }
        catch (const std::exception &e)
          {
            problem = std::string("coupled model: a tied particle is not inside its cell: ") + e.what();
            break;
          }
        FEValues<dim> values(fe.get_mapping(), fe_sys, Quadrature<dim>(unit), update_values | update_gradients);
        values.reinit(cell);
        cell->get_dof_indices(cell_dofs);
        // Hanging nodes: u and v there are their masters' (the far field distributes them), and
        // the tie's forces on them are passed on to the masters (gather_tied_forces).
        for (const auto g : cell_dofs)
          if (fe.get_hanging_constraints().is_constrained(g))
            hanging_dofs.insert(g);
        const auto &material = fe.elastic_material(cell->material_id());
        for (std::size_t m = 0; m < particles.size(); ++m)
          {
            const auto i = particles[m];
            tied_index.push_back(i);
            weight.push_back(region.beta[i] * pd.particles().volume[i] + (consistent ? correction[i] : 0.0));
            lambda.push_back(material.lambda);
            mu.push_back(material.mu);
            for (unsigned int k = 0; k < n_cell_dofs; ++k)
              {
                dofs.push_back(cell_dofs[k]);
                shape.push_back(values.shape_value_component(k, m, component[k]));
                const auto g = values.shape_grad_component(k, m, component[k]);
                for (unsigned int d = 0; d < dim; ++d)
                  gradient.push_back(g[d]);
              }
          }
      }
    agree(problem);
    for (const auto g : hanging_dofs)
      {
        hanging.push_back({g, *fe.get_hanging_constraints().get_constraint_entries(g)});
        owned_hanging += dof_handler.locally_owned_dofs().is_element(g) ? 1 : 0;
      }
    any_hanging = Utilities::MPI::logical_or(!hanging.empty(), comm);
  }

  template <int dim>
  RebuildReport
  CoupledSystem<dim>::rebuild(const BlendedRegion &region, const CorrectionScope scope,
                              const std::vector<std::uint8_t> *touched)
  {
    if (!fe.has_cell_roles())
      throw std::logic_error("coupled model: rebuild needs a far field built with cell roles");
    RebuildReport report;
    report.energy_before = energies().total();
    // The tied particles take the field at the end of the step (u_{n+1}, v_{n+1}): those that are
    // freed keep it, with their a = f / m of the last force pass. After an adoption the caller
    // did so before (sync_tied): the tie's indices are of the old layout.
    if (!touched)
      interpolate_tied();

    // An affine fit of u, v, a over the particles of a cell that gets its elements back (least
    // squares in the reference positions, Eigen; the mean where they do not span the cell).
    std::map<unsigned int, std::vector<std::size_t>> in_cell;
    for (std::size_t i = pd.owned_begin(); i < pd.owned_end(); ++i)
      if (region.host_cell[i] != BlendedRegion::no_cell)
        in_cell[region.host_cell[i]].push_back(i);
    const auto fit = [&](const typename DoFHandler<dim>::active_cell_iterator &cell) {
      fem::AffineState<dim> s;
      s.centre        = cell->center();
      const auto  it  = in_cell.find(cell->active_cell_index());
      if (it == in_cell.end())
        return s;
      const auto &ids = it->second;
      Eigen::MatrixXd X(ids.size(), dim + 1);
      Eigen::MatrixXd Y(ids.size(), 3 * dim);
      for (std::size_t m = 0; m < ids.size(); ++m)
        {
          const auto i = ids[m];
          const auto x = pd.particles().position(i);
          X(m, 0)      = 1.0;
          for (unsigned int d = 0; d < dim; ++d)
            {
              X(m, 1 + d)       = x[d] - s.centre[d];
              Y(m, d)           = pd.u[d][i];
              Y(m, dim + d)     = pd.v[d][i];
              Y(m, 2 * dim + d) = pd.a[d][i];
            }
        }
      const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(X);
      const bool affine = qr.rank() == static_cast<Eigen::Index>(dim + 1);
      const Eigen::MatrixXd C = affine ? Eigen::MatrixXd(qr.solve(Y)) : Eigen::MatrixXd::Zero(dim + 1, 3 * dim);
      const Eigen::VectorXd mean = Y.colwise().mean();
      for (unsigned int k = 0; k < 3; ++k)
        for (unsigned int c = 0; c < dim; ++c)
          {
            s.value[k][c] = affine ? C(0, k * dim + c) : mean[k * dim + c];
            for (unsigned int d = 0; d < dim && affine; ++d)
              s.gradient[k][c][d] = C(1 + d, k * dim + c);
          }
      return s;
    };
    // The owned cells that change role.
    std::vector<std::uint8_t> changed(region.fe_cell.size(), 0);
    for (const auto &cell : fe.get_dof_handler().active_cell_iterators())
      if (cell->is_locally_owned())
        changed[cell->active_cell_index()] =
          fe.is_element_cell(cell) != (region.fe_cell[cell->active_cell_index()] != 0) ||
          (touched && (*touched)[cell->active_cell_index()]);

    report.roles = fe.set_cell_roles(region.fe_cell, fit);
    pd.set_tied(region.tied);
    // The weights start from the corrections the tied particles have (the local correction
    // solves for increments; a freed particle's goes, a newly tied one starts from beta V) or,
    // for a solve over all, from none.
    const bool local = scope == CorrectionScope::changed_cells;
    auto      &dw    = pd.weight_corrections();
    for (std::size_t i = 0; i < pd.size(); ++i)
      if (!local || !pd.is_tied(i))
        dw[i] = 0.0;
    build_tie(region);
    if (consistent && Utilities::MPI::sum(tied_index.size(), comm) > 0)
      {
        const auto start = std::chrono::steady_clock::now();
        correct_subtraction_weights(region, local ? &changed : nullptr);
        times.correction += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      }
    // The newly tied particles follow the field from now on.
    interpolate_tied();
    pd.update_ghosts();
    tied_current = false;
    report.n_tied = Utilities::MPI::sum(tied_index.size(), comm);
    return report;
  }

  template <int dim>
  bool
  CoupledSystem<dim>::restore(BlendedRegion &region)
  {
    std::vector<std::uint8_t> roles = region.fe_cell, seen(roles.size(), 0);
    bool                      mixed = false;
    for (std::size_t i = pd.owned_begin(); i < pd.owned_end(); ++i)
      {
        const auto         c    = region.host_cell[i];
        const std::uint8_t tied = pd.is_tied(i) ? 1 : 0;
        if (c == BlendedRegion::no_cell) // a projectile's particle is free
          {
            mixed = mixed || tied;
            continue;
          }
        mixed    = mixed || (seen[c] && roles[c] != tied);
        roles[c] = tied, seen[c] = 1;
      }
    if (Utilities::MPI::logical_or(mixed, comm))
      throw std::invalid_argument("coupled model: the tied flags do not follow cell roles (a cell holds tied and free "
                                  "particles, or a projectile's particle is tied)");
    bool differ = false;
    for (const auto &cell : fe.get_dof_handler().active_cell_iterators())
      if (cell->is_locally_owned())
        differ = differ || roles[cell->active_cell_index()] != region.fe_cell[cell->active_cell_index()];
    differ = Utilities::MPI::logical_or(differ, comm);
    if (differ)
      {
        region.set_roles(roles, pd); // the ghosts' flags from their owners
        pd.set_tied(region.tied);
        // The new nodes take the checkpoint's values next: no fit.
        fe.set_cell_roles(region.fe_cell, [](const typename DoFHandler<dim>::active_cell_iterator &cell) {
          fem::AffineState<dim> s;
          s.centre = cell->center();
          return s;
        });
      }
    build_tie(region);
    double largest = 0;
    for (const auto i : tied_index)
      largest = std::max(largest, std::abs(pd.weight_corrections()[i]) / pd.particles().volume[i]);
    corr.max_change = Utilities::MPI::max(largest, comm);
    tied_current    = false;
    return differ;
  }

  // ---------------------------------------------------------------------------------------------
  // Consistent subtraction weights. Under a uniform stress sigma (affine u, every particle with
  // beta > 0 has its full family, so F_k is exact and P_k = sigma), the nodal force of node a is
  //   -sigma . ( int_FE grad N_a + b_a - sum_k w_k grad N_a(x_k) ),
  //   b_a = sum_k beta_k V_k dF_k/du_a = sum_k beta_k V_k sum_j c_kj (t_j N_a(x_j) - t_k N_a(x_k))
  //       = sum_(tied j) N_a(x_j) G_j,   G_j = sum_k beta_k V_k c_kj - beta_j V_j sum_m c_jm
  // (c_kj the PD gradient weights, t the tied flag), and the pure-FE force is
  // -sigma . int_all grad N_a. With w_k = beta_k V_k the two differ by the nonlocal gradient's
  // error on the Q1 field (the ghost force, docs/theory.md Sec. 13). Here the weights are
  // corrected, w = beta V + dw, so that for every node of a tied cell
  //   sum_k w_k grad N_a(x_k) = b_a - int_PD grad N_a      (3 equations per node),
  // with the least-norm dw = B^T lambda, (B B^T) lambda = r, B_(a d),k = d_d N_a(x_k). The
  // correction is geometric (computed once, no deformation enters), keeps the energy form (so
  // the scheme still conserves energy and momentum) and makes the linear patch test exact: the
  // idea of variationally consistent integration (Chen, Hillman & Rueter, IJNME 95 (2013) 387),
  // applied to the particle quadrature of the FE share.
  //
  // On several ranks each rank forms G at its particles (the ghosts' shares travel back to their
  // owners, Halo::accumulate), its tied particles' columns of B and its partial right-hand sides;
  // these are gathered, and every rank solves the same problem (rows in dof order, columns in
  // global particle order), so the weights do not depend on the partition beyond round-off.
  //
  // After a change of cell roles (rebuild) only the rows of the changed cells' nodes have new
  // terms: a cell that loses its elements frees its particles' columns and adds its int_PD, one
  // that gains them does the reverse; G and the one-sided flags depend on beta alone, which a
  // change of roles keeps. So the unknowns are the weights of the tied particles that reach
  // those rows, the equations those of every node they reach, and the other weights stay: the
  // right-hand sides are formed with the current weights (dw of the held columns included), so
  // the solve is for the increment. The equations away from the change hold as they did; the
  // solve is as large as the change, not the layer. On several ranks the changed rows are
  // gathered first (each rank its owned cells'), then only the columns that reach them.
  template <int dim>
  void
  CoupledSystem<dim>::correct_subtraction_weights(const BlendedRegion &region, const std::vector<std::uint8_t> *changed)
  {
    const std::size_t nt = tied_index.size();
    // Scalar nodes: the component-0 dof of each vertex.
    std::vector<unsigned int> vertex_dofs;
    for (unsigned int m = 0; m < n_cell_dofs; ++m)
      if (component[m] == 0)
        vertex_dofs.push_back(m);
    const std::size_t nv = vertex_dofs.size();

    // G_j and the one-sided flag at every local particle. Rows that a particle with a one-sided
    // family (a free surface within its horizon: the first moment sum_j c_ij does not vanish)
    // reaches get no equation: the PD surface effect is not a blending error, and chasing it with
    // weights stiffens the layer unevenly (it doubled the V3 reflection in the 4 mm bar).
    const std::size_t   n = pd.size();
    std::vector<double> G(3 * n, 0.0), one_sided(n, 0.0);
    const double        delta = pd.settings().delta;
    for (std::size_t i = pd.owned_begin(); i < pd.owned_end(); ++i)
      {
        const double s = region.beta[i] * pd.particles().volume[i];
        if (!(s > 0))
          continue;
        Eigen::Vector3d csum = Eigen::Vector3d::Zero();
        pd.for_each_gradient_weight(i, [&](const std::size_t j, const Eigen::Vector3d &c) {
          csum += c;
          for (int d = 0; d < 3; ++d)
            G[3 * j + d] += s * c[d];
        });
        for (int d = 0; d < 3; ++d)
          G[3 * i + d] -= s * csum[d];
        if (csum.norm() * delta > 1e-8)
          pd.for_each_gradient_weight(i, [&](const std::size_t j, const Eigen::Vector3d &) { one_sided[j] = 1; });
      }
    if (pd.distributed())
      {
        pd.decomposition()->accumulate(G.data(), 3);
        pd.decomposition()->accumulate(one_sided.data(), 1);
      }

    // The nodes of the mesh of elements alone (component 0 of each vertex that has a dof), and
    // the vertices of refined faces that have none (only cells without elements touch them):
    // N_a is that mesh's shape function, so such a vertex follows the coarse face's corners with
    // the d-linear weights there, as a hanging node of that mesh would, and its masters' rows take
    // its share. A hanging dof's equation is condensed into its masters' (u_h = sum_j c_hj u_j:
    // only the masters are unknowns of the far field), as the forces are.
    const auto &dh      = fe.get_dof_handler();
    const auto &element = dh.get_fe(0);
    std::map<unsigned int, types::global_dof_index> vertex_dof; // vertex index -> component-0 dof
    for (const auto &[vertex, dofs] : fe.vertex_dofs())
      vertex_dof.emplace(vertex, dofs[0]);
    constexpr unsigned int face_vertices = GeometryInfo<dim - 1>::vertices_per_cell;
    std::map<unsigned int, std::vector<std::pair<unsigned int, double>>> hanging_vertex;
    for (const auto &cell : dh.active_cell_iterators())
      if (!cell->is_artificial())
        for (const auto f : cell->face_indices())
          {
            if (cell->at_boundary(f) || !cell->face(f)->has_children())
              continue;
            const auto face = cell->face(f);
            for (unsigned int k = 0; k < face->n_children(); ++k)
              for (unsigned int j = 0; j < face_vertices; ++j)
                {
                  const unsigned int vertex = face->child(k)->vertex_index(j);
                  if (j == k || vertex_dof.count(vertex) || hanging_vertex.count(vertex))
                    continue;
                  Point<dim - 1> ref;
                  for (unsigned int d = 0; d + 1 < dim; ++d)
                    ref[d] = 0.5 * (GeometryInfo<dim - 1>::unit_cell_vertex(k)[d] +
                                    GeometryInfo<dim - 1>::unit_cell_vertex(j)[d]);
                  auto &masters = hanging_vertex[vertex];
                  for (unsigned int i = 0; i < face_vertices; ++i)
                    if (const double w = GeometryInfo<dim - 1>::d_linear_shape_function(ref, i); w != 0.0)
                      masters.emplace_back(face->vertex_index(i), w);
                }
          }
    const auto &constraints = fe.get_hanging_constraints();
    auto        condensed   = [&](const types::global_dof_index g, const auto &fn) {
      if (const auto *entries = constraints.get_constraint_entries(g))
        for (const auto &[j, c] : *entries)
          fn(j, c);
      else
        fn(g, 1.0);
    };
    // fn(row dof, weight) for the node rows that a vertex's N_a feeds.
    auto rows_of_vertex = [&](const unsigned int vertex, const auto &fn) {
      if (const auto it = vertex_dof.find(vertex); it != vertex_dof.end())
        condensed(it->second, fn);
      else if (const auto h = hanging_vertex.find(vertex); h != hanging_vertex.end())
        for (const auto &[corner, w] : h->second)
          if (const auto m = vertex_dof.find(corner); m != vertex_dof.end())
            condensed(m->second, [&](const types::global_dof_index j, const double c) { fn(j, w * c); });
    };

    // A local correction (a rebuild): the rows of the nodes of the changed cells, over all ranks.
    // Only the tied particles that reach one of them are unknowns; their columns bring the rows
    // of every node they reach, the others' weights (already in `weight`) stay and their share is
    // in the right-hand sides, so the equations of the rows away from the change keep holding.
    std::set<types::global_dof_index> patch;
    if (changed)
      {
        std::vector<types::global_dof_index> mine;
        for (const auto &cell : dh.active_cell_iterators())
          if (cell->is_locally_owned() && (*changed)[cell->active_cell_index()])
            for (const auto v : cell->vertex_indices())
              rows_of_vertex(cell->vertex_index(v), [&](const types::global_dof_index j, double) { mine.push_back(j); });
        if (pd.distributed())
          for (const auto &part : Utilities::MPI::all_gather(comm, mine))
            patch.insert(part.begin(), part.end());
        else
          patch.insert(mine.begin(), mine.end());
      }

    // This rank's share: the columns of its tied particles (global index, the number of entries,
    // then per entry the dof and grad N_a(x_k)), and partial right-hand sides per dof (skip flag,
    // dim values).
    std::vector<double> columns, partial;
    std::vector<long>   column_of(nt, -1); // tied particle -> its column among this rank's
    long                n_mine = 0;
    std::map<types::global_dof_index, std::array<double, 1 + dim>> rows_here;
    for (std::size_t k = 0; k < nt; ++k)
      {
        const auto i      = tied_index[k];
        bool       unknown = !changed;
        for (std::size_t q = 0; q < nv && !unknown; ++q)
          condensed(dofs[k * n_cell_dofs + vertex_dofs[q]],
                    [&](const types::global_dof_index j, double) { unknown = unknown || patch.count(j) > 0; });
        std::size_t count = 0;
        if (unknown)
          {
            column_of[k] = n_mine++;
            columns.push_back(static_cast<double>(pd.global_index(i)));
            count = columns.size();
            columns.push_back(0);
          }
        for (std::size_t q = 0; q < nv; ++q)
          {
            const std::size_t m = k * n_cell_dofs + vertex_dofs[q];
            condensed(dofs[m], [&](const types::global_dof_index j, const double c) {
              auto &row = rows_here[j];
              if (one_sided[i] > 0)
                row[0] = 1;
              for (unsigned int d = 0; d < dim; ++d)
                row[1 + d] += c * (shape[m] * G[3 * i + d] - weight[k] * gradient[m * dim + d]);
              if (!unknown)
                return;
              columns.push_back(static_cast<double>(j));
              for (unsigned int d = 0; d < dim; ++d)
                columns.push_back(c * gradient[m * dim + d]);
              columns[count] += 1;
            });
          }
      }
    // - int over the PD cells of grad N_a (2-point Gauss is exact for the Q1 gradient), at every
    // node row of this rank's PD cells (whether it is a row is known once all columns are in). A
    // PD cell has no dofs of its own (FE_Nothing): a vertex's dof is the one its element cells
    // (owned or ghost: the ghost layer holds every cell at an owned cell's vertex) give it.
    {
      FEValues<dim> values(fe.get_mapping(), element, QGauss<dim>(2), update_gradients | update_JxW_values);
      for (const auto &cell : dh.active_cell_iterators())
        {
          if (!cell->is_locally_owned() || region.fe_cell.empty() || region.fe_cell[cell->active_cell_index()])
            continue;
          values.reinit(typename Triangulation<dim>::cell_iterator(cell)); // geometry only
          for (const auto v : cell->vertex_indices())
            {
              const unsigned int q = element.component_to_system_index(0, v);
              rows_of_vertex(cell->vertex_index(v), [&](const types::global_dof_index j, const double c) {
                auto &row = rows_here[j];
                for (const auto p : values.quadrature_point_indices())
                  {
                    const auto g = values.shape_grad_component(q, p, 0);
                    for (unsigned int d = 0; d < dim; ++d)
                      row[1 + d] -= c * g[d] * values.JxW(p);
                  }
              });
            }
        }
    }

    // Every rank's columns, in rank order; the rows are the dofs they reach.
    std::vector<std::vector<double>> all_columns{columns};
    if (pd.distributed())
      all_columns = Utilities::MPI::all_gather(comm, columns);
    // Walk a rank's columns: fn(column offset of the entries, number of entries).
    auto for_each_column = [](const std::vector<double> &c, const auto &fn) {
      for (std::size_t o = 0; o + 1 < c.size();)
        {
          const auto n = static_cast<std::size_t>(c[o + 1]);
          fn(o + 2, n);
          o += 2 + n * (1 + dim);
        }
    };
    std::map<types::global_dof_index, int> row; // dof -> row, in dof order
    std::size_t                            n_columns = 0, first_column = 0;
    const unsigned int                     me = Utilities::MPI::this_mpi_process(comm);
    for (unsigned int r = 0; r < all_columns.size(); ++r)
      {
        if (r == me)
          first_column = n_columns;
        for_each_column(all_columns[r], [&](const std::size_t o, const std::size_t n) {
          ++n_columns;
          for (std::size_t e = 0; e < n; ++e)
            row.emplace(static_cast<types::global_dof_index>(all_columns[r][o + e * (1 + dim)]), 0);
        });
      }
    {
      int next = 0;
      for (auto &[dof, index] : row)
        index = next++;
    }
    // Every rank's partial right-hand sides of those rows.
    for (const auto &[dof, part] : rows_here)
      if (row.count(dof))
        {
          partial.push_back(static_cast<double>(dof));
          partial.insert(partial.end(), part.begin(), part.end());
        }
    std::vector<std::vector<double>> all_partial{partial};
    if (pd.distributed())
      all_partial = Utilities::MPI::all_gather(comm, partial);
    const std::size_t            n_rows = row.size();
    if (n_columns == 0) // no changed cell reaches a tied particle: every weight stays
      {
        corr.rows = corr.columns = 0, corr.residual = 0, corr.iterations = 0;
        return;
      }
    std::vector<Eigen::Vector3d> r(n_rows, Eigen::Vector3d::Zero());
    std::vector<std::uint8_t>    skip(n_rows, 0);
    for (const auto &part : all_partial)
      for (std::size_t o = 0; o + 2 + dim <= part.size(); o += 2 + dim)
        if (const auto it = row.find(static_cast<types::global_dof_index>(part[o])); it != row.end())
          {
            if (part[o + 1] > 0)
              skip[it->second] = 1;
            for (unsigned int d = 0; d < dim; ++d)
              r[it->second][d] += part[o + 2 + d];
          }
    std::vector<Eigen::Triplet<double>> entries;
    {
      int column = 0;
      for (const auto &c : all_columns)
        for_each_column(c, [&](const std::size_t o, const std::size_t n) {
          for (std::size_t e = 0; e < n; ++e)
            {
              const std::size_t at = o + e * (1 + dim);
              const int         a  = row.at(static_cast<types::global_dof_index>(c[at]));
              if (!skip[a])
                for (unsigned int d = 0; d < dim; ++d)
                  entries.emplace_back(static_cast<int>(dim * a + d), column, c[at + 1 + d]);
            }
          ++column;
        });
    }
    Eigen::SparseMatrix<double> B(static_cast<int>(dim * n_rows), static_cast<int>(n_columns));
    B.setFromTriplets(entries.begin(), entries.end());
    Eigen::VectorXd rhs(dim * n_rows);
    for (std::size_t a = 0; a < n_rows; ++a)
      for (unsigned int d = 0; d < dim; ++d)
        rhs[dim * a + d] = skip[a] ? 0.0 : r[a][d];
    // B is rank-deficient (sum_a N_a = 1 makes B^T vanish on a constant lambda, and a few
    // patterns of the layer's edge add to that), so r is matched in the least-squares sense:
    // CGLS from dw = 0 (Eigen's LeastSquaresConjugateGradient) stays in the range of B^T and
    // converges to the least-norm least-squares dw; the unmatched part is reported as the residual.
    Eigen::LeastSquaresConjugateGradient<Eigen::SparseMatrix<double>> cgls;
    cgls.setTolerance(1e-12);
    cgls.setMaxIterations(5000);
    cgls.compute(B);
    Eigen::VectorXd dw = cgls.solve(rhs);
    corr.iterations    = static_cast<unsigned int>(cgls.iterations());
    corr.rows     = n_rows;
    corr.columns  = n_columns;
    corr.residual = rhs.norm() > 0 ? (B * dw - rhs).norm() / rhs.norm() : 0.0;
    // A solve that ends worse than no correction (CGLS lost its way: seen after a growth of the
    // plate impact's core, residual 1.03 and corrections of 4e10 volumes after 5000 iterations)
    // is dropped: the weights stay as they were (the same decision on every rank: every rank
    // solves the same gathered system).
    if (!(corr.residual <= 1.0) || !dw.allFinite())
      {
        dw.setZero();
        corr.residual = 1.0;
      }
    // w = beta V + dw, the correction dw kept with the particle (a state field of the particle
    // system: a checkpoint restores it, and w from it, bit for bit).
    auto  &correction = pd.weight_corrections();
    double largest    = 0;
    for (std::size_t k = 0; k < nt; ++k)
      {
        const auto i = tied_index[k];
        if (column_of[k] >= 0)
          correction[i] += dw[static_cast<Eigen::Index>(first_column + static_cast<std::size_t>(column_of[k]))];
        weight[k] = region.beta[i] * pd.particles().volume[i] + correction[i];
        largest   = std::max(largest, std::abs(correction[i]) / pd.particles().volume[i]);
      }
    corr.max_change = Utilities::MPI::max(largest, comm);
  }

  template <int dim>
  void
  CoupledSystem<dim>::interpolate_tied()
  {
    const auto &u = fe.displacement();
    const auto &v = fe.velocity();
    for (std::size_t k = 0; k < tied_index.size(); ++k)
      {
        double uk[3] = {0, 0, 0}, vk[3] = {0, 0, 0};
        for (unsigned int m = 0; m < n_cell_dofs; ++m)
          {
            const auto   g = dofs[k * n_cell_dofs + m];
            const double N = shape[k * n_cell_dofs + m];
            uk[component[m]] += N * u[g];
            vk[component[m]] += N * v[g];
          }
        const auto i = tied_index[k];
        for (int d = 0; d < 3; ++d)
          pd.u[d][i] = uk[d], pd.v[d][i] = vk[d];
      }
  }

  template <int dim>
  void
  CoupledSystem<dim>::sync_tied()
  {
    interpolate_tied();
    pd.update_ghosts();
  }

  template <int dim>
  Eigen::Matrix3d
  CoupledSystem<dim>::interpolated_deformation_gradient(const std::size_t k) const
  {
    Eigen::Matrix3d   F = Eigen::Matrix3d::Identity();
    const std::size_t o = k * n_cell_dofs;
    for (unsigned int m = 0; m < n_cell_dofs; ++m)
      for (unsigned int d = 0; d < dim; ++d)
        F(component[m], d) += fe.displacement()[dofs[o + m]] * gradient[(o + m) * dim + d];
    return F;
  }

  template <int dim>
  Eigen::Vector3d
  CoupledSystem<dim>::interpolated_displacement(const std::size_t k) const
  {
    Eigen::Vector3d out = Eigen::Vector3d::Zero();
    for (unsigned int m = 0; m < n_cell_dofs; ++m)
      out[component[m]] += shape[k * n_cell_dofs + m] * fe.displacement()[dofs[k * n_cell_dofs + m]];
    return out;
  }

  template <int dim>
  void
  CoupledSystem<dim>::gather_tied_forces()
  {
    // f_a += N_a(x_i) f_i (the tie) + beta_i V_i sigma_h(x_i) grad N_a(x_i) (the FE energy taken
    // out at the particle: minus the gradient of -beta_i V_i W_FE(eps_h(x_i))).
    auto &f = fe.coupling_force();
    f       = 0.0;
    const auto &u = fe.displacement();
    fe_subtracted = 0;
    for (std::size_t k = 0; k < tied_index.size(); ++k)
      {
        const auto          i = tied_index[k];
        Tensor<2, dim>      grad_u;
        const std::size_t   o = k * n_cell_dofs;
        for (unsigned int m = 0; m < n_cell_dofs; ++m)
          for (unsigned int d = 0; d < dim; ++d)
            grad_u[component[m]][d] += u[dofs[o + m]] * gradient[(o + m) * dim + d];
        const SymmetricTensor<2, dim> eps   = symmetrize(grad_u);
        SymmetricTensor<2, dim>       sigma = 2.0 * mu[k] * eps;
        for (unsigned int d = 0; d < dim; ++d)
          sigma[d][d] += lambda[k] * trace(eps);
        fe_subtracted += 0.5 * weight[k] * (sigma * eps);
        for (unsigned int m = 0; m < n_cell_dofs; ++m)
          {
            double s = 0;
            for (unsigned int d = 0; d < dim; ++d)
              s += sigma[component[m]][d] * gradient[(o + m) * dim + d];
            f[dofs[o + m]] += shape[o + m] * pd.f[component[m]][i] + weight[k] * s;
          }
      }
    // A hanging dof's share goes to its masters, u_h = sum_j c_hj u_j: f_j += c_hj f_h (this
    // rank's contributions, before they are summed over the ranks; the masters of a hanging dof
    // of an owned cell are locally relevant).
    for (const auto &[h, masters] : hanging)
      {
        const double share = f[h];
        f[h]               = 0;
        for (const auto &[j, c] : masters)
          f[j] += c * share;
      }
    f.compress(VectorOperation::add);
  }

  template <int dim>
  double
  CoupledSystem<dim>::stable_time_step() const
  {
    return std::min(fe.stable_time_step(), pd.stable_time_step());
  }

  template <int dim>
  void
  CoupledSystem<dim>::kick(const double h)
  {
    fe.kick(h);
    pd.kick(h);
  }

  template <int dim>
  void
  CoupledSystem<dim>::apply_kinematic_conditions(const double t, const double dt)
  {
    fe.apply_kinematic_conditions(t, dt);
    pd.apply_kinematic_conditions(t, dt);
  }

  template <int dim>
  void
  CoupledSystem<dim>::drift(const double dt)
  {
    fe.drift(dt);
    pd.drift(dt);
  }

  template <int dim>
  void
  CoupledSystem<dim>::update_ghosts()
  {
    // The FE ghosts first: the owned tied particles read them; the particle halo then carries the
    // tied particles' new u and v to the ranks that hold them as ghosts.
    fe.update_ghosts();
    // v at hanging dofs: the kick leaves it (no mass there) until the far field's finish_step.
    if (any_hanging) // collective: distribute imports the masters' ghost values
      fe.get_hanging_constraints().distribute(fe.velocity());
    if (pd.distributed())
      fe.velocity().update_ghost_values();
    const auto start = std::chrono::steady_clock::now();
    interpolate_tied();
    times.tie += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    pd.update_ghosts();
    tied_current = true;
  }

  template <int dim>
  void
  CoupledSystem<dim>::compute_accelerations(const double t)
  {
    using clock  = std::chrono::steady_clock;
    auto seconds = [](const clock::time_point a, const clock::time_point b) {
      return std::chrono::duration<double>(b - a).count();
    };
    // The integrator calls update_ghosts after each drift; a direct call (the first evaluation,
    // or a test that set the FE field) interpolates here.
    if (!tied_current)
      update_ghosts();
    tied_current  = false;
    const auto t1 = clock::now();
    pd.compute_accelerations(t);
    const auto t2 = clock::now();
    gather_tied_forces();
    const auto t3 = clock::now();
    fe.compute_accelerations(t);
    const auto t4 = clock::now();
    times.tie += seconds(t2, t3); // update_ghosts books the interpolation
    times.pd += seconds(t1, t2);
    times.fe += seconds(t3, t4);
  }

  template <int dim>
  void
  CoupledSystem<dim>::resume(const double t, const bool far_field)
  {
    gather_tied_forces();
    if (far_field)
      fe.compute_accelerations(t);
  }

  template <int dim>
  void
  CoupledSystem<dim>::finish_step(const double t, const double dt)
  {
    fe.finish_step(t, dt);
    pd.finish_step(t, dt);
  }

  template <int dim>
  bool
  CoupledSystem<dim>::state_is_finite() const
  {
    return fe.state_is_finite() && pd.state_is_finite();
  }

  template <int dim>
  time::Energies
  CoupledSystem<dim>::energies() const
  {
    const auto     a = fe.energies(), b = pd.energies();
    time::Energies e;
    e.kinetic        = a.kinetic + b.kinetic;
    e.strain         = a.strain - Utilities::MPI::sum(fe_subtracted, comm) + b.strain;
    e.external_work  = a.external_work + b.external_work;
    e.work_magnitude = a.work_magnitude + b.work_magnitude;
    e.dissipated     = a.dissipated + b.dissipated;
    return e;
  }

  template BlendedRegion fill_blended_region<2>(const Triangulation<2> &, const Blending &, double, double, int,
                                                double);
  template BlendedRegion fill_blended_region<3>(const Triangulation<3> &, const Blending &, double, double, int,
                                                double);
  template class CoupledSystem<2>;
  template class CoupledSystem<3>;
} // namespace shard::coupling
