// Johnson-Holmquist II (Johnson & Holmquist 1994, AIP Conf. Proc. 309, 981), standard form as in
// ../shared/docs/physics.md section 2 and the LS-DYNA *MAT_110 theory manual. Sources are named
// at each formula. Choices the paper leaves open are marked "choice:".
#include <shard/materials/jh2.h>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace shard::materials
{
  namespace
  {
    Matrix3
    deviator(const Matrix3 &a)
    {
      return a - a.trace() / 3.0 * Matrix3::Identity();
    }

    double
    ddot(const Matrix3 &a, const Matrix3 &b)
    {
      return (a.array() * b.array()).sum();
    }

    std::string
    number(double v)
    {
      std::ostringstream s;
      s.precision(6);
      s << v;
      return s.str();
    }
  } // namespace

  // ---------------------------------------------------------------------------------------
  // Parameter checks

  std::vector<std::string>
  validate(const Jh2Parameters &p)
  {
    std::vector<std::string> e;
    auto need = [&e](bool ok, const char *key, const char *dyna, double v, const char *what) {
      if (!(ok))
        e.push_back(std::string(key) + " [" + dyna + "] = " + number(v) + " " + what);
    };
    need(p.density > 0, "density", "RO", p.density, "must be positive");
    need(p.shear_modulus > 0, "shear_modulus", "G", p.shear_modulus, "must be positive");
    need(p.K1 > 0, "K1", "K1", p.K1, "must be positive");
    need(p.A >= 0, "A", "A", p.A, "must not be negative");
    need(p.B >= 0, "B", "B", p.B, "must not be negative");
    need(p.C >= 0, "C", "C", p.C, "must not be negative");
    need(p.N >= 0, "N", "N", p.N, "must not be negative");
    need(p.M >= 0, "M", "M", p.M, "must not be negative");
    need(p.reference_strain_rate > 0, "reference_strain_rate", "EPSI", p.reference_strain_rate, "must be positive");
    need(p.tensile_strength >= 0, "tensile_strength", "T", p.tensile_strength, "must not be negative");
    need(p.max_fractured_strength >= 0, "max_fractured_strength", "SFMAX", p.max_fractured_strength,
         "must not be negative");
    need(p.pressure_hel > 0, "pressure_hel", "PHEL", p.pressure_hel, "must be positive");
    if (!(p.hel > p.pressure_hel))
      e.push_back("hel [HEL] = " + number(p.hel) + " must exceed pressure_hel [PHEL] = " + number(p.pressure_hel));
    need(p.bulking_fraction >= 0 && p.bulking_fraction <= 1, "bulking_fraction", "BETA", p.bulking_fraction,
         "must lie in [0, 1]");
    need(p.D1 >= 0, "D1", "D1", p.D1, "must not be negative");
    need(p.D2 >= 0, "D2", "D2", p.D2, "must not be negative");
    need(p.failure_strain_floor >= 0, "failure_strain_floor", "EFMIN", p.failure_strain_floor,
         "must not be negative");
    // Every value finite (NaN fails the comparisons above too, but not for K2 and K3). SFMAX
    // may be "unbounded" (the 1e20 of the 1994 sets), which is finite.
    const std::vector<std::pair<const char *, double>> all{
      {"density [RO]", p.density},  {"shear_modulus [G]", p.shear_modulus}, {"A [A]", p.A},
      {"B [B]", p.B},               {"C [C]", p.C},                         {"M [M]", p.M},
      {"N [N]", p.N},               {"reference_strain_rate [EPSI]", p.reference_strain_rate},
      {"tensile_strength [T]", p.tensile_strength}, {"max_fractured_strength [SFMAX]", p.max_fractured_strength},
      {"hel [HEL]", p.hel},         {"pressure_hel [PHEL]", p.pressure_hel}, {"bulking_fraction [BETA]", p.bulking_fraction},
      {"D1 [D1]", p.D1},            {"D2 [D2]", p.D2},                       {"K1 [K1]", p.K1},
      {"K2 [K2]", p.K2},            {"K3 [K3]", p.K3},                       {"failure_strain_floor [EFMIN]", p.failure_strain_floor}};
    for (const auto &[key, value] : all)
      if (!std::isfinite(value))
        e.push_back(std::string(key) + " = " + number(value) + " must be a finite number");
    return e;
  }

  ConsistencyReport
  check_consistency(const Jh2Parameters &p, double tolerance)
  {
    ConsistencyReport r;
    // mu_HEL from P_HEL = K1 mu + K2 mu^2 + K3 mu^3 (physics.md sec. 2), Newton from PHEL / K1.
    double mu = p.pressure_hel / p.K1;
    for (int it = 0; it < 100; ++it)
      {
        const double f  = p.K1 * mu + p.K2 * mu * mu + p.K3 * mu * mu * mu - p.pressure_hel;
        const double df = p.K1 + 2.0 * p.K2 * mu + 3.0 * p.K3 * mu * mu;
        if (!(df > 0))
          break;
        const double step = f / df;
        mu -= step;
        if (std::abs(step) <= 1e-15 * std::abs(mu))
          break;
      }
    r.mu_hel = mu;
    // sigma_HEL = 1.5 (HEL - P_HEL) (JH 1994) against the uniaxial-strain elastic deviator: with
    // axial compressive strain eps = mu / (1 + mu) (J = 1 - eps), von Mises = 2 G eps
    // (HEL = P_HEL + (4/3) G mu_HEL / (1 + mu_HEL), physics.md sec. 2).
    r.sigma_hel_from_hel_phel   = p.sigma_hel();
    r.sigma_hel_uniaxial_strain = 2.0 * p.shear_modulus * mu / (1.0 + mu);
    r.relative_mismatch =
      std::abs(r.sigma_hel_from_hel_phel - r.sigma_hel_uniaxial_strain) / std::abs(r.sigma_hel_uniaxial_strain);
    r.consistent = r.relative_mismatch <= tolerance;
    r.message    = "jh2: sigma_HEL = 1.5 (HEL - PHEL) = " + number(r.sigma_hel_from_hel_phel) +
                " Pa, uniaxial-strain value 2 G mu_HEL / (1 + mu_HEL) = " + number(r.sigma_hel_uniaxial_strain) +
                " Pa (mu_HEL = " + number(mu) + " from PHEL and K1, K2, K3): mismatch " +
                number(100.0 * r.relative_mismatch) + " %" +
                (r.consistent ? "" : " exceeds " + number(100.0 * tolerance) + " %");
    return r;
  }

  // ---------------------------------------------------------------------------------------
  // Closed forms

  Jh2::Jh2(const Jh2Parameters &parameters)
    : p(parameters)
  {
    const auto errors = validate(p);
    if (!errors.empty())
      {
        std::string m = "jh2: invalid parameters:";
        for (const auto &e : errors)
          m += "\n  " + e;
        throw std::invalid_argument(m);
      }
    sigma_hel_ = p.sigma_hel();
  }

  std::vector<std::string>
  Jh2::state_names() const
  {
    return {"sxx",          "syy",          "szz",           "sxy",          "syz",
            "sxz",          "elastic_energy", "dissipated_energy", "eq_plastic_strain", "damage",
            "bulking_pressure", "mu",       "yield_strength", "plastic_work", "bulking_energy",
            "cutoff_energy", "strain_rate"};
  }

  void
  Jh2::initialise(double *state) const
  {
    for (unsigned int i = 0; i < n_state(); ++i)
      state[i] = 0.0;
    state[jh2_slot::yield_strength] = strength(0.0, 0.0, 1.0);
  }

  double
  Jh2::rate_factor(double eps_dot) const
  {
    // 1 + C ln eps_dot*, eps_dot* = eps_dot / EPSI, applied only for eps_dot* > 1 (physics.md sec. 2;
    // LS-DYNA *MAT_110 likewise keeps the factor at 1 below the reference rate).
    const double r = eps_dot / p.reference_strain_rate;
    return r > 1.0 ? 1.0 + p.C * std::log(r) : 1.0;
  }

  double
  Jh2::intact_strength(double P, double R) const
  {
    // sigma_i* = A (P* + T*)^N (1 + C ln eps_dot*), 0 for P* + T* <= 0 (JH 1994 eq. 2).
    const double x = (P + p.tensile_strength) / p.pressure_hel;
    return x > 0 ? p.A * std::pow(x, p.N) * R : 0.0;
  }

  double
  Jh2::fractured_strength(double P, double R) const
  {
    // sigma_f* = B (P*)^M (1 + C ln eps_dot*) <= SFMAX, 0 for P* <= 0 (JH 1994 eq. 3).
    const double x = P / p.pressure_hel;
    return x > 0 ? std::min(p.B * std::pow(x, p.M) * R, p.max_fractured_strength) : 0.0;
  }

  double
  Jh2::strength(double P, double D, double R) const
  {
    // sigma* = sigma_i* - D (sigma_i* - sigma_f*), sigma = sigma* sigma_HEL (JH 1994 eq. 1).
    const double si = intact_strength(P, R);
    const double sf = fractured_strength(P, R);
    return sigma_hel_ * (si - D * (si - sf));
  }

  double
  Jh2::failure_strain(double P) const
  {
    // eps_p^f = D1 (P* + T*)^D2 (JH 1994 eq. 5), floored by EFMIN (LS-DYNA FS/EFMIN-style guard).
    const double x  = (P + p.tensile_strength) / p.pressure_hel;
    const double ef = x > 0 ? p.D1 * std::pow(x, p.D2) : 0.0;
    return std::max(ef, p.failure_strain_floor);
  }

  double
  Jh2::eos_pressure(double mu) const
  {
    // Compression P = K1 mu + K2 mu^2 + K3 mu^3, tension P = K1 mu (JH 1994 eqs. 6, 7).
    return mu >= 0 ? mu * (p.K1 + mu * (p.K2 + mu * p.K3)) : p.K1 * mu;
  }

  double
  Jh2::volumetric_energy(double mu, double dP, double D) const
  {
    // W(mu) = -int_1^J P dJ' = int_0^mu P(m) / (1 + m)^2 dm (J = 1 / (1 + mu)), per unit
    // reference volume, so that dW = -P dJ = J (-P) tr(D dt) exactly. Closed forms with x = 1 + m:
    //   int m   / x^2 = ln x + 1/x - 1,  int m^2 / x^2 = mu - 2 ln x + mu/x,
    //   int m^3 / x^2 = mu^2/2 - 2 mu + 3 ln x - mu/x,   int dP / x^2 = dP mu / x.
    // Plus the constant dP^2 / (2 K1) (no effect on dW/dJ), so that at small strain
    // W = (K1 mu + dP)^2 / (2 K1) = P^2 / (2 K1) + ...: the energy the bulking formula adds.
    auto unclipped = [this, dP](double m) {
      const double l   = std::log1p(m);
      const double mx  = m / (1.0 + m);
      const double g1  = l - mx;
      double       phi = p.K1 * g1;
      if (m > 0)
        phi += p.K2 * (m - 2.0 * l + mx) + p.K3 * (0.5 * m * m - 2.0 * m + 3.0 * l - mx);
      return phi + dP * mx + dP * dP / (2.0 * p.K1);
    };
    // Tension cut-off P >= -T (1 - D) (JH 1994): below mu_c = (P_min - dP) / K1 the pressure is
    // constant, W grows by P_min d(m / (1 + m)).
    const double p_min = -p.tensile_strength * (1.0 - D);
    const double mu_c  = (p_min - dP) / p.K1;
    if (mu < mu_c && mu_c <= 0)
      return unclipped(mu_c) + p_min * (mu / (1.0 + mu) - mu_c / (1.0 + mu_c));
    return unclipped(mu);
  }

  // ---------------------------------------------------------------------------------------
  // The point update

  void
  Jh2::update(const Increment &inc, const double *old, double *out) const
  {
    const double G = p.shear_modulus;

    // Old internal variables (read everything before writing: out may alias old).
    const Matrix3 sigma_old = stress_of(old);
    const Matrix3 s_old     = deviator(sigma_old);
    const double  eps_p_old = old[jh2_slot::eq_plastic_strain];
    const double  D_old     = old[jh2_slot::damage];
    const double  dP_old    = old[jh2_slot::bulking_pressure];
    const double  sy_old    = old[jh2_slot::yield_strength];
    const double  diss_old  = old[slot::dissipated_energy];
    const double  wp_old    = old[jh2_slot::plastic_work];
    const double  wb_old    = old[jh2_slot::bulking_energy];
    const double  wc_old    = old[jh2_slot::cutoff_energy];

    // Volumetric strain mu = rho / rho_0 - 1 = 1 / J - 1 (physics.md sec. 2).
    if (!(inc.J > 0 && std::isfinite(inc.J)))
      throw std::domain_error("jh2: the volume ratio J = rho_0 / rho must be positive and finite, got " + number(inc.J));
    const double mu = 1.0 / inc.J - 1.0;

    // Trial pressure with the old bulking pressure and the old cut-off: the pressure of the yield
    // check (the end-of-step pressure, with this step's bulking, follows the return below).
    // choice: dP is added in tension as well (P = K1 mu + dP), JH 1994 Fig. 2 and LS-DYNA *MAT_110.
    const double p_min_old = -p.tensile_strength * (1.0 - D_old);
    const double P_trial   = std::max(eos_pressure(mu) + dP_old, p_min_old);

    // Equivalent strain rate from the deviatoric increment: eps_dot = sqrt(2/3 de':de') / dt
    // (choice: the von Mises equivalent of the deviatoric rate; for uniaxial strain 2/3 of the
    // axial rate). dt = 0 means rate factor 1.
    const Matrix3 de_dev  = deviator(inc.strain_increment);
    const double  eps_dot = inc.dt > 0 ? std::sqrt(2.0 / 3.0 * ddot(de_dev, de_dev)) / inc.dt : 0.0;
    const double  R       = rate_factor(eps_dot);

    // Elastic trial deviator s_trial = s_n + 2 G dev(d eps) (hypoelastic, unrotated frame).
    const Matrix3 s_trial  = s_old + 2.0 * G * de_dev;
    const double  vm_trial = std::sqrt(1.5 * ddot(s_trial, s_trial));

    // Radial return d eps_p = (vm_trial - sigma_y) / (3 G) (Wilkins 1964; Simo & Hughes 1998
    // Box 3.1 without hardening) with damage dD = d eps_p / eps_p^f(P), D <= 1 (JH 1994 eqs. 4-5)
    // and bulking (JH 1994 eqs. 8-9, below). sigma_i*, sigma_f* (JH 1994 eqs. 2-3) and eps_p^f
    // at the trial pressure are evaluated once per step: they give the yield check, the damage
    // rate and the strength energy that bulking converts.
    const double si    = intact_strength(P_trial, R);
    const double sf    = fractured_strength(P_trial, R);
    auto         sy_of = [&](double d) { return sigma_hel_ * (si - d * (si - sf)); };
    const double sy_n  = sy_of(D_old);
    const double eos   = eos_pressure(mu);
    const double lin   = p.K1 * mu + dP_old; // K1 mu + dP_n of the bulking formula

    // Bulking (JH 1994 eqs. 8-9; physics.md sec. 2): dU = U_D(n) - U_D(n+1), U_D = sigma_y^2 / (6 G),
    // and dP_{n+1} = -K1 mu + sqrt((K1 mu + dP_n)^2 + 2 beta K1 dU), for end-of-step damage d.
    // choice: dU is the loss of strength energy caused by the damage of this step, both
    // strengths taken at the step's trial pressure and rate: sigma_y(P_trial, D_n) against
    // sigma_y(P_trial, D_{n+1}), so only new damage bulks (a strength that falls with the
    // pressure, e.g. on unloading a damaged point, is not bulking: counting it would ratchet dP
    // up over load cycles and create energy), and dP_{n+1} is explicit in D_{n+1}. Not applied
    // while K1 mu + dP_n < 0 (the square root would flip a tensile pressure into a compressive
    // one). ddP_dD returns d dP_{n+1} / d D_{n+1} = beta K1 (d dU / dD) / sqrt(...), with
    // d dU / dD = sigma_y(P_trial, d) sigma_HEL (sigma_i* - sigma_f*) / (3 G).
    auto bulking = [&](double d, double &ddP_dD) {
      ddP_dD = 0.0;
      if (!(d > D_old && p.bulking_fraction > 0 && lin >= 0))
        return dP_old;
      const double sy_before = std::max(sy_n, 0.0);
      const double sy_after  = sy_of(d);
      const double dU        = (sy_before * sy_before - sy_after * sy_after) / (6.0 * G);
      if (!(dU > 0))
        return dP_old;
      const double root = std::sqrt(lin * lin + 2.0 * p.bulking_fraction * p.K1 * dU);
      ddP_dD            = p.bulking_fraction * p.K1 * sy_after * sigma_hel_ * (si - sf) / (3.0 * G * root);
      return -p.K1 * mu + root;
    };

    double  deps_p = 0.0;
    double  D      = D_old;
    double  dP     = dP_old;
    double  P      = P_trial;
    double  sy_new = sy_n; // the state's yield_strength
    Matrix3 s_new  = s_trial;
    // choice: an overshoot below 1e-12 sigma_HEL is round-off (a hydrostatic increment leaves a
    // ~1e-16 deviator), not flow: at P = -T the strength is 0 and noise would fail the point.
    if (vm_trial - sy_n > 1e-12 * sigma_hel_)
      {
        const double ef = failure_strain(P_trial);
        if (!p.implicit_damage)
          {
            // Explicit in damage and bulking (as LS-DYNA *MAT_110 and EPIC): sigma_y(P_trial, D_n),
            // then dD = d eps_p / eps_p^f and the bulking of that dD, applied from the next step on.
            deps_p = (vm_trial - std::max(sy_n, 0.0)) / (3.0 * G);
            D      = ef > 0 ? std::min(1.0, D_old + deps_p / ef) : 1.0;
            double unused;
            dP     = D > D_old ? bulking(D, unused) : dP_old;
            P      = std::max(eos + dP, -p.tensile_strength * (1.0 - D));
            sy_new = sy_of(D);
          }
        else
          {
            // choice (implicit_damage, default): backward Euler in D and in the bulking pressure.
            // The strength of the return is that of the step's own end state,
            //   sigma_y(P_{n+1}, D_{n+1}),  D_{n+1} = D_n + x / eps_p^f,
            //   P_{n+1} = max(K1 mu + K2 mu^2 + K3 mu^3 + dP_{n+1}(D_{n+1}), -T (1 - D_{n+1})),
            // so the end state lies on its own yield surface (vm_{n+1} = sigma_y(P_{n+1}, D_{n+1})).
            // With dP lagged by a step (dP_n in the strength, as in the explicit scheme) the
            // bulking of a flowing step raises the next step's strength by more than the elastic
            // increment, and monotonic loading alternated flowing and elastic steps (issue 12:
            // float glass, the 1994 set), amplifying round-off by ~2.5 per flowing step.
            // Neither JH 1994 nor the seed paper (Lai et al.) fixes how bulking is discretised in
            // time; physics.md sec. 2 gives dP_{n+1} from dP_n and dU, which is used here at the
            // end of the same step.
            // The plastic increment x solves the scalar equation (JH 1994 eqs. 1, 4-9 at n+1)
            //   r(x) = vm_trial - 3 G x - sigma_y(P_{n+1}(x), D_{n+1}(x)) = 0,
            // dr/dx = -3 G - (d sigma_y / d D) / eps_p^f, with d sigma_y / d D =
            //   sigma_HEL [((1 - D) d sigma_i*/dP + D d sigma_f*/dP) dP_{n+1}/dD - (sigma_i* - sigma_f*)].
            // Bulking only adds hardening (dP_{n+1}/dD >= 0); without it (beta = 0, compression)
            // r is linear and the root is the closed form (vm_trial - sigma_y(D_n)) /
            // (3 G - sigma_HEL (sigma_i* - sigma_f*) / eps_p^f) of the damage-only backward Euler.
            // If r >= 0 still at the plastic strain that takes D to 1 (a snap-back: the strength
            // falls faster than the elastic unloading, e.g. boron carbide with D1 = 0.001; or
            // D would pass 1), the step fails the point: D = 1, return onto sigma_y(P_{n+1}, 1).
            struct EndState
            {
              double D, dP, P, sy, dsy_dD;
            };
            // d sigma_y / d D at damage d and pressure P (strengths si1, sf1 there), with
            // d sigma_i*/dP = N sigma_i* / (P + T) and d sigma_f*/dP = M sigma_f* / P below SFMAX.
            auto dsy_dD_at = [&](double P1, double si1, double sf1, double d, double dP1_dD) {
              const double dsi = P1 + p.tensile_strength > 0 ? p.N * si1 / (P1 + p.tensile_strength) : 0.0;
              const double dsf = P1 > 0 && sf1 < p.max_fractured_strength ? p.M * sf1 / P1 : 0.0;
              return sigma_hel_ * (((1.0 - d) * dsi + d * dsf) * dP1_dD - (si1 - sf1));
            };
            auto end_state = [&](double d) {
              EndState e;
              e.D = d;
              double ddP_dD;
              e.dP                = bulking(d, ddP_dD);
              const double p_eos  = eos + e.dP;
              const double p_cut  = -p.tensile_strength * (1.0 - d);
              const double dPe_dD = p_eos >= p_cut ? ddP_dD : p.tensile_strength; // d P_{n+1} / d D
              e.P                 = std::max(p_eos, p_cut);
              const double si1    = intact_strength(e.P, R);
              const double sf1    = fractured_strength(e.P, R);
              e.sy                = sigma_hel_ * (si1 - d * (si1 - sf1));
              e.dsy_dD            = dsy_dD_at(e.P, si1, sf1, d, dPe_dD);
              return e;
            };
            const double x_fail = ef > 0 ? (1.0 - D_old) * ef : 0.0; // the plastic strain to D = 1
            EndState     e{};
            double       x    = 0.0;
            bool         fail = !(x_fail > 0);
            if (!fail)
              {
                // Newton from x = 0 (where the end state is the trial state and r(0) = vm_trial -
                // sigma_y(P_trial, D_n) > 0, the yield check), safeguarded by bisection once a root
                // is bracketed (Press et al., Numerical Recipes, rtsafe). The slope at x = 0+
                // includes the bulking slope dP/dD = beta K1 sigma_y (d dU/dD) / (K1 mu + dP_n).
                // The failure test r(x_fail) >= 0 is made only when an iterate reaches x_fail
                // (or would bisect an unbracketed interval).
                const bool   cut0  = eos + dP_old < p_min_old;
                const double bulk0 = p.bulking_fraction > 0 && lin > 0 && sy_n > 0 && si > sf
                                       ? p.bulking_fraction * p.K1 * sy_n * sigma_hel_ * (si - sf) / (3.0 * G * lin)
                                       : 0.0;
                double r  = vm_trial - sy_n;
                const double dP0_dD = cut0 ? p.tensile_strength : bulk0; // d P_{n+1} / d D at x = 0+
                double dr = -3.0 * G - (sy_n > 0 ? dsy_dD_at(P_trial, si, sf, D_old, dP0_dD) / ef : 0.0);
                double lo = 0.0, hi = x_fail;
                bool   bracketed = false; // an evaluated r(x) < 0: a root below x
                for (int it = 0; it < 100; ++it)
                  {
                    double xn = dr < 0 ? x - r / dr : x_fail;
                    if (!bracketed && (xn >= x_fail || !(xn > lo)))
                      {
                        e = end_state(1.0);
                        if (vm_trial - 3.0 * G * x_fail - std::max(e.sy, 0.0) >= 0)
                          {
                            fail = true;
                            break;
                          }
                        bracketed = true; // r(x_fail) < 0
                      }
                    if (!(xn > lo && xn < hi))
                      xn = 0.5 * (lo + hi);
                    const bool converged = std::abs(xn - x) <= 1e-14 * xn;
                    x                    = xn;
                    e                    = end_state(D_old + x / ef);
                    r                    = vm_trial - 3.0 * G * x - std::max(e.sy, 0.0);
                    dr                   = -3.0 * G - (e.sy > 0 ? e.dsy_dD / ef : 0.0);
                    if (r > 0)
                      lo = x;
                    else
                      hi = x, bracketed = true;
                    // choice: converged when the residual is 1e-14 of vm_trial (some 50 ulp, above
                    // the round-off of r, so Newton does not stall into bisection) or the step or
                    // the bracket is at round-off.
                    if (converged || std::abs(r) <= 1e-14 * vm_trial || !(hi - lo > 1e-15 * hi))
                      break;
                  }
              }
            if (fail)
              {
                // D = 1 within the step: the return onto sigma_y(P_{n+1}, 1), r linear in x beyond
                // x_fail (the end state no longer depends on x).
                e = end_state(1.0);
                x = std::max((vm_trial - std::max(e.sy, 0.0)) / (3.0 * G), x_fail);
              }
            deps_p = x;
            D      = e.D;
            dP     = e.dP;
            P      = e.P;
            sy_new = e.sy;
          }
        const double sy = std::max(vm_trial - 3.0 * G * deps_p, 0.0);
        s_new           = (vm_trial > 0 ? sy / vm_trial : 0.0) * s_trial;
      }
    (void)sy_old;

    // Cauchy stress sigma = s - P I (tension positive).
    set_stress(s_new - P * Matrix3::Identity(), out);

    // Energies per unit reference volume (J ~ 1 for the deviator: the hypoelastic deviator is a
    // small-elastic-strain model).
    // - elastic: volumetric_energy(mu, dP, D) + s:s / (4 G);
    // - plastic work: (s_n + s_{n+1}) / 2 : d eps_p, d eps_p = (s_trial - s_{n+1}) / (2 G): with
    //   this midpoint form the deviatoric work (s_n + s_{n+1}) / 2 : de' splits exactly into the
    //   change of s:s/(4G) and the plastic work;
    // - bulking energy: W(mu, dP_{n+1}, D_n) - W(mu, dP_n, D_n) (about beta dU), moved from the
    //   dissipated energy into the stored one;
    // - cut-off energy: W(mu, dP_{n+1}, D_n) - W(mu, dP_{n+1}, D_{n+1}), stored tension energy
    //   released when damage raises the cut-off -T (1 - D) (counted as dissipated).
    // dissipated = plastic work - bulking energy + cut-off energy.
    const Matrix3 de_p   = (s_trial - s_new) / (2.0 * G);
    const double  dWp    = 0.5 * ddot(s_old + s_new, de_p);
    const double  w_old  = volumetric_energy(mu, dP_old, D_old);
    const double  w_bulk = dP != dP_old ? volumetric_energy(mu, dP, D_old) : w_old;
    const double  w_new  = D != D_old ? volumetric_energy(mu, dP, D) : w_bulk;
    const double  dWb    = w_bulk - w_old;
    const double  dWc    = w_bulk - w_new;

    out[slot::elastic_energy]          = w_new + ddot(s_new, s_new) / (4.0 * G);
    out[slot::dissipated_energy]       = diss_old + dWp - dWb + dWc;
    out[jh2_slot::eq_plastic_strain]   = eps_p_old + deps_p;
    out[jh2_slot::damage]              = D;
    out[jh2_slot::bulking_pressure]    = dP;
    out[jh2_slot::mu]                  = mu;
    out[jh2_slot::yield_strength]      = sy_new;
    out[jh2_slot::plastic_work]        = wp_old + dWp;
    out[jh2_slot::bulking_energy]      = wb_old + dWb;
    out[jh2_slot::cutoff_energy]       = wc_old + dWc;
    out[jh2_slot::strain_rate]         = eps_dot;
  }

  double
  Jh2::wave_speed(const double *state) const
  {
    // c = sqrt((dP/dmu + 4 G / 3) / rho_0) (physics.md sec. 1), dP/dmu = K1 + 2 K2 mu + 3 K3 mu^2
    // in compression, K1 in tension. choice: the larger of the tangent and K1, so an EOS that
    // softens in compression (float glass, K2 < 0) never lengthens the stable step (conservative).
    const double mu      = state[jh2_slot::mu];
    const double tangent = mu > 0 ? p.K1 + mu * (2.0 * p.K2 + 3.0 * p.K3 * mu) : p.K1;
    return std::sqrt((std::max(tangent, p.K1) + 4.0 * p.shear_modulus / 3.0) / p.density);
  }

  double
  Jh2::pressure(const double *state) const
  {
    return -(state[0] + state[1] + state[2]) / 3.0;
  }

  double
  Jh2::equivalent_plastic_strain(const double *state) const
  {
    return state[jh2_slot::eq_plastic_strain];
  }

  double
  Jh2::damage(const double *state) const
  {
    return state[jh2_slot::damage];
  }

  double
  Jh2::yield_strength(const double *state) const
  {
    return state[jh2_slot::yield_strength];
  }

  double
  Jh2::bulking_pressure(const double *state) const
  {
    return state[jh2_slot::bulking_pressure];
  }
} // namespace shard::materials
