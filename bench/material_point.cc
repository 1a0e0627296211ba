// bench_material_point: constitutive point updates per second on one core (issue 3: "JH-2 and
// elastic point updates per second on one core (a batch of a million points with varied
// states). Target: JH-2 at least 5e6 updates per second per core").
//
// Cases: the linear elastic law, JH-2 (aluminium_nitride, boron_carbide) and Johnson-Cook
// (steel_4340), each as a bare law update and as the objective update (Hughes-Winget,
// materials/kinematics.h: objective_increment from F_old, F_new, rotation of the old stress,
// law update).
//
// Method (docs/performance.md, "Material point updates"):
//  - a batch of --points points, states stored contiguously (n_state doubles per point, the
//    layout of the containers), the law called through the Material interface as the solvers
//    call it: law.update(inc[i], state + i n, state + i n), in place;
//  - states are varied: every point is driven from rest along a random two-leg history
//    (leg 1: compression and shear, leg 2: to its own final deformation gradient F_old, staying
//    loaded, released to near zero volume change or in tension, with shear and a rotation; 1-16
//    steps per leg, each step a Hughes-Winget objective update), so that the batch holds
//    elastic, plastic, damaged, failed and tension-cut-off points, in random order. The same
//    histories (same random numbers) are used for every law;
//  - increments are varied: per point a random step F_new = (I + L dt) F_old, |D dt|
//    log-uniform in [1e-6, 1e-3] (strain rates 1e2-1e5 /s at dt = 1e-8 s), random volume change
//    of either sign and a random spin. The bare law gets the Hughes-Winget Increment of that
//    step (precomputed, stored per point), the objective case the two gradients (stored per
//    point) and computes it itself;
//  - one timed batch = one sweep over all points, timed by steady_clock; before each sweep the
//    states are restored from the preloaded copy (not timed), so every repeat does the same
//    work. The cases are timed in turn in each repeat, so that a change of machine load affects
//    all alike. The CPU time that other processes take meanwhile (/proc/stat minus this
//    process) is measured; a sweep during which it exceeds --max-others of a core is discarded
//    and redone after a pause of 0.25 s (at most --retries times; counted as redone /
//    disturbed);
//  - rate = points / sweep time: median, min and max over --repeats sweeps;
//  - a checksum of all states after the last sweep of each case is printed (the work cannot be
//    optimised away: the states are written to memory and summed);
//  - regimes: fractions of the preloaded points that are elastic (eps_p = 0), plastic with
//    0 <= D < 1 (JH-2) or eps_p > 0 (J-C), failed (D = 1), at the tension cut-off
//    (P = -T (1 - D), JH-2), and the fraction of updates that flow (eps_p grows) in the timed step.
//
// Usage: bench_material_point [--points 1000000] [--repeats 5] [--seed 1] [--max-others 0.3]
//                             [--retries 100] [--csv FILE]
#include "machine_load.h"

#include <shard/materials/jh2.h>
#include <shard/materials/johnson_cook.h>
#include <shard/materials/kinematics.h>
#include <shard/materials/material.h>
#include <shard/materials/material_library.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <memory>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <time.h>
#include <unistd.h>

using namespace shard::materials;

namespace
{
  constexpr double dt         = 1e-8; // timed step [s]
  constexpr double dt_history = 1e-6; // preload steps [s]
  constexpr auto   scheme     = RotationScheme::hughes_winget;

  struct Options
  {
    std::size_t  points     = 1000000;
    unsigned int repeats    = 5;
    unsigned int seed       = 1;
    double       max_others = 0.3; // fraction of a core
    unsigned int retries    = 100;
    std::string  csv;
  };

  Options
  parse_options(int argc, char **argv)
  {
    Options o;
    for (int i = 1; i < argc; ++i)
      {
        const std::string arg  = argv[i];
        auto              next = [&]() -> std::string {
          if (i + 1 >= argc)
            throw std::invalid_argument(arg + " needs a value");
          return argv[++i];
        };
        if (arg == "--points")
          o.points = static_cast<std::size_t>(std::stod(next()));
        else if (arg == "--repeats")
          o.repeats = static_cast<unsigned int>(std::stoul(next()));
        else if (arg == "--seed")
          o.seed = static_cast<unsigned int>(std::stoul(next()));
        else if (arg == "--max-others")
          o.max_others = std::stod(next());
        else if (arg == "--retries")
          o.retries = static_cast<unsigned int>(std::stoul(next()));
        else if (arg == "--csv")
          o.csv = next();
        else if (arg == "--help" || arg == "-h")
          throw std::invalid_argument("");
        else
          throw std::invalid_argument("unknown option '" + arg + "'");
      }
    if (o.points < 1)
      throw std::invalid_argument("--points must be >= 1");
    if (o.repeats < 1)
      throw std::invalid_argument("--repeats must be >= 1");
    return o;
  }

  // ---------------------------------------------------------------------------------------
  // Load of other processes (as bench/fe_operator.cc, one process)

  using shard::bench::node_busy_seconds;
  using shard::bench::own_cpu_seconds;

  double
  wall_seconds()
  {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
  }

  // ---------------------------------------------------------------------------------------
  // Random kinematics

  using Rng = std::mt19937_64;

  double
  uniform(Rng &rng, double a, double b)
  {
    return std::uniform_real_distribution<double>(a, b)(rng);
  }

  double
  log_uniform(Rng &rng, double a, double b)
  {
    return std::exp(uniform(rng, std::log(a), std::log(b)));
  }

  /// Matrix of independent standard normal entries.
  Matrix3
  random_matrix(Rng &rng)
  {
    std::normal_distribution<double> n(0.0, 1.0);
    Matrix3                          a;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        a(i, j) = n(rng);
    return a;
  }

  /// Random symmetric traceless tensor of unit Frobenius norm.
  Matrix3
  random_deviator(Rng &rng)
  {
    const Matrix3 a = random_matrix(rng);
    Matrix3       s = 0.5 * (a + a.transpose());
    s -= s.trace() / 3.0 * Matrix3::Identity();
    return s / s.norm();
  }

  /// Random skew tensor of unit Frobenius norm.
  Matrix3
  random_spin(Rng &rng)
  {
    const Matrix3 a = random_matrix(rng);
    const Matrix3 w = 0.5 * (a - a.transpose());
    return w / w.norm();
  }

  Matrix3
  random_rotation(Rng &rng, double max_angle)
  {
    std::normal_distribution<double> n(0.0, 1.0);
    Eigen::Vector3d                  axis(n(rng), n(rng), n(rng));
    return Eigen::AngleAxisd(uniform(rng, 0.0, max_angle), axis.normalized()).toRotationMatrix();
  }

  /// F = R (I + ev/3 I + m N): volume change ~ev, deviatoric stretch m along N, rotation R.
  Matrix3
  gradient(Rng &rng, double ev, double m, double max_angle)
  {
    const Matrix3 U = Matrix3::Identity() * (1.0 + ev / 3.0) + m * random_deviator(rng);
    return random_rotation(rng, max_angle) * U;
  }

  /// The histories and the timed step of every point (the same for every law).
  struct Kinematics
  {
    std::vector<Matrix3>      F_a;     ///< end of history leg 1
    std::vector<Matrix3>      F_old;   ///< end of the history = start of the timed step
    std::vector<unsigned int> steps_1; ///< steps of leg 1
    std::vector<unsigned int> steps_2; ///< steps of leg 2
    std::vector<Matrix3>      F_new;   ///< end of the timed step
    std::vector<Increment>    inc;     ///< Hughes-Winget increment of the timed step
  };

  Kinematics
  make_kinematics(const std::size_t n, const unsigned int seed)
  {
    Rng        rng(seed);
    Kinematics k;
    k.F_a.resize(n);
    k.F_old.resize(n);
    k.steps_1.resize(n);
    k.steps_2.resize(n);
    k.F_new.resize(n);
    k.inc.resize(n);
    std::uniform_int_distribution<unsigned int> steps(1, 16);
    for (std::size_t i = 0; i < n; ++i)
      {
        // Leg 1: compression (volume change 0 to -5 %) with shear (log-uniform 1e-4 to 6e-2).
        k.F_a[i]     = gradient(rng, uniform(rng, -0.05, 0.0), log_uniform(rng, 1e-4, 6e-2), 0.15);
        k.steps_1[i] = steps(rng);
        // Leg 2: stay loaded (40 %: F_a times a perturbation of volume change within +-1 % and
        // shear log-uniform 1e-4 to 1e-2), or release to near zero volume change (30 %) or to
        // tension (30 %, volume change 0 to 0.6 %) with shear log-uniform 1e-4 to 2e-2.
        const double u = uniform(rng, 0.0, 1.0);
        if (u < 0.4)
          k.F_old[i] = gradient(rng, uniform(rng, -0.01, 0.01), log_uniform(rng, 1e-4, 1e-2), 0.3) * k.F_a[i];
        else
          k.F_old[i] = gradient(rng, u < 0.7 ? uniform(rng, -0.002, 0.002) : uniform(rng, 0.0, 0.006),
                                log_uniform(rng, 1e-4, 2e-2), 0.3);
        k.steps_2[i] = steps(rng);
        // Timed step: L dt = D dt + W dt, |D dt| log-uniform in [1e-6, 1e-3].
        const double  m  = log_uniform(rng, 1e-6, 1e-3);
        const Matrix3 L  = m * (uniform(rng, -1.0, 1.0) / std::sqrt(3.0) * Matrix3::Identity() + random_deviator(rng) +
                               uniform(rng, 0.0, 1.0) * random_spin(rng));
        k.F_new[i]       = (Matrix3::Identity() + L) * k.F_old[i];
        k.inc[i]         = objective_increment(scheme, k.F_old[i], k.F_new[i], dt).increment;
      }
    return k;
  }

  /// Drive every point from rest along its history (linear in F per leg, Hughes-Winget steps).
  std::vector<double>
  preload(const Material &law, const Kinematics &k)
  {
    const std::size_t   n  = k.F_old.size();
    const unsigned int  ns = law.n_state();
    std::vector<double> states(n * ns);
    std::vector<double> scratch(ns);
    for (std::size_t i = 0; i < n; ++i)
      {
        double *s = states.data() + i * ns;
        law.initialise(s);
        Matrix3 F = Matrix3::Identity();
        const auto leg = [&](const Matrix3 &F_end, unsigned int steps) {
          const Matrix3 F_start = F;
          for (unsigned int j = 1; j <= steps; ++j)
            {
              const double  t      = static_cast<double>(j) / steps;
              const Matrix3 F_next = (1.0 - t) * F_start + t * F_end;
              objective_update(law, scheme, F, F_next, dt_history, s, s, scratch.data());
              F = F_next;
            }
        };
        leg(k.F_a[i], k.steps_1[i]);
        leg(k.F_old[i], k.steps_2[i]);
      }
    return states;
  }

  // ---------------------------------------------------------------------------------------
  // Cases

  struct Case
  {
    std::string               label;     ///< table row
    std::string               model, set; ///< create_material arguments
    bool                      objective = false;
    std::shared_ptr<Material> law;
    const std::vector<double> *preloaded = nullptr;
    std::vector<double>        work;

    // results
    std::vector<double> times;
    unsigned int        redone = 0, disturbed = 0;
    double              median = 0, min = 0, max = 0; // updates / s
    double              checksum = 0;
    double              f_elastic = 0, f_plastic = 0, f_failed = 0, f_cutoff = 0, f_flowing = 0;
  };

  /// One sweep: every point advanced once, in place.
  void
  sweep(Case &c, const Kinematics &k)
  {
    const Material    &law = *c.law;
    const unsigned int ns  = law.n_state();
    const std::size_t  n   = k.inc.size();
    double            *s   = c.work.data();
    if (!c.objective)
      for (std::size_t i = 0; i < n; ++i)
        law.update(k.inc[i], s + i * ns, s + i * ns);
    else
      {
        double scratch[64];
        for (std::size_t i = 0; i < n; ++i)
          objective_update(law, scheme, k.F_old[i], k.F_new[i], dt, s + i * ns, s + i * ns, scratch);
      }
  }

  void
  restore(Case &c)
  {
    std::memcpy(c.work.data(), c.preloaded->data(), c.preloaded->size() * sizeof(double));
  }

  struct Timed
  {
    double time = 0, others = 0;
  };

  Timed
  timed_sweep(Case &c, const Kinematics &k)
  {
    restore(c);
    const double busy0 = node_busy_seconds(), own0 = own_cpu_seconds();
    const double t0    = wall_seconds();
    sweep(c, k);
    const double t    = wall_seconds() - t0;
    const double own  = own_cpu_seconds() - own0;
    const double busy = node_busy_seconds() - busy0;
    return {t, std::max(0.0, busy - own) / t};
  }

  /// Regimes of the preloaded states, and the fraction of points whose timed step flows.
  void
  classify(Case &c)
  {
    const Material    &law = *c.law;
    const unsigned int ns  = law.n_state();
    const std::size_t  n   = c.work.size() / ns;
    const auto        *jh2 = dynamic_cast<const Jh2 *>(&law);
    std::size_t        elastic = 0, plastic = 0, failed = 0, cutoff = 0, flowing = 0;
    for (std::size_t i = 0; i < n; ++i)
      {
        const double *s0    = c.preloaded->data() + i * ns;
        const double *s1    = c.work.data() + i * ns; // after the last timed sweep
        const double  eps_p = law.equivalent_plastic_strain(s0);
        const bool    has_plastic = std::isfinite(eps_p);
        if (!has_plastic || eps_p == 0)
          ++elastic;
        else if (jh2 && law.damage(s0) >= 1.0)
          ++failed;
        else
          ++plastic;
        if (jh2)
          {
            const double T     = jh2->parameters().tensile_strength;
            const double p_min = -T * (1.0 - law.damage(s0));
            if (s0[jh2_slot::mu] < 0 && law.pressure(s0) <= p_min + 1e-9 * T)
              ++cutoff;
          }
        if (has_plastic && law.equivalent_plastic_strain(s1) > eps_p)
          ++flowing;
      }
    c.f_elastic = static_cast<double>(elastic) / n;
    c.f_plastic = static_cast<double>(plastic) / n;
    c.f_failed  = static_cast<double>(failed) / n;
    c.f_cutoff  = static_cast<double>(cutoff) / n;
    c.f_flowing = static_cast<double>(flowing) / n;
  }

  void
  summarise(Case &c, const std::size_t n)
  {
    std::vector<double> rates;
    for (const double t : c.times)
      rates.push_back(n / t);
    std::sort(rates.begin(), rates.end());
    const std::size_t m = rates.size();
    c.median = m % 2 == 1 ? rates[m / 2] : 0.5 * (rates[m / 2 - 1] + rates[m / 2]);
    c.min    = rates.front();
    c.max    = rates.back();
    c.checksum = 0;
    for (const double v : c.work)
      c.checksum += v;
  }

  std::string
  sig3(double x)
  {
    std::ostringstream s;
    s << std::setprecision(3) << x;
    return s.str();
  }

  std::string
  fixed(double x, int digits)
  {
    std::ostringstream s;
    s << std::fixed << std::setprecision(digits) << x;
    return s.str();
  }

  std::string
  percent(double f)
  {
    return fixed(100 * f, 1) + " %";
  }

  /// Bytes streamed per update: state read and written, plus the increment or the two gradients.
  std::size_t
  stream_bytes(const Case &c)
  {
    return 2 * c.law->n_state() * sizeof(double) + (c.objective ? 2 * sizeof(Matrix3) : sizeof(Increment));
  }

  void
  print_markdown(std::ostream &out, const std::vector<Case> &cases, const Options &o)
  {
    out << "\n| case | state [B/point] | streamed [B/update] | updates / s: median (min-max) | ns / update "
        << "| elastic | plastic (D < 1) | failed (D = 1) | at tension cut-off | flowing in the step | redone/disturbed |\n"
        << "|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (const auto &c : cases)
      {
        const bool jh2 = c.model == "jh2";
        const bool plastic_law = c.model != "elastic";
        out << "| " << c.label << " | " << c.law->n_state() * sizeof(double) << " | " << stream_bytes(c) << " | "
            << sig3(c.median) << " (" << sig3(c.min) << "-" << sig3(c.max) << ") | " << fixed(1e9 / c.median, 1)
            << " | " << percent(c.f_elastic) << " | " << (plastic_law ? percent(c.f_plastic) : "-") << " | "
            << (jh2 ? percent(c.f_failed) : "-") << " | " << (jh2 ? percent(c.f_cutoff) : "-") << " | "
            << (plastic_law ? percent(c.f_flowing) : "-") << " | " << c.redone << "/" << c.disturbed << " |\n";
      }
    out << "\n" << o.points << " points, median (min-max) over " << o.repeats
        << " sweeps. elastic / plastic / failed / at cut-off: regimes of the preloaded states "
           "(eps_p = 0; eps_p > 0 and D < 1; D = 1; P = -T (1 - D)); flowing: points whose timed step "
           "increases eps_p. redone/disturbed: sweeps discarded because other processes used more than "
        << o.max_others << " of a core, and sweeps kept although they did (retries exhausted).\n";

    // Cost of the objective update: per-update time with it minus without.
    out << "\n| law | bare [ns/update] | + Hughes-Winget [ns/update] | objective update [ns] | share of the objective step |\n"
        << "|---|---|---|---|---|\n";
    for (const auto &c : cases)
      {
        if (!c.objective)
          continue;
        for (const auto &b : cases)
          if (!b.objective && b.model == c.model && b.set == c.set)
            {
              const double tb = 1e9 / b.median, to = 1e9 / c.median;
              out << "| " << b.label << " | " << fixed(tb, 1) << " | " << fixed(to, 1) << " | " << fixed(to - tb, 1)
                  << " | " << fixed(100 * (to - tb) / to, 0) << " % |\n";
            }
      }
    out << "\nchecksums (sum of all state doubles after the last sweep):";
    for (const auto &c : cases)
      out << "\n  " << c.label << ": " << std::setprecision(12) << c.checksum;
    out << "\n";
  }

  void
  write_csv(const std::string &file, const std::vector<Case> &cases, const Options &o)
  {
    std::ofstream out(file);
    if (!out)
      throw std::runtime_error("cannot write " + file);
    out << std::setprecision(10)
        << "case,model,parameter_set,objective,points,repeats,n_state,state_bytes,streamed_bytes,updates_per_s_median,"
           "updates_per_s_min,updates_per_s_max,ns_per_update_median,redone,disturbed,fraction_elastic,"
           "fraction_plastic,fraction_failed,fraction_cutoff,fraction_flowing,checksum\n";
    for (const auto &c : cases)
      out << '"' << c.label << "\"," << c.model << "," << c.set << "," << (c.objective ? "hughes-winget" : "none")
          << "," << o.points << "," << o.repeats << "," << c.law->n_state() << ","
          << c.law->n_state() * sizeof(double) << "," << stream_bytes(c) << "," << c.median << "," << c.min << ","
          << c.max << "," << 1e9 / c.median << "," << c.redone << "," << c.disturbed << "," << c.f_elastic << ","
          << c.f_plastic << "," << c.f_failed << "," << c.f_cutoff << "," << c.f_flowing << "," << c.checksum
          << "\n";
  }
} // namespace

int
main(int argc, char **argv)
{
  Options o;
  try
    {
      o = parse_options(argc, argv);
    }
  catch (const std::exception &e)
    {
      if (*e.what())
        std::cerr << "bench_material_point: " << e.what() << "\n";
      std::cerr << "usage: bench_material_point [--points 1000000] [--repeats 5] [--seed 1] [--max-others 0.3]\n"
                   "                            [--retries 100] [--csv FILE]\n";
      return *e.what() ? 1 : 0;
    }

  try
    {
      const std::time_t now = std::time(nullptr);
      char              date[64];
      std::strftime(date, sizeof(date), "%Y-%m-%d %H:%M:%S UTC", std::gmtime(&now));
      std::cout << "# bench_material_point, " << date << "\n"
                << "points " << o.points << ", repeats " << o.repeats << ", seed " << o.seed << ", dt " << dt
                << " s, one thread\n";
#if defined(__OPTIMIZE__) && defined(NDEBUG)
      std::cout << "build: optimised, NDEBUG";
#else
      std::cout << "build: WARNING not optimised or assertions on";
#endif
#ifdef __VERSION__
      std::cout << ", compiler " << __VERSION__;
#endif
      std::cout << "\n";

      const double t_kin = wall_seconds();
      const Kinematics k = make_kinematics(o.points, o.seed);
      std::cout << "kinematics: " << fixed(wall_seconds() - t_kin, 1) << " s\n";

      const std::map<std::string, double> elastic_parameters{
        {"density", 7830}, {"youngs_modulus", 200e9}, {"poisson_ratio", 0.29}};
      struct Law
      {
        std::string model, set, label;
      };
      const std::vector<Law> laws{{"elastic", "", "elastic (steel: E 200 GPa, nu 0.29)"},
                                  {"jh2", "aluminium_nitride", "JH-2 aluminium_nitride"},
                                  {"jh2", "boron_carbide", "JH-2 boron_carbide"},
                                  {"johnson-cook", "steel_4340", "Johnson-Cook steel_4340"}};
      std::vector<std::vector<double>> preloaded(laws.size());
      std::vector<Case>                cases;
      cases.reserve(2 * laws.size());
      for (std::size_t l = 0; l < laws.size(); ++l)
        {
          std::shared_ptr<Material> law =
            laws[l].model == "elastic" ? create_material("elastic", elastic_parameters)
                                       : create_material(laws[l].model, {}, laws[l].set);
          const double t0 = wall_seconds();
          preloaded[l]    = preload(*law, k);
          std::cout << "preload " << laws[l].label << ": " << fixed(wall_seconds() - t0, 1) << " s\n";
          for (const bool objective : {false, true})
            {
              Case c;
              c.label     = laws[l].label + (objective ? " + Hughes-Winget" : "");
              c.model     = laws[l].model;
              c.set       = laws[l].set;
              c.objective = objective;
              c.law       = law;
              c.preloaded = &preloaded[l];
              c.work.resize(preloaded[l].size());
              cases.push_back(std::move(c));
            }
        }

      // Warm-up sweep of every case, then the repeats, cases in turn.
      for (auto &c : cases)
        timed_sweep(c, k);
      for (unsigned int r = 0; r < o.repeats; ++r)
        for (auto &c : cases)
          {
            Timed t = timed_sweep(c, k);
            for (unsigned int attempt = 0; t.others > o.max_others && attempt < o.retries; ++attempt)
              {
                ++c.redone;
                usleep(250000); // let the other load pass
                t = timed_sweep(c, k);
              }
            if (t.others > o.max_others)
              ++c.disturbed;
            c.times.push_back(t.time);
          }
      for (auto &c : cases)
        {
          summarise(c, o.points);
          classify(c);
        }
      print_markdown(std::cout, cases, o);
      if (!o.csv.empty())
        write_csv(o.csv, cases, o);
    }
  catch (const std::exception &e)
    {
      std::cerr << "bench_material_point: " << e.what() << "\n";
      return 1;
    }
  return 0;
}
