// The peridynamic system on several MPI ranks (pd/halo.h) against the same system on one rank:
// every rank runs the one-rank reference itself (no communicator) and the decomposed system on
// MPI_COMM_WORLD; after the steps the owned particle states are gathered to rank 0 by global
// index and compared (target 1e-10 relative; the owned particles are expected to agree bit for
// bit, as their families are summed in the same order with current ghost data). Cases: a
// stabilised correspondence block with a velocity perturbation and a velocity support, the
// same with bond breaking, and PMB blocks with breaking, particle contact between two bodies and
// a free rigid sphere. Under one rank the test runs the same comparison trivially.
#include <shard/materials/linear_elastic.h>
#include <shard/pd/halo.h>
#include <shard/pd/partition.h>
#include <shard/pd/system.h>
#include <shard/time/velocity_verlet.h>

#include <gtest/gtest.h>
#include <mpi.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <cstdio>
#include <numeric>
#include <functional>
#include <memory>

using namespace shard;
using namespace shard::pd;
using Eigen::Vector3d;

namespace
{
  constexpr double dx = 1e-3;

  std::shared_ptr<const materials::Material>
  elastic()
  {
    materials::ElasticParameters e;
    e.density       = 2500;
    e.bulk_modulus  = 100e9;
    e.shear_modulus = 60e9;
    return std::make_shared<materials::LinearElastic>(e);
  }

  struct Problem
  {
    Particles                      particles;
    Settings                       settings;
    std::vector<MaterialModel>     models;
    std::vector<RigidBody>         rigid;
    std::vector<ParticleCondition> conditions;
    /// Initial velocity per reference position, scaled by `speed`.
    std::function<Vector3d(const Vector3d &)> velocity;
    double                                    speed_factor = 0.2; ///< max displacement / delta over the run
  };

  struct Result
  {
    std::size_t n_global = 0;
    double      max_relative = 0; ///< of u, v, f (each relative to its largest magnitude)
    double      energy_relative = 0;
    double      rigid_relative  = 0;
    unsigned long broken_serial = 0, broken_parallel = 0;
    double        contact_energy = 0; ///< particle and rigid contact energy at the end (one rank)
    double        peak_rigid_force = 0;
    unsigned long contact_ghosts   = 0; ///< largest over the ranks, at the end
    unsigned long repartitions_serial = 0, repartitions_parallel = 0, migrated = 0;
    PeridynamicSystem::Balance balance;  ///< of the decomposed system
    double imbalance_bound = 1; ///< 1 + p (largest particle cost) / total cost, at the end
  };

  /// One rank: the whole set in Morton order. Decomposed: every rank gives every p-th particle
  /// (numbered by its index) to morton_partition, which must hand each rank its range of the same
  /// Morton order (compare() matches the global indices against the one-rank numbering).
  std::unique_ptr<PeridynamicSystem>
  make(const Problem &pr, const MPI_Comm comm)
  {
    Particles p = pr.particles;
    if (comm == MPI_COMM_NULL)
      p.permute(morton_order(p, pr.settings.delta));
    else
      {
        int rank = 0, size = 1;
        MPI_Comm_rank(comm, &rank);
        MPI_Comm_size(comm, &size);
        Particles                 share;
        std::vector<std::int64_t> ids;
        for (std::size_t i = rank; i < p.size(); i += size)
          {
            share.add(p.position(i), p.volume[i], p.body[i], p.material[i]);
            ids.push_back(static_cast<std::int64_t>(i));
          }
        p = morton_partition(comm, share, ids, pr.settings.delta).particles;
      }
    return std::make_unique<PeridynamicSystem>(std::move(p), pr.settings, pr.models, pr.rigid, pr.conditions, comm);
  }

  /// The largest difference of the owned particles' u, v, f (each relative to the one-rank
  /// system's largest magnitude) of a decomposed system against the one-rank system, matched by
  /// global index (every particle owned exactly once); on every rank (collective).
  double
  state_difference(const PeridynamicSystem &one, const PeridynamicSystem &decomposed)
  {
    const PeridynamicSystem *serial = &one, *parallel = &decomposed;
    int                      rank   = 0;
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    Result r;
    // Owned states to rank 0: global index and u, v, f.
    std::vector<double> mine;
    for (std::size_t i = parallel->owned_begin(); i < parallel->owned_end(); ++i)
      {
        mine.push_back(static_cast<double>(parallel->global_index(i)));
        for (const auto *field : {&parallel->u, &parallel->v, &parallel->f})
          for (int d = 0; d < 3; ++d)
            mine.push_back((*field)[d][i]);
      }
    int ranks = 1;
    MPI_Comm_size(MPI_COMM_WORLD, &ranks);
    int              count = static_cast<int>(mine.size());
    std::vector<int> counts(ranks), displs(ranks + 1, 0);
    MPI_Gather(&count, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
    for (int q = 0; q < ranks; ++q)
      displs[q + 1] = displs[q] + counts[q];
    std::vector<double> all(rank == 0 ? displs[ranks] : 1);
    MPI_Gatherv(mine.data(), count, MPI_DOUBLE, all.data(), counts.data(), displs.data(), MPI_DOUBLE, 0,
                MPI_COMM_WORLD);

    if (rank == 0)
      {
        const std::size_t n = serial->size();
        EXPECT_EQ(all.size(), 10 * n);
        std::vector<int> seen(n, 0);
        double           scale[3] = {0, 0, 0}, worst[3] = {0, 0, 0};
        for (std::size_t i = 0; i < n; ++i)
          for (int d = 0; d < 3; ++d)
            {
              scale[0] = std::max(scale[0], std::abs(serial->u[d][i]));
              scale[1] = std::max(scale[1], std::abs(serial->v[d][i]));
              scale[2] = std::max(scale[2], std::abs(serial->f[d][i]));
            }
        for (std::size_t k = 0; k + 10 <= all.size(); k += 10)
          {
            const auto g = static_cast<std::size_t>(all[k]);
            EXPECT_LT(g, n);
            if (g >= n)
              break;
            ++seen[g];
            for (int d = 0; d < 3; ++d)
              {
                worst[0] = std::max(worst[0], std::abs(all[k + 1 + d] - serial->u[d][g]));
                worst[1] = std::max(worst[1], std::abs(all[k + 4 + d] - serial->v[d][g]));
                worst[2] = std::max(worst[2], std::abs(all[k + 7 + d] - serial->f[d][g]));
              }
          }
        for (std::size_t i = 0; i < n; ++i)
          EXPECT_EQ(seen[i], 1) << "particle " << i << " owned " << seen[i] << " times";
        for (int q = 0; q < 3; ++q)
          r.max_relative = std::max(r.max_relative, scale[q] > 0 ? worst[q] / scale[q] : worst[q]);
      }
    MPI_Bcast(&r.max_relative, 1, MPI_DOUBLE, 0, MPI_COMM_WORLD);
    return r.max_relative;
  }

  /// Run the problem on one rank (locally) and decomposed over MPI_COMM_WORLD; compare on rank 0.
  Result
  compare(const Problem &pr, const unsigned int steps)
  {
    int rank = 0;
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    auto serial   = make(pr, MPI_COMM_NULL);
    auto parallel = make(pr, MPI_COMM_WORLD);
    const double dt_serial = serial->stable_time_step(), dt_parallel = parallel->stable_time_step();
    EXPECT_EQ(dt_serial, dt_parallel);
    const double dt    = 0.5 * dt_serial;
    const double speed = pr.speed_factor * pr.settings.delta / (steps * dt);
    for (auto *s : {serial.get(), parallel.get()})
      for (std::size_t i = 0; i < s->size(); ++i)
        {
          const Vector3d v = speed * pr.velocity(s->particles().position(i));
          for (int d = 0; d < 3; ++d)
            s->v[d][i] = v[d];
        }
    time::VelocityVerlet a(*serial), b(*parallel);
    a.initialise(0.0), b.initialise(0.0);
    Result r;
    for (unsigned int k = 0; k < steps; ++k)
      {
        a.step(dt), b.step(dt);
        for (const auto &body : serial->rigid_bodies())
          r.peak_rigid_force = std::max(r.peak_rigid_force, body.force.norm());
      }

    r.n_global = parallel->global_size();
    const auto   ea = serial->energies(), eb = parallel->energies();
    const auto   ta = serial->totals(), tb = parallel->totals();
    r.broken_serial   = ta.broken_bonds;
    r.broken_parallel = tb.broken_bonds;
    r.contact_energy  = ta.contact_energy;
    const double escale = std::max({std::abs(ea.kinetic), std::abs(ea.strain), 1e-300});
    r.energy_relative   = std::max({std::abs(ea.kinetic - eb.kinetic), std::abs(ea.strain - eb.strain),
                                    std::abs(ea.total() - eb.total())}) /
                        escale;
    for (std::size_t k = 0; k < pr.rigid.size(); ++k)
      {
        const auto &ra = serial->rigid_bodies()[k], &rb = parallel->rigid_bodies()[k];
        const double s = std::max(ra.force.norm(), 1e-300);
        r.rigid_relative = std::max({r.rigid_relative, (ra.force - rb.force).norm() / s,
                                     (ra.position - rb.position).norm() / std::max(ra.position.norm(), 1e-300)});
      }
    r.max_relative          = state_difference(*serial, *parallel);
    r.repartitions_serial   = serial->repartitions();
    r.repartitions_parallel = parallel->repartitions();
    r.migrated              = parallel->migrated();
    r.balance               = parallel->balance();
    int ranks               = 1;
    MPI_Comm_size(MPI_COMM_WORLD, &ranks);
    {
      // The theory of the weighted split: every rank's cost within one particle's of the mean.
      long long total = 0, largest = 0;
      for (std::size_t i = parallel->owned_begin(); i < parallel->owned_end(); ++i)
        total += parallel->cost(i),
          largest = std::max<long long>(largest, PeridynamicSystem::particle_cost +
                                                   PeridynamicSystem::intact_bond_cost *
                                                     static_cast<long long>(parallel->families().family_size(i)));
      MPI_Allreduce(MPI_IN_PLACE, &total, 1, MPI_LONG_LONG, MPI_SUM, MPI_COMM_WORLD);
      MPI_Allreduce(MPI_IN_PLACE, &largest, 1, MPI_LONG_LONG, MPI_MAX, MPI_COMM_WORLD);
      r.imbalance_bound = 1 + static_cast<double>(ranks) * static_cast<double>(largest) / static_cast<double>(total);
    }
    const unsigned long ghosts = parallel->n_contact_ghosts();
    MPI_Allreduce(&ghosts, &r.contact_ghosts, 1, MPI_UNSIGNED_LONG, MPI_MAX, MPI_COMM_WORLD);
    if (rank == 0)
      std::printf("  %zu particles, %d rank(s), %u steps: max relative difference of u, v, f %.3g, of the "
                  "energies %.3g, of the rigid bodies %.3g; broken bonds %lu (1 rank) %lu (%d ranks); ghosts on "
                  "rank 0: %zu; contact energy %.3g J, peak rigid force %.3g N\n",
                  r.n_global, ranks, steps, r.max_relative, r.energy_relative, r.rigid_relative, r.broken_serial,
                  r.broken_parallel, ranks, parallel->distributed() ? parallel->decomposition()->n_ghosts() : 0,
                  r.contact_energy, r.peak_rigid_force);
    return r;
  }

  /// A PMB material (micromodulus of K = 100 GPa) with the given s00 and alpha.
  MaterialModel
  pmb(const double delta, const double s00, const double alpha)
  {
    MaterialModel m;
    m.force_model      = "pmb";
    m.density          = 2500;
    m.pmb.micromodulus = 18 * 100e9 / (M_PI * std::pow(delta, 4));
    m.pmb.s00          = s00;
    m.pmb.alpha        = alpha;
    return m;
  }

  Problem
  correspondence_block(const bool breaking)
  {
    Problem pr;
    fill_box(pr.particles, Vector3d::Zero(), Vector3d(12 * dx, 6 * dx, 6 * dx), dx, 0, 1);
    pr.settings.dx    = dx;
    pr.settings.delta = 3.015 * dx;
    MaterialModel m;
    m.law                       = elastic();
    m.stabilisation             = Stabilisation::silling;
    m.stabilisation_coefficient = 0.1;
    if (breaking)
      m.breaking.critical_stretch = 4e-3;
    pr.models = {m};
    // A smooth stretch plus a non-affine perturbation (exercises the stabilisation).
    pr.velocity = [](const Vector3d &x) {
      const double L = 12 * dx;
      return Vector3d(x[0] / L - 0.5 + 0.1 * std::sin(7 * x[1] / dx), 0.2 * std::cos(3 * x[0] / dx),
                      0.1 * std::sin(5 * x[2] / dx + x[0] / dx));
    };
    ParticleCondition c;
    c.name         = "end";
    c.region.kind  = Shape::Kind::box;
    c.region.lower = Vector3d(-dx, -dx, -dx);
    c.region.upper = Vector3d(1.01 * dx, 7 * dx, 7 * dx);
    c.type         = ParticleCondition::Type::velocity;
    c.components   = {{true, false, false}};
    c.value        = [](const Vector3d &, const double) { return Vector3d(-1e-3, 0, 0); };
    pr.conditions  = {c};
    pr.speed_factor = breaking ? 0.4 : 0.2;
    return pr;
  }
} // namespace

TEST(PdMpi, CorrespondenceBlockMatchesOneRank)
{
  const auto r = compare(correspondence_block(false), 50);
  EXPECT_LE(r.max_relative, 1e-10);
  EXPECT_LE(r.energy_relative, 1e-10);
}

TEST(PdMpi, CorrespondenceBreakingMatchesOneRank)
{
  const auto r = compare(correspondence_block(true), 50);
  EXPECT_GT(r.broken_serial, 0u);
  EXPECT_EQ(r.broken_serial, r.broken_parallel);
  EXPECT_LE(r.max_relative, 1e-10);
  EXPECT_LE(r.energy_relative, 1e-10);
}

namespace
{
  Problem
  pmb_contact_problem()
  {
  Problem pr;
  // A PMB block, a second PMB block one spacing above it moving down onto it, a rigid sphere
  // pressing into the block's far end.
  fill_box(pr.particles, Vector3d::Zero(), Vector3d(12 * dx, 6 * dx, 6 * dx), dx, 0, 1);
  fill_box(pr.particles, Vector3d(3 * dx, 1 * dx, 6 * dx), Vector3d(7 * dx, 5 * dx, 9 * dx), dx, 1, 1);
  pr.settings.dx    = dx;
  pr.settings.delta = 3.015 * dx;
  const MaterialModel m = pmb(pr.settings.delta, 1.5e-3, 0.25);
  pr.models          = {m};
  RigidBody sphere;
  sphere.name      = "ball";
  sphere.kind      = RigidBody::Kind::sphere;
  // Just clear of the nearest particle (a body may not start inside, issue 12), moving fast
  // enough to press 0.1 dx into the block's far end within the 50 steps.
  sphere.position  = Vector3d(11 * dx, 3 * dx, -1.38 * dx);
  sphere.radius    = 2 * dx;
  sphere.mass      = 1e-3;
  sphere.stiffness = 15 * m.pmb.micromodulus * std::pow(dx, 3) / pr.settings.delta;
  sphere.velocity  = Vector3d(0, 0, 20);
  pr.rigid         = {sphere};
  pr.velocity      = [](const Vector3d &x) {
    // The top block falls; the lower one is pulled apart along x (bonds break).
    return x[2] > 6 * dx ? Vector3d(0.1, 0, -1) : Vector3d(x[0] / (12 * dx) - 0.5, 0, 0);
  };
  pr.speed_factor = 0.4;
  return pr;
  }

  /// The PMB contact problem on N ranks against one: bonds broke, the same ones, and the states,
  /// energies and rigid body agree to 1e-10, with contact.
  void
  expect_contact_problem_agrees(const Result &r)
  {
  EXPECT_GT(r.broken_serial, 0u);
  EXPECT_EQ(r.broken_serial, r.broken_parallel);
  EXPECT_LE(r.max_relative, 1e-10);
  EXPECT_LE(r.energy_relative, 1e-10);
  EXPECT_LE(r.rigid_relative, 1e-10);
  EXPECT_GT(r.contact_energy, 0);
  }
} // namespace

TEST(PdMpi, PmbContactAndRigidBodyMatchOneRank)
{
  const auto r = compare(pmb_contact_problem(), 50);
  expect_contact_problem_agrees(r);
  EXPECT_GT(r.peak_rigid_force, 0);
}

TEST(PdMpi, MigrationMatchesOneRank)
{
  // The same PMB blocks, contact and rigid sphere, with migration: whenever a particle has moved
  // 0.3 dx since the last partition, all are partitioned again by their current positions. Both
  // systems repartition at the same steps (the trigger is an exact maximum), so the decomposed one
  // must still agree with one rank, while particles change rank.
  auto pr                          = pmb_contact_problem();
  pr.settings.repartition_distance = 0.3 * dx;
  const auto r                     = compare(pr, 50);
  int        ranks = 1, rank = 0;
  MPI_Comm_size(MPI_COMM_WORLD, &ranks);
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  if (rank == 0)
    std::printf("  repartitions %lu (1 rank) %lu (%d ranks), particles moved to another rank %lu\n",
              r.repartitions_serial, r.repartitions_parallel, ranks, r.migrated);
  EXPECT_GT(r.repartitions_serial, 1u);
  EXPECT_EQ(r.repartitions_parallel, r.repartitions_serial);
  if (ranks > 1)
    EXPECT_GT(r.migrated, 0u);
  expect_contact_problem_agrees(r);
}

namespace
{
  /// The PMB contact problem with migration (every 0.3 dx) and rebalancing (checked every 5
  /// steps, above 1.01).
  Problem
  rebalancing_problem()
  {
    auto pr                          = pmb_contact_problem();
    pr.settings.repartition_distance = 0.3 * dx;
    pr.settings.rebalance_imbalance  = 1.01;
    pr.settings.rebalance_interval   = 5;
    return pr;
  }
} // namespace

TEST(PdMpi, RebalanceMatchesOneRank)
{
  // The migration case with rebalancing: every 5 steps the ranks compare their costs
  // (PeridynamicSystem::cost); above 1.01 the ranges are split again by cost along the same
  // order. The decomposed system must still agree with one rank (which never rebalances), repartition
  // at the same steps (a rebalance keeps the keys of the migration trigger), and after a rebalance
  // each rank's cost is within one particle's cost of the mean: imbalance <= 1 + p w_max / W.
  const auto pr = rebalancing_problem();
  const auto r                     = compare(pr, 50);
  int        ranks = 1, rank = 0;
  MPI_Comm_size(MPI_COMM_WORLD, &ranks);
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  if (rank == 0)
    std::printf("  %d rank(s): %lu rebalances, %lu particles moved by them, last imbalance %.5f -> %.5f (bound "
                "%.5f); repartitions %lu (1 rank) %lu\n",
                ranks, r.balance.rebalances, r.balance.moved, r.balance.before, r.balance.after, r.imbalance_bound,
                r.repartitions_serial, r.repartitions_parallel);
  EXPECT_GT(r.repartitions_serial, 1u);
  EXPECT_EQ(r.repartitions_parallel, r.repartitions_serial);
  if (ranks > 1)
    {
      EXPECT_GT(r.balance.rebalances, 0u);
      EXPECT_GT(r.balance.moved, 0u);
      EXPECT_GT(r.balance.before, pr.settings.rebalance_imbalance);
      EXPECT_LT(r.balance.after, pr.settings.rebalance_imbalance);
      EXPECT_LE(r.balance.after, r.imbalance_bound);
    }
  else
    EXPECT_EQ(r.balance.rebalances, 0u);
  expect_contact_problem_agrees(r);
}

TEST(PdMpi, RestartRestoresTheRebalancedRanges)
{
  // A checkpoint written after rebalances, read into a system built from the same problem (whose
  // ranges are by count): the restored system has the same ranges (each rank the same particles
  // in the same order), the same imbalance and the same rebalance counters.
  const auto pr = rebalancing_problem();
  int ranks = 1, rank = 0;
  MPI_Comm_size(MPI_COMM_WORLD, &ranks);
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  auto         run   = make(pr, MPI_COMM_WORLD);
  const double dt    = 0.5 * run->stable_time_step();
  const double speed = pr.speed_factor * pr.settings.delta / (50 * dt);
  for (std::size_t i = 0; i < run->size(); ++i)
    {
      const Vector3d v = speed * pr.velocity(run->particles().position(i));
      for (int d = 0; d < 3; ++d)
        run->v[d][i] = v[d];
    }
  time::VelocityVerlet integrator(*run);
  integrator.initialise(0.0);
  for (int k = 0; k < 30; ++k)
    integrator.step(dt);
  const std::string folder = "pd_mpi_rebalance_checkpoint_" + std::to_string(ranks);
  if (rank == 0)
    std::filesystem::create_directories(folder);
  MPI_Barrier(MPI_COMM_WORLD);
  run->save_checkpoint(folder);
  auto restored = make(pr, MPI_COMM_WORLD);
  restored->load_checkpoint(folder);
  const double before = run->imbalance(), after = restored->imbalance();
  if (rank == 0)
    std::printf("  %d rank(s): %lu rebalances before the checkpoint; imbalance %.6f saved, %.6f restored\n", ranks,
                run->balance().rebalances, before, after);
  if (ranks > 1)
    EXPECT_GT(run->balance().rebalances, 0u);
  EXPECT_EQ(restored->balance().rebalances, run->balance().rebalances);
  EXPECT_EQ(restored->balance().step, run->balance().step);
  EXPECT_EQ(after, before);
  ASSERT_EQ(restored->owned_end() - restored->owned_begin(), run->owned_end() - run->owned_begin());
  for (std::size_t k = 0; k < run->owned_end() - run->owned_begin(); ++k)
    ASSERT_EQ(restored->particle_id(restored->owned_begin() + k), run->particle_id(run->owned_begin() + k));
}

TEST(PdMpi, WeightedPartitionKeepsTheOrderAndSplitsTheCost)
{
  // morton_partition with a weight per particle (1..40, a hash of the id, and 25 more on one body)
  // against the same particles without weights: the same global order, each rank's cost within
  // one particle's largest weight of the ideal share W / p, every particle exactly once, and unit
  // weights give exactly the count ranges.
  Particles all;
  fill_box(all, Vector3d::Zero(), Vector3d(12 * dx, 6 * dx, 6 * dx), dx, 0, 1);
  fill_box(all, Vector3d(3 * dx, 1 * dx, 6 * dx), Vector3d(7 * dx, 5 * dx, 9 * dx), dx, 1, 1);
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  auto weight_of = [&](const std::size_t i) {
    return static_cast<std::int64_t>(1 + (i * 2654435761u) % 40 + (all.body[i] == 1 ? 25 : 0));
  };
  Particles                 share;
  std::vector<std::int64_t> ids, weights, ones;
  for (std::size_t i = rank; i < all.size(); i += size) // every p-th: not the ranges
    {
      share.add(all.position(i), all.volume[i], all.body[i], all.material[i]);
      ids.push_back(static_cast<std::int64_t>(i));
      weights.push_back(weight_of(i));
      ones.push_back(1);
    }
  const double cell = 3.015 * dx;
  const auto   plain     = morton_partition(MPI_COMM_WORLD, share, ids, cell);
  const auto   weighted  = morton_partition(MPI_COMM_WORLD, share, ids, cell, nullptr, &weights);
  const auto   unit      = morton_partition(MPI_COMM_WORLD, share, ids, cell, nullptr, &ones);

  // Every rank's ids of each partition, in rank order (a test may gather its small set).
  auto gather = [&](const std::vector<std::int64_t> &mine) {
    int              n = static_cast<int>(mine.size());
    std::vector<int> counts(size), displs(size + 1, 0);
    MPI_Allgather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, MPI_COMM_WORLD);
    for (int q = 0; q < size; ++q)
      displs[q + 1] = displs[q] + counts[q];
    std::vector<std::int64_t> out(displs[size]);
    MPI_Allgatherv(mine.data(), n, MPI_INT64_T, out.data(), counts.data(), displs.data(), MPI_INT64_T, MPI_COMM_WORLD);
    return out;
  };
  const auto order_plain = gather(plain.ids), order_weighted = gather(weighted.ids), order_unit = gather(unit.ids);
  ASSERT_EQ(order_plain.size(), all.size());
  EXPECT_EQ(order_weighted, order_plain);
  EXPECT_EQ(order_unit, order_plain);
  std::vector<std::int64_t> sorted = order_weighted;
  std::sort(sorted.begin(), sorted.end());
  for (std::size_t k = 0; k < sorted.size(); ++k)
    ASSERT_EQ(sorted[k], static_cast<std::int64_t>(k)) << "a particle lost or duplicated";

  // The weights travel with their particles; the costs split as the theory says.
  std::int64_t total = 0, largest = 0, mine = 0;
  for (std::size_t i = 0; i < all.size(); ++i)
    total += weight_of(i), largest = std::max(largest, weight_of(i));
  ASSERT_EQ(weighted.weights.size(), weighted.ids.size());
  for (std::size_t k = 0; k < weighted.ids.size(); ++k)
    {
      EXPECT_EQ(weighted.weights[k], weight_of(static_cast<std::size_t>(weighted.ids[k])));
      mine += weighted.weights[k];
    }
  EXPECT_EQ(weighted.cost, mine);
  const double ideal = static_cast<double>(total) / size;
  std::int64_t most  = mine;
  MPI_Allreduce(MPI_IN_PLACE, &most, 1, MPI_INT64_T, MPI_MAX, MPI_COMM_WORLD);
  std::int64_t plain_cost = 0;
  for (const auto id : plain.ids)
    plain_cost += weight_of(static_cast<std::size_t>(id));
  std::int64_t plain_most = plain_cost;
  MPI_Allreduce(MPI_IN_PLACE, &plain_most, 1, MPI_INT64_T, MPI_MAX, MPI_COMM_WORLD);
  if (rank == 0)
    std::printf("  %zu particles, total weight %lld, %d rank(s): largest rank cost / mean %.5f by weight, %.5f by "
                "count (bound 1 + p w_max / W = %.5f)\n",
                all.size(), static_cast<long long>(total), size, most / ideal, plain_most / ideal,
                1 + size * static_cast<double>(largest) / static_cast<double>(total));
  EXPECT_LT(std::abs(static_cast<double>(mine) - ideal), static_cast<double>(largest));
  EXPECT_LE(weighted.first + static_cast<std::int64_t>(weighted.ids.size()), weighted.global);
  EXPECT_EQ(unit.first, plain.first);
  EXPECT_EQ(unit.ids, plain.ids);
  EXPECT_EQ(unit.cost, static_cast<std::int64_t>(plain.ids.size()));
  EXPECT_EQ(plain.cost, static_cast<std::int64_t>(plain.ids.size()));
  if (size == 1)
    EXPECT_EQ(weighted.ids, plain.ids);
  // owner() of the weighted partition names the rank that holds each particle.
  for (std::size_t k = 0; k < weighted.ids.size(); ++k)
    EXPECT_EQ(weighted.owner(weighted.particles.position(k), weighted.ids[k]), rank);
}

TEST(PdMpi, HaloHoldsEveryFamily)
{
  // Each owned particle has the same family size as on one rank.
  const auto pr     = correspondence_block(false);
  auto       serial = make(pr, MPI_COMM_NULL), parallel = make(pr, MPI_COMM_WORLD);
  for (std::size_t i = parallel->owned_begin(); i < parallel->owned_end(); ++i)
    {
      const auto g = static_cast<std::size_t>(parallel->global_index(i));
      ASSERT_EQ(parallel->particles().position(i), serial->particles().position(g));
      ASSERT_EQ(parallel->families().family_size(i), serial->families().family_size(g));
      for (auto b = parallel->families().offsets[i]; b < parallel->families().offsets[i + 1]; ++b)
        ASSERT_EQ(parallel->global_index(parallel->families().neighbours[b]),
                  serial->families().neighbours[serial->families().offsets[g] + (b - parallel->families().offsets[i])]);
    }
  EXPECT_EQ(parallel->totals().bonds, serial->totals().bonds);
}

TEST(PdMpi, GivenPartitionAndAccumulateIsTheTransposeOfExchange)
{
  // A halo over an uneven partition given by counts (the coupled model's follows the mesh):
  // each rank owns exactly its range, and accumulate (ghost entries added to their owners) is the
  // transpose of exchange (owners' values copied to the ghosts): for any x on the owned particles
  // and y on the local ones, sum_local (E x)_i y_i = sum_owned x_i (A y)_i over all ranks.
  pd::Particles global;
  pd::fill_box(global, Eigen::Vector3d::Zero(), Eigen::Vector3d(12e-3, 6e-3, 6e-3), 1e-3, 0, 1);
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  std::vector<std::size_t> partition(size);
  std::size_t              given = 0;
  for (int r = 0; r < size; ++r)
    given += partition[r] = r + 1 < size ? global.size() / (2 * size) : global.size() - given;
  const std::size_t start = std::accumulate(partition.begin(), partition.begin() + rank, std::size_t(0));
  pd::Particles     owned;
  for (std::size_t i = start; i < start + partition[rank]; ++i)
    owned.add(global.position(i), global.volume[i], global.body[i], global.material[i]);
  pd::Halo halo(MPI_COMM_WORLD, owned, 3.1e-3);
  const pd::Particles local = halo.take_local_particles();
  for (std::size_t i = 0; i < local.size(); ++i)
    ASSERT_EQ(local.position(i), global.position(halo.global_index(i)));
  EXPECT_EQ(halo.owned_end() - halo.owned_begin(), partition[rank]);
  EXPECT_EQ(halo.range_begin(rank), static_cast<std::int64_t>(std::accumulate(partition.begin(), partition.begin() + rank, std::size_t(0))));
  if (size > 1)
    {
      EXPECT_GT(halo.n_ghosts(), 0u);
    }

  const std::size_t   n = halo.n_local();
  std::vector<double> ex(n, 0.0), y(n), ay(n);
  for (std::size_t i = 0; i < n; ++i)
    {
      const double g = static_cast<double>(halo.global_index(i));
      if (i >= halo.owned_begin() && i < halo.owned_end())
        ex[i] = std::sin(0.37 * g) + 1.5;
      y[i] = std::cos(0.11 * g + 0.7 * rank) - 0.2;
    }
  ay = y;
  halo.exchange({{ex.data(), nullptr, 1}});
  halo.accumulate(ay.data(), 1);
  double lhs = 0, rhs = 0, ghosts_left = 0;
  for (std::size_t i = 0; i < n; ++i)
    {
      lhs += ex[i] * y[i];
      if (i >= halo.owned_begin() && i < halo.owned_end())
        rhs += ex[i] * ay[i];
      else
        ghosts_left += std::abs(ay[i]);
    }
  const std::vector<double> sums = halo.sum(std::vector<double>{lhs, rhs});
  std::printf("  <E x, y> = %.15g, <x, A y> = %.15g over %zu particles, %zu ghosts on rank %d\n", sums[0], sums[1],
              global.size(), halo.n_ghosts(), rank);
  EXPECT_NEAR(sums[1], sums[0], 1e-12 * std::abs(sums[0]));
  EXPECT_EQ(ghosts_left, 0.0);
}

TEST(PdMpi, ContactAfterLargeMotionMatchesOneRank)
{
  // Two PMB blocks 6 spacings apart (farther than the reference halo, delta + contact cut-off =
  // 4.4 spacings) fly into each other, so their contact pairs are not ghosts of the reference
  // configuration: on 2 ranks the contact ghosts of the current configuration must supply them.
  Problem pr;
  fill_box(pr.particles, Vector3d::Zero(), Vector3d(6 * dx, 5 * dx, 5 * dx), dx, 0, 1);
  fill_box(pr.particles, Vector3d(12 * dx, 0, 0), Vector3d(18 * dx, 5 * dx, 5 * dx), dx, 1, 1);
  pr.settings.dx    = dx;
  pr.settings.delta = 3.015 * dx;
  const MaterialModel m = pmb(pr.settings.delta, 1.0, 0.0); // no breaking: a smooth contact, comparable to round-off
  pr.models          = {m};
  pr.velocity        = [](const Vector3d &x) { return Vector3d(x[0] < 9 * dx ? 1.0 : -1.0, 0, 0); };
  pr.speed_factor    = 1.1; // each block travels 3.3 spacings: the gap closes to contact
  const auto r = compare(pr, 80);
  EXPECT_LE(r.max_relative, 1e-10);
  EXPECT_LE(r.energy_relative, 1e-10);
  EXPECT_GT(r.contact_energy, 0);
  // The contact ghosts were used (on more than one rank).
  int ranks = 1;
  MPI_Comm_size(MPI_COMM_WORLD, &ranks);
  std::printf("  contact ghosts at the end (largest over the ranks): %lu\n", r.contact_ghosts);
  if (ranks > 1)
    EXPECT_GT(r.contact_ghosts, 0u);
}

TEST(PdMpi, InsertionAtStep50EvolvesAsTheBodyBuiltWhole)
{
  // A correspondence block with bond breaking in uniform motion (its velocity support moves with
  // it), built whole on one rank, and built on every rank of MPI_COMM_WORLD from every other
  // particle with the others inserted at step 50 (u from the same 50 drifts, v the same). Then both
  // get the same velocity perturbation and run 60 steps more: the inserted body must evolve bit for
  // bit as the whole one (its families, K, weighted volumes, limits and the order of every sum as
  // if it had been built whole), on any number of ranks.
  const Problem  pr = correspondence_block(true);
  const Vector3d v0(-1e-3, 2e-3, 0.5e-3); // x as the support's prescribed velocity
  int            rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  auto whole = make(pr, MPI_COMM_NULL);

  // Every rank's share of the even particles (ids: the index in pr.particles, the generation
  // order), then of the odd ones.
  auto share = [&](const int parity, Particles &out, std::vector<std::int64_t> &out_ids) {
    for (std::size_t i = parity; i < pr.particles.size(); i += 2)
      if (static_cast<int>((i / 2) % size) == rank)
        {
          out.add(pr.particles.position(i), pr.particles.volume[i], pr.particles.body[i], pr.particles.material[i]);
          out_ids.push_back(static_cast<std::int64_t>(i));
        }
  };
  Particles                 half, rest;
  std::vector<std::int64_t> half_ids, rest_ids;
  share(0, half, half_ids);
  share(1, rest, rest_ids);
  auto owned    = morton_partition(MPI_COMM_WORLD, half, half_ids, pr.settings.delta);
  auto inserted = std::make_unique<PeridynamicSystem>(std::move(owned.particles), pr.settings, pr.models, pr.rigid,
                                                      pr.conditions, MPI_COMM_WORLD, std::move(owned.ids));
  EXPECT_EQ(inserted->global_size() + pr.particles.size() / 2, pr.particles.size());

  const double dt = 0.5 * whole->stable_time_step();
  for (auto *s : {whole.get(), inserted.get()})
    for (std::size_t i = 0; i < s->size(); ++i)
      for (int d = 0; d < 3; ++d)
        s->v[d][i] = v0[d];
  time::VelocityVerlet a(*whole), b(*inserted);
  a.initialise(0.0), b.initialise(0.0);
  Vector3d u50 = Vector3d::Zero(); // the drifts of the integrator, added the same way
  for (int k = 0; k < 50; ++k)
    {
      a.step(dt), b.step(dt);
      for (int d = 0; d < 3; ++d)
        u50[d] += dt * v0[d];
    }
  const std::size_t added = inserted->insert(rest, rest_ids, [&](const std::size_t i) {
    for (int d = 0; d < 3; ++d)
      inserted->u[d][i] = u50[d], inserted->v[d][i] = v0[d];
  });
  EXPECT_EQ(added, pr.particles.size() / 2);
  ASSERT_EQ(inserted->global_size(), whole->global_size());
  EXPECT_EQ(inserted->totals().bonds, whole->totals().bonds);
  EXPECT_EQ(state_difference(*whole, *inserted), 0.0) << "at the insertion";

  const double speed = pr.speed_factor * pr.settings.delta / (60 * dt);
  for (auto *s : {whole.get(), inserted.get()})
    for (std::size_t i = 0; i < s->size(); ++i)
      {
        const Vector3d dv = speed * pr.velocity(s->particles().position(i));
        for (int d = 0; d < 3; ++d)
          s->v[d][i] += dv[d];
      }
  for (int k = 0; k < 60; ++k)
    a.step(dt), b.step(dt);
  const double difference = state_difference(*whole, *inserted);
  const auto   tw = whole->totals(), ti = inserted->totals();
  if (rank == 0)
    std::printf("  %zu particles (%zu inserted at step 50) on %d rank(s): after 110 steps max relative difference of "
                "u, v, f %.3g; broken bonds %lu whole, %lu inserted\n",
                whole->size(), added, size, difference, tw.broken_bonds, ti.broken_bonds);
  EXPECT_GT(tw.broken_bonds, 0u);
  EXPECT_EQ(ti.broken_bonds, tw.broken_bonds);
  EXPECT_EQ(difference, 0.0);
}
