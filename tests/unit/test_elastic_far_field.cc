// The elastic FE far field: oracles (exact mass, affine fields, operator equality), invariants
// (energy over 10,000 steps, stable-step bound) and the measured order in time. The same
// executable runs on one and on two ranks (unit.fem and unit.fem.mpi2).
#include <shard/fem/elastic_far_field.h>
#include <shard/io/mesh.h>
#include <shard/time/velocity_verlet.h>

#include <deal.II/base/mpi.h>
#include <deal.II/dofs/dof_tools.h>
#include <deal.II/fe/mapping_q.h>

#include <gtest/gtest.h>

#include <cmath>
#include <algorithm>
#include <set>
#include <map>
#include <random>

#include "test_inputs.h"

using namespace shard;
using namespace dealii;
using shard::testing::boundary;
using shard::testing::box;
using shard::testing::parse;
using shard::testing::steel;
using shard::fem::VectorType;

namespace
{
  const MPI_Comm comm = MPI_COMM_WORLD;

  template <int dim>
  struct FarFieldSetup
  {
    io::Input                                  input;
    parallel::distributed::Triangulation<dim>  tria;
    std::unique_ptr<fem::ElasticFarField<dim>> field;

    explicit FarFieldSetup(const std::string &text)
      : input(parse(text))
      , tria(comm)
    {
      io::create_mesh(input, tria);
      field = std::make_unique<fem::ElasticFarField<dim>>(input, tria);
    }
  };

  std::string
  corner(const unsigned int dim, const double x, const double y, const double z)
  {
    return dim == 2 ? std::to_string(x) + ", " + std::to_string(y) :
                      std::to_string(x) + ", " + std::to_string(y) + ", " + std::to_string(z);
  }

  /// A deck on [0,0.03]x[0,0.02](x[0,0.01]) with a locally refined corner (hanging nodes).
  std::string
  refined_box(const unsigned int dim, const unsigned int degree, const std::string &op = "matrix-free")
  {
    const std::string refine = std::string("  set local refinements = 1\n  set refine box lower = ") +
                               (dim == 2 ? "0, 0" : "0, 0, 0") + "\n  set refine box upper = " +
                               corner(dim, 0.012, 0.012, 0.012) + "\n";
    return box(dim, corner(dim, 0.03, 0.02, 0.01), dim == 2 ? "3, 2" : "3, 2, 1", 1e-6, degree, op, 0.5, refine) +
           steel();
  }

  template <int dim>
  void
  set_affine(fem::ElasticFarField<dim> &field, const Tensor<2, dim> &A, VectorType &u)
  {
    std::map<types::global_dof_index, Point<dim>> points;
    DoFTools::map_dofs_to_support_points(MappingQ<dim>(1), field.get_dof_handler(), points);
    const auto &fe = field.get_dof_handler().get_fe(0);
    // Component of each dof: FESystem(FE_Q, dim) numbers components in a fixed pattern per cell,
    // so take it from a cell loop.
    std::vector<types::global_dof_index> dofs(fe.n_dofs_per_cell());
    for (const auto &cell : field.get_dof_handler().active_cell_iterators())
      if (cell->is_locally_owned() && field.is_element_cell(cell))
        {
          cell->get_dof_indices(dofs);
          for (unsigned int i = 0; i < dofs.size(); ++i)
            if (u.locally_owned_elements().is_element(dofs[i]))
              {
                const unsigned int c = fe.system_to_component_index(i).first;
                u[dofs[i]]           = (A * points.at(dofs[i]))[c];
              }
        }
  }

  template <int dim>
  Tensor<2, dim>
  some_gradient()
  {
    Tensor<2, dim> A;
    for (unsigned int i = 0; i < dim; ++i)
      for (unsigned int j = 0; j < dim; ++j)
        A[i][j] = 1e-3 * (1.0 + i + 2.0 * j) * (i == j ? 1.0 : 0.5);
    return A;
  }

  template <int dim>
  void
  check_mass(const unsigned int degree)
  {
    FarFieldSetup<dim> s(refined_box(dim, degree));
    const double volume = dim == 2 ? 0.03 * 0.02 : 0.03 * 0.02 * 0.01;
    EXPECT_NEAR(s.field->total_mass(), 7850.0 * volume, 1e-12 * 7850.0 * volume) << dim << "D Q" << degree;
    EXPECT_GT(s.field->lumped_mass().linfty_norm(), 0.0);
  }

  template <int dim>
  void
  check_affine(const unsigned int degree, const std::string &op)
  {
    FarFieldSetup<dim> s(refined_box(dim, degree, op));
    auto      &f = *s.field;
    VectorType u(f.displacement()), Ku(f.displacement());
    const auto A = some_gradient<dim>();
    set_affine(f, A, u);
    f.get_operator().apply(Ku, u);

    // Strain energy of a uniform strain: 1/2 V (lambda tr(eps)^2 + 2 mu eps:eps).
    const double E = 200e9, nu = 0.3, lambda = E * nu / ((1 + nu) * (1 - 2 * nu)), mu = E / (2 * (1 + nu));
    const auto   eps    = symmetrize(A);
    const double volume = dim == 2 ? 0.03 * 0.02 : 0.03 * 0.02 * 0.01;
    const double exact  = 0.5 * volume * (lambda * trace(eps) * trace(eps) + 2 * mu * scalar_product(eps, eps));
    EXPECT_NEAR(0.5 * (u * Ku), exact, 1e-10 * exact) << dim << "D Q" << degree << " " << op;

    // Uniform stress: no force at dofs away from the boundary.
    const IndexSet boundary_dofs = DoFTools::extract_boundary_dofs(f.get_dof_handler());
    const double   force_scale   = E * 1e-3 * std::pow(0.01, dim - 1);
    for (const auto i : Ku.locally_owned_elements())
      {
        if (!boundary_dofs.is_element(i))
          {
            EXPECT_LT(std::abs(Ku[i]), 1e-9 * force_scale) << "dof " << i;
          }
      }
  }
} // namespace

TEST(ElasticFarField, LumpedMassSumsToExactMass)
{
  check_mass<2>(1);
  check_mass<2>(2);
  check_mass<3>(1);
  check_mass<3>(2);
}

TEST(ElasticFarField, AffineDisplacementGivesExactEnergyAndNoInteriorForce)
{
  for (const char *op : {"matrix-free", "assembled"})
    {
      check_affine<2>(1, op);
      check_affine<2>(2, op);
      check_affine<3>(1, op);
      check_affine<3>(2, op);
    }
}

TEST(ElasticFarField, MatrixFreeEqualsAssembled)
{
  for (const unsigned int degree : {1u, 2u})
    {
      FarFieldSetup<3>   mf(refined_box(3, degree, "matrix-free"));
      FarFieldSetup<3>   as(refined_box(3, degree, "assembled"));
      VectorType u(mf.field->displacement()), f1(u), f2(u);
      std::mt19937 random(42 + Utilities::MPI::this_mpi_process(comm));
      std::uniform_real_distribution<double> uniform(-1e-3, 1e-3);
      for (const auto i : u.locally_owned_elements())
        u[i] = uniform(random);
      mf.field->get_operator().apply(f1, u);
      as.field->get_operator().apply(f2, u);
      f2 -= f1;
      EXPECT_LT(f2.linfty_norm(), 1e-12 * f1.linfty_norm()) << "Q" << degree;
    }
}

// The material table (issue 14): the constants from the deck's keys are the closed forms, and a far
// field given its constants as a table is the deck-built one, bit for bit.
TEST(ElasticFarField, TableMatchesDeck)
{
  const double E = 200e9, nu = 0.3, K = E / (3 * (1 - 2 * nu)), G = E / (2 * (1 + nu));
  const auto   strain3 = fem::make_elastic_material(7850, K, G, 3, false);
  EXPECT_NEAR(strain3.lambda, E * nu / ((1 + nu) * (1 - 2 * nu)), 1e-12 * E);
  EXPECT_EQ(strain3.mu, G);
  // Plane stress: lambda* = E nu / (1 - nu^2) (Timoshenko & Goodier); ignored in 3D.
  const auto stress2 = fem::make_elastic_material(7850, K, G, 2, true);
  EXPECT_NEAR(stress2.lambda, E * nu / (1 - nu * nu), 1e-12 * E);
  EXPECT_TRUE(stress2.plane_stress);
  EXPECT_FALSE(fem::make_elastic_material(7850, K, G, 3, true).plane_stress);

  const std::string deck = refined_box(3, 1);
  FarFieldSetup<3>  from_deck(deck);
  io::Input         input = parse(deck);
  const auto        table = fem::elastic_materials(input, 3);
  ASSERT_EQ(table.size(), input.materials.size());
  EXPECT_EQ(table.at(1).lambda, from_deck.field->elastic_material(1).lambda);
  EXPECT_EQ(table.at(1).mu, from_deck.field->elastic_material(1).mu);
  // The deck's constants spoilt: only the table may be read.
  for (auto &m : input.materials)
    m.bulk_modulus = m.shear_modulus = m.density = -1;
  parallel::distributed::Triangulation<3> tria(comm);
  io::create_mesh(input, tria);
  fem::ElasticFarField<3> from_table(input, tria, table);
  VectorType              u(from_table.displacement()), f1(u), f2(u);
  std::mt19937            random(7 + Utilities::MPI::this_mpi_process(comm));
  std::uniform_real_distribution<double> uniform(-1e-3, 1e-3);
  for (const auto i : u.locally_owned_elements())
    u[i] = uniform(random);
  from_deck.field->get_operator().apply(f1, u);
  from_table.get_operator().apply(f2, u);
  f2 -= f1;
  EXPECT_EQ(f2.linfty_norm(), 0.0);
  VectorType dm(from_table.lumped_mass());
  dm -= from_deck.field->lumped_mass();
  EXPECT_EQ(dm.linfty_norm(), 0.0);
  EXPECT_EQ(from_table.stable_time_step(), from_deck.field->stable_time_step());
}

// Cell roles (issue 14): a 16^3 box of 1 mm cells with an interior 6^3 block of cells left to the
// particles (FE_Nothing). The 5^3 vertices inside the block lose their dofs, and what remains is
// the elements of the rest: their mass, the exact energy of a uniform strain over their volume,
// one operator whether matrix-free or assembled, and the stable step of the whole mesh.
TEST(ElasticFarField, FeNothingCellsHaveNoDofsMassOrStiffness)
{
  const double h = 1e-3, L = 16 * h;
  const std::string probes = "subsection Probe inside\n  set location = 0.008, 0.008, 0.008\nend\n"
                             "subsection Probe outside\n  set location = 0.001, 0.002, 0.003\nend\n";
  const io::Input deck_mf = parse(box(3, "0.016, 0.016, 0.016", "16, 16, 16", 1e-6, 1, "matrix-free") + steel() + probes);
  const io::Input deck_as = parse(box(3, "0.016, 0.016, 0.016", "16, 16, 16", 1e-6, 1, "assembled") + steel() + probes);
  parallel::distributed::Triangulation<3> tria(comm);
  io::create_mesh(deck_mf, tria);
  std::vector<std::uint8_t> fe_cell(tria.n_active_cells(), 1);
  for (const auto &cell : tria.active_cell_iterators())
    {
      const auto c     = cell->center();
      bool       block = true;
      for (unsigned int d = 0; d < 3; ++d)
        block = block && c[d] > 5 * h && c[d] < 11 * h;
      if (block)
        fe_cell[cell->active_cell_index()] = 0;
    }
  fem::ElasticFarField<3> plain(deck_mf, tria);
  fem::ElasticFarField<3> mf(deck_mf, tria, fem::elastic_materials(deck_mf, 3), {}, fe_cell);
  fem::ElasticFarField<3> as(deck_as, tria, fem::elastic_materials(deck_as, 3), {}, fe_cell);
  EXPECT_TRUE(mf.has_cell_roles());
  EXPECT_EQ(plain.n_dofs(), 3u * 17 * 17 * 17);
  EXPECT_EQ(mf.n_dofs(), 3u * (17 * 17 * 17 - 5 * 5 * 5));
  EXPECT_EQ(as.n_dofs(), mf.n_dofs());

  const double volume = L * L * L - 216 * h * h * h;
  EXPECT_NEAR(mf.total_mass(), 7850.0 * volume, 1e-12 * 7850.0 * volume);

  VectorType u(mf.displacement()), f1(u), f2(u);
  const auto A = some_gradient<3>();
  set_affine(mf, A, u);
  mf.get_operator().apply(f1, u);
  as.get_operator().apply(f2, u);
  const double E = 200e9, nu = 0.3, lambda = E * nu / ((1 + nu) * (1 - 2 * nu)), mu = E / (2 * (1 + nu));
  const auto   eps   = symmetrize(A);
  const double exact = 0.5 * volume * (lambda * trace(eps) * trace(eps) + 2 * mu * scalar_product(eps, eps));
  EXPECT_NEAR(0.5 * (u * f1), exact, 1e-10 * exact);
  f2 -= f1;
  EXPECT_LT(f2.linfty_norm(), 1e-12 * f1.linfty_norm());

  EXPECT_EQ(mf.stable_time_step(), plain.stable_time_step());
  EXPECT_FALSE(mf.probe_in_element(0));
  EXPECT_TRUE(mf.probe_in_element(1));
  EXPECT_TRUE(plain.probe_in_element(0));
  const auto values = mf.probe_values(); // a cell without elements reads zeros
  if (Utilities::MPI::this_mpi_process(comm) == 0)
    {
      EXPECT_EQ(values[0].u[0], 0.0);
    }
}

namespace
{
  /// x -> c + A x at every owned node of a vector of the far field, and the largest deviation
  /// from it (over ranks), relative to `scale`.
  struct AffineMap
  {
    Tensor<1, 3> c;
    Tensor<2, 3> A;
    Tensor<1, 3> at(const Point<3> &x) const { return c + A * x; }
  };

  template <typename Fn>
  void
  for_each_owned_node(const fem::ElasticFarField<3> &field, const Fn &fn)
  {
    std::map<types::global_dof_index, Point<3>> points;
    DoFTools::map_dofs_to_support_points(MappingQ<3>(1), field.get_dof_handler(), points);
    const auto                          &fe = field.get_dof_handler().get_fe(0);
    std::vector<types::global_dof_index> dofs(fe.n_dofs_per_cell());
    const IndexSet                      &owned = field.get_dof_handler().locally_owned_dofs();
    for (const auto &cell : field.get_dof_handler().active_cell_iterators())
      if (!cell->is_artificial() && field.is_element_cell(cell))
        {
          cell->get_dof_indices(dofs);
          for (unsigned int i = 0; i < dofs.size(); ++i)
            if (owned.is_element(dofs[i]))
              fn(dofs[i], fe.system_to_component_index(i).first, points.at(dofs[i]));
        }
  }

  void
  set_map(fem::ElasticFarField<3> &field, VectorType &x, const AffineMap &m)
  {
    for_each_owned_node(field, [&](const auto g, const unsigned int c, const Point<3> &p) { x[g] = m.at(p)[c]; });
    x.update_ghost_values();
  }

  double
  deviation(const fem::ElasticFarField<3> &field, const VectorType &x, const AffineMap &m)
  {
    double worst = 0;
    for_each_owned_node(field, [&](const auto g, const unsigned int c, const Point<3> &p) {
      worst = std::max(worst, std::abs(x[g] - m.at(p)[c]));
    });
    return Utilities::MPI::max(worst, comm);
  }
} // namespace

// Issue 14: cells change role between steps. An interior block of a 12^3 mesh gives its elements
// to the particles and takes them back. The nodes that keep a dof keep their values exactly; the
// block's inner nodes lose their dofs and, back, take the cells' affine state, which is exact for
// an affine field: u, v and a = c + A x hold at every node through both switches, the dof count
// goes 3 x 13^3 -> 3 x (13^3 - 3^3) -> back, and the mass, the strain energy of the uniform strain
// and the stable step are the whole mesh's again.
TEST(ElasticFarField, RolesKeepAnAffineField)
{
  const double    h = 1e-3;
  const io::Input deck = parse(box(3, "0.012, 0.012, 0.012", "12, 12, 12", 1e-6, 1, "assembled") + steel());
  parallel::distributed::Triangulation<3> tria(comm);
  io::create_mesh(deck, tria);
  std::vector<std::uint8_t> all(tria.n_active_cells(), 1), block = all;
  for (const auto &cell : tria.active_cell_iterators())
    {
      bool inside = true;
      for (unsigned int d = 0; d < 3; ++d)
        inside = inside && cell->center()[d] > 4 * h && cell->center()[d] < 8 * h;
      if (inside)
        block[cell->active_cell_index()] = 0;
    }
  fem::ElasticFarField<3> field(deck, tria, fem::elastic_materials(deck, 3), {}, all);
  const auto              A = some_gradient<3>();
  AffineMap               mu{Tensor<1, 3>({1e-5, -2e-5, 3e-5}), A}, mv{Tensor<1, 3>({1.0, -2.0, 0.5}), 1e3 * A};
  set_map(field, field.displacement(), mu);
  set_map(field, field.velocity(), mv);
  // a is not exposed for writing: a zero acceleration is the affine map c = 0, A = 0.
  const AffineMap zero{};
  const double    dt0 = field.stable_time_step(), M = 7850 * std::pow(12 * h, 3);
  const double E = 200e9, nu = 0.3, lambda = E * nu / ((1 + nu) * (1 - 2 * nu)), shear = E / (2 * (1 + nu));
  const auto   eps   = symmetrize(A);
  const double exact = 0.5 * std::pow(12 * h, 3) * (lambda * trace(eps) * trace(eps) + 2 * shear * scalar_product(eps, eps));

  int  fits  = 0;
  auto wrong = [&](const auto &) {
    ++fits;
    return fem::AffineState<3>{};
  };
  const auto to_pd = field.set_cell_roles(block, wrong);
  EXPECT_EQ(fits, 0); // no node is new when cells lose their elements
  EXPECT_EQ(to_pd.to_particles, 64u);
  EXPECT_EQ(to_pd.to_elements, 0u);
  EXPECT_EQ(to_pd.dofs_before, 3u * 13 * 13 * 13);
  EXPECT_EQ(to_pd.dofs_after, 3u * (13 * 13 * 13 - 27));
  EXPECT_EQ(to_pd.filled, 0u);
  EXPECT_EQ(to_pd.copied, to_pd.dofs_after);
  EXPECT_EQ(deviation(field, field.displacement(), mu), 0.0);
  EXPECT_EQ(deviation(field, field.velocity(), mv), 0.0);
  EXPECT_EQ(field.stable_time_step(), dt0);
  EXPECT_NEAR(field.total_mass(), M * (1 - 64.0 / 1728.0), 1e-12 * M);

  auto affine = [&](const auto &cell) {
    fem::AffineState<3> s;
    s.centre = cell->center();
    for (unsigned int k = 0; k < 3; ++k)
      {
        const AffineMap &m = k == 0 ? mu : k == 1 ? mv : zero;
        s.value[k]         = m.at(s.centre);
        s.gradient[k]      = m.A;
      }
    return s;
  };
  const auto to_fe = field.set_cell_roles(all, affine);
  EXPECT_EQ(to_fe.to_elements, 64u);
  EXPECT_EQ(to_fe.dofs_after, 3u * 13 * 13 * 13);
  EXPECT_EQ(to_fe.filled, 3u * 27);
  const double su = mu.at(Point<3>(0.012, 0.012, 0.012)).norm(), sv = mv.at(Point<3>(0.012, 0.012, 0.012)).norm();
  const double du = deviation(field, field.displacement(), mu), dv = deviation(field, field.velocity(), mv);
  std::printf("  after PD and back: max |u - (c + A x)| / |u| = %.2e, v: %.2e\n", du / su, dv / sv);
  EXPECT_LE(du, 1e-14 * su);
  EXPECT_LE(dv, 1e-14 * sv);
  EXPECT_EQ(field.stable_time_step(), dt0);
  EXPECT_NEAR(field.total_mass(), M, 1e-12 * M);
  EXPECT_NEAR(field.energies().strain, exact, 1e-10 * exact);
}

// Issue 14: hanging nodes where FE_Nothing takes part, on the face x = 10 mm between the refined
// corner cell of refined_box (3D; children of 5 mm) and the coarse cell at x in [10, 20] mm.
//   (a) The coarse cell has no elements, the children all have theirs. deal.II's hanging-node
//       constraints leave the fine nodes on the face free (FE_Q against a non-dominating
//       FE_Nothing has no requirements); the far field constrains them to the coarse face's
//       corners as a coarse element would (ElasticFarField::constrain_under_cells_without_elements),
//       so that the element field, extended into the PD cell, is its Q1 field: what the coupling's
//       consistency correction integrates there.
//   (b) The coarse cell keeps its elements and the children on the face with y < 5 mm have none:
//       deal.II constrains the fine nodes itself, and the far field's constraints are its.
// Asserted: every fine node on the face that is not a coarse corner is constrained, the
// constraint reproduces every affine field (weights summing to 1, the weighted corners at the
// node), and deal.II alone leaves some free in (a) (12 of 15 dofs: it constrains only the edge
// node it shares with a coarse element across y = 10 mm) and none in (b).
TEST(ElasticFarField, HangingNodesUnderCellsWithoutElements)
{
  if (Utilities::MPI::n_mpi_processes(comm) > 1)
    GTEST_SKIP() << "the support points of the masters are checked on one rank";
  const io::Input deck = parse(refined_box(3, 1, "assembled"));
  const double    h    = 1e-3;
  for (const bool coarse_pd : {true, false})
    {
      parallel::distributed::Triangulation<3> tria(comm);
      io::create_mesh(deck, tria);
      std::vector<std::uint8_t> roles(tria.n_active_cells(), 1);
      for (const auto &cell : tria.active_cell_iterators())
        {
          const auto c = cell->center();
          if (coarse_pd ? (c[0] > 10 * h && c[0] < 20 * h && c[1] < 10 * h) : (c[0] > 5 * h && c[0] < 10 * h && c[1] < 5 * h))
            roles[cell->active_cell_index()] = 0;
        }
      ASSERT_EQ(std::count(roles.begin(), roles.end(), 0), coarse_pd ? 1 : 2);
      fem::ElasticFarField<3> field(deck, tria, fem::elastic_materials(deck, 3), {}, roles);
      const auto             &dh = field.get_dof_handler();
      std::map<types::global_dof_index, Point<3>> points;
      DoFTools::map_dofs_to_support_points(MappingQ<3>(1), dh, points);

      std::set<types::global_dof_index> on_face;
      for (const auto &[dof, x] : points)
        {
          const bool face   = std::abs(x[0] - 10 * h) < 1e-9 && x[1] < 10 * h + 1e-9 && x[2] < 10 * h + 1e-9;
          const bool corner = (std::abs(x[1]) < 1e-9 || std::abs(x[1] - 10 * h) < 1e-9) &&
                              (std::abs(x[2]) < 1e-9 || std::abs(x[2] - 10 * h) < 1e-9);
          if (face && !corner)
            on_face.insert(dof);
        }
      const auto               &constraints = field.get_hanging_constraints();
      AffineConstraints<double> dealii_only;
      dealii_only.reinit(DoFTools::extract_locally_relevant_dofs(dh));
      DoFTools::make_hanging_node_constraints(dh, dealii_only);
      dealii_only.close();
      std::size_t constrained = 0, by_dealii = 0, same = 0;
      double      worst = 0;
      for (const auto g : on_face)
        {
          by_dealii += dealii_only.is_constrained(g) ? 1 : 0;
          const auto *entries = constraints.get_constraint_entries(g);
          if (!entries)
            continue;
          ++constrained;
          double   sum = 0;
          Point<3> at;
          for (const auto &[j, w] : *entries)
            {
              sum += w;
              at += w * points.at(j);
            }
          worst = std::max({worst, std::abs(sum - 1), at.distance(points.at(g)) / h});
          if (const auto *theirs = dealii_only.get_constraint_entries(g))
            same += *theirs == *entries ? 1 : 0;
        }
      std::printf("  (%s) %zu fine nodes on the coarse face (dofs): %zu constrained, by deal.II alone %zu (%zu the same); "
                  "worst affine error %.1e\n",
                  coarse_pd ? "coarse cell without elements" : "fine cells without elements", on_face.size(), constrained,
                  by_dealii, same, worst);
      // (a) the face centre and four edge midpoints; (b) the fourth midpoint (y = 0) touches only
      // cells without elements and is no node. 3 components each.
      EXPECT_EQ(on_face.size(), 3u * (coarse_pd ? 5 : 4));
      EXPECT_EQ(constrained, on_face.size());
      if (coarse_pd)
        EXPECT_LT(by_dealii, on_face.size());
      else
        EXPECT_EQ(by_dealii, on_face.size());
      EXPECT_EQ(same, by_dealii); // where deal.II constrains a node, the far field keeps its line
      EXPECT_LE(worst, 1e-12);
    }
}

TEST(ElasticFarField, StableStepBoundsTheHighestFrequency)
{
  // The element bound omega_e >= omega_global (Irons) must hold, and not be loose by more
  // than a factor 2; omega_global by power iteration on M^-1 K of the free body.
  for (const unsigned int degree : {1u, 2u})
    {
      FarFieldSetup<3>   s(refined_box(3, degree));
      auto      &f = *s.field;
      VectorType x(f.displacement()), y(x), inverse_mass(f.lumped_mass());
      for (const auto i : inverse_mass.locally_owned_elements())
        inverse_mass[i] = inverse_mass[i] > 0 ? 1.0 / inverse_mass[i] : 0.0;
      std::mt19937 random(7 + Utilities::MPI::this_mpi_process(comm));
      std::uniform_real_distribution<double> uniform(-1, 1);
      for (const auto i : x.locally_owned_elements())
        x[i] = f.lumped_mass()[i] > 0 ? uniform(random) : 0.0;
      double lambda = 0;
      for (int it = 0; it < 400; ++it)
        {
          x /= x.l2_norm();
          f.get_operator().apply(y, x);
          y.scale(inverse_mass);
          lambda = x * y;
          x      = y;
        }
      const double omega_power = std::sqrt(lambda);
      const double omega_bound = 2.0 / f.stable_time_step();
      EXPECT_LE(omega_power, omega_bound * (1 + 1e-9)) << "Q" << degree;
      EXPECT_GE(omega_power, 0.5 * omega_bound) << "Q" << degree;
    }
}

namespace
{
  /// Free vibration of a free-free bar from the shape of its first longitudinal mode,
  /// v_x = cos(pi x / L). Verlet's energy error oscillates with relative amplitude of order
  /// (omega_1 dt)^2 / 4 = (pi h / (2 L) x safety / 0.5)^2 / 4 for this mode, so L / h = 100
  /// cells keep it near 6e-5 at safety 0.5: the 1e-4 target is a statement about the mesh.
  std::string
  vibration_deck(const unsigned int dim, const unsigned int degree, const double dt)
  {
    const std::string velocity = dim == 2 ? "cos(pi * x / 0.03); 0" : "cos(pi * x / 0.03); 0; 0";
    std::string       deck     = box(dim, corner(dim, 0.03, 0.0006, 0.0006), dim == 2 ? "100, 2" : "100, 2, 2", 1.0,
                            degree) + steel(1, velocity);
    if (dt > 0) // into box()'s Time subsection: a subsection may be opened once
      deck.insert(deck.find("subsection Time\n") + 16, " set time step = " + std::to_string(dt) + "\n");
    return deck;
  }
} // namespace

TEST(ElasticFarField, FreeVibrationConservesEnergyOver10000Steps)
{
  for (const unsigned int dim : {2u, 3u})
    {
      auto run = [&](auto dim_tag) {
        constexpr int d = decltype(dim_tag)::value;
        FarFieldSetup<d>      s(vibration_deck(d, 1, 0));
        time::VelocityVerlet vv(*s.field);
        vv.initialise(0.0);
        const double dt = 0.5 * s.field->stable_time_step();
        const double e0 = s.field->energies().total();
        double       worst = 0;
        for (int i = 0; i < 10000; ++i)
          {
            vv.step(dt);
            worst = std::max(worst, std::abs(s.field->energies().total() - e0) / e0);
          }
        EXPECT_LT(worst, 1e-4) << d << "D";
        EXPECT_EQ(s.field->energies().external_work, 0.0); // free body: no work done on it
        if (Utilities::MPI::this_mpi_process(comm) == 0)
          std::cout << "  " << d << "D free vibration, 10000 steps: max |E - E0| / E0 = " << worst << "\n";
      };
      if (dim == 2)
        run(std::integral_constant<int, 2>());
      else
        run(std::integral_constant<int, 3>());
    }
}

TEST(ElasticFarField, MeasuredOrderInTimeIsTwo)
{
  // Self-convergence of the semi-discrete system: u(T) with dt, dt/2, dt/4 against dt/32.
  // The largest step is 0.05 x stable so that every mode, the highest included, is in the
  // asymptotic range omega dt << 1 where the error is C (omega dt)^2.
  FarFieldSetup<2>     probe(vibration_deck(2, 2, 0));
  const double dt0 = 0.05 * probe.field->stable_time_step();
  const double T   = 200 * dt0;
  auto         solve = [&](const unsigned int n) {
    FarFieldSetup<2>             s(vibration_deck(2, 2, 0));
    time::VelocityVerlet vv(*s.field);
    vv.initialise(0.0);
    for (unsigned int i = 0; i < n; ++i)
      vv.step(T / n);
    return VectorType(s.field->displacement());
  };
  const VectorType reference = solve(200 * 32);
  std::vector<double> errors;
  for (const unsigned int n : {200u, 400u, 800u})
    {
      VectorType e = solve(n);
      e -= reference;
      errors.push_back(e.l2_norm());
    }
  for (std::size_t i = 1; i < errors.size(); ++i)
    {
      const double order = std::log2(errors[i - 1] / errors[i]);
      EXPECT_NEAR(order, 2.0, 0.1);
      if (Utilities::MPI::this_mpi_process(comm) == 0)
        std::cout << "  measured order in dt (Q2, 2D): " << order << "\n";
    }
}

TEST(ElasticFarField, FixedTimeStepAboveStableStepIsRejectedByDriverNotField)
{
  // The field reports its step; the driver's check is a regression test. Here: the stable
  // step of a uniaxial-strain chain of cubes lies within the 1D CFL limit h / c_p.
  FarFieldSetup<3>     s(box(3, "0.01, 0.001, 0.001", "10, 1, 1", 1e-6) + steel());
  const double c_p = std::sqrt((200e9 * 0.3 / (1.3 * 0.4) + 200e9 / 1.3) / 7850);
  EXPECT_LE(s.field->stable_time_step(), 0.001 / c_p * (1 + 1e-12));
  EXPECT_GE(s.field->stable_time_step(), 0.3 * 0.001 / c_p);
}
