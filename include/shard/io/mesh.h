// Mesh creation from the input: gmsh .msh (2.2 and 4.1) through deal.II GridIn, or a built-in
// generator (box, plate, cylinder), then scaling, global and local refinement on a
// p4est-partitioned parallel::distributed::Triangulation. Checks that every material id of the
// mesh has a material and that every material and boundary id the input names exists.
#pragma once

#include <shard/io/input.h>

#include <deal.II/distributed/tria.h>

#include <array>
#include <functional>
#include <utility>
#include <vector>

namespace shard::io
{
  /// The mesh of the input: the coarse mesh, then its global and local refinement, or, with
  /// `restore_from` (the mesh file of a checkpoint, written by Triangulation::save), the
  /// refinement and partition saved there (deal.II load: any number of ranks).
  template <int dim>
  void create_mesh(const Input &input, dealii::parallel::distributed::Triangulation<dim> &tria,
                   const std::string &restore_from = "");

  /// The lower corner of the whole mesh (the smallest vertex coordinates, reduced over the
  /// triangulation's ranks; collective); the third component 0 in 2D.
  template <int dim>
  std::array<double, 3> lower_corner(const dealii::Triangulation<dim> &tria);

  /// The indices of the lattice points x = lo + (index + shift) dx (spacing dx, origin lo; shift
  /// 0.5 for a centred lattice) that lie inside a cell or on its boundary: its bounding box
  /// scanned in lattice order, then the Q1 unit-cell coordinates within 1e-10 of the unit cell (a
  /// point on a shared face is found by both cells; the callers give it to one). Three components
  /// (the third 0 in 2D). Used to fill mesh cells with particles (app/pd_model.cc, coupling/).
  template <int dim>
  std::vector<std::array<long long, 3>>
  lattice_points_in_cell(const dealii::TriaActiveIterator<dealii::CellAccessor<dim, dim>> &cell, const double lo[3],
                         double dx, double shift);

  /// The lattice points of this rank's cells, each point given to exactly one cell: a point on a
  /// face (edge, vertex) shared by several cells goes to the one whose CellId (binary form) is
  /// smallest, so the result does not depend on the partition (collective on a distributed mesh:
  /// the claims of the cells at the partition boundary are gathered). Only locally owned cells for
  /// which `take(cell, points)` is true take part (e.g. the cells of some material ids). Returns,
  /// per taking cell in iteration order, the cell and the points it keeps (lattice order).
  template <int dim>
  std::vector<std::pair<dealii::TriaActiveIterator<dealii::CellAccessor<dim, dim>>, std::vector<std::array<long long, 3>>>>
  claim_lattice_points(const dealii::Triangulation<dim> &tria, const double lo[3], double dx, double shift,
                       const std::function<bool(const dealii::TriaActiveIterator<dealii::CellAccessor<dim, dim>> &,
                                                const std::vector<std::array<long long, 3>> &)> &take);
} // namespace shard::io
