// The non-ordinary state-based correspondence model (seed Eq. 3-6; docs/theory.md): the shape
// tensor K, the deformation gradient F and its rate from the bonds, the objective update of any
// registered material law, the force states A_i = P_i K_i^-1, Silling's or the hourglass
// stabilisation, the breaking criteria (stretch, Foster's energy, the law's damage) and the
// thinned families. Registered as "correspondence" (src/pd/force_model.cc).
//
// Its arrays (K^-1, F, A, the law state, psi, ...) are still members of PeridynamicSystem, which
// reads them for the stress, the energies, the blending and the coupled model's gradient weights;
// the passes below are the system's member functions, called by the model object (a friend).
#include <shard/pd/system.h>

#include "../row_matrix.h"
#include "models.h"

#include <Eigen/Dense>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace shard::pd
{
  namespace models
  {
    class Correspondence final : public ForceModel
    {
    public:
      const char *name() const override { return "correspondence"; }
      void        check(const MaterialModel &m) const override
      {
        if (!m.law)
          throw std::invalid_argument("peridynamics: material " + std::to_string(m.id) +
                                      " uses correspondence but has no constitutive law");
      }
      /// c = 18 M / (pi delta^4) in 3D (Silling & Askari 2005 with the P-wave modulus M = K + 4G/3
      /// standing for K, so that it bounds the stiffness of the law) and 12 M_2D / (pi t delta^3)
      /// in 2D (the planar form, per thickness t; M_2D = lambda + 2G of plane strain or plane
      /// stress): pd::correspondence_micromodulus.
      double micromodulus(const MaterialModel &m, const Settings &s) const override
      {
        return correspondence_micromodulus(m.law->reference_bulk_modulus(), m.law->reference_shear_modulus(), s);
      }
      bool     state_based() const override { return true; }
      bool     uses_law() const override { return true; }
      bool     supports_blending() const override { return true; }
      unsigned breaking_criteria() const override { return breaking::stretch | breaking::energy | breaking::damage; }
      bool     has_kinematics() const override { return true; }

      void declare_fields(ParticleFields &fields, PeridynamicSystem &sys) override
      {
        using R                = FieldRole;
        constexpr double inf   = std::numeric_limits<double>::infinity();
        sys.has_correspondence = true;
        // rebuild_shape also lowers psi and books dissipation: K^-1 is saved, never recomputed.
        fields.add("Kinv", sys.Kinv, 9, R::state);
        fields.add("F", sys.Fdef, 9, R::state);
        fields.add("A", sys.Apk, 9, R::state); // ghosts' A is read by the force pass
        fields.add("law_state", sys.state, sys.state_stride, R::state);
        fields.add("stab_vector", sys.stab_vector, 1, R::derived);
        fields.add("stab_axial", sys.stab_axial, 1, R::derived);
        fields.add("weighted_volume", sys.weighted_volume, 1, R::state);
        fields.add("psi", sys.psi, 1, R::state, 1.0);
        fields.add("share_sum", sys.share_sum, 1, R::state);
        fields.add("share_lost", sys.share_lost, 1, R::state);
        fields.add("damage_now", sys.damage_now, 1, R::state);
        fields.add("stretch_limit", sys.stretch_limit, 1, R::derived, inf);
        fields.add("damage_limit", sys.damage_limit, 1, R::derived, inf);
        fields.add("energy_limit", sys.energy_limit, 1, R::derived, inf);
        fields.add("tension_only", sys.tension_only, 1, R::derived);
        fields.add("Bpk", sys.Bpk, 9, R::scratch);
        for (const char *name : {"F", "A", "damage_now"})
          fields.carry(name, HaloGroup::kinematics);
      }

      void kinematics(const ForcePass &pass, const double dt) override
      {
        pass.system->correspondence_kinematics(dt, pass.selected);
      }
      void forces(const ForcePass &pass) override { pass.system->correspondence_forces(pass.selected); }
    };

    std::unique_ptr<ForceModel>
    make_correspondence()
    {
      return std::make_unique<Correspondence>();
    }
  } // namespace models

  using Eigen::Matrix3d;
  using Eigen::Vector3d;

  double
  PeridynamicSystem::law_damage(const std::size_t i) const
  {
    const auto &m = models[model_index[i]];
    if (!m.law || state.empty())
      return 0;
    const double D = m.law->damage(state.data() + i * state_stride);
    return std::isfinite(D) ? D : 0.0;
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

    struct PairForce
    {
      double b0, b1, b2;
    };
    /// The pointwise part of the force pass: the pair force density of one bond per lambda V_j,
    /// omega [(A_i + A_j) xi + (g_i (Y - F_i xi) + g_j (Y - F_j xi)) / delta] (seed Eq. 3-4 with
    /// Silling's stabilisation, Silling 2017), written with B = A - (g / delta) F of both ends as
    /// wv [(B_i + B_j) xi + gs Y], gs = (g_i + g_j) / delta, wv = omega lambda V_j.
    inline PairForce
    bond_force_state(const double *Bi, const double *Bj, const double gs, const double wv, const double x0,
                     const double x1, const double x2, const double y0, const double y1, const double y2)
    {
      return {wv * ((Bi[0] + Bj[0]) * x0 + (Bi[1] + Bj[1]) * x1 + (Bi[2] + Bj[2]) * x2 + gs * y0),
              wv * ((Bi[3] + Bj[3]) * x0 + (Bi[4] + Bj[4]) * x1 + (Bi[5] + Bj[5]) * x2 + gs * y1),
              wv * ((Bi[6] + Bj[6]) * x0 + (Bi[7] + Bj[7]) * x1 + (Bi[8] + Bj[8]) * x2 + gs * y2)};
    }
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
    if (!force_of(i).uses_law || fragment[i])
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
  PeridynamicSystem::correspondence_kinematics(const double dt, const std::uint8_t *const selected)
  {
    std::vector<double> scratch(state_stride);
    const bool          plane_stress = cfg.dimension == 2 && cfg.plane_stress;
    double              e_stab = 0;
    for (std::size_t i = own_lo; i < own_hi; ++i)
      {
        if (!selected[model_index[i]])
          continue;
        const auto &m = models[model_index[i]];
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
        if (!(dt > 0) && plane_stress)
          F(2, 2) = fzz_old; // no step: the thickness stretch stays (a force evaluation between steps)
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
  PeridynamicSystem::correspondence_forces(const std::uint8_t *const selected)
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
        if (!selected[model_index[i]])
          continue;
        const auto &m = models[model_index[i]];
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
            const double   gs = (gi + end_j.g) * inv_delta;
            const auto [b0, b1, b2] = bond_force_state(Bi, B + 9 * j, gs, wv, x0, x1, x2, y0, y1, y2);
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
} // namespace shard::pd
