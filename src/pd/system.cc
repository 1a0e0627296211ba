#include <shard/pd/halo.h>
#include <shard/pd/system.h>

#include "../contact/contact_list.h"

#include <Eigen/Dense>
#include <Eigen/Eigenvalues>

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
  using RowMatrix3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;

  namespace
  {
    Eigen::Map<RowMatrix3>
    mat(std::vector<double> &data, const std::size_t i)
    {
      return Eigen::Map<RowMatrix3>(data.data() + 9 * i);
    }
    Eigen::Map<const RowMatrix3>
    mat(const std::vector<double> &data, const std::size_t i)
    {
      return Eigen::Map<const RowMatrix3>(data.data() + 9 * i);
    }

    /// Bond-based micromodulus scale of a model: the PMB's c, or for correspondence c = 18 M /
    /// (pi delta^4) in 3D (Silling & Askari 2005 with the P-wave modulus M = K + 4G/3 standing for
    /// K, so that it bounds the stiffness of the law) and 12 M_2D / (pi t delta^3) in 2D (the planar
    /// form, per thickness t; M_2D = lambda + 2G of plane strain or plane stress). It scales the
    /// stabilisation, the contact stiffness and the stable step.
    double
    micromodulus_scale(const MaterialModel &m, const Settings &s)
    {
      if (m.kind == ModelKind::pmb)
        return m.pmb.micromodulus;
      return correspondence_micromodulus(m.law->reference_bulk_modulus(), m.law->reference_shear_modulus(), s);
    }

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
    for (auto &m : models)
      {
        if (m.kind == ModelKind::correspondence && !m.law)
          throw std::invalid_argument("peridynamics: material " + std::to_string(m.id) +
                                      " uses correspondence but has no constitutive law");
        if (m.density <= 0)
          m.density = m.law ? m.law->density() : 0;
        if (!(m.density > 0))
          throw std::invalid_argument("peridynamics: material " + std::to_string(m.id) + " needs a positive density");
        if (m.kind == ModelKind::pmb && !(m.pmb.micromodulus > 0))
          throw std::invalid_argument("peridynamics: material " + std::to_string(m.id) +
                                      " (pmb) needs a positive micromodulus");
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
    constexpr double inf = std::numeric_limits<double>::infinity();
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
    fields.add("f", f, R::scratch);
    fields.add("model_index", model_index, 1, R::derived);
    fields.add("density", rho, 1, R::derived);
    fields.add("bond_scale", bond_scale, 1, R::derived);
    fields.add("weighted_volume0", weighted_volume0, 1, R::derived);
    fields.add("dirty", dirty, 1, R::state, 1.0);
    fields.add("fragment", fragment, 1, R::state);
    fields.add("break_check", break_check, 1, R::derived);
    fields.add("strength", strength, 1, R::derived, 1.0);
    fields.add("s0", s0, 1, R::state, std::numeric_limits<double>::max());
    fields.add("s0_new", s0_new, 1, R::scratch);
    fields.add("current", current, R::scratch);
    // The correspondence fields: allocated only when a correspondence model is used (a bond-based
    // system leaves them empty; every reader checks the kind of model or the array).
    if (has_correspondence)
      {
        // rebuild_shape also lowers psi and books dissipation: K^-1 is saved, never recomputed.
        fields.add("Kinv", Kinv, 9, R::state);
        fields.add("F", Fdef, 9, R::state);
        fields.add("A", Apk, 9, R::state); // ghosts' A is read by the force pass
        fields.add("law_state", state, state_stride, R::state);
        fields.add("stab_vector", stab_vector, 1, R::derived);
        fields.add("stab_axial", stab_axial, 1, R::derived);
        fields.add("weighted_volume", weighted_volume, 1, R::state);
        fields.add("psi", psi, 1, R::state, 1.0);
        fields.add("share_sum", share_sum, 1, R::state);
        fields.add("share_lost", share_lost, 1, R::state);
        fields.add("damage_now", damage_now, 1, R::state);
        fields.add("stretch_limit", stretch_limit, 1, R::derived, inf);
        fields.add("damage_limit", damage_limit, 1, R::derived, inf);
        fields.add("energy_limit", energy_limit, 1, R::derived, inf);
        fields.add("tension_only", tension_only, 1, R::derived);
        fields.add("Bpk", Bpk, 9, R::scratch);
      }
    bool supports = false;
    for (const auto &c : conditions)
      supports = supports || c.type != ParticleCondition::Type::body_force;
    if (supports)
      fields.add("support_force_old", support_force_old, 3, R::state);
    if (n_body_conditions > 0)
      fields.add("body_force_old", body_force_old, 3 * n_body_conditions, R::state);
    if (contact)
      fields.add("contact_y_at_build", contact->y_at_build, R::state);
    if (cfg.repartition_distance > 0)
      fields.add("partition_key", partition_key, R::state);
    // What the ghosts need from their owners, and when (Halo::exchange of a group).
    fields.carry("u", HaloGroup::motion);
    fields.carry("v", HaloGroup::motion);
    fields.carry("fragment", HaloGroup::kinematics);
    if (has_correspondence)
      for (const char *name : {"F", "A", "damage_now"})
        fields.carry(name, HaloGroup::kinematics);
    fields.carry("s0", HaloGroup::bonds);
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
    // Which kinds of model are used (the correspondence fields are allocated only if one is).
    for (const auto &m : models)
      (m.kind == ModelKind::pmb ? has_pmb : has_correspondence) = true;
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
    std::map<int, ModelKind> body_kind;
    for (std::size_t i = 0; i < n; ++i)
      {
        const auto it = index_of.find(p.material[i]);
        if (it == index_of.end())
          throw std::invalid_argument("peridynamics: particles of material " + std::to_string(p.material[i]) +
                                      " have no material model");
        model_index[i] = it->second;
        rho[i]         = models[it->second].density;
        const auto kind = models[it->second].kind;
        const auto [b, inserted] = body_kind.emplace(p.body[i], kind);
        if (!inserted && b->second != kind)
          throw std::invalid_argument("peridynamics: body " + std::to_string(p.body[i]) +
                                      " mixes correspondence and pmb materials");
      }
    // Particles whose bonds need the breaking test: their own model or a neighbour's has a
    // criterion (a bond breaks by the criteria of both ends).
    auto has_criterion = [&](const std::size_t k) {
      const auto &m = models[model_index[k]];
      return m.kind == ModelKind::correspondence &&
             (m.breaking.critical_stretch > 0 || m.breaking.critical_energy > 0 || (m.breaking.damage_driven && m.law));
    };
    for (std::size_t i = 0; i < n; ++i)
      {
        const auto &m = models[model_index[i]];
        if (m.weibull_modulus > 0)
          strength[i] = weibull_factor(p.position(i), cfg.dx, m.weibull_modulus, m.weibull_seed);
        if (m.kind != ModelKind::correspondence)
          continue;
        if (m.breaking.critical_stretch > 0)
          stretch_limit[i] = m.breaking.critical_stretch * strength[i];
        if (m.breaking.damage_driven && m.law)
          damage_limit[i] = m.breaking.damage_threshold - 1e-12;
        if (m.breaking.critical_energy > 0)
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
        bond_scale[i] = micromodulus_scale(m, cfg);
        if (has_correspondence)
          {
            mat(Fdef, i).setIdentity();
            if (m.law)
              m.law->initialise(state.data() + i * state_stride);
          }
        if (m.kind == ModelKind::correspondence)
          {
            if (m.stabilisation == Stabilisation::silling)
              stab_vector[i] = m.stabilisation_coefficient * bond_scale[i];
            else if (m.stabilisation == Stabilisation::hourglass)
              {
                stab_axial[i]  = m.stabilisation_coefficient * bond_scale[i];
                has_hourglass = has_hourglass || stab_axial[i] != 0;
              }
          }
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

  // ---------------------------------------------------------------------------------------------
  // Shape tensor K_i = sum_j omega mu xi (x) xi V_j (seed Eq. 5) over intact bonds, its inverse,
  // and the fragment test. 2D: K_zz = 1 (plane strain, F_zz = 1).
  namespace
  {
    /// psi stays at most this multiple of the intact weighted fraction (issue 13): the per-bond
    /// stiffness of a scaled family is psi / (w / w0) times the intact one's. At 2 (a step at most
    /// sqrt 2 too long) the coupled impact of V11 lost its 1-to-2-rank agreement (6e-5 at 2.4 us):
    /// round-off grew, so a scaled family never stiffens.
    constexpr double stiffening_cap = 1.0;
  } // namespace

  void
  PeridynamicSystem::rebuild_shape(const std::size_t i)
  {
    dirty[i] = 0;
    if (!has_correspondence)
      return; // no shape tensor in a bond-based system
    const auto &m = models[model_index[i]];
    Matrix3d    K = Matrix3d::Zero();
    double      w = 0;
    unsigned    intact = 0;
    const Vector3d xi_i = p.position(i);
    for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
      {
        if (!fam.bond_state[b])
          continue;
        const auto     j  = fam.neighbours[b];
        const Vector3d xi = p.position(j) - xi_i;
        const double   wv = bond_weight(m, b);
        K.noalias() += wv * xi * xi.transpose();
        w += wv;
        ++intact;
      }
    weighted_volume[i] = w;
    if (m.kind != ModelKind::correspondence || fragment[i])
      return;
    // The stored energy of i before this change of its family, plus its material dissipation so
    // far: the dissipation is booked as psi V D, so the share psi loses is kept in the total.
    const double W_i = state[i * state_stride + materials::slot::elastic_energy];
    const double D_i = state[i * state_stride + materials::slot::dissipated_energy];
    const double E_i = energy_weight(i) * p.volume[i] * ((std::isfinite(W_i) ? W_i : 0.0) + (std::isfinite(D_i) ? D_i : 0.0));
    if (cfg.dimension == 2)
      K(2, 2) = 1.0, K(0, 2) = K(2, 0) = K(1, 2) = K(2, 1) = 0.0;
    // Too few bonds left: fewer than dim, or an intact weighted volume below the material's
    // minimum fraction of the initial one (the response of a correspondence particle stiffens
    // roughly as 1 / intact bonds, so a thin family would outrun the time step planned at the start).
    bool singular = intact < cfg.dimension || w < m.minimum_intact_fraction * weighted_volume0[i];
    if (!singular)
      {
        // Condition number of the symmetric positive semi-definite K from its eigenvalues; the
        // in-plane block only in 2D.
        Eigen::SelfAdjointEigenSolver<Matrix3d> eig;
        if (cfg.dimension == 3)
          eig.computeDirect(K, Eigen::EigenvaluesOnly);
        else
          {
            Matrix3d K2 = K;
            K2(2, 2)    = 0.5 * (K(0, 0) + K(1, 1));
            eig.computeDirect(K2, Eigen::EigenvaluesOnly);
          }
        const auto   ev = eig.eigenvalues();
        const double lo = ev.minCoeff(), hi = ev.maxCoeff();
        singular        = !(lo > 0) || hi / lo > m.maximum_condition;
      }
    if (singular)
      {
        // A free fragment: no stress, mass kept; its remaining bonds break at the end of this
        // step from both ends (correspondence_forces), after which only contact acts on it. Its
        // stored energy leaves the strain energy: booked as released (dissipated).
        dissipated_family += psi[i] * E_i;
        psi[i]      = 0;
        fragment[i] = 1;
        mat(Kinv, i).setZero();
        mat(Apk, i).setZero();
        mat(Fdef, i).setIdentity();
        return;
      }
    mat(Kinv, i) = K.inverse();
    // Scaled families: psi drops by the energy share of the copies the particle lost, e_b over
    // its energy (e_b = 1/2 w eta . A_i xi at the break: the energy the breaking criterion
    // weighed), and at least to the intact weighted fraction (stiffening_cap), so that the
    // particle never stiffens; the energy of the lost share is released. The particle's energy is
    // the larger of its stored elastic energy beta psi W and the family's share sum S_i = 1/2
    // A_i : H_i. For an elastic law they agree until bonds break; then the law, which integrates
    // its strain from increments (no jump when K changes), holds more than the F of the intact
    // bonds shows, and e_b / S_i would release more than the bond's energy (39 % more on the
    // branching plate). For an inelastic law S_i holds the plastic work as well, and e_b / W
    // would empty psi at one break.
    if (m.thinned_family == ThinnedFamily::scaled && weighted_volume0[i] > 0)
      {
        const double by_weight = w / weighted_volume0[i];
        const double stored    = energy_weight(i) * psi[i] * (std::isfinite(W_i) ? W_i : 0.0);
        const double reference = std::max(stored, share_sum[i]);
        double       psi_new   = psi[i];
        if (reference > 0 && share_lost[i] > 0)
          psi_new = psi[i] * (1.0 - std::min(1.0, share_lost[i] / reference));
        psi_new = std::min(psi_new, stiffening_cap * by_weight);
        dissipated_family += (psi[i] - psi_new) * E_i;
        psi[i] = psi_new;
      }
    share_lost[i] = 0;
  }

  // ---------------------------------------------------------------------------------------------
  // F_i = I + [sum omega mu (u_j - u_i) (x) xi V_j] K^-1 (the same as sum omega mu Y (x) xi V_j K^-1,
  // written so that small displacements keep their digits), Fdot_i likewise from the mid-step
  // velocities; the step's F_n = F - dt Fdot is the gradient of the positions at the start of the
  // step seen through the current family (exact when no bond broke: u_{n+1} = u_n + dt v_{n+1/2}),
  // so a bond that breaks changes K without a spurious strain jump. Then the objective update of
  // the law (materials/kinematics.h) and A_i = P_i K_i^-1, P = J sigma F^-T (seed Eq. 6).
  void
  PeridynamicSystem::correspondence_kinematics(const double dt)
  {
    std::vector<double> scratch(state_stride);
    const bool          plane_stress = cfg.dimension == 2 && cfg.plane_stress;
    double              e_stab = 0;
    for (std::size_t i = own_lo; i < own_hi; ++i)
      {
        const auto &m = models[model_index[i]];
        if (m.kind != ModelKind::correspondence)
          continue;
        if (dirty[i])
          rebuild_shape(i);
        if (fragment[i])
          continue;
        // H = sum w (u_j - u_i) (x) xi, Hd = sum w (v_j - v_i) (x) xi, written out in scalars (GCC
        // at -O2 does not inline Eigen's small outer products here; measured 18 % of a step).
        double       h[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0}, hd[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0}, eta2 = 0;
        const double xi0 = p.x[i], yi0 = p.y[i], zi0 = p.z[i];
        const double ux = u[0][i], uy = u[1][i], uz = u[2][i];
        const double vx = v[0][i], vy = v[1][i], vz = v[2][i];
        for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
          {
            if (!fam.bond_state[b])
              continue;
            const auto   j  = fam.neighbours[b];
            const double wv = bond_weight(m, b);
            const double x0 = p.x[j] - xi0, x1 = p.y[j] - yi0, x2 = p.z[j] - zi0;
            const double e0 = wv * (u[0][j] - ux), e1 = wv * (u[1][j] - uy), e2 = wv * (u[2][j] - uz);
            const double d0 = wv * (v[0][j] - vx), d1 = wv * (v[1][j] - vy), d2 = wv * (v[2][j] - vz);
            h[0] += e0 * x0, h[1] += e0 * x1, h[2] += e0 * x2;
            h[3] += e1 * x0, h[4] += e1 * x1, h[5] += e1 * x2;
            h[6] += e2 * x0, h[7] += e2 * x1, h[8] += e2 * x2;
            hd[0] += d0 * x0, hd[1] += d0 * x1, hd[2] += d0 * x2;
            hd[3] += d1 * x0, hd[4] += d1 * x1, hd[5] += d1 * x2;
            hd[6] += d2 * x0, hd[7] += d2 * x1, hd[8] += d2 * x2;
            eta2 += e0 * (u[0][j] - ux) + e1 * (u[1][j] - uy) + e2 * (u[2][j] - uz);
          }
        const Matrix3d H  = Eigen::Map<const RowMatrix3>(h);
        const Matrix3d Hd = Eigen::Map<const RowMatrix3>(hd);
        const Matrix3d Ki   = mat(Kinv, i);
        const Matrix3d G    = H * Ki;
        Matrix3d       F    = Matrix3d::Identity() + G;
        const Matrix3d Fdot = Hd * Ki;
        const double   fzz_old = Fdef[9 * i + 8]; // plane stress: the last step's F_zz
        // Silling's stabilisation energy 1/2 G c (1/delta) sum w |Y - F xi|^2 of i's bonds, in closed
        // form: with eta = u_j - u_i, Y - F xi = eta - G xi and G K = H, so the sum is
        // sum w |eta|^2 - 2 tr(G^T H) + tr(G K G^T) = sum w |eta|^2 - tr(G^T H) (no per-bond work).
        const double e_i = stab_vector[i] == 0 ? 0.0 :
                             0.5 * stab_vector[i] / cfg.delta * p.volume[i] * (eta2 - (G.array() * H.array()).sum());
        double *s           = state.data() + i * state_stride;
        if (dt > 0)
          {
            try
              {
                if (plane_stress)
                  F(2, 2) = plane_stress_update(m, F - dt * Fdot, F, fzz_old, dt, s, scratch.data());
                else
                  materials::objective_update(*m.law, m.rotation, F - dt * Fdot, F, dt, s, s, scratch.data());
              }
            catch (const std::domain_error &)
              {
                // det F <= 0 (a particle turned inside out): it leaves the continuum as a fragment,
                // its stored energy released.
                const double W_i = s[materials::slot::elastic_energy] + s[materials::slot::dissipated_energy];
                dissipated_family += psi[i] * energy_weight(i) * p.volume[i] * (std::isfinite(W_i) ? W_i : 0.0);
                psi[i]      = 0;
                fragment[i] = 1;
                mat(Apk, i).setZero();
                mat(Fdef, i).setIdentity();
                continue;
              }
          }
        mat(Fdef, i) = F;
        e_stab += e_i;
        damage_now[i]        = law_damage(i);
        const Matrix3d sigma = materials::stress_of(s);
        const double   J     = F.determinant();
        const Matrix3d P     = J * sigma * F.inverse().transpose();
        mat(Apk, i)          = energy_weight(i) * psi[i] * P * Ki;
        // S_i = 1/2 sum w eta . A xi = 1/2 A : H (no per-bond work).
        share_sum[i] = 0.5 * (mat(Apk, i).array() * H.array()).sum();
      }
    strain_energy_stab = e_stab;
  }

  // Plane stress (2D): the in-plane part of F comes from the bonds, F_zz from sigma_zz = 0. The law
  // is updated from the state at the start of the step with trial values of F_zz (Newton on
  // sigma_zz(F_zz) with the elastic tangent dsigma_zz / d ln F_zz = K + 4G/3 first, then secants),
  // the same local iteration as LS-DYNA's plane-stress shells use for 3D laws (Hallquist, LS-DYNA
  // Theory Manual, "plane stress plasticity"). Returns F_zz; the state holds the converged update.
  double
  PeridynamicSystem::plane_stress_update(const MaterialModel &m, Matrix3d F_old, Matrix3d F_new, const double fzz_old,
                                         const double dt, double *s, double *scratch)
  {
    const auto  &law = *m.law;
    const double M   = law.reference_bulk_modulus() + 4.0 / 3.0 * law.reference_shear_modulus();
    plane_stress_start.assign(s, s + state_stride);
    F_old(2, 2) = fzz_old;
    double       fzz = fzz_old, f_prev = 0, g_prev = 0;
    double       slope = M;
    for (int it = 0; it < 25; ++it)
      {
        F_new(2, 2) = fzz;
        materials::objective_update(law, m.rotation, F_old, F_new, dt, plane_stress_start.data(), s, scratch);
        const Matrix3d sigma = materials::stress_of(s);
        const double   g     = sigma(2, 2);
        const double   scale = std::max({std::abs(sigma(0, 0)), std::abs(sigma(1, 1)), std::abs(sigma(0, 1))});
        if (std::abs(g) <= 1e-10 * scale || std::abs(g) <= 1e-14 * M)
          break;
        if (it > 0 && fzz != f_prev)
          {
            const double secant = (g - g_prev) / std::log(fzz / f_prev);
            if (secant > 1e-6 * M) // a softened (or failed) law: keep the last useful slope
              slope = secant;
          }
        f_prev = fzz, g_prev = g;
        fzz *= std::exp(std::clamp(-g / slope, -0.2, 0.2));
      }
    return fzz;
  }

  // rho_i a_i = sum_j omega mu (A_i + A_j) xi V_j (seed Eq. 3-4) plus the stabilisation of both
  // ends; force f_i = V_i rho_i a_i. Gather over i's family only.
  //
  // Stabilisation weights. Silling's term uses the weights of K (omega lambda V_j, over delta for
  // the units): the stabilisation energy W_s = 1/2 sum G c (omega lambda / delta) |Y - F xi|^2 V_j
  // is then stationary in F, because F is the weighted least-squares fit of the bonds
  // (sum omega lambda V (Y - F xi) (x) xi = N - F K = 0), so the force (which holds F fixed) is the
  // exact gradient of W_s and the scheme conserves energy. The hourglass term is axial and has no
  // such property (it is the Peridigm/Littlewood form).
  //
  // Bond breaking is decided here, after every law update of the step, from a criterion symmetric
  // in the two ends (the stretch limits and damage thresholds of both ends' models, fragments at
  // either end), so both stored copies of a bond break in the same step; the bond still carries
  // its force in that step (as LAMMPS), and K is rebuilt at the next step.
  void
  PeridynamicSystem::correspondence_forces()
  {
    if (!has_correspondence)
      return;
    const double inv_delta = 1.0 / cfg.delta;
    const double inf       = std::numeric_limits<double>::infinity();
    double       e_hourglass = 0;
    // Silling's term folded into one matrix per particle (ghosts included):
    //   w (A_i + A_j) xi + (w/delta) (g_i (Y - F_i xi) + g_j (Y - F_j xi))
    //     = w [(B_i + B_j) xi + (g_i + g_j) Y / delta],   B = A - (g / delta) F,
    // so a bond loads one matrix of its neighbour instead of two.
    // The breaking data of both ends packed per particle, so that a bond reads one record of its
    // neighbour instead of five arrays.
    const std::size_t n = p.size();
    Bpk.resize(9 * n);
    ends.resize(n);
    for (std::size_t i = 0; i < n; ++i)
      {
        for (int k = 0; k < 9; ++k)
          Bpk[9 * i + k] = Apk[9 * i + k] - stab_vector[i] * inv_delta * Fdef[9 * i + k];
        ends[i] = {stab_vector[i], damage_now[i], damage_limit[i], stretch_limit[i], energy_limit[i],
                   static_cast<std::uint32_t>((fragment[i] ? 1u : 0u) | (tension_only[i] ? 2u : 0u))};
      }
    // Local pointers: the stores to the byte-wide bond states may alias anything, and would
    // otherwise make the compiler reload every array's address in each bond.
    const double *const X = p.x.data(), *const Y = p.y.data(), *const Z = p.z.data();
    const double *const U0 = u[0].data(), *const U1 = u[1].data(), *const U2 = u[2].data();
    const double *const B = Bpk.data(), *const length = bond_length.data();
    const EndData *const ends = this->ends.data();
    const std::int32_t *const nbr = fam.neighbours.data();
    std::uint8_t *const       state_of = fam.bond_state.data();
    const double *const       V        = p.volume.data();
    const bool                pv       = cfg.partial_volume;
    const double              delta = cfg.delta, dx = cfg.dx;
    for (std::size_t i = own_lo; i < own_hi; ++i)
      {
        const auto &m = models[model_index[i]];
        if (m.kind != ModelKind::correspondence)
          continue;
        if (fragment[i])
          {
            // A fragment keeps no bond: cut its copies (the neighbours cut theirs in their loops).
            for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
              fam.bond_state[b] = 0;
            continue;
          }
        const double *Bi   = B + 9 * i;
        const auto    kind = m.influence; // the same weight as bond_weight(), from local copies
        const double  gi = stab_vector[i], hi = stab_axial[i];
        const bool    check_i = break_check[i] != 0;
        const double  sc_i = stretch_limit[i], thr_i = damage_limit[i], Di = damage_now[i], wc_i = energy_limit[i];
        const bool    to_i = tension_only[i] != 0;
        double        a0 = 0, a1 = 0, a2 = 0, e_i = 0; // e_i: hourglass energy of i's copies
        double        released = 0; // stabilisation energy of i's copies that break
        bool          broke = false;
        const double  xi0 = X[i], yi0 = Y[i], zi0 = Z[i];
        const double  ux = U0[i], uy = U1[i], uz = U2[i];
        for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
          {
            if (!state_of[b])
              continue;
            const auto     j     = nbr[b];
            const double   r     = length[b];
            const double   lam   = pv ? partial_volume(r, delta, dx) : 1.0;
            const double   wv    = influence_value(kind, r, delta) * lam * V[j];
            const EndData &end_j = ends[j];
            const double   x0 = X[j] - xi0, x1 = Y[j] - yi0, x2 = Z[j] - zi0;
            const double   y0 = x0 + U0[j] - ux, y1 = x1 + U1[j] - uy, y2 = x2 + U2[j] - uz;
            const double  *Bj = B + 9 * j;
            const double   gs = (gi + end_j.g) * inv_delta;
            const double   b0 = wv * ((Bi[0] + Bj[0]) * x0 + (Bi[1] + Bj[1]) * x1 + (Bi[2] + Bj[2]) * x2 + gs * y0);
            const double   b1 = wv * ((Bi[3] + Bj[3]) * x0 + (Bi[4] + Bj[4]) * x1 + (Bi[5] + Bj[5]) * x2 + gs * y1);
            const double   b2 = wv * ((Bi[6] + Bj[6]) * x0 + (Bi[7] + Bj[7]) * x1 + (Bi[8] + Bj[8]) * x2 + gs * y2);
            a0 += b0, a1 += b1, a2 += b2;
            // (Silling's energy is summed in closed form in correspondence_kinematics.)
            if (has_hourglass && (hi != 0 || stab_axial[j] != 0))
              {
                const double   hj = stab_axial[j];
                const Vector3d xi(x0, x1, x2), Y(y0, y1, y2);
                const Vector3d zi = Y - mat(Fdef, i) * xi, zj = Y - mat(Fdef, j) * xi;
                const double   len = Y.norm();
                const Vector3d e   = len > 0 ? Vector3d(Y / len) : Vector3d::Zero();
                const double   ei = zi.dot(e), ej = zj.dot(e);
                const Vector3d add = wv * inv_delta * (hi * ei + hj * ej) * e;
                a0 += add[0], a1 += add[1], a2 += add[2];
                e_i += 0.5 * wv * inv_delta * hi * ei * ei;
              }
            // Breaking, symmetric in the two ends: the bond breaks if either end is a fragment, if
            // its stretch exceeds the smaller critical stretch of the two ends' materials, or if
            // the larger damage of the two ends reaches an end's damage threshold (for a
            // tension-only material: while the bond is stretched).
            bool cut = (end_j.flags & 1u) != 0;
            if (!cut && check_i)
              {
                const double Dmax  = std::max(Di, end_j.damage);
                const bool   dmg_i = Dmax >= thr_i, dmg_j = Dmax >= end_j.damage_limit;
                const double sc    = std::min(sc_i, end_j.stretch_limit);
                const double wc    = std::min(wc_i, end_j.energy_limit);
                if ((dmg_i && !to_i) || (dmg_j && !(end_j.flags & 2u)))
                  cut = true;
                else if (sc < inf || wc < inf || dmg_i || dmg_j)
                  {
                    const double stretch = (std::sqrt(y0 * y0 + y1 * y1 + y2 * y2) - r) / r;
                    cut                  = stretch > sc || ((dmg_i || dmg_j) && stretch > 0);
                    // Energy criterion on stretched bonds pulled apart (a tensile pair force along
                    // the bond, f . Y > 0; a bond in a compressive state stores shear energy that is
                    // not fracture energy). The bond's energy per lambda V_i V_j is what its break
                    // releases (the two copies' shares of their ends' energies and their
                    // stabilisation energies, see the cut below):
                    //   w = omega / 2 [eta . (A_i + A_j) xi + (g_i |Y - F_i xi|^2 + g_j |Y - F_j xi|^2) / delta],
                    // so that each broken bond dissipates lambda w_c V_i V_j, as a PMB bond does at
                    // s_c, and a crack G_c per unit area. The pair-force form 1/2 f . eta (f / V_j =
                    // b / (lambda V_j)) differs from w only by stabilisation cross terms of order
                    // strain x non-affinity; it screens the bonds below half of w_c.
                    if (!cut && wc < inf && stretch > 0 && b0 * y0 + b1 * y1 + b2 * y2 > 0)
                      {
                        const double e0 = U0[j] - ux, e1 = U1[j] - uy, e2 = U2[j] - uz;
                        const double lv = lam * V[j];
                        if (0.5 * (b0 * e0 + b1 * e1 + b2 * e2) > 0.5 * wc * lv)
                          {
                            const Vector3d xi(x0, x1, x2), Yb(y0, y1, y2), eta(e0, e1, e2);
                            double w = eta.dot((mat(Apk, i) + mat(Apk, j)) * xi);
                            if (gi != 0 || end_j.g != 0)
                              w += (gi * (Yb - mat(Fdef, i) * xi).squaredNorm() +
                                    end_j.g * (Yb - mat(Fdef, j) * xi).squaredNorm()) * inv_delta;
                            cut = 0.5 * (wv / lv) * w > wc;
                          }
                      }
                  }
              }
            if (cut)
              {
                state_of[b] = 0;
                broke       = true;
                // The broken copy's stabilisation energy 1/2 g (w / delta) |Y - F_i xi|^2 V_i leaves
                // with it (j's copy is booked by j), and its share of i's energy, 1/2 w eta . A_i xi.
                const Vector3d xi(x0, x1, x2), Yb(y0, y1, y2);
                if (gi != 0)
                  released += 0.5 * gi * inv_delta * wv * (Yb - mat(Fdef, i) * xi).squaredNorm();
                share_lost[i] += 0.5 * wv * (Yb - xi).dot(mat(Apk, i) * xi);
              }
          }
        f[0][i] += p.volume[i] * a0;
        f[1][i] += p.volume[i] * a1;
        f[2][i] += p.volume[i] * a2;
        e_hourglass += p.volume[i] * e_i;
        dissipated_family += p.volume[i] * released;
        if (broke)
          dirty[i] = 1;
      }
    strain_energy_hourglass = e_hourglass;
  }

  // LAMMPS `pair peri/pmb` (Parks et al., LAMMPS PERI documentation; Silling & Askari 2005):
  // rho a_i = sum_j c mu lambda(|xi|) s e V_j, s = (|Y| - |xi|) / |xi|, lambda the partial volume;
  // the bond breaks when s > min(s0_i, s0_j) with s0 of the previous step, and
  // s0_i = s00 - alpha min_j s_ij over the bonds intact at the start of the step.
  void
  PeridynamicSystem::pmb_forces()
  {
    const std::size_t n = p.size();
    const double *cx = current[0].data(), *cy = current[1].data(), *cz = current[2].data();
    const double *V = p.volume.data();
    const double  upper = cfg.delta + 0.5 * cfg.dx, inv_dx = 1.0 / cfg.dx;
    const bool    pv    = cfg.partial_volume;
    s0_new.resize(n);
    double energy = 0, lost = 0;
    for (std::size_t i = own_lo; i < own_hi; ++i)
      {
        const auto &m = models[model_index[i]];
        if (m.kind != ModelKind::pmb)
          {
            s0_new[i] = s0[i];
            continue;
          }
        const double c = m.pmb.micromodulus, s00 = m.pmb.s00 * strength[i], alpha = m.pmb.alpha;
        const double s0i = s0[i];
        double       fx = 0, fy = 0, fz = 0, e_i = 0, lost_i = 0;
        double       s0_max = -std::numeric_limits<double>::max();
        bool         any    = false;
        const double yx = cx[i], yy = cy[i], yz = cz[i];
        for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
          {
            if (!fam.bond_state[b])
              continue;
            const auto   j  = fam.neighbours[b];
            const double bx = cx[j] - yx, by = cy[j] - yy, bz = cz[j] - yz;
            const double r0 = bond_length[b];
            const double r  = std::sqrt(bx * bx + by * by + bz * bz);
            double       dr = r - r0;
            if (std::abs(dr) < std::numeric_limits<double>::epsilon())
              dr = 0;
            // Branch-free partial volume (min(1, ...) is the same rule as partial_volume()); one
            // division for both the stretch dr / r0 and the direction 1 / r.
            const double lambda  = pv ? std::min(1.0, (upper - r0) * inv_dx) : 1.0;
            const double inv     = r > 0 ? 1.0 / (r0 * r) : 0.0;
            const double stretch = r > 0 ? dr * r * inv : -1.0;
            const double ck      = c * V[j] * lambda;
            const double rk      = ck * stretch;
            const double g       = ck * dr * inv;
            fx += g * bx, fy += g * by, fz += g * bz;
            const double e_bond = 0.25 * rk * dr;
            e_i += e_bond;
            if (stretch > std::min(s0i, s0[j]))
              {
                fam.bond_state[b] = 0;
                lost_i += e_bond;
              }
            s0_max = std::max(s0_max, s00 - alpha * stretch);
            any    = true;
          }
        s0_new[i] = any ? s0_max : std::numeric_limits<double>::max();
        f[0][i] += V[i] * fx;
        f[1][i] += V[i] * fy;
        f[2][i] += V[i] * fz;
        energy += V[i] * e_i;
        lost += V[i] * lost_i;
      }
    dissipated_bonds += lost;
    // As LAMMPS, whose bond list appears only after the force call of step 0: no bond can break
    // in step 1 (s0 stays unbounded until the first step's stretches are known).
    if (initialised)
      s0.swap(s0_new);
    if (halo && has_pmb)
      halo->exchange(fields.group(HaloGroup::bonds));
    strain_energy_pmb = energy;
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

  double
  PeridynamicSystem::law_damage(const std::size_t i) const
  {
    const auto &m = models[model_index[i]];
    if (!m.law || state.empty())
      return 0;
    const double D = m.law->damage(state.data() + i * state_stride);
    return std::isfinite(D) ? D : 0.0;
  }

  void
  PeridynamicSystem::compute_accelerations(const double t)
  {
    const double dt = initialised ? t - last_time : 0.0;
    if (halo && !initialised)
      update_ghosts();
    for (auto &c : f)
      std::fill(c.begin(), c.end(), 0.0);
    correspondence_kinematics(dt);
    if (halo && has_correspondence)
      halo->exchange(fields.group(HaloGroup::kinematics));
    correspondence_forces();
    if (has_pmb || contact)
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
    pmb_forces();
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

  void
  PeridynamicSystem::update_ghosts()
  {
    if (halo)
      halo->exchange(fields.group(HaloGroup::motion));
  }

  void
  PeridynamicSystem::set_blending(std::vector<double> beta_, std::vector<std::uint8_t> tied_)
  {
    const std::size_t n = p.size();
    if (!beta.empty())
      throw std::logic_error("peridynamics: set_blending called twice (it scales the stabilisation)");
    if (beta_.size() != n || tied_.size() != n)
      throw std::invalid_argument("peridynamics: blending weights for " + std::to_string(beta_.size()) +
                                  " particles, expected " + std::to_string(n));
    for (std::size_t i = 0; i < n; ++i)
      {
        if (!(beta_[i] >= 0 && beta_[i] <= 1))
          throw std::invalid_argument("peridynamics: blending weight outside [0, 1]");
        if (beta_[i] < 1 && models[model_index[i]].kind != ModelKind::correspondence)
          throw std::invalid_argument("peridynamics: blending (beta < 1) needs a correspondence material");
        if (!tied_[i] && beta_[i] < 1)
          throw std::invalid_argument("peridynamics: a particle with beta < 1 must be tied to the elements");
        if (has_correspondence)
          stab_vector[i] *= beta_[i], stab_axial[i] *= beta_[i];
      }
    beta = std::move(beta_);
    tied = std::move(tied_);
    // Fields from now on (set-up data of the coupled model: the registry sizes, reorders and
    // packs them with the others).
    fields.add("beta", beta, 1, FieldRole::reference, 1.0);
    fields.add("tied", tied, 1, FieldRole::reference, 0.0);
  }

  void
  PeridynamicSystem::for_each_gradient_weight(
    const std::size_t i, const std::function<void(std::size_t, const Eigen::Vector3d &)> &fn) const
  {
    const auto &m = models[model_index[i]];
    if (m.kind != ModelKind::correspondence || fragment[i])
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
    (void)dt;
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
        if (models[model_index[i]].kind == ModelKind::correspondence && !fragment[i])
          e.strain += energy_weight(i) * psi[i] * p.volume[i] * state[i * state_stride + materials::slot::elastic_energy];
      }
    e.strain += strain_energy_stab + strain_energy_hourglass + strain_energy_pmb + contact_energy;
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
    if (models[model_index[i]].kind != ModelKind::correspondence || fragment[i])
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
        const auto &m = models[model_index[i]];
        // sum_j V_j lambda omega / |xi|, and the influence normalised to unit mean over the
        // family (weighted by |xi|^2 V_j, as K weighs the bonds), so that omega only shifts the
        // stiffness between bonds.
        double sum = 0, w_r2 = 0, r2 = 0;
        for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
          {
            const auto   j      = fam.neighbours[b];
            const double r      = (p.position(j) - p.position(i)).norm();
            const double lambda = cfg.partial_volume ? partial_volume(r, cfg.delta, cfg.dx) : 1.0;
            const double omega  = m.kind == ModelKind::correspondence ? influence_value(m.influence, r, cfg.delta) : 1.0;
            sum += p.volume[j] * lambda * omega / r;
            w_r2 += omega * lambda * p.volume[j] * r * r;
            r2 += lambda * p.volume[j] * r * r;
          }
        double C = bond_scale[i] * sum * (w_r2 > 0 ? r2 / w_r2 : 1.0);
        if (m.kind == ModelKind::correspondence && m.stabilisation != Stabilisation::none)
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
