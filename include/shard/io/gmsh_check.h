// Validation of a gmsh .msh file before deal.II's GridIn::read_msh reads it (issue 12).
//
// deal.II 9.4's reader trusts the file: it loops on `in >> token` until a closing marker (a file
// cut inside $PhysicalNames never ends), keeps reading after the stream has failed and sizes its
// vertex array by the count in the file (a file cut inside $Entities or $Nodes writes out of
// bounds). check_gmsh_file reads the whole file once, in linear time, and accepts only what that
// reader handles correctly: ASCII MSH 2.0-2.2 or 4.1, with the section order deal.II expects
// ($MeshFormat, [$PhysicalNames], [$Entities], $Nodes, $Elements, then any closed sections it
// ignores). Plain C++17, no deal.II.
#pragma once

#include <string>

namespace shard::io
{
  /// Checks the gmsh file at `path` for a run of dimension `dim` (2 or 3): the section structure,
  /// every count against the entries that follow it (and against the bytes left in the file,
  /// before anything is reserved), every number, the node tags the elements refer to, the
  /// entities the blocks refer to (4.1), the physical names, the element types (first-order
  /// points, lines, quadrilaterals and, in 3D, hexahedra) and that there is at least one cell of
  /// the run's dimension. Throws shard::InputError(path, "Mesh/file", "<section> (line N): what is
  /// wrong, what was expected") on the first problem; returns if the file is fine.
  void check_gmsh_file(const std::string &path, unsigned int dim);

  /// The same on the contents of a file (`path` only names it in the messages).
  void check_gmsh_text(const std::string &path, const std::string &contents, unsigned int dim);
} // namespace shard::io
