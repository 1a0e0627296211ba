#include "size_estimate.h"

#include <shard/base/errors.h>
#include <shard/base/format.h>
#include <shard/base/memory.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <ostream>
#include <sstream>

namespace shard::app
{
  namespace
  {
    // Bytes per item from peak resident memory over runs of growing size on one rank
    // (bench/memory.sh; docs/performance.md "Memory"): correspondence + JH-2 particles cost
    // ~1500 B and ~12 B per bond, Q1 cells with the assembled operator ~7000-8300 B
    // (shard::bytes_per_mesh_cell), the process ~170-190 MB before any of them. Rounded up: an
    // estimate to refuse the impossible, not a bound to the byte.
    constexpr double bytes_per_particle = 2000;
    constexpr double bytes_per_bond     = 16;
    constexpr double bytes_per_cell     = bytes_per_mesh_cell;
    constexpr double bytes_base         = 180e6;

    double
    shape_volume(const io::ShapeInput &s, const unsigned int dim, double &known)
    {
      known = 1;
      if (s.kind == "box")
        {
          double v = 1;
          for (unsigned int d = 0; d < dim; ++d)
            v *= std::abs(s.upper[d] - s.lower[d]);
          return v;
        }
      if (s.kind == "sphere")
        return dim == 2 ? M_PI * s.radius * s.radius : 4.0 / 3.0 * M_PI * std::pow(s.radius, 3);
      if (s.kind == "cylinder")
        return dim == 2 ? 2 * s.radius * s.length : M_PI * s.radius * s.radius * s.length;
      known = 0; // mesh, material: the mesh decides
      return 0;
    }

    /// Volume (area in 2D) of the generated mesh, or 0 for a gmsh file.
    double
    mesh_volume(const io::Input &in)
    {
      const auto &m = in.mesh;
      const unsigned int dim = in.dimension;
      if (m.source == "box" && m.lower_corner.size() >= dim && m.upper_corner.size() >= dim)
        {
          double v = 1;
          for (unsigned int d = 0; d < dim; ++d)
            v *= std::abs(m.upper_corner[d] - m.lower_corner[d]);
          return v;
        }
      if (m.source == "plate" && m.plate_size.size() >= dim)
        {
          double v = 1;
          for (unsigned int d = 0; d < dim; ++d)
            v *= m.plate_size[d];
          return v;
        }
      if (m.source == "cylinder")
        return M_PI * m.radius * m.radius * m.length;
      return 0;
    }

    /// Coarse cells of the mesh: exact for the generators, bounded by the file size for gmsh
    /// (an ASCII hexahedron or quadrilateral line and its nodes take well over 40 bytes).
    double
    coarse_cells(const io::Input &in)
    {
      const auto        &m   = in.mesh;
      const unsigned int dim = in.dimension;
      if (m.source == "box")
        {
          double n = 1;
          for (unsigned int d = 0; d < dim && d < m.subdivisions.size(); ++d)
            n *= std::max(1u, m.subdivisions[d]);
          return n;
        }
      if (m.source == "plate")
        {
          double n = 1;
          for (unsigned int d = 0; d < dim && d < m.plate_size.size(); ++d)
            n *= std::max(1.0, std::round(m.plate_size[d] / m.cell_size));
          return n;
        }
      if (m.source == "cylinder")
        return 5 * std::max(1.0, std::round(m.length / m.cell_size));
      std::error_code ec;
      const std::string path = !m.file.empty() && m.file.front() == '/' ? m.file : in.folder + "/" + m.file;
      const auto size = std::filesystem::file_size(path, ec);
      return ec ? 0 : static_cast<double>(size) / 40;
    }

    std::string
    gigabytes(const double bytes)
    {
      return number_text(bytes / 1e9, 3) + " GB";
    }
  } // namespace

  SizeEstimate
  estimate_size(const io::Input &in, const MPI_Comm comm)
  {
    SizeEstimate e;
    const unsigned int dim = in.dimension;
    int ranks = 1;
    MPI_Comm_size(comm, &ranks);

    const bool uses_mesh = in.model != "pd" ||
                           std::any_of(in.bodies.begin(), in.bodies.end(),
                                       [](const io::BodyInput &b) { return b.shape.kind == "mesh"; });
    if (uses_mesh)
      {
        e.cells = coarse_cells(in) * std::pow(2.0, dim * static_cast<double>(in.mesh.global_refinements));
        const double nodes_per_cell = in.fe_degree == 2 ? std::pow(2.0, dim) : 1.0;
        e.dofs                      = in.model == "pd" ? 0 : dim * nodes_per_cell * e.cells;
      }

    if (in.model != "fe")
      {
        const auto  &pd = in.peridynamics;
        const double dx = pd.lattice_spacing;
        const double cell_volume = dim == 2 ? dx * dx : dx * dx * dx;
        double       volume      = 0;
        auto add = [&](const io::ShapeInput &shape) {
          double known = 0;
          const double v = shape_volume(shape, dim, known);
          if (known > 0)
            volume += v;
          else if (const double mv = mesh_volume(in); mv > 0)
            volume += mv;
          else
            e.complete = false;
        };
        for (const auto &b : in.bodies)
          add(b.shape);
        if (in.model == "coupled")
          {
            // The core and its layer, within the mesh.
            io::ShapeInput core = in.coupling.core;
            const double   w    = in.coupling.layer_width * pd.delta();
            if (core.kind == "box")
              for (unsigned int d = 0; d < dim; ++d)
                core.lower[d] -= w, core.upper[d] += w;
            else if (core.kind == "sphere" || core.kind == "cylinder")
              core.radius += w, core.length += (core.kind == "cylinder" ? 2 * w : 0);
            double known = 0;
            double v     = shape_volume(core, dim, known);
            const double mv = mesh_volume(in);
            if (known == 0)
              v = mv;
            if (mv > 0)
              v = std::min(v, mv);
            if (v > 0)
              volume += v;
            else
              e.complete = false;
          }
        e.particles = volume / cell_volume;
        const double m         = pd.delta() / dx;
        const double per       = dim == 2 ? M_PI * m * m : 4.0 / 3.0 * M_PI * m * m * m;
        e.bonds                = e.particles * std::min(per, std::max(e.particles - 1, 0.0));
      }

    // Particles, bonds and cells are split over the ranks (pd/halo.h; the ghosts not counted).
    e.bytes = bytes_base + bytes_per_particle * e.particles / ranks + bytes_per_bond * e.bonds / ranks +
              bytes_per_cell * e.cells / ranks;
    e.available = available_bytes_per_rank(comm);
    return e;
  }

  void
  check_size(const io::Input &in, const SizeEstimate &e)
  {
    if (std::isfinite(e.bytes) && (e.available <= 0 || e.bytes <= e.available))
      return;
    std::ostringstream msg;
    msg << "the problem needs about " << gigabytes(e.bytes) << " per rank (" << number_text(e.particles, 3)
        << " particles, " << number_text(e.bonds, 3) << " bonds, " << number_text(e.cells, 3) << " cells, "
        << number_text(e.dofs, 3) << " dofs), more than the " << gigabytes(e.available)
        << " this rank can have: ";
    std::string key;
    if (e.bonds * bytes_per_bond >= e.cells * bytes_per_cell)
      {
        key = "Peridynamics/lattice spacing";
        msg << "a larger 'Peridynamics/lattice spacing' (" << in.peridynamics.lattice_spacing
            << " m) or a smaller horizon (m = delta / dx = " << in.peridynamics.delta() / in.peridynamics.lattice_spacing
            << "), smaller bodies, or more machines";
      }
    else
      {
        key = "Mesh/global refinements";
        msg << "fewer 'Mesh/global refinements' (" << in.mesh.global_refinements << ") or a coarser mesh";
      }
    throw InputError(in.file, key, msg.str());
  }

  void
  report_size(std::ostream &log, const SizeEstimate &e)
  {
    log << "memory      estimate " << gigabytes(e.bytes) << " per rank of " << gigabytes(e.available)
        << " available (" << number_text(e.particles, 3) << " particles, " << number_text(e.bonds, 3) << " bonds, "
        << number_text(e.cells, 3) << " cells, " << number_text(e.dofs, 3) << " dofs"
        << (e.complete ? "" : "; gmsh-filled bodies not counted before the mesh is read") << ")\n";
  }
} // namespace shard::app
