#include <shard/fem/elastic_operator.h>

#include <deal.II/base/quadrature_lib.h>
#include <deal.II/dofs/dof_handler.h>
#include <deal.II/dofs/dof_tools.h>
#include <deal.II/fe/fe_values.h>
#include <deal.II/lac/dynamic_sparsity_pattern.h>
#include <deal.II/lac/sparsity_tools.h>
#include <deal.II/lac/trilinos_sparse_matrix.h>
#include <deal.II/matrix_free/fe_evaluation.h>
#include <deal.II/matrix_free/matrix_free.h>

#include <cmath>
#include <map>

namespace shard::fem
{
  using namespace dealii;

  namespace
  {
    template <int dim, int degree>
    class MatrixFreeElasticOperator : public ElasticOperator
    {
    public:
      MatrixFreeElasticOperator(const MatrixFree<dim, double> &mf_, const LameOfCell<dim> &lame,
                                const PointWeight<dim> &weight)
        : mf(mf_)
      {
        if (weight)
          {
            // The weight at every quadrature point of every batch with elements (unused lanes
            // repeat lane 0). With cell roles (hp, index 1 = FE_Nothing) only index-0 batches.
            n_q = Utilities::pow(degree + 1, dim);
            weights.resize(mf.n_cell_batches() * n_q);
            for (unsigned int b = 0; b < mf.n_cell_batches(); ++b)
              {
                if (!has_elements(mf, b))
                  continue;
                FEEvaluation<dim, degree, degree + 1, dim, double> phi(mf, std::make_pair(b, b + 1));
                phi.reinit(b);
                for (unsigned int q = 0; q < n_q; ++q)
                  {
                    const auto x = phi.quadrature_point(q);
                    for (unsigned int lane = 0; lane < VectorizedArray<double>::size(); ++lane)
                      {
                        const unsigned int l = lane < mf.n_active_entries_per_cell_batch(b) ? lane : 0;
                        Point<dim>         p;
                        for (unsigned int d = 0; d < dim; ++d)
                          p[d] = x[d][l];
                        weights[b * n_q + q][lane] = weight(mf.get_cell_iterator(b, l)->active_cell_index(), p);
                      }
                  }
              }
          }
        const unsigned int n_batches = mf.n_cell_batches();
        lambda.resize(n_batches);
        mu.resize(n_batches);
        for (unsigned int b = 0; b < n_batches; ++b)
          for (unsigned int lane = 0; lane < VectorizedArray<double>::size(); ++lane)
            {
              // Unused lanes of the last batch repeat lane 0 so the arithmetic stays finite.
              const unsigned int l = lane < mf.n_active_entries_per_cell_batch(b) ? lane : 0;
              const Lame         c = lame(mf.get_cell_iterator(b, l)->material_id());
              lambda[b][lane]      = c.lambda;
              mu[b][lane]          = c.mu;
            }
      }

      void
      apply(VectorType &dst, const VectorType &src) const override
      {
        mf.cell_loop(&MatrixFreeElasticOperator::local_apply, this, dst, src, true);
      }

      std::string
      name() const override
      {
        return "matrix-free";
      }

    private:
      const MatrixFree<dim, double>          &mf;
      AlignedVector<VectorizedArray<double>> lambda;
      AlignedVector<VectorizedArray<double>> mu;
      AlignedVector<VectorizedArray<double>> weights; ///< per batch and quadrature point (empty: 1)
      unsigned int                           n_q = 0;

      /// Whether batch b has elements (FE_Q; not FE_Nothing, active fe index 1 with cell roles).
      static bool
      has_elements(const MatrixFree<dim, double> &mf, const unsigned int b)
      {
        return mf.get_cell_active_fe_index(std::make_pair(b, b + 1)) == 0;
      }

      void
      local_apply(const MatrixFree<dim, double> &data, VectorType &dst, const VectorType &src,
                  const std::pair<unsigned int, unsigned int> &range) const
      {
        // A range holds one active fe index; cells without elements contribute nothing.
        if (data.get_cell_active_fe_index(range) != 0)
          return;
        FEEvaluation<dim, degree, degree + 1, dim, double> phi(data, range);
        for (unsigned int batch = range.first; batch < range.second; ++batch)
          {
            phi.reinit(batch);
            phi.gather_evaluate(src, EvaluationFlags::gradients);
            const VectorizedArray<double> l = lambda[batch];
            const VectorizedArray<double> m2 = 2.0 * mu[batch];
            for (const unsigned int q : phi.quadrature_point_indices())
              {
                SymmetricTensor<2, dim, VectorizedArray<double>> eps = phi.get_symmetric_gradient(q);
                if (!weights.empty())
                  eps *= weights[batch * n_q + q];
                const VectorizedArray<double> l_tr = l * trace(eps);
                eps *= m2;
                for (unsigned int d = 0; d < dim; ++d)
                  eps[d][d] += l_tr;
                phi.submit_symmetric_gradient(eps, q);
              }
            phi.integrate_scatter(EvaluationFlags::gradients, dst);
          }
      }
    };

    template <int dim>
    class AssembledElasticOperator : public ElasticOperator
    {
    public:
      AssembledElasticOperator(const MatrixFree<dim, double> &mf, const AffineConstraints<double> &constraints_,
                               const LameOfCell<dim> &lame, const PointWeight<dim> &weight)
        : constraints(constraints_)
      {
        const DoFHandler<dim> &dof_handler = mf.get_dof_handler();
        const MPI_Comm         comm        = dof_handler.get_communicator();
        const IndexSet        &owned       = dof_handler.locally_owned_dofs();
        const IndexSet         relevant    = DoFTools::extract_locally_relevant_dofs(dof_handler);
        // No dofs at all (every cell left to the particles): K = 0, nothing to assemble (the
        // sparsity exchange cannot partition an empty index space).
        empty = dof_handler.n_dofs() == 0;
        if (empty)
          return;

        DynamicSparsityPattern dsp(relevant);
        DoFTools::make_sparsity_pattern(dof_handler, dsp, constraints, false);
        SparsityTools::distribute_sparsity_pattern(dsp, owned, comm, relevant);
        matrix.reinit(owned, owned, dsp, comm);

        const auto   &fe = dof_handler.get_fe(0);
        FEValues<dim> fe_values(*mf.get_mapping_info().mapping, fe, QGauss<dim>(fe.degree + 1),
                                update_gradients | update_JxW_values | update_quadrature_points);
        FullMatrix<double> K_weighted(fe.n_dofs_per_cell(), fe.n_dofs_per_cell());
        std::vector<types::global_dof_index>                 dofs(fe.n_dofs_per_cell());
        std::map<std::vector<long long>, FullMatrix<double>> cache;
        for (const auto &cell : dof_handler.active_cell_iterators())
          if (cell->is_locally_owned() && cell->active_fe_index() == 0) // index 1: FE_Nothing
            {
              cell->get_dof_indices(dofs);
              if (weight)
                {
                  // Weighted cells differ from their translates: no cache.
                  fe_values.reinit(cell);
                  cell_stiffness(fe_values, lame(cell->material_id()), K_weighted, weight);
                  constraints.distribute_local_to_global(K_weighted, dofs, matrix);
                  continue;
                }
              auto [it, is_new] = cache.try_emplace(cell_shape_key(cell));
              if (is_new)
                {
                  it->second.reinit(fe.n_dofs_per_cell(), fe.n_dofs_per_cell());
                  fe_values.reinit(cell);
                  cell_stiffness(fe_values, lame(cell->material_id()), it->second);
                }
              constraints.distribute_local_to_global(it->second, dofs, matrix);
            }
        matrix.compress(VectorOperation::add);
      }

      void
      apply(VectorType &dst, const VectorType &src) const override
      {
        if (empty)
          {
            dst = 0;
            return;
          }
        matrix.vmult(dst, src);
        constraints.set_zero(dst);
      }

      std::string
      name() const override
      {
        return "assembled";
      }

    private:
      const AffineConstraints<double> &constraints;
      TrilinosWrappers::SparseMatrix   matrix;
      bool                             empty = false;
    };
  } // namespace

  template <int dim>
  void
  cell_stiffness(const FEValues<dim, dim> &fe_values, const Lame &lame, FullMatrix<double> &K_e,
                 const PointWeight<dim> &weight)
  {
    const auto        &fe = fe_values.get_fe();
    const unsigned int n  = fe.n_dofs_per_cell();
    K_e                   = 0;
    std::vector<unsigned int>   component(n);
    std::vector<Tensor<1, dim>> grad(n);
    for (unsigned int i = 0; i < n; ++i)
      component[i] = fe.system_to_component_index(i).first;
    for (const unsigned int q : fe_values.quadrature_point_indices())
      {
        const double JxW =
          fe_values.JxW(q) *
          (weight ? weight(fe_values.get_cell()->active_cell_index(), fe_values.quadrature_point(q)) : 1.0);
        for (unsigned int i = 0; i < n; ++i)
          grad[i] = fe_values.shape_grad_component(i, q, component[i]);
        for (unsigned int i = 0; i < n; ++i)
          {
            const unsigned int    ci = component[i];
            const Tensor<1, dim> &gi = grad[i];
            for (unsigned int j = 0; j < n; ++j)
              {
                const unsigned int    cj = component[j];
                const Tensor<1, dim> &gj = grad[j];
                // K_ij = int lambda d_ci N_i d_cj N_j + mu (d_cj N_i d_ci N_j + delta_ij grad N_i . grad N_j)
                double v = lame.lambda * gi[ci] * gj[cj] + lame.mu * gi[cj] * gj[ci];
                if (ci == cj)
                  v += lame.mu * (gi * gj);
                K_e(i, j) += v * JxW;
              }
          }
      }
  }

  template <int dim>
  std::unique_ptr<ElasticOperator>
  make_matrix_free_operator(const MatrixFree<dim, double> &mf, const LameOfCell<dim> &lame,
                            const PointWeight<dim> &weight)
  {
    const unsigned int degree = mf.get_dof_handler().get_fe(0).degree;
    if (degree == 1)
      return std::make_unique<MatrixFreeElasticOperator<dim, 1>>(mf, lame, weight);
    if (degree == 2)
      return std::make_unique<MatrixFreeElasticOperator<dim, 2>>(mf, lame, weight);
    throw std::invalid_argument("matrix-free elastic operator: degree must be 1 or 2");
  }

  template <int dim>
  std::unique_ptr<ElasticOperator>
  make_assembled_operator(const MatrixFree<dim, double> &mf, const AffineConstraints<double> &constraints,
                          const LameOfCell<dim> &lame, const PointWeight<dim> &weight)
  {
    return std::make_unique<AssembledElasticOperator<dim>>(mf, constraints, lame, weight);
  }

  template <typename CellIterator>
  std::vector<long long>
  cell_shape_key(const CellIterator &cell)
  {
    constexpr int          dim   = CellIterator::AccessorType::dimension;
    const double           scale = cell->diameter();
    std::vector<long long> key{static_cast<long long>(cell->material_id())};
    for (const auto v : cell->vertex_indices())
      for (unsigned int d = 0; d < dim; ++d)
        key.push_back(std::llround((cell->vertex(v)[d] - cell->vertex(0)[d]) / scale * 1e9));
    key.push_back(std::llround(std::log(scale) * 1e9));
    return key;
  }

  template std::vector<long long> cell_shape_key(const DoFHandler<2>::active_cell_iterator &);
  template std::vector<long long> cell_shape_key(const DoFHandler<3>::active_cell_iterator &);

  template void cell_stiffness<2>(const FEValues<2, 2> &, const Lame &, FullMatrix<double> &, const PointWeight<2> &);
  template void cell_stiffness<3>(const FEValues<3, 3> &, const Lame &, FullMatrix<double> &, const PointWeight<3> &);
  template std::unique_ptr<ElasticOperator> make_matrix_free_operator<2>(const MatrixFree<2, double> &,
                                                                         const LameOfCell<2> &, const PointWeight<2> &);
  template std::unique_ptr<ElasticOperator> make_matrix_free_operator<3>(const MatrixFree<3, double> &,
                                                                         const LameOfCell<3> &, const PointWeight<3> &);
  template std::unique_ptr<ElasticOperator>
  make_assembled_operator<2>(const MatrixFree<2, double> &, const AffineConstraints<double> &, const LameOfCell<2> &,
                             const PointWeight<2> &);
  template std::unique_ptr<ElasticOperator>
  make_assembled_operator<3>(const MatrixFree<3, double> &, const AffineConstraints<double> &, const LameOfCell<3> &,
                             const PointWeight<3> &);
} // namespace shard::fem
