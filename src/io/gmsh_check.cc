// Validation of gmsh .msh files before deal.II reads them; see include/shard/io/gmsh_check.h.
//
// What deal.II 9.4.1's GridIn::read_msh(std::istream &) does, and so what is checked here:
//  - it reads whitespace-separated tokens; the first must be $MeshFormat, then "version
//    file-type data-size" (version 2.0..4.1, file-type 0 and data-size 8 are only debug-mode
//    Asserts) and $EndMeshFormat;
//  - then, in this order only: $PhysicalNames (skipped token by token until
//    $EndPhysicalNames: the hang of a truncated file), $Entities (4.x: counts, then per entity
//    tag, box, at most one physical tag, bounding entities), $PartitionedEntities (skipped), and
//    $Nodes, which must come next; $Elements must follow $EndNodes directly; what follows
//    $EndElements is never read;
//  - $Nodes 4.1: blocks "entityDim entityTag parametric n", n tags, n coordinate lines; the
//    vertex array is sized by the header's count and the block counts are trusted (their sum is
//    only a debug Assert): the out-of-bounds writes of a truncated file;
//  - $Elements: types 1 (line), 2, 3 (quadrilateral), 4, 5 (hexahedron) and 15 (point); the
//    material or boundary id is the first tag (2.x) or the physical tag of the block's entity
//    (4.x, tag_maps[entityDim][entityTag] with no bounds check on entityDim); a 3D face with an
//    unknown node is only a debug Assert; no cell at all is an error.
// Shard needs quadrilaterals (2D) or hexahedra (3D), so triangles and tetrahedra are refused too.
// Records are checked one per line, as gmsh writes them, so that messages can give the line.
#include <shard/base/errors.h>
#include <shard/io/gmsh_check.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <set>
#include <string_view>
#include <utility>
#include <vector>

namespace shard::io
{
  namespace
  {
    using u64 = std::uint64_t;

    // deal.II reads counts into int or unsigned int and tags into int.
    constexpr u64 max_int = static_cast<u64>(std::numeric_limits<int>::max());

    bool
    is_space(const char c)
    {
      return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f';
    }

    /// A token for a message: quoted, at most 40 characters, other bytes than printable ASCII as \xNN.
    std::string
    shown(const std::string_view token)
    {
      static const char hex[] = "0123456789abcdef";
      std::string       s     = "'";
      for (std::size_t i = 0; i < token.size() && i < 40; ++i)
        {
          const auto c = static_cast<unsigned char>(token[i]);
          if (c >= 0x20 && c < 0x7f)
            s += static_cast<char>(c);
          else
            s += std::string("\\x") + hex[c >> 4] + hex[c & 15];
        }
      if (token.size() > 40)
        s += "...";
      return s + "'";
    }

    std::string
    plural(const u64 n, const std::string &what)
    {
      return std::to_string(n) + " " + what;
    }

    /// A non-negative decimal integer (digits only), or false.
    bool
    parse_unsigned(const std::string_view t, u64 &value)
    {
      if (t.empty() || t.size() > 19)
        return false;
      value = 0;
      for (const char c : t)
        {
          if (c < '0' || c > '9')
            return false;
          value = value * 10 + static_cast<u64>(c - '0');
        }
      return true;
    }

    /// A decimal integer with an optional sign that fits in an int, or false.
    bool
    parse_int(const std::string_view t, long long &value)
    {
      if (t.empty())
        return false;
      const bool negative = t[0] == '-';
      const auto digits   = (t[0] == '-' || t[0] == '+') ? t.substr(1) : t;
      u64        magnitude;
      if (!parse_unsigned(digits, magnitude) || magnitude > max_int + (negative ? 1 : 0))
        return false;
      value = negative ? -static_cast<long long>(magnitude) : static_cast<long long>(magnitude);
      return true;
    }

    /// A finite real number in the decimal form std::istream reads ([sign] digits [. digits]
    /// [e [sign] digits]), or false.
    bool
    parse_real(std::string_view t, double &value)
    {
      std::size_t i = 0;
      if (i < t.size() && (t[i] == '+' || t[i] == '-'))
        ++i;
      std::size_t mantissa_digits = 0;
      while (i < t.size() && t[i] >= '0' && t[i] <= '9')
        ++i, ++mantissa_digits;
      if (i < t.size() && t[i] == '.')
        {
          ++i;
          while (i < t.size() && t[i] >= '0' && t[i] <= '9')
            ++i, ++mantissa_digits;
        }
      if (mantissa_digits == 0)
        return false;
      if (i < t.size() && (t[i] == 'e' || t[i] == 'E'))
        {
          ++i;
          if (i < t.size() && (t[i] == '+' || t[i] == '-'))
            ++i;
          std::size_t exponent_digits = 0;
          while (i < t.size() && t[i] >= '0' && t[i] <= '9')
            ++i, ++exponent_digits;
          if (exponent_digits == 0)
            return false;
        }
      if (i != t.size())
        return false;
      if (t[0] == '+')
        t.remove_prefix(1); // from_chars takes no '+'
      const auto result = std::from_chars(t.data(), t.data() + t.size(), value, std::chars_format::general);
      return result.ec == std::errc() && result.ptr == t.data() + t.size() && std::isfinite(value);
    }

    struct ElementType
    {
      int          type;
      const char  *name;
      unsigned int nodes;
      int          dim;
    };

    // Gmsh element types: the first-order ones and the common higher-order ones, for messages.
    constexpr ElementType element_types[] = {
      {1, "line", 2, 1},
      {2, "triangle", 3, 2},
      {3, "quadrilateral", 4, 2},
      {4, "tetrahedron", 4, 3},
      {5, "hexahedron", 8, 3},
      {6, "prism", 6, 3},
      {7, "pyramid", 5, 3},
      {8, "second-order line", 3, 1},
      {9, "second-order triangle", 6, 2},
      {10, "second-order quadrilateral", 9, 2},
      {11, "second-order tetrahedron", 10, 3},
      {12, "second-order hexahedron", 27, 3},
      {13, "second-order prism", 18, 3},
      {14, "second-order pyramid", 14, 3},
      {15, "point", 1, 0},
      {16, "8-node quadrilateral", 8, 2},
      {17, "20-node hexahedron", 20, 3},
    };

    const ElementType *
    find_element_type(const long long type)
    {
      for (const auto &e : element_types)
        if (e.type == type)
          return &e;
      return nullptr;
    }

    struct Line
    {
      std::size_t                   number = 0; ///< 1-based line number in the file
      std::string_view              text;       ///< without the '\n'
      std::vector<std::string_view> tokens;
    };

    class Checker
    {
    public:
      Checker(const std::string &path, const std::string &data, const unsigned int dim)
        : path_(path)
        , data_(data)
        , dim_(dim)
      {}

      void
      run()
      {
        read_mesh_format();
        // The sections deal.II reads, in its order; stage = the last one done.
        enum Stage
        {
          format,
          physical_names,
          entities,
          nodes,
          elements
        };
        Stage stage = format;
        Line  line;
        while (next_line(line))
          {
            const std::string name = header_name(line);
            section_               = name;
            section_line_          = line.number;
            if (stage == nodes && name != "$Elements")
              fail(line, "deal.II's reader expects $Elements right after $EndNodes, found " + shown(name));
            if (stage == elements)
              {
                if (name == "$MeshFormat" || name == "$PhysicalNames" || name == "$Entities" || name == "$Nodes" ||
                    name == "$Elements")
                  fail(line, "a second " + name + " section after $EndElements; expected each only once");
                skip_section(name);
                continue;
              }
            if (name == "$Elements" && stage == nodes)
              {
                read_elements();
                stage = elements;
              }
            else if (name == "$PhysicalNames" && stage == format)
              {
                read_physical_names();
                stage = physical_names;
              }
            else if (name == "$Entities" && version4_ && stage < entities)
              {
                read_entities();
                stage = entities;
              }
            else if (name == "$Nodes")
              {
                if (version4_ && stage != entities)
                  fail(line, "an MSH 4.1 file needs an $Entities section before $Nodes (the element blocks "
                             "refer to its entities, and deal.II takes the material and boundary ids from them)");
                read_nodes();
                stage = nodes;
              }
            else if (name == "$Elements")
              {
                fail(line, "$Elements before $Nodes; expected $Nodes first");
              }
            else if (name == "$PartitionedEntities")
              {
                fail(line, "partitioned meshes are not supported; save the mesh unpartitioned");
              }
            else if (name == "$Entities" && !version4_)
              {
                fail(line, "$Entities is not part of the MSH 2 format of this file (version " + version_ +
                             "); expected $PhysicalNames or $Nodes");
              }
            else if (name == "$PhysicalNames" || name == "$Entities")
              {
                fail(line, "out of order or repeated; deal.II's reader expects $MeshFormat, $PhysicalNames, " +
                             std::string(version4_ ? "$Entities, " : "") + "$Nodes and $Elements in this order");
              }
            else
              {
                fail(line, "deal.II's reader accepts only $PhysicalNames" +
                             std::string(version4_ ? " and $Entities" : "") +
                             " before $Nodes and $Elements; other sections such as this one must come after "
                             "$EndElements");
              }
          }
        if (stage < nodes)
          fail_at_end("$Nodes", "the file has no $Nodes section; expected $Nodes and then $Elements");
        if (stage < elements)
          fail_at_end("$Elements", "the file has no $Elements section after $EndNodes");
      }

    private:
      const std::string &path_;
      const std::string &data_;
      const unsigned int dim_;
      std::size_t        pos_     = 0;
      std::size_t        line_no_ = 0;
      std::string        section_ = "$MeshFormat";
      std::size_t        section_line_ = 1;
      std::string        version_;
      bool               version4_ = false;

      std::set<std::pair<long long, long long>>    entities_;   // (dim, tag), 4.1
      std::vector<std::pair<long long, std::size_t>> node_tags_; // (tag, line), sorted after $EndNodes

      [[noreturn]] void
      fail(const std::size_t line, const std::string &what) const
      {
        throw InputError(path_, "Mesh/file", section_ + " (line " + std::to_string(line) + "): " + what);
      }

      [[noreturn]] void
      fail(const Line &line, const std::string &what) const
      {
        // A problem on the last line of a file that does not end with a newline: likely a cut.
        if (line.number == line_no_ && pos_ == data_.size() && !data_.empty() && data_.back() != '\n')
          fail(line.number, what + " (this is the last line, and the file does not end with a newline: it looks "
                                   "truncated)");
        fail(line.number, what);
      }

      [[noreturn]] void
      fail_at_end(const std::string &section, const std::string &what) const
      {
        throw InputError(path_, "Mesh/file", section + ": " + what);
      }

      std::size_t
      remaining() const
      {
        return data_.size() - pos_;
      }

      /// The next line that is not blank, split into tokens; false at the end of the file.
      bool
      next_line(Line &line)
      {
        while (pos_ < data_.size())
          {
            const std::size_t end  = data_.find('\n', pos_);
            const std::size_t stop = end == std::string::npos ? data_.size() : end;
            line.text              = std::string_view(data_).substr(pos_, stop - pos_);
            line.number            = ++line_no_;
            pos_                   = end == std::string::npos ? data_.size() : end + 1;
            line.tokens.clear();
            std::size_t i = 0;
            while (i < line.text.size())
              {
                while (i < line.text.size() && is_space(line.text[i]))
                  ++i;
                const std::size_t begin = i;
                while (i < line.text.size() && !is_space(line.text[i]))
                  ++i;
                if (i > begin)
                  line.tokens.push_back(line.text.substr(begin, i - begin));
              }
            if (!line.tokens.empty())
              return true;
          }
        return false;
      }

      /// The section a header line opens ("$Nodes"); the line must hold that token only.
      std::string
      header_name(const Line &line)
      {
        const std::string_view t = line.tokens[0];
        if (t[0] != '$')
          fail(line, "unexpected text " + shown(t) + " outside any section (after the end of section " + section_ +
                       " opened at line " + std::to_string(section_line_) + "); expected a section header such as $Nodes");
        if (t.size() == 1)
          fail(line, "a lone '$' after the end of section " + section_ + " opened at line " +
                       std::to_string(section_line_) + "; expected a section header such as $Nodes (the file is "
                       "truncated?)");
        if (t.substr(0, 4) == "$End")
          fail(line, "unexpected " + shown(t) + " outside any section (after the end of section " + section_ +
                       " opened at line " + std::to_string(section_line_) + "); expected a section header such as $Nodes");
        if (line.tokens.size() != 1)
          fail(line, "the section header " + shown(t) + " must be alone on its line, found " + shown(line.tokens[1]) +
                       " after it");
        return std::string(t);
      }

      /// The next record line of a section: the file must not end and the section must not close
      /// before `total` records were read (`done` so far; the count was at line `count_line`).
      void
      record(Line &line, const u64 done, const u64 total, const std::string &what, const std::size_t count_line)
      {
        if (!next_line(line))
          fail(line_no_, "the file ends after " + std::to_string(done) + " of the " + plural(total, what) +
                           " announced at line " + std::to_string(count_line) + " (the file is truncated); expected " +
                           std::to_string(total - done) + " more and then $End" + section_.substr(1));
        if (line.tokens[0][0] == '$')
          fail(line, "found " + shown(line.tokens[0]) + " after " + std::to_string(done) + " of the " +
                       plural(total, what) + " announced at line " + std::to_string(count_line) +
                       "; the count is larger than the entries");
      }

      /// The line closing the current section, after `total` entries counted at `count_line`.
      void
      end_section(const u64 total, const std::string &what, const std::size_t count_line)
      {
        const std::string end = "$End" + section_.substr(1);
        Line              line;
        if (!next_line(line))
          fail(line_no_, "the file ends before " + end + " (the file is truncated)" +
                           (what.empty() ? std::string() :
                                           "; expected " + end + " after the " + plural(total, what) +
                                             " announced at line " + std::to_string(count_line)));
        if (line.tokens[0] != end)
          {
            if (line.tokens[0][0] == '$')
              fail(line, "found " + shown(line.tokens[0]) + " where " + end + " was expected: every section must "
                           "be closed before the next one");
            fail(line, "found " + shown(line.tokens[0]) + " where " + end + " was expected after the " +
                         plural(total, what) + " announced at line " + std::to_string(count_line) +
                         "; there are more entries than the count says");
          }
        if (line.tokens.size() != 1)
          fail(line, end + " must be alone on its line, found " + shown(line.tokens[1]) + " after it");
      }

      void
      expect_tokens(const Line &line, const std::size_t n, const std::string &what)
      {
        if (line.tokens.size() != n)
          fail(line, "expected " + std::to_string(n) + " value" + (n == 1 ? "" : "s") + " (" + what + "), found " +
                       std::to_string(line.tokens.size()));
      }

      /// A count: a non-negative integer that deal.II can hold (at most 2^31 - 1).
      u64
      count(const Line &line, const std::size_t i, const std::string &what)
      {
        u64 value;
        if (!parse_unsigned(line.tokens[i], value))
          fail(line, "expected a non-negative integer for " + what + ", found " + shown(line.tokens[i]));
        if (value > max_int)
          fail(line, what + " is " + std::string(line.tokens[i]) + ", larger than " + std::to_string(max_int) +
                       ", the most deal.II's reader can hold");
        return value;
      }

      /// Refuses `n` entries of at least `bytes` bytes each that cannot fit in the rest of the
      /// file: checked before anything is reserved by a count read from the file.
      void
      fits(const Line &line, const u64 n, const u64 bytes, const std::string &what)
      {
        if (n > 0 && n > remaining() / bytes)
          fail(line, plural(n, what) + " cannot fit in the " + std::to_string(remaining()) +
                       " bytes left in the file (each takes at least " + std::to_string(bytes) +
                       " bytes); the count is wrong or the file is truncated");
      }

      /// fits() for a 4.1 header of `blocks` blocks of at least `block_bytes` bytes each that hold
      /// `n` entries of at least `bytes` bytes each.
      void
      blocks_fit(const Line &line, const u64 blocks, const u64 block_bytes, const u64 n, const u64 bytes,
                 const std::string &kind, const std::string &entries)
      {
        if (blocks * block_bytes + n * bytes > remaining()) // both counts are below 2^31: no overflow
          fail(line, plural(blocks, kind + " blocks") + " and " + plural(n, entries) + " cannot fit in the " +
                       std::to_string(remaining()) + " bytes left in the file (each block takes at least " +
                       std::to_string(block_bytes) + " bytes, each of the " + entries + " " + std::to_string(bytes) +
                       "); the counts are wrong or the file is truncated");
      }

      long long
      integer(const Line &line, const std::size_t i, const std::string &what, const long long min)
      {
        long long value;
        if (!parse_int(line.tokens[i], value))
          fail(line, "expected an integer for " + what + ", found " + shown(line.tokens[i]));
        if (value < min)
          fail(line, what + " is " + std::to_string(value) + "; expected at least " + std::to_string(min));
        return value;
      }

      double
      real(const Line &line, const std::size_t i, const std::string &what)
      {
        double value;
        if (!parse_real(line.tokens[i], value))
          fail(line, "expected a finite number for " + what + ", found " + shown(line.tokens[i]));
        return value;
      }

      void
      read_mesh_format()
      {
        Line line;
        if (!next_line(line))
          fail_at_end("$MeshFormat", "the file is empty; expected a gmsh mesh starting with $MeshFormat");
        if (line.tokens[0] == "$NOD" || line.tokens[0] == "$NOE")
          fail(line, "MSH version 1 files are not supported; save the mesh as MSH 4.1 or 2.2 (gmsh -format msh41)");
        if (line.tokens[0] != "$MeshFormat")
          fail(line, "the file does not start with $MeshFormat, found " + shown(line.tokens[0]) +
                       "; expected an ASCII gmsh mesh (MSH 4.1 or 2.2)");
        if (line.tokens.size() != 1)
          fail(line, "$MeshFormat must be alone on its line, found " + shown(line.tokens[1]) + " after it");
        if (!next_line(line))
          fail(line_no_, "the file ends after $MeshFormat; expected the line 'version file-type data-size'");
        if (line.tokens[0][0] == '$')
          fail(line, "found " + shown(line.tokens[0]) + "; expected the line 'version file-type data-size'");
        if (line.tokens.size() >= 2 && line.tokens[1] == "1")
          fail(line, "binary gmsh files are not supported; save the mesh as ASCII "
                     "(gmsh -format msh41 or msh22 with Mesh.Binary = 0)");
        expect_tokens(line, 3, "version, file-type 0 (ASCII), data-size 8");
        const double version = real(line, 0, "the version");
        version_             = std::string(line.tokens[0]);
        const auto is        = [version](const double v) { return std::abs(version - v) < 1e-9; };
        if (is(4.1))
          version4_ = true;
        else if (!(is(2.0) || is(2.1) || is(2.2)))
          fail(line, "MSH version " + version_ + " is not supported; expected 4.1 or 2.2 (gmsh -format msh41 or msh22)");
        if (line.tokens[1] != "0")
          fail(line, "file-type " + shown(line.tokens[1]) + "; expected 0 (ASCII)");
        if (line.tokens[2] != "8")
          fail(line, "data-size " + shown(line.tokens[2]) + "; expected 8 (the size of a double)");
        end_section(0, "", line.number);
      }

      void
      read_physical_names()
      {
        Line line;
        record(line, 0, 1, "count line", section_line_);
        const std::size_t count_line = line.number;
        expect_tokens(line, 1, "the number of physical names");
        const u64 n = count(line, 0, "the number of physical names");
        fits(line, n, 7, "physical names"); // 'd t ""' and a newline
        std::set<std::pair<long long, long long>> seen;
        for (u64 k = 0; k < n; ++k)
          {
            record(line, k, n, "physical names", count_line);
            if (line.tokens.size() < 3)
              fail(line, "expected 'dimension tag \"name\"', found " + std::to_string(line.tokens.size()) + " value" +
                           (line.tokens.size() == 1 ? "" : "s"));
            const long long d = integer(line, 0, "the dimension of a physical name", 0);
            if (d > 3)
              fail(line, "the dimension of a physical name is " + std::to_string(d) + "; expected 0, 1, 2 or 3");
            const long long tag = integer(line, 1, "the tag of a physical name", 0);
            // The name: the rest of the line after the tag, in double quotes.
            std::string_view name = line.text.substr(
              static_cast<std::size_t>(line.tokens[1].data() + line.tokens[1].size() - line.text.data()));
            while (!name.empty() && is_space(name.front()))
              name.remove_prefix(1);
            while (!name.empty() && is_space(name.back()))
              name.remove_suffix(1);
            if (name.size() < 2 || name.front() != '"' || name.back() != '"')
              fail(line, "the name of physical group (" + std::to_string(d) + ", " + std::to_string(tag) +
                           ") must be in double quotes, found " + shown(name));
            const std::string_view inner = name.substr(1, name.size() - 2);
            for (const char c : inner)
              if (c == '"' || static_cast<unsigned char>(c) < 0x20 || c == 0x7f)
                fail(line, "the name of physical group (" + std::to_string(d) + ", " + std::to_string(tag) +
                             ") holds " + (c == '"' ? std::string("a double quote") : "a control character") +
                             ", found " + shown(name));
            // deal.II skips this section token by token until $EndPhysicalNames.
            for (std::size_t t = 2; t < line.tokens.size(); ++t)
              if (line.tokens[t].find("$EndPhysicalNames") != std::string_view::npos)
                fail(line, "a physical name must not contain $EndPhysicalNames");
            if (!seen.emplace(d, tag).second)
              fail(line, "physical group (" + std::to_string(d) + ", " + std::to_string(tag) +
                           ") is named twice; expected one name per dimension and tag");
          }
        end_section(n, "physical names", count_line);
      }

      void
      read_entities()
      {
        Line line;
        record(line, 0, 1, "count line", section_line_);
        const std::size_t count_line = line.number;
        expect_tokens(line, 4, "the numbers of points, curves, surfaces and volumes");
        const char *kinds[]  = {"points", "curves", "surfaces", "volumes"};
        u64         n[4]     = {0, 0, 0, 0};
        u64         total    = 0;
        u64         min_size = 0;
        for (unsigned int d = 0; d < 4; ++d)
          {
            n[d] = count(line, d, std::string("the number of ") + kinds[d]);
            total += n[d];
            min_size += n[d] * (d == 0 ? 10 : 18); // 5 or 9 values at least, each with a separator
          }
        if (min_size > remaining())
          fail(line, plural(total, "entities") + " cannot fit in the " + std::to_string(remaining()) +
                       " bytes left in the file; the counts are wrong or the file is truncated");
        u64 done = 0;
        for (unsigned int d = 0; d < 4; ++d)
          for (u64 k = 0; k < n[d]; ++k, ++done)
            {
              record(line, done, total, "entities", count_line);
              const std::string what = std::string(kinds[d]).substr(0, std::string(kinds[d]).size() - 1);
              const std::size_t box  = d == 0 ? 3 : 6; // a point has x y z, the others a bounding box
              if (line.tokens.size() < box + 2)
                fail(line, "a " + what + " entity needs at least " + std::to_string(box + 2) + " values (tag, " +
                             (d == 0 ? "x, y, z" : "bounding box") + ", number of physical tags), found " +
                             std::to_string(line.tokens.size()));
              const long long tag = integer(line, 0, "the tag of a " + what, 1);
              for (std::size_t i = 1; i <= box; ++i)
                real(line, i, "a coordinate of " + what + " " + std::to_string(tag));
              const u64 n_physical = count(line, box + 1, "the number of physical tags of " + what + " " +
                                                            std::to_string(tag));
              if (n_physical > 1)
                fail(line, what + " " + std::to_string(tag) + " has " + std::to_string(n_physical) +
                             " physical tags; deal.II supports at most one per entity");
              std::size_t expected = box + 2 + n_physical;
              for (std::size_t i = box + 2; i < expected && i < line.tokens.size(); ++i)
                integer(line, i, "the physical tag of " + what + " " + std::to_string(tag), 0);
              if (d > 0)
                {
                  if (line.tokens.size() <= expected)
                    fail(line, what + " " + std::to_string(tag) + ": expected the number of bounding entities after " +
                                 std::to_string(expected) + " values, found " + std::to_string(line.tokens.size()) +
                                 " values");
                  const u64 n_bounding =
                    count(line, expected, "the number of bounding entities of " + what + " " + std::to_string(tag));
                  const std::size_t first = expected + 1;
                  expected                = first + n_bounding;
                  for (std::size_t i = first; i < expected && i < line.tokens.size(); ++i)
                    if (integer(line, i, "a bounding entity of " + what + " " + std::to_string(tag),
                                -static_cast<long long>(max_int)) == 0)
                      fail(line, "a bounding entity of " + what + " " + std::to_string(tag) + " is 0; expected a tag");
                }
              if (line.tokens.size() != expected)
                fail(line, what + " " + std::to_string(tag) + ": expected " + std::to_string(expected) +
                             " values as its counts say, found " + std::to_string(line.tokens.size()));
              if (!entities_.emplace(d, tag).second)
                fail(line, what + " " + std::to_string(tag) + " is listed twice; expected each entity once");
            }
        end_section(total, "entities", count_line);
      }

      /// The entity (dimension, tag) a node or element block at `line` refers to.
      void
      block_entity(const Line &line, const long long d, const long long tag)
      {
        if (d > 3)
          fail(line, "the entity dimension of a block is " + std::to_string(d) + "; expected 0, 1, 2 or 3");
        if (entities_.count({d, tag}) == 0)
          fail(line, "the block refers to entity (dimension " + std::to_string(d) + ", tag " + std::to_string(tag) +
                       "), which is not in $Entities");
      }

      void
      add_node_tag(const Line &line, const std::size_t i, const long long min_tag, const long long max_tag)
      {
        const long long tag = integer(line, i, "a node tag", 1);
        if (tag < min_tag || tag > max_tag)
          fail(line, "node tag " + std::to_string(tag) + " is outside the range " + std::to_string(min_tag) + ".." +
                       std::to_string(max_tag) + " given in the header of $Nodes");
        node_tags_.emplace_back(tag, line.number);
      }

      /// The count line of $Nodes or $Elements: 4.1 'blocks entries smallest-tag largest-tag',
      /// 2.2 'entries'; every count bounded by the bytes left (entries of at least the given
      /// sizes) before anything is reserved.
      struct Header
      {
        u64       blocks = 1, entries = 0;
        long long min_tag = 1, max_tag = static_cast<long long>(max_int);
      };

      Header
      read_header(Line &line, const std::string &what, const std::string &plural, const u64 bytes_v4,
                  const u64 bytes_v2)
      {
        record(line, 0, 1, "count line", section_line_);
        Header h;
        if (version4_)
          {
            expect_tokens(line, 4, "number of blocks, number of " + plural + ", smallest and largest " + what + " tag");
            h.blocks  = count(line, 0, "the number of " + what + " blocks");
            h.entries = count(line, 1, "the number of " + plural);
            h.min_tag = static_cast<long long>(count(line, 2, "the smallest " + what + " tag"));
            h.max_tag = static_cast<long long>(count(line, 3, "the largest " + what + " tag"));
            if (h.entries > 0 && (h.min_tag < 1 || h.min_tag > h.max_tag))
              fail(line, "the " + what + " tag range " + std::to_string(h.min_tag) + ".." + std::to_string(h.max_tag) +
                           " is empty or starts below 1; expected 1 <= smallest <= largest");
            blocks_fit(line, h.blocks, 8, h.entries, bytes_v4, what, plural);
          }
        else
          {
            expect_tokens(line, 1, "the number of " + plural);
            h.entries = count(line, 0, "the number of " + plural);
            fits(line, h.entries, bytes_v2, plural);
          }
        return h;
      }

      void
      read_nodes()
      {
        Line line;
        // 4.1: a block is 4 values; a node its tag on one line, x y z on the next (8 bytes at
        // least); 2.2: 'tag x y z' and a newline.
        const Header      header     = read_header(line, "node", "nodes", 8, 8);
        const std::size_t count_line = line.number;
        const u64         n_blocks = header.blocks, n_nodes = header.entries;
        const long long   min_tag = header.min_tag, max_tag = header.max_tag;
        node_tags_.clear();
        node_tags_.reserve(n_nodes);
        u64 done = 0;
        for (u64 b = 0; b < n_blocks; ++b)
          {
            u64 in_block = n_nodes;
            if (version4_)
              {
                record(line, b, n_blocks, "node blocks", count_line);
                expect_tokens(line, 4, "entity dimension, entity tag, parametric, number of nodes in the block");
                const long long d   = integer(line, 0, "the entity dimension of a node block", 0);
                const long long tag = integer(line, 1, "the entity tag of a node block", 1);
                block_entity(line, d, tag);
                if (line.tokens[2] != "0")
                  fail(line, "parametric nodes (" + shown(line.tokens[2]) +
                               ") are not supported; expected 0 (save with Mesh.SaveParametric = 0)");
                in_block = count(line, 3, "the number of nodes in the block");
                if (in_block > n_nodes - done)
                  fail(line, "the blocks hold more nodes than the " + std::to_string(n_nodes) +
                               " announced at line " + std::to_string(count_line));
                for (u64 k = 0; k < in_block; ++k)
                  {
                    record(line, done + k, n_nodes, "nodes", count_line);
                    expect_tokens(line, 1, "a node tag");
                    add_node_tag(line, 0, min_tag, max_tag);
                  }
              }
            for (u64 k = 0; k < in_block; ++k)
              {
                record(line, done + k, n_nodes, "nodes", count_line);
                if (version4_)
                  expect_tokens(line, 3, "the coordinates x, y, z");
                else
                  {
                    expect_tokens(line, 4, "node tag, x, y, z");
                    add_node_tag(line, 0, min_tag, max_tag);
                  }
                const std::size_t first = version4_ ? 0 : 1;
                for (std::size_t i = first; i < first + 3; ++i)
                  real(line, i, "a node coordinate");
              }
            done += in_block;
          }
        if (done != n_nodes)
          fail(line_no_, "the blocks hold " + std::to_string(done) + " nodes, but the header at line " +
                           std::to_string(count_line) + " says " + std::to_string(n_nodes));
        end_section(n_nodes, "nodes", count_line);

        std::sort(node_tags_.begin(), node_tags_.end());
        for (std::size_t i = 1; i < node_tags_.size(); ++i)
          if (node_tags_[i].first == node_tags_[i - 1].first)
            fail(std::max(node_tags_[i].second, node_tags_[i - 1].second),
                 "node tag " + std::to_string(node_tags_[i].first) + " appears twice (also at line " +
                   std::to_string(std::min(node_tags_[i].second, node_tags_[i - 1].second)) +
                   "); expected unique node tags");
        if (version4_ && !node_tags_.empty() &&
            (node_tags_.front().first != min_tag || node_tags_.back().first != max_tag))
          fail(count_line, "the header gives the node tags " + std::to_string(min_tag) + ".." +
                             std::to_string(max_tag) + ", but they are " + std::to_string(node_tags_.front().first) +
                             ".." + std::to_string(node_tags_.back().first));
      }

      /// The element type `type` at `line`: known and usable in a run of dimension dim_.
      const ElementType &
      usable_type(const Line &line, const long long type)
      {
        const ElementType *e = find_element_type(type);
        if (e == nullptr)
          fail(line, "unknown element type " + std::to_string(type) +
                       "; expected 15 (point), 1 (line), 3 (quadrilateral) or 5 (hexahedron)");
        const std::string name = std::to_string(type) + " (" + e->name + ")";
        if (type == 2 || type == 4)
          fail(line, "element type " + name + ": Shard needs a mesh of quadrilaterals (2D) or hexahedra (3D); "
                       "recombine the mesh in gmsh");
        if (type != 15 && type != 1 && type != 3 && type != 5)
          fail(line, "element type " + name + " is not supported; expected first-order elements: 15 (point), "
                       "1 (line), 3 (quadrilateral) or 5 (hexahedron)");
        if (type == 5 && dim_ == 2)
          fail(line, "a hexahedron (element type 5) in a mesh for a 2D run; expected quadrilaterals, "
                     "or set Problem/dimension = 3");
        return *e;
      }

      void
      node_reference(const Line &line, const std::size_t i, const long long element)
      {
        const long long tag = integer(line, i, "a node tag of element " + std::to_string(element), 1);
        const auto      it  = std::lower_bound(node_tags_.begin(), node_tags_.end(), std::make_pair(tag, std::size_t(0)));
        if (it == node_tags_.end() || it->first != tag)
          fail(line, "element " + std::to_string(element) + " refers to node " + std::to_string(tag) +
                       ", which is not in $Nodes");
      }

      void
      read_elements()
      {
        Line line;
        // 4.1: a block is 4 values; an element 'tag node' at least; 2.2: 'tag type 0 node'.
        const Header      header     = read_header(line, "element", "elements", 4, 8);
        const std::size_t count_line = line.number;
        const u64         n_blocks = header.blocks, n_elements = header.entries;
        const long long   min_tag = header.min_tag, max_tag = header.max_tag;
        std::map<int, u64> per_type;
        long long          lowest = std::numeric_limits<long long>::max(), highest = 0;
        u64                done   = 0;
        for (u64 b = 0; b < n_blocks; ++b)
          {
            u64                in_block = n_elements;
            const ElementType *block_type = nullptr;
            if (version4_)
              {
                record(line, b, n_blocks, "element blocks", count_line);
                expect_tokens(line, 4, "entity dimension, entity tag, element type, number of elements in the block");
                const long long d   = integer(line, 0, "the entity dimension of an element block", 0);
                const long long tag = integer(line, 1, "the entity tag of an element block", 1);
                block_entity(line, d, tag);
                block_type = &usable_type(line, integer(line, 2, "the element type of the block", 0));
                if (block_type->dim != d)
                  fail(line, "a block of " + std::string(block_type->name) + "s (dimension " +
                               std::to_string(block_type->dim) + ") on an entity of dimension " + std::to_string(d) +
                               "; expected the same dimension");
                in_block = count(line, 3, "the number of elements in the block");
                if (in_block > n_elements - done)
                  fail(line, "the blocks hold more elements than the " + std::to_string(n_elements) +
                               " announced at line " + std::to_string(count_line));
              }
            for (u64 k = 0; k < in_block; ++k)
              {
                record(line, done + k, n_elements, "elements", count_line);
                const long long element = integer(line, 0, "an element tag", 1);
                if (element < min_tag || element > max_tag)
                  fail(line, "element tag " + std::to_string(element) + " is outside the range " +
                               std::to_string(min_tag) + ".." + std::to_string(max_tag) +
                               " given in the header of $Elements");
                lowest  = std::min(lowest, element);
                highest = std::max(highest, element);
                std::size_t first_node = 1;
                if (!version4_)
                  {
                    if (line.tokens.size() < 3)
                      fail(line, "expected 'element-tag type number-of-tags tags... nodes...', found " +
                                   std::to_string(line.tokens.size()) + " value" +
                                   (line.tokens.size() == 1 ? "" : "s"));
                    block_type = &usable_type(line, integer(line, 1, "the element type", 0));
                    const u64 n_tags =
                      count(line, 2, "the number of tags of element " + std::to_string(element));
                    if (n_tags > line.tokens.size() - 3)
                      fail(line, "element " + std::to_string(element) + " announces " + std::to_string(n_tags) +
                                   " tags but its line holds only " + std::to_string(line.tokens.size() - 3) +
                                   " more values");
                    // The first tag is the material (cell) or boundary (face) id: not negative.
                    for (std::size_t i = 3; i < 3 + n_tags; ++i)
                      integer(line, i,
                              i == 3 ? "the physical tag of element " + std::to_string(element) :
                                       "a tag of element " + std::to_string(element),
                              i == 3 ? 0 : -static_cast<long long>(max_int));
                    first_node = 3 + n_tags;
                  }
                if (line.tokens.size() != first_node + block_type->nodes)
                  fail(line, "element " + std::to_string(element) + " of type " + std::to_string(block_type->type) +
                               " (" + block_type->name + ") needs " + std::to_string(block_type->nodes) +
                               " node tags, found " + std::to_string(line.tokens.size() - std::min(first_node, line.tokens.size())));
                for (std::size_t i = first_node; i < line.tokens.size(); ++i)
                  node_reference(line, i, element);
                ++per_type[block_type->type];
              }
            done += in_block;
          }
        if (done != n_elements)
          fail(line_no_, "the blocks hold " + std::to_string(done) + " elements, but the header at line " +
                           std::to_string(count_line) + " says " + std::to_string(n_elements));
        end_section(n_elements, "elements", count_line);
        if (version4_ && n_elements > 0 && (lowest != min_tag || highest != max_tag))
          fail(count_line, "the header gives the element tags " + std::to_string(min_tag) + ".." +
                             std::to_string(max_tag) + ", but they are " + std::to_string(lowest) + ".." +
                             std::to_string(highest));
        const int cell_type = dim_ == 2 ? 3 : 5;
        if (per_type[cell_type] == 0)
          {
            std::string found;
            for (const auto &[type, n] : per_type)
              if (n > 0)
                found += (found.empty() ? "" : ", ") + std::to_string(n) + " " + find_element_type(type)->name +
                         (n == 1 ? "" : "s");
            fail(count_line, "the mesh has no " + std::string(dim_ == 2 ? "quadrilateral (element type 3)" :
                                                                        "hexahedron (element type 5)") +
                               ", so no cell for a " + std::to_string(dim_) + "D run; it has " +
                               (found.empty() ? std::string("no elements") : found) +
                               (dim_ == 3 && per_type[3] > 0 ? " (a 2D mesh? set Problem/dimension = 2)" : ""));
          }
      }

      /// Skips a section deal.II does not read, up to its closing marker.
      void
      skip_section(const std::string &name)
      {
        const std::string end = "$End" + name.substr(1);
        Line              line;
        while (next_line(line))
          {
            if (line.tokens[0] == end)
              {
                if (line.tokens.size() != 1)
                  fail(line, end + " must be alone on its line, found " + shown(line.tokens[1]) + " after it");
                return;
              }
            if (line.tokens[0][0] == '$' && line.tokens.size() == 1)
              fail(line, "found " + shown(line.tokens[0]) + " before " + end + ": every section must be closed "
                           "before the next one");
          }
        fail(line_no_, "the file ends before " + end + " (the section opened at line " + std::to_string(section_line_) +
                         "; the file is truncated)");
      }
    };
  } // namespace

  void
  check_gmsh_text(const std::string &path, const std::string &contents, const unsigned int dim)
  {
    if (dim != 2 && dim != 3)
      throw InputError(path, "Mesh/file", "a gmsh mesh is checked for a 2D or 3D run, not " + std::to_string(dim) + "D");
    Checker(path, contents, dim).run();
  }

  void
  check_gmsh_file(const std::string &path, const unsigned int dim)
  {
    // Only a regular file: a folder reads as empty, a device or a pipe may never end.
    std::error_code                  ec;
    const std::filesystem::file_status status = std::filesystem::status(path, ec);
    if (std::filesystem::is_directory(status))
      throw InputError(path, "Mesh/file", "the mesh file is a folder; expected a gmsh .msh file");
    if (std::filesystem::exists(status) && !std::filesystem::is_regular_file(status))
      throw InputError(path, "Mesh/file", "the mesh file is not a regular file; expected a gmsh .msh file");
    std::ifstream in(path, std::ios::binary);
    if (!in)
      throw InputError(path, "Mesh/file", "cannot open the mesh file");
    std::string contents((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (in.bad())
      throw InputError(path, "Mesh/file", "cannot read the mesh file");
    check_gmsh_text(path, contents, dim);
  }
} // namespace shard::io
