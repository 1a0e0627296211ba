#include <shard/pd/halo.h>
#include <shard/pd/system.h>

#include "../contact/contact_list.h"
#include "row_matrix.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <unordered_map>

namespace shard::pd
{
  using Eigen::Matrix3d;
  using Eigen::Vector3d;

  namespace
  {
    /// The message of the lowest rank whose `error` is not empty, on every rank (collective over
    /// `comm`; the message itself without one).
    std::string
    first_error(const MPI_Comm comm, const std::string &error)
    {
      if (comm == MPI_COMM_NULL)
        return error;
      int rank = 0, first = 0;
      MPI_Comm_rank(comm, &rank);
      const int mine = error.empty() ? std::numeric_limits<int>::max() : rank;
      MPI_Allreduce(&mine, &first, 1, MPI_INT, MPI_MIN, comm);
      if (first == std::numeric_limits<int>::max())
        return {};
      int length = static_cast<int>(error.size());
      MPI_Bcast(&length, 1, MPI_INT, first, comm);
      std::string text = rank == first ? error : std::string(static_cast<std::size_t>(length), ' ');
      MPI_Bcast(text.data(), length, MPI_CHAR, first, comm);
      return text;
    }
  } // namespace

  PlanarModuli
  planar_moduli(const double K, const double G, const bool plane_stress)
  {
    PlanarModuli m;
    m.lambda = K - 2.0 * G / 3.0;
    if (plane_stress)
      m.lambda = 2.0 * m.lambda * G / (m.lambda + 2.0 * G);
    m.kappa  = m.lambda + G;
    m.p_wave = m.lambda + 2.0 * G;
    return m;
  }

  double
  pmb_micromodulus(const double K, const double G, const Settings &s)
  {
    const double d = s.delta;
    if (s.dimension == 3)
      return 18.0 * K / (M_PI * d * d * d * d);
    return 12.0 * planar_moduli(K, G, s.plane_stress).kappa / (M_PI * s.thickness * d * d * d);
  }

  double
  critical_bond_energy(const double G_c, const Settings &s)
  {
    const double d = s.delta;
    return s.dimension == 3 ? 4.0 * G_c / (M_PI * d * d * d * d) : 1.5 * G_c / (s.thickness * d * d * d);
  }

  double
  correspondence_micromodulus(const double K, const double G, const Settings &s)
  {
    const double d = s.delta;
    if (s.dimension == 3)
      return 18.0 * (K + 4.0 / 3.0 * G) / (M_PI * d * d * d * d);
    return 12.0 * planar_moduli(K, G, s.plane_stress).p_wave / (M_PI * s.thickness * d * d * d);
  }

  double
  critical_stretch_from_fracture_energy(const double G_c, const double K, const double G, const Settings &s)
  {
    if (s.dimension == 3)
      return std::sqrt(5.0 * G_c / (9.0 * K * s.delta));
    return std::sqrt(M_PI * G_c / (3.0 * planar_moduli(K, G, s.plane_stress).kappa * s.delta));
  }

  double
  weibull_factor(const Eigen::Vector3d &x, const double dx, const double modulus, const std::uint64_t seed)
  {
    // U from the reference position on a half-spacing grid (a lattice point, centred or not,
    // maps to one cell whatever the rank or the particle order) through SplitMix64 (Steele,
    // Lea & Flood 2014); f = (-ln U)^(1/m) / Gamma(1 + 1/m) has the Weibull CDF 1 - exp(-(f
    // Gamma(1 + 1/m))^m) and mean 1 (Weibull 1951).
    auto mix = [](std::uint64_t z) {
      z += 0x9e3779b97f4a7c15ULL;
      z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
      z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
      return z ^ (z >> 31);
    };
    std::uint64_t h = mix(seed);
    for (int d = 0; d < 3; ++d)
      h = mix(h ^ static_cast<std::uint64_t>(std::llround(2.0 * x[d] / dx)));
    const double u = (static_cast<double>(h >> 11) + 0.5) * 0x1.0p-53; // in (0, 1)
    return std::pow(-std::log(u), 1.0 / modulus) / std::tgamma(1.0 + 1.0 / modulus);
  }

  PeridynamicSystem::PeridynamicSystem(Particles particles, Settings settings, std::vector<MaterialModel> models_,
                                       std::vector<RigidBody> rigid_bodies, std::vector<ParticleCondition> conds,
                                       const MPI_Comm comm, std::vector<std::int64_t> owned_ids)
    : p(std::move(particles))
    , cfg(std::move(settings))
    , models(std::move(models_))
    , rigid(std::move(rigid_bodies))
    , conditions(std::move(conds))
  {
    if (!(cfg.dx > 0 && cfg.delta > 0) || !std::isfinite(cfg.dx) || !std::isfinite(cfg.delta))
      throw std::invalid_argument("peridynamics: the lattice spacing and the horizon must be positive and finite");
    if (!(cfg.delta > cfg.dx))
      {
        std::ostringstream msg;
        msg << "peridynamics: the horizon " << cfg.delta << " m does not exceed the lattice spacing " << cfg.dx
            << " m, so no particle has a bond: use a horizon factor m = delta / dx above 1 (3 is usual)";
        throw std::invalid_argument(msg.str());
      }
    int ranks = 1;
    if (comm != MPI_COMM_NULL)
      MPI_Comm_size(comm, &ranks);
    const MPI_Comm shared = ranks > 1 ? comm : MPI_COMM_NULL;
    {
      // A horizon beyond the extent of all particles bonds every particle to every other:
      // no longer a local model, and its stable step degenerates (1.8e308 s for 1e308 m).
      double box[6] = {std::numeric_limits<double>::max(), std::numeric_limits<double>::max(),
                       std::numeric_limits<double>::max(), std::numeric_limits<double>::max(),
                       std::numeric_limits<double>::max(), std::numeric_limits<double>::max()};
      for (std::size_t i = 0; i < p.size(); ++i)
        {
          const Vector3d q = p.position(i);
          for (int d = 0; d < 3; ++d)
            box[d] = std::min(box[d], q[d]), box[3 + d] = std::min(box[3 + d], -q[d]);
        }
      if (shared != MPI_COMM_NULL)
        MPI_Allreduce(MPI_IN_PLACE, box, 6, MPI_DOUBLE, MPI_MIN, shared);
      if (box[0] <= -box[3])
        {
          const Vector3d lo(box[0], box[1], box[2]), hi(-box[3], -box[4], -box[5]);
          const double   extent = (hi - lo).norm() + cfg.dx;
          if (cfg.delta > extent)
            {
              std::ostringstream msg;
              msg << "peridynamics: the horizon " << cfg.delta << " m exceeds the size of the bodies (" << extent
                  << " m across all particles): every particle would be bonded to every other; use a horizon "
                     "of a few lattice spacings (m = delta / dx = 3 is usual)";
              throw std::invalid_argument(msg.str());
            }
        }
    }
    if (cfg.dimension != 2 && cfg.dimension != 3)
      throw std::invalid_argument("peridynamics: the dimension must be 2 or 3");
    if (models.empty() || models.size() > 65535)
      throw std::invalid_argument("peridynamics: between 1 and 65535 material models are needed");
    // The force models by name (pd/force_model.h): one object per model used, in registry order.
    std::vector<std::size_t> rank_of(models.size());
    std::vector<std::size_t> used;
    for (std::size_t k = 0; k < models.size(); ++k)
      {
        try
          {
            rank_of[k] = force_model_rank(models[k].force_model);
          }
        catch (const std::invalid_argument &e)
          {
            throw std::invalid_argument("peridynamics: material " + std::to_string(models[k].id) + ": " + e.what());
          }
        if (std::find(used.begin(), used.end(), rank_of[k]) == used.end())
          used.push_back(rank_of[k]);
      }
    std::sort(used.begin(), used.end());
    material_force.resize(models.size());
    for (const auto r : used)
      {
        force_models.push_back(create_force_model(force_model_names()[r]));
        auto &selected = force_selected.emplace_back(models.size(), 0);
        for (std::size_t k = 0; k < models.size(); ++k)
          if (rank_of[k] == r)
            {
              const ForceModel &fm = *force_models.back();
              selected[k]          = 1;
              material_force[k]    = {&fm, fm.state_based(), fm.uses_law(), fm.supports_blending(),
                                      fm.breaking_criteria()};
            }
      }
    for (std::size_t k = 0; k < models.size(); ++k)
      {
        auto &m = models[k];
        material_force[k].model->check(m);
        if (m.density <= 0)
          m.density = m.law ? m.law->density() : 0;
        if (!(m.density > 0))
          throw std::invalid_argument("peridynamics: material " + std::to_string(m.id) + " needs a positive density");
      }
    for (auto &r : rigid)
      {
        if (r.kind != RigidBody::Kind::sphere && !(std::abs(r.axis.norm() - 1) < 1e-12))
          throw std::invalid_argument("rigid body '" + r.name + "': the axis must be a unit vector");
        if (!r.prescribed && !(r.mass > 0))
          throw std::invalid_argument("rigid body '" + r.name + "': a free body needs a positive mass");
        if (!(r.stiffness > 0))
          throw std::invalid_argument("rigid body '" + r.name + "': the penalty stiffness must be positive");
        // A body that starts inside the particles would push them out with the penalty energy
        // of its overlap, energy from nothing (this rank's particles; the lowest failing rank's
        // message on every rank).
        std::string error;
        for (std::size_t i = 0; i < p.size() && error.empty(); ++i)
          {
            Vector3d     normal;
            const double depth = r.penetration(p.position(i), normal);
            if (depth > 0)
              {
                std::ostringstream msg;
                msg << "rigid body '" << r.name << "' starts inside the particles: the particle at (" << p.x[i] << ", "
                    << p.y[i] << ", " << p.z[i] << ") lies " << depth
                    << " m inside it; place the body outside the bodies (in contact at most)";
                error = msg.str();
              }
          }
        error = first_error(shared, error);
        if (!error.empty())
          throw std::invalid_argument(error);
      }
    // More than one rank: keep this rank's owned particles and their ghosts (halo.h). No MPI
    // call at all without a communicator.
    build_layout(shared, std::move(owned_ids));
    setup_particle_data();
  }

  double
  PeridynamicSystem::halo_width() const
  {
    double width = cfg.delta;
    if (cfg.contact.enabled)
      width += (cfg.contact.radius > 0 ? cfg.contact.radius : 0.9 * cfg.dx) +
               (cfg.contact.skin > 0 ? cfg.contact.skin : 0.5 * cfg.dx);
    return width;
  }

  void
  PeridynamicSystem::build_layout(const MPI_Comm shared, std::vector<std::int64_t> owned_ids)
  {
    if (!owned_ids.empty() && owned_ids.size() != p.size())
      throw std::invalid_argument("peridynamics: " + std::to_string(owned_ids.size()) + " ids for " +
                                  std::to_string(p.size()) + " particles");
    for (const auto id : owned_ids)
      if (id < 0 || id >= (std::int64_t(1) << 53))
        throw std::invalid_argument("peridynamics: a particle id outside [0, 2^53)");
    halo.reset();
    if (shared != MPI_COMM_NULL)
      {
        halo = std::make_unique<Halo>(shared, p, halo_width());
        p    = halo->take_local_particles();
      }
    own_lo = halo ? halo->owned_begin() : 0;
    own_hi = halo ? halo->owned_end() : p.size();
    // Ids: the owned ones as given (or the global index), the ghosts' from their owners.
    ids.assign(p.size(), 0);
    std::vector<double> id_values(p.size(), 0.0);
    for (std::size_t i = own_lo; i < own_hi; ++i)
      {
        ids[i]       = owned_ids.empty() ? global_index(i) : owned_ids[i - own_lo];
        id_values[i] = static_cast<double>(ids[i]);
      }
    if (halo)
      {
        halo->exchange({{id_values.data(), nullptr, 1}});
        for (std::size_t i = 0; i < p.size(); ++i)
          ids[i] = static_cast<std::int64_t>(id_values[i]);
      }
    fam = build_families(p, cfg.delta, own_lo, own_hi); // ghosts: no bonds (their owners hold them)
    // Reference bond lengths |xi| per bond (8 bytes: a bond costs 13 in all).
    bond_length.resize(fam.n_bonds());
    for (std::size_t i = 0; i < p.size(); ++i)
      for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
        bond_length[b] = (p.position(fam.neighbours[b]) - p.position(i)).norm();
  }

  PeridynamicSystem::~PeridynamicSystem() = default;

  // Every per-particle array, once: name, components, role, initial value, and the halo groups
  // that carry it (pd/fields.h). The force-pass gather `ends` (a struct per particle, sized by the
  // pass) is the only per-particle scratch outside the registry; beta and tied join it when
  // set_blending gives them (coupled model).
  void
  PeridynamicSystem::declare_fields()
  {
    using R             = FieldRole;
    fields.add("x", p.x, 1, R::reference);
    fields.add("y", p.y, 1, R::reference);
    fields.add("z", p.z, 1, R::reference);
    fields.add("volume", p.volume, 1, R::reference);
    fields.add("body", p.body, 1, R::reference);
    fields.add("material", p.material, 1, R::reference);
    fields.add("id", ids, 1, R::reference);
    fields.add("u", u, R::state);
    fields.add("v", v, R::state);
    fields.add("a", a, R::state); // the first half kick after a restart uses a_n
    fields.add("f", f, R::state); // the coupled model's tie reads the forces after a rebuild between steps
    fields.add("model_index", model_index, 1, R::derived);
    fields.add("density", rho, 1, R::derived);
    fields.add("bond_scale", bond_scale, 1, R::derived);
    fields.add("weighted_volume0", weighted_volume0, 1, R::derived);
    fields.add("dirty", dirty, 1, R::state, 1.0);
    fields.add("fragment", fragment, 1, R::state);
    fields.add("break_check", break_check, 1, R::derived);
    fields.add("strength", strength, 1, R::derived, 1.0);
    fields.add("current", current, R::scratch);
    // The force models' fields (the correspondence fields are allocated only when a
    // correspondence material is used: a bond-based system leaves them empty, and every reader
    // checks the material's force model or the array).
    for (auto &model : force_models)
      model->declare_fields(fields, *this);
    bool supports = false;
    for (const auto &c : conditions)
      supports = supports || c.type != ParticleCondition::Type::body_force;
    if (supports)
      fields.add("support_force_old", support_force_old, 3, R::state);
    if (n_body_conditions > 0)
      fields.add("body_force_old", body_force_old, 3 * n_body_conditions, R::state);
    if (contact)
      fields.add("contact_y_at_build", contact->y_at_build, R::state);
    if (cfg.repartition_distance > 0 || cfg.rebalance_imbalance > 0)
      fields.add("partition_key", partition_key, R::state);
    if (cfg.rebalance_imbalance > 0)
      fields.add("partition_weight", partition_weight, 1, R::state, 1.0);
    // What the ghosts need from their owners, and when (Halo::exchange of a group).
    fields.carry("u", HaloGroup::motion);
    fields.carry("v", HaloGroup::motion);
    fields.carry("fragment", HaloGroup::kinematics);
  }

  void
  PeridynamicSystem::setup_particle_data()
  {
    for (const auto &c : conditions)
      n_body_conditions += c.type == ParticleCondition::Type::body_force ? 1 : 0;
    state_stride = materials::slot::n_common;
    for (const auto &m : models)
      if (m.law)
        state_stride = std::max(state_stride, m.law->n_state());
    if (cfg.contact.enabled)
      {
        contact         = std::make_unique<ContactList>();
        contact->radius = cfg.contact.radius > 0 ? cfg.contact.radius : 0.9 * cfg.dx;
        contact->skin   = cfg.contact.skin > 0 ? cfg.contact.skin : 0.5 * cfg.dx;
        contact->cutoff = contact->radius + contact->skin;
      }
    declare_fields();
    initialise_particles();
    if (!partition_key[0].empty())
      for (int d = 0; d < 3; ++d)
        partition_key[d] = d == 0 ? p.x : d == 1 ? p.y : p.z; // the set-up's order is by reference
  }

  void
  PeridynamicSystem::initialise_particles()
  {
    const std::size_t n = p.size();
    fields.reset(n);
    std::map<int, std::uint16_t> index_of;
    for (std::size_t k = 0; k < models.size(); ++k)
      index_of[models[k].id] = static_cast<std::uint16_t>(k);
    std::map<int, const ForceModel *> body_kind;
    for (std::size_t i = 0; i < n; ++i)
      {
        const auto it = index_of.find(p.material[i]);
        if (it == index_of.end())
          throw std::invalid_argument("peridynamics: particles of material " + std::to_string(p.material[i]) +
                                      " have no material model");
        model_index[i] = it->second;
        rho[i]         = models[it->second].density;
        const ForceModel *kind = material_force[it->second].model;
        const auto [b, inserted] = body_kind.emplace(p.body[i], kind);
        if (!inserted && b->second != kind)
          throw std::invalid_argument("peridynamics: body " + std::to_string(p.body[i]) + " mixes " +
                                      b->second->name() + " and " + kind->name() + " materials");
      }
    // Particles whose bonds need the breaking test: their own model or a neighbour's has a
    // criterion (a bond breaks by the criteria of both ends).
    auto has_criterion = [&](const std::size_t k) {
      const auto    &m = models[model_index[k]];
      const unsigned c = force_of(k).criteria;
      return ((c & breaking::stretch) && m.breaking.critical_stretch > 0) ||
             ((c & breaking::energy) && m.breaking.critical_energy > 0) ||
             ((c & breaking::damage) && m.breaking.damage_driven && m.law);
    };
    for (std::size_t i = 0; i < n; ++i)
      {
        const auto &m = models[model_index[i]];
        if (m.weibull_modulus > 0)
          strength[i] = weibull_factor(p.position(i), cfg.dx, m.weibull_modulus, m.weibull_seed);
        const unsigned c = force_of(i).criteria;
        if (c == 0)
          continue; // (the limits are correspondence fields: only that model accepts criteria)
        if ((c & breaking::stretch) && m.breaking.critical_stretch > 0)
          stretch_limit[i] = m.breaking.critical_stretch * strength[i];
        if ((c & breaking::damage) && m.breaking.damage_driven && m.law)
          damage_limit[i] = m.breaking.damage_threshold - 1e-12;
        if ((c & breaking::energy) && m.breaking.critical_energy > 0)
          energy_limit[i] = m.breaking.critical_energy * strength[i] * strength[i];
        tension_only[i] = m.breaking.tension_only ? 1 : 0;
      }
    for (std::size_t i = 0; i < n; ++i)
      {
        bool any = has_criterion(i);
        for (auto b = fam.offsets[i]; b < fam.offsets[i + 1] && !any; ++b)
          any = has_criterion(fam.neighbours[b]);
        break_check[i] = any ? 1 : 0;
      }
    for (std::size_t i = 0; i < n; ++i)
      {
        const auto &m = models[model_index[i]];
        bond_scale[i] = force_of(i).model->micromodulus(m, cfg);
        if (has_correspondence)
          {
            mat(Fdef, i).setIdentity();
            if (m.law)
              m.law->initialise(state.data() + i * state_stride);
          }
        scale_stabilisation(i);
        // Initial weighted volume (for phi).
        double w0 = 0;
        for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
          {
            w0 += bond_weight(m, b);
          }
        weighted_volume0[i] = w0;
        if (is_owned(i))
          rebuild_shape(i); // a ghost's family is incomplete here: its owner decides
      }

    condition_particles.assign(conditions.size(), {});
    for (std::size_t c = 0; c < conditions.size(); ++c)
      {
        for (std::size_t i = own_lo; i < own_hi; ++i)
          if (conditions[c].region.contains(p.position(i), 1e-9 * cfg.dx))
            condition_particles[c].push_back(i);
        if (conditions[c].type != ParticleCondition::Type::fixed && !conditions[c].value)
          throw std::invalid_argument("particle condition '" + conditions[c].name + "' has no value");
      }
  }

  void
  PeridynamicSystem::scale_stabilisation(const std::size_t i)
  {
    if (!force_of(i).state_based)
      return;
    const auto &m = models[model_index[i]];
    if (m.stabilisation == Stabilisation::silling)
      stab_vector[i] = m.stabilisation_coefficient * bond_scale[i] * energy_weight(i);
    else if (m.stabilisation == Stabilisation::hourglass)
      {
        stab_axial[i] = m.stabilisation_coefficient * bond_scale[i] * energy_weight(i);
        has_hourglass = has_hourglass || m.stabilisation_coefficient * bond_scale[i] != 0;
      }
  }

  double
  PeridynamicSystem::law_dissipation(const std::size_t i) const
  {
    // The law's dissipation density over the particle's share of the energy (beta psi V); a
    // projectile (PMB-free correspondence outside the coupling) has beta = psi = 1.
    if (state.empty())
      return 0; // a bond-based system: its laws give densities only
    return energy_weight(i) * psi[i] * p.volume[i] * state[i * state_stride + materials::slot::dissipated_energy];
  }

  void
  PeridynamicSystem::compute_accelerations(const double t)
  {
    const double dt = initialised ? t - last_time : 0.0;
    if (halo && !initialised)
      update_ghosts();
    for (auto &c : f)
      std::fill(c.begin(), c.end(), 0.0);
    // The force models' passes (pd/force_model.h), in registry order.
    bool kinematics = false, positions = contact != nullptr;
    for (std::size_t k = 0; k < force_models.size(); ++k)
      if (force_models[k]->has_kinematics())
        {
          force_models[k]->kinematics(force_pass(k), dt);
          kinematics = true;
        }
    if (halo && kinematics)
      halo->exchange(fields.group(HaloGroup::kinematics));
    for (const auto &model : force_models)
      positions = positions || model->needs_current_positions();
    if (positions)
      {
        // Current positions once per step (ghosts included), so the PMB bond loop and the contact
        // pairs read 3 arrays instead of 6.
        const std::size_t n = p.size();
        for (int d = 0; d < 3; ++d)
          current[d].resize(n);
        for (std::size_t i = 0; i < n; ++i)
          {
            current[0][i] = p.x[i] + u[0][i];
            current[1][i] = p.y[i] + u[1][i];
            current[2][i] = p.z[i] + u[2][i];
          }
      }
    strain_energy_bonds = 0;
    for (std::size_t k = 0; k < force_models.size(); ++k)
      force_models[k]->forces(force_pass(k));
    contact_forces();
    std::vector<Vector3d> rigid_force_old;
    for (const auto &r : rigid)
      rigid_force_old.push_back(r.force);
    rigid_body_forces(t);
    // Work of a prescribed body on the particles over the step: -F_body . V dt, trapezoidal in
    // the reaction F_body.
    for (std::size_t k = 0; k < rigid.size(); ++k)
      if (rigid[k].prescribed && initialised)
        {
          const double dW = -0.5 * (rigid_force_old[k] + rigid[k].force).dot(rigid[k].velocity) * dt;
          rigid[k].work += dW;
          rigid_work_magnitude += std::abs(dW);
        }

    // Body forces, and their work over the step at the mid-step velocity, trapezoidal in the force
    // (the last step's force per particle and condition is the field body_force_old).
    {
      unsigned int k = 0; // body-force condition
      for (std::size_t c = 0; c < conditions.size(); ++c)
        if (conditions[c].type == ParticleCondition::Type::body_force)
          {
            for (const auto i : condition_particles[c])
              {
                const Vector3d b = conditions[c].value(p.position(i), t);
                for (int d = 0; d < 3; ++d)
                  if (conditions[c].components[d])
                    {
                      const double F = p.volume[i] * b[d];
                      f[d][i] += F;
                      double &F_old = body_force_old[(static_cast<std::size_t>(i) * n_body_conditions + k) * 3 + d];
                      if (initialised)
                        {
                          const double dW = 0.5 * (F_old + F) * v[d][i] * dt;
                          body_force_work += dW;
                          work_magnitude += std::abs(dW);
                        }
                      F_old = F;
                    }
              }
            ++k;
          }
    }

    // Work of prescribed-velocity supports: the reaction -f over the step at the mid-step
    // velocity, trapezoidal in the force (the last step's force is the field support_force_old;
    // it is updated after all conditions, as a particle may be in several).
    if (initialised)
      for (std::size_t c = 0; c < conditions.size(); ++c)
        if (conditions[c].type == ParticleCondition::Type::velocity)
          for (const auto i : condition_particles[c])
            for (int d = 0; d < 3; ++d)
              if (conditions[c].components[d])
                {
                  const double dW = -0.5 * (support_force_old[3 * i + d] + f[d][i]) * v[d][i] * dt;
                  support_work += dW;
                  work_magnitude += std::abs(dW);
                }
    for (std::size_t c = 0; c < conditions.size(); ++c)
      if (conditions[c].type != ParticleCondition::Type::body_force)
        for (const auto i : condition_particles[c])
          for (int d = 0; d < 3; ++d)
            support_force_old[3 * i + d] = f[d][i];

    for (std::size_t i = own_lo; i < own_hi; ++i)
      {
        const double inv_m = 1.0 / (rho[i] * p.volume[i]);
        for (int d = 0; d < 3; ++d)
          a[d][i] = f[d][i] * inv_m;
      }
    for (std::size_t c = 0; c < conditions.size(); ++c)
      if (conditions[c].type != ParticleCondition::Type::body_force)
        for (const auto i : condition_particles[c])
          for (int d = 0; d < 3; ++d)
            if (conditions[c].components[d])
              a[d][i] = 0;
    if (cfg.dimension == 2)
      std::fill(a[2].begin(), a[2].end(), 0.0);
    last_time   = t;
    initialised = true;
  }

  ForcePass
  PeridynamicSystem::force_pass(const std::size_t k)
  {
    ForcePass pass;
    pass.system        = this;
    pass.settings      = &cfg;
    pass.particles     = &p;
    pass.families      = &fam;
    pass.bond_length   = bond_length.data();
    pass.models        = models.data();
    pass.model_index   = model_index.data();
    pass.selected      = force_selected[k].data();
    pass.strength      = strength.data();
    pass.current       = {current[0].data(), current[1].data(), current[2].data()};
    pass.force         = {f[0].data(), f[1].data(), f[2].data()};
    pass.own_lo        = own_lo;
    pass.own_hi        = own_hi;
    pass.n             = p.size();
    pass.first         = !initialised;
    pass.halo          = halo.get();
    pass.fields        = &fields;
    pass.strain_energy = &strain_energy_bonds;
    pass.dissipated    = &dissipated_bonds;
    return pass;
  }

  void
  PeridynamicSystem::update_ghosts()
  {
    if (halo)
      halo->exchange(fields.group(HaloGroup::motion));
  }

  void
  PeridynamicSystem::check_blending(const std::vector<double> &beta_, const std::vector<std::uint8_t> &tied_) const
  {
    const std::size_t n = p.size();
    if (beta_.size() != n || tied_.size() != n)
      throw std::invalid_argument("peridynamics: blending weights for " + std::to_string(beta_.size()) +
                                  " particles, expected " + std::to_string(n));
    for (std::size_t i = 0; i < n; ++i)
      {
        if (!(beta_[i] >= 0 && beta_[i] <= 1))
          throw std::invalid_argument("peridynamics: blending weight outside [0, 1]");
        if (beta_[i] < 1 && !force_of(i).blending)
          throw std::invalid_argument(std::string("peridynamics: blending (beta < 1) needs a force model that "
                                                  "supports it (correspondence), not ") +
                                      force_of(i).model->name());
        if (!tied_[i] && beta_[i] < 1)
          throw std::invalid_argument("peridynamics: a particle with beta < 1 must be tied to the elements");
      }
  }

  void
  PeridynamicSystem::set_blending(std::vector<double> beta_, std::vector<std::uint8_t> tied_)
  {
    if (!beta.empty())
      throw std::logic_error("peridynamics: set_blending called twice (reblend changes the weights)");
    check_blending(beta_, tied_);
    const std::size_t n = p.size();
    beta = std::move(beta_);
    tied = std::move(tied_);
    weight_correction.assign(n, 0.0);
    for (std::size_t i = 0; i < n; ++i)
      scale_stabilisation(i);
    // Fields from now on (the registry sizes, reorders and packs them with the others). beta is
    // state since the core can grow (reblend), the tied flags and the weight corrections since
    // cell roles can change during a run (CoupledSystem::rebuild): a checkpoint, an adoption
    // (adopt) and a restart must give them back.
    fields.add("beta", beta, 1, FieldRole::state, 1.0);
    fields.add("tied", tied, 1, FieldRole::state, 0.0);
    fields.add("weight correction", weight_correction, 1, FieldRole::state, 0.0);
  }

  void
  PeridynamicSystem::reblend(std::vector<double> beta_, std::vector<std::uint8_t> tied_)
  {
    if (beta.empty())
      throw std::logic_error("peridynamics: reblend before set_blending");
    check_blending(beta_, tied_);
    // Move-assigned into the members: the registry holds references to these vector objects.
    beta = std::move(beta_);
    tied = std::move(tied_);
    for (std::size_t i = 0; i < p.size(); ++i)
      scale_stabilisation(i);
  }

  void
  PeridynamicSystem::start_deformed(const std::size_t i, const Eigen::Matrix3d &F, const double dt)
  {
    const auto &m = models[model_index[i]];
    if (!force_of(i).uses_law || !m.law)
      return;
    std::vector<double> scratch(state_stride);
    double             *s = state.data() + i * state_stride;
    m.law->initialise(s);
    if (!(F.determinant() > 0))
      return; // an inverted element: the particle starts at rest in the reference state
    Matrix3d F_end = F;
    try
      {
        if (cfg.dimension == 2 && cfg.plane_stress)
          F_end(2, 2) = plane_stress_update(m, Matrix3d::Identity(), F, 1.0, dt, s, scratch.data());
        else
          materials::objective_update(*m.law, m.rotation, Matrix3d::Identity(), F, dt, s, s, scratch.data());
      }
    catch (const std::domain_error &)
      {
        m.law->initialise(s);
        F_end.setIdentity();
      }
    mat(Fdef, i) = F_end;
  }

  void
  PeridynamicSystem::set_tied(std::vector<std::uint8_t> tied_)
  {
    if (beta.empty())
      throw std::logic_error("peridynamics: set_tied before set_blending");
    if (tied_.size() != p.size())
      throw std::invalid_argument("peridynamics: tied flags for " + std::to_string(tied_.size()) + " particles, expected " +
                                  std::to_string(p.size()));
    for (std::size_t i = 0; i < p.size(); ++i)
      if (!tied_[i] && beta[i] < 1)
        throw std::invalid_argument("peridynamics: a particle with beta < 1 must be tied to the elements");
    tied = std::move(tied_); // the registry holds a reference to the member: same vector object
  }

  void
  PeridynamicSystem::for_each_gradient_weight(
    const std::size_t i, const std::function<void(std::size_t, const Eigen::Vector3d &)> &fn) const
  {
    const auto &m = models[model_index[i]];
    if (!force_of(i).uses_law || fragment[i])
      return;
    const Matrix3d Ki = mat(Kinv, i);
    for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
      if (fam.bond_state[b])
        {
          const auto j = fam.neighbours[b];
          fn(j, bond_weight(m, b) * (Ki * (p.position(j) - p.position(i))));
        }
  }

  std::size_t
  PeridynamicSystem::n_contact_ghosts() const
  {
    return halo && contact && contact->ghosts_active ? halo->n_contact_ghosts() : 0;
  }

  std::int64_t
  PeridynamicSystem::global_index(const std::size_t i) const
  {
    return halo ? halo->global_index(i) : static_cast<std::int64_t>(i);
  }

  std::size_t
  PeridynamicSystem::global_size() const
  {
    return halo ? halo->n_global() : p.size();
  }

  std::vector<double>
  PeridynamicSystem::sum_over_ranks(const std::vector<double> &partial) const
  {
    return halo ? halo->sum(partial) : partial;
  }

  unsigned long
  PeridynamicSystem::sum_over_ranks(const unsigned long partial) const
  {
    return halo ? halo->sum(partial) : partial;
  }

  void
  PeridynamicSystem::kick(const double h)
  {
    const std::size_t n = p.size();
    // A tied particle's velocity is the FE field's (set by the coupling).
    for (int d = 0; d < 3; ++d)
      for (std::size_t i = 0; i < n; ++i)
        if (!is_tied(i))
          v[d][i] += h * a[d][i];
    for (auto &r : rigid)
      if (!r.prescribed)
        r.velocity += h * r.force / r.mass;
  }

  void
  PeridynamicSystem::impose_conditions(const double t)
  {
    // A change of a prescribed velocity is work of the support: 1/2 m (v_new^2 - v_old^2) (the
    // force part of its work is booked in compute_accelerations).
    for (std::size_t c = 0; c < conditions.size(); ++c)
      for (const auto i : condition_particles[c])
        {
          if (conditions[c].type == ParticleCondition::Type::body_force)
            break;
          const Vector3d value = conditions[c].type == ParticleCondition::Type::velocity
                                   ? conditions[c].value(p.position(i), t)
                                   : Vector3d::Zero();
          for (int d = 0; d < 3; ++d)
            if (conditions[c].components[d])
              {
                const double dW = 0.5 * mass(i) * (value[d] * value[d] - v[d][i] * v[d][i]);
                support_work += dW;
                work_magnitude += std::abs(dW);
                v[d][i] = value[d];
              }
        }
  }

  void
  PeridynamicSystem::apply_kinematic_conditions(const double t, const double dt)
  {
    impose_conditions(t + 0.5 * dt);
  }

  void
  PeridynamicSystem::drift(const double dt)
  {
    const std::size_t n = p.size();
    for (int d = 0; d < 3; ++d)
      for (std::size_t i = 0; i < n; ++i)
        if (!is_tied(i))
          u[d][i] += dt * v[d][i];
    for (auto &r : rigid)
      {
        r.position += dt * r.velocity;
      }
  }

  void
  PeridynamicSystem::finish_step(const double t, const double dt)
  {
    impose_conditions(t);
    // Migration: once a particle has moved repartition_distance from where the last partition
    // saw it (an exact maximum: the same decision on any number of ranks).
    if (cfg.repartition_distance > 0 && beta.empty())
      {
        double far = 0;
        for (std::size_t i = own_lo; i < own_hi; ++i)
          {
            const double dx = p.x[i] + u[0][i] - partition_key[0][i], dy = p.y[i] + u[1][i] - partition_key[1][i],
                         dz = p.z[i] + u[2][i] - partition_key[2][i];
            far = std::max(far, dx * dx + dy * dy + dz * dz);
          }
        if (halo)
          far = -halo->min(-far);
        if (far > cfg.repartition_distance * cfg.repartition_distance)
          repartition();
      }
    // Rebalancing: one collective every rebalance_interval steps (none on one rank; the
    // integrator's initialise, dt = 0, is not a step).
    if (dt > 0)
      ++balanced.step;
    if (cfg.rebalance_imbalance > 0 && beta.empty() && halo && dt > 0 && balanced.step % cfg.rebalance_interval == 0)
      {
        if (imbalance() > cfg.rebalance_imbalance)
          rebalance();
      }
  }

  bool
  PeridynamicSystem::state_is_finite() const
  {
    bool finite = true;
    for (int d = 0; d < 3 && finite; ++d)
      for (std::size_t i = own_lo; i < own_hi; ++i)
        if (!std::isfinite(u[d][i]) || !std::isfinite(v[d][i]))
          {
            finite = false;
            break;
          }
    for (const auto &r : rigid)
      if (!r.position.allFinite() || !r.velocity.allFinite())
        finite = false;
    return halo ? halo->all(finite) : finite;
  }

  time::Energies
  PeridynamicSystem::energies() const
  {
    time::Energies e;
    for (std::size_t i = own_lo; i < own_hi; ++i)
      {
        if (!is_tied(i))
          e.kinetic += 0.5 * mass(i) * (v[0][i] * v[0][i] + v[1][i] * v[1][i] + v[2][i] * v[2][i]);
        if (force_of(i).uses_law && !fragment[i])
          e.strain += energy_weight(i) * psi[i] * p.volume[i] * state[i * state_stride + materials::slot::elastic_energy];
      }
    e.strain += strain_energy_stab + strain_energy_hourglass + strain_energy_bonds + contact_energy;
    double dissipated = dissipated_bonds + dissipated_family;
    for (std::size_t i = own_lo; i < own_hi; ++i)
      if (models[model_index[i]].law)
        dissipated += law_dissipation(i);
    double support = support_work + body_force_work, magnitude = work_magnitude;
    if (halo)
      {
        const auto s = halo->sum({e.kinetic, e.strain, dissipated, support, magnitude});
        e.kinetic = s[0], e.strain = s[1], dissipated = s[2], support = s[3], magnitude = s[4];
      }
    for (const auto &r : rigid)
      {
        e.strain += r.contact_energy;
        if (!r.prescribed)
          e.kinetic += 0.5 * r.mass * r.velocity.squaredNorm();
        else
          e.external_work += r.work;
      }
    e.external_work += support;
    e.work_magnitude = magnitude + rigid_work_magnitude;
    e.dissipated     = dissipated;
    return e;
  }

  Totals
  PeridynamicSystem::totals(const std::vector<std::uint8_t> *region) const
  {
    Totals t;
    double contact_sum = contact_energy;
    double dissipated = dissipated_bonds + dissipated_family;
    unsigned long damaged = 0, counted = 0;
    for (std::size_t i = own_lo; i < own_hi; ++i)
      {
        if (models[model_index[i]].law)
          dissipated += law_dissipation(i);
        if (region && !(*region)[i])
          continue;
        ++counted;
        // phi > 0 needs a broken bond: a byte scan first, the weighted sum only then.
        bool any_broken = false;
        for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
          if (fam.bond_state[b] == 0)
            any_broken = true, ++t.broken_bonds;
        t.bonds += fam.offsets[i + 1] - fam.offsets[i];
        damaged += any_broken && local_damage(i) > 1e-12 ? 1 : 0;
        t.fragments += fragment[i];
      }
    if (halo)
      {
        const auto s = halo->sum({contact_sum, dissipated});
        contact_sum = s[0], dissipated = s[1];
        t.bonds        = halo->sum(t.bonds);
        t.broken_bonds = halo->sum(t.broken_bonds);
        damaged        = halo->sum(damaged);
        counted        = halo->sum(counted);
        t.fragments    = halo->sum(t.fragments);
      }
    t.contact_energy = contact_sum;
    for (const auto &r : rigid)
      t.contact_energy += r.contact_energy;
    t.dissipated_energy = dissipated;
    t.damaged_fraction  = counted ? static_cast<double>(damaged) / counted : 0.0;
    return t;
  }

  Eigen::Matrix3d
  PeridynamicSystem::deformation_gradient(const std::size_t i) const
  {
    if (Fdef.empty())
      return Matrix3d::Identity(); // a bond-based system
    return mat(Fdef, i);
  }

  Eigen::Matrix3d
  PeridynamicSystem::stress(const std::size_t i) const
  {
    if (!force_of(i).uses_law || fragment[i])
      return Matrix3d::Zero();
    return materials::stress_of(state.data() + i * state_stride);
  }

  double
  PeridynamicSystem::local_damage(const std::size_t i) const
  {
    if (!(weighted_volume0[i] > 0))
      return 0;
    // weighted_volume is refreshed with K; PMB particles count their intact bonds here.
    const auto &m = models[model_index[i]];
    double      w = 0;
    for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
      if (fam.bond_state[b])
        w += bond_weight(m, b);
    return 1.0 - w / weighted_volume0[i];
  }

  double
  PeridynamicSystem::material_damage(const std::size_t i) const
  {
    const auto &m = models[model_index[i]];
    return m.law && !state.empty() ? m.law->damage(state.data() + i * state_stride) : std::nan("");
  }

  double
  PeridynamicSystem::pressure(const std::size_t i) const
  {
    return -stress(i).trace() / 3.0;
  }

  double
  PeridynamicSystem::plastic_strain(const std::size_t i) const
  {
    const auto &m = models[model_index[i]];
    return m.law && !state.empty() ? m.law->equivalent_plastic_strain(state.data() + i * state_stride) : std::nan("");
  }

  Eigen::Vector3d
  PeridynamicSystem::momentum() const
  {
    Vector3d P = Vector3d::Zero();
    for (std::size_t i = own_lo; i < own_hi; ++i)
      if (!is_tied(i))
        P += mass(i) * velocity(i);
    if (halo)
      {
        const auto s = halo->sum({P[0], P[1], P[2]});
        P            = Vector3d(s[0], s[1], s[2]);
      }
    for (const auto &r : rigid)
      if (!r.prescribed)
        P += r.mass * r.velocity;
    return P;
  }

  Eigen::Vector3d
  PeridynamicSystem::internal_force_sum() const
  {
    Vector3d s = Vector3d::Zero();
    for (std::size_t i = own_lo; i < own_hi; ++i)
      s += force(i);
    if (halo)
      {
        const auto t = halo->sum({s[0], s[1], s[2]});
        s            = Vector3d(t[0], t[1], t[2]);
      }
    return s;
  }

  void
  PeridynamicSystem::break_bonds(const std::function<bool(std::size_t, std::size_t)> &keep)
  {
    for (std::size_t i = own_lo; i < own_hi; ++i)
      for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
        if (fam.bond_state[b] && !keep(i, fam.neighbours[b]))
          {
            fam.bond_state[b] = 0;
            dirty[i]          = 1;
          }
    for (std::size_t i = own_lo; i < own_hi; ++i)
      if (dirty[i])
        rebuild_shape(i);
  }

  void
  PeridynamicSystem::set_affine_state(const Eigen::Matrix3d &A, const Eigen::Vector3d &c, const Eigen::Matrix3d &B)
  {
    for (std::size_t i = 0; i < p.size(); ++i)
      {
        const Vector3d x  = p.position(i);
        const Vector3d uu = (A - Matrix3d::Identity()) * x + c;
        const Vector3d vv = B * x;
        for (int d = 0; d < 3; ++d)
          u[d][i] = uu[d], v[d][i] = vv[d];
      }
  }

  double
  PeridynamicSystem::stable_time_step() const
  {
    // Silling & Askari (2005): dt_i = sqrt(2 rho_i / sum_j V_j C_ij), C_ij = c / |xi| for the
    // bond-based model; for correspondence c = 18 M / (pi delta^4) with the stabilisation added
    // (C_ij = c (1 + G) omega-normalised / |xi|); plus six contact neighbours at k_c V_j / delta.
    double dt = std::numeric_limits<double>::max();
    for (std::size_t i = own_lo; i < own_hi; ++i)
      {
        const auto &m           = models[model_index[i]];
        const bool  state_based = force_of(i).state_based;
        // sum_j V_j lambda omega / |xi|, and the influence normalised to unit mean over the
        // family (weighted by |xi|^2 V_j, as K weighs the bonds), so that omega only shifts the
        // stiffness between bonds.
        double sum = 0, w_r2 = 0, r2 = 0;
        for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
          {
            const auto   j      = fam.neighbours[b];
            const double r      = (p.position(j) - p.position(i)).norm();
            const double lambda = cfg.partial_volume ? partial_volume(r, cfg.delta, cfg.dx) : 1.0;
            const double omega  = state_based ? influence_value(m.influence, r, cfg.delta) : 1.0;
            sum += p.volume[j] * lambda * omega / r;
            w_r2 += omega * lambda * p.volume[j] * r * r;
            r2 += lambda * p.volume[j] * r * r;
          }
        double C = bond_scale[i] * sum * (w_r2 > 0 ? r2 / w_r2 : 1.0);
        if (state_based && m.stabilisation != Stabilisation::none)
          C *= 1.0 + m.stabilisation_coefficient;
        if (contact)
          C += 6.0 * cfg.contact.stiffness_factor * bond_scale[i] * p.volume[i] / cfg.delta;
        if (C > 0)
          dt = std::min(dt, std::sqrt(2.0 * rho[i] / C));
        for (const auto &r : rigid)
          if (r.law == RigidBody::Law::linear)
            dt = std::min(dt, std::sqrt(2.0 * rho[i] / r.stiffness));
      }
    return halo ? halo->min(dt) : dt;
  }
} // namespace shard::pd
