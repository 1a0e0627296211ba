// The coupled model (issue 5): the elastic FE far field and the peridynamic core on one
// background mesh, joined by an overlapping blended layer, advanced as ONE ExplicitSystem by the
// shared integrator (docs/architecture.md, docs/theory.md "Coupling").
//
// Energy and mass are split by beta (coupling/blending.h) with ONE quadrature in the blended
// region: the particles. A cell is either a PD cell (it holds particles, all free: no FE dofs
// act there, weight 0) or an FE cell (weight 1; its particles, if any, are tied). In an FE cell the
// elastic energy is the element's exact integral minus the particles' share,
//   E_FE = 1/2 u^T K u - sum_i beta_i V_i W_FE(eps_h(x_i)),
// and the particles add sum_i beta_i V_i W_PD,i; the mass is the element's (the particles' beta
// rho V is subtracted from and added to the same nodes through N_a(x_i), so it cancels). Both
// splits are exact for a uniform state by construction, and since the FE subtraction and the PD
// energy sit on the same points, their forces cancel to leading order in a uniform stress (the
// patch test V4 measures the rest). Particle-quadrature blending; the energy split follows Han &
// Lubineau (2012), the per-point weights Seleson, Beneddine & Prudhomme (2013).
//
// Kinematic tie (the default, and for now the only one): every particle of an FE cell is TIED: it
// follows the FE field, u_i = sum_a N_a(x_i) u_a (v likewise), and its force returns to the nodes
// through the same shape functions, f_a += N_a(x_i) f_i. The map is linear and its transpose
// carries the forces, so the tie does no work, conserves momentum (sum_a N_a = 1) and needs no
// constraint solve. A cell is an FE cell if a vertex has beta < 1 or one of its particles has
// beta < 1 or a bond to such a particle; free particles therefore have beta = 1 and whole
// families of beta = 1. A hanging node of a tied cell (local refinement through the layer)
// follows its masters (u_h = sum_j c_hj u_j, as the far field distributes it), and the tie's
// force on it goes to them, f_j += c_hj f_h: the map stays a linear tie with its transpose. PD cells have no elements (FE_Nothing in the far
// field's hp::FECollection): no dofs, mass or stiffness; a vertex touched only by PD cells has no
// dof.
//
// MPI: the particle partition follows the mesh's (p4est) partition. Every rank fills its locally
// owned cells (fill_blended_region) and gives that region to the PeridynamicSystem as its owned
// particles (the global order is the ranks' regions in rank order; no rank holds the global
// set), so a particle is owned by the rank that owns its host cell. The tie is then local: an owned tied particle reads the
// ghosted FE vectors of its (owned) cell, its force goes into the cell's dofs (compress(add)
// sums the shared ones), and the particle halo carries the tied particles' u and v to the ranks
// that hold them as ghosts. No point search across ranks is needed, and the particles stay in
// their cells (the tie is Lagrangian), so the partition holds for the run.
#pragma once

#include <shard/coupling/blending.h>
#include <shard/fem/elastic_far_field.h>
#include <shard/pd/system.h>
#include <shard/time/explicit_system.h>

#include <deal.II/grid/tria.h>

#include <array>
#include <cstdint>
#include <functional>
#include <vector>

namespace shard::coupling
{
  /// The particles of the blended region of a mesh: the points of a centred lattice (spacing dx,
  /// from the mesh's lower corner) inside each cell, kept where beta > 0; the points of a cell
  /// share its volume (times `thickness` in 2D); a point on a shared face goes to the first cell.
  /// Points with beta = 0 are kept only within the skirt (see fill_blended_region).
  struct BlendedRegion
  {
    /// host_cell of a particle outside the mesh (a projectile's): free, beta = 1.
    static constexpr unsigned int no_cell = static_cast<unsigned int>(-1);

    Blending                  blending;
    pd::Particles             particles;
    std::vector<unsigned int> host_cell;   ///< active cell index of each particle
    /// Stable identity of each particle: its lattice index packed (lattice_id), the same in every
    /// fill of the mesh (a grown core keeps its particles' ids); projectiles from projectile_id_base.
    std::vector<std::int64_t> ids;
    std::vector<double>       beta;        ///< per particle
    std::vector<std::uint8_t> cell_in_layer; ///< per active cell: a vertex has beta < 1
    std::vector<std::uint8_t> fe_cell;     ///< per active cell: 1 FE cell, 0 PD cell (after assign_roles)
    std::vector<std::uint8_t> tied;        ///< per particle (after assign_roles)

    /// Decide FE and PD cells and the tied particles from the families (see the file comment).
    /// Particles with host_cell == no_cell stay free.
    void assign_roles(const pd::Families &families);
    /// The same for the particles of a (possibly distributed) system that holds this region in its
    /// local numbering (see localise): the ghosts take their owners' tied flags (collective).
    void assign_roles(const pd::PeridynamicSystem &pd);
    /// New cell roles (1 FE, 0 PD, by active cell index; the owned cells' are read) and the tied
    /// flags that follow (ghosts from their owners; collective). A cell whose particles include
    /// one with beta < 1, or a bond to one, must stay FE (std::invalid_argument).
    void set_roles(const std::vector<std::uint8_t> &roles, const pd::PeridynamicSystem &pd);
    /// Renumber this rank's region (the particles `pd` owns, in the same order) as `pd` holds
    /// it: owned and ghost particles in pd's local order; the ghosts' beta from their owners (the
    /// halo; collective), their host_cell = no_cell until assign_roles gives them their owners'
    /// tied flag. The identity on one rank.
    void localise(const pd::PeridynamicSystem &pd);
    /// The FE weight of a cell: 1 for an FE cell, 0 for a PD cell.
    double fe_weight(unsigned int cell) const { return fe_cell.empty() ? 1.0 : fe_cell[cell]; }
  };

  /// Fill the blended region of the locally owned cells of `tria` (cell material ids become the
  /// particles' materials), plus a skirt of particles with beta = 0 within `skirt` (the horizon)
  /// of it. A lattice point on a face shared by two cells goes to the cell with the smaller CellId
  /// (its binary form), so the set does not depend on the partition (collective on a distributed
  /// mesh: the claims of the cells at the partition boundary are gathered); each cell's volume is
  /// shared by the points it keeps. Only cells with a lattice point in the region take part.
  /// The identity of the lattice point of integer index (i, j, k) from the mesh's lower corner:
  /// 26 bits per axis in 2D, 17 in 3D (std::invalid_argument beyond: the mesh spans too many
  /// lattice spacings). Below projectile_id_base.
  std::int64_t lattice_id(const std::array<long long, 3> &index, int dim);
  inline constexpr std::int64_t projectile_id_base = std::int64_t(1) << 52;

  template <int dim>
  BlendedRegion fill_blended_region(const dealii::Triangulation<dim> &tria, const Blending &blending, double dx,
                                    double thickness, int body, double skirt);

  /// What CoupledSystem::rebuild did.
  struct RebuildReport
  {
    fem::RoleChange roles;           ///< the far field's change (dofs, cells, copied and filled nodes)
    std::size_t     n_tied = 0;      ///< tied particles after, over the ranks
    double          energy_before = 0; ///< total energy before (the caller compares energies() after)
  };

  /// Which tied particles a rebuild solves the consistency correction for.
  enum class CorrectionScope
  {
    changed_cells, ///< those that reach a node of a cell whose role changed (the rest keep their weights)
    all            ///< all of them, from w = beta V: the weights a fresh set-up with these roles has
  };

  template <int dim>
  class CoupledSystem : public time::ExplicitSystem
  {
  public:
    /// `pd` holds the particles of `region` in the same order, with set_blending(region.beta,
    /// region.tied) called; `fe` was built with region.fe_weight as its weight and region.fe_cell
    /// as its cell roles (or without roles: PD cells then keep inert, massless dofs).
    /// `consistent`: correct the subtraction weights so that every uniform stress gives the
    /// pure-FE nodal forces (see correct_subtraction_weights); false keeps w_i = beta_i V_i.
    CoupledSystem(fem::ElasticFarField<dim> &fe, pd::PeridynamicSystem &pd, const BlendedRegion &region,
                  const dealii::Triangulation<dim> &tria, bool consistent = true);

    /// Rebuild after a change of cell roles (between steps; collective): `region` holds the new
    /// fe_cell and tied flags (BlendedRegion::set_roles). The far field changes roles
    /// (ElasticFarField::set_cell_roles; the nodes a cell gains take the affine least-squares fit
    /// of its particles' u, v, a), the particle system its tied flags, and the tie is built again
    /// as a fresh set-up builds it. The consistency correction (`scope`): by default only the
    /// weights of the tied particles that reach a node of a changed cell are solved for again,
    /// against the equations of every node they reach, the others' weights held (so the
    /// equations of the nodes away from the change still hold as they did); CorrectionScope::all
    /// solves over all tied particles from w = beta V, as a fresh set-up does. Particles freed
    /// keep the field's u, v at the end of the step; newly tied ones follow the field.
    /// `touched` (per active cell, read on the owned cells; growth of the core, issue 15): the
    /// particle system was rebuilt since the tie (PeridynamicSystem::adopt: new particles, new
    /// beta), and the tied particles of these cells have their weights solved for again as
    /// those of the changed cells; the step's field was given to the tied particles before the
    /// adoption (sync_tied), so the rebuild does not read the old tie.
    RebuildReport rebuild(const BlendedRegion &region, CorrectionScope scope = CorrectionScope::changed_cells,
                          const std::vector<std::uint8_t> *touched = nullptr);
    /// The field at the tied particles now (u, v; ghosts updated; collective), before the particle
    /// system is rebuilt (growth).
    void sync_tied();
    /// After a system built again between two steps and given the state of the end of the last
    /// one (the coupled model's refinement and rebalancing: the particles from a checkpoint, the far
    /// field's vectors carried with their cells; collective): the tie's nodal forces and the
    /// subtracted FE energy from the particles' forces of that step, without a new force pass (it
    /// would read the end-of-step velocity where the step read the mid-step one). With
    /// `far_field`, the far field's accelerations at t are evaluated again (its mesh changed, so
    /// the carried ones are not its M^-1 f); otherwise the carried ones are kept.
    void resume(double t, bool far_field);
    /// After the particle system's state was read from a checkpoint (collective; before the far
    /// field's vectors are, since they have the saved dofs): the cell roles of its tied flags
    /// (the particles of an FE cell are tied, those of a PD cell free; a cell without particles
    /// keeps its role). Where they differ from `region`'s (a rebuild changed them during the run),
    /// the region, the particle system's ghosts and the far field take them. The tie is built
    /// again and the weights are beta V plus the saved corrections, bit for bit (no solve: a
    /// rebuild's local correction depends on the history of the roles). Returns whether the
    /// roles changed; std::invalid_argument (on every rank) if the flags follow no cell roles.
    bool restore(BlendedRegion &region);

    /// What the consistency correction did: the largest |gamma_i - beta_i| over the tied
    /// particles, the relative residual of its least-squares solve, the number of node rows.
    struct Correction
    {
      double       max_change = 0; ///< max |gamma_i - beta_i|
      double       residual   = 0; ///< |B dw - r| / |r| after
      std::size_t  rows       = 0;
      std::size_t  columns    = 0; ///< tied particles whose weights were solved for
      unsigned int iterations = 0;
    };
    const Correction &correction() const { return corr; }

    /// Wall time spent so far [s]: PD forces, FE forces, the tie (interpolation and the return of
    /// forces and of the FE share), and the consistency correction at the start.
    struct PhaseTimes
    {
      double pd = 0, fe = 0, tie = 0, correction = 0;
    };
    const PhaseTimes &phase_times() const { return times; }

    double         stable_time_step() const override;
    void           kick(double h) override;
    void           apply_kinematic_conditions(double t, double dt) override;
    void           drift(double dt) override;
    void           update_ghosts() override;
    void           compute_accelerations(double t) override;
    void           finish_step(double t, double dt) override;
    bool           state_is_finite() const override;
    time::Energies energies() const override;

    /// Tied particles owned by this rank.
    std::size_t n_tied() const { return tied_index.size(); }
    /// Hanging dofs of the tied cells owned by this rank (their tie forces go to the masters).
    std::size_t n_hanging() const { return owned_hanging; }
    /// sum beta_i V_i W_FE(eps_h(x_i)) over this rank's tied particles at the last force evaluation [J].
    double subtracted_energy() const { return fe_subtracted; }
    /// u_h at tied particle k's reference point, from the current FE field (for tests).
    Eigen::Vector3d interpolated_displacement(std::size_t k) const;
    /// F_h = I + grad u_h at tied particle k's reference point (2D: F_zz = 1).
    Eigen::Matrix3d interpolated_deformation_gradient(std::size_t k) const;
    std::int32_t    tied_particle(std::size_t k) const { return tied_index[k]; }
    /// The subtraction weight w_k of tied particle k (beta V, corrected when consistent) [m^3].
    double          subtraction_weight(std::size_t k) const { return weight[k]; }

  private:
    fem::ElasticFarField<dim>                   &fe;
    pd::PeridynamicSystem                       &pd;
    MPI_Comm                                     comm;
    bool                                         tied_current = false; ///< update_ghosts interpolated the tie
    unsigned int                                 n_cell_dofs = 0;
    std::vector<std::int32_t>                    tied_index;
    std::vector<dealii::types::global_dof_index> dofs;      ///< n_tied x n_cell_dofs
    std::vector<double>                          shape;     ///< n_tied x n_cell_dofs
    std::vector<unsigned int>                    component; ///< n_cell_dofs
    std::vector<double>                          gradient;  ///< n_tied x n_cell_dofs x dim: grad N_k(x_i)
    std::vector<double>                          weight;    ///< beta_i V_i per tied particle
    std::vector<double>                          lambda, mu; ///< the FE cell's Lame constants per tied particle
    /// The hanging dofs of the tied cells and their constraints (masters, weights).
    std::vector<std::pair<dealii::types::global_dof_index,
                          std::vector<std::pair<dealii::types::global_dof_index, double>>>>
      hanging;
    std::size_t owned_hanging = 0;
    bool        any_hanging   = false; ///< on any rank
    double                                       fe_subtracted = 0;
    Correction                                   corr;
    PhaseTimes                                   times;

    bool consistent = true;
    /// The tie of the tied particles of `region` (the constructor's and rebuild's).
    void build_tie(const BlendedRegion &region);
    /// `changed` (per active cell, read on the owned cells; nullptr: every tied particle is
    /// solved for): solve only for the tied particles that reach a node of a changed cell, the
    /// current weights of the others held.
    void correct_subtraction_weights(const BlendedRegion &region, const std::vector<std::uint8_t> *changed = nullptr);
    /// u, v of the owned tied particles from the ghosted FE vectors.
    void interpolate_tied();
    void gather_tied_forces();
  };
} // namespace shard::coupling
