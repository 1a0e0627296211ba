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
#include <deal.II/lac/affine_constraints.h>
#include <deal.II/lac/vector.h>
#include <deal.II/matrix_free/matrix_free.h>

#include <array>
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

  /// Values recorded at a probe: u, v (3 components, zero beyond dim) and the Cauchy stress
  /// in the order xx, yy, zz, xy, yz, xz.
  struct ProbeValues
  {
    std::array<double, 3> u{}, v{};
    std::array<double, 6> stress{};
  };

  template <int dim>
  class ElasticFarField : public time::ExplicitSystem
  {
  public:
    /// Sets up dofs, mass, operator, boundary conditions and initial velocity.
    /// Throws InputError for bad expressions or probes outside the mesh.
    /// `weight` (optional): the share of the elastic energy and mass carried by the elements at
    /// a point of a cell (the coupled model: 1 where the elements carry the field, 0 in cells
    /// left to the particles, coupling/); stiffness and lumped mass are weighted at their
    /// quadrature points. The stable step stays the unweighted element bound.
    ElasticFarField(const io::Input &input, const dealii::parallel::distributed::Triangulation<dim> &tria,
                    PointWeight<dim> weight = {});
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

    /// Write the current fields (displacement, velocity, stress, von Mises, pressure, material
    /// id, rank) as VTU (one rank) or VTU pieces and a PVTU record (several ranks), each file
    /// written under a temporary name and renamed. Returns the file name to list in the PVD.
    std::string write_vtu(const std::string &folder, unsigned int counter, double t) const;

    /// An extra cell field written by write_vtu from now on (one value per active cell, e.g. the
    /// coupled model's beta).
    void add_cell_output(const std::string &name, std::vector<float> values);

    /// Probe values, valid on rank 0 (collective call).
    std::vector<ProbeValues> probe_values() const;

    /// Sum over ranks of the lumped mass of component 0 (equals the body's mass) [kg].
    double total_mass() const;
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
    };

    const io::Input                                          &input;
    const dealii::parallel::distributed::Triangulation<dim>  &tria;
    MPI_Comm                                                  comm;
    dealii::FESystem<dim>                                     fe;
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
    std::vector<KinematicDof>                                 kinematic_dofs;
    std::vector<DashpotNode>                                  dashpot_nodes;
    std::vector<TractionFace>                                 traction_faces;
    std::vector<Probe>                                        probes;

    double         stable_dt = 0;
    double         h_min     = 0;
    double         external_work  = 0;
    double         work_magnitude = 0;
    time::Energies current_energies;

    const ElasticMaterial &material(unsigned int id) const { return materials.at(id); }
    dealii::FunctionParser<dim> *make_function(const std::string &expressions, const std::string &key,
                                               bool time_dependent);
    void setup_mass();
    void setup_boundary_conditions();
    void setup_initial_velocity();
    void setup_probes();
    void compute_stable_time_step();
    void assemble_traction(double t, VectorType &f);
  };
} // namespace shard::fem
