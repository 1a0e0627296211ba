// Mesh creation from the input: gmsh .msh (2.2 and 4.1) through deal.II GridIn, or a built-in
// generator (box, plate, cylinder), then scaling, global and local refinement on a
// p4est-partitioned parallel::distributed::Triangulation. Checks that every material id of the
// mesh has a material and that every material and boundary id the input names exists.
#pragma once

#include <shard/io/input.h>

#include <deal.II/distributed/tria.h>

namespace shard::io
{
  template <int dim>
  void create_mesh(const Input &input, dealii::parallel::distributed::Triangulation<dim> &tria);
} // namespace shard::io
