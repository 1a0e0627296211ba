// The input deck: parsing, derived constants, and the validation every user depends on.
#include <shard/base/errors.h>
#include <shard/io/input.h>

#include <gtest/gtest.h>

#include "test_inputs.h"

using namespace shard;
using shard::testing::boundary;
using shard::testing::box;
using shard::testing::parse;
using shard::testing::steel;

namespace
{
  std::string
  error_of(const std::string &text)
  {
    try
      {
        parse(text);
      }
    catch (const InputError &e)
      {
        return e.what();
      }
    return "";
  }
} // namespace

TEST(Input, ElasticConstantsFromYoungAndPoisson)
{
  const auto in = parse(box(3, "1, 1, 1", "1, 1, 1", 1e-6) + steel());
  ASSERT_EQ(in.materials.size(), 1u);
  const auto &m = in.materials[0];
  // K = E / (3 (1 - 2 nu)), G = E / (2 (1 + nu)) for E = 200 GPa, nu = 0.3.
  EXPECT_NEAR(m.bulk_modulus, 200e9 / 1.2, 1.0);
  EXPECT_NEAR(m.shear_modulus, 200e9 / 2.6, 1.0);
  EXPECT_EQ(in.output_folder, "output/test");
}

TEST(Input, ElasticConstantsFromBulkAndShear)
{
  const auto in = parse(box(2, "1, 1", "1, 1", 1e-6) +
                        "subsection Material 3\n set density = 1000\n set bulk modulus = 2e9\n"
                        " set shear modulus = 1e9\nend\n");
  const auto &m = in.materials[0];
  EXPECT_EQ(m.id, 3u);
  // E = 9 K G / (3 K + G) = 18/7 GPa, nu = (3K - 2G) / (2 (3K + G)) = 4/14.
  EXPECT_NEAR(m.youngs_modulus, 18e9 / 7, 1.0);
  EXPECT_NEAR(m.poisson_ratio, 4.0 / 14.0, 1e-14);
}

TEST(Input, RepeatedSubsectionsAreDiscovered)
{
  const auto in = parse(box(3, "1, 1, 1", "1, 1, 1", 1e-6) + steel(1) + steel(2) + boundary(0, "fixed", "x, z") +
                        boundary(3, "traction", "", "0; 0; 1e6*t") + "subsection Probe tip\n set location = 1, 0, 0\nend\n");
  ASSERT_EQ(in.materials.size(), 2u);
  ASSERT_EQ(in.boundaries.size(), 2u);
  EXPECT_EQ(in.boundaries[0].type, io::BoundaryType::fixed);
  EXPECT_TRUE(in.boundaries[0].components[0]);
  EXPECT_FALSE(in.boundaries[0].components[1]);
  EXPECT_TRUE(in.boundaries[0].components[2]);
  EXPECT_EQ(in.boundaries[1].type, io::BoundaryType::traction);
  ASSERT_EQ(in.probes.size(), 1u);
  EXPECT_EQ(in.probes[0].name, "tip");
  EXPECT_DOUBLE_EQ(in.probes[0].location[0], 1.0);
}

TEST(Input, JsonAndPrmGiveTheSameDeck)
{
  const std::string json = R"({
    "Problem": {"dimension": "2", "end time": "2e-6"},
    "Mesh": {"source": "box", "upper corner": "2, 1", "subdivisions": "4, 2"},
    "Material 1": {"density": "2500", "Young's modulus": "70e9", "Poisson ratio": "0.2"}
  })";
  const auto from_json = io::read_input_from_string(json, "deck.json");
  const auto from_prm  = parse(box(2, "2, 1", "4, 2", 2e-6) +
                              "subsection Material 1\n set density = 2500\n set Young's modulus = 70e9\n"
                              " set Poisson ratio = 0.2\nend\n");
  EXPECT_EQ(from_json.dimension, 2u);
  EXPECT_DOUBLE_EQ(from_json.end_time, from_prm.end_time);
  EXPECT_EQ(from_json.mesh.subdivisions, from_prm.mesh.subdivisions);
  EXPECT_DOUBLE_EQ(from_json.materials[0].shear_modulus, from_prm.materials[0].shear_modulus);
}

TEST(Input, OutOfRangeValuesNameTheKey)
{
  const std::string base = box(3, "1, 1, 1", "1, 1, 1", 1e-6);
  auto              material = [](const std::string &key, const std::string &value) {
    std::string text = "subsection Material 1\n set density = 7850\n set Young's modulus = 200e9\n"
                                    " set Poisson ratio = 0.3\n set " + key + " = " + value + "\nend\n";
    return text;
  };
  EXPECT_NE(error_of(base + material("density", "-1")).find("Material 1/density"), std::string::npos);
  EXPECT_NE(error_of(base + material("Young's modulus", "-2e9")).find("Young's modulus"), std::string::npos);
  EXPECT_NE(error_of(base + material("Poisson ratio", "0.5")).find("(-1, 0.5)"), std::string::npos);
  EXPECT_NE(error_of(base + material("Poisson ratio", "-1")).find("(-1, 0.5)"), std::string::npos);
  EXPECT_EQ(error_of(base + material("Poisson ratio", "0.49")), "");
}

TEST(Input, UnknownKeysAndWrongTypesAreErrors)
{
  const std::string base = box(3, "1, 1, 1", "1, 1, 1", 1e-6) + steel();
  const auto unknown = error_of(base + "subsection Time\n set safety factr = 0.3\nend\n");
  EXPECT_NE(unknown.find("safety factr"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("test.prm"), std::string::npos) << unknown;
  const auto wrong = error_of(base + "subsection Time\n set safety factor = fast\nend\n");
  EXPECT_NE(wrong.find("fast"), std::string::npos) << wrong;
  const auto mismatch = error_of(box(3, "1, 1", "1, 1, 1", 1e-6) + steel());
  EXPECT_NE(mismatch.find("Mesh/upper corner"), std::string::npos) << mismatch;
  const auto components = error_of(box(2, "1, 1", "1, 1", 1e-6) + steel() + boundary(0, "fixed", "z", "0; 0"));
  EXPECT_NE(components.find("Boundary 0/components"), std::string::npos) << components;
  const auto values = error_of(base + boundary(0, "velocity", "x", "1; 0"));
  EXPECT_NE(values.find("Boundary 0/value"), std::string::npos) << values;
}

TEST(Input, ParameterReferenceListsEveryKey)
{
  const auto md = io::parameter_reference("markdown");
  for (const char *key : {"`Problem`", "`Mesh`", "`Material <id>`", "`Boundary <id>`", "`Probe <name>`",
                          "`safety factor`", "`length scale`", "`Poisson ratio`"})
    EXPECT_NE(md.find(key), std::string::npos) << key;
  EXPECT_THROW(io::parameter_reference("yaml"), InputError);
}
