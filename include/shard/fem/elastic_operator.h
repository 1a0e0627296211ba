// The small-strain linear-elastic internal force f_int = K u of the FE far field, by deal.II
// MatrixFree (sum factorisation over cell batches; Debian's deal.II is built without SIMD, so
// a batch is one cell) or by an assembled Trilinos matrix.
// sigma = lambda tr(eps) I + 2 mu eps with eps = sym grad u (plane strain in 2D).
// Both operators act on vectors laid out by the far field's MatrixFree object and return zero
// at hanging-node-constrained dofs. bench/fe_operator measures the two against each other:
// assembled is faster for Q1, matrix-free for Q2 (docs/performance.md), which `operator = auto`
// follows.
#pragma once

#include <deal.II/base/aligned_vector.h>
#include <deal.II/base/point.h>
#include <deal.II/base/vectorization.h>
#include <deal.II/lac/affine_constraints.h>
#include <deal.II/lac/full_matrix.h>
#include <deal.II/lac/la_parallel_vector.h>

#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace dealii
{
  template <int dim, typename Number, typename VectorizedArrayType>
  class MatrixFree;
  template <int dim, int spacedim>
  class FEValues;
} // namespace dealii

namespace shard::fem
{
  using VectorType = dealii::LinearAlgebra::distributed::Vector<double>;

  /// Lame constants of one cell (from its material id).
  struct Lame
  {
    double lambda = 0;
    double mu     = 0;
  };

  class ElasticOperator
  {
  public:
    virtual ~ElasticOperator() = default;
    /// dst = K src
    virtual void apply(VectorType &dst, const VectorType &src) const = 0;
    virtual std::string name() const = 0;
  };

  /// Lame constants of a cell, looked up by the operators.
  template <int dim>
  using LameOfCell = std::function<Lame(unsigned int material_id)>;

  /// A weight of the elastic energy density at a point of a cell (active cell index) of the
  /// reference configuration: the coupled model's FE share 1 - beta (coupling/blending.h);
  /// empty means 1 everywhere.
  template <int dim>
  using PointWeight = std::function<double(unsigned int active_cell_index, const dealii::Point<dim> &)>;

  /// MatrixFree operator for FE_Q(degree)^dim, degree 1 or 2, quadrature QGauss(degree+1).
  /// With a weight, the MatrixFree object needs update_quadrature_points.
  template <int dim>
  std::unique_ptr<ElasticOperator>
  make_matrix_free_operator(const dealii::MatrixFree<dim, double, dealii::VectorizedArray<double>> &mf,
                            const LameOfCell<dim> &lame, const PointWeight<dim> &weight = {});

  /// Assembled Trilinos operator on the same dofs and quadrature as the MatrixFree object.
  template <int dim>
  std::unique_ptr<ElasticOperator>
  make_assembled_operator(const dealii::MatrixFree<dim, double, dealii::VectorizedArray<double>> &mf,
                          const dealii::AffineConstraints<double> &constraints,
                          const LameOfCell<dim> &lame, const PointWeight<dim> &weight = {});

  /// Element stiffness K_e of an FEValues object reinitialised on a cell (update_gradients,
  /// update_JxW_values; update_quadrature_points with a weight): the energy density weighted
  /// by weight(x_q) at each quadrature point.
  template <int dim>
  void cell_stiffness(const dealii::FEValues<dim, dim> &fe_values, const Lame &lame,
                      dealii::FullMatrix<double> &K_e, const PointWeight<dim> &weight = {});

  /// A key equal for cells that are translates of each other with the same material id: their
  /// element matrices under a Q1 mapping are equal (to 1e-9 of the cell size), so structured
  /// meshes compute them once. Vertex offsets relative to the cell diameter, and the diameter.
  template <typename CellIterator>
  std::vector<long long> cell_shape_key(const CellIterator &cell);
} // namespace shard::fem
