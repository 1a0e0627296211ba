// The input deck: parsing, derived constants, and the validation every user depends on.
#include <shard/base/errors.h>
#include <shard/io/input.h>

#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>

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
  // The steel block with one of its keys given another value (each key once).
  auto material = [](const std::string &key, const std::string &value) {
    std::string text = "subsection Material 1\n";
    for (const auto &[k, v] : {std::pair<std::string, std::string>{"density", "7850"},
                               {"Young's modulus", "200e9"},
                               {"Poisson ratio", "0.3"}})
      text += " set " + k + " = " + (k == key ? value : v) + "\n";
    return text + "end\n";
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
  auto time_key = [&](const std::string &line) { // the Time subsection of box() with another line
    std::string text = base;
    return text.replace(text.find("set safety factor = 0.5"), 23, line);
  };
  const auto unknown = error_of(time_key("set safety factr = 0.3"));
  EXPECT_NE(unknown.find("safety factr"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("test.prm"), std::string::npos) << unknown;
  const auto wrong = error_of(time_key("set safety factor = fast"));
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

// --- Hardening (issue 12): hostile or broken input decks are exit-2 errors, never crashes -------

namespace
{
  /// A fresh folder under the system's temporary directory, removed at the end of the test.
  class TempFolder
  {
  public:
    explicit TempFolder(const std::string &name)
      : path(std::filesystem::temp_directory_path() / ("shard_test_input_" + name + "_" + std::to_string(::getpid())))
    {
      std::filesystem::remove_all(path);
      std::filesystem::create_directories(path);
    }
    ~TempFolder() { std::filesystem::remove_all(path); }

    std::string
    write(const std::string &name, const std::string &text) const
    {
      const auto file = (path / name).string();
      std::ofstream(file) << text;
      return file;
    }

    const std::filesystem::path path;
  };

  std::string
  error_of_file(const std::string &file)
  {
    try
      {
        io::read_input(file);
      }
    catch (const InputError &e)
      {
        return e.what();
      }
    return "";
  }

  std::string
  error_of_json(const std::string &json)
  {
    try
      {
        io::read_input_from_string(json, "deck.json");
      }
    catch (const InputError &e)
      {
        return e.what();
      }
    return "";
  }

  const std::string json_deck = R"(
    "Problem": {"dimension": "2", "end time": "2e-6"},
    "Mesh": {"source": "box", "upper corner": "2, 1", "subdivisions": "4, 2"},
    "Material 1": {"density": "2500", "Young's modulus": "70e9", "Poisson ratio": "0.2"})";

  /// An all-peridynamic 3D deck (one box body).
  std::string
  pd_deck()
  {
    return "subsection Problem\n set model = pd\n set end time = 1e-7\nend\n"
           "subsection Peridynamics\n set lattice spacing = 1e-3\n set horizon factor = 3.015\nend\n" +
           steel() + "subsection Body block\n set upper corner = 0.004, 0.004, 0.004\nend\n";
  }

  std::string
  material_with(const std::string &line)
  {
    return box(3, "1, 1, 1", "1, 1, 1", 1e-6) + "subsection Material 1\n set density = 7850\n"
           " set Young's modulus = 200e9\n set Poisson ratio = 0.3\n" + line + "\nend\n";
  }

  std::string
  jh2_with(const std::string &parameters)
  {
    return pd_deck().replace(pd_deck().find(steel()), steel().size(),
                             "subsection Material 1\n set model = jh2\n set parameter set = aluminium_nitride\n"
                             " set parameters = " + parameters + "\nend\n");
  }
} // namespace

// Defect 1: a file that includes itself recursed in deal.II until the stack overflowed.
TEST(InputHardening, IncludeOfItselfIsRefused)
{
  const TempFolder  dir("self");
  const std::string file = dir.write("self.prm", box(3, "1, 1, 1", "1, 1, 1", 1e-6) + steel() + "include self.prm\n");
  const auto        e    = error_of_file(file);
  EXPECT_NE(e.find("self.prm: line 26: 'include self.prm' makes a cycle"), std::string::npos) << e;
}

TEST(InputHardening, MutualIncludesAreRefused)
{
  const TempFolder dir("mutual");
  dir.write("b.prm", "# b\ninclude a.prm\n");
  const auto e = error_of_file(dir.write("a.prm", steel() + "include b.prm\n"));
  EXPECT_NE(e.find("line 2 of"), std::string::npos) << e;
  EXPECT_NE(e.find("b.prm: 'include a.prm' makes a cycle"), std::string::npos) << e;
  EXPECT_NE(e.find("a.prm includes"), std::string::npos) << e;
}

TEST(InputHardening, DeepIncludeChainsAreRefused)
{
  const TempFolder dir("deep");
  for (int i = 0; i < 20; ++i)
    dir.write("level" + std::to_string(i) + ".prm", "include level" + std::to_string(i + 1) + ".prm\n");
  dir.write("level20.prm", steel());
  const auto e = error_of_file((dir.path / "level0.prm").string());
  EXPECT_NE(e.find("includes nested deeper than 8 files"), std::string::npos) << e;
}

// Includes are resolved against the including file's folder (not the working directory), and
// a shared file may be included by several decks.
TEST(InputHardening, IncludeIsResolvedAgainstTheIncludingFile)
{
  const TempFolder dir("relative");
  std::filesystem::create_directories(dir.path / "common");
  dir.write("common/steel.prm", "# shared material\n" + steel(2));
  dir.write("common/box.prm", box(3, "1, 1, 1", "1, 1, 1", 1e-6) + "include steel.prm\n");
  const auto in = io::read_input(dir.write("deck.prm", "include common/box.prm\n" + steel(1)));
  ASSERT_EQ(in.materials.size(), 2u);
  EXPECT_EQ(in.materials[0].id, 2u);
  EXPECT_EQ(in.materials[1].id, 1u);
  // A deal.II error inside an included file names that file and its own line.
  dir.write("common/bad.prm", "subsection Coupling\n  set layer widht = 3\nend\n");
  const auto e = error_of_file(dir.write("bad_deck.prm", box(3, "1, 1, 1", "1, 1, 1", 1e-6) + steel() +
                                                            "include common/bad.prm\n"));
  EXPECT_NE(e.find("Line <2> of file <"), std::string::npos) << e;
  EXPECT_NE(e.find("common/bad.prm>"), std::string::npos) << e;
  // deal.II's message without the closing '>' is relocated too.
  dir.write("common/unknown.prm", "# unknown\nsubsection Outptu\nend\n");
  const auto unknown = error_of_file(dir.write("unknown_deck.prm", steel() + "include common/unknown.prm\n"));
  EXPECT_NE(unknown.find("Line <2> of file <"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("common/unknown.prm"), std::string::npos) << unknown;
  // A subsection left open by an included file.
  dir.write("common/open.prm", "subsection Output\n");
  const auto open = error_of_file(dir.write("open_deck.prm", steel() + "include common/open.prm\nend\n"));
  EXPECT_NE(open.find("subsection 'Output' has no 'end' in this file"), std::string::npos) << open;
  const auto missing = error_of_file(dir.write("missing.prm", steel() + "include nowhere.prm\n"));
  EXPECT_NE(missing.find("line 6: cannot include"), std::string::npos) << missing;
}

// Defect 2: deeply nested JSON overflowed the stack in boost's recursive descent parser.
TEST(InputHardening, DeepJsonIsRefusedBeforeParsing)
{
  const std::size_t depth = 200000;
  std::string       json;
  for (std::size_t i = 0; i < depth; ++i)
    json += "{\"a\": ";
  json += "1" + std::string(depth, '}');
  const auto e = error_of_json(json);
  EXPECT_NE(e.find("deck.json: line 1: JSON nested deeper than 64 levels"), std::string::npos) << e;
  const auto arrays = error_of_json(std::string(depth, '[') + std::string(depth, ']'));
  EXPECT_NE(arrays.find("nested deeper than 64"), std::string::npos) << arrays;
  // Brackets inside strings do not count.
  EXPECT_EQ(error_of_json("{" + json_deck + ", \"Output\": {\"folder\": \"" + std::string(100, '[') + "\"}}"), "");
}

// Defect 3: a key or subsection given twice silently took the last value.
TEST(InputHardening, DuplicateKeysAndSubsectionsAreRefused)
{
  const auto key = error_of(material_with(" set density = 2700"));
  EXPECT_NE(key.find("key 'Material 1/density': set twice, at line 22 and at line 25"), std::string::npos) << key;
  const auto material = error_of(box(3, "1, 1, 1", "1, 1, 1", 1e-6) + steel() + steel());
  EXPECT_NE(material.find("key 'Material 1': subsection opened twice, at line 21 and at line 26"), std::string::npos)
    << material;
  const auto time = error_of(box(3, "1, 1, 1", "1, 1, 1", 1e-6) + steel() + "subsection Time\n set time step = 0\nend\n");
  EXPECT_NE(time.find("key 'Time': subsection opened twice"), std::string::npos) << time;
  // The same id written twice differently.
  const auto ids = error_of(box(3, "1, 1, 1", "1, 1, 1", 1e-6) + steel(1) + steel(1).replace(20, 1, "01"));
  EXPECT_NE(ids.find("key 'Material 01': the same id as subsection 'Material 1'"), std::string::npos) << ids;
  // The same key in different subsections is fine.
  EXPECT_EQ(error_of(box(3, "1, 1, 1", "1, 1, 1", 1e-6) + steel(1) + steel(2)), "");
  // JSON: boost keeps both members; the second member's line is named.
  const auto json = error_of_json("{" + json_deck + ",\n \"Problem\": {\"title\": \"x\"}}");
  EXPECT_NE(json.find("key 'Problem': member given twice in one object, at line 2 and at line 5"), std::string::npos)
    << json;
  const auto member = error_of_json("{\"Time\": {\"time step\": \"0\",\n \"time step\": \"1e-9\"}," + json_deck + "}");
  EXPECT_NE(member.find("key 'Time/time step': member given twice"), std::string::npos) << member;
}

// Defect 4: Boundary and Probe subsections of a pd run were silently ignored.
TEST(InputHardening, PdRunsRefuseBoundaryAndProbe)
{
  EXPECT_EQ(error_of(pd_deck()), "");
  const auto b = error_of(pd_deck() + boundary(0, "fixed"));
  EXPECT_NE(b.find("key 'Boundary 0': model = pd has no mesh boundary"), std::string::npos) << b;
  EXPECT_NE(b.find("'Particle set <name>'"), std::string::npos) << b;
  const auto p = error_of(pd_deck() + "subsection Probe tip\n set location = 0, 0, 0\nend\n");
  EXPECT_NE(p.find("key 'Probe tip': model = pd records no probes"), std::string::npos) << p;
}

// Defect 5: a JSON value or name holding '#' or a line break was pasted into the .prm text.
TEST(InputHardening, JsonTextCannotInjectStatements)
{
  const auto injected = error_of_json("{" + json_deck + R"(, "Output": {"folder": "out\nend\nsubsection Time\nset time step = 1"}})");
  EXPECT_NE(injected.find("key 'Output/folder': a line break in a JSON value"), std::string::npos) << injected;
  const auto hash = error_of_json("{" + json_deck + R"(, "Output": {"folder": "run #3"}})");
  EXPECT_NE(hash.find("Output/folder': '#' in a JSON value"), std::string::npos) << hash;
  const auto name = error_of_json("{" + json_deck + R"(, "Output": {"folder # x": "a"}})");
  EXPECT_NE(name.find("'#' in a JSON member name"), std::string::npos) << name;
  const auto equals = error_of_json("{" + json_deck + R"(, "Time": {"time step = 1e-3 ": "0"}})");
  EXPECT_NE(equals.find("'=' in a JSON member name"), std::string::npos) << equals;
  const auto continuation = error_of_json("{" + json_deck + R"(, "Output": {"folder": "out\\"}})");
  EXPECT_NE(continuation.find("may not end in '\\'"), std::string::npos) << continuation;
  const auto brace = error_of_json("{" + json_deck + R"(, "Time": {"time step": "{1|2}"}})");
  EXPECT_NE(brace.find("Time/time step': '{' is not allowed"), std::string::npos) << brace;
  const auto array = error_of_json("{" + json_deck + R"(, "Output": {"interval": [1, 2]}})");
  EXPECT_NE(array.find("key 'Output/interval': line 4: JSON arrays are not supported"), std::string::npos) << array;
}

// Defect 6: a subnormal value passed the pattern and then threw std::out_of_range (exit 1).
TEST(InputHardening, SubnormalAndOutOfRangeNumbersNameTheKey)
{
  const auto override = error_of(jh2_with("D1: 1e-320"));
  EXPECT_NE(override.find("key 'Material 1/parameters (D1)': '1e-320' is below the smallest normal double"),
            std::string::npos)
    << override;
  const auto density = error_of(material_with("").replace(material_with("").find("7850"), 4, "1e-320"));
  EXPECT_NE(density.find("key 'Material 1/density': '1e-320' is below the smallest normal double (2.22507e-308)"),
            std::string::npos)
    << density;
  const auto underflow =
    error_of(box(3, "1, 1, 1", "1, 1, 1", 1e-6) + steel() + "subsection Peridynamics\n set thickness = 1e-400\nend\n");
  EXPECT_NE(underflow.find("key 'Peridynamics/thickness': '1e-400' is below the smallest normal double"),
            std::string::npos)
    << underflow;
  EXPECT_EQ(error_of(box(3, "1, 1, 1", "1, 1, 1", 1e-6) + steel() + "subsection Peridynamics\n set thickness = 0e-400\nend\n"),
            "");
  EXPECT_NE(error_of(jh2_with("D1: 1, D1: 2")).find("parameter 'D1' given twice"), std::string::npos);
  EXPECT_NE(error_of(jh2_with(": 2")).find("a value without a parameter name"), std::string::npos);
  // Counts: -1 or more than an int does not pass.
  const auto count = error_of(box(3, "1, 1, 1", "-1, 1, 1", 1e-6) + steel());
  EXPECT_NE(count.find("subdivisions"), std::string::npos) << count;
  const auto big = error_of(box(3, "1, 1, 1", "99999999999, 1, 1", 1e-6) + steel());
  EXPECT_NE(big.find("subdivisions"), std::string::npos) << big;
}

// Defect 7: std::to_string(double) printed -1e308 as 309 digits.
TEST(InputHardening, MessagesPrintNumbersShort)
{
  const auto e = error_of(material_with("").replace(material_with("").find("7850"), 4, "-1e308"));
  EXPECT_NE(e.find("expected a positive number, got -1e+308"), std::string::npos) << e;
  EXPECT_LT(e.size(), 200u) << e;
  const auto nu = error_of(material_with("").replace(material_with("").find("0.3"), 3, "-1e300"));
  EXPECT_NE(nu.find("got -1e+300"), std::string::npos) << nu;
}

// Defect 8: further hostile input.
TEST(InputHardening, HostileTextIsRefusedWithAMessage)
{
  EXPECT_NE(error_of("").find("test.prm: the input holds no statement"), std::string::npos);
  EXPECT_NE(error_of("# only a comment\n\n").find("holds no statement"), std::string::npos);
  EXPECT_NE(error_of(std::string(1000, '\0')).find("line 1: control character 0x00"), std::string::npos);
  const auto huge = error_of("set title = " + std::string(std::size_t(100) << 20, 'x') + "\n");
  EXPECT_NE(huge.find("test.prm: more than 16 MiB of input"), std::string::npos) << huge.substr(0, 200);
  const auto line = error_of(steel() + "subsection Problem\n set title = " + std::string(std::size_t(1) << 20, 'x') + "\nend\n");
  EXPECT_NE(line.find("line 7: a line of 1048589 characters; at most 65536"), std::string::npos) << line.substr(0, 200);
  const auto open = error_of(box(3, "1, 1, 1", "1, 1, 1", 1e-6) + "subsection Material 1\n set density = 1\n");
  EXPECT_NE(open.find("line 21: subsection 'Material 1' has no 'end'"), std::string::npos) << open;
  const auto end = error_of(box(3, "1, 1, 1", "1, 1, 1", 1e-6) + steel() + "end\n");
  EXPECT_NE(end.find("line 26: 'end' without an open subsection"), std::string::npos) << end;
  const auto statement = error_of(steel() + "density = 1\n");
  EXPECT_NE(statement.find("line 6: 'density = 1' is not a 'subsection', 'end', 'set' or 'include' statement"),
            std::string::npos)
    << statement;
  const auto brace = error_of(material_with(" set initial velocity = {0|1}; 0; 0"));
  EXPECT_NE(brace.find("Material 1/initial velocity': line 25: '{' is not allowed"), std::string::npos) << brace;
  const auto nested = error_of(std::string("subsection A\n") + "subsection A\n" + "subsection A\n" + "subsection A\n" +
                               "subsection A\n" + "subsection A\n" + "subsection A\n" + "subsection A\n" +
                               "subsection A\n");
  EXPECT_NE(nested.find("line 9: subsections nested deeper than 8 levels"), std::string::npos) << nested;
  // deal.II's echo of the parameters is quadratic in the number of subsections: at most 1000 of a kind.
  std::string probes;
  for (int i = 0; i <= 1000; ++i)
    probes += "subsection Probe p" + std::to_string(i) + "\n set location = 0, 0, 0\nend\n";
  const auto many = error_of(steel() + probes);
  EXPECT_NE(many.find("line 3006: more than 1000 'Probe <...>' subsections"), std::string::npos) << many;
  const auto cr = error_of(steel() + "set title = a\rb\n");
  EXPECT_NE(cr.find("control character 0x0d"), std::string::npos) << cr;
  // nan and inf do not pass deal.II's Double pattern (it names the key and the pattern).
  for (const char *value : {"nan", "inf", "-inf", "1e999"})
    {
      const auto e = error_of(material_with(std::string(" set bulk modulus = ") + value));
      EXPECT_NE(e.find("bulk modulus"), std::string::npos) << value << ": " << e;
    }
  const auto list = error_of(box(3, "1, nan, 1", "1, 1, 1", 1e-6) + steel());
  EXPECT_NE(list.find("upper corner"), std::string::npos) << list;
}

// What deal.II accepts stays accepted: tabs, upper case statements, trailing spaces, Windows
// line ends, continuation lines, a UTF-8 byte order mark.
TEST(InputHardening, OrdinaryVariantsStillParse)
{
  std::string text = "\xEF\xBB\xBF" + box(3, "1, 1, 1", "1, 1, 1", 1e-6) +
                     "SUBSECTION Material 1\r\n\tset density\t  = 7850   \r\n  SET Young's modulus = \\\n 200e9\n"
                     "  set Poisson ratio = 0.3 # comment\nEND\n";
  const auto in = parse(text);
  ASSERT_EQ(in.materials.size(), 1u);
  EXPECT_DOUBLE_EQ(in.materials[0].density, 7850);
  EXPECT_DOUBLE_EQ(in.materials[0].youngs_modulus, 200e9);
  // A long but legal list.
  std::string ids = "1";
  for (int i = 2; i < 5000; ++i)
    ids += ", " + std::to_string(i);
  EXPECT_EQ(error_of(box(3, "1, 1, 1", "1, 1, 1", 1e-6, 1, "matrix-free", 0.5, "  set refine material ids = " + ids + "\n") +
                     steel()),
            "");
}
