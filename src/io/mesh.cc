#include <shard/base/errors.h>
#include <shard/base/format.h>
#include <shard/base/memory.h>
#include <shard/io/gmsh_check.h>
#include <shard/io/mesh.h>

#include <deal.II/base/mpi.h>
#include <deal.II/distributed/tria_base.h>
#include <deal.II/fe/mapping_q1.h>
#include <deal.II/grid/grid_generator.h>
#include <deal.II/grid/grid_in.h>
#include <deal.II/grid/grid_tools.h>
#include <deal.II/grid/tria.h>

#include <algorithm>
#include <filesystem>
#include <cmath>
#include <map>
#include <fstream>
#include <limits>
#include <set>

namespace shard::io
{
  using namespace dealii;

  namespace
  {
    template <int dim>
    Point<dim>
    to_point(const std::vector<double> &v)
    {
      Point<dim> p;
      for (unsigned int d = 0; d < dim; ++d)
        p[d] = v[d];
      return p;
    }

    template <int dim>
    void
    read_gmsh(const Input &input, Triangulation<dim> &coarse)
    {
      const std::string path = input.mesh.file.front() == '/' ? input.mesh.file :
                                                                input.folder + "/" + input.mesh.file;
      std::ifstream in(path);
      if (!in)
        throw InputError(input.file, "Mesh/file", "cannot open mesh file '" + path + "'");
      // deal.II's reader hangs or writes out of bounds on a truncated or corrupt file: check it first.
      check_gmsh_file(path, dim);
      GridIn<dim> grid_in;
      grid_in.attach_triangulation(coarse);
      try
        {
          grid_in.read_msh(in);
        }
      catch (const ExceptionBase &e)
        {
          std::ostringstream info;
          e.print_info(info);
          throw InputError(path, "Mesh/file",
                           "not a usable gmsh mesh of quadrilaterals (2D) or hexahedra (3D): " +
                             info.str());
        }
      if (input.mesh.length_scale != 1.0)
        GridTools::scale(input.mesh.length_scale, coarse);
    }

    template <int dim>
    void
    generate(const Input &input, Triangulation<dim> &coarse)
    {
      const MeshInput &m = input.mesh;
      if (m.source == "box")
        {
          std::vector<unsigned int> reps(m.subdivisions.begin(), m.subdivisions.begin() + dim);
          GridGenerator::subdivided_hyper_rectangle(coarse, reps, to_point<dim>(m.lower_corner),
                                                    to_point<dim>(m.upper_corner), true);
        }
      else if (m.source == "plate")
        {
          std::vector<unsigned int> reps(dim);
          for (unsigned int d = 0; d < dim; ++d)
            reps[d] = std::max(1u, static_cast<unsigned int>(std::lround(m.plate_size[d] / m.cell_size)));
          GridGenerator::subdivided_hyper_rectangle(coarse, reps, Point<dim>(),
                                                    to_point<dim>(m.plate_size), true);
        }
      else if constexpr (dim == 3)
        {
          // Boundary ids of GridGenerator::subdivided_cylinder: 0 hull, 1 at x = -L/2, 2 at x = +L/2.
          const unsigned int n =
            std::max(1u, static_cast<unsigned int>(std::lround(m.length / m.cell_size)));
          // The cross-section is deal.II's 5-cell disc; refine it with 'global refinements'.
          GridGenerator::subdivided_cylinder(coarse, n, m.radius, m.length / 2);
        }
      for (auto &cell : coarse.active_cell_iterators())
        cell->set_material_id(m.material_id);
    }

    template <int dim>
    void
    check_ids(const Input &input, const Triangulation<dim> &tria)
    {
      std::set<types::material_id> materials;
      std::set<types::boundary_id> boundaries;
      for (const auto &cell : tria.cell_iterators_on_level(0))
        {
          materials.insert(cell->material_id());
          for (const auto f : cell->face_indices())
            if (cell->face(f)->at_boundary())
              boundaries.insert(cell->face(f)->boundary_id());
        }
      auto list = [](const auto &set) {
        std::string s;
        for (const auto id : set)
          s += (s.empty() ? "" : ", ") + std::to_string(id);
        return s;
      };
      const std::string mesh_name = input.mesh.source == "gmsh" ? input.mesh.file : input.mesh.source + " generator";
      for (const auto id : materials)
        if (std::none_of(input.materials.begin(), input.materials.end(),
                         [id](const auto &m) { return m.id == id; }))
          throw InputError(input.file, "Material " + std::to_string(id),
                           "the mesh (" + mesh_name + ") has cells of material id " +
                             std::to_string(id) + " but the input has no subsection 'Material " +
                             std::to_string(id) + "'");
      for (const auto &m : input.materials)
        if (materials.count(m.id) == 0 && input.model != "pd" && // pd: other bodies may use it
            std::none_of(input.bodies.begin(), input.bodies.end(),
                         [&m](const auto &b) { return b.material_id == m.id; })) // coupled: a projectile's
          throw InputError(input.file, "Material " + std::to_string(m.id),
                           "the mesh (" + mesh_name + ") has no material id " + std::to_string(m.id) +
                             "; its material ids are: " + list(materials));
      for (const auto &b : input.boundaries)
        if (boundaries.count(b.id) == 0)
          throw InputError(input.file, "Boundary " + std::to_string(b.id),
                           "the mesh (" + mesh_name + ") has no boundary id " + std::to_string(b.id) +
                             "; its boundary ids are: " + list(boundaries));
    }

    template <int dim>
    bool
    selected_for_refinement(const MeshInput &m, const typename Triangulation<dim>::active_cell_iterator &cell)
    {
      if (std::find(m.refine_material_ids.begin(), m.refine_material_ids.end(), cell->material_id()) !=
          m.refine_material_ids.end())
        return true;
      if (m.refine_box_lower.empty())
        return false;
      const Point<dim> c = cell->center();
      for (unsigned int d = 0; d < dim; ++d)
        if (c[d] < m.refine_box_lower[d] || c[d] > m.refine_box_upper[d])
          return false;
      return true;
    }
  } // namespace

  template <int dim>
  void
  create_mesh(const Input &input, parallel::distributed::Triangulation<dim> &tria, const std::string &restore_from)
  {
    Triangulation<dim> coarse;
    if (input.mesh.source == "gmsh")
      read_gmsh(input, coarse);
    else
      generate(input, coarse);
    check_ids(input, coarse);

    tria.copy_triangulation(coarse);
    if (!restore_from.empty())
      {
        for (const std::string suffix : {"", ".info"})
          if (!std::filesystem::exists(restore_from + suffix))
            throw InputError(restore_from + suffix, "", "the checkpoint's mesh file is missing");
        try
          {
            tria.load(restore_from);
          }
        catch (const std::exception &e)
          {
            throw InputError(restore_from, "",
                             std::string("the checkpoint's mesh cannot be read for this input's coarse mesh: ") + e.what());
          }
        return;
      }
    tria.refine_global(input.mesh.global_refinements);
    if (input.mesh.local_refinements > 0)
      {
        // Each round turns a selected cell into 2^dim (children keep the material id and lie in
        // their parent: the selection only shrinks, at a box's edge): about this many cells at
        // most (the 2:1 balance adds a layer at the edge), refused before they are made if the
        // ranks cannot hold them (a deck asking for 12 rounds hung in the mesh set-up).
        double selected = 0;
        for (const auto &cell : tria.active_cell_iterators())
          if (cell->is_locally_owned() && selected_for_refinement<dim>(input.mesh, cell))
            ++selected;
        const MPI_Comm comm  = tria.get_communicator();
        const double   ranks = Utilities::MPI::n_mpi_processes(comm);
        selected             = Utilities::MPI::sum(selected, comm);
        const double cells   = static_cast<double>(tria.n_global_active_cells()) +
                             selected * (std::pow(2.0, dim * static_cast<double>(input.mesh.local_refinements)) - 1);
        const double available = available_bytes_per_rank(comm);
        if (available > 0 && cells / ranks * bytes_per_mesh_cell > available)
          throw InputError(input.file, "Mesh/local refinements",
                           std::to_string(input.mesh.local_refinements) + " rounds of " +
                             std::to_string(static_cast<long long>(selected)) + " selected cells would make up to " +
                             number_text(cells, 3) + " cells, about " + number_text(cells / ranks * bytes_per_mesh_cell / 1e9, 3) +
                             " GB per rank of the " + number_text(available / 1e9, 3) +
                             " GB it can have: fewer local refinements, a smaller refined region or more ranks");
      }
    for (unsigned int r = 0; r < input.mesh.local_refinements; ++r)
      {
        for (auto &cell : tria.active_cell_iterators())
          if (cell->is_locally_owned() && selected_for_refinement<dim>(input.mesh, cell))
            cell->set_refine_flag();
        tria.execute_coarsening_and_refinement();
      }
  }

  template <int dim>
  std::array<double, 3>
  lower_corner(const Triangulation<dim> &tria)
  {
    std::array<double, 3> lo{{0, 0, 0}};
    for (unsigned int d = 0; d < dim; ++d)
      lo[d] = std::numeric_limits<double>::max();
    for (const auto &v : tria.get_vertices())
      for (unsigned int d = 0; d < dim; ++d)
        lo[d] = std::min(lo[d], v[d]);
    MPI_Allreduce(MPI_IN_PLACE, lo.data(), 3, MPI_DOUBLE, MPI_MIN, tria.get_communicator());
    return lo;
  }

  template std::array<double, 3> lower_corner<2>(const Triangulation<2> &);
  template std::array<double, 3> lower_corner<3>(const Triangulation<3> &);

  template <int dim>
  std::vector<std::array<long long, 3>>
  lattice_points_in_cell(const TriaActiveIterator<CellAccessor<dim, dim>> &cell, const double lo[3], const double dx,
                         const double shift)
  {
    Point<dim> a = cell->vertex(0), c = cell->vertex(0);
    for (const auto v : cell->vertex_indices())
      for (unsigned int d = 0; d < dim; ++d)
        a[d] = std::min(a[d], cell->vertex(v)[d]), c[d] = std::max(c[d], cell->vertex(v)[d]);
    std::array<long long, 3> first{{0, 0, 0}}, last{{0, 0, 0}};
    for (unsigned int d = 0; d < dim; ++d)
      {
        first[d] = static_cast<long long>(std::ceil((a[d] - lo[d]) / dx - shift - 1e-9));
        last[d]  = static_cast<long long>(std::floor((c[d] - lo[d]) / dx - shift + 1e-9));
      }
    std::vector<std::array<long long, 3>> out;
    for (long long k = first[2]; k <= last[2]; ++k)
      for (long long j = first[1]; j <= last[1]; ++j)
        for (long long i = first[0]; i <= last[0]; ++i)
          {
            const std::array<long long, 3> index{{i, j, k}};
            Point<dim>                     x;
            for (unsigned int d = 0; d < dim; ++d)
              x[d] = lo[d] + (index[d] + shift) * dx;
            // Inside or on the cell (unit-cell tolerance 1e-10): a point on a face shared by two
            // cells is found by both, and the caller gives it to one. CellAccessor::point_inside
            // has no tolerance, and such a point fell outside both cells by round-off.
            try
              {
                const Point<dim> unit = StaticMappingQ1<dim>::mapping.transform_real_to_unit_cell(cell, x);
                if (GeometryInfo<dim>::is_inside_unit_cell(unit, 1e-10))
                  out.push_back(index);
              }
            catch (const typename Mapping<dim>::ExcTransformationFailed &)
              {
                // far outside a distorted cell: not in it
              }
          }
    return out;
  }

  template <int dim>
  std::vector<std::pair<TriaActiveIterator<CellAccessor<dim, dim>>, std::vector<std::array<long long, 3>>>>
  claim_lattice_points(const Triangulation<dim> &tria, const double lo[3], const double dx, const double shift,
                       const std::function<bool(const TriaActiveIterator<CellAccessor<dim, dim>> &,
                                                const std::vector<std::array<long long, 3>> &)> &take)
  {
    using Index = std::array<long long, 3>;
    using Key   = std::array<unsigned int, 4>; // CellId::to_binary: the same on every partition
    const MPI_Comm comm        = tria.get_communicator();
    const bool     distributed = dynamic_cast<const parallel::TriangulationBase<dim> *>(&tria) != nullptr &&
                             Utilities::MPI::n_mpi_processes(comm) > 1;
    std::vector<bool> ghost_vertex(tria.n_vertices(), false);
    for (const auto &cell : tria.active_cell_iterators())
      if (cell->is_ghost())
        for (const auto v : cell->vertex_indices())
          ghost_vertex[cell->vertex_index(v)] = true;
    std::vector<std::pair<TriaActiveIterator<CellAccessor<dim, dim>>, std::vector<Index>>> cells;
    std::vector<Key>            keys;
    std::vector<long long>      boundary_claims; // per point: index (3), key (4)
    std::map<Index, Key>        owner;
    for (const auto &cell : tria.active_cell_iterators())
      {
        if (!cell->is_locally_owned())
          continue;
        auto points = lattice_points_in_cell<dim>(cell, lo, dx, shift);
        if (!take(cell, points))
          continue;
        const Key key = cell->id().template to_binary<dim>();
        bool      at_boundary = false;
        for (const auto v : cell->vertex_indices())
          at_boundary = at_boundary || ghost_vertex[cell->vertex_index(v)];
        for (const auto &index : points)
          {
            if (const auto [it, added] = owner.emplace(index, key); !added)
              it->second = std::min(it->second, key);
            if (at_boundary)
              {
                boundary_claims.insert(boundary_claims.end(), index.begin(), index.end());
                boundary_claims.insert(boundary_claims.end(), key.begin(), key.end());
              }
          }
        cells.emplace_back(cell, std::move(points));
        keys.push_back(key);
      }
    if (distributed)
      {
        const auto         all = Utilities::MPI::all_gather(comm, boundary_claims);
        const unsigned int me  = Utilities::MPI::this_mpi_process(comm);
        for (unsigned int r = 0; r < all.size(); ++r)
          if (r != me)
            for (std::size_t q = 0; q + 6 < all[r].size(); q += 7)
              if (const auto it = owner.find({{all[r][q], all[r][q + 1], all[r][q + 2]}}); it != owner.end())
                {
                  Key key;
                  for (int k = 0; k < 4; ++k)
                    key[k] = static_cast<unsigned int>(all[r][q + 3 + k]);
                  it->second = std::min(it->second, key);
                }
      }
    for (std::size_t c = 0; c < cells.size(); ++c)
      {
        auto &points = cells[c].second;
        points.erase(std::remove_if(points.begin(), points.end(),
                                    [&](const Index &index) { return owner.at(index) != keys[c]; }),
                     points.end());
      }
    return cells;
  }

  template std::vector<std::pair<TriaActiveIterator<CellAccessor<2, 2>>, std::vector<std::array<long long, 3>>>>
  claim_lattice_points<2>(const Triangulation<2> &, const double[3], double, double,
                          const std::function<bool(const TriaActiveIterator<CellAccessor<2, 2>> &,
                                                   const std::vector<std::array<long long, 3>> &)> &);
  template std::vector<std::pair<TriaActiveIterator<CellAccessor<3, 3>>, std::vector<std::array<long long, 3>>>>
  claim_lattice_points<3>(const Triangulation<3> &, const double[3], double, double,
                          const std::function<bool(const TriaActiveIterator<CellAccessor<3, 3>> &,
                                                   const std::vector<std::array<long long, 3>> &)> &);
  template std::vector<std::array<long long, 3>>
  lattice_points_in_cell<2>(const TriaActiveIterator<CellAccessor<2, 2>> &, const double[3], double, double);
  template std::vector<std::array<long long, 3>>
  lattice_points_in_cell<3>(const TriaActiveIterator<CellAccessor<3, 3>> &, const double[3], double, double);
  template void create_mesh<2>(const Input &, parallel::distributed::Triangulation<2> &, const std::string &);
  template void create_mesh<3>(const Input &, parallel::distributed::Triangulation<3> &, const std::string &);
} // namespace shard::io
