// The coupled model (issue 5, coupling/): the blending weight, the exact split of mass and
// energy between elements and particles, the patch test V4 (ghost forces under an affine field),
// the wave through the layers V3, the energy balance of a free coupled vibration (V5) and the
// momentum of free coupled bodies and of a free coupled impact (V6).
#include <shard/coupling/coupled_system.h>
#include <shard/io/mesh.h>
#include <shard/materials/linear_elastic.h>
#include <shard/time/velocity_verlet.h>

#include <deal.II/base/mpi.h>
#include <deal.II/dofs/dof_tools.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <array>
#include <functional>
#include <memory>
#include <set>
#include <map>

#include "test_inputs.h"

using namespace shard;
using namespace dealii;
using Eigen::Vector3d;

namespace
{
  constexpr double E = 200e9, nu = 0.3, rho = 7850;

  /// A steel cube of side L on an n^3 mesh with a cubic PD core in its middle, blended over a
  /// layer of `layers` horizons; particles of spacing dx, horizon 3.015 dx. CoupledT<2> is the
  /// plane-strain form (per unit thickness: particle volumes are cell areas x 1 m, as the
  /// elements integrate).
  template <int dim>
  struct CoupledT
  {
    io::Input                                      input;
    parallel::distributed::Triangulation<dim>      tria;
    coupling::BlendedRegion                        region;
    std::unique_ptr<fem::ElasticFarField<dim>>     fe;
    std::unique_ptr<pd::PeridynamicSystem>         pd;
    std::unique_ptr<coupling::CoupledSystem<dim>>  system;
    double                                         L, dx, delta;
    bool patch_tested = false; ///< patch_test ran on this system (it can run once: see there)

    CoupledT(const double L_, const unsigned int n, const double dx_, const double core_half, const double layers,
             const coupling::Profile profile, const std::string &op = "assembled", const bool consistent = true)
      : CoupledT(shard::testing::box(3, std::to_string(L_) + ", " + std::to_string(L_) + ", " + std::to_string(L_),
                                     std::to_string(n) + ", " + std::to_string(n) + ", " + std::to_string(n), 1e-3, 1,
                                     op) +
                   shard::testing::steel(),
                 Vector3d::Constant(0.5 * L_ - core_half), Vector3d::Constant(0.5 * L_ + core_half), dx_, layers,
                 profile, consistent)
    {
      static_assert(dim == 3, "the cube constructor is 3D");
      L = L_;
    }

    /// Any deck (mesh, material 1, boundaries) with a box core [lower, upper].
    /// `add` may append free particles (a projectile: host_cell no_cell, beta 1, another body);
    /// contact is on when it is given.
    CoupledT(const std::string &text, const Vector3d &lower, const Vector3d &upper, const double dx_,
             const double layers, const coupling::Profile profile, const bool consistent = true,
             const std::function<void(coupling::BlendedRegion &)> &add = {}, const bool roles = true,
             const std::function<void(CoupledT &)> &before_far_field = {}, const std::string &restart_mesh = "")
      : input(shard::testing::parse(text))
      , tria(MPI_COMM_WORLD)
      , L(0)
      , dx(dx_)
      , delta(3.015 * dx_)
    {
      io::create_mesh(input, tria, restart_mesh);
      coupling::Blending b;
      b.core.kind  = pd::Shape::Kind::box;
      b.core.lower = lower;
      b.core.upper = upper;
      b.width      = layers * delta;
      b.profile    = profile;
      region       = coupling::fill_blended_region<dim>(tria, b, dx, 1.0, 0, delta);
      if (add)
        add(region);
      pd::Settings s;
      s.dimension       = dim;
      s.dx              = dx;
      s.delta           = delta;
      s.contact.enabled = static_cast<bool>(add);
      materials::ElasticParameters e;
      e.density       = rho;
      e.bulk_modulus  = E / (3 * (1 - 2 * nu));
      e.shear_modulus = E / (2 * (1 + nu));
      pd::MaterialModel m;
      m.id  = region.particles.material.empty() ? 1 : region.particles.material[0];
      m.law = std::make_shared<materials::LinearElastic>(e);
      pd = std::make_unique<pd::PeridynamicSystem>(region.particles, s, std::vector<pd::MaterialModel>{m},
                                                   std::vector<pd::RigidBody>{}, std::vector<pd::ParticleCondition>{},
                                                   MPI_COMM_NULL);
      region.assign_roles(pd->families());
      pd->set_blending(region.beta, region.tied);
      if (before_far_field) // e.g. other cell roles (BlendedRegion::set_roles, PeridynamicSystem::set_tied)
        before_far_field(*this);
      // As the coupled model: PD cells without elements (FE_Nothing); `roles` = false keeps their
      // inert, massless dofs (the form before issue 14, for comparison).
      const fem::PointWeight<dim> weight = [this](const unsigned int cell, const Point<dim> &) {
        return region.fe_weight(cell);
      };
      if (roles)
        fe = std::make_unique<fem::ElasticFarField<dim>>(input, tria, fem::elastic_materials(input, dim), weight,
                                                         region.fe_cell);
      else
        fe = std::make_unique<fem::ElasticFarField<dim>>(input, tria, weight);
      system = std::make_unique<coupling::CoupledSystem<dim>>(*fe, *pd, region, tria, consistent);
    }

    /// The vector component of every FE dof.
    std::vector<unsigned int> dof_components() const
    {
      const auto               &element = fe->get_dof_handler().get_fe(0);
      std::vector<unsigned int> comp(fe->n_dofs());
      std::vector<types::global_dof_index> dofs(element.n_dofs_per_cell());
      for (const auto &cell : fe->get_dof_handler().active_cell_iterators())
        {
          if (!fe->is_element_cell(cell))
            continue;
          cell->get_dof_indices(dofs);
          for (unsigned int k = 0; k < dofs.size(); ++k)
            comp[dofs[k]] = element.system_to_component_index(k).first;
        }
      return comp;
    }

    /// Linear momentum: the nodes (their lumped mass carries the tied particles') and the free
    /// particles.
    Vector3d momentum(const std::vector<unsigned int> &comp) const
    {
      Vector3d P = Vector3d::Zero();
      for (types::global_dof_index k = 0; k < fe->n_dofs(); ++k)
        P[comp[k]] += fe->lumped_mass()[k] * fe->velocity()[k];
      for (std::size_t i = 0; i < pd->size(); ++i)
        if (!pd->is_tied(i))
          P += pd->mass(i) * pd->velocity(i);
      return P;
    }

    /// Set v = velocity(x) on the FE nodes and the free particles; returns the free particles' count.
    template <class Velocity>
    std::size_t set_velocity(const Velocity &velocity)
    {
      const auto comp = dof_components();
      for (const auto &[dof, x] : support_points())
        fe->velocity()[dof] = velocity(Vector3d(x[0], x[1], dim == 3 ? x[dim - 1] : 0.0))[comp[dof]];
      std::size_t n_free = 0;
      for (std::size_t i = 0; i < pd->size(); ++i)
        if (!pd->is_tied(i))
          {
            ++n_free;
            const Vector3d v = velocity(pd->particles().position(i));
            for (int d = 0; d < 3; ++d)
              pd->v[d][i] = v[d];
          }
      return n_free;
    }

    /// Support points of the FE dofs (component, location).
    std::map<types::global_dof_index, Point<dim>> support_points() const
    {
      std::map<types::global_dof_index, Point<dim>> points;
      DoFTools::map_dofs_to_support_points(fe->get_mapping(), fe->get_dof_handler(), points);
      return points;
    }
  };
  using Coupled = CoupledT<3>;
} // namespace

TEST(Blending, ProfilesAndDistances)
{
  coupling::Blending b;
  b.core.kind  = pd::Shape::Kind::box;
  b.core.lower = Vector3d::Zero();
  b.core.upper = Vector3d::Ones();
  b.width      = 2.0;
  b.profile    = coupling::Profile::linear;
  EXPECT_EQ(b.beta(Vector3d(0.5, 0.5, 0.5)), 1.0);
  EXPECT_DOUBLE_EQ(b.beta(Vector3d(2.0, 0.5, 0.5)), 0.5);  // d = 1 = W/2
  EXPECT_EQ(b.beta(Vector3d(3.5, 0.5, 0.5)), 0.0);
  EXPECT_DOUBLE_EQ(coupling::distance_outside(b.core, Vector3d(2, 2, 0.5)), std::sqrt(2.0));
  b.profile = coupling::Profile::cubic;
  EXPECT_DOUBLE_EQ(b.beta(Vector3d(2.0, 0.5, 0.5)), 0.5);
  // C1 at both ends: the slope over the first and last 1e-4 of the layer is O(1e-4), not O(1).
  const double h = 1e-4 * b.width;
  EXPECT_LT((1.0 - b.beta(Vector3d(1.0 + h, 0.5, 0.5))) / h, 1e-3);
  EXPECT_LT(b.beta(Vector3d(3.0 - h, 0.5, 0.5)) / h, 1e-3);
  pd::Shape cyl;
  cyl.kind   = pd::Shape::Kind::cylinder;
  cyl.centre = Vector3d::Zero();
  cyl.axis   = Vector3d::UnitZ();
  cyl.radius = 1;
  cyl.length = 2;
  EXPECT_DOUBLE_EQ(coupling::distance_outside(cyl, Vector3d(4, 0, 1)), 3.0);
  EXPECT_DOUBLE_EQ(coupling::distance_outside(cyl, Vector3d(0, 0, -2)), 2.0);
  EXPECT_DOUBLE_EQ(coupling::distance_outside(cyl, Vector3d(4, 0, 6)), 5.0);
  EXPECT_EQ(coupling::distance_outside(cyl, Vector3d(0.5, 0, 1)), 0.0);
  EXPECT_THROW(coupling::profile_from_name("quintic"), std::invalid_argument);
}

TEST(Coupling, MassIsSplitExactly)
{
  // Total mass: the FE lumped mass of one component (elements (1 - beta) plus the tied
  // particles' beta rho V) plus the free particles must be rho L^3 (the split of every cell adds
  // up by construction; independent check: the cube's volume).
  for (const auto profile : {coupling::Profile::linear, coupling::Profile::cubic})
    {
      Coupled c(16e-3, 16, 0.5e-3, 3e-3, 2.0, profile);
      double  m_fe = 0;
      const auto &mass = c.fe->lumped_mass();
      const auto &dh   = c.fe->get_dof_handler();
      const auto &fe   = dh.get_fe(0);
      std::vector<types::global_dof_index> dofs(fe.n_dofs_per_cell());
      std::vector<bool>                    seen(dh.n_dofs(), false);
      for (const auto &cell : dh.active_cell_iterators())
        {
          if (!c.fe->is_element_cell(cell))
            continue;
          cell->get_dof_indices(dofs);
          for (unsigned int k = 0; k < dofs.size(); ++k)
            if (fe.system_to_component_index(k).first == 0 && !seen[dofs[k]])
              seen[dofs[k]] = true, m_fe += mass[dofs[k]];
        }
      double m_free = 0;
      for (std::size_t i = 0; i < c.pd->size(); ++i)
        if (!c.pd->is_tied(i))
          m_free += c.pd->mass(i);
      const double exact = rho * std::pow(c.L, 3);
      std::printf("  %s: %zu particles (%zu tied), FE share %.6g kg, free particles %.6g kg, total / exact - 1 = %.3g\n",
                  profile == coupling::Profile::linear ? "linear" : "cubic", c.pd->size(), c.system->n_tied(), m_fe,
                  m_free, (m_fe + m_free) / exact - 1);
      EXPECT_NEAR((m_fe + m_free) / exact, 1.0, 1e-12);
      EXPECT_GT(c.system->n_tied(), 0u);
      EXPECT_LT(c.system->n_tied(), c.pd->size());
    }
}

namespace
{
  struct GhostForces
  {
    double layer = 0, far = 0, core = 0; ///< max |f| / (E eps dx^2): layer nodes, other nodes, free particles
    Point<3> where;
  };

  /// V4: impose u = eps x (reached in 10 increments, so that the incremental PD law builds its
  /// stress) on every FE node and free particle, and measure the forces at the nodes off the
  /// mesh boundary and at the free particles. Once per system: the increments start from the
  /// particles' initial law state and leave theirs behind (a second call on one system gave 1.78
  /// in the layer), so a second call fails the test.
  GhostForces
  patch_test(Coupled &c)
  {
    EXPECT_FALSE(c.patch_tested) << "patch_test runs once per system (it leaves the law state behind)";
    c.patch_tested = true;
    Eigen::Matrix3d eps;
    eps << 1.0, 0.3, 0.2, 0.3, -0.5, 0.1, 0.2, 0.1, 0.7;
    eps *= 1e-4;
    const auto   points = c.support_points();
    const auto  &fe     = c.fe->get_dof_handler().get_fe(0);
    const double T = 1e-6, scale = E * 1e-4 * c.dx * c.dx;
    const unsigned int n = 10;
    const auto comp = c.dof_components();
    for (unsigned int k = 0; k <= n; ++k)
      {
        const double s = static_cast<double>(k) / n;
        for (const auto &[dof, x] : points)
          {
            const Vector3d y(x[0], x[1], x[2]);
            c.fe->displacement()[dof] = s * eps.row(comp[dof]).dot(y);
            c.fe->velocity()[dof]     = eps.row(comp[dof]).dot(y) / T;
          }
        for (std::size_t i = 0; i < c.pd->size(); ++i)
          if (!c.pd->is_tied(i))
            {
              const Vector3d y = c.pd->particles().position(i);
              for (int d = 0; d < 3; ++d)
                c.pd->u[d][i] = s * eps.row(d).dot(y), c.pd->v[d][i] = eps.row(d).dot(y) / T;
            }
        c.system->compute_accelerations(s * T);
      }
    GhostForces g;
    const auto &f   = c.fe->total_force();
    const auto &core = c.region.blending.core;
    std::map<types::global_dof_index, bool> on_boundary;
    for (const auto &cell : c.fe->get_dof_handler().active_cell_iterators())
      for (const auto face : cell->face_indices())
        if (c.fe->is_element_cell(cell) && cell->face(face)->at_boundary())
          {
            std::vector<types::global_dof_index> fd(fe.n_dofs_per_face());
            cell->face(face)->get_dof_indices(fd, cell->active_fe_index());
            for (const auto d : fd)
              on_boundary[d] = true;
          }
    // Layer nodes: the nodes of cells that hold tied particles or where beta > 0 at a vertex.
    std::map<types::global_dof_index, bool> in_layer;
    {
      std::vector<std::uint8_t> tied_cell(c.tria.n_active_cells(), 0);
      for (std::size_t i = 0; i < c.pd->size(); ++i)
        if (c.pd->is_tied(i))
          tied_cell[c.region.host_cell[i]] = 1;
      std::vector<types::global_dof_index> dofs(fe.n_dofs_per_cell());
      for (const auto &cell : c.fe->get_dof_handler().active_cell_iterators())
        {
          if (!c.fe->is_element_cell(cell))
            continue;
          bool layer = tied_cell[cell->active_cell_index()] != 0;
          for (const auto v : cell->vertex_indices())
            layer = layer || c.region.blending.beta(Vector3d(cell->vertex(v)[0], cell->vertex(v)[1], cell->vertex(v)[2])) > 0;
          if (!layer)
            continue;
          cell->get_dof_indices(dofs);
          for (const auto d : dofs)
            in_layer[d] = true;
        }
    }
    (void)core;
    for (const auto &[dof, x] : points)
      {
        if (on_boundary.count(dof))
          continue;
        const double r = std::abs(f[dof]) / scale;
        if (in_layer.count(dof))
          {
            if (r > g.layer)
              g.layer = r, g.where = x;
          }
        else
          g.far = std::max(g.far, r);
      }
    for (std::size_t i = 0; i < c.pd->size(); ++i)
      if (!c.pd->is_tied(i))
        g.core = std::max(g.core, c.pd->force(i).norm() / scale);
    return g;
  }
} // namespace

TEST(Coupling, PatchTestV4)
{
  // Ghost forces in the layer and away from it, for both profiles and two layer widths, with the
  // subtraction weights w_i = beta_i V_i as they come and with the consistency correction (the
  // default; CoupledSystem::correct_subtraction_weights). Away from the layer (pure FE nodes,
  // free particles) the affine field is reproduced to round-off either way. Uncorrected, the
  // layer's ghost force is the nonlocal gradient's error on the Q1 field (docs/theory.md Sec. 13)
  // and falls as the layer widens; corrected, it is what the least-squares solve leaves.
  for (const auto profile : {coupling::Profile::linear, coupling::Profile::cubic})
    {
      double previous = 0;
      for (const double layers : {2.0, 3.0})
        for (const bool consistent : {false, true})
          {
            Coupled     c(18e-3, 18, 0.5e-3, 3e-3, layers, profile, "assembled", consistent);
            const auto  g  = patch_test(c);
            const auto &cr = c.system->correction();
            std::printf("  V4 %s, layer %.0f horizons, %s: max |f| / (E eps dx^2) in the layer %.3e (at %.4g %.4g %.4g), "
                        "away from it %.3e, free particles %.3e\n",
                        profile == coupling::Profile::linear ? "linear" : "cubic", layers,
                        consistent ? "corrected" : "w = beta V", g.layer, g.where[0], g.where[1], g.where[2], g.far,
                        g.core);
            EXPECT_LE(g.far, 1e-10);
            EXPECT_LE(g.core, 1e-10);
            if (!consistent)
              {
                if (previous > 0)
                  EXPECT_LT(g.layer, previous);
                previous = g.layer;
                EXPECT_GT(g.layer, 1e-2); // the error the correction is for is there
                continue;
              }
            std::printf("    correction: %zu node rows, max |gamma - beta| %.3f, least-squares residual %.2e after %u "
                        "iterations\n",
                        cr.rows, cr.max_change, cr.residual, cr.iterations);
            EXPECT_LE(g.layer, 1e-2); // the target
            EXPECT_LT(cr.max_change, 0.3);
          }
    }
}

// Issue 14: PD cells without elements (FE_Nothing, the coupled model's form) against the inert,
// massless dofs they had before. The dofs fall by those of the vertices touched only by PD cells
// (counted here from the cells' roles), every remaining node keeps its mass bit for bit (the PD
// cells added exact zeros), and the V4 patch test gives the same forces: to round-off, since the
// consistency correction's rows follow the dof numbering, which changes.
TEST(Coupling, FeNothingMatchesInertDofs)
{
  auto cube = [](const bool roles) {
    const double L = 18e-3, core_half = 3e-3;
    return std::make_unique<Coupled>(
      shard::testing::box(3, "0.018, 0.018, 0.018", "18, 18, 18", 1e-3, 1, "assembled") + shard::testing::steel(),
      Vector3d::Constant(0.5 * L - core_half), Vector3d::Constant(0.5 * L + core_half), 0.5e-3, 2.0,
      coupling::Profile::linear, true, std::function<void(coupling::BlendedRegion &)>{}, roles);
  };
  const auto inert = cube(false), nothing = cube(true);
  EXPECT_FALSE(inert->fe->has_cell_roles());
  EXPECT_TRUE(nothing->fe->has_cell_roles());

  std::set<unsigned int> pd_vertices, fe_vertices;
  std::size_t            pd_cells = 0;
  for (const auto &cell : inert->tria.active_cell_iterators())
    {
      const bool fe_cell = inert->region.fe_weight(cell->active_cell_index()) > 0;
      pd_cells += fe_cell ? 0 : 1;
      for (const auto v : cell->vertex_indices())
        (fe_cell ? fe_vertices : pd_vertices).insert(cell->vertex_index(v));
    }
  std::size_t pd_only = 0;
  for (const auto v : pd_vertices)
    pd_only += fe_vertices.count(v) ? 0 : 1;
  std::printf("  %zu PD cells, %zu vertices touched only by them; dofs %u -> %u\n", pd_cells, pd_only,
              static_cast<unsigned>(inert->fe->n_dofs()), static_cast<unsigned>(nothing->fe->n_dofs()));
  EXPECT_GT(pd_only, 0u);
  EXPECT_EQ(nothing->fe->n_dofs() + 3 * pd_only, inert->fe->n_dofs());

  // Dofs matched by support point and component.
  auto by_point = [](const Coupled &c) {
    std::map<std::array<long long, 4>, types::global_dof_index> m;
    const auto comp = c.dof_components();
    for (const auto &[dof, x] : c.support_points())
      m[{std::llround(x[0] * 1e9), std::llround(x[1] * 1e9), std::llround(x[2] * 1e9), comp[dof]}] = dof;
    return m;
  };
  const auto a = by_point(*inert), b = by_point(*nothing);
  ASSERT_EQ(b.size(), nothing->fe->n_dofs());
  for (const auto &[key, dof] : b)
    {
      ASSERT_EQ(a.count(key), 1u);
      EXPECT_EQ(nothing->fe->lumped_mass()[dof], inert->fe->lumped_mass()[a.at(key)]);
    }

  const auto g1 = patch_test(*inert), g2 = patch_test(*nothing);
  double     worst = 0, largest = 0;
  for (const auto &[key, dof] : b)
    {
      largest = std::max(largest, std::abs(inert->fe->total_force()[a.at(key)]));
      worst   = std::max(worst, std::abs(nothing->fe->total_force()[dof] - inert->fe->total_force()[a.at(key)]));
    }
  std::printf("  V4 layer %.6e / %.6e, away %.2e / %.2e, free particles %.2e / %.2e; max nodal force difference / max "
              "force %.2e; correction rows %zu / %zu, max |gamma - beta| %.6f / %.6f\n",
              g1.layer, g2.layer, g1.far, g2.far, g1.core, g2.core, worst / largest, inert->system->correction().rows,
              nothing->system->correction().rows, inert->system->correction().max_change,
              nothing->system->correction().max_change);
  EXPECT_NEAR(g2.layer, g1.layer, 1e-6 * g1.layer);
  EXPECT_LE(g2.far, 1e-10);
  EXPECT_LE(g2.core, 1e-10);
  EXPECT_LE(worst, 1e-9 * largest);
  EXPECT_EQ(nothing->system->correction().rows, inert->system->correction().rows);
}

// Issue 14: cells change role during a rigid translation. A free cube moving at v0 has its PD cells
// turned FE at step 10 (their particles tied, the nodes inside them back, filled from the
// particles' affine fit) and PD again at step 20. A uniform motion must come through exactly: u =
// v0 t and v = v0 at every node and particle, the momentum M v0, and the dof count goes from the
// mesh's minus the vertices inside PD cells (counted here from the roles) to all of them and back.
TEST(Coupling, RigidTranslationThroughSwitches)
{
  Coupled c(30e-3, 15, 1e-3, 7.5e-3, 2.0, coupling::Profile::cubic, "assembled", false);
  const std::vector<std::uint8_t> initial = c.region.fe_cell, all(initial.size(), 1);
  std::set<unsigned int>          pd_vertices, fe_vertices;
  for (const auto &cell : c.tria.active_cell_iterators())
    for (const auto v : cell->vertex_indices())
      (initial[cell->active_cell_index()] ? fe_vertices : pd_vertices).insert(cell->vertex_index(v));
  std::size_t pd_only = 0;
  for (const auto v : pd_vertices)
    pd_only += fe_vertices.count(v) ? 0 : 1;
  const std::size_t pd_cells = std::count(initial.begin(), initial.end(), 0);
  const types::global_dof_index mesh_dofs = 3 * 16 * 16 * 16;
  ASSERT_GT(pd_cells, 0u);
  EXPECT_EQ(c.fe->n_dofs(), mesh_dofs - 3 * pd_only);

  const Vector3d v0(1.0, -2.0, 0.5);
  c.set_velocity([&](const Vector3d &) { return v0; });
  time::VelocityVerlet integrator(*c.system);
  integrator.initialise(0.0);
  const double dt = 0.5 * c.system->stable_time_step(), M = rho * std::pow(c.L, 3);
  double       worst_u = 0, worst_v = 0, worst_p = 0;
  auto         check   = [&]() {
    const double t    = integrator.time();
    const auto   comp = c.dof_components();
    for (const auto &[dof, x] : c.support_points())
      {
        worst_u = std::max(worst_u, std::abs(c.fe->displacement()[dof] - v0[comp[dof]] * t) / (v0.norm() * t));
        worst_v = std::max(worst_v, std::abs(c.fe->velocity()[dof] - v0[comp[dof]]) / v0.norm());
      }
    for (std::size_t i = 0; i < c.pd->size(); ++i)
      {
        worst_u = std::max(worst_u, (c.pd->displacement(i) - v0 * t).norm() / (v0.norm() * t));
        worst_v = std::max(worst_v, (c.pd->velocity(i) - v0).norm() / v0.norm());
      }
    worst_p = std::max(worst_p, (c.momentum(comp) - M * v0).norm() / (M * v0.norm()));
  };
  for (int k = 1; k <= 30; ++k)
    {
      integrator.step(dt);
      if (k == 10 || k == 20)
        {
          c.region.set_roles(k == 10 ? all : initial, *c.pd);
          const auto r = c.system->rebuild(c.region);
          std::printf("  step %d: %zu cells to PD, %zu to FE, dofs %u -> %u (%zu copied, %zu filled), %zu tied\n", k,
                      r.roles.to_particles, r.roles.to_elements, static_cast<unsigned>(r.roles.dofs_before),
                      static_cast<unsigned>(r.roles.dofs_after), r.roles.copied, r.roles.filled, r.n_tied);
          EXPECT_EQ(r.roles.dofs_after, k == 10 ? mesh_dofs : mesh_dofs - 3 * pd_only);
          EXPECT_EQ(k == 10 ? r.roles.to_elements : r.roles.to_particles, pd_cells);
          EXPECT_EQ(r.roles.filled, k == 10 ? 3 * pd_only : 0u);
          EXPECT_EQ(r.n_tied, k == 10 ? c.pd->size() : c.system->n_tied());
        }
      check();
    }
  std::printf("  rigid translation through two switches (%zu PD cells, %zu vertices inside them): max |u - v0 t| / "
              "|v0 t| = %.2e, max |v - v0| / |v0| = %.2e, max |P - M v0| / |M v0| = %.2e\n",
              pd_cells, pd_only, worst_u, worst_v, worst_p);
  EXPECT_LE(worst_u, 1e-12);
  EXPECT_LE(worst_v, 1e-12);
  EXPECT_LE(worst_p, 1e-12);
  EXPECT_EQ(c.fe->n_dofs(), mesh_dofs - 3 * pd_only);
}

// Issue 14: the consistency correction after a change of roles. In the V4 cube (linear layer of
// 2 horizons) the PD cells of the slab nearest x = 0 get their elements back (their particles
// tied). Three systems with the new roles:
//   a rebuild that solves over all tied particles (CorrectionScope::all) must equal a fresh
//   set-up with those roles (T8): the same dofs, tied particles and weights (to round-off: the
//   same equations in the same order);
//   the default rebuild solves only for the tied particles that reach a node of a changed cell:
//   fewer unknowns, the weights of the particles whose cells share no vertex with a changed cell
//   exactly kept, and the patch test still within the V4 target (1e-2 E eps dx^2), with no force
//   away from the layer. Switching the slab back: over all, the set-up's weights; locally (from
//   the fresh system), the V4 target again.
TEST(Coupling, RebuildCorrectsTheChangedCellsOnly)
{
  const double L = 18e-3, core_half = 3e-3;
  auto cube = [&](const std::function<void(Coupled &)> &hook) {
    return std::make_unique<Coupled>(
      shard::testing::box(3, "0.018, 0.018, 0.018", "18, 18, 18", 1e-3, 1, "assembled") + shard::testing::steel(),
      Vector3d::Constant(0.5 * L - core_half), Vector3d::Constant(0.5 * L + core_half), 0.5e-3, 2.0,
      coupling::Profile::linear, true, std::function<void(coupling::BlendedRegion &)>{}, true, hook);
  };
  auto local = cube({}), all = cube({});
  const std::vector<std::uint8_t> initial = local->region.fe_cell;
  double                          x0      = L;
  for (const auto &cell : local->tria.active_cell_iterators())
    if (!initial[cell->active_cell_index()])
      x0 = std::min(x0, cell->center()[0]);
  std::vector<std::uint8_t> roles = initial;
  std::set<unsigned int>    changed_vertices;
  std::size_t               n_changed = 0;
  for (const auto &cell : local->tria.active_cell_iterators())
    if (!initial[cell->active_cell_index()] && cell->center()[0] < x0 + 0.5e-3)
      {
        roles[cell->active_cell_index()] = 1, ++n_changed;
        for (const auto v : cell->vertex_indices())
          changed_vertices.insert(cell->vertex_index(v));
      }
  ASSERT_GT(n_changed, 0u);
  const std::size_t pd_cells = std::count(initial.begin(), initial.end(), 0);
  const auto fresh = cube([&](Coupled &c) {
    c.region.set_roles(roles, *c.pd);
    c.pd->set_tied(c.region.tied);
  });

  // The weights before, by particle (the local numbering does not change in a rebuild).
  auto weights = [](const Coupled &c) {
    std::map<std::int32_t, double> w;
    for (std::size_t k = 0; k < c.system->n_tied(); ++k)
      w[c.system->tied_particle(k)] = c.system->subtraction_weight(k);
    return w;
  };
  const auto before = weights(*local);
  const auto full_initial = local->system->correction();
  local->region.set_roles(roles, *local->pd);
  all->region.set_roles(roles, *all->pd);
  const auto rl = local->system->rebuild(local->region);
  const auto ra = all->system->rebuild(all->region, coupling::CorrectionScope::all);
  const auto &cl = local->system->correction(), &ca = all->system->correction(), &cf = fresh->system->correction();
  std::printf("  %zu of %zu PD cells to FE: dofs %u -> %u, tied %zu -> %zu; correction unknowns (rows): fresh %zu (%zu), "
              "rebuild over all %zu (%zu), local %zu (%zu); residual fresh %.2e, local %.2e; at set-up %zu (%zu)\n",
              n_changed, pd_cells, static_cast<unsigned>(rl.roles.dofs_before), static_cast<unsigned>(rl.roles.dofs_after),
              before.size(), rl.n_tied, cf.columns, cf.rows, ca.columns, ca.rows, cl.columns, cl.rows, cf.residual,
              cl.residual, full_initial.columns, full_initial.rows);

  // T8: the rebuild over all tied particles is a fresh set-up.
  ASSERT_EQ(all->fe->n_dofs(), fresh->fe->n_dofs());
  ASSERT_EQ(all->system->n_tied(), fresh->system->n_tied());
  ASSERT_EQ(local->system->n_tied(), fresh->system->n_tied());
  EXPECT_EQ(ra.n_tied, fresh->system->n_tied());
  EXPECT_EQ(ca.columns, cf.columns);
  EXPECT_EQ(ca.rows, cf.rows);
  const auto wf = weights(*fresh), wa = weights(*all), wl = weights(*local);
  double     largest = 0, worst_all = 0;
  for (const auto &[i, w] : wf)
    {
      ASSERT_EQ(wa.count(i), 1u);
      ASSERT_EQ(wl.count(i), 1u);
      largest   = std::max(largest, std::abs(w));
      worst_all = std::max(worst_all, std::abs(wa.at(i) - w));
    }
  EXPECT_LE(worst_all, 1e-12 * largest);

  // The local correction: fewer unknowns, the weights away from the change kept exactly.
  EXPECT_LT(cl.columns, ca.columns / 2);
  std::vector<std::uint8_t> near_change(local->tria.n_active_cells(), 0);
  for (const auto &c : local->tria.active_cell_iterators())
    for (const auto v : c->vertex_indices())
      near_change[c->active_cell_index()] |= changed_vertices.count(c->vertex_index(v)) > 0 ? 1 : 0;
  std::size_t kept = 0, away = 0;
  for (const auto &[i, w] : before)
    {
      if (near_change[local->region.host_cell[i]])
        continue;
      ++away;
      kept += wl.at(i) == w ? 1 : 0;
    }
  std::printf("  tied particles whose cell shares no vertex with a changed cell: %zu, weight kept exactly: %zu\n", away,
              kept);
  EXPECT_GT(away, before.size() / 2);
  EXPECT_EQ(kept, away);

  // The V4 patch test (once per system: it leaves the particles' incremental law state behind).
  const auto ga = patch_test(*all), gl = patch_test(*local);
  std::printf("  V4 layer after the change: rebuild over all (= fresh) %.4e, local %.4e; away from the layer %.1e / "
              "%.1e; free particles %.1e / %.1e\n",
              ga.layer, gl.layer, ga.far, gl.far, ga.core, gl.core);
  EXPECT_LE(gl.layer, 1e-2);
  for (const auto &g : {ga, gl})
    {
      EXPECT_LE(g.far, 1e-10);
      EXPECT_LE(g.core, 1e-10);
    }

  // And back, the slab PD again: a solve over all gives the set-up's weights; the local one,
  // from the fresh system with the slab FE, the V4 target.
  all->region.set_roles(initial, *all->pd);
  all->system->rebuild(all->region, coupling::CorrectionScope::all);
  fresh->region.set_roles(initial, *fresh->pd);
  const auto back = fresh->system->rebuild(fresh->region);
  const auto wb = weights(*all), wfb = weights(*fresh);
  double     worst_back = 0, worst_local = 0;
  for (const auto &[i, w] : before)
    {
      worst_back  = std::max(worst_back, std::abs(wb.at(i) - w));
      worst_local = std::max(worst_local, std::abs(wfb.at(i) - w));
    }
  const auto &cb = fresh->system->correction();
  const auto  gb = patch_test(*fresh);
  std::printf("  back to the initial roles: tied %zu (%zu at set-up); over all: max |w - w(set-up)| / max |w| = %.2e; "
              "local: %zu unknowns (%zu rows), max |w - w(set-up)| / max |w| = %.2e, V4 layer %.4e, away %.1e\n",
              back.n_tied, before.size(), worst_back / largest, cb.columns, cb.rows, worst_local / largest, gb.layer,
              gb.far);
  EXPECT_EQ(back.n_tied, before.size());
  EXPECT_LE(worst_back, 1e-12 * largest);
  EXPECT_LT(cb.columns, ca.columns / 2);
  EXPECT_LE(gb.layer, 1e-2);
  EXPECT_LE(gb.far, 1e-10);
  EXPECT_LE(gb.core, 1e-10);
}

// Issue 14: a checkpoint after a change of roles. A free cube vibrating (the V5 field) has all
// its PD cells turned FE at step 5 (a local correction) and is saved at step 8 (particles: their
// tied flags and weight corrections with the other state fields; the far field through
// Triangulation::save). A system built again from the deck, which has the deck's roles, takes
// the saved roles and weights from the checkpoint (CoupledSystem::restore) and must continue as
// the uninterrupted run did, bit for bit over 6 more steps: the nodes' and particles' u and v,
// the weights, the energy.
TEST(Coupling, RestartAfterAChangeOfRoles)
{
  const std::string folder = "output/restart_after_roles";
  std::filesystem::remove_all(folder);
  std::filesystem::create_directories(folder);
  auto make = [](const std::string &mesh) {
    return std::make_unique<Coupled>(
      shard::testing::box(3, "0.03, 0.03, 0.03", "15, 15, 15", 1e-3, 1, "assembled") + shard::testing::steel(),
      Vector3d::Constant(7.5e-3), Vector3d::Constant(22.5e-3), 1e-3, 2.0, coupling::Profile::cubic, true,
      std::function<void(coupling::BlendedRegion &)>{}, true, std::function<void(Coupled &)>{}, mesh);
  };
  auto       a = make("");
  const auto initial = a->region.fe_cell;
  const std::vector<std::uint8_t> all(initial.size(), 1);
  a->set_velocity([](const Vector3d &x) {
    const double s = std::sin(M_PI * x[0] / 0.03) * std::sin(M_PI * x[1] / 0.03) * std::sin(M_PI * x[2] / 0.03);
    return Vector3d(0.2 * s, -0.1 * s, 0.3 * s);
  });
  time::VelocityVerlet ia(*a->system);
  ia.initialise(0.0);
  const double dt = 0.5 * a->system->stable_time_step();
  for (int k = 1; k <= 8; ++k)
    {
      ia.step(dt);
      if (k == 5)
        {
          a->region.set_roles(all, *a->pd);
          a->system->rebuild(a->region);
        }
    }
  ASSERT_GT(std::count(initial.begin(), initial.end(), 0), 0);
  a->pd->save_checkpoint(folder);
  const auto scalars = a->fe->save_checkpoint(folder + "/mesh");
  const double t = ia.time(), E0 = ia.initial_stored_energy();
  const unsigned long steps = ia.n_steps();
  for (int k = 0; k < 6; ++k)
    ia.step(dt);

  auto b = make(folder + "/mesh");
  EXPECT_NE(b->fe->n_dofs(), a->fe->n_dofs()); // the deck's roles
  b->pd->load_checkpoint(folder);
  EXPECT_TRUE(b->system->restore(b->region));
  b->fe->load_checkpoint(scalars);
  EXPECT_EQ(b->region.fe_cell, all);
  ASSERT_EQ(b->fe->n_dofs(), a->fe->n_dofs());
  ASSERT_EQ(b->system->n_tied(), a->system->n_tied());
  for (std::size_t k = 0; k < a->system->n_tied(); ++k)
    {
      ASSERT_EQ(b->system->tied_particle(k), a->system->tied_particle(k));
      ASSERT_EQ(b->system->subtraction_weight(k), a->system->subtraction_weight(k));
    }
  time::VelocityVerlet ib(*b->system);
  ib.restore(t, steps, E0);
  for (int k = 0; k < 6; ++k)
    ib.step(dt);
  std::size_t differ = 0;
  for (types::global_dof_index g = 0; g < a->fe->n_dofs(); ++g)
    differ += a->fe->displacement()[g] != b->fe->displacement()[g] || a->fe->velocity()[g] != b->fe->velocity()[g];
  for (std::size_t i = 0; i < a->pd->size(); ++i)
    for (int d = 0; d < 3; ++d)
      differ += a->pd->u[d][i] != b->pd->u[d][i] || a->pd->v[d][i] != b->pd->v[d][i];
  std::printf("  restart after a change of roles (%u dofs, %zu tied): %zu values differ after 6 steps; energy %.17g / "
              "%.17g\n",
              static_cast<unsigned>(a->fe->n_dofs()), a->system->n_tied(), differ, a->system->energies().total(),
              b->system->energies().total());
  EXPECT_EQ(differ, 0u);
  EXPECT_EQ(a->system->energies().total(), b->system->energies().total());
  EXPECT_GT(a->system->energies().kinetic, 0.0);
}

namespace
{
  /// V5: a free coupled cube (30 mm, h = 2 mm, dx = 1 mm, cubic layer of 2 horizons) set
  /// vibrating by a smooth velocity field on the nodes and the free particles; the total energy
  /// (FE kinetic + FE strain - the particles' FE share + PD strain + PD kinetic) over `steps`
  /// steps of 0.5 x the stable step must stay within 1e-3 of the input, and (no external force,
  /// sum_a N_a = 1) the momentum to 1e-10. All particles are tied here: the core is too small for
  /// a free family at this spacing.
  void
  free_vibration(const int steps)
  {
    Coupled    c(30e-3, 15, 1e-3, 3e-3, 2.0, coupling::Profile::cubic);
    const auto comp = c.dof_components();
    auto velocity = [&](const Vector3d &x) {
      const double s = std::sin(M_PI * x[0] / c.L) * std::sin(M_PI * x[1] / c.L) * std::sin(M_PI * x[2] / c.L);
      return Vector3d(0.2 * s, -0.1 * s, 0.3 * s);
    };
    c.set_velocity(velocity);
    auto momentum = [&]() { return c.momentum(comp); };
    time::VelocityVerlet integrator(*c.system);
    integrator.initialise(0.0);
    const double   dt = 0.5 * c.system->stable_time_step();
    const double   E0 = c.system->energies().total();
    const Vector3d P0 = momentum();
    double         worst = 0, strain_max = 0, p_worst = 0;
    for (int k = 0; k < steps; ++k)
      {
        integrator.step(dt);
        const auto e = c.system->energies();
        worst        = std::max(worst, std::abs(e.total() - E0) / E0);
        strain_max   = std::max(strain_max, e.strain / E0);
        p_worst      = std::max(p_worst, (momentum() - P0).norm() / P0.norm());
      }
    std::printf("  V6 (free coupled body, %d steps): |P0| = %.4g kg m/s, max |P - P0| / |P0| = %.3e\n", steps, P0.norm(),
                p_worst);
    EXPECT_LE(p_worst, 1e-10);
    std::printf("  V5 (%d steps, dt %.3g s): %zu particles (%zu tied), input energy %.4g J, max |E - E0| / E0 = %.3e, "
                "largest strain share %.3f\n",
                steps, dt, c.pd->size(), c.system->n_tied(), E0, worst, strain_max);
    EXPECT_LE(worst, 1e-3);
    EXPECT_GT(strain_max, 0.05); // the energy did move into the springs
  }
} // namespace

TEST(Coupling, EnergyOfAFreeVibration)
{
  free_vibration(300); // the default suite's short form
}

TEST(LongCoupling, EnergyOfAFreeVibrationV5)
{
  free_vibration(10000); // the V5 (label long: about 7 minutes)
}

TEST(Coupling, HangingNodesInTheLayer)
{
  // A cube of 16 mm on 1 mm elements refined once (to 0.5 mm = dx) over x < 8 mm, so that the
  // refinement's hanging nodes lie in tied cells of the layer (core [5, 11]^3 mm, cubic layer of
  // 2 horizons: the refinement plane cuts the core and the layer). The tie passes the hanging
  // dofs' forces to their masters (u_h = sum_j c_hj u_j, so f_j += c_hj f_h): the mass split
  // stays exact, the consistent weights still pass V4, and momentum and energy are conserved as
  // on a conforming mesh.
  const std::string deck =
    shard::testing::box(3, "0.016, 0.016, 0.016", "16, 16, 16", 1e-3, 1, "assembled", 0.5,
                        "  set local refinements = 1\n  set refine box lower = 0, 0, 0\n"
                        "  set refine box upper = 0.008, 0.016, 0.016\n") +
    shard::testing::steel();
  auto make = [&] {
    return std::make_unique<Coupled>(deck, Vector3d::Constant(5e-3), Vector3d::Constant(11e-3), 0.5e-3, 2.0,
                                     coupling::Profile::cubic);
  };
  {
    auto c = make();
    EXPECT_GT(c->system->n_hanging(), 0u);
    EXPECT_GT(c->fe->get_hanging_constraints().n_constraints(), 0u);
    double m_free = 0;
    for (std::size_t i = 0; i < c->pd->size(); ++i)
      if (!c->pd->is_tied(i))
        m_free += c->pd->mass(i);
    const double exact = rho * std::pow(16e-3, 3), total = c->fe->total_mass() + m_free;
    const auto g = patch_test(*c);
    std::printf("  hanging nodes: %zu hanging dofs in tied cells, %zu tied particles; mass / exact - 1 = %.3g; V4 "
                "corrected: layer %.3e (at %.4g %.4g %.4g), away %.3e, free particles %.3e\n",
                c->system->n_hanging(), c->system->n_tied(), total / exact - 1, g.layer, g.where[0], g.where[1],
                g.where[2], g.far, g.core);
    EXPECT_NEAR(total / exact, 1.0, 1e-12);
    EXPECT_LE(g.layer, 1e-2);
    EXPECT_LE(g.far, 1e-10);
    EXPECT_LE(g.core, 1e-10);
  }
  {
    auto       c    = make();
    const auto comp = c->dof_components();
    auto velocity = [&](const Vector3d &x) {
      const double s = std::sin(M_PI * x[0] / 16e-3) * std::sin(M_PI * x[1] / 16e-3) * std::sin(M_PI * x[2] / 16e-3);
      return Vector3d(0.2 * s + 0.1, -0.1 * s, 0.3 * s);
    };
    const std::size_t    n_free = c->set_velocity(velocity);
    time::VelocityVerlet integrator(*c->system);
    integrator.initialise(0.0);
    const double   dt = 0.5 * c->system->stable_time_step();
    const double   E0 = c->system->energies().total();
    const Vector3d P0 = c->momentum(comp);
    double         worst = 0, p_worst = 0;
    for (int k = 0; k < 300; ++k)
      {
        integrator.step(dt);
        worst   = std::max(worst, std::abs(c->system->energies().total() - E0) / E0);
        p_worst = std::max(p_worst, (c->momentum(comp) - P0).norm() / P0.norm());
      }
    std::printf("  hanging nodes, 300 steps of %.3g s, %zu free particles: max |E - E0| / E0 = %.3e, "
                "max |P - P0| / |P0| = %.3e\n",
                dt, n_free, worst, p_worst);
    EXPECT_GT(n_free, 0u);
    EXPECT_LE(worst, 1e-3);
    EXPECT_LE(p_worst, 1e-10);
  }
}

TEST(Coupling, WeightedOperatorsAgree)
{
  // The FE weight reaches the stiffness through both operators (assembled Trilinos matrix and
  // deal.II MatrixFree): the same patch test must give the same nodal forces.
  Coupled    a(18e-3, 18, 0.5e-3, 3e-3, 2.0, coupling::Profile::cubic, "assembled");
  Coupled    b(18e-3, 18, 0.5e-3, 3e-3, 2.0, coupling::Profile::cubic, "matrix-free");
  const auto ga = patch_test(a), gb = patch_test(b);
  double     diff = 0, scale = 0;
  for (types::global_dof_index k = 0; k < a.fe->n_dofs(); ++k)
    {
      diff  = std::max(diff, std::abs(a.fe->total_force()[k] - b.fe->total_force()[k]));
      scale = std::max(scale, std::abs(a.fe->internal_force()[k]));
    }
  std::printf("  assembled vs matrix-free: max nodal force difference / max internal force = %.3e; layer ghost %.6e vs %.6e\n",
              diff / scale, ga.layer, gb.layer);
  EXPECT_LE(diff / scale, 1e-12);
  EXPECT_GT(scale, 0);
}

namespace
{
  /// The mean x velocity of the FE nodes of the cross-section at x (a probe of the bar).
  template <int dim>
  double
  section_velocity(const fem::ElasticFarField<dim> &fe, const std::map<types::global_dof_index, Point<dim>> &points,
                   const std::vector<unsigned int> &comp, const double x)
  {
    double sum = 0;
    int    n   = 0;
    for (const auto &[dof, p] : points)
      if (comp[dof] == 0 && std::abs(p[0] - x) < 1e-9)
        sum += fe.velocity()[dof], ++n;
    return n ? sum / n : 0.0;
  }
} // namespace

namespace
{
  /// A V3 case: a raised-cosine velocity pulse of `pulse` seconds enters a free steel bar
  /// (length x w x w, h = 1 mm) at x = 0 and crosses a PD core x in [core_lo, core_hi] (all of the
  /// section, dx = 0.5 mm) blended over `layers` horizons on each side. Reference: the same bar
  /// all FE with the same dt. Reflected: the largest difference of the section velocity at
  /// x_reflected between the two runs once the incident pulse has passed (t > t_reflected), over
  /// the incident peak; transmitted: the peak at x_transmitted (t > t_transmitted) against the FE
  /// run's.
  struct WaveCase
  {
    double length, width, pulse, core_lo, core_hi, x_reflected, t_reflected, x_transmitted, t_transmitted, end;
    unsigned int cells_along;
  };
  struct WaveResult
  {
    double incident = 0, reflected = 0, transmitted = 0;
  };

  template <int dim>
  WaveResult
  wave_through_layers(const WaveCase &w, const coupling::Profile profile, const double layers, const bool consistent)
  {
    const std::string T     = std::to_string(w.pulse);
    const std::string pulse = std::string("if(t < ") + T + ", 0.5 * (1 - cos(2 * pi * t / " + T + ")), 0); 0" +
                              (dim == 3 ? "; 0" : "");
    const std::string W     = std::to_string(w.width);
    const std::string n     = std::to_string(static_cast<int>(std::lround(w.width / 1e-3)));
    const std::string text  = shard::testing::box(dim, std::to_string(w.length) + ", " + W + (dim == 3 ? ", " + W : ""),
                                                 std::to_string(w.cells_along) + ", " + n + (dim == 3 ? ", " + n : ""),
                                                 w.end, 1, "assembled") +
                             shard::testing::steel() + shard::testing::boundary(0, "velocity", "x", pulse);
    CoupledT<dim> c(text, Vector3d(w.core_lo, -0.001, -0.001), Vector3d(w.core_hi, w.width + 0.001, w.width + 0.001),
                    0.5e-3, layers, profile, consistent);
    io::Input                                 input = shard::testing::parse(text);
    parallel::distributed::Triangulation<dim> tria(MPI_COMM_WORLD);
    io::create_mesh(input, tria);
    fem::ElasticFarField<dim> reference(input, tria);
    const auto   points = c.support_points();
    const auto   comp   = c.dof_components();
    // The reference (no PD cells) numbers its dofs differently: its own points and components.
    std::map<types::global_dof_index, Point<dim>> reference_points;
    DoFTools::map_dofs_to_support_points(reference.get_mapping(), reference.get_dof_handler(), reference_points);
    std::vector<unsigned int> reference_comp(reference.n_dofs());
    {
      const auto                          &element = reference.get_dof_handler().get_fe();
      std::vector<types::global_dof_index> dofs(element.n_dofs_per_cell());
      for (const auto &cell : reference.get_dof_handler().active_cell_iterators())
        {
          cell->get_dof_indices(dofs);
          for (unsigned int k = 0; k < dofs.size(); ++k)
            reference_comp[dofs[k]] = element.system_to_component_index(k).first;
        }
    }
    const double dt     = 0.5 * c.system->stable_time_step();
    time::VelocityVerlet a(*c.system), b(reference);
    a.initialise(0.0), b.initialise(0.0);
    WaveResult r;
    double     peak_fe = 0, peak_c = 0;
    while (a.time() < w.end)
      {
        a.step(dt), b.step(dt);
        const double t   = a.time();
        const double v1c = section_velocity<dim>(*c.fe, points, comp, w.x_reflected);
        const double v1f = section_velocity<dim>(reference, reference_points, reference_comp, w.x_reflected);
        if (t < w.t_reflected)
          r.incident = std::max(r.incident, v1f);
        else
          r.reflected = std::max(r.reflected, std::abs(v1c - v1f));
        if (t > w.t_transmitted)
          {
            peak_c  = std::max(peak_c, section_velocity<dim>(*c.fe, points, comp, w.x_transmitted));
            peak_fe = std::max(peak_fe, section_velocity<dim>(reference, reference_points, reference_comp, w.x_transmitted));
          }
      }
    r.reflected /= r.incident;
    r.transmitted = peak_c / peak_fe - 1;
    std::printf("  V3 %dD (%g x %g mm, pulse %g us, %s, %.0f horizons, %s, %zu particles, %zu tied, %lu steps of %.3g s): "
                "incident peak %.4f m/s, reflected / incident %.4f, transmitted %+.3f %%\n",
                dim, 1e3 * w.length, 1e3 * w.width, 1e6 * w.pulse,
                profile == coupling::Profile::linear ? "linear" : "cubic", layers, consistent ? "corrected" : "w = beta V",
                c.pd->size(), c.system->n_tied(), a.n_steps(), dt, r.incident, r.reflected, 100 * r.transmitted);
    return r;
  }
} // namespace

namespace
{
  using Layer = std::pair<coupling::Profile, double>; ///< profile, width in horizons
  const std::vector<Layer> all_layers{
    {coupling::Profile::linear, 2.0}, {coupling::Profile::linear, 3.0}, {coupling::Profile::cubic, 2.0}, {coupling::Profile::cubic, 3.0}};

  /// The layers given (default: both profiles, 2 and 3 horizons): the incident peak above
  /// `incident`, the transmitted peak within 2 %, and (when `reflected` > 0) the reflection at
  /// most `reflected` of the incident.
  template <int dim>
  void
  check_waves(const WaveCase &w, const double incident, const double reflected, const std::vector<Layer> &layer_set = all_layers)
  {
    for (const auto &[profile, layers] : layer_set)
      {
        const auto r = wave_through_layers<dim>(w, profile, layers, true);
        EXPECT_GT(r.incident, incident);
        if (reflected > 0)
          EXPECT_LE(r.reflected, reflected);
        EXPECT_LT(std::abs(r.transmitted), 0.02);
      }
  }

  // The smooth pulse of V3 (docs/validation.md: so that PD dispersion does not dominate): a 6 us
  // raised cosine (wavelength about 31 mm, k delta = 0.3) in a 150 mm bar of 4 mm section, core
  // [72, 78] mm, probes at 30 mm (reflected, t > 13 us) and 120 mm (transmitted, t > 20 us).
  const WaveCase smooth_pulse{0.15, 0.004, 6e-6, 0.072, 0.078, 0.03, 13e-6, 0.12, 20e-6, 3.5e-5, 150};
} // namespace

TEST(Coupling, WaveThroughTheLayersV3)
{
  // The targets, asserted: reflected at most 1 % of the incident, transmitted within 2 %.
  // The default suite runs the narrow linear and the wide cubic layer in 3D (each profile and
  // width once; 2D runs all four); LongCoupling.WaveThroughTheLayersV3OtherLayers the other two.
  check_waves<3>(smooth_pulse, 0.9, 0.01, {{coupling::Profile::linear, 2.0}, {coupling::Profile::cubic, 3.0}});
}

TEST(LongCoupling, WaveThroughTheLayersV3OtherLayers)
{
  check_waves<3>(smooth_pulse, 0.9, 0.01, {{coupling::Profile::linear, 3.0}, {coupling::Profile::cubic, 2.0}});
}

TEST(Coupling, WaveThroughTheLayersV3In2D)
{
  // V3 in 2D (plane strain): the same pulse along a free 150 x 4 mm strip; targets as in 3D.
  check_waves<2>(smooth_pulse, 0.9, 0.01);
}

TEST(Coupling, WaveThroughTheLayersV3ShortPulse)
{
  // The harder form: a 2 us pulse (wavelength about 10 mm, k delta = 0.9) in a 60 x 4 x 4 mm bar,
  // core [27, 33] mm, probes at 12 and 48 mm. The PD core's dispersion and surface effect show:
  // reflected 1.5-2.2 % (printed, above the 1 % target, not asserted), transmitted asserted
  // within 2 %.
  check_waves<3>(WaveCase{0.06, 0.004, 2e-6, 0.027, 0.033, 0.012, 5e-6, 0.048, 8e-6, 1.4e-5, 60}, 0.5, 0);
}

TEST(Coupling, UnitWeightReproducesTheFarField)
{
  // beta = 0 everywhere: the elements' weight is 1, and the weighted far field must be the
  // unweighted one to round-off (mass, and K u for a random u), for both operators.
  for (const std::string op : {"assembled", "matrix-free"})
    {
      const auto input = shard::testing::parse(shard::testing::box(3, "0.01, 0.006, 0.004", "5, 3, 2", 1e-5, 1, op) +
                                               shard::testing::steel());
      parallel::distributed::Triangulation<3> tria(MPI_COMM_WORLD);
      io::create_mesh(input, tria);
      fem::ElasticFarField<3> plain(input, tria);
      fem::ElasticFarField<3> weighted(input, tria, [](const unsigned int, const Point<3> &) { return 1.0; });
      for (auto *f : {&plain, &weighted})
        for (types::global_dof_index k = 0; k < f->n_dofs(); ++k)
          f->displacement()[k] = 1e-6 * std::sin(1.0 + 3.7 * k);
      plain.compute_accelerations(0), weighted.compute_accelerations(0);
      double df = 0, dm = 0, sf = 0;
      for (types::global_dof_index k = 0; k < plain.n_dofs(); ++k)
        {
          df = std::max(df, std::abs(plain.internal_force()[k] - weighted.internal_force()[k]));
          dm = std::max(dm, std::abs(plain.lumped_mass()[k] - weighted.lumped_mass()[k]));
          sf = std::max(sf, std::abs(plain.internal_force()[k]));
        }
      std::printf("  weight 1, %s: max |K u| difference / max |K u| = %.3e, mass difference %.3e kg\n", op.c_str(),
                  df / sf, dm);
      EXPECT_LE(df, 1e-14 * sf);
      EXPECT_EQ(dm, 0.0);
    }
}

TEST(Coupling, MomentumWithFreeParticlesV6)
{
  // V6 on a coupled body with free particles in its core (64 of 21832): a smooth velocity
  // field with a net momentum, 40 steps; the total momentum (nodes + free particles) must stay.
  Coupled    c(16e-3, 16, 0.5e-3, 3e-3, 2.0, coupling::Profile::cubic);
  const auto comp = c.dof_components();
  auto velocity = [&](const Vector3d &x) {
    return Vector3d(1.0 + std::sin(300 * x[1]), 0.5 * std::cos(200 * x[0]), -0.3 + std::sin(250 * x[2]));
  };
  const std::size_t n_free = c.set_velocity(velocity);
  auto momentum = [&]() { return c.momentum(comp); };
  time::VelocityVerlet integrator(*c.system);
  integrator.initialise(0.0);
  const double   dt = 0.5 * c.system->stable_time_step();
  const Vector3d P0 = momentum();
  double         worst = 0;
  for (int k = 0; k < 40; ++k)
    {
      integrator.step(dt);
      worst = std::max(worst, (momentum() - P0).norm() / P0.norm());
    }
  std::printf("  V6 with %zu free particles: |P0| = %.4g kg m/s, max |P - P0| / |P0| over 40 steps = %.3e\n", n_free,
              P0.norm(), worst);
  EXPECT_GT(n_free, 0u);
  EXPECT_LE(worst, 1e-10);
}

TEST(Coupling, FreeCoupledImpactV6)
{
  // V6 for a free coupled impact: a steel sphere (r = 1.5 mm, free particles of body 1, 200 m/s)
  // hits the top face of a free steel cube (12 mm, h = 1 mm) whose upper middle is a PD core
  // reaching the face, blended over 2 horizons. Contact acts between the sphere and the target's
  // free and tied particles (the latter return it to the nodes through N_a). No external force:
  // the total momentum (nodes + free particles) must stay to 1e-10 of the sphere's, and the
  // contact must have moved a visible share of it into the target.
  const double L = 12e-3, dx = 0.5e-3, R = 1.5e-3;
  auto sphere = [&](coupling::BlendedRegion &r) {
    pd::Particles ball;
    pd::Shape     s;
    s.kind   = pd::Shape::Kind::sphere;
    s.centre = Vector3d(0.5 * L, 0.5 * L, L + R + 0.6e-3);
    s.radius = R;
    pd::fill_shape(ball, s, dx, pd::LatticeAlignment::centred, 1, 1, 3, 1.0);
    for (std::size_t i = 0; i < ball.size(); ++i)
      {
        r.particles.add(ball.position(i), ball.volume[i], 1, 1);
        r.host_cell.push_back(coupling::BlendedRegion::no_cell);
        r.beta.push_back(1.0);
      }
  };
  Coupled c(shard::testing::box(3, "0.012, 0.012, 0.012", "12, 12, 12", 1e-3, 1, "assembled") +
              shard::testing::steel(),
            Vector3d(3e-3, 3e-3, 7e-3), Vector3d(9e-3, 9e-3, 15e-3), dx, 2.0, coupling::Profile::cubic, true, sphere);
  const auto comp = c.dof_components();
  std::size_t n_ball = 0;
  for (std::size_t i = 0; i < c.pd->size(); ++i)
    if (c.pd->particles().body[i] == 1)
      ++n_ball, c.pd->v[2][i] = -200.0;
  time::VelocityVerlet integrator(*c.system);
  integrator.initialise(0.0);
  const double   dt = 0.5 * c.system->stable_time_step();
  const Vector3d P0 = c.momentum(comp);
  double         worst = 0;
  for (int k = 0; k < 160; ++k)
    {
      integrator.step(dt);
      worst = std::max(worst, (c.momentum(comp) - P0).norm() / P0.norm());
    }
  Vector3d P_ball = Vector3d::Zero();
  for (std::size_t i = 0; i < c.pd->size(); ++i)
    if (c.pd->particles().body[i] == 1)
      P_ball += c.pd->mass(i) * c.pd->velocity(i);
  const double moved = 1.0 - P_ball[2] / P0[2];
  std::printf("  V6 free coupled impact: %zu ball particles, %zu target particles (%zu tied), %lu steps, |P0| = %.4g "
              "kg m/s, max |P - P0| / |P0| = %.3e, share of P0 moved into the target %.3f\n",
              n_ball, c.pd->size() - n_ball, c.system->n_tied(), integrator.n_steps(), P0.norm(), worst, moved);
  EXPECT_LE(worst, 1e-10);
  EXPECT_GT(moved, 0.05);
}

TEST(Coupling, UnitBetaReproducesThePdRun)
{
  // beta = 1 everywhere (a core larger than the mesh): every cell is a PD cell, no particle is
  // tied, the elements carry weight 0 (inert, massless dofs), and the coupled run must be the
  // all-PD run of the same particles to round-off (same dt, 100 steps of a smooth vibration).
  Coupled c(shard::testing::box(3, "0.008, 0.008, 0.008", "8, 8, 8", 1e-3, 1, "assembled") + shard::testing::steel(),
            Vector3d::Constant(-1e-3), Vector3d::Constant(9e-3), 0.5e-3, 2.0, coupling::Profile::cubic);
  ASSERT_EQ(c.system->n_tied(), 0u);
  pd::Settings s = c.pd->settings();
  pd::PeridynamicSystem alone(c.region.particles, s, std::vector<pd::MaterialModel>{c.pd->model_of(0)},
                              std::vector<pd::RigidBody>{}, std::vector<pd::ParticleCondition>{}, MPI_COMM_NULL);
  ASSERT_EQ(alone.size(), c.pd->size());
  for (std::size_t i = 0; i < alone.size(); ++i)
    {
      const Vector3d x = alone.particles().position(i);
      const Vector3d v(std::sin(400 * x[1]), 0.5 * std::cos(300 * x[2]), -std::sin(350 * x[0]));
      for (int d = 0; d < 3; ++d)
        alone.v[d][i] = c.pd->v[d][i] = v[d];
    }
  const double         dt = 0.5 * alone.stable_time_step();
  time::VelocityVerlet a(*c.system), b(alone);
  a.initialise(0.0), b.initialise(0.0);
  for (int k = 0; k < 100; ++k)
    a.step(dt), b.step(dt);
  double du = 0, dv = 0, su = 0, sv = 0;
  for (std::size_t i = 0; i < alone.size(); ++i)
    {
      du = std::max(du, (c.pd->displacement(i) - alone.displacement(i)).norm());
      dv = std::max(dv, (c.pd->velocity(i) - alone.velocity(i)).norm());
      su = std::max(su, alone.displacement(i).norm());
      sv = std::max(sv, alone.velocity(i).norm());
    }
  std::printf("  beta = 1: %zu particles, none tied; after 100 steps max |u - u_PD| / max |u| = %.3e, "
              "max |v - v_PD| / max |v| = %.3e\n",
              alone.size(), du / su, dv / sv);
  EXPECT_LE(du, 1e-12 * su);
  EXPECT_LE(dv, 1e-12 * sv);
}

TEST(Coupling, CoreOfMeshCellsMatchesTheBox)
{
  // Coupling/shape = material: a core made of mesh cells (a BoxUnion of their bounding boxes).
  // The cells of [6, 12]^3 mm of an 18 mm cube must give the same particles, the same beta and the
  // same roles as the box [6, 12]^3 given geometrically (the distance to a union of adjacent
  // boxes that fill a box is the distance to that box).
  const auto input = shard::testing::parse(shard::testing::box(3, "0.018, 0.018, 0.018", "18, 18, 18", 1e-3, 1,
                                                               "assembled") +
                                           shard::testing::steel());
  parallel::distributed::Triangulation<3> tria(MPI_COMM_WORLD);
  io::create_mesh(input, tria);
  const double dx = 0.5e-3, delta = 3.015 * dx;
  coupling::Blending geometric;
  geometric.core.kind  = pd::Shape::Kind::box;
  geometric.core.lower = Vector3d::Constant(6e-3);
  geometric.core.upper = Vector3d::Constant(12e-3);
  geometric.width      = 2 * delta;
  std::vector<std::array<Vector3d, 2>> boxes;
  for (const auto &cell : tria.active_cell_iterators())
    {
      const auto c = cell->center();
      if (c[0] > 6e-3 && c[0] < 12e-3 && c[1] > 6e-3 && c[1] < 12e-3 && c[2] > 6e-3 && c[2] < 12e-3)
        {
          const auto bb = cell->bounding_box();
          boxes.push_back({Vector3d(bb.lower_bound(0), bb.lower_bound(1), bb.lower_bound(2)),
                           Vector3d(bb.upper_bound(0), bb.upper_bound(1), bb.upper_bound(2))});
        }
    }
  ASSERT_EQ(boxes.size(), 216u);
  coupling::Blending cells = geometric;
  cells.cells = std::make_shared<coupling::BoxUnion>(std::move(boxes), geometric.width + delta);
  const auto a = coupling::fill_blended_region<3>(tria, geometric, dx, 1.0, 0, delta);
  const auto b = coupling::fill_blended_region<3>(tria, cells, dx, 1.0, 0, delta);
  ASSERT_EQ(a.particles.size(), b.particles.size());
  double dbeta = 0, dx_max = 0;
  for (std::size_t i = 0; i < a.particles.size(); ++i)
    {
      dbeta  = std::max(dbeta, std::abs(a.beta[i] - b.beta[i]));
      dx_max = std::max(dx_max, (a.particles.position(i) - b.particles.position(i)).norm());
    }
  std::printf("  core of 216 mesh cells vs the box: %zu particles each, max |beta difference| %.3e, positions %.3e m\n",
              a.particles.size(), dbeta, dx_max);
  EXPECT_LE(dbeta, 1e-12);
  EXPECT_EQ(dx_max, 0.0);
  EXPECT_EQ(a.cell_in_layer, b.cell_in_layer);
}
