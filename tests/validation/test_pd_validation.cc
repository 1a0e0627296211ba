// Validation of the peridynamic core (issue 4) against theory and invariants, whole runs through
// the velocity-Verlet integrator (docs/validation.md of the brief):
//  - V2: a raised-cosine velocity pulse in a correspondence bar, travel time between two probes
//    against the bar speed sqrt(E / rho) (nu = 0: uniaxial stress and uniaxial strain speeds
//    coincide) and the transmitted particle velocity against the imposed one;
//  - V6: a free elastic sphere hits a free elastic box (particle-particle contact): total linear
//    momentum conserved to 1e-10 relative at every step;
//  - bond breaking by critical stretch: two tensile waves that are each below s_c break the bar
//    where they meet (the middle), and only there, and the halves separate;
//  - damage-driven breaking follows the JH-2 damage: after every force evaluation no intact
//    bond has an end at or above the threshold;
//  - zero-energy (checkerboard) mode: bounded and energy-conserving with the controls on,
//    force-free without.
// Each case prints the measured figures. Units SI.
#include <shard/materials/linear_elastic.h>
#include <shard/materials/material_library.h>
#include <shard/pd/system.h>
#include <shard/time/velocity_verlet.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

using namespace shard;
using namespace shard::pd;
using Eigen::Vector3d;

namespace
{
  constexpr double dx    = 1e-3;
  constexpr double delta = 3.015 * dx;

  std::shared_ptr<const materials::Material>
  elastic(const double rho, const double E, const double nu)
  {
    materials::ElasticParameters e;
    e.density       = rho;
    e.bulk_modulus  = E / (3 * (1 - 2 * nu));
    e.shear_modulus = E / (2 * (1 + nu));
    return std::make_shared<materials::LinearElastic>(e);
  }

  Settings
  settings(const bool contact)
  {
    Settings s;
    s.dx              = dx;
    s.delta           = delta;
    s.contact.enabled = contact;
    return s;
  }

  /// A box region (for conditions) covering lower..upper.
  Shape
  box(const Vector3d &lower, const Vector3d &upper)
  {
    Shape r;
    r.kind  = Shape::Kind::box;
    r.lower = lower;
    r.upper = upper;
    return r;
  }

  /// Particles whose reference x lies in [lo, hi].
  std::vector<std::size_t>
  slab(const PeridynamicSystem &pd, const double lo, const double hi)
  {
    std::vector<std::size_t> out;
    for (std::size_t i = 0; i < pd.size(); ++i)
      if (pd.particles().x[i] >= lo && pd.particles().x[i] <= hi)
        out.push_back(i);
    return out;
  }

  double
  mean_of(const std::vector<double> &field, const std::vector<std::size_t> &set)
  {
    double s = 0;
    for (const auto i : set)
      s += field[i];
    return s / static_cast<double>(set.size());
  }

  /// Peak of a sampled series by a parabola through the largest sample and its neighbours.
  void
  parabolic_peak(const std::vector<double> &t, const std::vector<double> &y, double &t_peak, double &y_peak)
  {
    const auto k = static_cast<std::size_t>(std::max_element(y.begin(), y.end()) - y.begin());
    ASSERT_GT(k, 0u);
    ASSERT_LT(k + 1, y.size());
    const double h  = t[k + 1] - t[k]; // uniform steps
    const double ym = y[k - 1], y0 = y[k], yp = y[k + 1];
    const double den = ym - 2 * y0 + yp;
    const double s   = den != 0 ? 0.5 * (ym - yp) / den : 0.0;
    t_peak           = t[k] + s * h;
    y_peak           = y0 - 0.25 * (ym - yp) * s;
  }

  /// First time the series crosses `level` upwards (linear interpolation), -1 if never.
  double
  first_crossing(const std::vector<double> &t, const std::vector<double> &y, const double level)
  {
    for (std::size_t k = 1; k < y.size(); ++k)
      if (y[k - 1] < level && y[k] >= level)
        return t[k - 1] + (level - y[k - 1]) / (y[k] - y[k - 1]) * (t[k] - t[k - 1]);
    return -1;
  }

  double
  seconds_since(const std::chrono::steady_clock::time_point start)
  {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }

  /// Reference bond stretch as break_bonds_by_criteria computes it.
  double
  bond_stretch(const PeridynamicSystem &pd, const std::size_t i, const std::size_t j)
  {
    const Vector3d xi = pd.particles().position(j) - pd.particles().position(i);
    const Vector3d Y  = xi + pd.displacement(j) - pd.displacement(i);
    return (Y.norm() - xi.norm()) / xi.norm();
  }

  /// Smooth ramp 0 -> 1 over [0, tr] (half cosine), 1 after.
  double
  ramp(const double t, const double tr)
  {
    return t >= tr ? 1.0 : 0.5 * (1 - std::cos(M_PI * t / tr));
  }
} // namespace

// -------------------------------------------------------------------------------------------------
// V2. Bar 160 x 5 x 5 particles (dx = 1 mm, delta = 3.015 dx), correspondence, linear elastic
// rho = 2500, E = 70 GPa, nu = 0 (K = E/3, G = E/2), constant influence, Silling stabilisation
// (default, G_s = 0.1), no contact. The end layers x < 3 dx follow v_x = v0 (1 - cos(2 pi t/T))/2
// for t < T, 0 after; T is chosen so that the wavelength c T = 20 delta. Probes: the lattice
// layers at x = 30.5 dx and 110.5 dx (mean v_x of the layer); the reflection from the free end at
// 160 dx reaches the second probe only after the pulse has passed it.
TEST(PdValidation, V2CorrespondenceBarPulse)
{
  const auto   start = std::chrono::steady_clock::now();
  const double rho = 2500, E = 70e9;
  const double c  = std::sqrt(E / rho);
  const int    nx = 160, ny = 5;
  const double wavelength = 20 * delta, T = wavelength / c, v0 = 1.0;

  Particles p;
  fill_box(p, Vector3d::Zero(), Vector3d(nx * dx, ny * dx, ny * dx), dx, 0, 1);
  MaterialModel m;
  m.law = elastic(rho, E, 0.0);
  ParticleCondition drive;
  drive.name       = "drive";
  drive.region     = box(Vector3d(-dx, -dx, -dx), Vector3d(3 * dx, (ny + 1) * dx, (ny + 1) * dx));
  drive.type       = ParticleCondition::Type::velocity;
  drive.components = {{true, false, false}};
  drive.value      = [=](const Vector3d &, const double t) {
    return Vector3d(t < T ? v0 * 0.5 * (1 - std::cos(2 * M_PI * t / T)) : 0.0, 0, 0);
  };
  PeridynamicSystem pd(std::move(p), settings(false), {m}, {}, {drive});

  const double x1 = 30.5 * dx, x2 = 110.5 * dx;
  const auto   probe1 = slab(pd, x1 - 0.25 * dx, x1 + 0.25 * dx), probe2 = slab(pd, x2 - 0.25 * dx, x2 + 0.25 * dx);
  ASSERT_EQ(probe1.size(), static_cast<std::size_t>(ny * ny));
  ASSERT_EQ(probe2.size(), static_cast<std::size_t>(ny * ny));

  const double dt    = 0.8 * pd.stable_time_step();
  const double t_end = T + (x2 - 3 * dx) / c + 4 * delta / c;
  time::VelocityVerlet vv(pd);
  vv.initialise(0.0);
  std::vector<double> ts{0.0}, s1{0.0}, s2{0.0};
  while (vv.time() < t_end)
    {
      vv.step(dt);
      ts.push_back(vv.time());
      s1.push_back(mean_of(pd.v[0], probe1));
      s2.push_back(mean_of(pd.v[0], probe2));
    }
  double tp1 = 0, tp2 = 0, a1 = 0, a2 = 0;
  parabolic_peak(ts, s1, tp1, a1);
  parabolic_peak(ts, s2, tp2, a2);
  const double tf1 = first_crossing(ts, s1, 0.5 * v0), tf2 = first_crossing(ts, s2, 0.5 * v0);
  const double t_theory = (x2 - x1) / c;
  const double err_peak = (tp2 - tp1) / t_theory - 1, err_front = (tf2 - tf1) / t_theory - 1;
  std::printf("V2: %zu particles, %zu bonds, dt = %.3e s, %lu steps, T = %.3e s (wavelength %.1f delta)\n",
              pd.size(), pd.families().n_bonds(), dt, vv.n_steps(), T, wavelength / delta);
  std::printf("V2: bar speed %.2f m/s; travel time probe 1 -> 2: theory %.4e s, peak %.4e s (error %+.3f %%), "
              "half-amplitude front %.4e s (error %+.3f %%)\n",
              c, t_theory, tp2 - tp1, 100 * err_peak, tf2 - tf1, 100 * err_front);
  std::printf("V2: peak particle velocity / v0: probe 1 %.4f (error %+.3f %%), probe 2 %.4f (error %+.3f %%)\n",
              a1 / v0, 100 * (a1 / v0 - 1), a2 / v0, 100 * (a2 / v0 - 1));
  std::printf("V2: wall time %.2f s\n", seconds_since(start));
  EXPECT_LT(std::abs(err_peak), 0.01);
  EXPECT_LT(std::abs(a1 / v0 - 1), 0.02);
  EXPECT_LT(std::abs(a2 / v0 - 1), 0.02);
}

// -------------------------------------------------------------------------------------------------
// V6. Free impact, no supports: an elastic sphere (body 1, radius 3.5 dx, steel-like rho = 7800,
// E = 200 GPa, nu = 0.3, v_z = -100 m/s) hits a free elastic box (body 0, 12 x 12 x 6 dx,
// glass-like rho = 2500, E = 70 GPa, nu = 0.22), both correspondence with Silling
// stabilisation; particle-particle contact on (defaults: r_c = 0.9 dx, factor 15). Started
// 1 dx apart (vertical gap of the lattice layers), run 25 microseconds at 0.5 x the stable step.
TEST(PdValidation, V6FreeImpactConservesMomentum)
{
  const auto start = std::chrono::steady_clock::now();
  const double R   = 3.5 * dx, speed = 100.0;
  Particles    p;
  fill_box(p, Vector3d::Zero(), Vector3d(12 * dx, 12 * dx, 6 * dx), dx, 0, 1);
  const std::size_t n_target = p.size();
  fill_sphere(p, Vector3d(6 * dx, 6 * dx, 6 * dx + R + 2 * dx), R, dx, 1, 2);
  double z_top = -1e300, z_bottom = 1e300;
  for (std::size_t i = 0; i < p.size(); ++i)
    {
      if (i < n_target)
        z_top = std::max(z_top, p.z[i]);
      else
        z_bottom = std::min(z_bottom, p.z[i]);
    }
  const double shift = z_top + 1.0 * dx - z_bottom;
  for (std::size_t i = n_target; i < p.size(); ++i)
    p.z[i] += shift;

  MaterialModel target, sphere;
  target.id  = 1;
  target.law = elastic(2500, 70e9, 0.22);
  sphere.id  = 2;
  sphere.law = elastic(7800, 200e9, 0.3);
  PeridynamicSystem pd(std::move(p), settings(true), {target, sphere});
  for (std::size_t i = n_target; i < pd.size(); ++i)
    pd.v[2][i] = -speed;

  auto sphere_kinetic = [&] {
    double e = 0;
    for (std::size_t i = n_target; i < pd.size(); ++i)
      e += 0.5 * pd.mass(i) * pd.velocity(i).squaredNorm();
    return e;
  };
  auto target_momentum = [&] {
    Vector3d P = Vector3d::Zero();
    for (std::size_t i = 0; i < n_target; ++i)
      P += pd.mass(i) * pd.velocity(i);
    return P;
  };

  const Vector3d P0  = pd.momentum();
  const double   KE0 = sphere_kinetic();
  ASSERT_GT(P0.norm(), 0);
  const double dt = 0.5 * pd.stable_time_step();
  time::VelocityVerlet vv(pd);
  vv.initialise(0.0);
  double worst = 0, peak_force = 0;
  while (vv.time() < 25e-6)
    {
      vv.step(dt);
      worst = std::max(worst, (pd.momentum() - P0).norm() / P0.norm());
      double fz = 0;
      for (std::size_t i = 0; i < n_target; ++i)
        fz += pd.force(i)[2];
      peak_force = std::max(peak_force, std::abs(fz));
    }
  const double gained = target_momentum().norm() / P0.norm();
  const double KE1    = sphere_kinetic();
  double       sphere_mass = 0, sphere_pz = 0;
  for (std::size_t i = n_target; i < pd.size(); ++i)
    sphere_mass += pd.mass(i), sphere_pz += pd.mass(i) * pd.v[2][i];
  std::printf("V6: %zu target + %zu sphere particles, dt = %.3e s, %lu steps\n", n_target, pd.size() - n_target, dt,
              vv.n_steps());
  std::printf("V6: max_t |P(t) - P0| / |P0| = %.3e (target 1e-10); target momentum / P0 = %.4f; "
              "sphere kinetic energy %.4e -> %.4e J (ratio %.4f); peak net force on the target %.3e N\n",
              worst, gained, KE0, KE1, KE1 / KE0, peak_force);
  std::printf("V6: sphere centre-of-mass velocity %.2f -> %.2f m/s (z)\n", -speed, sphere_pz / sphere_mass);
  std::printf("V6: wall time %.2f s\n", seconds_since(start));
  EXPECT_LT(worst, 1e-10);
  EXPECT_GT(gained, 0.01);
  EXPECT_LT(KE1, KE0);
}

// -------------------------------------------------------------------------------------------------
// Bond breaking by critical stretch. Bar 120 x 4 x 4 dx of bond-based PMB (K = E / 1.5 with
// E = 70 GPa, so E is the bar modulus at PMB's nu = 1/4; rho = 2500; micromodulus
// 18 K / (pi delta^4); alpha = 0, so a bond breaks when its stretch exceeds s00 = s_c; the
// BondBreaking::critical_stretch of a model acts on correspondence bonds only). The end layers
// (3 dx each) are pulled at -V and +V, V = 1e-3 c_0 (c_0 = sqrt(E / rho)), with a half-cosine
// ramp over t_r = 5 delta / c_0; each driven particle follows the incident wave,
// v = -+V ramp(t - d / c_0), d its distance from the bar end, so the driven layers carry the
// wave's strain instead of moving rigidly (a rigid layer concentrates the stretch in the first
// free layers). The speed that sets the wave strain V / c is measured, not assumed: the thin PMB
// bar is much softer than the formula (missing bonds at the surface), so a first run without
// breaking measures the front speed c between two stations, the largest stretch of the single
// incident waves (t < t_meet = L / (2 c)) and of the meeting waves near the middle; then
// s_c = 1.6 V / c (between V / c and 2 V / c) and the run is repeated with breaking.
// Checks: no bond breaks before t_meet; every bond broken by t_meet + (L/2 - 3 dx - delta) / c
// (when the waves from the middle get back to the pulled layers; there the part of each wave
// that crossed the middle before it broke adds to the other wave and to the boundary layer of
// the drive, and bonds do break later) has both ends within 2 delta of the middle plane; then the
// halves separate: at 3 t_meet the mean velocities of the halves differ by more than 1.5 V (4 V
// for an ideal free crack, 0 while the bar holds) and the slabs either side of the middle have
// moved apart by more than 5 x the extension 2 delta s_c that an intact bar could take.
//
// Why PMB and not correspondence: with correspondence, F stays exact over any intact subset of
// a family, so breaking the near-axial bonds does not soften the material and the bar does not
// separate; while the waves keep passing, axial bonds break wherever the two plateaus overlap
// (measured: over +-11 to 19 delta, halves not separating). That is a property of the model,
// not checked here.
namespace
{
  struct PullResult
  {
    std::vector<double> t, v_slab1, v_slab2, stretch_all, stretch_mid;
    double              first_break = -1, farthest = 0, opening_check = 0, opening_end = 0, velocity_gap = 0;
    double              first_far_break = -1; ///< first time a broken bond has an end beyond 2 delta of the middle
    unsigned long       broken_check = 0;
  };

  /// The pulled PMB bar with s00 = s_c, run to t_end; with `measure` the per-step stretch maxima.
  PullResult
  pull_pmb_bar(const double s_c, const double t_check, const double t_end, const bool measure)
  {
    const double rho = 2500, E = 70e9, K = E / 1.5, c0 = std::sqrt(E / rho);
    const int    nx = 120, ny = 4;
    const double L = nx * dx, V = 1e-3 * c0, t_r = 5 * delta / c0;
    Particles    p;
    fill_box(p, Vector3d::Zero(), Vector3d(L, ny * dx, ny * dx), dx, 0, 1);
    MaterialModel m;
    m.force_model      = "pmb";
    m.density          = rho;
    m.pmb.micromodulus = 18 * K / (M_PI * std::pow(delta, 4));
    m.pmb.s00          = s_c;
    m.pmb.alpha        = 0;
    auto pull = [&](const double x0, const double x1, const double sign) {
      ParticleCondition cnd;
      cnd.name       = sign < 0 ? "left" : "right";
      cnd.region     = box(Vector3d(x0, -dx, -dx), Vector3d(x1, (ny + 1) * dx, (ny + 1) * dx));
      cnd.type       = ParticleCondition::Type::velocity;
      cnd.components = {{true, false, false}};
      cnd.value      = [=](const Vector3d &x, const double t) {
        const double d = sign < 0 ? x[0] : L - x[0];
        return Vector3d(t > d / c0 ? sign * V * ramp(t - d / c0, t_r) : 0.0, 0, 0);
      };
      return cnd;
    };
    PeridynamicSystem pd(std::move(p), settings(false), {m}, {},
                         {pull(-dx, 3 * dx, -1.0), pull(L - 3 * dx, L + dx, 1.0)});
    const auto   slab1 = slab(pd, 15.4 * dx, 15.6 * dx), slab2 = slab(pd, 45.4 * dx, 45.6 * dx);
    const double mid   = 0.5 * L;
    const auto   left = slab(pd, mid - 2 * delta, mid), right = slab(pd, mid, mid + 2 * delta);
    const auto   left_half = slab(pd, 0, mid), right_half = slab(pd, mid, L);
    const auto  &fam = pd.families();
    const double dt  = 0.8 * pd.stable_time_step();
    time::VelocityVerlet vv(pd);
    vv.initialise(0.0);
    PullResult r;
    bool       checked = false;
    while (vv.time() < t_end)
      {
        vv.step(dt);
        r.t.push_back(vv.time());
        r.v_slab1.push_back(-mean_of(pd.v[0], slab1) / V);
        r.v_slab2.push_back(-mean_of(pd.v[0], slab2) / V);
        if (measure)
          {
            double all = 0, middle = 0;
            for (std::size_t i = 0; i < pd.size(); ++i)
              for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
                {
                  const auto   j  = static_cast<std::size_t>(fam.neighbours[b]);
                  const double st = bond_stretch(pd, i, j);
                  all             = std::max(all, st);
                  if (std::abs(pd.particles().x[i] - mid) < delta && std::abs(pd.particles().x[j] - mid) < delta)
                    middle = std::max(middle, st);
                }
            r.stretch_all.push_back(all);
            r.stretch_mid.push_back(middle);
          }
        if (r.first_break < 0 && pd.totals().broken_bonds > 0)
          r.first_break = vv.time();
        if (r.first_break > 0 && r.first_far_break < 0)
          for (std::size_t i = 0; i < pd.size() && r.first_far_break < 0; ++i)
            for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
              if (!fam.bond_state[b] && std::abs(pd.particles().x[i] - mid) > 2 * delta)
                {
                  r.first_far_break = vv.time();
                  break;
                }
        if (!checked && vv.time() >= t_check)
          {
            checked = true;
            for (std::size_t i = 0; i < pd.size(); ++i)
              for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
                if (!fam.bond_state[b])
                  {
                    ++r.broken_check;
                    const auto j = static_cast<std::size_t>(fam.neighbours[b]);
                    r.farthest   = std::max(
                      {r.farthest, std::abs(pd.particles().x[i] - mid), std::abs(pd.particles().x[j] - mid)});
                  }
            r.opening_check = mean_of(pd.u[0], right) - mean_of(pd.u[0], left);
          }
      }
    r.opening_end  = mean_of(pd.u[0], right) - mean_of(pd.u[0], left);
    r.velocity_gap = (mean_of(pd.v[0], right_half) - mean_of(pd.v[0], left_half)) / V;
    return r;
  }
} // namespace

TEST(PdValidation, CriticalStretchBreaksWhereTheWavesMeet)
{
  const auto   start = std::chrono::steady_clock::now();
  const double c0 = std::sqrt(70e9 / 2500), V = 1e-3 * c0, L = 120 * dx;
  // 1. No breaking (s00 = 1): the bar's wave speed and the stretches of single and meeting waves.
  // (Run to 1.25 L / c_0: past 1.5 t_meet for any c >= 0.6 c_0; the meeting peak comes at about
  // t_meet + t_r.)
  const auto cal = pull_pmb_bar(1.0, 1e300, 1.25 * L / c0, true);
  const double t1 = first_crossing(cal.t, cal.v_slab1, 0.5), t2 = first_crossing(cal.t, cal.v_slab2, 0.5);
  ASSERT_GT(t1, 0);
  ASSERT_GT(t2, t1);
  const double c = 30 * dx / (t2 - t1), strain = V / c, t_meet = 0.5 * L / c;
  double single = 0, meeting = 0;
  for (std::size_t k = 0; k < cal.t.size(); ++k)
    {
      if (cal.t[k] < t_meet)
        single = std::max(single, cal.stretch_all[k]);
      if (cal.t[k] < 2 * t_meet)
        meeting = std::max(meeting, cal.stretch_mid[k]);
    }
  const double s_c = 1.6 * strain;
  std::printf("stretch: PMB bar front speed c = %.1f m/s = %.3f sqrt(E/rho); V = %.3f m/s, V/c = %.3e; "
              "s_c = 1.6 V/c = %.3e; largest stretch of a single wave (t < t_meet = %.3e s) %.3f V/c, "
              "of the meeting waves near the middle %.3f V/c\n",
              c, c / c0, V, strain, s_c, t_meet, single / strain, meeting / strain);
  ASSERT_LT(single, s_c) << "a single wave would break bonds";
  ASSERT_GT(meeting, s_c) << "the meeting waves would not break the bar";

  // 2. With breaking.
  // The waves from the middle reach the pulled layers (x = 3 dx, a delta further for their bonds)
  // at about t_meet + (L/2 - 3 dx - delta) / c.
  const double t_check     = t_meet + (0.5 * L - 3 * dx - delta) / c;
  const auto   run         = pull_pmb_bar(s_c, t_check, 3 * t_meet, false);
  const double elastic_gap = s_c * 2 * delta; // the extension of an intact 2 delta at s_c
  std::printf("stretch: first broken bond at t = %.4e s = %.3f t_meet; %lu bonds broken by %.3f t_meet (the waves "
              "back at the pulled layers), farthest end %.3f delta from the middle (limit 2)\n",
              run.first_break, run.first_break / t_meet, run.broken_check, t_check / t_meet, run.farthest / delta);
  std::printf("stretch: first bond broken farther than 2 delta from the middle at t = %.4e s = %.3f t_meet "
              "(-1: none)\n",
              run.first_far_break, run.first_far_break / t_meet);
  std::printf("stretch: opening across the middle %.3e m at t_check, %.3e m at 3 t_meet (intact extension at "
              "s_c %.3e m, ratio %.1f); mean velocity right half - left half at 3 t_meet = %.3f V\n",
              run.opening_check, run.opening_end, elastic_gap, run.opening_end / elastic_gap, run.velocity_gap);
  std::printf("stretch: wall time %.2f s\n", seconds_since(start));
  ASSERT_GT(run.first_break, 0) << "the bar never broke";
  EXPECT_GT(run.first_break, t_meet);
  EXPECT_GT(run.broken_check, 0u);
  EXPECT_LE(run.farthest, 2 * delta);
  EXPECT_GT(run.opening_end, 5 * elastic_gap);
  EXPECT_GT(run.opening_end, run.opening_check);
  EXPECT_GT(run.velocity_gap, 1.5);
}

// -------------------------------------------------------------------------------------------------
// Damage-driven breaking. JH-2 aluminium_nitride (shipped set, with a failure-strain floor
// EFMIN = 2e-3 so that damage grows over several steps instead of jumping to 1 at the tension
// cut-off) correspondence bar 60 x 4 x 4 dx pulled at both ends at -V, +V (V = 15 m/s, ramp
// t_r = 3 delta / c): the single waves stay below the cut-off -T, where they meet in the middle
// the tension reaches it and the points there fail. breaking.damage_driven with threshold 0.5,
// run to 2 L / c. After every step (one force evaluation each) the invariant of the criterion:
// tension_only = false: no intact bond has an end whose damage is >= the threshold;
// tension_only = true: an intact bond with such an end is not stretched. Not vacuous: some
// particles reach the threshold, some bonds break, and (tension_only = false) some intact bonds
// do have a damaged end below the threshold.
TEST(PdValidation, DamageDrivenBreakingFollowsJh2Damage)
{
  for (const bool tension_only : {false, true})
    {
      const auto start = std::chrono::steady_clock::now();
      std::shared_ptr<const materials::Material> law =
        materials::create_material("jh2", {{"failure_strain_floor", 2e-3}}, "aluminium_nitride");
      const double c  = std::sqrt((law->reference_bulk_modulus() + 4.0 / 3.0 * law->reference_shear_modulus()) /
                                 law->density());
      const int    nx = 60, ny = 4;
      const double L = nx * dx, V = 15.0, t_r = 3 * delta / c, threshold = 0.5;
      Particles    p;
      fill_box(p, Vector3d::Zero(), Vector3d(L, ny * dx, ny * dx), dx, 0, 1);
      MaterialModel m;
      m.law                       = law;
      m.breaking.damage_driven    = true;
      m.breaking.damage_threshold = threshold;
      m.breaking.tension_only     = tension_only;
      auto pull = [&](const double x0, const double x1, const double sign) {
        ParticleCondition cnd;
        cnd.name       = sign < 0 ? "left" : "right";
        cnd.region     = box(Vector3d(x0, -dx, -dx), Vector3d(x1, (ny + 1) * dx, (ny + 1) * dx));
        cnd.type       = ParticleCondition::Type::velocity;
        cnd.components = {{true, false, false}};
        cnd.value      = [=](const Vector3d &, const double t) { return Vector3d(sign * V * ramp(t, t_r), 0, 0); };
        return cnd;
      };
      PeridynamicSystem pd(std::move(p), settings(false), {m}, {},
                           {pull(-dx, 3 * dx, -1.0), pull(L - 3 * dx, L + dx, 1.0)});
      const double dt = 0.25 * pd.stable_time_step();
      time::VelocityVerlet vv(pd);
      vv.initialise(0.0);
      unsigned long violations = 0, checked_bonds = 0, first_violation_step = 0;
      double        worst_intact_damage = 0;
      while (vv.time() < 2.0 * L / c)
        {
          vv.step(dt);
          const auto &fam = pd.families();
          for (std::size_t i = 0; i < pd.size(); ++i)
            for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
              {
                if (!fam.bond_state[b])
                  continue;
                const auto   j = static_cast<std::size_t>(fam.neighbours[b]);
                const double D = std::max(pd.material_damage(i), pd.material_damage(j));
                ++checked_bonds;
                const bool bad = tension_only ? (D >= threshold && bond_stretch(pd, i, j) > 0) : D >= threshold;
                worst_intact_damage = std::max(worst_intact_damage, D);
                if (bad && violations++ == 0)
                  first_violation_step = vv.n_steps();
              }
        }
      unsigned long failed = 0, partial = 0;
      double        max_damage = 0;
      for (std::size_t i = 0; i < pd.size(); ++i)
        {
          const double D = pd.material_damage(i);
          max_damage     = std::max(max_damage, D);
          failed += D >= threshold ? 1 : 0;
          partial += D > 0 && D < threshold ? 1 : 0;
        }
      const auto tot = pd.totals();
      std::printf("damage (tension_only = %d): %zu particles, dt = %.3e s, %lu steps; particles with D >= %.2f: "
                  "%lu (max D %.3f), with 0 < D < %.2f: %lu; broken bonds %lu of %lu; fragments %lu\n",
                  tension_only, pd.size(), dt, vv.n_steps(), threshold, failed, max_damage, threshold, partial,
                  tot.broken_bonds, tot.bonds, tot.fragments);
      std::printf("damage (tension_only = %d): %lu intact-bond checks, %lu violations (first at step %lu); "
                  "largest end damage on an intact bond %.4f\n",
                  tension_only, checked_bonds, violations, first_violation_step, worst_intact_damage);
      std::printf("damage: wall time %.2f s\n", seconds_since(start));
      EXPECT_EQ(violations, 0u);
      EXPECT_GT(failed, 0u);
      EXPECT_GT(tot.broken_bonds, 0u);
      if (!tension_only)
        EXPECT_GT(worst_intact_damage, 0.0); // partly damaged ends below the threshold keep their bonds
    }
}

// -------------------------------------------------------------------------------------------------
// Zero-energy mode: the checkerboard u_x = eps (-1)^(i+j+k) (eps = 1e-7 m) on a free 10 x 10 x 10
// block (rho = 2500, K = 100 GPa, G = 60 GPa, constant influence), v = 0, no conditions, no
// contact. With Silling (G_s = 0.1) and hourglass (C_hg = 0.1) control: 500 steps at
// 0.5 x stable_time_step(); the projection of u on the checkerboard, a(t) = sum s_i u_x,i / N
// (the RMS of the projected field is |a|), must stay <= 1.05 eps and the total energy within
// 1e-2 of its initial value. Without control the mode is force-free: from the same start the
// state does not move; and with the stress built consistently (one step of velocity from u = 0
// to the checkerboard, so the surface particles carry the stress of their F) the interior
// particles (more than 2 delta from the surface of a 16^3 block) feel no force, relative to what
// they feel with the Silling control.
// Energy: Silling's term is weighted as K and derives from an energy (src/pd/system.cc), so the
// total is conserved to the integrator's O(dt^2) error; at 0.25 x the stable step this
// highest-frequency mode keeps it within 5e-3. The hourglass force is not derived from an energy
// (Peridigm's form): only boundedness is asserted for it (5e-2). (Found by this test: the
// stabilisation energy was booked at half its value and the Silling weight was omega / |xi|, not
// the weight of K; both fixed.)
namespace
{
  /// (The system is neither copyable nor movable: returned on the heap.)
  std::unique_ptr<PeridynamicSystem>
  checker_block(const int n, const Stabilisation stab, std::vector<int> &sign)
  {
    Particles p;
    fill_box(p, Vector3d::Zero(), Vector3d(n * dx, n * dx, n * dx), dx, 0, 1);
    materials::ElasticParameters e;
    e.density       = 2500;
    e.bulk_modulus  = 100e9;
    e.shear_modulus = 60e9;
    MaterialModel m;
    m.law                       = std::make_shared<materials::LinearElastic>(e);
    m.stabilisation             = stab;
    m.stabilisation_coefficient = 0.1;
    auto pd = std::make_unique<PeridynamicSystem>(std::move(p), settings(false), std::vector<MaterialModel>{m});
    sign.resize(pd->size());
    for (std::size_t i = 0; i < pd->size(); ++i)
      {
        const Vector3d x = pd->particles().position(i) / dx;
        sign[i] = ((static_cast<int>(x[0]) + static_cast<int>(x[1]) + static_cast<int>(x[2])) % 2) ? 1 : -1;
      }
    return pd;
  }

  double
  checker_amplitude(const PeridynamicSystem &pd, const std::vector<int> &sign)
  {
    double s = 0;
    for (std::size_t i = 0; i < pd.size(); ++i)
      s += sign[i] * pd.u[0][i];
    return s / static_cast<double>(pd.size());
  }
} // namespace

TEST(PdValidation, ZeroEnergyModeIsBoundedWithControlAndForceFreeWithout)
{
  const double eps = 1e-7;
  for (const auto stab : {Stabilisation::silling, Stabilisation::hourglass})
    {
      const auto       start = std::chrono::steady_clock::now();
      std::vector<int> sign;
      auto             owner = checker_block(10, stab, sign);
      auto            &pd    = *owner;
      for (std::size_t i = 0; i < pd.size(); ++i)
        pd.u[0][i] = eps * sign[i];
      const double dt = 0.25 * pd.stable_time_step();
      time::VelocityVerlet vv(pd);
      vv.initialise(0.0);
      const double E0 = pd.energies().total();
      const double a0 = checker_amplitude(pd, sign);
      double       a_max = std::abs(a0), a_min = a0, drift = 0, ke_max = 0;
      for (int k = 0; k < 500; ++k)
        {
          vv.step(dt);
          const double a = checker_amplitude(pd, sign);
          a_max          = std::max(a_max, std::abs(a));
          a_min          = std::min(a_min, a);
          const auto e   = pd.energies();
          drift          = std::max(drift, std::abs(e.total() - E0) / std::abs(E0));
          ke_max         = std::max(ke_max, e.kinetic);
        }
      std::printf("checkerboard, %s: %zu particles, dt = %.3e s, 500 steps; initial energy %.4e J; "
                  "max |a| / a0 = %.4f (limit 1.05), min a / a0 = %+.4f; max |E - E0| / E0 = %.3e (limit %.0e); "
                  "max kinetic / E0 = %.3f\n",
                  stab == Stabilisation::silling ? "silling" : "hourglass", pd.size(), dt, E0, a_max / a0, a_min / a0,
                  drift, stab == Stabilisation::silling ? 5e-3 : 5e-2, ke_max / E0);
      std::printf("checkerboard: wall time %.2f s\n", seconds_since(start));
      ASSERT_GT(E0, 0);
      EXPECT_LE(a_max, 1.05 * a0);
      EXPECT_LT(a_min, 0.5 * a0); // restored: the mode swings back, it is not frozen
      EXPECT_LT(drift, stab == Stabilisation::silling ? 5e-3 : 5e-2);
    }

  // No control, displacement-only start: nothing moves (the mode has no force).
  {
    std::vector<int> sign;
    auto             owner = checker_block(10, Stabilisation::none, sign);
    auto            &pd    = *owner;
    for (std::size_t i = 0; i < pd.size(); ++i)
      pd.u[0][i] = eps * sign[i];
    const auto   u0 = pd.u;
    const double dt = 0.5 * pd.stable_time_step();
    time::VelocityVerlet vv(pd);
    vv.initialise(0.0);
    for (int k = 0; k < 500; ++k)
      vv.step(dt);
    double du = 0, vmax = 0;
    for (int d = 0; d < 3; ++d)
      for (std::size_t i = 0; i < pd.size(); ++i)
        {
          du   = std::max(du, std::abs(pd.u[d][i] - u0[d][i]));
          vmax = std::max(vmax, std::abs(pd.v[d][i]));
        }
    std::printf("checkerboard, none: after 500 steps max |u - u0| / eps = %.3e, max |v| = %.3e m/s\n", du / eps, vmax);
    EXPECT_LE(du, 1e-12 * eps);
    EXPECT_LE(vmax, 1e-12);
  }

  // No control, stress built consistently: interior force against the Silling control's.
  double interior[2] = {0, 0};
  std::size_t n_interior = 0;
  for (int k = 0; k < 2; ++k)
    {
      const int        n = 16;
      std::vector<int> sign;
      auto             owner = checker_block(n, k == 0 ? Stabilisation::none : Stabilisation::silling, sign);
      auto            &pd    = *owner;
      const double     dt0 = 0.5 * pd.stable_time_step();
      pd.compute_accelerations(0.0);
      for (std::size_t i = 0; i < pd.size(); ++i)
        {
          pd.u[0][i] = eps * sign[i];
          pd.v[0][i] = eps * sign[i] / dt0;
        }
      pd.compute_accelerations(dt0);
      n_interior = 0;
      double surface = 0;
      for (std::size_t i = 0; i < pd.size(); ++i)
        {
          const Vector3d x  = pd.particles().position(i);
          const double   ds = std::min(x.minCoeff(), n * dx - x.maxCoeff());
          if (ds > 2 * delta)
            {
              interior[k] = std::max(interior[k], std::abs(pd.a[0][i]));
              ++n_interior;
            }
          else
            surface = std::max(surface, std::abs(pd.a[0][i]));
        }
      std::printf("checkerboard, %s, consistent stress: max |a_x| interior (%zu particles) %.3e m/s^2, near the "
                  "surface %.3e m/s^2\n",
                  k == 0 ? "none" : "silling", n_interior, interior[k], surface);
      if (k == 0)
        EXPECT_GT(surface, 0.0); // the surface particles do carry stress
    }
  std::printf("checkerboard: interior |a| without / with control = %.3e (limit 1e-8)\n", interior[0] / interior[1]);
  ASSERT_GT(n_interior, 0u);
  ASSERT_GT(interior[1], 0.0);
  EXPECT_LT(interior[0], 1e-8 * interior[1]);
}
