// The peridynamic region as one ExplicitSystem (docs/architecture.md): particles, families and
// bond states, the force models (non-ordinary state-based correspondence with any registered
// material law, and the bond-based PMB in the form of LAMMPS `pair peri/pmb`), zero-energy-mode
// control, bond breaking, particle-particle contact, rigid bodies and particle-set conditions.
// Equations: physics.md Sec. 1 and 3; the variants chosen are named in docs/theory.md.
//
// Storage is structure of arrays. A bond costs 13 bytes (int32 neighbour index, one state byte,
// the reference length |xi| as a double); omega and the partial volume are recomputed from |xi|
// in the loop. Force loops are gathers over each particle's own family (bonds are
// stored from both ends), so they need no atomics and extend to ghost particles of other ranks.
//
// MPI (pd/halo.h): given a communicator of more than one rank, the system keeps the owned
// particles of this rank and their ghosts in global order; particle indices of every accessor
// are then LOCAL (global_index() maps them), the loops run over the owned range, and per step:
//   update_ghosts (after the drift):        u, v of the ghosts
//   after the kinematics pass:              A = P K^-1 (9), F (9), damage_now, fragment flag
//   after a bond-based pass:                its HaloGroup::bonds fields (PMB: s0, the next step's
//                                           critical stretch)
//   rigid bodies:                           the contact force and energy summed in rank order
//   energies, totals, momentum, stable dt:  reduced over the ranks (collective calls).
// The ghost set is fixed at construction from the reference positions with width delta +
// contact cut-off (radius + skin): complete for bonds always, and for contact while no particle
// has moved more than delta / 2. Past that, every contact-list rebuild also gathers contact
// ghosts of the current configuration (Halo::build_contact_ghosts: other ranks' particles next
// to this rank's occupied cells and not local here), whose current positions are exchanged every
// step; particles keep their owner (no migration), so a rank's work follows its particles.
// Without a communicator (or with one rank) no MPI function is called.
#pragma once

#include <shard/materials/kinematics.h>
#include <shard/materials/material.h>
#include <shard/pd/families.h>
#include <shard/pd/fields.h>
#include <shard/pd/force_model.h>
#include <shard/pd/influence.h>
#include <shard/pd/particles.h>
#include <shard/time/explicit_system.h>

#include <mpi.h>

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace shard::pd
{
  enum class Stabilisation
  {
    none,
    /// Silling (2017), CMAME 322: T += G_s c (omega lambda / delta) (Y - F xi), the full
    /// non-affine part of the bond (vector), c = 18 M / (pi delta^4), weighted as K so that the
    /// term derives from an energy (system.cc).
    silling,
    /// Littlewood (2011) / Peridigm: T += C_hg c (omega lambda / delta) ((Y - F xi) . e) e along
    /// the current bond direction e (central force; not derived from an energy).
    hourglass
  };

  /// What a correspondence particle does as its family thins (docs/theory.md, "Broken bonds").
  enum class ThinnedFamily
  {
    /// A_i = psi_i P_i K_i^-1, energy psi V W: a bond that breaks lowers psi_i by its energy over
    /// i's (1/2 w eta . A_i xi over beta psi W), and at least to the intact weighted
    /// fraction (so the particle never stiffens), and releases V W (psi_old - psi_new),
    /// booked as dissipated (issue 13; docs/theory.md Sec. 14).
    scaled,
    /// A_i = P_i K_i^-1 over the intact bonds (Peridigm): the remaining bonds carry the whole
    /// stress, so the particle stiffens ~ 1 / psi and no energy is released by a break.
    renormalised
  };

  /// Breaking criteria of correspondence bonds (PMB bonds break by PmbParameters, LAMMPS's rule).
  /// A bond breaks when the criterion of either end's material says so.
  struct BondBreaking
  {
    /// Energy criterion (Foster, Silling & Chen 2011): the bond's energy per lambda V_i V_j, the
    /// energy its break releases (the two copies' shares 1/2 omega eta . A xi and their
    /// stabilisation energies), reaches w_c = 4 G_c / (pi delta^4) (3D) or 3 G_c / (2 t delta^3)
    /// (2D); 0 = none [J/m^6].
    double critical_energy  = 0;
    double critical_stretch = 0; ///< s_c; 0 = no stretch criterion
    bool   damage_driven    = false; ///< break when the law's damage at an end reaches the threshold
    double damage_threshold = 1.0;   ///< D_crit
    bool   tension_only     = false; ///< damage criterion only for stretched bonds
  };

  /// LAMMPS `pair_coeff * * c horizon s00 alpha`.
  struct PmbParameters
  {
    double micromodulus = 0; ///< c [N/m^6]
    double s00          = 0; ///< [-]
    double alpha        = 0; ///< [-]
  };

  struct MaterialModel
  {
    int id = 1;
    /// The force model by its registered name (pd/force_model.h): "correspondence" (NOSB: shape
    /// tensor, F, its rate, the material law, force states) or "pmb" (bond-based prototype
    /// microelastic brittle, LAMMPS peri/pmb).
    std::string                                force_model = "correspondence";
    std::shared_ptr<const materials::Material> law; ///< correspondence; gives the density for both
    double                                     density = 0; ///< [kg/m^3]; 0: the law's
    Influence                                  influence = Influence::constant;
    Stabilisation                              stabilisation = Stabilisation::silling;
    double                                     stabilisation_coefficient = 0.1; ///< G_s or C_hg
    materials::RotationScheme                  rotation = materials::default_rotation_scheme;
    /// cond(K) past which a particle becomes a free fragment (no stress, contact only).
    double        maximum_condition = 1e4;
    ThinnedFamily thinned_family = ThinnedFamily::scaled;
    /// A particle whose intact weighted volume falls below this fraction of its initial one
    /// becomes a free fragment (needed with renormalised families, whose stiffness grows as bonds
    /// go; see docs/theory.md); 0 = only a singular K makes a fragment.
    double        minimum_intact_fraction = 0;
    PmbParameters pmb;
    BondBreaking  breaking;
    /// Flaw statistics: every particle's breaking limits (s_c, s00, and w_c as f^2) are scaled by
    /// f_i = (-ln U_i)^(1/m) / Gamma(1 + 1/m), a Weibull factor of mean 1 (Weibull 1951), U_i a
    /// hash of the particle's reference lattice position and the seed; m = 0: f_i = 1.
    double        weibull_modulus = 0;
    std::uint64_t weibull_seed    = 1;
  };

  /// The Weibull strength factor of a particle at reference position x (MaterialModel::weibull_modulus).
  double weibull_factor(const Eigen::Vector3d &x, double dx, double modulus, std::uint64_t seed);

  struct ContactSettings
  {
    bool enabled = true;
    /// r_c: pairs closer than this repel [m]; 0 = 0.9 dx (Silling & Askari 2005).
    double radius = 0;
    /// k_c = factor x c, force V_i V_j k_c (d - r) / delta (15: Silling's EMU manual, LAMMPS).
    double stiffness_factor = 15;
    /// Also between particles still bonded to each other, with d = min(0.9 |xi|, r_c) (LAMMPS).
    bool bonded_pairs = false;
    double       skin            = 0; ///< Verlet skin [m]; 0 = 0.5 dx
    unsigned int search_interval = 1; ///< steps between displacement checks of the list
  };

  struct RigidBody
  {
    enum class Kind
    {
      sphere,
      cylinder, ///< flat-ended; position = centre of the base face, axis along `axis`
      plane     ///< position = a point on it, axis = normal pointing to where particles may be
    };
    enum class Law
    {
      linear,   ///< force density k p (penalty)
      quadratic ///< force density k p^2 (LAMMPS `fix indent`: K (R - r)^2)
    };
    std::string     name;
    Kind            kind = Kind::sphere;
    Eigen::Vector3d position = Eigen::Vector3d::Zero();
    Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
    Eigen::Vector3d axis     = Eigen::Vector3d::UnitZ();
    double          radius = 0, length = 0;
    double          mass = 0;            ///< [kg]; free bodies only
    bool            prescribed = false;  ///< moves at constant velocity whatever the reaction
    Law             law        = Law::linear;
    double          stiffness  = 0;      ///< k [N/m^4] (linear) or [N/m^5] (quadratic)

    /// Depth by which the point y lies inside the body (0 outside or on its surface), and the
    /// outward surface normal of the nearest face there.
    double penetration(const Eigen::Vector3d &y, Eigen::Vector3d &normal) const;

    // Run-time values.
    Eigen::Vector3d force          = Eigen::Vector3d::Zero(); ///< contact force on the body [N]
    double          contact_energy = 0;                       ///< penalty energy [J]
    double          work           = 0; ///< work of a prescribed body on the particles [J]
  };

  struct ParticleCondition
  {
    enum class Type
    {
      fixed,
      velocity,
      body_force ///< a force density [N/m^3] on the chosen components (not a constraint)
    };
    std::string         name;
    Shape               region;
    Type                type = Type::fixed;
    std::array<bool, 3> components{{true, true, true}};
    /// Prescribed velocity v(x, t) (reference position) for Type::velocity, the force density for
    /// Type::body_force.
    std::function<Eigen::Vector3d(const Eigen::Vector3d &, double)> value;
  };

  struct Settings
  {
    unsigned int    dimension      = 3;
    /// 2D: sigma_zz = 0 (F_zz solved per particle from the law) instead of plane strain (F_zz = 1).
    bool            plane_stress   = false;
    double          thickness      = 1; ///< 2D: out-of-plane thickness t (volumes are dx^2 t) [m]
    double          dx             = 0; ///< lattice spacing [m]
    double          delta          = 0; ///< horizon [m]
    bool            partial_volume = true;
    ContactSettings contact;
    /// Migration: partition again by the current positions once a particle has moved this far
    /// since the last partition (PeridynamicSystem::repartition); 0: never [m].
    double          repartition_distance = 0;
    /// Rebalancing: every rebalance_interval steps the ranks compare their costs (the sum of
    /// PeridynamicSystem::cost over their particles); when the largest over the mean exceeds
    /// rebalance_imbalance (> 1), the ranges are split again by cost along the order of the last
    /// partition (PeridynamicSystem::rebalance), and every migration splits by cost too. 0: never.
    double          rebalance_imbalance = 0;
    unsigned int    rebalance_interval  = 10;
  };

  /// Run-time totals for history.csv.
  struct Totals
  {
    double        contact_energy    = 0; ///< particle-particle + rigid penalty [J]
    double        dissipated_energy = 0; ///< material dissipation + energy of broken PMB bonds [J]
    unsigned long broken_bonds      = 0; ///< bonds counted from both ends, as stored
    unsigned long bonds             = 0;
    double        damaged_fraction  = 0; ///< particles with phi > 0 / all particles
    unsigned long fragments         = 0;
  };

  /// In-plane elastic constants of a 2D model from the 3D K and G (Timoshenko & Goodier, Sec. 15;
  /// docs/theory.md, "Two dimensions"): plane strain keeps lambda = K - 2G/3, plane stress uses
  /// lambda* = 2 lambda G / (lambda + 2 G). kappa = lambda + G is the 2D bulk modulus, M = lambda +
  /// 2G the 2D P-wave modulus.
  struct PlanarModuli
  {
    double lambda = 0, kappa = 0, p_wave = 0;
  };
  PlanarModuli planar_moduli(double bulk_modulus, double shear_modulus, bool plane_stress);

  /// Default bond-based micromodulus with the law's moduli (Silling & Askari 2005 in 3D,
  /// c = 18 K / (pi delta^4); 2D per thickness t, c = 12 kappa / (pi t delta^3), which is
  /// 9 E / (pi t delta^3) in plane stress at nu = 1/3 and 48 E / (5 pi t delta^3) in plane strain at
  /// nu = 1/4, Ha & Bobaru 2010) [N/m^6].
  double pmb_micromodulus(double bulk_modulus, double shear_modulus, const Settings &settings);
  /// The micromodulus scale of a correspondence material: the same forms with the P-wave modulus
  /// (3D K + 4G/3, 2D lambda + 2G) standing for the bulk modulus, so that it bounds the law's
  /// stiffness; it scales the stabilisation, contact, rigid penalties and the stable step [N/m^6].
  double correspondence_micromodulus(double bulk_modulus, double shear_modulus, const Settings &settings);
  /// The critical stretch that dissipates G_c per unit crack area in the bond-based model of that
  /// micromodulus: 3D s_c = sqrt(5 G_c / (9 K delta)) (Silling & Askari 2005), 2D s_c = sqrt(pi G_c /
  /// (3 kappa delta)) (= sqrt(4 pi G_c / (9 E delta)) in plane stress at nu = 1/3, sqrt(5 pi G_c /
  /// (12 E delta)) in plane strain at nu = 1/4; Ha & Bobaru 2010).
  double critical_stretch_from_fracture_energy(double fracture_energy, double bulk_modulus, double shear_modulus,
                                               const Settings &settings);

  /// The critical bond energy of the energy criterion (Foster, Silling & Chen 2011): every bond
  /// crossing a unit area of a plane crack, each breaking at w_c, dissipates G_c, so w_c = 4 G_c /
  /// (pi delta^4) in 3D and 3 G_c / (2 t delta^3) in 2D (per thickness t; docs/theory.md) [J/m^6].
  double critical_bond_energy(double fracture_energy, const Settings &settings);

  class Halo;
  namespace models
  {
    class Correspondence;
  }

  class PeridynamicSystem : public time::ExplicitSystem
  {
  public:
    /// Builds the families (same body only) and the particle-set lists. Throws
    /// std::invalid_argument on inconsistent input (missing material model, delta <= 0, ...).
    /// With a communicator of more than one rank (collective), `particles` are the particles this
    /// rank owns: its range of the global order (pd/halo.h; pd::morton_partition makes one), and
    /// the system adds their ghosts. Every check is collective then: all ranks throw the same
    /// error. Without one (or with one rank), `particles` is the whole set.
    /// `ids` (optional, one per particle given): their stable identities, distinct over all
    /// ranks and below 2^53 (the pd model's generation numbers, pd::OwnedParticles::ids); empty:
    /// the global index.
    PeridynamicSystem(Particles particles, Settings settings, std::vector<MaterialModel> models,
                      std::vector<RigidBody> rigid_bodies = {}, std::vector<ParticleCondition> conditions = {},
                      MPI_Comm comm = MPI_COMM_NULL, std::vector<std::int64_t> ids = {});
    ~PeridynamicSystem() override;

    // ExplicitSystem.
    double stable_time_step() const override;
    void   kick(double h) override;
    void   apply_kinematic_conditions(double t, double dt) override;
    void   drift(double dt) override;
    void   update_ghosts() override;
    void   compute_accelerations(double t) override;
    void   finish_step(double t, double dt) override;
    bool   state_is_finite() const override;
    time::Energies energies() const override;

    const Particles &particles() const { return p; }
    const Families  &families() const { return fam; }
    /// Bytes of per-bond storage of this layout.
    static constexpr std::size_t bytes_per_bond = Families::bytes_per_bond + sizeof(double);
    const Settings  &settings() const { return cfg; }
    std::size_t      size() const { return p.size(); } ///< local particles (owned + ghosts)

    // Decomposition (one rank: everything owned, global = local index).
    bool         distributed() const { return halo != nullptr; }
    const Halo  *decomposition() const { return halo.get(); }
    std::size_t  owned_begin() const { return own_lo; }
    std::size_t  owned_end() const { return own_hi; }
    bool         is_owned(std::size_t i) const { return i >= own_lo && i < own_hi; }
    std::int64_t global_index(std::size_t i) const;
    std::size_t  global_size() const;
    /// The stable identity of local particle i (see the constructor): insertion keys on it.
    std::int64_t particle_id(std::size_t i) const { return ids[i]; }

    /// Insertion at run time (collective: every rank calls it with its share of the new
    /// particles, possibly none; between steps). Adds `added` with their stable ids (distinct
    /// from every existing one), re-partitions all particles along the Morton curve of their
    /// reference positions, ties by id, as a system built whole from the same particles is
    /// (pd/partition.h), and rebuilds the halo, the families and the derived fields. Every
    /// existing particle keeps its state and its broken bonds; one whose family grew has its shape
    /// tensor rebuilt at the next step (its weighted volume and limits are recomputed now). New
    /// particles start with their fields' initial values and an intact family, then
    /// `initialise(i)` is called for each owned new one (local index i) to set its u, v, a or law
    /// state; the ghosts then get their owners' state, and the contact list is rebuilt. Returns
    /// the number of particles added over all ranks. Not in a coupled system (its partition is
    /// the mesh's: std::logic_error; it grows by adopt).
    std::size_t insert(const Particles &added, const std::vector<std::int64_t> &added_ids,
                       const std::function<void(std::size_t)> &initialise = {});
    /// Adoption (collective, between steps; the coupled model's growth, issue 15): this rank's
    /// owned particles become exactly `owned` with their stable ids, in that order, without a
    /// new partition (the coupled model's partition is the mesh's: a particle stays with the rank
    /// of its host cell). Every existing owned particle must be among them (std::logic_error
    /// otherwise) and keeps its state, its broken bonds and, in a coupled system, its beta and
    /// tied flag; the others are new and start as insert's do (`initialise(i)` for each). The
    /// rebuild is insert's: halo, families and derived fields as a system built from `owned`.
    /// Returns the particles added over all ranks.
    std::size_t adopt(const Particles &owned, const std::vector<std::int64_t> &owned_ids,
                      const std::function<void(std::size_t)> &initialise = {});
    /// Migration (collective, between steps): the same rebuild with the particles ordered along
    /// the Morton curve of their current positions (ties by id), so that every rank owns a compact
    /// region of the current configuration and the same count (n r / p), or with rebalancing the
    /// same cost (rebalance). The
    /// order, and so every sum, is the same on any number of ranks. finish_step calls it when
    /// Settings::repartition_distance is set and a particle has moved that far since the last
    /// partition. Returns the particles that changed rank (over all ranks).
    std::size_t repartition();
    /// The cost of owned particle i in the partition's balance, in units of half an intact bond:
    /// particle_cost for the work per particle (kick, drift, kinematics, the law's update, the
    /// contact search), intact_bond_cost per intact bond (the bond loops) and broken_bond_cost per
    /// broken one (its state-byte test and the branch). Measured with bench/pd_cost.cc
    /// (bench/results/pd_cost.txt, docs/performance.md "Rebalancing"): correspondence + JH-2, a
    /// particle 21.6 intact bonds, a broken bond 0.57; PMB a broken bond 0.51 (its particle term
    /// fitted below zero: the cost per bond grows with the family); rounded to 20 and 1/2.
    std::int64_t cost(std::size_t i) const;
    static constexpr std::int64_t particle_cost = 40, intact_bond_cost = 2, broken_bond_cost = 1;
    /// The largest rank cost over the mean rank cost (collective: one MPI_Allgather of one
    /// integer per rank; 1 on one rank or without particles).
    double imbalance() const;
    /// Rebalancing (collective, between steps): the particles keep the order of the last
    /// partition (the Morton curve of its keys, so the migration trigger is unchanged) and the
    /// ranges are split by cost, each rank's within one particle's cost of the mean; the same
    /// rebuild as repartition. finish_step calls it when Settings::rebalance_imbalance is set and
    /// the check every rebalance_interval steps finds imbalance() above it. Returns the
    /// particles that changed rank (over all ranks).
    std::size_t rebalance();
    struct Balance
    {
      unsigned long rebalances = 0;  ///< so far
      unsigned long moved      = 0;  ///< particles that changed rank in them
      unsigned long step       = 0;  ///< finish_step calls so far
      double        before = 1, after = 1; ///< imbalance() around the last rebalance
    };
    const Balance &balance() const { return balanced; }
    /// Partitions by current positions so far, and particles that changed rank in them.
    unsigned long repartitions() const { return n_repartitions; }
    unsigned long migrated() const { return n_migrated; }
    /// Changes whenever the local numbering does (insertion, repartition): per-particle data
    /// held outside the system must be rebuilt then.
    unsigned long layout_version() const { return n_layouts; }
    /// Sums over the ranks in rank order (the identity on one rank; collective).
    std::vector<double> sum_over_ranks(const std::vector<double> &partial) const;
    unsigned long       sum_over_ranks(unsigned long partial) const;
    const std::vector<RigidBody> &rigid_bodies() const { return rigid; }
    std::vector<RigidBody>       &rigid_bodies() { return rigid; }
    /// Collective. With `region` (a flag per local particle), the bond, damage and fragment
    /// counts cover the flagged owned particles only, and damaged_fraction is over them.
    Totals totals(const std::vector<std::uint8_t> *region = nullptr) const;

    /// Displacement, velocity, acceleration, force [N] per particle (SoA, 3 arrays each).
    std::array<std::vector<double>, 3> u, v, a, f;

    double mass(std::size_t i) const { return p.volume[i] * rho[i]; }
    Eigen::Vector3d displacement(std::size_t i) const { return {u[0][i], u[1][i], u[2][i]}; }
    Eigen::Vector3d velocity(std::size_t i) const { return {v[0][i], v[1][i], v[2][i]}; }
    Eigen::Vector3d force(std::size_t i) const { return {f[0][i], f[1][i], f[2][i]}; }
    /// Deformation gradient of the last force evaluation (identity for PMB particles).
    Eigen::Matrix3d deformation_gradient(std::size_t i) const;
    /// Cauchy stress (zero for PMB particles and fragments).
    Eigen::Matrix3d stress(std::size_t i) const;
    double          local_damage(std::size_t i) const; ///< phi = 1 - intact / initial weighted volume
    double          material_damage(std::size_t i) const;  ///< the law's damage (NaN if none)
    double          pressure(std::size_t i) const;
    double          plastic_strain(std::size_t i) const;
    bool            is_fragment(std::size_t i) const { return fragment[i] != 0; }
    /// Blending of the coupled model (coupling/, docs/theory.md): beta[i] in [0, 1] is particle
    /// i's share of the strain energy (it scales A_i = P_i K_i^-1 and the stabilisation), and a
    /// tied particle follows the finite-element field: the integrator neither kicks nor drifts
    /// it, its kinetic energy and momentum belong to the nodes that carry its mass beta rho V.
    /// Local indices, ghosts included; call before the first step. Correspondence models only.
    void   set_blending(std::vector<double> beta, std::vector<std::uint8_t> tied);
    /// New tied flags after a change of cell roles (coupled model, between steps; beta is
    /// unchanged): the checks of set_blending (a particle with beta < 1 stays tied). A particle
    /// freed keeps its u, v and a; a newly tied one is overwritten by the tie. Local indices,
    /// ghosts included.
    void   set_tied(std::vector<std::uint8_t> tied);
    /// New blending weights and tied flags after the core grew (coupled model, between steps,
    /// after adopt; set_blending's checks). beta scales the stabilisation again. Local indices,
    /// ghosts included.
    void   reblend(std::vector<double> beta, std::vector<std::uint8_t> tied);
    /// Start owned correspondence particle i deformed by F from the reference state: the law's
    /// initial state, then one objective increment from I to F over `dt` (a mean strain rate; the
    /// elastic stress and energy of an elastic response, zero plastic strain and damage), F as
    /// the last deformation gradient. A particle inserted into a strained body (growth of the
    /// coupled core: F from the element field at the particle). Nothing for a bond-based
    /// particle; the reference state if det F <= 0 (an inverted element). Throws nothing of its
    /// own (the coupled model calls it on some ranks only).
    void   start_deformed(std::size_t i, const Eigen::Matrix3d &F, double dt);
    bool   is_tied(std::size_t i) const { return !tied.empty() && tied[i] != 0; }
    /// The coupled model's correction of tied particle i's subtraction weight, w_i = beta_i V_i +
    /// dw_i [m^3] (coupling::CoupledSystem, its consistency correction): kept here as a state
    /// field, with the tied flags, so that a checkpoint restores both (a rebuild's local correction
    /// depends on the history of the roles). 0 for a free particle. Empty before set_blending.
    std::vector<double> &weight_corrections() { return weight_correction; }
    double energy_weight(std::size_t i) const { return beta.empty() ? 1.0 : beta[i]; }
    /// The weights of correspondence particle i's deformation gradient, F_i = I + sum_j
    /// (u_j - u_i) (x) c_ij with c_ij = w_ij K_i^-1 xi_ij over its intact bonds: calls
    /// `fn(j, c_ij)` for each (nothing for a fragment or a bond-based particle). Owned i.
    void for_each_gradient_weight(std::size_t i,
                                  const std::function<void(std::size_t, const Eigen::Vector3d &)> &fn) const;

    /// Contact ghosts of the current configuration on this rank (0 on one rank, or while the
    /// reference halo suffices).
    std::size_t     n_contact_ghosts() const;
    const MaterialModel &model_of(std::size_t i) const { return models[model_index[i]]; }

    /// Total linear momentum of particles and free rigid bodies [kg m/s] (collective).
    Eigen::Vector3d momentum() const;
    /// Sum of the internal (bond) forces only, without contact or rigid bodies [N] (collective).
    Eigen::Vector3d internal_force_sum() const;

    /// Break every bond for which `keep(i, j)` is false (both ends), e.g. a pre-notch; local
    /// indices, owned i.
    void break_bonds(const std::function<bool(std::size_t, std::size_t)> &keep);

    /// Set an affine deformation y = A x + c (u = (A - I) x + c) and velocity v = B x: for tests.
    void set_affine_state(const Eigen::Matrix3d &A, const Eigen::Vector3d &c, const Eigen::Matrix3d &B);

    /// Every per-particle array of the system, declared once (pd/fields.h).
    const ParticleFields &particle_fields() const { return fields; }

    /// Checkpoint (src/pd/checkpoint.cc; collective): this rank's owned particles (global id,
    /// the state fields, their bond states), the accumulated energies and the rigid bodies go to
    /// `folder`/pd.<rank>.bin. The state after a complete step is saved.
    void save_checkpoint(const std::string &folder) const;
    /// Restore a checkpoint written by save_checkpoint on any number of ranks into a system
    /// built from the same input (collective; before the first step, instead of the
    /// integrator's initialise). Throws InputError (shard/base/errors.h) naming the file when
    /// it is missing, truncated, corrupted or of another problem.
    void load_checkpoint(const std::string &folder);

  private:
    /// The correspondence force model (src/pd/models/correspondence.cc) still reads and writes
    /// the correspondence arrays of the system, which other parts of it (stress, energies,
    /// blending, the coupled model's gradient weights) read as well.
    friend class models::Correspondence;
    Particles                      p;
    Settings                       cfg;
    std::vector<MaterialModel>     models;
    std::vector<RigidBody>         rigid;
    std::vector<ParticleCondition> conditions;
    Families                       fam;
    std::vector<double>            bond_length; ///< |xi| per bond [m]

    std::vector<std::uint16_t> model_index;
    std::vector<double>        rho;
    // Correspondence per particle: K^-1, F, A = P K^-1 (9 each, row-major), law state.
    std::vector<double>        Kinv, Fdef, Apk;
    std::vector<double>        state;          ///< state_stride doubles per particle
    unsigned int               state_stride = 0;
    std::vector<double>        stab_vector;     ///< Silling: G_s c per particle (0 if off)
    std::vector<double>        stab_axial;      ///< hourglass: C_hg c per particle (0 if off)
    std::vector<double>        weighted_volume0; ///< sum_j omega V_j over the initial family
    std::vector<double>        weighted_volume;  ///< the same over intact bonds
    std::vector<double>        psi;              ///< correspondence stress and energy share (1 when intact)
    std::vector<double>        share_sum;        ///< S_i = 1/2 sum_intact w eta . A_i xi (kinematics pass)
    std::vector<double>        share_lost;       ///< the same over the copies of i cut this step
    double                     dissipated_family = 0; ///< energy released by thinned families and fragments [J]
    std::vector<std::uint8_t>  dirty;           ///< K must be rebuilt (a bond broke)
    std::vector<std::uint8_t>  fragment;
    std::vector<std::uint8_t>  break_check;     ///< bonds of i need the breaking test
    std::vector<double>        damage_now;      ///< the law's damage after this step's update
    std::vector<double>        stretch_limit;   ///< s_c per particle (infinity: none)
    std::vector<double>        damage_limit;    ///< D_crit per particle (infinity: none)
    std::vector<double>        energy_limit;    ///< w_c per particle (infinity: none)
    std::vector<double>        strength;        ///< Weibull factor f_i of the limits (1: none)
    std::vector<std::uint8_t>  tension_only;    ///< damage breaking of stretched bonds only
    std::vector<double>        Bpk;             ///< A - (G_s c / delta) F per particle (force-pass scratch)
    std::vector<double>        beta;            ///< blending weight per particle (empty: 1)
    std::vector<std::uint8_t>  tied;            ///< follows the FE field (empty: none)
    std::vector<double>        weight_correction; ///< dw of the coupled model's subtraction weight [m^3]
    struct EndData                              ///< the breaking data of a bond end (force-pass scratch)
    {
      double        g; ///< Silling's G_s c
      double        damage, damage_limit, stretch_limit, energy_limit;
      std::uint32_t flags; ///< 1: fragment, 2: tension only
    };
    std::vector<EndData>       ends;
    std::array<std::vector<double>, 3> current; ///< current positions x + u (scratch of a step)
    std::vector<double>        bond_scale;      ///< c_i: stiffness scale per particle [N/m^6]
    std::vector<std::vector<std::size_t>> condition_particles;
    std::vector<std::int64_t>  ids;             ///< stable identity per particle (reference)
    std::array<std::vector<double>, 3> partition_key; ///< position the last partition sorted by (with repartitioning)
    std::vector<std::int64_t> partition_weight; ///< the weight the last partition split by (with rebalancing; 1: by count)
    unsigned long n_repartitions = 0, n_migrated = 0, n_layouts = 0;
    Balance       balanced;
    enum class PartitionKey
    {
      reference, ///< the reference positions (set-up, insertion)
      current,   ///< x + u (migration)
      stored,    ///< partition_key as it is (a restart restores the last partition)
      given      ///< no partition: `added` is this rank's whole owned set, in order (adopt)
    };
    enum class PartitionSplit
    {
      count,  ///< n r / p (the set-up, insertion, and every partition without rebalancing)
      cost,   ///< by cost() (with rebalancing: migration and rebalance)
      stored  ///< by partition_weight (a restart restores the last partition)
    };
    /// Insertion and repartition: see src/pd/insertion.cc. Returns the particles added and sets
    /// `moved` to those that changed rank (over all ranks).
    std::size_t rebuild(const Particles &added, const std::vector<std::int64_t> &added_ids,
                        const std::function<void(std::size_t)> &initialise, PartitionKey key, unsigned long &moved,
                        PartitionSplit split = PartitionSplit::count);

    double last_time = 0;
    bool   initialised = false;
    double dissipated_bonds = 0;  ///< energy of the bonds broken by bond-based passes [J]
    /// Silling's and the hourglass energy (correspondence), and the bond energy of this step's
    /// bond-based passes [J].
    double strain_energy_stab = 0, strain_energy_hourglass = 0, strain_energy_bonds = 0;
    double support_work = 0, work_magnitude = 0; ///< of this rank's constrained particles
    double rigid_work_magnitude = 0;             ///< of the prescribed rigid bodies (global)
    std::vector<double> support_force_old;      ///< force on each particle at the last step (3 per particle)
    std::vector<double> body_force_old;         ///< body-force conditions' forces at the last step (3 per condition)
    unsigned int        n_body_conditions = 0;
    double              body_force_work = 0;    ///< their work on this rank's particles [J]

    std::unique_ptr<Halo> halo;     ///< null on one rank
    std::size_t           own_lo = 0, own_hi = 0;
    bool                  has_correspondence = false, has_hourglass = false;

    /// The force models the materials use, in registry order (pd/force_model.h), and per model
    /// a flag per material: it uses that model.
    std::vector<std::unique_ptr<ForceModel>> force_models;
    std::vector<std::vector<std::uint8_t>>   force_selected;
    /// Per material: its force model and that model's properties (read per particle).
    struct MaterialForce
    {
      const ForceModel *model = nullptr;
      bool     state_based = false, uses_law = false, blending = false;
      unsigned criteria = 0;
    };
    std::vector<MaterialForce> material_force;
    const MaterialForce &force_of(std::size_t i) const { return material_force[model_index[i]]; }
    ForcePass            force_pass(std::size_t k);

    struct ContactList;
    std::unique_ptr<ContactList> contact;
    double contact_energy = 0;

    ParticleFields fields;

    void   declare_fields();
    void   setup_particle_data();
    /// From `p` = this rank's owned particles with their `owned_ids` (empty: the global index):
    /// the halo and the local set, the ids of the ghosts, the families and bond lengths.
    void   build_layout(MPI_Comm comm, std::vector<std::int64_t> owned_ids);
    /// Every field of a new layout at its initial value, then the derived fields and the shape
    /// tensors of the owned particles, and the particle-set lists.
    void   initialise_particles();
    /// The stabilisation coefficients of local particle i from its material, times its beta.
    void   scale_stabilisation(std::size_t i);
    /// set_blending's and reblend's checks of beta and tied for the local particles.
    void   check_blending(const std::vector<double> &beta, const std::vector<std::uint8_t> &tied) const;
    double halo_width() const;
    void   rebuild_shape(std::size_t i);
    void   correspondence_kinematics(double dt, const std::uint8_t *selected);
    double plane_stress_update(const MaterialModel &m, Eigen::Matrix3d F_old, Eigen::Matrix3d F_new, double fzz_old,
                               double dt, double *state_of_i, double *scratch);
    std::vector<double> plane_stress_start; ///< the law state at the start of the step (scratch)
    void   correspondence_forces(const std::uint8_t *selected);
    void   contact_forces();
    void   rigid_body_forces(double t);
    void   impose_conditions(double t);
    /// The weight omega lambda V_j of bond b (of a particle of model m), as K, F, the forces, the
    /// stabilisation and phi use it.
    double bond_weight(const MaterialModel &m, const std::size_t b) const
    {
      const double r = bond_length[b];
      return influence_value(m.influence, r, cfg.delta) * (cfg.partial_volume ? partial_volume(r, cfg.delta, cfg.dx) : 1.0) *
             p.volume[fam.neighbours[b]];
    }
    double law_damage(std::size_t i) const;
    double law_dissipation(std::size_t i) const; ///< [J]
    void   build_contact_ghosts(const double *cx, const double *cy, const double *cz);
    /// The local contact pairs from the positions at the list build (ContactList::y_at_build).
    void   build_contact_pairs();
  };
} // namespace shard::pd
