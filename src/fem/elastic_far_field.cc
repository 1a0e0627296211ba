#include <shard/base/atomic_file.h>
#include <shard/base/errors.h>
#include <shard/fem/elastic_far_field.h>

#include <deal.II/base/quadrature_lib.h>
#include <deal.II/distributed/solution_transfer.h>
#include <deal.II/dofs/dof_tools.h>
#include <deal.II/fe/fe_nothing.h>
#include <deal.II/fe/fe_q.h>
#include <deal.II/fe/fe_values.h>
#include <deal.II/grid/grid_tools.h>
#include <deal.II/hp/q_collection.h>
#include <deal.II/numerics/data_out.h>
#include <deal.II/numerics/data_postprocessor.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <limits>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

namespace shard::fem
{
  using namespace dealii;

  namespace
  {
    /// Stress, von Mises stress and pressure from the displacement gradient, per cell material.
    template <int dim>
    class StressPostprocessor : public DataPostprocessor<dim>
    {
    public:
      explicit StressPostprocessor(const std::map<unsigned int, ElasticMaterial> &materials_)
        : materials(materials_)
      {}

      void
      evaluate_vector_field(const DataPostprocessorInputs::Vector<dim> &inputs,
                            std::vector<Vector<double>> &computed) const override
      {
        const auto            cell = inputs.template get_cell<dim>();
        const ElasticMaterial &m   = materials.at(cell->material_id());
        for (unsigned int q = 0; q < computed.size(); ++q)
          {
            Tensor<2, dim> grad;
            for (unsigned int i = 0; i < dim; ++i)
              grad[i] = inputs.solution_gradients[q][i];
            const auto s = ElasticFarField<dim>::stress(m, grad);
            // tensor components, row major
            const unsigned int voigt[3][3] = {{0, 3, 5}, {3, 1, 4}, {5, 4, 2}};
            for (unsigned int i = 0; i < dim; ++i)
              for (unsigned int j = 0; j < dim; ++j)
                computed[q][i * dim + j] = s[voigt[i][j]];
            const double p  = -(s[0] + s[1] + s[2]) / 3.0;
            const double vm = std::sqrt(0.5 * ((s[0] - s[1]) * (s[0] - s[1]) + (s[1] - s[2]) * (s[1] - s[2]) +
                                               (s[2] - s[0]) * (s[2] - s[0])) +
                                        3.0 * (s[3] * s[3] + s[4] * s[4] + s[5] * s[5]));
            computed[q][dim * dim]     = vm;
            computed[q][dim * dim + 1] = p;
            if (dim == 2)
              computed[q][dim * dim + 2] = s[2];
          }
      }

      std::vector<std::string>
      get_names() const override
      {
        std::vector<std::string> names(dim * dim, "stress");
        names.emplace_back("von_mises");
        names.emplace_back("pressure");
        if (dim == 2)
          names.emplace_back("stress_zz");
        return names;
      }

      std::vector<DataComponentInterpretation::DataComponentInterpretation>
      get_data_component_interpretation() const override
      {
        std::vector<DataComponentInterpretation::DataComponentInterpretation> kinds(
          dim * dim, DataComponentInterpretation::component_is_part_of_tensor);
        kinds.push_back(DataComponentInterpretation::component_is_scalar);
        kinds.push_back(DataComponentInterpretation::component_is_scalar);
        if (dim == 2)
          kinds.push_back(DataComponentInterpretation::component_is_scalar);
        return kinds;
      }

      UpdateFlags
      get_needed_update_flags() const override
      {
        return update_gradients;
      }

    private:
      const std::map<unsigned int, ElasticMaterial> &materials;
    };

    std::string
    variable_names(const int dim, const bool with_time)
    {
      std::string vars = dim == 2 ? "x,y" : "x,y,z";
      return with_time ? vars + ",t" : vars;
    }
  } // namespace

  ElasticMaterial
  make_elastic_material(const double density, const double bulk_modulus, const double shear_modulus, const int dim,
                        const bool plane_stress)
  {
    ElasticMaterial e;
    e.density = density;
    e.mu      = shear_modulus;
    e.lambda  = bulk_modulus - 2.0 * shear_modulus / 3.0;
    if (dim == 2 && plane_stress)
      {
        // Plane stress: sigma_zz = 0 eliminates eps_zz (Timoshenko & Goodier).
        e.lambda       = 2.0 * e.lambda * e.mu / (e.lambda + 2.0 * e.mu);
        e.plane_stress = true;
      }
    return e;
  }

  MaterialTable
  elastic_materials(const io::Input &input, const int dim)
  {
    MaterialTable table;
    for (const auto &m : input.materials)
      table[m.id] =
        make_elastic_material(m.density, m.bulk_modulus, m.shear_modulus, dim, input.plane_stress);
    return table;
  }

  template <int dim>
  ElasticFarField<dim>::ElasticFarField(const io::Input &input_,
                                        const parallel::distributed::Triangulation<dim> &tria_,
                                        PointWeight<dim> weight_)
    : ElasticFarField(input_, tria_, elastic_materials(input_, dim), std::move(weight_))
  {}

  template <int dim>
  ElasticFarField<dim>::ElasticFarField(const io::Input &input_,
                                        const parallel::distributed::Triangulation<dim> &tria_,
                                        MaterialTable materials_, PointWeight<dim> weight_)
    : ElasticFarField(input_, tria_, std::move(materials_), std::move(weight_), nullptr)
  {}

  template <int dim>
  ElasticFarField<dim>::ElasticFarField(const io::Input &input_,
                                        const parallel::distributed::Triangulation<dim> &tria_,
                                        MaterialTable materials_, PointWeight<dim> weight_,
                                        const std::vector<std::uint8_t> &fe_cell)
    : ElasticFarField(input_, tria_, std::move(materials_), std::move(weight_), &fe_cell)
  {}

  template <int dim>
  ElasticFarField<dim>::ElasticFarField(const io::Input &input_,
                                        const parallel::distributed::Triangulation<dim> &tria_,
                                        MaterialTable materials_, PointWeight<dim> weight_,
                                        const std::vector<std::uint8_t> *fe_cell)
    : input(input_)
    , tria(tria_)
    , comm(tria_.get_communicator())
    , fe(FE_Q<dim>(input_.fe_degree), dim)
    , mapping(1)
    , dof_handler(tria_)
    , materials(std::move(materials_))
    , weight(std::move(weight_))
  {
    if (fe_cell)
      {
        if (fe_cell->size() != tria.n_active_cells())
          throw std::invalid_argument("far field: one cell role per active cell expected");
        // FE_Nothing(dim) (not dominating: the FE_Q dofs on a face with a PD cell stay free).
        collection.push_back(fe);
        collection.push_back(FESystem<dim>(FE_Nothing<dim>(), dim));
        with_roles = true;
        roles      = *fe_cell;
      }
    // The expressions are parsed once (a syntax error is an InputError now); the set-up steps
    // below can run again.
    for (const auto &b : input.boundaries)
      boundary_functions.push_back(
        b.type == io::BoundaryType::velocity || b.type == io::BoundaryType::displacement ||
            b.type == io::BoundaryType::traction ?
          make_function(b.value, "Boundary " + std::to_string(b.id) + "/value", true) :
          nullptr);
    for (const auto &m : input.materials)
      velocity_functions[m.id] =
        make_function(m.initial_velocity, "Material " + std::to_string(m.id) + "/initial velocity", false);

    setup_dofs();
    setup_operator();
    setup_mass();
    setup_boundary_conditions();
    setup_initial_velocity();
    setup_probes();
    compute_stable_time_step();
  }

  template <int dim>
  void
  ElasticFarField<dim>::set_up_again()
  {
    setup_dofs();
    setup_operator();
    setup_mass();
    setup_boundary_conditions();
    setup_probes();
    compute_stable_time_step();
  }

  template <int dim>
  void
  ElasticFarField<dim>::setup_dofs()
  {
    if (with_roles)
      {
        for (const auto &cell : dof_handler.active_cell_iterators())
          if (cell->is_locally_owned())
            cell->set_active_fe_index(roles[cell->active_cell_index()] ? 0 : 1);
        dof_handler.distribute_dofs(collection); // sends the ghosts their indices
      }
    else
      dof_handler.distribute_dofs(fe);
    const IndexSet relevant = DoFTools::extract_locally_relevant_dofs(dof_handler);
    hanging_constraints.clear();
    hanging_constraints.reinit(relevant);
    DoFTools::make_hanging_node_constraints(dof_handler, hanging_constraints);
    if (with_roles)
      constrain_under_cells_without_elements();
    hanging_constraints.close();

    typename MatrixFree<dim, double>::AdditionalData data;
    data.tasks_parallel_scheme = MatrixFree<dim, double>::AdditionalData::none;
    data.mapping_update_flags  = update_gradients | update_JxW_values | (weight ? update_quadrature_points : update_default);
    if (with_roles)
      matrix_free.reinit(mapping, dof_handler, hanging_constraints,
                         hp::QCollection<1>(QGauss<1>(fe.degree + 1), QGauss<1>(fe.degree + 1)), data);
    else
      matrix_free.reinit(mapping, dof_handler, hanging_constraints, QGauss<1>(fe.degree + 1), data);

    for (VectorType *vec :
         {&u, &v, &a, &du, &mass, &inverse_mass, &f_internal, &f_applied, &f_applied_old, &f_total, &f_coupling})
      matrix_free.initialize_dof_vector(*vec);
  }

  template <int dim>
  void
  ElasticFarField<dim>::constrain_under_cells_without_elements()
  {
    // deal.II leaves the hanging nodes of a refined face free where a coarse cell without
    // elements lies over refined element cells (FE_Q against a non-dominating FE_Nothing has no
    // requirements; a coarse element over children of both kinds it constrains itself:
    // unit.fem HangingNodesUnderCellsWithoutElements). Free, the fine nodes make the element
    // field, extended into the PD cell, other than that cell's Q1 field, which is what the
    // coupling's consistency correction integrates there. They are constrained here as a coarse
    // element constrains them: to the corners of the coarse face, with the Q1 (d-linear) weights
    // at the node (isotropic refinement: child k of a face holds its vertex k, in the face's own
    // lexicographic frame). A node deal.II constrained keeps its line.
    const auto vertex_dofs = this->vertex_dofs();
    constexpr unsigned int face_vertices = GeometryInfo<dim - 1>::vertices_per_cell;
    for (const auto &cell : dof_handler.active_cell_iterators())
      {
        if (cell->is_artificial())
          continue;
        for (const auto f : cell->face_indices())
          {
            if (cell->at_boundary(f) || !cell->face(f)->has_children())
              continue;
            const auto face = cell->face(f);
            std::array<std::array<types::global_dof_index, dim>, face_vertices> corner;
            bool                                                                 corners = true;
            for (unsigned int i = 0; i < face_vertices && corners; ++i)
              {
                const auto it = vertex_dofs.find(face->vertex_index(i));
                corners       = it != vertex_dofs.end();
                if (corners)
                  corner[i] = it->second;
              }
            if (!corners)
              continue; // a corner without elements around it: nothing to constrain to
            for (unsigned int k = 0; k < face->n_children(); ++k)
              for (unsigned int j = 0; j < face_vertices; ++j)
                {
                  if (j == k)
                    continue; // the parent's own corner
                  const auto it = vertex_dofs.find(face->child(k)->vertex_index(j));
                  if (it == vertex_dofs.end())
                    continue;
                  Point<dim - 1> ref;
                  for (unsigned int d = 0; d + 1 < dim; ++d)
                    ref[d] = 0.5 * (GeometryInfo<dim - 1>::unit_cell_vertex(k)[d] +
                                    GeometryInfo<dim - 1>::unit_cell_vertex(j)[d]);
                  for (unsigned int c = 0; c < dim; ++c)
                    {
                      const auto g = it->second[c];
                      if (hanging_constraints.is_constrained(g) || !hanging_constraints.can_store_line(g))
                        continue;
                      hanging_constraints.add_line(g);
                      for (unsigned int i = 0; i < face_vertices; ++i)
                        {
                          const double w = GeometryInfo<dim - 1>::d_linear_shape_function(ref, i);
                          if (w != 0.0)
                            hanging_constraints.add_entry(g, corner[i][c], w);
                        }
                    }
                }
          }
      }
  }

  template <int dim>
  std::map<unsigned int, std::array<types::global_dof_index, dim>>
  ElasticFarField<dim>::vertex_dofs() const
  {
    std::map<unsigned int, std::array<types::global_dof_index, dim>> out;
    std::vector<types::global_dof_index>                            cell_dofs(fe.n_dofs_per_cell());
    for (const auto &cell : dof_handler.active_cell_iterators())
      if (!cell->is_artificial() && is_element_cell(cell))
        {
          cell->get_dof_indices(cell_dofs);
          for (const auto v : cell->vertex_indices())
            for (unsigned int c = 0; c < dim; ++c)
              out[cell->vertex_index(v)][c] = cell_dofs[fe.component_to_system_index(c, v)];
        }
    return out;
  }

  template <int dim>
  void
  ElasticFarField<dim>::setup_operator()
  {
    const LameOfCell<dim> lame = [this](const unsigned int id) {
      const ElasticMaterial &m = material(id);
      return Lame{m.lambda, m.mu};
    };
    if (input.fe_operator == "assembled")
      op = make_assembled_operator<dim>(matrix_free, hanging_constraints, lame, weight);
    else
      op = make_matrix_free_operator<dim>(matrix_free, lame, weight);
  }

  template <int dim>
  ElasticFarField<dim>::~ElasticFarField() = default;

  template <int dim>
  void
  ElasticFarField<dim>::add_cell_output(const std::string &name, std::vector<float> values)
  {
    if (values.size() != tria.n_active_cells())
      throw std::invalid_argument("cell output '" + name + "': one value per active cell expected");
    Vector<float> v(values.begin(), values.end());
    cell_outputs.emplace_back(name, std::move(v));
  }

  template <int dim>
  void
  ElasticFarField<dim>::set_cell_output(const std::string &name, std::vector<float> values)
  {
    for (auto &[n, v] : cell_outputs)
      if (n == name)
        {
          if (values.size() != tria.n_active_cells())
            throw std::invalid_argument("cell output '" + name + "': one value per active cell expected");
          v = Vector<float>(values.begin(), values.end());
          return;
        }
    add_cell_output(name, std::move(values));
  }

  template <int dim>
  RoleChange
  ElasticFarField<dim>::set_cell_roles(const std::vector<std::uint8_t> &fe_cell, const CellState &fit)
  {
    if (!with_roles)
      throw std::logic_error("far field: set_cell_roles needs a far field built with cell roles");
    if (fe.degree != 1)
      throw std::invalid_argument("far field: changing cell roles needs Q1 elements (values move by vertex)");
    if (fe_cell.size() != tria.n_active_cells())
      throw std::invalid_argument("far field: one cell role per active cell expected");
    RoleChange change;
    change.dofs_before = dof_handler.n_dofs();

    // The state by vertex, from the ghosted vectors over every element cell this rank sees (the
    // ghost layer holds every cell at a vertex of an owned cell, so an owned node of the new
    // numbering is covered).
    constexpr unsigned int n_state = 4; // u, v, a, f_applied_old
    std::map<unsigned int, std::array<double, n_state * dim>> at_vertex;
    {
      const std::vector<VectorType> old = ghosted_state();
      for (const auto &[vertex, dofs] : vertex_dofs())
        {
          auto &x = at_vertex[vertex];
          for (unsigned int c = 0; c < dim; ++c)
            for (unsigned int k = 0; k < n_state; ++k)
              x[k * dim + c] = old[k][dofs[c]];
        }
    }
    std::size_t to_particles = 0, to_elements = 0;
    for (const auto &cell : tria.active_cell_iterators())
      if (cell->is_locally_owned())
        {
          const auto c = cell->active_cell_index();
          to_particles += roles[c] && !fe_cell[c] ? 1 : 0;
          to_elements += !roles[c] && fe_cell[c] ? 1 : 0;
        }
    const std::vector<std::uint8_t> before = roles;
    roles                                  = fe_cell;

    const double dt_before = stable_dt;
    set_up_again();
    if (stable_dt != dt_before)
      throw std::logic_error("far field: the stable step changed with the cell roles");

    // Copy where the node had a dof; sum the fits of the owned cells that gain elements at the new
    // nodes (and count them), to be divided once every rank has added its share.
    const IndexSet &owned    = dof_handler.locally_owned_dofs();
    const IndexSet  relevant = DoFTools::extract_locally_relevant_dofs(dof_handler);
    std::vector<VectorType> sum(3);
    VectorType              count;
    for (auto *x : {&sum[0], &sum[1], &sum[2], &count})
      x->reinit(owned, relevant, comm);
    std::vector<std::uint8_t>            copied(owned.n_elements(), 0);
    std::vector<types::global_dof_index> cell_dofs(fe.n_dofs_per_cell());
    VectorType *state[n_state] = {&u, &v, &a, &f_applied_old};
    for (const auto &cell : dof_handler.active_cell_iterators())
      {
        if (cell->is_artificial() || !is_element_cell(cell))
          continue;
        cell->get_dof_indices(cell_dofs);
        const bool        gains = cell->is_locally_owned() && !before[cell->active_cell_index()];
        AffineState<dim>  affine;
        bool              fitted = false;
        for (const auto vertex : cell->vertex_indices())
          {
            const auto it = at_vertex.find(cell->vertex_index(vertex));
            if (it != at_vertex.end())
              {
                for (unsigned int c = 0; c < dim; ++c)
                  {
                    const auto g = cell_dofs[fe.component_to_system_index(c, vertex)];
                    if (!owned.is_element(g) || copied[owned.index_within_set(g)])
                      continue;
                    copied[owned.index_within_set(g)] = 1;
                    for (unsigned int k = 0; k < n_state; ++k)
                      (*state[k])[g] = it->second[k * dim + c];
                  }
                continue;
              }
            if (!gains)
              continue;
            if (!fitted)
              affine = fit(cell), fitted = true;
            const Tensor<1, dim> dx = cell->vertex(vertex) - affine.centre;
            for (unsigned int k = 0; k < 3; ++k)
              {
                const Tensor<1, dim> value = affine.value[k] + affine.gradient[k] * dx;
                for (unsigned int c = 0; c < dim; ++c)
                  sum[k][cell_dofs[fe.component_to_system_index(c, vertex)]] += value[c];
              }
            for (unsigned int c = 0; c < dim; ++c)
              count[cell_dofs[fe.component_to_system_index(c, vertex)]] += 1;
          }
      }
    for (auto *x : {&sum[0], &sum[1], &sum[2], &count})
      x->compress(VectorOperation::add);
    std::size_t n_copied = 0, n_filled = 0, n_missing = 0;
    for (const auto g : owned)
      {
        if (copied[owned.index_within_set(g)])
          {
            ++n_copied;
            continue;
          }
        if (!(count[g] > 0))
          {
            ++n_missing;
            continue;
          }
        for (unsigned int k = 0; k < 3; ++k)
          (*state[k])[g] = sum[k][g] / count[g];
        f_applied_old[g] = 0;
        ++n_filled;
      }
    if (Utilities::MPI::sum(n_missing, comm) > 0)
      throw std::logic_error("far field: a new node got no value from the cells that gained elements");
    hanging_constraints.distribute(u);
    hanging_constraints.distribute(v);
    u.update_ghost_values();
    v.update_ghost_values();

    // The energies of the new discretisation (the next step's force pass recomputes the forces).
    op->apply(f_internal, u);
    double kinetic = 0;
    for (unsigned int i = 0; i < v.locally_owned_size(); ++i)
      kinetic += mass.local_element(i) * v.local_element(i) * v.local_element(i);
    current_energies.kinetic = 0.5 * Utilities::MPI::sum(kinetic, comm);
    current_energies.strain  = 0.5 * (u * f_internal);

    change.dofs_after   = dof_handler.n_dofs();
    change.to_particles = Utilities::MPI::sum(to_particles, comm);
    change.to_elements  = Utilities::MPI::sum(to_elements, comm);
    change.copied       = Utilities::MPI::sum(n_copied, comm);
    change.filled       = Utilities::MPI::sum(n_filled, comm);
    return change;
  }

  template <int dim>
  VectorType &
  ElasticFarField<dim>::coupling_force()
  {
    coupled = true;
    return f_coupling;
  }

  template <int dim>
  FunctionParser<dim> *
  ElasticFarField<dim>::make_function(const std::string &expressions, const std::string &key,
                                      const bool time_dependent)
  {
    auto function = std::make_unique<FunctionParser<dim>>(dim);
    try
      {
        function->initialize(variable_names(dim, time_dependent), io::split_expressions(expressions),
                             {{"pi", numbers::PI}}, time_dependent);
        // muParser compiles lazily: evaluate once so a syntax error is reported now.
        Vector<double> probe(dim);
        function->vector_value(Point<dim>(), probe);
      }
    catch (const ExceptionBase &e)
      {
        std::ostringstream info;
        e.print_info(info);
        throw InputError(input.file, key,
                         "cannot parse '" + expressions + "' as " + std::to_string(dim) +
                           " muParser expressions in " + variable_names(dim, time_dependent) + ": " +
                           info.str());
      }
    functions.push_back(std::move(function));
    return functions.back().get();
  }

  template <int dim>
  void
  ElasticFarField<dim>::setup_mass()
  {
    // Row-sum of the mass matrix integrated with QGaussLobatto(p+1): the nodal quadrature
    // makes the element mass diagonal, so this is the Gauss-Lobatto lumped mass.
    FEValues<dim> fe_values(mapping, fe, QGaussLobatto<dim>(fe.degree + 1),
                            update_values | update_JxW_values | update_quadrature_points);
    Vector<double>                       local(fe.n_dofs_per_cell());
    std::vector<types::global_dof_index> dofs(fe.n_dofs_per_cell());
    mass = 0;
    for (const auto &cell : dof_handler.active_cell_iterators())
      if (cell->is_locally_owned() && is_element_cell(cell))
        {
          fe_values.reinit(cell);
          const double rho = material(cell->material_id()).density;
          local            = 0;
          for (const unsigned int q : fe_values.quadrature_point_indices())
            {
              const double w = weight ? weight(cell->active_cell_index(), fe_values.quadrature_point(q)) : 1.0;
              for (unsigned int i = 0; i < fe.n_dofs_per_cell(); ++i)
                {
                  const unsigned int c   = fe.system_to_component_index(i).first;
                  const double       phi = fe_values.shape_value_component(i, q, c);
                  local(i) += rho * w * phi * phi * fe_values.JxW(q);
                }
            }
          cell->get_dof_indices(dofs);
          hanging_constraints.distribute_local_to_global(local, dofs, mass);
        }
    mass.compress(VectorOperation::add);
    for (const auto i : mass.locally_owned_elements())
      inverse_mass[i] = mass[i] > 0 ? 1.0 / mass[i] : 0.0;
    for (const auto i : mass.locally_owned_elements())
      if (hanging_constraints.is_constrained(i))
        inverse_mass[i] = 0.0;
  }

  template <int dim>
  void
  ElasticFarField<dim>::setup_boundary_conditions()
  {
    const IndexSet &owned = dof_handler.locally_owned_dofs();
    std::map<types::global_dof_index, KinematicDof> kinematic;
    std::map<std::array<types::global_dof_index, dim>, Tensor<2, dim>> dashpot;

    const QGaussLobatto<dim - 1> lobatto(fe.degree + 1);
    const QGauss<dim - 1>        gauss(fe.degree + 1);
    FEFaceValues<dim> lobatto_values(mapping, fe, lobatto,
                                     update_values | update_JxW_values | update_normal_vectors |
                                       update_quadrature_points);
    FEFaceValues<dim> gauss_values(mapping, fe, gauss, update_values | update_JxW_values | update_quadrature_points);
    FEValues<dim> support_values(mapping, fe, Quadrature<dim>(fe.get_unit_support_points()),
                                 update_quadrature_points);
    std::vector<types::global_dof_index> cell_dofs(fe.n_dofs_per_cell());
    kinematic_dofs.clear();
    dashpot_nodes.clear();
    traction_faces.clear();

    for (std::size_t k = 0; k < input.boundaries.size(); ++k)
      {
        const auto &b = input.boundaries[k];
        const bool kinematic_type = b.type == io::BoundaryType::fixed || b.type == io::BoundaryType::velocity ||
                                    b.type == io::BoundaryType::displacement;
        FunctionParser<dim> *function = boundary_functions[k];

        for (const auto &cell : dof_handler.active_cell_iterators())
          {
            if (cell->is_artificial() || !is_element_cell(cell))
              continue;
            for (const auto f : cell->face_indices())
              {
                if (!cell->face(f)->at_boundary() || cell->face(f)->boundary_id() != b.id)
                  continue;
                if (kinematic_type)
                  {
                    support_values.reinit(cell);
                    cell->get_dof_indices(cell_dofs);
                    for (unsigned int i = 0; i < cell_dofs.size(); ++i)
                      {
                        const unsigned int component = fe.system_to_component_index(i).first;
                        const auto         dof       = cell_dofs[i];
                        if (!fe.has_support_on_face(i, f) || !b.components[component] || !owned.is_element(dof) ||
                            hanging_constraints.is_constrained(dof))
                          continue;
                        kinematic[dof] =
                          KinematicDof{dof, b.type, component, support_values.quadrature_point(i), function};
                      }
                  }
                else if (b.type == io::BoundaryType::non_reflecting)
                  {
                    // Lumped dashpot: node k gets int N_k dA * (rho c_p n n + rho c_s (I - n n)).
                    const ElasticMaterial &m = material(cell->material_id());
                    lobatto_values.reinit(cell, f);
                    cell->get_dof_indices(cell_dofs);
                    std::map<unsigned int, std::array<types::global_dof_index, dim>> node_dofs;
                    std::map<unsigned int, Tensor<2, dim>>                           node_coefficient;
                    for (unsigned int i = 0; i < fe.n_dofs_per_cell(); ++i)
                      {
                        const auto [component, node] = fe.system_to_component_index(i);
                        node_dofs[node][component]   = cell_dofs[i];
                        if (component != 0)
                          continue;
                        for (const unsigned int q : lobatto_values.quadrature_point_indices())
                          {
                            const double w = lobatto_values.shape_value_component(i, q, 0) * lobatto_values.JxW(q);
                            if (w == 0.0)
                              continue;
                            const Tensor<1, dim> &n  = lobatto_values.normal_vector(q);
                            const Tensor<2, dim>  nn = outer_product(n, n);
                            node_coefficient[node] += w * m.density *
                                                      (m.p_wave_speed() * nn +
                                                       m.s_wave_speed() * (unit_symmetric_tensor<dim>() - nn));
                          }
                      }
                    for (const auto &[node, coefficient] : node_coefficient)
                      if (owned.is_element(node_dofs[node][0]) &&
                          !hanging_constraints.is_constrained(node_dofs[node][0]))
                        dashpot[node_dofs[node]] += coefficient;
                  }
                else if (b.type == io::BoundaryType::traction && cell->is_locally_owned())
                  {
                    gauss_values.reinit(cell, f);
                    TractionFace face;
                    face.function = function;
                    cell->get_dof_indices(cell_dofs);
                    face.dofs = cell_dofs;
                    face.component.resize(cell_dofs.size());
                    for (unsigned int i = 0; i < cell_dofs.size(); ++i)
                      face.component[i] = fe.system_to_component_index(i).first;
                    face.points = gauss_values.get_quadrature_points();
                    face.shape_JxW.reinit(gauss.size(), cell_dofs.size());
                    for (unsigned int q = 0; q < gauss.size(); ++q)
                      for (unsigned int i = 0; i < cell_dofs.size(); ++i)
                        face.shape_JxW(q, i) = gauss_values.shape_value_component(i, q, face.component[i]) *
                                               gauss_values.JxW(q);
                    traction_faces.push_back(std::move(face));
                  }
              }
          }
      }
    for (const auto &[index, k] : kinematic)
      {
        kinematic_dofs.push_back(k);
        inverse_mass[index] = 0.0; // the support carries whatever force the motion needs
      }
    for (const auto &[dofs, coefficient] : dashpot)
      dashpot_nodes.push_back(DashpotNode{dofs, coefficient});
  }

  template <int dim>
  void
  ElasticFarField<dim>::setup_initial_velocity()
  {
    const Quadrature<dim> support(fe.base_element(0).get_unit_support_points());
    FEValues<dim>         fe_values(mapping, fe, support, update_quadrature_points);
    std::vector<types::global_dof_index> dofs(fe.n_dofs_per_cell());
    // A node shared by several materials takes the velocity of the lowest material id, so the
    // result does not depend on the order cells are visited (or on the partition: owned and
    // ghost cells together see every cell around an owned node).
    const IndexSet &owned = dof_handler.locally_owned_dofs();
    std::map<types::global_dof_index, unsigned int> chosen_material;
    for (const auto &cell : dof_handler.active_cell_iterators())
      if (!cell->is_artificial() && is_element_cell(cell))
        {
          fe_values.reinit(cell);
          cell->get_dof_indices(dofs);
          const unsigned int         id       = cell->material_id();
          const FunctionParser<dim> *function = velocity_functions.at(id);
          for (unsigned int i = 0; i < fe.n_dofs_per_cell(); ++i)
            if (owned.is_element(dofs[i]))
              {
                const auto it = chosen_material.find(dofs[i]);
                if (it != chosen_material.end() && it->second <= id)
                  continue;
                chosen_material[dofs[i]]     = id;
                const auto [component, node] = fe.system_to_component_index(i);
                v[dofs[i]] = function->value(fe_values.quadrature_point(node), component);
              }
        }
    hanging_constraints.distribute(v);
    // Kinematic conditions hold from the start: u = g(0) for prescribed displacements.
    for (const auto &k : kinematic_dofs)
      if (k.type == io::BoundaryType::fixed)
        v[k.index] = 0.0;
      else if (k.type == io::BoundaryType::displacement)
        {
          k.function->set_time(0.0);
          u[k.index] = k.function->value(k.location, k.component);
        }
    hanging_constraints.distribute(u);
    u.update_ghost_values();
    v.update_ghost_values();
  }

  template <int dim>
  void
  ElasticFarField<dim>::setup_probes()
  {
    const unsigned int rank = Utilities::MPI::this_mpi_process(comm);
    probes.clear();
    for (const auto &p : input.probes)
      {
        Probe probe;
        probe.name = p.name;
        Point<dim> x;
        for (unsigned int d = 0; d < dim; ++d)
          x[d] = p.location[d];
        unsigned int found = numbers::invalid_unsigned_int;
        bool         in_element = false;
        try
          {
            const auto cell_and_point = GridTools::find_active_cell_around_point(mapping, dof_handler, x);
            if (cell_and_point.first.state() == IteratorState::valid && cell_and_point.first->is_locally_owned())
              {
                found                 = rank;
                in_element            = is_element_cell(cell_and_point.first);
                probe.cell            = cell_and_point.first;
                probe.reference_point = GeometryInfo<dim>::project_to_unit_cell(cell_and_point.second);
              }
          }
        catch (const std::exception &)
          {}
        const unsigned int owner = Utilities::MPI::min(found, comm);
        if (owner == numbers::invalid_unsigned_int)
          throw InputError(input.file, "Probe " + p.name + "/location", "the point lies outside the mesh");
        probe.owned      = owner == rank;
        probe.in_element = Utilities::MPI::max(probe.owned && in_element ? 1u : 0u, comm) == 1;
        probes.push_back(probe);
      }
  }

  template <int dim>
  void
  ElasticFarField<dim>::compute_stable_time_step()
  {
    // Largest eigenvalue of M_e^-1 K_e over the elements bounds the global one (Irons 1970;
    // Belytschko, Liu & Moran 2000, Sec. 6.3.2), so dt_crit = 2 / omega_max,e is a safe
    // CFL limit for any element shape. Elements of equal shape and material share the solve.
    FEValues<dim> stiffness_values(mapping, fe, QGauss<dim>(fe.degree + 1), update_gradients | update_JxW_values);
    FEValues<dim> mass_values(mapping, fe, QGaussLobatto<dim>(fe.degree + 1), update_values | update_JxW_values);
    const unsigned int n = fe.n_dofs_per_cell();
    FullMatrix<double> K_e(n, n);
    std::map<std::vector<long long>, double> cache;
    double omega_max = 0;
    double h         = std::numeric_limits<double>::max();
    for (const auto &cell : dof_handler.active_cell_iterators())
      if (cell->is_locally_owned())
        {
          h       = std::min(h, cell->minimum_vertex_distance());
          auto it = cache.find(cell_shape_key(cell));
          if (it == cache.end())
            {
              // Geometry only (a cell without elements has no dofs, and its bound still counts).
              const typename Triangulation<dim>::cell_iterator geometry(cell);
              const ElasticMaterial &m = material(cell->material_id());
              stiffness_values.reinit(geometry);
              cell_stiffness(stiffness_values, Lame{m.lambda, m.mu}, K_e);
              mass_values.reinit(geometry);
              Eigen::VectorXd inv_sqrt_m(n);
              for (unsigned int i = 0; i < n; ++i)
                {
                  const unsigned int c = fe.system_to_component_index(i).first;
                  double             mi = 0;
                  for (const unsigned int q : mass_values.quadrature_point_indices())
                    mi += m.density * std::pow(mass_values.shape_value_component(i, q, c), 2) * mass_values.JxW(q);
                  inv_sqrt_m[i] = 1.0 / std::sqrt(mi);
                }
              Eigen::MatrixXd A(n, n);
              for (unsigned int i = 0; i < n; ++i)
                for (unsigned int j = 0; j < n; ++j)
                  A(i, j) = inv_sqrt_m[i] * K_e(i, j) * inv_sqrt_m[j];
              const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(A, Eigen::EigenvaluesOnly);
              it = cache.emplace(cell_shape_key(cell), std::sqrt(std::max(0.0, solver.eigenvalues().maxCoeff()))).first;
            }
          omega_max = std::max(omega_max, it->second);
        }
    omega_max = Utilities::MPI::max(omega_max, comm);
    h_min     = Utilities::MPI::min(h, comm);
    stable_dt = omega_max > 0 ? 2.0 / omega_max : std::numeric_limits<double>::max();

    // Dashpots lower the limit: a node of mass m with damping c and frequency omega is stable
    // for dt <= 2/omega (sqrt(1 + xi^2) - xi), xi = c / (2 m omega) (Belytschko, Liu & Moran
    // 2000, Eq. 6.3.34). c is bounded by the largest row sum of the node's coefficient.
    double dashpot_dt = std::numeric_limits<double>::max();
    for (const auto &node : dashpot_nodes)
      {
        double c = 0;
        for (unsigned int i = 0; i < dim; ++i)
          {
            double row = 0;
            for (unsigned int j = 0; j < dim; ++j)
              row += std::abs(node.coefficient[i][j]);
            c = std::max(c, row);
          }
        const double m  = mass[node.dofs[0]];
        const double xi = c / (2.0 * m * omega_max);
        dashpot_dt      = std::min(dashpot_dt, 2.0 / omega_max * (std::sqrt(1.0 + xi * xi) - xi));
      }
    stable_dt = std::min(stable_dt, Utilities::MPI::min(dashpot_dt, comm));
  }

  template <int dim>
  std::array<double, 6>
  ElasticFarField<dim>::stress(const ElasticMaterial &m, const Tensor<2, dim> &grad_u)
  {
    double eps[3][3] = {};
    for (unsigned int i = 0; i < dim; ++i)
      for (unsigned int j = 0; j < dim; ++j)
        eps[i][j] = 0.5 * (grad_u[i][j] + grad_u[j][i]);
    const double tr = eps[0][0] + eps[1][1] + eps[2][2];
    // Plane strain in 2D: eps_zz = 0, sigma_zz = lambda tr(eps); plane stress: sigma_zz = 0 (lambda
    // is then the plane value).
    return {{m.lambda * tr + 2 * m.mu * eps[0][0], m.lambda * tr + 2 * m.mu * eps[1][1],
             m.plane_stress ? 0.0 : m.lambda * tr + 2 * m.mu * eps[2][2], 2 * m.mu * eps[0][1], 2 * m.mu * eps[1][2],
             2 * m.mu * eps[0][2]}};
  }

  template <int dim>
  void
  ElasticFarField<dim>::kick(const double h)
  {
    v.add(h, a);
  }

  template <int dim>
  void
  ElasticFarField<dim>::apply_kinematic_conditions(const double t, const double dt)
  {
    for (const auto &k : kinematic_dofs)
      {
        switch (k.type)
          {
            case io::BoundaryType::fixed:
              v[k.index] = 0.0;
              break;
            case io::BoundaryType::velocity:
              k.function->set_time(t + 0.5 * dt);
              v[k.index] = k.function->value(k.location, k.component);
              break;
            case io::BoundaryType::displacement:
              k.function->set_time(t + dt);
              v[k.index] = (k.function->value(k.location, k.component) - u[k.index]) / dt;
              break;
            default:
              break;
          }
      }
  }

  template <int dim>
  void
  ElasticFarField<dim>::drift(const double dt)
  {
    du.equ(dt, v);
    u += du;
  }

  template <int dim>
  void
  ElasticFarField<dim>::update_ghosts()
  {
    hanging_constraints.distribute(u);
    u.update_ghost_values();
  }

  template <int dim>
  void
  ElasticFarField<dim>::assemble_traction(const double t, VectorType &f)
  {
    Vector<double> value(dim);
    Vector<double> local(fe.n_dofs_per_cell());
    for (const auto &face : traction_faces)
      {
        face.function->set_time(t);
        local = 0;
        for (unsigned int q = 0; q < face.points.size(); ++q)
          {
            face.function->vector_value(face.points[q], value);
            for (unsigned int i = 0; i < face.dofs.size(); ++i)
              local(i) += face.shape_JxW(q, i) * value[face.component[i]];
          }
        hanging_constraints.distribute_local_to_global(local, face.dofs, f);
      }
  }

  template <int dim>
  void
  ElasticFarField<dim>::compute_accelerations(const double t)
  {
    op->apply(f_internal, u);

    f_applied = 0.0;
    // compress() is collective: decided by the input, not by whether this rank has faces.
    if (std::any_of(input.boundaries.begin(), input.boundaries.end(),
                    [](const auto &b) { return b.type == io::BoundaryType::traction; }))
      {
        assemble_traction(t, f_applied);
        f_applied.compress(VectorOperation::add);
      }
    for (const auto &node : dashpot_nodes)
      {
        Tensor<1, dim> velocity;
        for (unsigned int d = 0; d < dim; ++d)
          velocity[d] = v[node.dofs[d]];
        const Tensor<1, dim> force = -(node.coefficient * velocity);
        for (unsigned int d = 0; d < dim; ++d)
          f_applied[node.dofs[d]] += force[d];
      }
    f_total.equ(1.0, f_applied);
    f_total -= f_internal;
    if (coupled)
      f_total += f_coupling;
    a.equ(1.0, f_total);
    a.scale(inverse_mass);
  }

  template <int dim>
  void
  ElasticFarField<dim>::finish_step(const double t, const double dt)
  {
    for (const auto &k : kinematic_dofs)
      {
        double v_end = v[k.index];
        if (k.type == io::BoundaryType::velocity)
          {
            k.function->set_time(t);
            v_end = k.function->value(k.location, k.component);
          }
        else if (k.type == io::BoundaryType::displacement && dt > 0)
          {
            // Central difference of the prescribed displacement over one step around t.
            k.function->set_time(t + 0.5 * dt);
            const double ahead = k.function->value(k.location, k.component);
            k.function->set_time(t - 0.5 * dt);
            v_end = (ahead - k.function->value(k.location, k.component)) / dt;
          }
        // Support reaction r = m a - f with a = 2 (v_{n+1} - v_{n+1/2}) / dt.
        const double accel = dt > 0 ? 2.0 * (v_end - v[k.index]) / dt : 0.0;
        f_applied[k.index] += mass[k.index] * accel - f_total[k.index];
        v[k.index] = v_end;
      }
    hanging_constraints.distribute(v);
    if (dt > 0)
      {
        const double increment = 0.5 * (f_applied * du + f_applied_old * du);
        external_work += increment;
        work_magnitude += std::abs(increment);
      }
    f_applied_old = f_applied;
    refresh_energies();
    v.update_ghost_values();
  }

  template <int dim>
  void
  ElasticFarField<dim>::refresh_energies()
  {
    // The lumped mass is zero at hanging dofs, so they are not counted twice.
    double kinetic = 0;
    for (unsigned int i = 0; i < v.locally_owned_size(); ++i)
      kinetic += mass.local_element(i) * v.local_element(i) * v.local_element(i);
    current_energies.kinetic        = 0.5 * Utilities::MPI::sum(kinetic, comm);
    current_energies.strain         = 0.5 * (u * f_internal);
    current_energies.external_work  = external_work;
    current_energies.work_magnitude = work_magnitude;
  }

  // The vectors that carry over a step boundary: u, v, a (the next half kick) and f_applied_old
  // (the trapezoidal work of the next step); du, the forces and the coupling force are recomputed
  // before they are read.
  template <int dim>
  std::vector<double>
  ElasticFarField<dim>::save_checkpoint(const std::string &mesh_file) const
  {
    const std::vector<VectorType> ghosted = ghosted_state();
    parallel::distributed::SolutionTransfer<dim, VectorType> transfer(dof_handler);
    transfer.prepare_for_serialization(std::vector<const VectorType *>{&ghosted[0], &ghosted[1], &ghosted[2], &ghosted[3]});
    tria.save(mesh_file);
    return {external_work,
            work_magnitude,
            current_energies.kinetic,
            current_energies.strain,
            current_energies.external_work,
            current_energies.work_magnitude,
            current_energies.dissipated};
  }

  template <int dim>
  std::vector<VectorType>
  ElasticFarField<dim>::ghosted_state() const
  {
    const IndexSet          relevant = DoFTools::extract_locally_relevant_dofs(dof_handler);
    std::vector<VectorType> ghosted(4);
    const VectorType       *state[] = {&u, &v, &a, &f_applied_old};
    for (unsigned int k = 0; k < 4; ++k)
      {
        ghosted[k].reinit(dof_handler.locally_owned_dofs(), relevant, comm);
        ghosted[k].copy_locally_owned_data_from(*state[k]);
        ghosted[k].update_ghost_values();
      }
    return ghosted;
  }

  namespace
  {
    /// Read u, v, a and f_applied_old from a SolutionTransfer (a checkpoint or a repartition)
    /// into the far field's vectors: SolutionTransfer writes every dof of the owned cells, so the
    /// targets need the ghost entries.
    template <int dim, typename Read>
    void
    read_state(const DoFHandler<dim> &dof_handler, MPI_Comm comm, const std::array<VectorType *, 4> &state,
               const Read &read)
    {
      const IndexSet          relevant = DoFTools::extract_locally_relevant_dofs(dof_handler);
      std::vector<VectorType> loaded(4);
      for (auto &x : loaded)
        x.reinit(dof_handler.locally_owned_dofs(), relevant, comm);
      std::vector<VectorType *> targets{&loaded[0], &loaded[1], &loaded[2], &loaded[3]};
      read(targets);
      for (unsigned int k = 0; k < 4; ++k)
        state[k]->copy_locally_owned_data_from(loaded[k]);
      state[0]->update_ghost_values();
      state[1]->update_ghost_values();
    }
  } // namespace

  template <int dim>
  struct ElasticFarField<dim>::Carried
  {
    std::vector<VectorType>                                                     vectors;
    std::unique_ptr<parallel::distributed::SolutionTransfer<dim, VectorType>> transfer;
  };

  template <int dim>
  void
  ElasticFarField<dim>::prepare_repartition()
  {
    if (carried)
      throw std::logic_error("far field: prepare_repartition called twice");
    carried           = std::make_unique<Carried>();
    carried->vectors  = ghosted_state();
    carried->transfer = std::make_unique<parallel::distributed::SolutionTransfer<dim, VectorType>>(dof_handler);
    const auto &x     = carried->vectors;
    carried->transfer->prepare_for_coarsening_and_refinement(std::vector<const VectorType *>{&x[0], &x[1], &x[2], &x[3]});
  }

  template <int dim>
  void
  ElasticFarField<dim>::finish_repartition()
  {
    if (!carried)
      throw std::logic_error("far field: finish_repartition without prepare_repartition");
    if (with_roles)
      {
        // The active fe indices came with the owned cells; the other entries are not read.
        roles.assign(tria.n_active_cells(), 0);
        for (const auto &cell : dof_handler.active_cell_iterators())
          if (cell->is_locally_owned())
            roles[cell->active_cell_index()] = cell->active_fe_index() == 0 ? 1 : 0;
      }
    set_up_again();
    read_state(dof_handler, comm, {{&u, &v, &a, &f_applied_old}},
               [this](std::vector<VectorType *> &targets) { carried->transfer->interpolate(targets); });
    // The applied force is assembled with the constraints (nothing at hanging dofs); on refined
    // cells the interpolation would put a share there. (At a new node of a refined cell with a
    // loaded face it gives the mean of its parents' nodal forces for the next step's work
    // increment; the coupled model refines no such cell.)
    hanging_constraints.set_zero(f_applied_old);
    // The internal force of the carried u on this mesh: the strain energy reads it (refresh_energies).
    op->apply(f_internal, u);
    carried.reset();
    cell_outputs.clear();
  }

  template <int dim>
  void
  ElasticFarField<dim>::load_checkpoint(const std::vector<double> &scalars)
  {
    if (scalars.size() != 7)
      throw std::invalid_argument("far field checkpoint: 7 scalars expected, got " + std::to_string(scalars.size()));
    parallel::distributed::SolutionTransfer<dim, VectorType> transfer(dof_handler);
    read_state(dof_handler, comm, {{&u, &v, &a, &f_applied_old}},
               [&transfer](std::vector<VectorType *> &targets) { transfer.deserialize(targets); });
    external_work                   = scalars[0];
    work_magnitude                  = scalars[1];
    current_energies.kinetic        = scalars[2];
    current_energies.strain         = scalars[3];
    current_energies.external_work  = scalars[4];
    current_energies.work_magnitude = scalars[5];
    current_energies.dissipated     = scalars[6];
  }

  template <int dim>
  bool
  ElasticFarField<dim>::state_is_finite() const
  {
    // A NaN or Inf anywhere makes the l2 norm non-finite; the norm is reduced over ranks.
    return std::isfinite(u.l2_norm()) && std::isfinite(v.l2_norm());
  }

  template <int dim>
  double
  ElasticFarField<dim>::total_mass() const
  {
    // Each node carries its mass once per component.
    return mass.l1_norm() / dim;
  }

  template <int dim>
  std::array<double, 3>
  ElasticFarField<dim>::momentum() const
  {
    std::array<double, 3> p{{0, 0, 0}};
    for (unsigned int d = 0; d < dim; ++d)
      {
        ComponentMask mask(dim, false);
        mask.set(d, true);
        for (const auto g : DoFTools::extract_dofs(dof_handler, mask))
          p[d] += mass[g] * v[g];
      }
    std::array<double, 3> total{{0, 0, 0}};
    Utilities::MPI::sum(ArrayView<const double>(p.data(), 3), comm, ArrayView<double>(total.data(), 3));
    return total;
  }

  template <int dim>
  std::vector<ProbeValues>
  ElasticFarField<dim>::probe_values() const
  {
    std::vector<double> packed(probes.size() * 12, 0.0);
    for (unsigned int p = 0; p < probes.size(); ++p)
      if (probes[p].owned && probes[p].in_element)
        {
          const Quadrature<dim> at(std::vector<Point<dim>>{probes[p].reference_point});
          FEValues<dim>         fe_values(mapping, fe, at, update_values | update_gradients);
          fe_values.reinit(probes[p].cell);
          std::vector<Vector<double>>              values(1, Vector<double>(dim));
          std::vector<std::vector<Tensor<1, dim>>> grads(1, std::vector<Tensor<1, dim>>(dim));
          fe_values.get_function_values(u, values);
          fe_values.get_function_gradients(u, grads);
          Tensor<2, dim> grad;
          for (unsigned int d = 0; d < dim; ++d)
            {
              packed[p * 12 + d] = values[0][d];
              grad[d]            = grads[0][d];
            }
          fe_values.get_function_values(v, values);
          for (unsigned int d = 0; d < dim; ++d)
            packed[p * 12 + 3 + d] = values[0][d];
          const auto s = stress(material(probes[p].cell->material_id()), grad);
          for (unsigned int c = 0; c < 6; ++c)
            packed[p * 12 + 6 + c] = s[c];
        }
    MPI_Allreduce(MPI_IN_PLACE, packed.data(), static_cast<int>(packed.size()), MPI_DOUBLE, MPI_SUM, comm);
    std::vector<ProbeValues> result(probes.size());
    for (unsigned int p = 0; p < probes.size(); ++p)
      for (unsigned int c = 0; c < 3; ++c)
        {
          result[p].u[c]          = packed[p * 12 + c];
          result[p].v[c]          = packed[p * 12 + 3 + c];
          result[p].stress[c]     = packed[p * 12 + 6 + c];
          result[p].stress[c + 3] = packed[p * 12 + 9 + c];
        }
    return result;
  }

  template <int dim>
  std::vector<std::array<double, 6>>
  ElasticFarField<dim>::cell_centre_stresses() const
  {
    std::vector<std::array<double, 6>> out(tria.n_active_cells());
    for (auto &s : out)
      s.fill(std::numeric_limits<double>::quiet_NaN());
    Point<dim> centre;
    for (unsigned int d = 0; d < dim; ++d)
      centre[d] = 0.5;
    const Quadrature<dim>                    at(std::vector<Point<dim>>{centre});
    FEValues<dim>                            fe_values(mapping, fe, at, update_gradients);
    std::vector<std::vector<Tensor<1, dim>>> grads(1, std::vector<Tensor<1, dim>>(dim));
    for (const auto &cell : dof_handler.active_cell_iterators())
      if (cell->is_locally_owned() && is_element_cell(cell))
        {
          fe_values.reinit(cell);
          fe_values.get_function_gradients(u, grads);
          Tensor<2, dim> grad;
          for (unsigned int d = 0; d < dim; ++d)
            grad[d] = grads[0][d];
          out[cell->active_cell_index()] = stress(material(cell->material_id()), grad);
        }
    return out;
  }

  template <int dim>
  std::string
  ElasticFarField<dim>::write_vtu(const std::string &folder, const unsigned int counter, const double t) const
  {
    // u and v carry up-to-date ghosts after update_ghosts()/finish_step().
    VectorType u_out(u), v_out(v);
    u_out.update_ghost_values();
    v_out.update_ghost_values();

    StressPostprocessor<dim> stress_post(materials);
    DataOut<dim>             data_out;
    data_out.attach_dof_handler(dof_handler);
    const std::vector<DataComponentInterpretation::DataComponentInterpretation> vector_kind(
      dim, DataComponentInterpretation::component_is_part_of_vector);
    data_out.add_data_vector(u_out, std::vector<std::string>(dim, "displacement"),
                             DataOut<dim>::type_dof_data, vector_kind);
    data_out.add_data_vector(v_out, std::vector<std::string>(dim, "velocity"), DataOut<dim>::type_dof_data,
                             vector_kind);
    data_out.add_data_vector(u_out, stress_post);
    Vector<float> material_id(tria.n_active_cells()), rank(tria.n_active_cells());
    const unsigned int this_rank = Utilities::MPI::this_mpi_process(comm);
    for (const auto &cell : tria.active_cell_iterators())
      if (cell->is_locally_owned())
        {
          material_id(cell->active_cell_index()) = cell->material_id();
          rank(cell->active_cell_index())        = this_rank;
        }
    data_out.add_data_vector(material_id, "material_id", DataOut<dim>::type_cell_data);
    data_out.add_data_vector(rank, "rank", DataOut<dim>::type_cell_data);
    for (const auto &[name, values] : cell_outputs)
      data_out.add_data_vector(values, name, DataOut<dim>::type_cell_data);
    data_out.build_patches(mapping, fe.degree);

    DataOutBase::VtkFlags flags;
    flags.time            = t;
    flags.cycle           = counter;
    flags.compression_level = DataOutBase::VtkFlags::best_speed;
    data_out.set_flags(flags);

    const unsigned int n_ranks = Utilities::MPI::n_mpi_processes(comm);
    const std::string  stem    = "solution_" + Utilities::int_to_string(counter, 5);
    if (n_ranks == 1)
      {
        AtomicFile file(folder + "/" + stem + ".vtu");
        data_out.write_vtu(file.stream());
        file.commit();
        return stem + ".vtu";
      }
    {
      AtomicFile file(folder + "/" + stem + "." + Utilities::int_to_string(this_rank, 4) + ".vtu");
      data_out.write_vtu(file.stream());
      file.commit();
    }
    // The record is written after every piece exists.
    MPI_Barrier(comm);
    if (this_rank == 0)
      {
        std::vector<std::string> pieces;
        for (unsigned int r = 0; r < n_ranks; ++r)
          pieces.push_back(stem + "." + Utilities::int_to_string(r, 4) + ".vtu");
        AtomicFile record(folder + "/" + stem + ".pvtu");
        data_out.write_pvtu_record(record.stream(), pieces);
        record.commit();
      }
    return stem + ".pvtu";
  }

  template class ElasticFarField<2>;
  template class ElasticFarField<3>;
} // namespace shard::fem
