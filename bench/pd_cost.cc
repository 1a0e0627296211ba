// bench_pd_cost: the cost model of the partition's balance (PeridynamicSystem::cost, issue 14
// item 1): the time of a step per particle as a + b (intact bonds per particle) + c (broken bonds
// per particle), so that a particle weighs a / b bonds and a broken bond c / b.
//
// Method: a cube of n^3 particles (--particles-per-side 24), dx 1 mm, one body, contact on, no
// supports, a small affine velocity (shear and compression at --rate 1e3 /s: the law does elastic
// work, nothing breaks); for each force model (correspondence + JH-2 aluminium_nitride with
// Silling stabilisation, as the examples; PMB with the micromodulus of its K) three systems:
// horizon 2.015 dx and 3.015 dx intact (two bond counts per particle: b and a from the two), and
// 3.015 dx with every other bond broken at the start (a hash of the pair; c from the third). Each
// system takes --steps steps of VelocityVerlet (0.5 x stable step) after an untimed first one
// (the shape tensors' rebuild of the broken case), --repeats times interleaved; the median of each
// is used. One thread, no MPI. Output: the times, a, b, c and the ratios.
#include <shard/materials/material_library.h>
#include <shard/pd/system.h>
#include <shard/time/velocity_verlet.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

using namespace shard;
using Eigen::Matrix3d;
using Eigen::Vector3d;

namespace
{
  double
  median(std::vector<double> x)
  {
    std::sort(x.begin(), x.end());
    const std::size_t m = x.size();
    return m % 2 ? x[m / 2] : 0.5 * (x[m / 2 - 1] + x[m / 2]);
  }

  struct Case
  {
    double horizon = 3.015;
    bool   half_broken = false;
  };

  /// Seconds per particle and step, and intact and broken bonds per particle.
  struct Sample
  {
    double seconds = 0, intact = 0, broken = 0;
  };

  Sample
  run(const bool pmb, const Case &c, const int side, const int steps)
  {
    const double  dx = 1e-3, L = side * dx;
    pd::Particles particles;
    pd::fill_box(particles, Vector3d::Zero(), Vector3d(L, L, L), dx, 0, 1);
    particles.permute(pd::morton_order(particles, dx));
    pd::Settings settings;
    settings.dx    = dx;
    settings.delta = c.horizon * dx;
    const std::shared_ptr<const materials::Material> law = materials::create_material("jh2", {}, "aluminium_nitride");
    pd::MaterialModel model;
    model.law = law;
    if (pmb)
      {
        model.force_model      = "pmb";
        model.pmb.micromodulus = 18 * 200e9 / (M_PI * std::pow(settings.delta, 4));
        model.pmb.s00          = 1.0; // no breaking
      }
    pd::PeridynamicSystem s(std::move(particles), settings, {model});
    if (c.half_broken)
      s.break_bonds([&](const std::size_t i, const std::size_t j) {
        const std::uint64_t a = std::min(i, j), b = std::max(i, j);
        return ((a * 0x9E3779B97F4A7C15ull) ^ (b * 0xC2B2AE3D27D4EB4Full)) >> 63 == 0;
      });
    Matrix3d G = -0.4 * Matrix3d::Identity();
    G(0, 1) += 1.0;
    G *= 1e3;
    for (std::size_t i = 0; i < s.size(); ++i)
      {
        const Vector3d v = G * (s.particles().position(i) - Vector3d(0.5 * L, 0.5 * L, 0.5 * L));
        for (int d = 0; d < 3; ++d)
          s.v[d][i] = v[d];
      }
    time::VelocityVerlet integrator(s);
    integrator.initialise(0.0);
    const double dt = 0.5 * s.stable_time_step();
    integrator.step(dt);
    const auto start = std::chrono::steady_clock::now();
    for (int k = 0; k < steps; ++k)
      integrator.step(dt);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const auto   t       = s.totals();
    const double n       = static_cast<double>(s.size());
    return {seconds / (n * steps), (t.bonds - t.broken_bonds) / n, t.broken_bonds / n};
  }
} // namespace

int
main(int argc, char **argv)
{
  int side = 24, steps = 20, repeats = 5;
  for (int k = 1; k + 1 < argc; k += 2)
    {
      const std::string name = argv[k];
      const int         value = std::atoi(argv[k + 1]);
      if (name == "--particles-per-side")
        side = value;
      else if (name == "--steps")
        steps = value;
      else if (name == "--repeats")
        repeats = value;
      else
        {
          std::cerr << "usage: bench_pd_cost [--particles-per-side 24] [--steps 20] [--repeats 5]\n";
          return 1;
        }
    }
  if (side < 8 || steps < 1 || repeats < 1)
    {
      std::cerr << "bench_pd_cost: --particles-per-side >= 8, --steps and --repeats >= 1\n";
      return 1;
    }
  std::cout << "# bench_pd_cost: cube " << side << "^3, " << steps << " steps, median of " << repeats
            << " interleaved repeats, one thread\n";
  const Case cases[3] = {{2.015, false}, {3.015, false}, {3.015, true}};
  for (const bool pmb : {false, true})
    {
      std::vector<double> seconds[3];
      Sample              last[3];
      for (int r = 0; r < repeats; ++r)
        for (int k = 0; k < 3; ++k)
          {
            last[k] = run(pmb, cases[k], side, steps);
            seconds[k].push_back(last[k].seconds);
          }
      double t[3];
      for (int k = 0; k < 3; ++k)
        {
          t[k] = median(seconds[k]);
          std::cout << (pmb ? "pmb           " : "correspondence") << " horizon " << cases[k].horizon << " dx"
                    << (cases[k].half_broken ? ", half the bonds broken" : "") << ": " << t[k] * 1e9
                    << " ns per particle-step, " << last[k].intact << " intact and " << last[k].broken
                    << " broken bonds per particle\n";
        }
      // t = a + b intact + c broken.
      const double b = (t[1] - t[0]) / (last[1].intact - last[0].intact);
      const double a = t[0] - b * last[0].intact;
      const double c = (t[2] - a - b * last[2].intact) / last[2].broken;
      std::cout << (pmb ? "pmb           " : "correspondence") << " fit: particle " << a * 1e9 << " ns, intact bond "
                << b * 1e9 << " ns, broken bond " << c * 1e9 << " ns: particle = " << a / b
                << " intact bonds, broken bond = " << c / b << " intact bonds\n";
    }
  return 0;
}
