// The elastic finite-element far field: small-strain linear elasticity on FE_Q(p)^dim
// (p = 1, 2; plane strain in 2D) with the mass lumped by QGaussLobatto(p+1) quadrature
// (diagonal because the Gauss-Lobatto points are the nodes), advanced by the shared explicit
// integrator through the ExplicitSystem interface. Boundary conditions by boundary id: fixed,
// prescribed velocity or displacement per component (muParser in x, y, z, t), traction, free,
// and the Lysmer-Kuhlemeyer (1969) dashpot t = -rho c_p (v.n) n - rho c_s (v - (v.n) n).
// Distributed over MPI by p4est (parallel::distributed::Triangulation) with ghosted
// LinearAlgebra::distributed vectors.
#pragma once

#include <shard/fem/elastic_operator.h>
#include <shard/io/input.h>
#include <shard/time/explicit_system.h>

#include <deal.II/base/function_parser.h>
#include <deal.II/distributed/tria.h>
#include <deal.II/dofs/dof_handler.h>
#include <deal.II/fe/fe_system.h>
#include <deal.II/fe/mapping.h>
#include <deal.II/fe/mapping_q.h>
#include <deal.II/hp/fe_collection.h>
#include <deal.II/lac/affine_constraints.h>
#include <deal.II/lac/vector.h>
#include <deal.II/matrix_free/matrix_free.h>

#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace shard::fem
{
  /// Elastic constants of a material id, derived once. In 2D plane stress lambda is the plane
  /// value 2 lambda mu / (lambda + 2 mu) and sigma_zz = 0 (Timoshenko & Goodier; docs/theory.md).
  struct ElasticMaterial
  {
    double density = 0, lambda = 0, mu = 0;
    bool   plane_stress = false;
    double p_wave_speed() const { return std::sqrt((lambda + 2 * mu) / density); }
    double s_wave_speed() const { return std::sqrt(mu / density); }
  };

  /// The elastic constants of the far field by material id.
  using MaterialTable = std::map<unsigned int, ElasticMaterial>;

  /// The constants of a material of density rho, bulk modulus K and shear modulus G: lambda =
  /// K - 2 G / 3, mu = G; in 2D plane stress lambda becomes the plane value (see ElasticMaterial).
  ElasticMaterial make_elastic_material(double density, double bulk_modulus, double shear_modulus, int dim,
                                        bool plane_stress);
  /// The table of the deck's Material sections (their density, bulk and shear modulus keys) for
  /// a far field of dimension `dim`.
  MaterialTable elastic_materials(const io::Input &input, int dim);

  /// Values recorded at a probe: u, v (3 components, zero beyond dim) and the Cauchy stress
  /// in the order xx, yy, zz, xy, yz, xz.
  struct ProbeValues
  {
    std::array<double, 3> u{}, v{};
    std::array<double, 6> stress{};
  };

  /// An affine field over a cell: value(x) = value + gradient (x - centre), for u, v and a (what
  /// a cell that gets elements back takes at its new nodes; see set_cell_roles).
  template <int dim>
  struct AffineState
  {
    dealii::Point<dim>                    centre;
    std::array<dealii::Tensor<1, dim>, 3> value;    ///< u, v, a at the centre
    std::array<dealii::Tensor<2, dim>, 3> gradient; ///< their gradients
  };

  /// What set_cell_roles did (sums over the ranks).
  struct RoleChange
  {
    dealii::types::global_dof_index dofs_before = 0, dofs_after = 0;
    std::size_t to_particles = 0, to_elements = 0; ///< cells that lost, gained their elements
    std::size_t copied = 0;  ///< owned dofs whose node had a dof before (values copied)
    std::size_t filled = 0;  ///< owned new dofs (values from the cells' affine states)
  };

  template <int dim>
  class ElasticFarField : public time::ExplicitSystem
  {
  public:
    /// The affine state of a locally owned cell that gets its elements back (set_cell_roles).
    using CellState = std::function<AffineState<dim>(const typename dealii::DoFHandler<dim>::active_cell_iterator &)>;

    /// Sets up dofs, mass, operator, boundary conditions and initial velocity.
    /// Throws InputError for bad expressions or probes outside the mesh.
    /// `weight` (optional): the share of the elastic energy and mass carried by the elements at
    /// a point of a cell (the coupled model: 1 where the elements carry the field, 0 in cells
    /// left to the particles, coupling/); stiffness and lumped mass are weighted at their
    /// quadrature points. The stable step stays the unweighted element bound.
    ElasticFarField(const io::Input &input, const dealii::parallel::distributed::Triangulation<dim> &tria,
                    PointWeight<dim> weight = {});
    /// The same with the elastic constants from `materials` (every material id of the mesh must
    /// be there; the coupled model gives the laws' reference constants) instead of the deck's
    /// Material keys. The deck still gives the boundary conditions, probes, the initial
    /// velocities, the degree and the operator.
    ElasticFarField(const io::Input &input, const dealii::parallel::distributed::Triangulation<dim> &tria,
                    MaterialTable materials, PointWeight<dim> weight = {});
    /// With cell roles (hp mode): `fe_cell[c]` (by active cell index, read on the locally owned
    /// cells) is 1 where the elements carry the field and 0 for a cell left to the particles,
    /// which gets FE_Nothing: no dofs, no mass, no stiffness (a vertex touched only by such cells
    /// has no dof). The stable step stays the bound over all cells, so a change of roles cannot
    /// lower it. Probes in a cell without elements read zeros (see probe_in_element).
    ElasticFarField(const io::Input &input, const dealii::parallel::distributed::Triangulation<dim> &tria,
                    MaterialTable materials, PointWeight<dim> weight, const std::vector<std::uint8_t> &fe_cell);
    ~ElasticFarField() override;

    // ExplicitSystem
    double stable_time_step() const override { return stable_dt; }
    void   kick(double h) override;
    void   apply_kinematic_conditions(double t, double dt) override;
    void   drift(double dt) override;
    void   update_ghosts() override;
    void   compute_accelerations(double t) override;
    void   finish_step(double t, double dt) override;
    bool   state_is_finite() const override;
    time::Energies energies() const override { return current_energies; }
    /// The energies of the current u, v and the last force evaluation (finish_step computes
    /// them; call after a change of roles and a new force evaluation between steps; collective).
    void           refresh_energies();

    /// Write the current fields (displacement, velocity, stress, von Mises, pressure, material
    /// id, rank) as VTU (one rank) or VTU pieces and a PVTU record (several ranks), each file
    /// written under a temporary name and renamed. Returns the file name to list in the PVD.
    std::string write_vtu(const std::string &folder, unsigned int counter, double t) const;

    /// An extra cell field written by write_vtu from now on (one value per active cell, e.g. the
    /// coupled model's beta).
    void add_cell_output(const std::string &name, std::vector<float> values);

    /// Probe values, valid on rank 0 (collective call).
    std::vector<ProbeValues> probe_values() const;
    /// Whether probe p lies in a cell with elements (false: its values are zeros, for the caller
    /// to fill; the same on every rank).
    bool probe_in_element(unsigned int p) const { return probes.at(p).in_element; }
    /// The stress at the centre of each locally owned element cell, Voigt xx, yy, zz, xy, yz, xz
    /// [Pa], by active cell index (NaN elsewhere); u's ghosts must be current.
    std::vector<std::array<double, 6>> cell_centre_stresses() const;
    /// Change the cell roles of a far field built with them, between steps (collective; the mesh
    /// is unchanged). The dofs, constraints, MatrixFree object, operator, lumped mass, boundary
    /// lists and probes are set up again. A node that had a dof keeps its u, v, a and last applied
    /// force exactly (copied through its vertex); a new node (touched only by cells without
    /// elements before) takes the mean over its cells that gain elements of their `fit` (exact
    /// for an affine field), with no applied force (a loaded face keeps its elements). The stable
    /// step is the bound over all cells, so it does not change (std::logic_error if it did).
    RoleChange set_cell_roles(const std::vector<std::uint8_t> &fe_cell, const CellState &fit);
    /// Replace (or add) a cell field written by write_vtu.
    void set_cell_output(const std::string &name, std::vector<float> values);
    /// Whether the far field has cell roles (hp mode with FE_Nothing cells allowed).
    bool has_cell_roles() const { return with_roles; }
    /// Whether the active cell `cell` carries elements (always without roles); valid on locally
    /// owned and ghost cells.
    bool is_element_cell(const typename dealii::DoFHandler<dim>::active_cell_iterator &cell) const
    {
      return !with_roles || cell->active_fe_index() == 0;
    }

    /// The dof of each component at every vertex of an element cell this rank sees (locally
    /// owned or ghost), by vertex index. A vertex touched only by cells without elements has none.
    /// Q1 fields by vertex: the role change, the hanging constraints under FE_Nothing and the
    /// coupling's consistency correction read it.
    std::map<unsigned int, std::array<dealii::types::global_dof_index, dim>> vertex_dofs() const;

    /// Sum over ranks of the lumped mass of component 0 (equals the body's mass) [kg].
    double total_mass() const;
    /// Linear momentum of the nodes, sum of lumped mass times velocity per component [kg m/s]
    /// (collective; hanging dofs carry no mass).
    std::array<double, 3> momentum() const;
    /// Smallest cell diameter over ranks [m].
    double minimum_cell_size() const { return h_min; }

    dealii::types::global_dof_index n_dofs() const { return dof_handler.n_dofs(); }
    const dealii::DoFHandler<dim>  &get_dof_handler() const { return dof_handler; }
    const ElasticOperator          &get_operator() const { return *op; }
    const dealii::MatrixFree<dim, double> &get_matrix_free() const { return matrix_free; }

    VectorType       &displacement() { return u; }
    VectorType       &velocity() { return v; }
    const VectorType &displacement() const { return u; }
    const VectorType &velocity() const { return v; }
    const VectorType &lumped_mass() const { return mass; }
    const dealii::Mapping<dim> &get_mapping() const { return mapping; }
    /// The hanging-node constraints of the mesh (empty without local refinement).
    const dealii::AffineConstraints<double> &get_hanging_constraints() const { return hanging_constraints; }

    /// Coupling hook: a nodal force vector added to the total force in compute_accelerations
    /// from the first call of this accessor on (the tie's forces, coupling/); the caller fills it
    /// (compress(add)) before each compute_accelerations.
    VectorType &coupling_force();
    /// The elastic constants of a material id (throws std::out_of_range if unknown).
    const ElasticMaterial &elastic_material(unsigned int id) const { return materials.at(id); }
    /// f_total (applied - internal + coupling) of the last compute_accelerations [N].
    const VectorType &total_force() const { return f_total; }
    /// f_internal of the last compute_accelerations (K u, weighted) [N].
    const VectorType &internal_force() const { return f_internal; }

    /// Cauchy stress (xx, yy, zz, xy, yz, xz) from a displacement gradient at a cell.
    static std::array<double, 6> stress(const ElasticMaterial &m, const dealii::Tensor<2, dim> &grad_u);

    /// Checkpoint (collective): u, v, a and the last step's applied force are attached to the
    /// cells and written with the refinement by Triangulation::save to `mesh_file` (deal.II's
    /// SolutionTransfer serialisation: readable on any number of ranks); the accumulated work
    /// and the energies are returned for the caller to store.
    std::vector<double> save_checkpoint(const std::string &mesh_file) const;
    /// Restore them into a far field built on a triangulation that io::create_mesh restored from
    /// that file (collective). `scalars`: what save_checkpoint returned.
    void load_checkpoint(const std::vector<double> &scalars);

    /// Move to a new partition of the mesh (collective), in two calls around the caller's
    /// Triangulation::repartition(): prepare_repartition attaches u, v, a and the last applied
    /// force to the cells (deal.II's SolutionTransfer); finish_repartition sets the far field up
    /// again on the new partition and reads them back, exactly. The cell roles travel with their
    /// cells (deal.II's DoFHandler carries the active fe indices). The cell outputs are dropped
    /// (they are by active cell index, which the move changes): the caller adds them again. The
    /// far field's point weight is called again by the set-up, so whatever it reads must follow
    /// the new partition before finish_repartition.
    void prepare_repartition();
    void finish_repartition();

  private:
    struct KinematicDof
    {
      dealii::types::global_dof_index index; // global index (locally owned)
      io::BoundaryType                type;
      unsigned int                    component;
      dealii::Point<dim>              location;
      dealii::FunctionParser<dim>    *function; // nullptr for fixed
    };
    struct DashpotNode
    {
      std::array<dealii::types::global_dof_index, dim> dofs;
      dealii::Tensor<2, dim>                           coefficient; // [N s / m]
    };
    struct TractionFace
    {
      std::vector<dealii::types::global_dof_index> dofs;      // of the cell
      std::vector<unsigned int>                    component; // per cell dof
      std::vector<dealii::Point<dim>>              points;    // quadrature points
      dealii::FullMatrix<double>                   shape_JxW; // [q][i]
      dealii::FunctionParser<dim>                 *function;
    };
    struct Probe
    {
      std::string                                    name;
      bool                                           owned = false;
      typename dealii::DoFHandler<dim>::active_cell_iterator cell;
      dealii::Point<dim>                             reference_point;
      bool                                           in_element = true; ///< on every rank
    };

    const io::Input                                          &input;
    const dealii::parallel::distributed::Triangulation<dim>  &tria;
    MPI_Comm                                                  comm;
    dealii::FESystem<dim>                                     fe;
    /// With roles: {FE_Q(p)^dim, FE_Nothing^dim} (active fe index 0 or 1); the DoFHandler is hp
    /// from its first distribute_dofs, as deal.II requires of a handler that is to change roles.
    dealii::hp::FECollection<dim>                             collection;
    bool                                                      with_roles = false;
    std::vector<std::uint8_t>                                 roles; ///< fe_cell by active cell index
    dealii::MappingQ<dim>                                     mapping;
    dealii::DoFHandler<dim>                                   dof_handler;
    dealii::AffineConstraints<double>                         hanging_constraints;
    dealii::MatrixFree<dim, double>                           matrix_free;
    std::unique_ptr<ElasticOperator>                          op;
    std::map<unsigned int, ElasticMaterial>                   materials;

    VectorType u, v, a, du, mass, inverse_mass, f_internal, f_applied, f_applied_old, f_total, f_coupling;
    PointWeight<dim> weight;
    std::vector<std::pair<std::string, dealii::Vector<float>>> cell_outputs;
    bool             coupled = false; ///< a coupling force is added

    std::vector<std::unique_ptr<dealii::FunctionParser<dim>>> functions;
    /// Parsed once at construction: per Boundary section (nullptr for fixed, free and
    /// non-reflecting), and per material id (its initial velocity).
    std::vector<dealii::FunctionParser<dim> *>                boundary_functions;
    std::map<unsigned int, dealii::FunctionParser<dim> *>     velocity_functions;
    std::vector<KinematicDof>                                 kinematic_dofs;
    std::vector<DashpotNode>                                  dashpot_nodes;
    std::vector<TractionFace>                                 traction_faces;
    std::vector<Probe>                                        probes;

    double         stable_dt = 0;
    double         h_min     = 0;
    double         external_work  = 0;
    double         work_magnitude = 0;
    time::Energies current_energies;
    struct Carried; ///< the state attached to the cells between prepare_ and finish_repartition
    std::unique_ptr<Carried> carried;

    /// u, v, a and f_applied_old as vectors with this rank's relevant dofs as ghosts.
    std::vector<VectorType> ghosted_state() const;

    ElasticFarField(const io::Input &input, const dealii::parallel::distributed::Triangulation<dim> &tria,
                    MaterialTable materials, PointWeight<dim> weight, const std::vector<std::uint8_t> *fe_cell);

    const ElasticMaterial &material(unsigned int id) const { return materials.at(id); }
    dealii::FunctionParser<dim> *make_function(const std::string &expressions, const std::string &key,
                                               bool time_dependent);
    /// The set-up steps, each callable again: dofs and constraints, the MatrixFree object and the
    /// vectors, the operator, the lumped mass, the boundary lists (cleared first).
    /// The set-up steps that follow the mesh or the cell roles (all but the initial velocity).
    void set_up_again();
    void setup_dofs();
    void constrain_under_cells_without_elements();
    void setup_operator();
    void setup_mass();
    void setup_boundary_conditions();
    void setup_initial_velocity();
    void setup_probes();
    void compute_stable_time_step();
    void assemble_traction(double t, VectorType &f);
  };
} // namespace shard::fem
