#include <shard/base/format.h>
#include <shard/materials/johnson_cook.h>

#include <cmath>
#include <stdexcept>

namespace shard::materials
{
  std::vector<std::string>
  validate(const JohnsonCookParameters &p)
  {
    std::vector<std::string> errors;
    auto positive = [&](const double v, const char *key) {
      if (!(v > 0))
        errors.push_back(std::string("johnson-cook: '") + key + "' must be positive, got " + number_text(v));
    };
    positive(p.density, "density (RO)");
    positive(p.youngs_modulus, "youngs_modulus (E)");
    positive(p.A, "A");
    positive(p.reference_strain_rate, "reference_strain_rate (EPSO)");
    positive(p.specific_heat, "specific_heat (CP)");
    if (!(p.poisson_ratio > -1 && p.poisson_ratio < 0.5))
      errors.push_back("johnson-cook: 'poisson_ratio (PR)' must lie in (-1, 0.5), got " + number_text(p.poisson_ratio));
    if (!(p.B >= 0 && p.N >= 0 && p.C >= 0 && p.M >= 0))
      errors.push_back("johnson-cook: 'B', 'N', 'C' and 'M' must not be negative");
    if (!(p.taylor_quinney >= 0 && p.taylor_quinney <= 1))
      errors.push_back("johnson-cook: 'taylor_quinney' must lie in [0, 1]");
    for (const double v : {p.density, p.youngs_modulus, p.poisson_ratio, p.A, p.B, p.N, p.C, p.M,
                           p.melting_temperature, p.room_temperature, p.reference_strain_rate, p.specific_heat})
      if (!std::isfinite(v))
        {
          errors.push_back("johnson-cook: every parameter must be a finite number");
          break;
        }
    if (!(p.melting_temperature > p.room_temperature))
      errors.push_back("johnson-cook: 'melting_temperature (TM)' must exceed 'room_temperature (TR)'");
    return errors;
  }

  JohnsonCook::JohnsonCook(const JohnsonCookParameters &parameters)
    : p(parameters)
  {
    const auto errors = validate(p);
    if (!errors.empty())
      {
        std::string all;
        for (const auto &e : errors)
          all += (all.empty() ? "" : "; ") + e;
        throw std::invalid_argument(all);
      }
  }

  std::vector<std::string>
  JohnsonCook::state_names() const
  {
    return {"sxx", "syy", "szz", "sxy", "syz", "sxz", "elastic_energy", "dissipated_energy",
            "eq_plastic_strain", "temperature", "yield_strength"};
  }

  void
  JohnsonCook::initialise(double *state) const
  {
    Material::initialise(state);
    state[temperature_slot] = p.room_temperature;
    state[yield_slot]       = flow_stress(0.0, 0.0, p.room_temperature);
  }

  double
  JohnsonCook::flow_stress(const double eps_p, const double strain_rate, const double temperature) const
  {
    const double hardening = p.A + p.B * std::pow(std::max(eps_p, 0.0), p.N);
    const double rate      = strain_rate / p.reference_strain_rate;
    const double rate_term = rate > 1.0 ? 1.0 + p.C * std::log(rate) : 1.0;
    const double t_star    = (temperature - p.room_temperature) / (p.melting_temperature - p.room_temperature);
    const double thermal   = t_star <= 0 ? 1.0 : t_star >= 1 ? 0.0 : 1.0 - std::pow(t_star, p.M);
    return hardening * rate_term * thermal;
  }

  void
  JohnsonCook::update(const Increment &increment, const double *state_old, double *state_new) const
  {
    const double   G = p.shear_modulus(), K = p.bulk_modulus();
    const Matrix3 &de       = increment.strain_increment;
    const Matrix3  sigma_n  = stress_of(state_old);
    const double   pressure = -sigma_n.trace() / 3.0 - K * de.trace();
    const Matrix3  de_dev   = de - de.trace() / 3.0 * Matrix3::Identity();
    const Matrix3  s_n      = sigma_n - sigma_n.trace() / 3.0 * Matrix3::Identity();
    const Matrix3  s_trial  = s_n + 2.0 * G * de_dev;
    const double eps_rate = increment.dt > 0 ? std::sqrt(2.0 / 3.0 * (de_dev.array() * de_dev.array()).sum()) / increment.dt : 0.0;
    const double eps_p_n  = state_old[eq_plastic_strain_slot];
    const double temp_n   = state_old[temperature_slot];
    const double q_trial  = std::sqrt(1.5 * (s_trial.array() * s_trial.array()).sum());

    double d_eps_p = 0.0;
    double yield   = flow_stress(eps_p_n, eps_rate, temp_n);
    if (q_trial > yield)
      {
        // r(d) = q_trial - 3 G d - sigma_y(eps_p_n + d) is decreasing, r(0) > 0 and
        // r(q_trial / 3G) <= 0: Newton safeguarded by bisection on that bracket. Plain Newton
        // fails at eps_p = 0, where d sigma_y / d eps_p = B n eps_p^(n-1) is infinite for n < 1.
        double lo = 0.0, hi = q_trial / (3.0 * G);
        d_eps_p   = 0.5 * (lo + hi);
        for (int it = 0; it < 100; ++it)
          {
            const double e  = eps_p_n + d_eps_p;
            const double sy = flow_stress(e, eps_rate, temp_n);
            const double r  = q_trial - 3.0 * G * d_eps_p - sy;
            (r > 0 ? lo : hi) = d_eps_p;
            const double hardening_slope =
              e > 0 && p.B > 0 ? p.B * p.N * std::pow(e, p.N - 1.0) * sy / (p.A + p.B * std::pow(e, p.N)) : 0.0;
            double next = d_eps_p + r / (3.0 * G + hardening_slope);
            if (!(next > lo && next < hi))
              next = 0.5 * (lo + hi);
            const bool converged = std::abs(next - d_eps_p) <= 1e-15 * (eps_p_n + d_eps_p) || hi - lo <= 1e-16 * hi;
            d_eps_p              = next;
            if (converged)
              break;
          }
        yield = flow_stress(eps_p_n + d_eps_p, eps_rate, temp_n);
      }
    const Matrix3 s = q_trial > 0 && d_eps_p > 0 ? Matrix3(s_trial * (yield / q_trial)) : s_trial;
    const Matrix3 sigma = s - pressure * Matrix3::Identity();
    set_stress(sigma, state_new);

    const double plastic_work = yield * d_eps_p; // per unit volume
    state_new[eq_plastic_strain_slot] = eps_p_n + d_eps_p;
    state_new[temperature_slot] =
      temp_n + (p.adiabatic_heating ? p.taylor_quinney * plastic_work / (p.density * p.specific_heat) : 0.0);
    state_new[yield_slot]               = d_eps_p > 0 ? yield : flow_stress(eps_p_n, eps_rate, temp_n);
    state_new[slot::elastic_energy]     = pressure * pressure / (2.0 * K) + (s.array() * s.array()).sum() / (4.0 * G);
    state_new[slot::dissipated_energy]  = state_old[slot::dissipated_energy] + plastic_work;
  }

  double
  JohnsonCook::wave_speed(const double *) const
  {
    return std::sqrt((p.bulk_modulus() + 4.0 * p.shear_modulus() / 3.0) / p.density);
  }

  Rigid::Rigid(const double density)
    : rho(density)
  {
    if (!(rho > 0))
      throw std::invalid_argument("rigid: 'density (RO)' must be positive");
  }

  std::vector<std::string>
  Rigid::state_names() const
  {
    return {"sxx", "syy", "szz", "sxy", "syz", "sxz", "elastic_energy", "dissipated_energy"};
  }

  void
  Rigid::update(const Increment &, const double *state_old, double *state_new) const
  {
    for (unsigned int i = 0; i < n_state(); ++i)
      state_new[i] = state_old[i];
  }
} // namespace shard::materials
