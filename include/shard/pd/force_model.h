// Force models of the peridynamic system, registered by name (docs/architecture.md, "Adding a
// force model"). A material selects its model by MaterialModel::force_model; the system creates
// one ForceModel per registered name its materials use (in registry order) and calls its passes
// once per step, each over this rank's owned particles of the materials that use it:
//   kinematics (if any; after it the halo exchanges HaloGroup::kinematics),
//   forces     (adds to f; bond states it breaks are cut here, symmetric in the two ends).
// A pass is one virtual call; the loops inside it call the model's pointwise function (the force
// and break rule of one bond) inline: src/pd/models/bond_loop.h is the loop of bond-based models.
// Lean on purpose: no Eigen or deal.II here.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace shard::pd
{
  struct MaterialModel;
  struct Settings;
  struct Particles;
  struct Families;
  class Halo;
  class ParticleFields;
  class PeridynamicSystem;

  /// Bond-breaking criteria of MaterialModel::breaking a force model accepts (a bit set).
  namespace breaking
  {
    constexpr unsigned stretch = 1; ///< BondBreaking::critical_stretch
    constexpr unsigned energy  = 2; ///< BondBreaking::critical_energy (Foster, Silling & Chen 2011)
    constexpr unsigned damage  = 4; ///< BondBreaking::damage_driven
  } // namespace breaking

  /// What a pass sees of the system: the shared arrays (local indices, ghosts included; the loops
  /// run over [own_lo, own_hi)). Filled by the system before each pass; valid during it.
  struct ForcePass
  {
    PeridynamicSystem  *system = nullptr;
    const Settings     *settings = nullptr;
    const Particles    *particles = nullptr;
    Families           *families = nullptr;
    const double       *bond_length = nullptr;      ///< |xi| per bond
    const MaterialModel *models = nullptr;
    const std::uint16_t *model_index = nullptr;     ///< material of each particle
    const std::uint8_t  *selected = nullptr;        ///< per material: 1 if it uses this force model
    const double        *strength = nullptr;        ///< Weibull factor of the breaking limits
    std::array<const double *, 3> current{{}};      ///< x + u of this step (needs_current_positions)
    std::array<double *, 3>       force{{}};        ///< f, added to
    std::size_t  own_lo = 0, own_hi = 0, n = 0;     ///< owned range, local particles
    bool         first = false;                     ///< the evaluation at the initial time
    Halo                 *halo = nullptr;           ///< null on one rank
    const ParticleFields *fields = nullptr;
    double *strain_energy = nullptr; ///< this step's bond energy of the pass, added to [J]
    double *dissipated    = nullptr; ///< energy of the bonds the pass breaks, accumulated [J]
  };

  class ForceModel
  {
  public:
    virtual ~ForceModel();
    /// The registered name.
    virtual const char *name() const = 0;
    /// The material's data suit this model, else std::invalid_argument naming the material.
    virtual void check(const MaterialModel &m) const = 0;
    /// The micromodulus scale c_i of a particle of this material [N/m^6]: it scales the stable
    /// step, the contact stiffness, the rigid penalties and the stabilisation.
    virtual double micromodulus(const MaterialModel &m, const Settings &s) const = 0;
    /// State-based: bonds are weighted by the influence function omega and the stabilisation in
    /// the stable step (a bond-based model: omega = 1).
    virtual bool state_based() const = 0;
    /// Particles carry the law's stress, F and stored energy (the coupled model's gradient
    /// weights, stress output); false: zero stress, identity F.
    virtual bool uses_law() const = 0;
    /// Blending (beta < 1, coupled model) is allowed.
    virtual bool supports_blending() const = 0;
    /// The criteria of MaterialModel::breaking it applies (0: only its own break rule).
    virtual unsigned breaking_criteria() const = 0;
    /// The passes read the current positions (computed once per step for all models and contact).
    virtual bool needs_current_positions() const { return false; }
    /// It has a kinematics pass (then the halo exchanges HaloGroup::kinematics after it).
    virtual bool has_kinematics() const { return false; }

    /// Declares its per-particle fields in the system's registry (once, at set-up; its own
    /// arrays must outlive the registry: members of the model object).
    virtual void declare_fields(ParticleFields &fields, PeridynamicSystem &system) = 0;
    virtual void kinematics(const ForcePass &pass, double dt);
    virtual void forces(const ForcePass &pass) = 0;
  };

  using ForceModelFactory = std::unique_ptr<ForceModel> (*)();

  /// The registered names, in registry order (src/pd/force_model.cc).
  std::vector<std::string> force_model_names();
  /// The names comma separated, for messages.
  std::string force_model_list();
  bool is_force_model(const std::string &name);
  /// A new model of that name; std::invalid_argument listing the registered names otherwise.
  std::unique_ptr<ForceModel> create_force_model(const std::string &name);
  /// Position of `name` in the registry (std::invalid_argument as create_force_model).
  std::size_t force_model_rank(const std::string &name);
} // namespace shard::pd
