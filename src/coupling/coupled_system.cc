#include <shard/coupling/coupled_system.h>
#include <shard/io/mesh.h>

#include <deal.II/base/quadrature.h>
#include <deal.II/fe/fe_values.h>
#include <deal.II/base/quadrature_lib.h>
#include <deal.II/base/symmetric_tensor.h>

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/Sparse>

#include <algorithm>
#include <chrono>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <stdexcept>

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

  template <int dim>
  BlendedRegion
  fill_blended_region(const Triangulation<dim> &tria, const Blending &blending, const double dx,
                      const double thickness, const int body, const double skirt)
  {
    BlendedRegion r;
    r.blending = blending;
    const std::array<double, 3> lo = io::lower_corner<dim>(tria);
    const double          t = dim == 2 ? thickness : 1.0;
    std::set<std::array<long long, 3>> taken;
    r.cell_in_layer.assign(tria.n_active_cells(), 0);
    for (const auto &cell : tria.active_cell_iterators())
      {
        bool in_layer = false;
        for (const auto v : cell->vertex_indices())
          in_layer = in_layer || blending.beta(to_eigen<dim>(cell->vertex(v))) < 1;
        r.cell_in_layer[cell->active_cell_index()] = in_layer ? 1 : 0;
        // Lattice points of the cell (centred lattice from the mesh's lower corner).
        std::vector<std::array<long long, 3>> mine;
        for (const auto &index : io::lattice_points_in_cell<dim>(cell, lo.data(), dx, 0.5))
          if (taken.count(index) == 0)
            mine.push_back(index);
        for (const auto &index : mine)
          taken.insert(index);
        const double volume = cell->measure() * t;
        const double share  = mine.empty() ? 0.0 : volume / static_cast<double>(mine.size());
        for (const auto &index : mine)
            {
              Eigen::Vector3d x = Eigen::Vector3d::Zero();
              for (unsigned int d = 0; d < dim; ++d)
                x[d] = lo[d] + (index[d] + 0.5) * dx;
              // beta > 0, or within `skirt` (a horizon) of beta > 0: the skirt (beta = 0: no mass, no
              // energy) completes the families of the particles that carry energy, so that their
              // force under a uniform stress is the layer's sigma grad beta and nothing else.
              const double b = blending.beta(x);
              if (!(b > 0) && blending.distance(x) >= blending.width + skirt)
                continue;
              r.particles.add(x, share, body, static_cast<int>(cell->material_id()));
              r.host_cell.push_back(cell->active_cell_index());
              r.beta.push_back(b);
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
  {
    if (Utilities::MPI::n_mpi_processes(tria.get_communicator()) > 1 || pd.distributed())
      throw std::invalid_argument("coupled model: one MPI rank only for now");
    const auto &dof_handler = fe.get_dof_handler();
    const auto &fe_sys      = dof_handler.get_fe();
    if (fe_sys.degree != 1)
      throw std::invalid_argument("coupled model: the tie lumps particle mass with Q1 shape functions; "
                                  "set 'Finite elements/degree = 1'");
    if (region.host_cell.size() != pd.size())
      throw std::invalid_argument("coupled model: the particle system does not hold the blended region");
    n_cell_dofs = fe_sys.n_dofs_per_cell();
    component.resize(n_cell_dofs);
    for (unsigned int k = 0; k < n_cell_dofs; ++k)
      component[k] = fe_sys.system_to_component_index(k).first;

    std::vector<typename DoFHandler<dim>::active_cell_iterator> by_index(tria.n_active_cells());
    for (const auto &cell : dof_handler.active_cell_iterators())
      by_index[cell->active_cell_index()] = cell;
    std::map<unsigned int, std::vector<std::int32_t>> per_cell;
    for (std::size_t i = 0; i < pd.size(); ++i)
      {
        if (pd.is_tied(i) != (region.tied[i] != 0))
          throw std::invalid_argument("coupled model: the particle system's tied flags differ from the region's");
        if (pd.is_tied(i))
          per_cell[region.host_cell[i]].push_back(static_cast<std::int32_t>(i));
      }

    std::vector<types::global_dof_index> cell_dofs(n_cell_dofs);
    for (const auto &[index, particles] : per_cell)
      {
        const auto             &cell = by_index[index];
        std::vector<Point<dim>> unit(particles.size());
        for (std::size_t m = 0; m < particles.size(); ++m)
          {
            Point<dim>            x;
            const Eigen::Vector3d y = pd.particles().position(particles[m]);
            for (unsigned int d = 0; d < dim; ++d)
              x[d] = y[d];
            unit[m] = fe.get_mapping().transform_real_to_unit_cell(cell, x);
          }
        FEValues<dim> values(fe.get_mapping(), fe_sys, Quadrature<dim>(unit), update_values | update_gradients);
        values.reinit(cell);
        cell->get_dof_indices(cell_dofs);
        // A hanging node would take the tie's force without passing it on to its masters.
        for (const auto g : cell_dofs)
          if (fe.get_hanging_constraints().is_constrained(g))
            throw std::invalid_argument("coupled model: a cell with tied particles has a hanging node; refine the "
                                        "mesh so that the refinement boundary lies outside the blended region and "
                                        "its skirt");
        const auto &material = fe.elastic_material(cell->material_id());
        for (std::size_t m = 0; m < particles.size(); ++m)
          {
            const auto i = particles[m];
            tied_index.push_back(i);
            weight.push_back(region.beta[i] * pd.particles().volume[i]);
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
    if (consistent && !tied_index.empty())
      {
        const auto start = std::chrono::steady_clock::now();
        correct_subtraction_weights(region);
        times.correction = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      }
    interpolate_tied();
  }

  // ---------------------------------------------------------------------------------------------
  // Consistent subtraction weights. Under a uniform stress sigma (affine u, every particle with
  // beta > 0 has its full family, so F_k is exact and P_k = sigma), the nodal force of node a is
  //   -sigma . ( int_FE grad N_a + b_a - sum_k w_k grad N_a(x_k) ),
  //   b_a = sum_k beta_k V_k dF_k/du_a = sum_k beta_k V_k sum_j c_kj (t_j N_a(x_j) - t_k N_a(x_k))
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
  template <int dim>
  void
  CoupledSystem<dim>::correct_subtraction_weights(const BlendedRegion &region)
  {
    const std::size_t nt = tied_index.size();
    std::vector<std::int32_t> tied_pos(pd.size(), -1);
    for (std::size_t k = 0; k < nt; ++k)
      tied_pos[tied_index[k]] = static_cast<std::int32_t>(k);
    // Scalar nodes: the component-0 dof of each vertex.
    std::vector<unsigned int> vertex_dofs;
    for (unsigned int m = 0; m < n_cell_dofs; ++m)
      if (component[m] == 0)
        vertex_dofs.push_back(m);
    const std::size_t nv = vertex_dofs.size();
    std::map<types::global_dof_index, int> row;
    std::vector<int>                       node(nt * nv);
    for (std::size_t k = 0; k < nt; ++k)
      for (std::size_t q = 0; q < nv; ++q)
        node[k * nv + q] = row.emplace(dofs[k * n_cell_dofs + vertex_dofs[q]], static_cast<int>(row.size())).first->second;
    const std::size_t n_rows = row.size();
    auto N = [&](const std::size_t k, const std::size_t q) { return shape[k * n_cell_dofs + vertex_dofs[q]]; };
    auto dN = [&](const std::size_t k, const std::size_t q, const unsigned int d) {
      return gradient[(k * n_cell_dofs + vertex_dofs[q]) * dim + d];
    };

    std::vector<Eigen::Vector3d> r(n_rows, Eigen::Vector3d::Zero());
    // Rows that a particle with a one-sided family (a free surface within its horizon: the first
    // moment sum_j c_ij does not vanish) reaches get no equation: the PD surface effect is not a
    // blending error, and chasing it with weights stiffens the layer unevenly (it doubled the
    // V3 reflection in the 4 mm bar).
    std::vector<std::uint8_t> skip(n_rows, 0);
    const double              delta = pd.settings().delta;
    // b_a from the PD gradient weights of every particle that carries energy.
    for (std::size_t i = 0; i < pd.size(); ++i)
      {
        const double s = region.beta[i] * pd.particles().volume[i];
        if (!(s > 0))
          continue;
        Eigen::Vector3d csum = Eigen::Vector3d::Zero();
        pd.for_each_gradient_weight(i, [&](const std::size_t j, const Eigen::Vector3d &c) {
          csum += c;
          if (const auto kj = tied_pos[j]; kj >= 0)
            for (std::size_t q = 0; q < nv; ++q)
              r[node[kj * nv + q]] += s * N(kj, q) * c;
        });
        if (const auto ki = tied_pos[i]; ki >= 0)
          for (std::size_t q = 0; q < nv; ++q)
            r[node[ki * nv + q]] -= s * N(ki, q) * csum;
        if (csum.norm() * delta > 1e-8)
          pd.for_each_gradient_weight(i, [&](const std::size_t j, const Eigen::Vector3d &) {
            if (const auto kj = tied_pos[j]; kj >= 0)
              for (std::size_t q = 0; q < nv; ++q)
                skip[node[kj * nv + q]] = 1;
          });
      }
    // - int over the PD cells of grad N_a (2-point Gauss is exact for the Q1 gradient).
    {
      const auto   &dh = fe.get_dof_handler();
      FEValues<dim> values(fe.get_mapping(), dh.get_fe(), QGauss<dim>(2), update_gradients | update_JxW_values);
      std::vector<types::global_dof_index> cell_dofs(n_cell_dofs);
      for (const auto &cell : dh.active_cell_iterators())
        {
          if (region.fe_cell.empty() || region.fe_cell[cell->active_cell_index()])
            continue;
          cell->get_dof_indices(cell_dofs);
          values.reinit(cell);
          for (const auto q : vertex_dofs)
            if (const auto it = row.find(cell_dofs[q]); it != row.end())
              for (const auto p : values.quadrature_point_indices())
                {
                  const auto g = values.shape_grad_component(q, p, 0);
                  for (unsigned int d = 0; d < dim; ++d)
                    r[it->second][d] -= g[d] * values.JxW(p);
                }
        }
    }
    // - the present weights' share, and B.
    std::vector<Eigen::Triplet<double>> entries;
    entries.reserve(nt * nv * dim);
    for (std::size_t k = 0; k < nt; ++k)
      for (std::size_t q = 0; q < nv; ++q)
        for (unsigned int d = 0; d < dim; ++d)
          {
            r[node[k * nv + q]][d] -= weight[k] * dN(k, q, d);
            if (!skip[node[k * nv + q]])
              entries.emplace_back(static_cast<int>(dim * node[k * nv + q] + d), static_cast<int>(k), dN(k, q, d));
          }
    Eigen::SparseMatrix<double> B(static_cast<int>(dim * n_rows), static_cast<int>(nt));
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
    const Eigen::VectorXd dw = cgls.solve(rhs);
    corr.iterations          = static_cast<unsigned int>(cgls.iterations());
    corr.rows     = n_rows;
    corr.residual = rhs.norm() > 0 ? (B * dw - rhs).norm() / rhs.norm() : 0.0;
    for (std::size_t k = 0; k < nt; ++k)
      {
        weight[k] += dw[static_cast<Eigen::Index>(k)];
        corr.max_change = std::max(corr.max_change, std::abs(dw[static_cast<Eigen::Index>(k)]) /
                                                      pd.particles().volume[tied_index[k]]);
      }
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
    fe.update_ghosts();
    pd.update_ghosts();
  }

  template <int dim>
  void
  CoupledSystem<dim>::compute_accelerations(const double t)
  {
    using clock  = std::chrono::steady_clock;
    auto seconds = [](const clock::time_point a, const clock::time_point b) {
      return std::chrono::duration<double>(b - a).count();
    };
    const auto t0 = clock::now();
    interpolate_tied();
    const auto t1 = clock::now();
    pd.compute_accelerations(t);
    const auto t2 = clock::now();
    gather_tied_forces();
    const auto t3 = clock::now();
    fe.compute_accelerations(t);
    const auto t4 = clock::now();
    times.tie += seconds(t0, t1) + seconds(t2, t3);
    times.pd += seconds(t1, t2);
    times.fe += seconds(t3, t4);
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
    e.strain         = a.strain - fe_subtracted + b.strain;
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
