// bench_pd_throughput: throughput of the peridynamic core (issue: "Throughput of correspondence +
// JH-2 + damage on a problem of at least 10 million bonds, in family-bond evaluations per second
// per core. Target: at least 5e7. Report bytes of per-bond storage (target at most 16) and peak
// memory per bond").
//
// Problem: a cube of n^3 particles (--particles-per-side 48: 110,592 particles, 12.5 million
// bonds; 44^3 gives only 9.6 million because surface families are truncated), lattice spacing
// dx = 1 mm (--dx), one body, non-ordinary state-based correspondence with JH-2
// (aluminium_nitride), constant influence, partial volumes, the default Silling stabilisation,
// delta = 3.015 dx, damage-driven bond breaking (D >= 1 at either end), contact at its defaults
// (on), lattice order of fill_box (--order morton: Morton order with cells of dx). No supports.
// At t = 0 the particles get the affine velocity field v = rate (S + c_v I) (x - centre), S the
// simple shear e_x (x) e_y (with spin), c_v the volumetric part (--volumetric; < 0 compression).
// With the defaults (rate 3e4 /s, c_v = -0.4, 50 steps of 27 ns, i.e. 8e-4 shear strain per
// step) the law does real work: the body is elastic for about 20 steps, then JH-2 yields and
// fails first where the free surfaces release the pressure, later also in the compressed
// interior (partial damage); bonds break and shape tensors are rebuilt. An affine field over
// the whole body drives all interior particles alike, so the regimes change in bursts (--trace
// prints them after every step).
//
// Method (docs/performance.md, "Peridynamic core"):
//  - one repeat = a fresh PeridynamicSystem (construction and VelocityVerlet::initialise not
//    timed), then --steps calls of VelocityVerlet::step(0.5 * stable_time_step()), each step
//    timed by steady_clock; the repeat's time is the sum over its steps (the untimed work
//    between steps is only the count of intact bonds);
//  - a step is everything the driver's step does: kicks, drift, the correspondence kinematics
//    (shape tensor rebuilds, F and its rate, the Hughes-Winget objective update of JH-2, P K^-1),
//    the force gather with stabilisation, contact, bond breaking, energies, finiteness check;
//  - throughput = stored bonds (both ends, Families::n_bonds(), intact or not) x steps / time,
//    median (min-max) over --repeats repeats; also per intact bond (the loops skip broken
//    bonds at the cost of the state-byte test);
//  - machine load: CPU time of other processes during each repeat (/proc/stat minus this
//    process, bench/machine_load.h) as a fraction of a core; a repeat above --max-others is
//    redone after 1 s (at most --retries times; counted as redone / disturbed);
//  - memory: bytes per bond of the layout (PeridynamicSystem::bytes_per_bond), peak RSS of the
//    process (getrusage ru_maxrss, construction included) per stored bond, and the resident
//    size while stepping (VmRSS) per bond;
//  - regimes at the end of the last repeat: particles yielded (eps_p > 0), damaged by the law
//    (D > 0, and 0 < D < 1), failed (D >= 1), with local damage phi > 0, fragments, broken bonds;
//  - also: the rate per CPU second of this process (robust to time slicing on a loaded node).
//
// Usage: bench_pd_throughput [--particles-per-side 48] [--steps 50] [--repeats 3]
//                            [--rate 3e4] [--volumetric -0.4] [--order lattice|morton]
//                            [--dx 1e-3] [--max-others 0.3] [--retries 3] [--trace]
//                            [--fracture-energy G_c]  (Foster's energy criterion too, issue 13)
#include "machine_load.h"

#include <shard/materials/material_library.h>
#include <shard/pd/system.h>
#include <shard/time/velocity_verlet.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <limits>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <sys/resource.h>
#include <unistd.h>

using namespace shard;
using Eigen::Matrix3d;
using Eigen::Vector3d;

namespace
{
  constexpr double horizon = 3.015; // delta / dx

  struct Options
  {
    unsigned int side       = 48;
    double       dx         = 1e-3; // lattice spacing [m]
    unsigned int steps      = 50;
    unsigned int repeats    = 3;
    double       rate       = 3e4;  // [1/s]
    double       volumetric = -0.4; // c_v
    bool         morton     = false;
    double       max_others = 0.3; // fraction of a core
    unsigned int retries    = 3;
    bool         trace      = false; // regimes after every step (untimed; slow)
    double       fracture_energy = 0; // G_c of the energy criterion as well (issue 13); 0 = none [J/m^2]
  };

  Options
  parse_options(int argc, char **argv)
  {
    Options o;
    for (int k = 1; k < argc; ++k)
      {
        const std::string name = argv[k];
        const auto        value = [&]() -> std::string {
          if (k + 1 == argc)
            throw std::invalid_argument("option " + name + " expects a value");
          return argv[++k];
        };
        if (name == "--particles-per-side")
          o.side = static_cast<unsigned int>(std::stoul(value()));
        else if (name == "--steps")
          o.steps = static_cast<unsigned int>(std::stoul(value()));
        else if (name == "--repeats")
          o.repeats = static_cast<unsigned int>(std::stoul(value()));
        else if (name == "--dx")
          o.dx = std::stod(value());
        else if (name == "--rate")
          o.rate = std::stod(value());
        else if (name == "--volumetric")
          o.volumetric = std::stod(value());
        else if (name == "--order")
          {
            const std::string v = value();
            if (v != "lattice" && v != "morton")
              throw std::invalid_argument("--order takes lattice or morton");
            o.morton = v == "morton";
          }
        else if (name == "--max-others")
          o.max_others = std::stod(value());
        else if (name == "--retries")
          o.retries = static_cast<unsigned int>(std::stoul(value()));
        else if (name == "--fracture-energy")
          o.fracture_energy = std::stod(value());
        else if (name == "--trace")
          o.trace = true;
        else if (name == "--help" || name == "-h")
          throw std::invalid_argument("");
        else
          throw std::invalid_argument("unknown option '" + name + "'");
      }
    if (o.side < 4)
      throw std::invalid_argument("--particles-per-side must be at least 4");
    if (o.steps < 1 || o.repeats < 1)
      throw std::invalid_argument("--steps and --repeats must be at least 1");
    return o;
  }

  double
  now()
  {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
  }

  /// Peak resident set of this process [bytes].
  double
  peak_rss_bytes()
  {
    rusage r{};
    getrusage(RUSAGE_SELF, &r);
    return 1024.0 * static_cast<double>(r.ru_maxrss); // Linux: kilobytes
  }

  std::string
  sig3(const double x)
  {
    std::ostringstream s;
    s << std::setprecision(3) << x;
    return s.str();
  }

  std::string
  fixed(const double x, const int digits)
  {
    std::ostringstream s;
    s << std::fixed << std::setprecision(digits) << x;
    return s.str();
  }

  std::string
  percent(const double f)
  {
    return fixed(100 * f, 1) + " %";
  }

  double
  median(std::vector<double> x)
  {
    std::sort(x.begin(), x.end());
    const std::size_t m = x.size();
    return m % 2 ? x[m / 2] : 0.5 * (x[m / 2 - 1] + x[m / 2]);
  }

  std::unique_ptr<pd::PeridynamicSystem>
  make_system(const Options &o, const std::shared_ptr<const materials::Material> &law)
  {
    const double L = o.side * o.dx;
    pd::Particles particles;
    pd::fill_box(particles, Vector3d::Zero(), Vector3d(L, L, L), o.dx, 0, 1);
    if (o.morton)
      particles.permute(pd::morton_order(particles, o.dx));
    pd::Settings settings;
    settings.dimension = 3;
    settings.dx        = o.dx;
    settings.delta     = horizon * o.dx;
    pd::MaterialModel model;
    model.id                     = 1;
    model.force_model            = "correspondence";
    model.law                    = law;
    model.stabilisation          = pd::Stabilisation::silling;
    model.breaking.damage_driven = true;
    if (o.fracture_energy > 0)
      model.breaking.critical_energy = pd::critical_bond_energy(o.fracture_energy, settings);
    auto system = std::make_unique<pd::PeridynamicSystem>(std::move(particles), settings,
                                                          std::vector<pd::MaterialModel>{model});
    // v = rate (S + c_v I) (x - centre), S = e_x (x) e_y.
    Matrix3d G = o.volumetric * Matrix3d::Identity();
    G(0, 1) += 1.0;
    G *= o.rate;
    const Vector3d centre(0.5 * L, 0.5 * L, 0.5 * L);
    for (std::size_t i = 0; i < system->size(); ++i)
      {
        const Vector3d v = G * (system->particles().position(i) - centre);
        for (int d = 0; d < 3; ++d)
          system->v[d][i] = v[d];
      }
    return system;
  }

  std::size_t
  intact_bonds(const pd::PeridynamicSystem &s)
  {
    std::size_t n = 0;
    for (const auto b : s.families().bond_state)
      n += b;
    return n;
  }

  struct Repeat
  {
    double              seconds = 0;   ///< stepping only
    double              others  = 0;   ///< CPU of other processes / wall time [cores]
    double              own_cpu = 0;   ///< CPU seconds of this process over the repeat's steps
    double              intact_evaluations = 0; ///< sum over steps of the intact bonds at the step's start
    std::vector<double> step_seconds;
  };

  struct EndState
  {
    std::size_t particles = 0, bonds = 0, broken = 0, fragments = 0;
    double      yielded = 0, damaged = 0, failed = 0, phi_positive = 0;
    double      p_min = 0, p_max = 0, eps_p_max = 0;
    double      dt = 0, time = 0;
  };

  EndState
  end_state(const pd::PeridynamicSystem &s, const double dt, const double time)
  {
    EndState e;
    e.particles = s.size();
    const pd::Totals t = s.totals();
    e.bonds            = t.bonds;
    e.broken           = t.broken_bonds;
    e.fragments        = t.fragments;
    e.phi_positive     = t.damaged_fraction;
    e.p_min            = std::numeric_limits<double>::max();
    e.p_max            = -std::numeric_limits<double>::max();
    std::size_t yielded = 0, damaged = 0, failed = 0;
    for (std::size_t i = 0; i < s.size(); ++i)
      {
        const double eps_p = s.plastic_strain(i), D = s.material_damage(i);
        yielded += eps_p > 0;
        damaged += D > 0;
        failed += D >= 1;
        e.eps_p_max = std::max(e.eps_p_max, eps_p);
        if (!s.is_fragment(i))
          {
            e.p_min = std::min(e.p_min, s.pressure(i));
            e.p_max = std::max(e.p_max, s.pressure(i));
          }
      }
    const double n = static_cast<double>(s.size());
    e.yielded      = yielded / n;
    e.damaged      = damaged / n;
    e.failed       = failed / n;
    e.dt           = dt;
    e.time         = time;
    return e;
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
        std::cerr << "bench_pd_throughput: " << e.what() << "\n";
      std::cerr << "usage: bench_pd_throughput [--particles-per-side 48] [--steps 50] [--repeats 3] [--rate 3e4]\n"
                   "                           [--volumetric -0.4] [--order lattice|morton] [--max-others 0.3]\n"
                   "                           [--retries 3] [--dx 1e-3] [--trace] [--fracture-energy G_c]\n";
      return *e.what() ? 1 : 0;
    }

  try
    {
      const std::time_t wall = std::time(nullptr);
      char              date[64];
      std::strftime(date, sizeof(date), "%Y-%m-%d %H:%M:%S UTC", std::gmtime(&wall));
      std::cout << "# bench_pd_throughput, " << date << "\n"
                << "cube " << o.side << "^3 particles, dx " << o.dx * 1e3 << " mm, delta " << horizon
                << " dx, " << (o.morton ? "Morton" : "lattice (fill_box)") << " order; JH-2 aluminium_nitride, "
                << "correspondence, Silling stabilisation, damage-driven breaking, contact on\n"
                << "v = rate (e_x (x) e_y + " << o.volumetric << " I) (x - centre), rate " << o.rate << " /s; "
                << o.steps << " steps x " << o.repeats << " repeats, dt = 0.5 x stable, one thread\n";
#if defined(__OPTIMIZE__) && defined(NDEBUG)
      std::cout << "build: optimised, NDEBUG";
#else
      std::cout << "build: WARNING not optimised or assertions on";
#endif
#ifdef __VERSION__
      std::cout << ", compiler " << __VERSION__;
#endif
      std::cout << "\n";

      const std::shared_ptr<const materials::Material> law =
        materials::create_material("jh2", {}, "aluminium_nitride");

      std::vector<Repeat> repeats;
      unsigned int        redone = 0, disturbed = 0;
      double              setup_seconds = 0, stepping_rss = 0;
      EndState            last;
      std::size_t         bonds = 0, particles = 0;
      for (unsigned int r = 0; r < o.repeats; ++r)
        for (unsigned int attempt = 0;; ++attempt)
          {
            const double t_setup = now();
            auto         system  = make_system(o, law);
            time::VelocityVerlet stepper(*system);
            stepper.initialise(0.0);
            const double dt = 0.5 * system->stable_time_step();
            setup_seconds   = now() - t_setup;
            bonds           = system->families().n_bonds();
            particles       = system->size();

            Repeat       rep;
            const double busy0 = shard::bench::node_busy_seconds(), own0 = shard::bench::own_cpu_seconds();
            const double wall0 = now();
            for (unsigned int s = 0; s < o.steps; ++s)
              {
                rep.intact_evaluations += static_cast<double>(intact_bonds(*system));
                const double t0 = now();
                stepper.step(dt);
                const double t1 = now() - t0;
                rep.step_seconds.push_back(t1);
                rep.seconds += t1;
                if (o.trace)
                  {
                    const EndState e = end_state(*system, dt, stepper.time());
                    std::cout << "  step " << s + 1 << ": " << fixed(1e3 * t1, 1) << " ms, yielded "
                              << percent(e.yielded) << ", D > 0 " << percent(e.damaged) << ", 0 < D < 1 " << percent(e.damaged - e.failed) << ", D >= 1 "
                              << percent(e.failed) << ", broken bonds "
                              << percent(static_cast<double>(e.broken) / e.bonds) << ", P " << sig3(e.p_min / 1e9)
                              << " to " << sig3(e.p_max / 1e9) << " GPa\n";
                  }
              }
            const double elapsed = now() - wall0;
            const double own     = shard::bench::own_cpu_seconds() - own0;
            const double busy    = shard::bench::node_busy_seconds() - busy0;
            rep.others           = std::max(0.0, busy - own) / elapsed;
            rep.own_cpu          = own;
            stepping_rss         = shard::bench::resident_set_bytes();

            std::cout << "repeat " << r + 1 << (attempt ? " (redo " + std::to_string(attempt) + ")" : std::string())
                      << ": setup " << fixed(setup_seconds, 2) << " s, stepping " << fixed(rep.seconds, 3) << " s ("
                      << fixed(1e3 * rep.seconds / o.steps, 1) << " ms/step), "
                      << sig3(static_cast<double>(bonds) * o.steps / rep.seconds) << " bond evaluations/s, others "
                      << fixed(rep.others, 2) << " core, own CPU / wall " << fixed(own / elapsed, 2) << "\n"
                      << std::flush;
            if (rep.others > o.max_others && attempt < o.retries)
              {
                ++redone;
                system.reset();
                usleep(1000000); // let the other load pass
                continue;
              }
            if (rep.others > o.max_others)
              ++disturbed;
            if (r + 1 == o.repeats)
              last = end_state(*system, dt, stepper.time());
            repeats.push_back(std::move(rep));
            break;
          }

      // Summary.
      std::vector<double> rate, rate_intact, rate_cpu, per_step, others, all_steps;
      for (const auto &rep : repeats)
        {
          rate.push_back(static_cast<double>(bonds) * o.steps / rep.seconds);
          rate_intact.push_back(rep.intact_evaluations / rep.seconds);
          rate_cpu.push_back(static_cast<double>(bonds) * o.steps / rep.own_cpu);
          per_step.push_back(rep.seconds / o.steps);
          others.push_back(rep.others);
          all_steps.insert(all_steps.end(), rep.step_seconds.begin(), rep.step_seconds.end());
        }
      const double peak = peak_rss_bytes();
      const auto   minmax = [](const std::vector<double> &x) {
        return " (" + sig3(*std::min_element(x.begin(), x.end())) + "-" + sig3(*std::max_element(x.begin(), x.end())) +
               ")";
      };
      // Cost of the first and last steps of the last repeat (bonds break during the run).
      const auto  &steps_last = repeats.back().step_seconds;
      const std::size_t k     = std::min<std::size_t>(5, steps_last.size());
      double       first = 0, final_ = 0;
      for (std::size_t s = 0; s < k; ++s)
        first += steps_last[s] / k, final_ += steps_last[steps_last.size() - k + s] / k;

      std::cout << "\n| quantity | value |\n|---|---|\n"
                << "| particles | " << particles << " |\n"
                << "| bonds (stored, both ends) | " << bonds << " (" << fixed(static_cast<double>(bonds) / particles, 1)
                << " per particle) |\n"
                << "| steps x repeats | " << o.steps << " x " << repeats.size() << " |\n"
                << "| dt (0.5 x stable) | " << sig3(last.dt) << " s (run to t = " << sig3(last.time) << " s) |\n"
                << "| seconds per step: median (min-max) over repeats | " << sig3(median(per_step)) << minmax(per_step)
                << " |\n"
                << "| seconds per step: median over all steps | " << sig3(median(all_steps)) << " |\n"
                << "| ms per step, first / last " << k << " steps of the last repeat | " << fixed(1e3 * first, 1)
                << " / " << fixed(1e3 * final_, 1) << " |\n"
                << "| **bond evaluations / s** (stored bonds x steps / s): median (min-max) | **"
                << sig3(median(rate)) << "**" << minmax(rate) << " |\n"
                << "| intact-bond evaluations / s: median (min-max) | " << sig3(median(rate_intact))
                << minmax(rate_intact) << " |\n"
                << "| bond evaluations per CPU second of this process (untimed counting included) | "
                << sig3(median(rate_cpu)) << minmax(rate_cpu) << " |\n"
                << "| ns per stored bond and step | " << fixed(1e9 / median(rate), 2) << " |\n"
                << "| setup (construction + initialise + stable step) | " << fixed(setup_seconds, 2) << " s |\n"
                << "| **bytes per bond of the layout** (PeridynamicSystem::bytes_per_bond) | **"
                << pd::PeridynamicSystem::bytes_per_bond << "** |\n"
                << "| **peak RSS / bond** (ru_maxrss, whole process) | **" << fixed(peak / bonds, 1) << " B** ("
                << fixed(peak / 1048576.0, 1) << " MiB) |\n"
                << "| RSS while stepping / bond (VmRSS after the last repeat) | " << fixed(stepping_rss / bonds, 1)
                << " B (" << fixed(stepping_rss / 1048576.0, 1) << " MiB) |\n"
                << "| machine load: other processes, median (min-max) [cores] | " << fixed(median(others), 2) << " ("
                << fixed(*std::min_element(others.begin(), others.end()), 2) << "-"
                << fixed(*std::max_element(others.begin(), others.end()), 2) << ") |\n"
                << "| redone / disturbed repeats (others > " << o.max_others << " core) | " << redone << " / "
                << disturbed << " |\n"
                << "\nEnd of the last repeat:\n\n| regime | fraction |\n|---|---|\n"
                << "| particles yielded (JH-2 eps_p > 0) | " << percent(last.yielded) << " |\n"
                << "| particles with law damage D > 0 | " << percent(last.damaged) << " |\n"
                << "| particles partially damaged (0 < D < 1) | " << percent(last.damaged - last.failed) << " |\n"
                << "| particles failed (D >= 1) | " << percent(last.failed) << " |\n"
                << "| particles with local damage phi > 0 | " << percent(last.phi_positive) << " |\n"
                << "| fragments | " << last.fragments << " |\n"
                << "| bonds broken | " << percent(static_cast<double>(last.broken) / last.bonds) << " (" << last.broken
                << ") |\n"
                << "| pressure range (non-fragments) | " << sig3(last.p_min / 1e9) << " to " << sig3(last.p_max / 1e9)
                << " GPa |\n"
                << "| max eps_p | " << sig3(last.eps_p_max) << " |\n";
      if (bonds < 10000000)
        std::cout << "\nWARNING: fewer than 10 million bonds (the issue's problem size); use --particles-per-side 48\n";
    }
  catch (const std::exception &e)
    {
      std::cerr << "bench_pd_throughput: " << e.what() << "\n";
      return 1;
    }
  return 0;
}
