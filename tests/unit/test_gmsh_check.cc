// The gmsh file check run before deal.II's GridIn (issue 12): every shipped mesh passes, every
// truncation of one is refused unless it is the whole file, and each kind of corruption is an
// InputError that names the file and the section.
#include <shard/base/errors.h>
#include <shard/io/gmsh_check.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <sstream>
#include <string>
#include <vector>

using shard::InputError;
using shard::io::check_gmsh_file;
using shard::io::check_gmsh_text;

namespace
{
  namespace fs = std::filesystem;

  const std::string source_dir = SHARD_SOURCE_DIR;

  std::string
  read(const std::string &path)
  {
    std::ifstream in(path, std::ios::binary);
    EXPECT_TRUE(in) << "cannot open " << path;
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  }

  /// meshes/*.msh and every .msh under tests/ and examples/, except the deliberately corrupt
  /// regression inputs tests/regression/inputs/mesh_*.msh.
  std::vector<std::string>
  shipped_meshes()
  {
    std::vector<std::string> files;
    for (const auto &entry : fs::directory_iterator(source_dir + "/meshes"))
      if (entry.path().extension() == ".msh")
        files.push_back(entry.path().string());
    for (const std::string folder : {"/tests", "/examples"})
      if (fs::is_directory(source_dir + folder))
        for (const auto &entry : fs::recursive_directory_iterator(source_dir + folder))
          if (entry.path().extension() == ".msh" && entry.path().filename().string().rfind("mesh_", 0) != 0)
            files.push_back(entry.path().string());
    std::sort(files.begin(), files.end());
    return files;
  }

  std::vector<std::string>
  corrupt_regression_meshes()
  {
    std::vector<std::string> files;
    for (const auto &entry : fs::directory_iterator(source_dir + "/tests/regression/inputs"))
      if (entry.path().extension() == ".msh" && entry.path().filename().string().rfind("mesh_", 0) == 0)
        files.push_back(entry.path().string());
    std::sort(files.begin(), files.end());
    return files;
  }

  /// The dimension a shipped mesh is for: 3 if it has hexahedra (the check accepts it for
  /// exactly one dimension; asserted in AcceptsEveryShippedMesh).
  unsigned int
  dimension_of(const std::string &path)
  {
    try
      {
        check_gmsh_file(path, 3);
        return 3;
      }
    catch (const InputError &)
      {
        return 2;
      }
  }

  /// The reason of the InputError the check of `text` throws, or "accepted".
  std::string
  reason_of(const std::string &text, const unsigned int dim, const std::string &name = "test.msh")
  {
    try
      {
        check_gmsh_text(name, text, dim);
      }
    catch (const InputError &e)
      {
        EXPECT_EQ(e.file, name);
        EXPECT_EQ(e.key, "Mesh/file");
        EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
        return e.reason;
      }
    return "accepted";
  }

  /// `text` with the first occurrence of `from` replaced by `to` (which must be there).
  std::string
  replaced(std::string text, const std::string &from, const std::string &to)
  {
    const auto at = text.find(from);
    EXPECT_NE(at, std::string::npos) << "'" << from << "' is not in the text";
    if (at != std::string::npos)
      text.replace(at, from.size(), to);
    return text;
  }

  /// Line `n` (0-based) after the line that is exactly `header`, e.g. the count line of $Nodes.
  std::string
  line_after(const std::string &text, const std::string &header, const unsigned int n)
  {
    std::istringstream in(text);
    std::string        line;
    while (std::getline(in, line))
      if (line == header)
        break;
    for (unsigned int i = 0; i <= n && std::getline(in, line);)
      if (++i > n)
        return line;
    ADD_FAILURE() << "no line " << n << " after " << header;
    return "";
  }

  const std::string plate41 = source_dir + "/meshes/plate_2d.msh";
  const std::string plate22 = source_dir + "/meshes/plate_2d_v2.msh";
  const std::string bar41   = source_dir + "/meshes/bar_3d.msh";
  const std::string bar22   = source_dir + "/meshes/bar_3d_v2.msh";

  // The smallest MSH 4.1 and 2.2 files: one quadrilateral.
  const std::string tiny41 = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n"
                             "$Entities\n0 0 1 0\n1 0 0 0 1 1 0 1 5 0\n$EndEntities\n"
                             "$Nodes\n1 4 1 4\n2 1 0 4\n1\n2\n3\n4\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n$EndNodes\n"
                             "$Elements\n1 1 1 1\n2 1 3 1\n1 1 2 3 4\n$EndElements\n";
  const std::string tiny22 = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n"
                             "$PhysicalNames\n1\n2 5 \"plate\"\n$EndPhysicalNames\n"
                             "$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 1 1 0\n4 0 1 0\n$EndNodes\n"
                             "$Elements\n1\n1 3 2 5 1 1 2 3 4\n$EndElements\n";
} // namespace

TEST(GmshCheck, AcceptsEveryShippedMesh)
{
  const auto files = shipped_meshes();
  std::set<std::string> names;
  for (const auto &f : files)
    names.insert(fs::path(f).filename().string());
  for (const std::string expected : {"plate_2d.msh", "plate_2d_v2.msh", "bar_3d.msh", "bar_3d_v2.msh"})
    EXPECT_EQ(names.count(expected), 1u) << expected << " not found under " << source_dir;
  for (const auto &f : files)
    {
      int accepted = 0;
      for (const unsigned int dim : {2u, 3u})
        try
          {
            check_gmsh_file(f, dim);
            ++accepted;
          }
        catch (const InputError &e)
          {
            EXPECT_NE(e.reason.find("$Elements"), std::string::npos) << f << ": " << e.what();
            EXPECT_NE(e.reason.find("hexahedron"), std::string::npos) << f << ": " << e.what();
          }
      EXPECT_EQ(accepted, 1) << f << " should be a mesh for exactly one of 2D and 3D";
    }
  EXPECT_EQ(dimension_of(plate41), 2u);
  EXPECT_EQ(dimension_of(bar22), 3u);
  EXPECT_EQ(reason_of(tiny41, 2), "accepted");
  EXPECT_EQ(reason_of(tiny22, 2), "accepted");
}

// Every shipped mesh cut at many byte offsets (every offset in the first 2 KB, 16 bytes either side
// of every section marker, 300 spread over the file and the last 64): refused with an InputError
// naming the file and a section, unless the cut is at or after the end of the last $EndElements.
TEST(GmshCheck, RefusesEveryTruncation)
{
  for (const auto &f : shipped_meshes())
    {
      const std::string  text = read(f);
      const unsigned int dim  = dimension_of(f);
      const std::size_t  whole = text.rfind("$EndElements") + std::string("$EndElements").size();
      ASSERT_NE(text.rfind("$EndElements"), std::string::npos) << f;
      // After the last $EndElements the shipped meshes hold only whitespace.
      ASSERT_EQ(text.find_first_not_of(" \t\r\n", whole), std::string::npos) << f;
      std::set<std::size_t> cuts;
      for (std::size_t n = 0; n <= std::min<std::size_t>(2048, text.size()); ++n)
        cuts.insert(n);
      for (std::size_t at = text.find('$'); at != std::string::npos; at = text.find('$', at + 1))
        for (std::size_t n = at >= 16 ? at - 16 : 0; n <= std::min(text.size(), at + 16); ++n)
          cuts.insert(n);
      for (std::size_t k = 0; k <= 300; ++k)
        cuts.insert(text.size() * k / 300);
      for (std::size_t n = text.size() >= 64 ? text.size() - 64 : 0; n <= text.size(); ++n)
        cuts.insert(n);
      unsigned int refused = 0;
      for (const std::size_t n : cuts)
        {
          const std::string name = f + ".cut" + std::to_string(n);
          try
            {
              check_gmsh_text(name, text.substr(0, n), dim);
              EXPECT_GE(n, whole) << f << " cut after " << n << " of " << text.size() << " bytes was accepted";
            }
          catch (const InputError &e)
            {
              ++refused;
              EXPECT_LT(n, whole) << f << " whole file refused: " << e.what();
              EXPECT_EQ(e.file, name);
              EXPECT_EQ(e.reason.rfind("$", 0), 0u) << "the message should start with the section: " << e.what();
            }
          catch (const std::exception &e)
            {
              ADD_FAILURE() << f << " cut after " << n << " bytes: not an InputError: " << e.what();
            }
        }
      EXPECT_GT(refused, 300u) << f;
    }
}

// A cut inside each section is reported in that section.
TEST(GmshCheck, NamesTheSectionOfATruncation)
{
  for (const std::string &f : {plate41, plate22, bar41, bar22})
    {
      const std::string text = read(f);
      for (const std::string section : {"$PhysicalNames", "$Entities", "$Nodes", "$Elements"})
        {
          const auto begin = text.find(section + "\n");
          const auto end   = text.find("$End" + section.substr(1));
          if (begin == std::string::npos)
            {
              EXPECT_EQ(section, "$Entities") << f; // only MSH 2.2 has none
              continue;
            }
          for (const double where : {0.3, 0.5, 0.9})
            {
              const std::size_t n = begin + section.size() + 1 +
                                    static_cast<std::size_t>(where * static_cast<double>(end - begin - section.size() - 1));
              const std::string reason = reason_of(text.substr(0, n), dimension_of(f));
              EXPECT_EQ(reason.rfind(section + " (line", 0), 0u) << f << " cut at " << n << ": " << reason;
            }
        }
    }
}

TEST(GmshCheck, MissingNodeOfAnElement)
{
  // 2.2: the last quadrilateral refers to node 999999.
  const std::string v22 = read(plate22);
  const std::string quad = line_after(v22, "$Elements", 216); // the last of 216 elements
  ASSERT_EQ(quad.rfind("216 3 ", 0), 0u) << quad;
  const std::string broken = replaced(v22, "\n" + quad + "\n", "\n" + quad.substr(0, quad.rfind(' ')) + " 999999\n");
  const std::string reason = reason_of(broken, 2);
  EXPECT_NE(reason.find("$Elements"), std::string::npos) << reason;
  EXPECT_NE(reason.find("refers to node 999999, which is not in $Nodes"), std::string::npos) << reason;
  // 4.1: a quadrilateral refers to node 5 of a 4-node mesh.
  const std::string r41 = reason_of(replaced(tiny41, "1 1 2 3 4\n", "1 1 2 3 5\n"), 2);
  EXPECT_NE(r41.find("$Elements (line 23): element 1 refers to node 5"), std::string::npos) << r41;
}

TEST(GmshCheck, CountLargerThanTheEntries)
{
  const std::string v22 = read(plate22);
  const std::string r1  = reason_of(replaced(v22, "$Nodes\n189\n", "$Nodes\n190\n"), 2);
  EXPECT_NE(r1.find("$Nodes"), std::string::npos) << r1;
  EXPECT_NE(r1.find("after 189 of the 190 nodes"), std::string::npos) << r1;
  const std::string v41 = read(plate41);
  const std::string r2  = reason_of(replaced(v41, "$PhysicalNames\n6\n", "$PhysicalNames\n7\n"), 2);
  EXPECT_NE(r2.find("$PhysicalNames (line 12)"), std::string::npos) << r2;
  EXPECT_NE(r2.find("count is larger than the entries"), std::string::npos) << r2;
  // Fewer: the next entry stands where $EndElements is expected.
  const std::string r3 = reason_of(replaced(tiny22, "$Elements\n1\n", "$Elements\n0\n"), 2);
  EXPECT_NE(r3.find("$Elements (line 17)"), std::string::npos) << r3;
  EXPECT_NE(r3.find("more entries than the count says"), std::string::npos) << r3;
  // 4.1: the blocks hold more than the header.
  const std::string r4 = reason_of(replaced(tiny41, "$Nodes\n1 4 1 4\n", "$Nodes\n1 3 1 4\n"), 2);
  EXPECT_NE(r4.find("$Nodes (line 10): the blocks hold more nodes than the 3"), std::string::npos) << r4;
  // 4.1: an entity count one too large.
  const std::string r5 = reason_of(replaced(tiny41, "0 0 1 0\n", "0 0 2 0\n"), 2);
  EXPECT_NE(r5.find("$Entities"), std::string::npos) << r5;
}

TEST(GmshCheck, HugeCountsAreRefusedBeforeAnyAllocation)
{
  const std::string v22 = read(plate22);
  const std::string r1  = reason_of(replaced(v22, "$Nodes\n189\n", "$Nodes\n1000000000000000000\n"), 2);
  EXPECT_NE(r1.find("$Nodes (line 14): the number of nodes is 1000000000000000000"), std::string::npos) << r1;
  // Within deal.II's int but far more than the file can hold.
  const std::string r2 = reason_of(replaced(v22, "$Elements\n216\n", "$Elements\n2000000000\n"), 2);
  EXPECT_NE(r2.find("$Elements"), std::string::npos) << r2;
  EXPECT_NE(r2.find("cannot fit in the"), std::string::npos) << r2;
  const std::string v41 = read(plate41);
  for (const auto &[from, to, section] :
       std::vector<std::array<std::string, 3>>{{"$Entities\n6 7 2 0\n", "$Entities\n6 7 2000000000 0\n", "$Entities"},
                                               {"$Nodes\n15 189 1 189\n", "$Nodes\n15 1000000000000000000 1 189\n", "$Nodes"},
                                               {"$Nodes\n15 189 1 189\n", "$Nodes\n2147483647 189 1 189\n", "$Nodes"},
                                               {"$PhysicalNames\n6\n", "$PhysicalNames\n999999999\n", "$PhysicalNames"},
                                               {"$PhysicalNames\n6\n", "$PhysicalNames\n99999999999999999999999\n",
                                                "$PhysicalNames"}})
    {
      const std::string reason = reason_of(replaced(v41, from, to), 2);
      EXPECT_EQ(reason.rfind(section + " (line", 0), 0u) << reason;
    }
}

TEST(GmshCheck, NotANumber)
{
  const std::string v22 = read(plate22);
  const std::string node = line_after(v22, "$Nodes", 5);
  for (const std::string bad : {"abc", "nan", "inf", "1e999", "0x10", "1.5.2", "--1", ""})
    {
      std::string token = bad.empty() ? std::string("1\0", 2) : bad;
      const std::string reason =
        reason_of(replaced(v22, "\n" + node + "\n", "\n" + node.substr(0, node.rfind(' ')) + " " + token + "\n"), 2);
      EXPECT_NE(reason.find("$Nodes (line 19): expected a finite number for a node coordinate"), std::string::npos)
        << bad << ": " << reason;
    }
  // A node tag that is not an integer, and a negative count.
  const std::string r1 = reason_of(replaced(tiny22, "\n3 1 1 0\n", "\n3.0 1 1 0\n"), 2);
  EXPECT_NE(r1.find("$Nodes (line 12): expected an integer for a node tag, found '3.0'"), std::string::npos) << r1;
  const std::string r2 = reason_of(replaced(tiny22, "$Nodes\n4\n", "$Nodes\n-4\n"), 2);
  EXPECT_NE(r2.find("$Nodes (line 9): expected a non-negative integer"), std::string::npos) << r2;
}

TEST(GmshCheck, PhysicalNames)
{
  const std::string v41 = read(plate41);
  const std::string r1  = reason_of(replaced(v41, "1 1 \"xmin\"", "1 1 xmin"), 2);
  EXPECT_NE(r1.find("$PhysicalNames (line 6): the name of physical group (1, 1) must be in double quotes"),
            std::string::npos)
    << r1;
  const std::string r2 = reason_of(replaced(v41, "1 1 \"xmin\"", "1 1 \"xmin"), 2);
  EXPECT_NE(r2.find("double quotes"), std::string::npos) << r2;
  const std::string r3 = reason_of(replaced(v41, "1 1 \"xmin\"", "x 1 \"xmin\""), 2);
  EXPECT_NE(r3.find("$PhysicalNames (line 6): expected an integer for the dimension"), std::string::npos) << r3;
  const std::string r4 = reason_of(replaced(v41, "1 1 \"xmin\"", "1 2 \"xmin\""), 2);
  EXPECT_NE(r4.find("$PhysicalNames (line 7): physical group (1, 2) is named twice"), std::string::npos) << r4;
  const std::string r5 = reason_of(replaced(v41, "1 1 \"xmin\"", "1 1 \"a $EndPhysicalNames b\""), 2);
  EXPECT_NE(r5.find("$PhysicalNames (line 6)"), std::string::npos) << r5;
  const std::string r6 = reason_of(replaced(v41, "1 1 \"xmin\"", "7 1 \"xmin\""), 2);
  EXPECT_NE(r6.find("expected 0, 1, 2 or 3"), std::string::npos) << r6;
  // Names with spaces are fine.
  EXPECT_EQ(reason_of(replaced(v41, "1 1 \"xmin\"", "1 1 \"x min\""), 2), "accepted");
  // Cut inside the section (deal.II's reader never returns on this).
  const std::string r7 = reason_of(v41.substr(0, v41.find("2 1 \"material1\"")), 2);
  EXPECT_NE(r7.find("$PhysicalNames (line 9): the file ends after 4 of the 6 physical names"), std::string::npos) << r7;
}

TEST(GmshCheck, SectionNotClosed)
{
  const std::string v41 = read(plate41);
  const std::string r1  = reason_of(replaced(v41, "$EndNodes\n", ""), 2);
  EXPECT_NE(r1.find("$Nodes (line 426): found '$Elements' where $EndNodes was expected"), std::string::npos) << r1;
  const std::string v22 = read(plate22);
  const std::string r2  = reason_of(replaced(v22, "$EndNodes\n", ""), 2);
  EXPECT_NE(r2.find("$Nodes (line 204): found '$Elements' where $EndNodes was expected"), std::string::npos) << r2;
  const std::string r3 = reason_of(replaced(v41, "$EndEntities\n", ""), 2);
  EXPECT_NE(r3.find("$Entities (line 30): found '$Nodes' where $EndEntities was expected"), std::string::npos) << r3;
  const std::string r4 = reason_of(replaced(v22, "$EndElements", ""), 2);
  EXPECT_EQ(r4.rfind("$Elements (line ", 0), 0u) << r4;
  EXPECT_NE(r4.find("the file ends before $EndElements"), std::string::npos) << r4;
  const std::string r5 = reason_of(replaced(v22, "$EndMeshFormat\n", ""), 2);
  EXPECT_NE(r5.find("$MeshFormat (line 3): found '$PhysicalNames' where $EndMeshFormat"), std::string::npos) << r5;
  const std::string r6 = reason_of(replaced(tiny22, "$Nodes\n", ""), 2);
  EXPECT_NE(r6.find("$PhysicalNames (line 8): unexpected text '4' outside any section"), std::string::npos) << r6;
  // No $Elements at all, or no $Nodes.
  const std::string r7 = reason_of(tiny22.substr(0, tiny22.find("$Elements")), 2);
  EXPECT_EQ(r7.rfind("$Elements: the file has no $Elements section", 0), 0u) << r7;
}

TEST(GmshCheck, BinaryAndUnsupportedFormats)
{
  const std::string v41 = read(plate41);
  const std::string r1  = reason_of(replaced(v41, "4.1 0 8", "4.1 1 8"), 2);
  EXPECT_NE(r1.find("$MeshFormat (line 2): binary gmsh files are not supported; save the mesh as ASCII"),
            std::string::npos)
    << r1;
  const std::string r2 = reason_of(replaced(v41, "4.1 0 8", "4 0 8"), 2);
  EXPECT_NE(r2.find("$MeshFormat (line 2): MSH version 4 is not supported"), std::string::npos) << r2;
  const std::string r3 = reason_of(replaced(v41, "4.1 0 8", "4.1 0 4"), 2);
  EXPECT_NE(r3.find("data-size"), std::string::npos) << r3;
  const std::string r4 = reason_of("$NOD\n1\n1 0 0 0\n$ENDNOD\n", 2);
  EXPECT_NE(r4.find("MSH version 1"), std::string::npos) << r4;
  const std::string r5 = reason_of("solid cube\nendsolid\n", 2);
  EXPECT_NE(r5.find("$MeshFormat (line 1): the file does not start with $MeshFormat"), std::string::npos) << r5;
  EXPECT_EQ(reason_of("", 2).rfind("$MeshFormat: the file is empty", 0), 0u);
  // Partitioned meshes.
  const std::string r6 = reason_of(replaced(v41, "$Nodes\n", "$PartitionedEntities\n0\n$EndPartitionedEntities\n$Nodes\n"), 2);
  EXPECT_NE(r6.find("$PartitionedEntities (line 31): partitioned meshes are not supported"), std::string::npos) << r6;
}

TEST(GmshCheck, ExtraSections)
{
  // After $EndElements deal.II reads nothing: closed sections are skipped, unclosed ones refused.
  const std::string extra = "$NodeData\n1\n\"u\"\n1\n0.0\n3\n0\n1\n4\n1 0\n2 0\n3 0\n4 0\n$EndNodeData\n"
                            "$Periodic\n0\n$EndPeriodic\n";
  EXPECT_EQ(reason_of(tiny41 + extra, 2), "accepted");
  EXPECT_EQ(reason_of(tiny22 + extra, 2), "accepted");
  const std::string r1 = reason_of(tiny22 + extra.substr(0, extra.find("$EndNodeData")), 2);
  EXPECT_EQ(r1.rfind("$NodeData (line ", 0), 0u) << r1;
  EXPECT_NE(r1.find("the file ends before $EndNodeData (the section opened at line 19"), std::string::npos) << r1;
  const std::string r2 = reason_of(tiny22 + "$NodeData\n1\n$Periodic\n$EndPeriodic\n", 2);
  EXPECT_NE(r2.find("$NodeData (line 21): found '$Periodic' before $EndNodeData"), std::string::npos) << r2;
  const std::string r3 = reason_of(tiny22 + "$Nodes\n0\n$EndNodes\n", 2);
  EXPECT_NE(r3.find("$Nodes (line 19): a second $Nodes"), std::string::npos) << r3;
  // Before $Nodes deal.II stops at any other section.
  const std::string r4 = reason_of(replaced(tiny22, "$Nodes\n", "$Comments\nhello\n$EndComments\n$Nodes\n"), 2);
  EXPECT_NE(r4.find("$Comments (line 8): deal.II's reader accepts only $PhysicalNames"), std::string::npos) << r4;
  const std::string r5 = reason_of(tiny22 + "trailing garbage\n", 2);
  EXPECT_NE(r5.find("outside any section"), std::string::npos) << r5;
}

TEST(GmshCheck, Entities41)
{
  // A node block on an entity that $Entities does not have.
  const std::string r1 = reason_of(replaced(tiny41, "2 1 0 4\n", "2 9 0 4\n"), 2);
  EXPECT_NE(r1.find("$Nodes (line 10): the block refers to entity (dimension 2, tag 9), which is not in $Entities"),
            std::string::npos)
    << r1;
  // An element block with an entity dimension out of range (deal.II indexes an array with it).
  const std::string r2 = reason_of(replaced(tiny41, "2 1 3 1\n", "7 1 3 1\n"), 2);
  EXPECT_NE(r2.find("$Elements (line 22): the entity dimension of a block is 7"), std::string::npos) << r2;
  // Two physical tags on one entity (deal.II supports one).
  const std::string r3 = reason_of(replaced(tiny41, "1 0 0 0 1 1 0 1 5 0\n", "1 0 0 0 1 1 0 2 5 6 0\n"), 2);
  EXPECT_NE(r3.find("$Entities (line 6): surface 1 has 2 physical tags"), std::string::npos) << r3;
  // Bounding-entity count larger than the line.
  const std::string r4 = reason_of(replaced(tiny41, "1 0 0 0 1 1 0 1 5 0\n", "1 0 0 0 1 1 0 1 5 3 1\n"), 2);
  EXPECT_NE(r4.find("$Entities (line 6): surface 1: expected 13 values"), std::string::npos) << r4;
  // No $Entities at all.
  const std::string no_entities = tiny41.substr(0, tiny41.find("$Entities")) + tiny41.substr(tiny41.find("$Nodes"));
  const std::string r5           = reason_of(no_entities, 2);
  EXPECT_NE(r5.find("$Nodes (line 4): an MSH 4.1 file needs an $Entities section"), std::string::npos) << r5;
  // Node tag range in the header that does not match the tags.
  const std::string r6 = reason_of(replaced(tiny41, "1 4 1 4\n", "1 4 1 9\n"), 2);
  EXPECT_NE(r6.find("$Nodes (line 9): the header gives the node tags 1..9, but they are 1..4"), std::string::npos) << r6;
  const std::string r7 = reason_of(replaced(tiny41, "\n4\n0 0 0", "\n5\n0 0 0"), 2);
  EXPECT_NE(r7.find("node tag 5 is outside the range 1..4"), std::string::npos) << r7;
  // Parametric nodes.
  const std::string r8 = reason_of(replaced(tiny41, "2 1 0 4\n", "2 1 1 4\n"), 2);
  EXPECT_NE(r8.find("$Nodes (line 10): parametric nodes"), std::string::npos) << r8;
}

TEST(GmshCheck, ElementTypesAndCells)
{
  // A triangle: Shard needs quadrilaterals.
  const std::string tri = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n3\n1 0 0 0\n2 1 0 0\n3 0 1 0\n$EndNodes\n"
                          "$Elements\n1\n1 2 2 1 1 1 2 3\n$EndElements\n";
  const std::string r1 = reason_of(tri, 2);
  EXPECT_NE(r1.find("$Elements (line 12): element type 2 (triangle): Shard needs a mesh of quadrilaterals"),
            std::string::npos)
    << r1;
  // A second-order quadrilateral, an unknown type, and a quadrilateral with 3 nodes.
  const std::string r2 = reason_of(replaced(tiny22, "1 3 2 5 1 1 2 3 4", "1 10 2 5 1 1 2 3 4 1 2 3 4 1"), 2);
  EXPECT_NE(r2.find("element type 10 (second-order quadrilateral) is not supported"), std::string::npos) << r2;
  const std::string r3 = reason_of(replaced(tiny22, "1 3 2 5 1 1 2 3 4", "1 99 2 5 1 1 2 3 4"), 2);
  EXPECT_NE(r3.find("$Elements (line 17): unknown element type 99"), std::string::npos) << r3;
  const std::string r4 = reason_of(replaced(tiny22, "1 3 2 5 1 1 2 3 4", "1 3 2 5 1 1 2 3"), 2);
  EXPECT_NE(r4.find("$Elements (line 17): element 1 of type 3 (quadrilateral) needs 4 node tags, found 3"),
            std::string::npos)
    << r4;
  // A negative physical tag (deal.II would read it as an unsigned id).
  const std::string r5 = reason_of(replaced(tiny22, "1 3 2 5 1 1 2 3 4", "1 3 2 -5 1 1 2 3 4"), 2);
  EXPECT_NE(r5.find("$Elements (line 17): the physical tag of element 1 is -5"), std::string::npos) << r5;
  // A 2D mesh for a 3D run and a 3D mesh for a 2D run.
  const std::string r6 = reason_of(tiny22, 3);
  EXPECT_NE(r6.find("$Elements (line 16): the mesh has no hexahedron (element type 5), so no cell for a 3D run; "
                    "it has 1 quadrilateral"),
            std::string::npos)
    << r6;
  const std::string r7 = reason_of(read(bar41), 2);
  EXPECT_NE(r7.find("$Elements"), std::string::npos) << r7;
  EXPECT_NE(r7.find("hexahedron (element type 5) in a mesh for a 2D run"), std::string::npos) << r7;
  // Only boundary lines: no cell.
  const std::string lines = replaced(tiny22, "1 3 2 5 1 1 2 3 4", "1 1 2 5 1 1 2");
  const std::string r8    = reason_of(lines, 2);
  EXPECT_NE(r8.find("no quadrilateral (element type 3)"), std::string::npos) << r8;
  // A duplicate node tag.
  const std::string r9 = reason_of(replaced(tiny22, "\n3 1 1 0\n", "\n2 1 1 0\n"), 2);
  EXPECT_NE(r9.find("$Nodes (line 12): node tag 2 appears twice (also at line 11)"), std::string::npos) << r9;
}

TEST(GmshCheck, OddBytesAreHandled)
{
  // CRLF line ends, no newline at the end, blank lines and tabs are fine.
  std::string crlf;
  for (const char c : tiny22)
    crlf += c == '\n' ? std::string("\r\n") : std::string(1, c);
  EXPECT_EQ(reason_of(crlf, 2), "accepted");
  EXPECT_EQ(reason_of(tiny41.substr(0, tiny41.size() - 1), 2), "accepted");
  EXPECT_EQ(reason_of(replaced(tiny22, "\n$Elements", "\n\n\t\n$Elements"), 2), "accepted");
  // Embedded NULs, a very long line, a control character in a name.
  const std::string r1 = reason_of(replaced(tiny22, "$EndNodes", std::string("$EndNodes\0", 10)), 2);
  EXPECT_NE(r1.find("$Nodes (line 14): found '$EndNodes\\x00' where $EndNodes was expected"), std::string::npos) << r1;
  const std::string r2 = reason_of(replaced(tiny22, "1 0 0 0\n", "1 0 0 0" + std::string(1 << 20, '7') + "\n"), 2);
  EXPECT_NE(r2.find("$Nodes (line 10): expected a finite number for a node coordinate, found '07777"), std::string::npos)
    << r2.substr(0, 200);
  const std::string r3 = reason_of(replaced(tiny22, "\"plate\"", std::string("\"pl\0te\"", 7)), 2);
  EXPECT_NE(r3.find("$PhysicalNames (line 6): the name of physical group (2, 5) holds a control character"),
            std::string::npos)
    << r3;
  // Every single byte value but the digits 1-9 (node tags) at the start of a node line.
  for (int c = 0; c < 256; ++c)
    {
      if (c >= '1' && c <= '9')
        continue;
      const std::string reason = reason_of(replaced(tiny22, "\n2 1 0 0\n", "\n" + std::string(1, char(c)) + " 1 0 0\n"), 2);
      EXPECT_EQ(reason.rfind("$Nodes (line", 0), 0u) << c << ": " << reason;
    }
}

TEST(GmshCheck, TheFile)
{
  try
    {
      check_gmsh_file("no_such_mesh.msh", 2);
      ADD_FAILURE() << "a missing file was accepted";
    }
  catch (const InputError &e)
    {
      EXPECT_EQ(e.file, "no_such_mesh.msh");
      EXPECT_NE(e.reason.find("cannot open"), std::string::npos) << e.what();
    }
  EXPECT_THROW(check_gmsh_file(source_dir + "/meshes", 2), InputError);
  // The corrupt regression inputs are refused, naming the file.
  const auto corrupt = corrupt_regression_meshes();
  EXPECT_GE(corrupt.size(), 4u);
  for (const auto &f : corrupt)
    try
      {
        check_gmsh_file(f, dimension_of(f));
        ADD_FAILURE() << f << " was accepted";
      }
    catch (const InputError &e)
      {
        EXPECT_EQ(e.file, f);
        EXPECT_EQ(e.reason.rfind("$", 0), 0u) << e.what();
      }
}
