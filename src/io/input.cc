#include <shard/base/errors.h>
#include <shard/base/format.h>
#include <shard/io/input.h>

#include <deal.II/base/exceptions.h>
#include <deal.II/base/parameter_handler.h>
#include <deal.II/base/patterns.h>

#include <boost/property_tree/json_parser.hpp>
#include <boost/property_tree/ptree.hpp>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <sstream>

namespace shard::io
{
  using dealii::ParameterHandler;
  namespace Patterns = dealii::Patterns;

  namespace
  {
    constexpr double max_double = std::numeric_limits<double>::max();

    // What the parser accepts at most (issue 12). An input deck is a few kB: these bounds only
    // stop hostile or broken files before they reach code that is quadratic in a line's length
    // (deal.II's list splitting), recursive in the nesting (boost's JSON reader) or unbounded
    // (include chains).
    constexpr std::size_t  max_input_bytes      = std::size_t(16) << 20; // a file, or all files included
    constexpr std::size_t  max_line_chars       = std::size_t(1) << 16;  // a line, continuations joined
    constexpr unsigned int max_include_depth    = 8;                     // files including files
    constexpr unsigned int max_subsection_depth = 8;                     // the deepest declared is 3
    constexpr unsigned int max_json_depth       = 64;                    // nested objects / arrays
    constexpr std::size_t  max_repeated         = 1000; // of one kind; deal.II's echo is quadratic in them

    bool
    starts_with(const std::string &s, const char *prefix)
    {
      return s.rfind(prefix, 0) == 0;
    }

    /// @p s without leading and trailing white space (what deal.II's Utilities::trim removes).
    std::string
    trim(const std::string &s)
    {
      const auto begin = std::find_if_not(s.begin(), s.end(), [](unsigned char c) { return std::isspace(c); });
      const auto end   = std::find_if_not(s.rbegin(), s.rend(), [](unsigned char c) { return std::isspace(c); }).base();
      return begin < end ? std::string(begin, end) : std::string();
    }

    /// @p s for a message: at most 40 characters, control characters as '?'.
    std::string
    excerpt(const std::string &s)
    {
      std::string out = s.size() <= 40 ? s : s.substr(0, 40) + "...";
      for (char &c : out)
        if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f)
          c = '?';
      return out;
    }

    std::string
    byte_text(const char c)
    {
      char buffer[8];
      std::snprintf(buffer, sizeof buffer, "0x%02x", static_cast<unsigned int>(static_cast<unsigned char>(c)));
      return buffer;
    }

    // --- Numbers: every number the parser converts itself goes through these two ----------------

    /// Is @p t a decimal number ([+-]digits[.digits][e[+-]digits]; no hex, nan or inf)?
    /// @p nonzero tells whether a mantissa digit is not 0, @p negative_exponent whether the
    /// exponent is negative.
    bool
    is_decimal(const std::string &t, bool &nonzero, bool &negative_exponent)
    {
      std::size_t i = 0, digits = 0;
      nonzero = negative_exponent = false;
      const auto digit            = [&](const std::size_t k) { return k < t.size() && t[k] >= '0' && t[k] <= '9'; };
      if (i < t.size() && (t[i] == '+' || t[i] == '-'))
        ++i;
      for (; digit(i); ++i, ++digits)
        nonzero = nonzero || t[i] != '0';
      if (i < t.size() && t[i] == '.')
        for (++i; digit(i); ++i, ++digits)
          nonzero = nonzero || t[i] != '0';
      if (digits == 0)
        return false;
      if (i < t.size() && (t[i] == 'e' || t[i] == 'E'))
        {
          ++i;
          if (i < t.size() && (t[i] == '+' || t[i] == '-'))
            negative_exponent = t[i++] == '-';
          if (!digit(i))
            return false;
          while (digit(i))
            ++i;
        }
      return i == t.size();
    }

    /// @p text as a finite, normal (or zero) double; otherwise an InputError naming @p key.
    /// Subnormal values (below 2.2e-308 in magnitude) are refused, not flushed: no parameter of a
    /// run is meaningful there, and std::stod would throw on them.
    double
    to_double(const std::string &text, const std::string &file, const std::string &key)
    {
      const std::string t = trim(text);
      bool              nonzero = false, negative_exponent = false;
      if (!is_decimal(t, nonzero, negative_exponent))
        {
          std::string lower = t;
          std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return std::tolower(c); });
          if (lower.find("nan") != std::string::npos || lower.find("inf") != std::string::npos)
            throw InputError(file, key, "expected a finite number, got '" + excerpt(t) + "'");
          throw InputError(file, key, "expected a number, got '" + excerpt(t) + "'");
        }
      const char *first = t.data() + (t[0] == '+' ? 1 : 0); // from_chars takes no '+'
      double      value = 0;
      const auto  result = std::from_chars(first, t.data() + t.size(), value);
      const bool  too_small =
        (result.ec == std::errc::result_out_of_range && negative_exponent) ||
        (result.ec == std::errc() && nonzero && std::abs(value) < std::numeric_limits<double>::min());
      if (too_small)
        throw InputError(file, key, "'" + excerpt(t) + "' is below the smallest normal double (" +
                                      number_text(std::numeric_limits<double>::min()) +
                                      "); give 0 or a value of larger magnitude");
      if (result.ec != std::errc() || !std::isfinite(value))
        throw InputError(file, key, "'" + excerpt(t) + "' is beyond the largest double (" + number_text(max_double) + ")");
      if (result.ptr != t.data() + t.size())
        throw InputError(file, key, "expected a number, got '" + excerpt(t) + "'");
      return value;
    }

    /// @p text as an integer in [@p lo, @p hi]; otherwise an InputError naming @p key.
    long long
    to_integer(const std::string &text, const std::string &file, const std::string &key, const long long lo,
               const long long hi)
    {
      const std::string t     = trim(text);
      const std::string range = "[" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
      const char       *first = t.data() + (!t.empty() && t[0] == '+' ? 1 : 0);
      long long         value = 0;
      const auto        result = std::from_chars(first, t.data() + t.size(), value);
      if (result.ptr != t.data() + t.size() || t.empty() || (result.ec != std::errc() && result.ec != std::errc::result_out_of_range))
        throw InputError(file, key, "expected an integer in " + range + ", got '" + excerpt(t) + "'");
      if (result.ec == std::errc::result_out_of_range || value < lo || value > hi)
        throw InputError(file, key, "expected an integer in " + range + ", got " + excerpt(t));
      return value;
    }

    /// The keys of one subsection, entered in @p prm, read with the checks above; @p section
    /// ("Material 1", "Peridynamics/Contact") names the keys in messages.
    struct Keys
    {
      ParameterHandler  &prm;
      const std::string &file;
      std::string        section;

      std::string
      key(const std::string &name) const
      {
        return section.empty() ? name : section + "/" + name;
      }
      std::string
      text(const std::string &name) const
      {
        return prm.get(name);
      }
      bool
      flag(const std::string &name) const
      {
        return prm.get_bool(name); // the Bool pattern has checked the value
      }
      double
      real(const std::string &name) const
      {
        return to_double(prm.get(name), file, key(name));
      }
      long long
      integer(const std::string &name, const long long lo, const long long hi) const
      {
        return to_integer(prm.get(name), file, key(name), lo, hi);
      }
      std::vector<double>
      reals(const std::string &name) const
      {
        std::vector<double> values;
        for (const auto &piece : dealii::Utilities::split_string_list(prm.get(name), ','))
          values.push_back(to_double(piece, file, key(name)));
        return values;
      }
      std::vector<unsigned int>
      ids(const std::string &name, const long long hi) const
      {
        std::vector<unsigned int> values;
        for (const auto &piece : dealii::Utilities::split_string_list(prm.get(name), ','))
          values.push_back(static_cast<unsigned int>(to_integer(piece, file, key(name), 0, hi)));
        return values;
      }
    };

    // --- The .prm text: a first pass before deal.II sees it ----------------------------------

    /// Names of the repeated subsections found in an input file.
    struct SectionNames
    {
      std::vector<std::string> materials;
      std::vector<std::string> boundaries;
      std::vector<std::string> probes;
      std::vector<std::string> bodies;
      std::vector<std::string> rigid_bodies;
      std::vector<std::string> particle_sets;
      std::vector<std::string> pre_cracks;
    };

    /// Where a line of the text handed to deal.II comes from.
    struct Origin
    {
      std::string  file;
      unsigned int line = 0;
    };

    /// The statements for deal.II: include statements replaced by the files they name, tabs as
    /// spaces, one line per line of the files (origins[i] is where line i + 1 comes from).
    struct PrmText
    {
      std::string         text;
      std::vector<Origin> origins;
      SectionNames        names;
    };

    /// Reads .prm text statement by statement as deal.II's ParameterHandler::parse_input does
    /// (trimmed lines, '\' continuations, '#' comments, tabs as spaces; subsection/end/set/include
    /// in lower or upper case) and refuses what deal.II would crash on, hang on or silently
    /// accept: include cycles and deep include chains, a key set twice, a subsection opened twice,
    /// unbalanced subsections, control characters, very long lines, '{' in values (deal.II's
    /// multiple-run syntax, which skips the value's check). Includes are resolved against the
    /// folder of the including file.
    class PrmScanner
    {
    public:
      PrmScanner(const std::string &top_file, const bool from_json)
        : top(top_file)
        , json(from_json)
      {}

      PrmText
      run(const std::string &text, const std::string &folder)
      {
        std::error_code ec;
        const auto      canonical = std::filesystem::weakly_canonical(top, ec);
        chain.push_back({ec ? top : canonical.string(), top, 0});
        scan(text, top, folder, 0);
        if (statements == 0)
          throw InputError(top, "", "the input holds no statement (it is empty or only comments); "
                                    "see docs/input.md for the keys");
        return std::move(out);
      }

    private:
      struct Open
      {
        std::string name;
        Origin      at;
      };
      struct Link
      {
        std::string  identity; ///< canonical path
        std::string  shown;    ///< as resolved from the include statement
        unsigned int line;     ///< of the include statement in the file before it in the chain
      };

      const std::string             top;
      const bool                    json;
      PrmText                       out;
      std::vector<Open>             path;
      std::map<std::string, Origin> sections, keys;
      std::vector<Link>             chain;
      std::size_t                   statements = 0, bytes = 0;

      std::string
      where(const Origin &at) const
      {
        if (json)
          return "line " + std::to_string(at.line) + " of the .prm form of the JSON input";
        return "line " + std::to_string(at.line) + (at.file == top ? "" : " of " + at.file);
      }

      std::string
      joined(const std::string &last) const
      {
        std::string s;
        for (const auto &p : path)
          s += p.name + "/";
        return s + last;
      }

      [[noreturn]] void
      fail(const Origin &at, const std::string &what) const
      {
        throw InputError(top, "", where(at) + ": " + what);
      }

      void
      scan(const std::string &text, const std::string &file, const std::string &folder, const unsigned int depth)
      {
        bytes += text.size();
        if (bytes > max_input_bytes)
          throw InputError(top, "", "more than " + std::to_string(max_input_bytes >> 20) +
                                      " MiB of input (with the files included): not an input deck");
        const std::size_t        base      = path.size();
        std::size_t              start     = text.compare(0, 3, "\xEF\xBB\xBF") == 0 ? 3 : 0; // UTF-8 mark
        unsigned int             line      = 0;
        bool                     continued = false;
        std::string              logical;
        Origin                   logical_at;
        std::vector<std::string> physical;
        while (start < text.size())
          {
            std::size_t end = text.find('\n', start);
            if (end == std::string::npos)
              end = text.size();
            std::string raw = text.substr(start, end - start);
            start           = end + 1;
            const Origin at{file, ++line};
            if (raw.size() > max_line_chars)
              fail(at, "a line of " + std::to_string(raw.size()) + " characters; at most " +
                         std::to_string(max_line_chars));
            for (std::size_t i = 0; i < raw.size(); ++i)
              {
                const auto c = static_cast<unsigned char>(raw[i]);
                if (c == '\t')
                  raw[i] = ' ';
                else if ((c < 0x20 && !(c == '\r' && i + 1 == raw.size())) || c == 0x7f)
                  fail(at, "control character " + byte_text(raw[i]) + " at column " + std::to_string(i + 1) +
                             ": an input deck is plain text");
              }
            if (!continued)
              logical_at = at;
            physical.push_back(raw);
            std::string trimmed = trim(raw);
            continued           = !trimmed.empty() && trimmed.back() == '\\';
            if (continued)
              trimmed.pop_back();
            logical += trimmed;
            if (logical.size() > max_line_chars)
              fail(logical_at, "a line continued to more than " + std::to_string(max_line_chars) + " characters");
            if (!continued)
              {
                statement(logical, logical_at, physical, folder, depth, base);
                logical.clear();
                physical.clear();
              }
          }
        if (continued)
          statement(logical, logical_at, physical, folder, depth, base);
        if (path.size() > base)
          fail(path.back().at, "subsection '" + excerpt(path.back().name) + "' has no 'end'" +
                                 (depth > 0 ? " in this file" : ""));
      }

      void
      emit(const std::vector<std::string> &physical, const Origin &at)
      {
        for (std::size_t i = 0; i < physical.size(); ++i)
          {
            out.text += physical[i];
            out.text += '\n';
            out.origins.push_back({at.file, at.line + static_cast<unsigned int>(i)});
          }
      }

      void
      statement(std::string s, const Origin &at, const std::vector<std::string> &physical, const std::string &folder,
                const unsigned int depth, const std::size_t base)
      {
        if (const auto hash = s.find('#'); hash != std::string::npos)
          s.erase(hash);
        s = trim(s);
        if (s.empty())
          return emit(physical, at);
        ++statements;
        if (starts_with(s, "subsection ") || starts_with(s, "SUBSECTION "))
          {
            const std::string name = trim(s.substr(11));
            if (path.size() >= max_subsection_depth)
              fail(at, "subsections nested deeper than " + std::to_string(max_subsection_depth) + " levels");
            const std::string section = joined(name);
            if (const auto first = sections.find(section); first != sections.end())
              throw InputError(top, section,
                               "subsection opened twice, at " + where(first->second) + " and at " + where(at) +
                                 "; give each subsection once, with all its keys");
            sections.emplace(section, at);
            path.push_back({name, at});
            if (path.size() == 1)
              for (const char *kind :
                   {"Material ", "Boundary ", "Probe ", "Body ", "Rigid body ", "Particle set ", "Pre-crack "})
                if (starts_with(name, kind))
                  {
                    const std::string k(kind);
                    auto &list = k == "Material "   ? out.names.materials :
                                 k == "Boundary "   ? out.names.boundaries :
                                 k == "Probe "      ? out.names.probes :
                                 k == "Body "       ? out.names.bodies :
                                 k == "Rigid body " ? out.names.rigid_bodies :
                                 k == "Pre-crack "  ? out.names.pre_cracks :
                                                      out.names.particle_sets;
                    if (list.size() >= max_repeated)
                      fail(at, "more than " + std::to_string(max_repeated) + " '" + k + "<...>' subsections");
                    list.push_back(name.substr(k.size()));
                  }
          }
        else if (starts_with(s, "end") || starts_with(s, "END"))
          {
            if (!trim(s.substr(3)).empty())
              fail(at, "unexpected text after 'end': '" + excerpt(s) + "'");
            if (path.size() <= base)
              fail(at, std::string("'end' without an open subsection") + (depth > 0 ? " in this file" : ""));
            path.pop_back();
          }
        else if (starts_with(s, "set ") || starts_with(s, "SET "))
          {
            const auto equals = s.find('=');
            if (equals == std::string::npos)
              fail(at, "expected 'set <key> = <value>', got '" + excerpt(s) + "'");
            const std::string key = joined(trim(s.substr(4, equals - 4)));
            if (const auto first = keys.find(key); first != keys.end())
              throw InputError(top, key, "set twice, at " + where(first->second) + " and at " + where(at) +
                                           "; give each key once (the last value would silently win)");
            keys.emplace(key, at);
            if (s.find('{', equals) != std::string::npos)
              throw InputError(top, key, where(at) + ": '{' is not allowed in a value (deal.II would read it "
                                                     "as its multiple-run syntax and skip the value's check)");
          }
        else if (starts_with(s, "include ") || starts_with(s, "INCLUDE "))
          return include(trim(s.substr(8)), at, folder, depth);
        else
          fail(at, "'" + excerpt(s) + "' is not a 'subsection', 'end', 'set' or 'include' statement");
        emit(physical, at);
      }

      void
      include(const std::string &name, const Origin &at, const std::string &folder, const unsigned int depth)
      {
        namespace fs = std::filesystem;
        if (json)
          fail(at, "include statement in JSON input");
        if (name.empty())
          fail(at, "'include' names no file");
        fs::path target(name);
        if (target.is_relative())
          target = fs::path(folder) / target;
        const std::string shown = target.lexically_normal().string();
        std::error_code   ec;
        const auto        canonical = fs::weakly_canonical(target, ec);
        const std::string identity  = ec ? shown : canonical.string();
        const auto        described = [&](const std::string &last) {
          std::string s = chain.front().shown;
          for (std::size_t i = 1; i < chain.size(); ++i)
            s += " includes " + chain[i].shown + " (line " + std::to_string(chain[i].line) + "), which";
          return s + " includes " + last + " (line " + std::to_string(at.line) + ")";
        };
        for (const auto &link : chain)
          if (link.identity == identity)
            fail(at, "'include " + excerpt(name) + "' makes a cycle: " + described(shown));
        if (depth + 1 > max_include_depth)
          fail(at, "'include " + excerpt(name) + "': includes nested deeper than " +
                     std::to_string(max_include_depth) + " files: " + described(shown));
        if (!fs::is_regular_file(target, ec))
          fail(at, "cannot include '" + shown + "': " +
                     (fs::exists(target, ec) ? "not a regular file" : "no such file") +
                     " (a relative name is resolved against the including file's folder)");
        if (fs::file_size(target, ec) > max_input_bytes)
          fail(at, "cannot include '" + shown + "': larger than " + std::to_string(max_input_bytes >> 20) + " MiB");
        std::ifstream     in(target);
        std::stringstream text;
        text << in.rdbuf();
        if (!in || in.bad())
          fail(at, "cannot include '" + shown + "': unreadable");
        chain.push_back({identity, shown, at.line});
        scan(text.str(), shown, target.parent_path().empty() ? "." : target.parent_path().string(), depth + 1);
        chain.pop_back();
      }
    };

    /// deal.II's message "Line <n> of file <name>" (name = @p top, the name parse_input was given;
    /// some of deal.II's messages omit the closing '>') with n and name of the line's origin; for
    /// JSON input (line numbers of the converted text) the location is removed.
    std::string
    relocate(std::string message, const std::string &top, const std::vector<Origin> &origins, const bool json)
    {
      const std::string head = "Line <", middle = "> of file <" + top;
      for (std::size_t pos = message.find(head); pos != std::string::npos; pos = message.find(head, pos + 1))
        {
          std::size_t digits = pos + head.size(), n = 0;
          while (digits < message.size() && std::isdigit(static_cast<unsigned char>(message[digits])))
            n = std::min<std::size_t>(n * 10 + (message[digits++] - '0'), origins.size() + 1);
          if (message.compare(digits, middle.size(), middle) != 0)
            continue;
          std::size_t after = digits + middle.size();
          if (json)
            {
              while (after < message.size() && (message[after] == '>' || message[after] == ':' || message[after] == ' '))
                ++after;
              message.erase(pos, after - pos);
            }
          else if (n >= 1 && n <= origins.size())
            message.replace(pos, after - pos,
                            head + std::to_string(origins[n - 1].line) + "> of file <" + origins[n - 1].file);
        }
      return message;
    }

    // --- JSON input: checked, then converted to .prm text ------------------------------------

    /// A JSON string starting at text[i] == '"': its decoded value; i is left after the closing
    /// quote (text.size() if unterminated: boost reports that).
    std::string
    json_string(const std::string &text, std::size_t &i, unsigned int &line)
    {
      std::string out;
      for (++i; i < text.size() && text[i] != '"'; ++i)
        {
          if (text[i] == '\n')
            ++line;
          if (text[i] != '\\' || i + 1 >= text.size())
            {
              out += text[i];
              continue;
            }
          const char e = text[++i];
          if (e == 'u' && i + 4 < text.size())
            {
              unsigned int code = 0;
              std::from_chars(text.data() + i + 1, text.data() + i + 5, code, 16);
              i += 4;
              if (code < 0x80)
                out += static_cast<char>(code);
              else if (code < 0x800)
                out += {static_cast<char>(0xc0 | (code >> 6)), static_cast<char>(0x80 | (code & 0x3f))};
              else
                out += {static_cast<char>(0xe0 | (code >> 12)), static_cast<char>(0x80 | ((code >> 6) & 0x3f)),
                        static_cast<char>(0x80 | (code & 0x3f))};
            }
          else
            out += e == 'n' ? '\n' : e == 't' ? '\t' : e == 'r' ? '\r' : e == 'b' ? '\b' : e == 'f' ? '\f' : e;
        }
      if (i < text.size())
        ++i;
      return out;
    }

    /// Before boost parses the JSON (recursively): refuse nesting deeper than max_json_depth
    /// (boost would overflow the stack), arrays (no key takes one) and a member name given twice
    /// in one object (boost keeps both, the .prm form would take the last).
    void
    check_json_structure(const std::string &text, const std::string &file)
    {
      unsigned int depth = 0, line = 1;
      for (std::size_t i = 0; i < text.size();)
        {
          const char c = text[i];
          if (c == '"')
            json_string(text, i, line);
          else
            {
              if (c == '\n')
                ++line;
              else if (c == '{' || c == '[')
                {
                  if (++depth > max_json_depth)
                    throw InputError(file, "", "line " + std::to_string(line) + ": JSON nested deeper than " +
                                                 std::to_string(max_json_depth) + " levels");
                }
              else if ((c == '}' || c == ']') && depth > 0)
                --depth;
              ++i;
            }
        }

      struct Frame
      {
        bool                                object;
        std::string                         key;
        std::map<std::string, unsigned int> members;
      };
      std::vector<Frame> stack;
      std::string        pending; // the last string read, a member name if ':' follows
      unsigned int       pending_line = 0;
      bool               expect_name  = false;
      line                            = 1;
      const auto path                 = [&](const std::string &last) {
        std::string s;
        for (std::size_t k = 1; k < stack.size(); ++k)
          s += stack[k].key + "/";
        return s + last;
      };
      for (std::size_t i = 0; i < text.size();)
        {
          const char c = text[i];
          if (c == '"')
            {
              const unsigned int at = line;
              std::string        s  = json_string(text, i, line);
              if (!stack.empty() && stack.back().object && expect_name)
                pending = trim(s), pending_line = at;
              continue;
            }
          if (c == '\n')
            ++line;
          else if (c == '{' || c == '[')
            {
              if (c == '[')
                throw InputError(file, path(pending), "line " + std::to_string(line) +
                                                        ": JSON arrays are not supported; write a list as one "
                                                        "string, e.g. \"1, 0.1, 0.1\"");
              stack.push_back({true, pending, {}});
              expect_name = true;
            }
          else if (c == '}' || c == ']')
            {
              if (!stack.empty())
                stack.pop_back();
              expect_name = false;
            }
          else if (c == ':' && !stack.empty() && expect_name)
            {
              auto &members = stack.back().members;
              if (const auto first = members.find(pending); first != members.end())
                throw InputError(file, path(pending), "member given twice in one object, at line " +
                                                        std::to_string(first->second) + " and at line " +
                                                        std::to_string(pending_line) +
                                                        "; give each key once (the last value would silently win)");
              members.emplace(pending, pending_line);
              expect_name = false;
            }
          else if (c == ',' && !stack.empty())
            expect_name = true;
          ++i;
        }
    }

    /// A JSON member name or value must not change the statements of the .prm form: no line
    /// break, '#' (a comment: deal.II's format has no escape for it), control character, '{'
    /// in a value (multiple-run syntax), '=' in a key name, trailing '\' (a continuation).
    void
    check_json_text(const std::string &s, const std::string &file, const std::string &key, const bool value,
                    const bool entry)
    {
      const std::string what = value ? "value" : "member name";
      for (const char c : s)
        if (c == '\n' || c == '\r')
          throw InputError(file, key, "a line break in a JSON " + what + " is not allowed (it would end the statement)");
        else if (c == '#')
          throw InputError(file, key, "'#' in a JSON " + what + " is not allowed (it starts a comment in the .prm "
                                      "form, which has no escape for it)");
        else if (static_cast<unsigned char>(c) < 0x20 && c != '\t')
          throw InputError(file, key, "control character " + byte_text(c) + " in a JSON " + what);
        else if (c == '{' && value)
          throw InputError(file, key, "'{' is not allowed in a value (deal.II would read it as its multiple-run "
                                      "syntax and skip the value's check)");
        else if (c == '=' && !value && entry)
          throw InputError(file, key, "'=' in a JSON member name is not allowed (it separates key and value)");
      const std::string t = trim(s);
      if (!t.empty() && t.back() == '\\')
        throw InputError(file, key, "a JSON " + what + " may not end in '\\' (a line continuation in the .prm form)");
      if (!value && t.empty())
        throw InputError(file, key, "empty JSON member name");
      if (s.size() > (value ? max_line_chars - 2048 : 1024))
        throw InputError(file, key, "a JSON " + what + " of " + std::to_string(s.size()) + " characters is too long");
    }

    /// JSON input as .prm text: objects become subsections, other values entries. An object
    /// with a "default_value" member (the form print-parameters --format json writes) is an
    /// entry whose "value" member is used. Parsing the .prm form gives messages that name
    /// the key (deal.II's JSON reader does not).
    void
    json_to_prm(const boost::property_tree::ptree &tree, std::ostream &out, const std::string &indent,
                const std::string &file, const std::string &path, const unsigned int depth)
    {
      std::set<std::string> names;
      for (const auto &[name, node] : tree)
        {
          const std::string key   = path.empty() ? trim(name) : path + "/" + trim(name);
          const bool        entry = node.empty() || node.count("default_value") > 0;
          check_json_text(name, file, key, false, entry);
          if (!names.insert(trim(name)).second)
            throw InputError(file, key, "member given twice in one object; give each key once");
          if (entry)
            {
              const std::string value = node.empty() ? node.data() : node.get<std::string>("value", "");
              check_json_text(value, file, key, true, true);
              out << indent << "set " << name << " = " << value << "\n";
            }
          else
            {
              if (depth >= max_subsection_depth)
                throw InputError(file, key, "objects nested deeper than " + std::to_string(max_subsection_depth) +
                                              " levels");
              out << indent << "subsection " << name << "\n";
              json_to_prm(node, out, indent + "  ", file, key, depth + 1);
              out << indent << "end\n";
            }
        }
    }

    std::string
    json_as_prm(const std::string &input, const std::string &file)
    {
      const std::string text = input.compare(0, 3, "\xEF\xBB\xBF") == 0 ? input.substr(3) : input; // UTF-8 mark
      check_json_structure(text, file);
      boost::property_tree::ptree tree;
      std::istringstream          in(text);
      try
        {
          boost::property_tree::read_json(in, tree);
        }
      catch (const std::exception &e)
        {
          throw InputError(file, "", std::string("not valid JSON: ") + e.what());
        }
      std::ostringstream prm;
      json_to_prm(tree, prm, "", file, "", 0);
      return prm.str();
    }

    void
    declare_problem(ParameterHandler &prm)
    {
      prm.enter_subsection("Problem");
      prm.declare_entry("dimension", "3", Patterns::Integer(2, 3),
                        "Space dimension: 2 (see '2D model') or 3 [-]");
      prm.declare_entry("2D model", "plane strain", Patterns::Selection("plane strain|plane stress"),
                        "dimension = 2: plane strain (eps_zz = 0, a thick body) or plane stress (sigma_zz = 0, a "
                        "thin plate); used by the elements, both peridynamic models and their constants "
                        "(docs/theory.md, 'Two dimensions')");
      prm.declare_entry("end time", "1e-5", Patterns::Double(0, max_double),
                        "Simulated time at which the run stops [s]");
      prm.declare_entry("title", "", Patterns::Anything(), "Free text describing the run");
      prm.declare_entry("model", "fe", Patterns::Selection("fe|pd|coupled"),
                        "What carries the solid: fe (deal.II finite elements on the mesh), pd "
                        "(peridynamic particles of the 'Body <name>' subsections only; the Mesh "
                        "section is not used) or coupled (the mesh, with the Coupling section's core "
                        "peridynamic and blended into the elements over a layer; Q1, any number of ranks)");
      prm.leave_subsection();
    }

    void
    declare_peridynamics(ParameterHandler &prm)
    {
      prm.enter_subsection("Peridynamics");
      prm.declare_entry("lattice spacing", "0", Patterns::Double(0, max_double),
                        "Particle spacing dx of the cubic (3D) or square (2D) lattice; > 0 for model = pd [m]");
      prm.declare_entry("horizon", "0", Patterns::Double(0, max_double),
                        "Horizon delta; give this or 'horizon factor', not both [m]");
      prm.declare_entry("horizon factor", "0", Patterns::Double(0, max_double),
                        "m in delta = m dx (3.015 is common: no lattice point on the horizon) [-]");
      prm.declare_entry("partial volume", "true", Patterns::Bool(),
                        "Scale neighbours cut by the horizon sphere by their volume fraction inside it "
                        "(linear rule of Hu, Ha & Bobaru 2010, as LAMMPS)");
      prm.declare_entry("repartition distance", "0", Patterns::Double(0, max_double),
                        "Migration: when a particle has moved this far since the last partition, the "
                        "particles are partitioned again along the Morton curve of their current positions "
                        "(fragments and projectiles go to the rank that owns their region, every rank gets "
                        "the same count); on any number of ranks at the same steps, so 1 and N ranks agree; "
                        "0: never (all-PD model only) [m]");
      prm.declare_entry("rebalance imbalance", "0", Patterns::Double(0, max_double),
                        "Rebalancing: when the largest rank cost over the mean rank cost exceeds this (> 1; "
                        "1.1 to 1.2 is a fair choice), the particles keep their order along the Morton curve "
                        "and the ranks' ranges are split again by cost (a particle weighs 20 intact bonds, a "
                        "broken bond half of one: bench/pd_cost.cc), "
                        "and every migration ('repartition distance') splits by cost too; the run log reports "
                        "each rebalance with the imbalance before and after. Moves particles between ranks "
                        "only: 1 and N ranks agree as without it; 0: never (all-PD model only) [-]");
      prm.declare_entry("rebalance interval", "10", Patterns::Integer(1),
                        "Rebalancing: steps between two checks of the imbalance (one MPI_Allgather of an "
                        "integer per rank each); used when 'rebalance imbalance' is set [-]");
      prm.declare_entry("lattice", "centred", Patterns::Selection("centred|origin"),
                        "centred: points at (i + 1/2) dx in each shape's bounding box, volumes scaled to the "
                        "exact volume of the shape; origin: points at integer multiples of dx with surface "
                        "points included and volume dx^3 each (LAMMPS lattice sc + create_atoms)");
      prm.declare_entry("thickness", "1", Patterns::Double(0, max_double),
                        "Out-of-plane thickness of a 2D particle (its volume is dx^2 times this) [m]");
      prm.enter_subsection("Contact");
      prm.declare_entry("enabled", "true", Patterns::Bool(),
                        "Short-range repulsion between particles of different bodies and unbonded "
                        "particles of one body (fragments)");
      prm.declare_entry("radius", "0", Patterns::Double(0, max_double),
                        "Contact distance r_c; 0 = 0.9 dx (Silling & Askari 2005) [m]");
      prm.declare_entry("stiffness factor", "15", Patterns::Double(0, max_double),
                        "Force V_i V_j k (r_c - r) / delta with k = factor x c, c the bond micromodulus "
                        "(18 M / (pi delta^4) for correspondence); 15 as Silling's EMU manual and LAMMPS [-]");
      prm.declare_entry("bonded pairs", "false", Patterns::Bool(),
                        "Also repel particles still bonded to each other, closer than min(0.9 |xi|, r_c) "
                        "(what LAMMPS peri/pmb does)");
      prm.declare_entry("skin", "0", Patterns::Double(0, max_double),
                        "Verlet-list skin: the list is rebuilt when a particle has moved skin/2; 0 = 0.5 dx [m]");
      prm.declare_entry("search interval", "1", Patterns::Integer(1),
                        "Steps between checks of the contact list [-]");
      prm.leave_subsection();
      prm.leave_subsection();
    }

    void
    declare_shape(ParameterHandler &prm, const std::string &kinds, const std::string &default_kind,
                  const std::string &what)
    {
      prm.declare_entry("shape", default_kind, Patterns::Selection(kinds), "Shape of the " + what);
      prm.declare_entry("lower corner", "0, 0, 0", Patterns::List(Patterns::Double(), 2, 3), "box: lower corner [m]");
      prm.declare_entry("upper corner", "0, 0, 0", Patterns::List(Patterns::Double(), 2, 3), "box: upper corner [m]");
      prm.declare_entry("centre", "0, 0, 0", Patterns::List(Patterns::Double(), 2, 3),
                        "sphere: centre; cylinder: centre of the base face; plane: a point on it [m]");
      prm.declare_entry("axis", "0, 0, 1", Patterns::List(Patterns::Double(), 2, 3),
                        "cylinder: axis direction; plane: normal pointing to the side where the particles are "
                        "(normalised) [-]");
      prm.declare_entry("radius", "0", Patterns::Double(0, max_double), "sphere, cylinder: radius [m]");
      prm.declare_entry("length", "0", Patterns::Double(0, max_double), "cylinder: length along the axis [m]");
    }

    void
    declare_damage_region(ParameterHandler &prm)
    {
      prm.enter_subsection("Peridynamics");
      prm.enter_subsection("Damage region");
      declare_shape(prm, "none|box|cylinder|sphere", "none",
                    "region whose particles (by their reference position) the history columns region_broken_bonds "
                    "and region_damaged_fraction count, e.g. the core of a coupled run and the same volume of an "
                    "all-PD twin, and region_damage_front measures: the distance of its farthest damaged particle "
                    "(a broken bond) from its centre line (a cylinder's axis, a sphere's or a box's centre) [m]; "
                    "none: no such columns");
      prm.leave_subsection();
      prm.leave_subsection();
    }

    void
    declare_coupling(ParameterHandler &prm)
    {
      prm.enter_subsection("Coupling");
      declare_shape(prm, "box|cylinder|sphere|material", "box",
                    "peridynamic core (beta = 1) of Problem/model = coupled; particles fill the mesh cells of the "
                    "core, the layer around it and one horizon beyond; material: the cells of the 'material ids' "
                    "(gmsh physical groups are material ids)");
      prm.declare_entry("material ids", "", Patterns::List(Patterns::Integer(0)),
                        "shape = material: the mesh material ids whose cells form the core");
      prm.declare_entry("layer width", "2", Patterns::Double(0, max_double),
                        "Width of the blended layer outside the core, in horizons (at least 2) [-]");
      prm.declare_entry("profile", "cubic", Patterns::Selection("linear|cubic"),
                        "Blending profile across the layer of the distance s = d / width from the core: "
                        "linear 1 - s or cubic 1 - 3 s^2 + 2 s^3 (C1 at both ends)");
      prm.declare_entry("consistent weights", "true", Patterns::Bool(),
                        "Correct the particles' share of the element energy once at the start so that every "
                        "uniform stress gives the pure-FE nodal forces (the patch test V4; docs/theory.md Sec. 13); "
                        "false keeps the plain beta V weights");
      prm.declare_entry("partition by work", "true", Patterns::Bool(),
                        "On several ranks: the mesh partition (p4est) balances an estimate of each cell's work per "
                        "step, its elements plus its particles (each particle 20 bonds' cost plus its family, "
                        "bench/pd_cost.cc), instead of the number of cells; false: by cells. A restart moves to the "
                        "same weighted partition after reading the checkpoint (bit for bit on the same rank count)");
      prm.declare_entry("adaptivity", "false", Patterns::Bool(),
                        "Grow the peridynamic core during the run: every 'adaptivity interval' steps the cells "
                        "whose stress nears the strength of their material (the elements' centre stress, the "
                        "free particles' stress in PD cells) and the cells of damaged particles join the core "
                        "with a margin around them; their lattice points get particles (state from the element "
                        "strain), the layer moves outwards, the conversion energy is booked in history.csv "
                        "(docs/theory.md Sec. 16)");
      prm.declare_entry("adaptivity interval", "20", Patterns::Integer(1),
                        "Steps between two growth checks [-]");
      prm.declare_entry("adaptivity tension fraction", "0.5", Patterns::Double(0, max_double),
                        "A cell joins when its largest principal stress reaches this fraction of its material's "
                        "tensile limit (JH-2: T); 0 = off; a material without a limit never triggers it [-]");
      prm.declare_entry("adaptivity strength fraction", "0.5", Patterns::Double(0, max_double),
                        "A cell joins when its von Mises stress reaches this fraction of its material's intact "
                        "yield strength at the cell's pressure (JH-2: sigma_HEL A (P* + T*)^N, rate term off; "
                        "Johnson-Cook: A); 0 = off [-]");
      prm.declare_entry("adaptivity stress", "0", Patterns::Double(0, max_double),
                        "A cell joins when its largest principal stress or its von Mises stress reaches this value, "
                        "for any material (elastic ones have no strength); 0 = off [Pa]");
      prm.declare_entry("adaptivity damage distance", "2", Patterns::Double(0, max_double),
                        "A cell holding a damaged particle (a broken bond or law damage) joins the core, its box "
                        "widened by this distance as well as the margin, so that the damage keeps this far from "
                        "the core's edge; 0 = off [horizons]");
      prm.declare_entry("adaptivity margin", "auto", Patterns::Anything(),
                        "Distance around the joining cells that joins with them; auto = the longitudinal wave "
                        "speed times the check interval's duration plus the layer width plus one horizon, so that "
                        "what triggered the growth cannot reach the layer before the next check [m]");
      prm.declare_entry("adaptivity refinement", "true", Patterns::Bool(),
                        "Refine the mesh ahead of the core (p4est, deal.II's SolutionTransfer): at set-up and "
                        "before each growth, cells that will hold particles (those within the layer width and a "
                        "horizon of the core, or of a growth's boxes widened by the margin) are halved until no "
                        "wider than the layer, so that the far field can start coarse; false: such a cell is an "
                        "error at set-up and left coarse in a growth (docs/theory.md Sec. 16)");
      prm.declare_entry("adaptivity cell size", "auto", Patterns::Anything(),
                        "With 'adaptivity refinement': the largest edge of a cell that holds particles after "
                        "refinement; auto = the layer width (the least the layer needs: it spans an element); "
                        "smaller gives the core peridynamic cells sooner (a cell loses its elements once its "
                        "particles and their families are inside the core) [m]");
      prm.declare_entry("adaptivity rebalance", "1.2", Patterns::Double(0, max_double),
                        "On several ranks with 'partition by work': after a growth whose largest over mean rank "
                        "work exceeds this, the mesh is partitioned again by work and the model moved to it "
                        "(through a temporary checkpoint in the output folder; the state is carried exactly); "
                        "0 = never [-]");
      prm.leave_subsection();
    }

    void
    declare_body(ParameterHandler &prm, const std::string &name)
    {
      prm.enter_subsection("Body " + name);
      declare_shape(prm, "box|cylinder|sphere|mesh", "box",
                    "body, filled with particles; mesh: the cells of the Mesh section (gmsh or a generator) "
                    "whose material id is listed in 'mesh material ids', each particle taking its cell's id");
      prm.declare_entry("material id", "1", Patterns::Integer(0, 65535),
                        "Material of the particles ('Material <id>'); shape = mesh: the cells' ids instead [-]");
      prm.declare_entry("mesh material ids", "", Patterns::List(Patterns::Integer(0, 65535)),
                        "shape = mesh: the material ids of the cells to fill; empty = every cell [-]");
      prm.declare_entry("initial velocity", "", Patterns::Anything(),
                        "dim muParser expressions in x, y, z separated by ';'; empty = at rest [m/s]");
      prm.leave_subsection();
    }

    void
    declare_rigid_body(ParameterHandler &prm, const std::string &name)
    {
      prm.enter_subsection("Rigid body " + name);
      declare_shape(prm, "sphere|cylinder|plane", "sphere", "rigid body");
      prm.declare_entry("velocity", "0, 0, 0", Patterns::List(Patterns::Double(), 2, 3), "Initial velocity [m/s]");
      prm.declare_entry("mass", "0", Patterns::Double(0, max_double), "Mass of a free body, > 0 [kg]");
      prm.declare_entry("motion", "free", Patterns::Selection("free|prescribed"),
                        "free: moves under the contact reaction; prescribed: keeps its velocity (an indenter)");
      prm.declare_entry("contact law", "linear", Patterns::Selection("linear|quadratic"),
                        "Force density on a particle at penetration p: k p (penalty) or k p^2 (LAMMPS fix indent)");
      prm.declare_entry("stiffness", "0", Patterns::Double(0, max_double),
                        "k; 0 = automatic for the linear law (15 c dx^3 / delta, as a contact neighbour) "
                        "[N/m^4 linear, N/m^5 quadratic]");
      prm.leave_subsection();
    }

    void
    declare_particle_set(ParameterHandler &prm, const std::string &name)
    {
      prm.enter_subsection("Particle set " + name);
      declare_shape(prm, "box|cylinder|sphere", "box", "region whose particles the condition holds");
      prm.declare_entry("type", "fixed", Patterns::Selection("fixed|velocity|initial-velocity|body-force"),
                        "fixed (zero velocity of the chosen components), velocity (prescribed all the run), "
                        "initial-velocity (the chosen components set once at t = 0, after the body's own "
                        "initial velocity; not a constraint), or body-force (a force density on the particles, "
                        "its work booked as external work; a traction sigma on a layer of n lattice rows is "
                        "sigma / (n dx))");
      prm.declare_entry("components", "", Patterns::List(Patterns::Selection("x|y|z"), 0, 3),
                        "Components the condition acts on; empty = all");
      prm.declare_entry("value", "", Patterns::Anything(),
                        "type = velocity or initial-velocity: dim muParser expressions in x, y, z, t "
                        "separated by ';' (t = 0 for initial-velocity) [m/s]; type = body-force: the same for "
                        "the force density [N/m^3]");
      prm.leave_subsection();
    }

    void
    declare_pre_crack(ParameterHandler &prm, const std::string &name)
    {
      prm.enter_subsection("Pre-crack " + name);
      prm.declare_entry("points", "", Patterns::Anything(),
                        "Points separated by ';', each 'x, y' (2D) or 'x, y, z' (3D): in 2D two or more points, a "
                        "segment or polyline in the plane; in 3D three or more coplanar points, a planar polygon "
                        "(in order around it). Bonds whose ends lie on opposite sides of it and that cross it "
                        "start broken: a notch of zero width [m]");
      prm.declare_entry("bodies", "", Patterns::Anything(),
                        "Names of the 'Body <name>' subsections it cuts, separated by ','; empty = every body");
      prm.leave_subsection();
    }

    void
    declare_mesh(ParameterHandler &prm)
    {
      prm.enter_subsection("Mesh");
      prm.declare_entry("source", "box", Patterns::Selection("box|plate|cylinder|gmsh"),
                        "Where the mesh comes from: a built-in generator (box, plate, cylinder) or a "
                        "gmsh .msh file (format 2.2 or 4.1; physical volumes/surfaces in 3D, "
                        "physical surfaces/curves in 2D become material/boundary ids)");
      prm.declare_entry("file", "", Patterns::Anything(),
                        "gmsh mesh file, relative to the input file's folder (source = gmsh)");
      prm.declare_entry("length scale", "1", Patterns::Double(0, max_double),
                        "Factor applied to the mesh coordinates of a gmsh file, e.g. 0.001 for a "
                        "mesh drawn in mm [m per mesh unit]");
      prm.declare_entry("lower corner", "", Patterns::List(Patterns::Double(), 0, 3),
                        "box: lower corner (dim values); empty = the origin [m]");
      prm.declare_entry("upper corner", "1, 0.1, 0.1", Patterns::List(Patterns::Double(), 2, 3),
                        "box: upper corner (dim values) [m]");
      prm.declare_entry("subdivisions", "10, 1, 1",
                        Patterns::List(Patterns::Integer(1), 2, 3),
                        "box: number of cells in each direction (dim values) [-]");
      prm.declare_entry("plate size", "0.1, 0.1, 0.01", Patterns::List(Patterns::Double(0), 2, 3),
                        "plate: length, width[, thickness]; lies in [0, L] x [0, W] x [0, T] [m]");
      prm.declare_entry("cell size", "0.005", Patterns::Double(0, max_double),
                        "plate and cylinder: target cell edge length; the subdivisions follow [m]");
      prm.declare_entry("radius", "0.01", Patterns::Double(0, max_double),
                        "cylinder: radius (axis along x, centred at the origin) [m]");
      prm.declare_entry("length", "0.05", Patterns::Double(0, max_double),
                        "cylinder: length along x, from -length/2 to length/2 [m]");
      prm.declare_entry("material id", "1", Patterns::Integer(0, 65535),
                        "Material id given to every cell of a generated mesh [-]");
      prm.declare_entry("global refinements", "0", Patterns::Integer(0, 12),
                        "Uniform refinements of the whole mesh [-]");
      prm.declare_entry("local refinements", "0", Patterns::Integer(0, 12),
                        "Further refinements of the cells selected by 'refine material ids' or "
                        "'refine box' [-]");
      prm.declare_entry("refine material ids", "", Patterns::List(Patterns::Integer(0, 65535)),
                        "Material ids whose cells are locally refined [-]");
      prm.declare_entry("refine box lower", "", Patterns::List(Patterns::Double(), 0, 3),
                        "Cells whose centre lies in this box are locally refined: lower corner [m]");
      prm.declare_entry("refine box upper", "", Patterns::List(Patterns::Double(), 0, 3),
                        "Upper corner of the local refinement box [m]");
      prm.leave_subsection();
    }

    void
    declare_numerics(ParameterHandler &prm)
    {
      prm.enter_subsection("Finite elements");
      prm.declare_entry("degree", "1", Patterns::Integer(1, 2),
                        "Polynomial degree p of FE_Q(p); the mass is lumped with "
                        "QGaussLobatto(p+1) [-]");
      prm.declare_entry("operator", "auto", Patterns::Selection("auto|matrix-free|assembled"),
                        "Internal force K u by deal.II MatrixFree (sum factorisation) or by an "
                        "assembled Trilinos stiffness matrix; auto = the faster as measured in "
                        "docs/performance.md: assembled for degree 1, matrix-free for degree 2");
      prm.leave_subsection();

      prm.enter_subsection("Time");
      prm.declare_entry("safety factor", "0.5", Patterns::Double(0, 1),
                        "dt = safety factor x the stable (CFL) step of the mesh [-]");
      prm.declare_entry("time step", "0", Patterns::Double(0, max_double),
                        "Fixed time step; 0 = automatic. A fixed step above the stable step is "
                        "an input error [s]");
      prm.declare_entry("max steps", "0", Patterns::Integer(0),
                        "Stop after this many steps even before the end time; 0 = no limit [-]");
      prm.leave_subsection();

      prm.enter_subsection("Output");
      prm.declare_entry("folder", "", Patterns::Anything(),
                        "Output folder; empty = output/<input name> under the working directory");
      prm.declare_entry("interval", "0", Patterns::Double(0, max_double),
                        "Simulated time between VTU outputs; 0 = first and last step only [s]");
      prm.declare_entry("history interval", "0", Patterns::Double(0, max_double),
                        "Simulated time between rows of history.csv and probes.csv; 0 = every "
                        "step [s]");
      prm.declare_entry("write vtu", "true", Patterns::Bool(),
                        "Write the solution.pvd series (false: histories only)");
      prm.declare_entry("checkpoint interval", "0", Patterns::Double(0, max_double),
                        "Simulated time between checkpoints in <folder>/checkpoints (the last two are "
                        "kept; `shard run INPUT --restart` continues from the newest); 0 = none but the "
                        "one written when the run is interrupted [s]");
      prm.declare_entry("checkpoint wall interval", "0", Patterns::Double(0, max_double),
                        "Wall-clock time between checkpoints, for runs under a batch system's time "
                        "limit; 0 = none [s]");
      prm.leave_subsection();
    }

    void
    declare_material(ParameterHandler &prm, const std::string &name)
    {
      prm.enter_subsection("Material " + name);
      prm.declare_entry("density", "0", Patterns::Double(-max_double, max_double),
                        "Mass density, > 0 [kg/m^3]");
      prm.declare_entry("Young's modulus", "0", Patterns::Double(-max_double, max_double),
                        "Young's modulus E, > 0; give E and Poisson ratio, or bulk and shear "
                        "modulus [Pa]");
      prm.declare_entry("Poisson ratio", "0", Patterns::Double(-max_double, max_double),
                        "Poisson ratio nu, in (-1, 0.5) [-]");
      prm.declare_entry("bulk modulus", "0", Patterns::Double(-max_double, max_double),
                        "Bulk modulus K, > 0, instead of E and nu [Pa]");
      prm.declare_entry("shear modulus", "0", Patterns::Double(-max_double, max_double),
                        "Shear modulus G, > 0, instead of E and nu [Pa]");
      prm.declare_entry("initial velocity", "", Patterns::Anything(),
                        "Initial velocity of this material's nodes: dim muParser expressions in "
                        "x, y, z separated by ';'; empty = at rest [m/s]");
      prm.declare_entry("model", "elastic", Patterns::Anything(),
                        "Constitutive model of peridynamic particles by its registered name (elastic, jh2, "
                        "johnson-cook; see docs/material_input.md); the FE far field is elastic");
      prm.declare_entry("parameter set", "", Patterns::Anything(),
                        "model != elastic: named set shipped in data/materials (e.g. aluminium_nitride)");
      prm.declare_entry("parameters", "", Patterns::Map(Patterns::Anything(), Patterns::Double()),
                        "model != elastic: values overriding the set, 'key: value, ...' (Shard or LS-DYNA "
                        "names, SI)");
      prm.declare_entry("rotation scheme", "hughes-winget", Patterns::Selection("hughes-winget|polar"),
                        "Objective stress update of peridynamic particles");
      prm.enter_subsection("Peridynamics");
      prm.declare_entry("model", "correspondence", Patterns::Anything(),
                        "Force model by its registered name: correspondence (non-ordinary state-based, any "
                        "constitutive model) or pmb (bond-based, LAMMPS peri/pmb form); see docs/architecture.md");
      prm.declare_entry("influence function", "constant",
                        Patterns::Selection("constant|inverse-distance|gaussian|cubic-spline"),
                        "omega(|xi|): 1, delta/|xi|, exp(-(|xi|/delta)^2), or the cubic B-spline of |xi|/delta");
      prm.declare_entry("stabilisation", "silling", Patterns::Selection("none|silling|hourglass"),
                        "Zero-energy-mode control: Silling 2017 (the full non-affine bond vector) or "
                        "Littlewood/Peridigm hourglass force (its bond-axial part)");
      prm.declare_entry("stabilisation coefficient", "0.1", Patterns::Double(0, max_double),
                        "G_s (silling) or C_hg (hourglass), in units of the micromodulus 18 M / (pi delta^4) [-]");
      prm.declare_entry("maximum condition", "1e4", Patterns::Double(1, max_double),
                        "cond(K) past which a particle becomes a free fragment (no stress, contact only) [-]");
      prm.declare_entry("thinned family", "scaled", Patterns::Selection("scaled|renormalised"),
                        "How a correspondence particle responds as its bonds break: scaled (its stress and "
                        "energy carry a share psi, A = psi P K^-1; a break lowers psi by the broken bond's energy "
                        "over the particle's, at least to the intact weighted fraction, and releases "
                        "that energy, booked as dissipated) or renormalised (Peridigm: K "
                        "over the intact bonds carries the whole stress, so the particle stiffens ~1/psi and a "
                        "break releases nothing; use with 'minimum intact fraction' 0.5); docs/theory.md");
      prm.declare_entry("minimum intact fraction", "0", Patterns::Double(0, 1),
                        "A particle whose intact bonds weigh less than this fraction of its initial family "
                        "becomes a free fragment (its energy booked as released); 0 = only a singular or "
                        "ill-conditioned K makes one. Renormalised families stiffen as they thin and need "
                        "about 0.5 [-]");
      prm.declare_entry("bond failure", "energy", Patterns::Selection("stretch|energy"),
                        "Correspondence criterion that 'fracture energy' sets: energy (Foster, Silling & Chen "
                        "2011: a stretched bond breaks when the energy its break releases, its two copies' "
                        "shares and stabilisation energies, reaches w_c = 4 G_c / (pi delta^4) in 3D, 3 G_c / "
                        "(2 t delta^3) in 2D; dissipates G_c per crack area, V13) or "
                        "stretch (s_c from G_c as for the bond-based model; a correspondence crack then "
                        "dissipates about 0.6 G_c, docs/validation.md V13)");
      prm.declare_entry("critical stretch", "0", Patterns::Double(0, max_double),
                        "Bonds break past this stretch; 0 = from 'fracture energy' if given, else no stretch "
                        "criterion (correspondence) [-]");
      prm.declare_entry("fracture energy", "0", Patterns::Double(0, max_double),
                        "G_c giving s_c = sqrt(5 G_c / (9 K delta)) in 3D (Silling & Askari 2005), sqrt(pi G_c / "
                        "(3 kappa delta)) in 2D with kappa the plane strain or plane stress bulk modulus (= "
                        "sqrt(4 pi G_c / (9 E delta)) in plane stress at nu = 1/3, Ha & Bobaru 2010), or with "
                        "'bond failure' = energy the critical bond energy [J/m^2]");
      prm.declare_entry("Weibull modulus", "0", Patterns::Double(0, max_double),
                        "Flaw statistics (issue 13): each particle's breaking limits (critical stretch, s00, "
                        "and w_c as its square) are scaled by a factor drawn from a Weibull distribution of "
                        "this modulus m with mean 1, f = (-ln U)^(1/m) / Gamma(1 + 1/m), U uniform from the "
                        "particle's reference position and 'Weibull seed' (the same on any number of ranks "
                        "and after a restart); 0 = every particle has the mean limit, else at least 1 [-]");
      prm.declare_entry("Weibull seed", "1", Patterns::Integer(0, 2147483647),
                        "Seed of the flaw distribution: another seed, another sample of the same statistics");
      prm.declare_entry("damage breaking", "false", Patterns::Bool(),
                        "Break a bond when the model's damage at either end reaches 'damage threshold'");
      prm.declare_entry("damage threshold", "1", Patterns::Double(0, 1), "D_crit [-]");
      prm.declare_entry("tension only", "false", Patterns::Bool(),
                        "Damage breaking only for stretched bonds");
      prm.declare_entry("micromodulus", "0", Patterns::Double(0, max_double),
                        "pmb: c (LAMMPS pair_coeff c); 0 = 18 K / (pi delta^4) in 3D, 12 kappa / (pi t "
                        "delta^3) in 2D (kappa the plane strain or stress bulk modulus, t the thickness) "
                        "[N/m^6]");
      prm.declare_entry("s00", "0", Patterns::Double(0, max_double),
                        "pmb: critical stretch s00 of s0 = s00 - alpha s_min (LAMMPS) [-]");
      prm.declare_entry("alpha", "0", Patterns::Double(0, max_double), "pmb: alpha of s0 = s00 - alpha s_min [-]");
      prm.leave_subsection();
      prm.leave_subsection();
    }

    void
    declare_boundary(ParameterHandler &prm, const std::string &name)
    {
      prm.enter_subsection("Boundary " + name);
      prm.declare_entry("type", "free",
                        Patterns::Selection("free|fixed|velocity|displacement|traction|non-reflecting"),
                        "Condition on this boundary id: free; fixed (zero displacement of the "
                        "chosen components); velocity or displacement (prescribed per component); "
                        "traction (force per area); non-reflecting (Lysmer-Kuhlemeyer dashpot "
                        "rho c_p normal, rho c_s tangential)");
      prm.declare_entry("components", "", Patterns::List(Patterns::Selection("x|y|z"), 0, 3),
                        "Components the fixed, velocity or displacement condition acts on; "
                        "empty = all");
      prm.declare_entry("value", "", Patterns::Anything(),
                        "dim muParser expressions in x, y, z, t separated by ';': velocity [m/s], "
                        "displacement [m] or traction [Pa], depending on the type; empty = zero");
      prm.leave_subsection();
    }

    void
    declare_probe(ParameterHandler &prm, const std::string &name)
    {
      prm.enter_subsection("Probe " + name);
      prm.declare_entry("location", "0, 0, 0", Patterns::List(Patterns::Double(), 2, 3),
                        "Point where displacement, velocity and stress are recorded in "
                        "probes.csv (dim values) [m]");
      prm.leave_subsection();
    }

    void
    declare_all(ParameterHandler &prm, const SectionNames &names)
    {
      declare_problem(prm);
      declare_mesh(prm);
      declare_numerics(prm);
      declare_peridynamics(prm);
      declare_coupling(prm);
      declare_damage_region(prm);
      for (const auto &n : names.bodies)
        declare_body(prm, n);
      for (const auto &n : names.rigid_bodies)
        declare_rigid_body(prm, n);
      for (const auto &n : names.particle_sets)
        declare_particle_set(prm, n);
      for (const auto &n : names.pre_cracks)
        declare_pre_crack(prm, n);
      for (const auto &n : names.materials)
        declare_material(prm, n);
      for (const auto &n : names.boundaries)
        declare_boundary(prm, n);
      for (const auto &n : names.probes)
        declare_probe(prm, n);
    }

    std::string
    squeeze(const std::string &text)
    {
      std::string out;
      bool        space = false;
      for (const char c : text)
        {
          if (std::isspace(static_cast<unsigned char>(c)))
            space = !out.empty();
          else
            {
              if (space)
                out += ' ';
              out += c;
              space = false;
            }
        }
      return out;
    }

    unsigned int
    section_id(const std::string &file, const std::string &kind, const std::string &name)
    {
      const bool digits = !name.empty() && name.size() <= 5 &&
                          std::all_of(name.begin(), name.end(), [](unsigned char c) { return std::isdigit(c); });
      if (!digits)
        throw InputError(file, "", "subsection '" + kind + " " + excerpt(name) + "': expected '" + kind +
                                     " <id>' with a non-negative integer id of at most 5 digits");
      return static_cast<unsigned int>(std::stoul(name));
    }

    std::string
    zero_if_empty(const std::string &expressions, const unsigned int dim)
    {
      if (expressions.find_first_not_of(" \t") != std::string::npos)
        return expressions;
      return dim == 2 ? "0; 0" : "0; 0; 0";
    }

    void
    require_positive(const std::string &file, const std::string &key, const double value)
    {
      if (!(value > 0) || !std::isfinite(value))
        throw InputError(file, key, "expected a positive number, got " + number_text(value));
    }

    void
    require_expressions(const std::string &file, const std::string &key, const std::string &text,
                        const unsigned int dim)
    {
      const auto n = split_expressions(text).size();
      if (n != dim)
        throw InputError(file, key, "expected " + std::to_string(dim) + " expressions separated by ';', got " +
                                      std::to_string(n));
    }

    /// "key: value, ..." of Material <id>/parameters: every name once, every value a number.
    std::vector<std::pair<std::string, double>>
    parameter_overrides(const Keys &keys)
    {
      std::vector<std::pair<std::string, double>> overrides;
      const std::string                           key = keys.key("parameters");
      std::set<std::string>                       names;
      for (const auto &entry : dealii::Utilities::split_string_list(keys.text("parameters"), ','))
        {
          const auto colon = entry.find(':');
          if (colon == std::string::npos)
            throw InputError(keys.file, key, "expected 'name: value', got '" + excerpt(entry) + "'");
          const std::string name = trim(entry.substr(0, colon));
          if (name.empty())
            throw InputError(keys.file, key, "a value without a parameter name: '" + excerpt(entry) + "'");
          if (!names.insert(name).second)
            throw InputError(keys.file, key, "parameter '" + excerpt(name) + "' given twice");
          overrides.emplace_back(name, to_double(entry.substr(colon + 1), keys.file, key + " (" + name + ")"));
        }
      return overrides;
    }

    MaterialInput
    read_material(ParameterHandler &prm, const std::string &file, const std::string &name,
                  const unsigned int dim)
    {
      const std::string section = "Material " + name;
      MaterialInput     m;
      m.id = section_id(file, "Material", name);
      prm.enter_subsection(section);
      const Keys keys{prm, file, section};
      m.density          = keys.real("density");
      const double E     = keys.real("Young's modulus");
      const double nu    = keys.real("Poisson ratio");
      const double K     = keys.real("bulk modulus");
      const double G     = keys.real("shear modulus");
      m.initial_velocity = zero_if_empty(keys.text("initial velocity"), dim);
      m.model            = keys.text("model");
      m.parameter_set    = keys.text("parameter set");
      m.rotation_scheme  = keys.text("rotation scheme");
      m.parameters       = parameter_overrides(keys);
      prm.enter_subsection("Peridynamics");
      const Keys pk{prm, file, section + "/Peridynamics"};
      auto      &pd                = m.pd;
      pd.model                     = pk.text("model");
      pd.influence                 = pk.text("influence function");
      pd.stabilisation             = pk.text("stabilisation");
      pd.stabilisation_coefficient = pk.real("stabilisation coefficient");
      pd.maximum_condition         = pk.real("maximum condition");
      pd.minimum_intact_fraction   = pk.real("minimum intact fraction");
      pd.thinned_family            = pk.text("thinned family");
      pd.bond_failure              = pk.text("bond failure");
      pd.critical_stretch          = pk.real("critical stretch");
      pd.fracture_energy           = pk.real("fracture energy");
      pd.damage_breaking           = pk.flag("damage breaking");
      pd.damage_threshold          = pk.real("damage threshold");
      pd.tension_only              = pk.flag("tension only");
      pd.micromodulus              = pk.real("micromodulus");
      pd.s00                       = pk.real("s00");
      pd.alpha                     = pk.real("alpha");
      pd.weibull_modulus           = pk.real("Weibull modulus");
      pd.weibull_seed              = static_cast<unsigned>(pk.integer("Weibull seed", 0, 2147483647));
      prm.leave_subsection();
      prm.leave_subsection();

      const bool by_E = E != 0 || nu != 0;
      const bool by_K = K != 0 || G != 0;
      if (m.model != "elastic")
        {
          // The constitutive library reads its own parameters (checked when the law is created);
          // a density or elastic constants given here would be silently ignored: refuse them.
          if (by_E || by_K || m.density != 0)
            throw InputError(file, section + "/model",
                             "model = " + m.model + " takes its constants from 'parameter set' and "
                             "'parameters'; remove density, Young's modulus, Poisson ratio, bulk and shear modulus");
          require_expressions(file, section + "/initial velocity", m.initial_velocity, dim);
          return m;
        }
      if (!m.parameters.empty() || !m.parameter_set.empty())
        throw InputError(file, section + "/parameters",
                         "model = elastic takes density and elastic constants from this subsection's own keys");
      require_positive(file, section + "/density", m.density);
      if (by_E == by_K)
        throw InputError(file, section,
                         "give either 'Young's modulus' and 'Poisson ratio' or 'bulk modulus' "
                         "and 'shear modulus'");
      if (by_E)
        {
          require_positive(file, section + "/Young's modulus", E);
          if (!(nu > -1.0 && nu < 0.5))
            throw InputError(file, section + "/Poisson ratio",
                             "expected a value in (-1, 0.5), got " + number_text(nu));
          m.youngs_modulus = E;
          m.poisson_ratio  = nu;
          m.bulk_modulus   = E / (3.0 * (1.0 - 2.0 * nu));
          m.shear_modulus  = E / (2.0 * (1.0 + nu));
        }
      else
        {
          require_positive(file, section + "/bulk modulus", K);
          require_positive(file, section + "/shear modulus", G);
          m.bulk_modulus   = K;
          m.shear_modulus  = G;
          m.youngs_modulus = 9.0 * K * G / (3.0 * K + G);
          m.poisson_ratio  = (3.0 * K - 2.0 * G) / (2.0 * (3.0 * K + G));
        }
      if (!std::isfinite(m.bulk_modulus) || !std::isfinite(m.shear_modulus) || !std::isfinite(m.youngs_modulus))
        throw InputError(file, section, "the elastic constants overflow a double (E = " + number_text(m.youngs_modulus) +
                                          ", K = " + number_text(m.bulk_modulus) + ", G = " +
                                          number_text(m.shear_modulus) + ")");
      require_expressions(file, section + "/initial velocity", m.initial_velocity, dim);
      return m;
    }

    std::array<bool, 3>
    read_components(const std::string &text, const std::string &file, const std::string &key, const unsigned int dim)
    {
      std::array<bool, 3> on{{false, false, false}};
      auto                components = dealii::Utilities::split_string_list(text, ',');
      if (components.empty())
        components = dim == 2 ? std::vector<std::string>{"x", "y"} : std::vector<std::string>{"x", "y", "z"};
      for (const auto &c : components)
        {
          const unsigned int k = c == "x" ? 0 : c == "y" ? 1 : 2;
          if (k >= dim)
            throw InputError(file, key, "component '" + c + "' does not exist in " + std::to_string(dim) + "D");
          on[k] = true;
        }
      return on;
    }

    BoundaryInput
    read_boundary(ParameterHandler &prm, const std::string &file, const std::string &name,
                  const unsigned int dim)
    {
      const std::string section = "Boundary " + name;
      BoundaryInput     b;
      b.id = section_id(file, "Boundary", name);
      prm.enter_subsection(section);
      const Keys keys{prm, file, section};
      static const std::map<std::string, BoundaryType> types{
        {"free", BoundaryType::free},
        {"fixed", BoundaryType::fixed},
        {"velocity", BoundaryType::velocity},
        {"displacement", BoundaryType::displacement},
        {"traction", BoundaryType::traction},
        {"non-reflecting", BoundaryType::non_reflecting}};
      b.type       = types.at(keys.text("type")); // the Selection pattern has checked it
      b.components = read_components(keys.text("components"), file, section + "/components", dim);
      b.value      = zero_if_empty(keys.text("value"), dim);
      prm.leave_subsection();
      require_expressions(file, section + "/value", b.value, dim);
      return b;
    }

    void
    check_length(const std::string &file, const std::string &key, const std::size_t size,
                 const unsigned int dim)
    {
      if (size != dim)
        throw InputError(file, key, "expected " + std::to_string(dim) + " values, got " +
                                      std::to_string(size));
    }

    std::array<double, 3>
    point(const Keys &keys, const std::string &key, const unsigned int dim)
    {
      const auto values = keys.reals(key);
      check_length(keys.file, keys.key(key), values.size(), dim);
      std::array<double, 3> x{{0, 0, 0}};
      std::copy(values.begin(), values.end(), x.begin());
      return x;
    }

    ShapeInput
    read_shape(const Keys &keys, const unsigned int dim)
    {
      const std::string &file    = keys.file;
      const std::string &section = keys.section;
      ShapeInput         sh;
      sh.kind = keys.text("shape");
      // Only the keys of this kind are read (and checked): a 2D box needs no 3-value centre, and
      // a body of shape mesh (its cells come from the Mesh section) reads no corner at all.
      if (sh.kind == "mesh")
        return sh;
      if (sh.kind == "box")
        {
          sh.lower = point(keys, "lower corner", dim);
          sh.upper = point(keys, "upper corner", dim);
        }
      else
        {
          sh.centre = point(keys, "centre", dim);
          if (sh.kind != "sphere")
            sh.axis = point(keys, "axis", dim);
        }
      sh.radius = keys.real("radius");
      sh.length = keys.real("length");
      if (sh.kind == "box")
        {
          for (unsigned int d = 0; d < dim; ++d)
            if (!(sh.upper[d] > sh.lower[d]))
              throw InputError(file, section + "/upper corner", "expected every coordinate above the lower corner's");
        }
      else
        {
          if (sh.kind != "plane")
            require_positive(file, section + "/radius", sh.radius);
          if (sh.kind == "cylinder")
            require_positive(file, section + "/length", sh.length);
          if (sh.kind != "sphere")
            {
              const double norm = std::hypot(sh.axis[0], sh.axis[1], sh.axis[2]);
              if (!(norm > 0) || !std::isfinite(norm))
                throw InputError(file, section + "/axis", "expected a non-zero direction of finite length");
              for (auto &a : sh.axis)
                a /= norm;
            }
        }
      return sh;
    }

    void
    read_peridynamics(ParameterHandler &prm, const SectionNames &names, Input &in)
    {
      const std::string &file = in.file;
      const unsigned int dim  = in.dimension;
      constexpr long long int_max = std::numeric_limits<int>::max();
      auto              &pd   = in.peridynamics;
      prm.enter_subsection("Peridynamics");
      const Keys keys{prm, file, "Peridynamics"};
      pd.lattice_spacing = keys.real("lattice spacing");
      pd.horizon         = keys.real("horizon");
      pd.horizon_factor  = keys.real("horizon factor");
      pd.partial_volume  = keys.flag("partial volume");
      pd.repartition_distance = keys.real("repartition distance");
      pd.rebalance_imbalance  = keys.real("rebalance imbalance");
      pd.rebalance_interval   = static_cast<unsigned int>(keys.integer("rebalance interval", 1, int_max));
      pd.lattice         = keys.text("lattice");
      pd.thickness       = keys.real("thickness");
      prm.enter_subsection("Contact");
      const Keys contact{prm, file, "Peridynamics/Contact"};
      pd.contact                  = contact.flag("enabled");
      pd.contact_radius           = contact.real("radius");
      pd.contact_stiffness_factor = contact.real("stiffness factor");
      pd.contact_bonded_pairs     = contact.flag("bonded pairs");
      pd.contact_skin             = contact.real("skin");
      pd.contact_search_interval  = static_cast<unsigned int>(contact.integer("search interval", 1, int_max));
      prm.leave_subsection();
      prm.enter_subsection("Damage region");
      const Keys region{prm, file, "Peridynamics/Damage region"};
      if (region.text("shape") != "none")
        pd.damage_region = read_shape(region, dim);
      prm.leave_subsection();
      prm.leave_subsection();

      for (const auto &n : names.bodies)
        {
          const std::string section = "Body " + n;
          BodyInput         b;
          b.name = n;
          prm.enter_subsection(section);
          const Keys body{prm, file, section};
          b.shape = read_shape(body, dim);
          if (b.shape.kind == "plane")
            throw InputError(file, section + "/shape", "a body must enclose a volume (box, cylinder or sphere)");
          b.material_id       = static_cast<unsigned int>(body.integer("material id", 0, 65535));
          b.mesh_material_ids = body.ids("mesh material ids", 65535);
          b.initial_velocity  = zero_if_empty(body.text("initial velocity"), dim);
          prm.leave_subsection();
          require_expressions(file, section + "/initial velocity", b.initial_velocity, dim);
          in.bodies.push_back(b);
        }
      for (const auto &n : names.rigid_bodies)
        {
          const std::string section = "Rigid body " + n;
          RigidBodyInput    r;
          r.name = n;
          prm.enter_subsection(section);
          const Keys rigid{prm, file, section};
          r.shape      = read_shape(rigid, dim);
          r.velocity   = point(rigid, "velocity", dim);
          r.mass       = rigid.real("mass");
          r.prescribed = rigid.text("motion") == "prescribed";
          r.law        = rigid.text("contact law");
          r.stiffness  = rigid.real("stiffness");
          prm.leave_subsection();
          if (!r.prescribed)
            require_positive(file, section + "/mass", r.mass);
          if (r.law == "quadratic" && !(r.stiffness > 0))
            throw InputError(file, section + "/stiffness", "the quadratic law needs a positive stiffness");
          in.rigid_bodies.push_back(r);
        }
      for (const auto &n : names.particle_sets)
        {
          const std::string section = "Particle set " + n;
          ParticleSetInput  c;
          c.name = n;
          prm.enter_subsection(section);
          const Keys set{prm, file, section};
          c.region     = read_shape(set, dim);
          c.type       = set.text("type");
          c.components = read_components(set.text("components"), file, section + "/components", dim);
          c.value      = zero_if_empty(set.text("value"), dim);
          prm.leave_subsection();
          require_expressions(file, section + "/value", c.value, dim);
          in.particle_sets.push_back(c);
        }

      for (const auto &n : names.pre_cracks)
        {
          const std::string section = "Pre-crack " + n;
          PreCrackInput     c;
          c.name = n;
          prm.enter_subsection(section);
          const Keys crack{prm, file, section};
          const auto pieces = dealii::Utilities::split_string_list(crack.text("points"), ';');
          for (std::size_t k = 0; k < pieces.size(); ++k)
            {
              std::vector<double> x;
              for (const auto &v : dealii::Utilities::split_string_list(pieces[k], ','))
                x.push_back(to_double(v, file, crack.key("points")));
              if (x.size() != dim)
                throw InputError(file, crack.key("points"),
                                 "point " + std::to_string(k + 1) + " has " + std::to_string(x.size()) +
                                   " coordinates, expected " + std::to_string(dim) + " ('x, y" +
                                   (dim == 3 ? ", z'" : "'") + ", points separated by ';')");
              std::array<double, 3> p{{0, 0, 0}};
              std::copy(x.begin(), x.end(), p.begin());
              c.points.push_back(p);
            }
          if (c.points.size() < dim)
            throw InputError(file, crack.key("points"),
                             dim == 2 ? "expected at least 2 points (a segment), separated by ';'" :
                                        "expected at least 3 coplanar points (a polygon), separated by ';'");
          for (const auto &b : dealii::Utilities::split_string_list(crack.text("bodies"), ','))
            {
              if (std::none_of(in.bodies.begin(), in.bodies.end(), [&](const BodyInput &body) { return body.name == b; }))
                throw InputError(file, crack.key("bodies"), "no 'Body " + b + "' subsection");
              c.bodies.push_back(b);
            }
          prm.leave_subsection();
          in.pre_cracks.push_back(c);
        }

      prm.enter_subsection("Coupling");
      const Keys coupling{prm, file, "Coupling"};
      if (in.model == "coupled") // the default box is empty: validated only where it is used
        {
          if (coupling.text("shape") == "material")
            {
              in.coupling.core.kind    = "material";
              in.coupling.material_ids = coupling.ids("material ids", int_max);
              if (in.coupling.material_ids.empty())
                throw InputError(file, "Coupling/material ids", "shape = material needs at least one material id");
            }
          else
            in.coupling.core = read_shape(coupling, dim);
        }
      in.coupling.layer_width = coupling.real("layer width");
      in.coupling.profile     = coupling.text("profile");
      in.coupling.consistent  = coupling.flag("consistent weights");
      in.coupling.partition_by_work = coupling.flag("partition by work");
      {
        auto &a             = in.coupling.adaptivity;
        a.enabled           = coupling.flag("adaptivity");
        a.interval          = static_cast<unsigned int>(coupling.integer("adaptivity interval", 1, 1000000000));
        a.tension_fraction  = coupling.real("adaptivity tension fraction");
        a.strength_fraction = coupling.real("adaptivity strength fraction");
        a.stress            = coupling.real("adaptivity stress");
        a.damage_distance   = coupling.real("adaptivity damage distance");
        a.refinement        = coupling.flag("adaptivity refinement");
        if (const std::string size = coupling.text("adaptivity cell size"); size != "auto")
          {
            const double h = to_double(size, file, "Coupling/adaptivity cell size");
            if (!(h > 0))
              throw InputError(file, "Coupling/adaptivity cell size", "expected auto or a length above 0 m, got " + size);
            a.cell_size = h;
          }
        a.rebalance         = coupling.real("adaptivity rebalance");
        if (a.rebalance > 0 && a.rebalance < 1)
          throw InputError(file, "Coupling/adaptivity rebalance",
                           "expected 0 (never) or a work spread of at least 1 (largest over mean rank work), got " +
                             coupling.text("adaptivity rebalance"));
        const std::string margin = coupling.text("adaptivity margin");
        if (margin != "auto")
          {
            const double m = to_double(margin, file, "Coupling/adaptivity margin");
            if (!(m >= 0))
              throw InputError(file, "Coupling/adaptivity margin", "expected auto or a length of at least 0 m, got " + margin);
            a.margin = m;
          }
        if (a.enabled && in.model == "coupled" && a.tension_fraction == 0 && a.strength_fraction == 0 &&
            a.stress == 0 && a.damage_distance == 0)
          throw InputError(file, "Coupling/adaptivity",
                           "adaptivity = true with every criterion off (tension fraction, strength fraction, "
                           "stress, damage distance all 0): nothing could make the core grow");
      }
      prm.leave_subsection();

      if (in.model == "fe" && (!in.bodies.empty() || !in.rigid_bodies.empty() || !in.particle_sets.empty()))
        throw InputError(file, "Problem/model", "'Body', 'Rigid body' and 'Particle set' subsections need model = pd "
                                                "or coupled");
      if (in.model == "fe" && !in.pre_cracks.empty())
        throw InputError(file, "Pre-crack " + in.pre_cracks.front().name,
                         "pre-cracks cut peridynamic bonds: they need model = pd or coupled");
      if (in.model == "coupled")
        {
          if (!in.particle_sets.empty())
            throw InputError(file, "Particle set " + in.particle_sets.front().name,
                             "particle sets need model = pd (in a coupled run the target's conditions are the "
                             "mesh boundaries')");
          for (const auto &b : in.bodies)
            if (b.shape.kind == "mesh")
              throw InputError(file, "Body " + b.name + "/shape",
                               "in a coupled run the mesh is the target; a projectile body is a box, cylinder or "
                               "sphere");
        }
      if (in.model == "fe")
        return;
      require_positive(file, "Peridynamics/lattice spacing", pd.lattice_spacing);
      if ((pd.horizon > 0) == (pd.horizon_factor > 0))
        throw InputError(file, "Peridynamics/horizon", "give either 'horizon' or 'horizon factor' (not both)");
      if (in.model == "coupled")
        {
          if (in.coupling.layer_width < 2)
            throw InputError(file, "Coupling/layer width",
                             "expected at least 2 horizons (so that no bond reaches across the layer), got " +
                               number_text(in.coupling.layer_width));
          if (dim == 2 && pd.thickness != 1)
            throw InputError(file, "Peridynamics/thickness",
                             "a 2D coupled run is per unit thickness, as the elements: expected 1");
          if (in.fe_degree != 1)
            throw InputError(file, "Finite elements/degree",
                             "model = coupled ties particles with Q1 shape functions: expected 1");
          if (pd.lattice != "centred")
            throw InputError(file, "Peridynamics/lattice", "model = coupled fills mesh cells: expected centred");
          return;
        }
      if (in.bodies.empty())
        throw InputError(file, "", "model = pd needs at least one 'Body <name>' subsection");
      for (const auto &b : in.bodies)
        if (b.shape.kind != "mesh" && std::none_of(in.materials.begin(), in.materials.end(),
                         [&](const MaterialInput &m) { return m.id == b.material_id; }))
          throw InputError(file, "Body " + b.name + "/material id",
                           "no 'Material " + std::to_string(b.material_id) + "' subsection");
    }

    /// Two subsections whose names differ but whose ids agree ("Material 1", "Material 01").
    template <typename T>
    void
    require_distinct_ids(const std::string &file, const std::string &kind, const std::vector<T> &items,
                         const std::vector<std::string> &names)
    {
      std::map<unsigned int, std::size_t> first;
      for (std::size_t i = 0; i < items.size(); ++i)
        if (const auto [at, fresh] = first.emplace(items[i].id, i); !fresh)
          throw InputError(file, kind + " " + names[i],
                           "the same id as subsection '" + kind + " " + names[at->second] + "'; give each id once");
    }

    Input
    read_parsed(ParameterHandler &prm, const SectionNames &names, Input in)
    {
      const std::string &file    = in.file;
      constexpr long long int_max = std::numeric_limits<int>::max();
      prm.enter_subsection("Problem");
      const Keys problem{prm, file, "Problem"};
      in.dimension = static_cast<unsigned int>(problem.integer("dimension", 2, 3));
      in.plane_stress = problem.text("2D model") == "plane stress";
      if (in.plane_stress && in.dimension != 2)
        throw InputError(file, "Problem/2D model", "plane stress needs dimension = 2 (this run is 3D)");
      in.end_time  = problem.real("end time");
      in.title     = problem.text("title");
      in.model     = problem.text("model");
      prm.leave_subsection();
      const unsigned int dim = in.dimension;

      prm.enter_subsection("Mesh");
      const Keys mesh{prm, file, "Mesh"};
      MeshInput &m          = in.mesh;
      m.source              = mesh.text("source");
      m.file                = mesh.text("file");
      m.length_scale        = mesh.real("length scale");
      m.lower_corner        = mesh.reals("lower corner");
      if (m.lower_corner.empty())
        m.lower_corner.assign(dim, 0.0);
      m.upper_corner        = mesh.reals("upper corner");
      m.subdivisions        = mesh.ids("subdivisions", int_max);
      m.plate_size          = mesh.reals("plate size");
      m.cell_size           = mesh.real("cell size");
      m.radius              = mesh.real("radius");
      m.length              = mesh.real("length");
      m.material_id         = static_cast<unsigned int>(mesh.integer("material id", 0, 65535));
      m.global_refinements  = static_cast<unsigned int>(mesh.integer("global refinements", 0, 12));
      m.local_refinements   = static_cast<unsigned int>(mesh.integer("local refinements", 0, 12));
      m.refine_material_ids = mesh.ids("refine material ids", 65535);
      m.refine_box_lower    = mesh.reals("refine box lower");
      m.refine_box_upper    = mesh.reals("refine box upper");
      prm.leave_subsection();

      // A pd run uses the Mesh section only for bodies of shape mesh: otherwise its keys (and
      // their 3-value defaults in a 2D run) are not checked.
      bool mesh_used = in.model != "pd";
      for (const auto &n : names.bodies)
        {
          prm.enter_subsection("Body " + n);
          mesh_used = mesh_used || prm.get("shape") == "mesh";
          prm.leave_subsection();
        }
      const std::string source = mesh_used ? m.source : "unused";
      if (source == "box")
        {
          check_length(file, "Mesh/lower corner", m.lower_corner.size(), dim);
          check_length(file, "Mesh/upper corner", m.upper_corner.size(), dim);
          check_length(file, "Mesh/subdivisions", m.subdivisions.size(), dim);
          for (unsigned int d = 0; d < dim; ++d)
            if (!(m.upper_corner[d] > m.lower_corner[d]))
              throw InputError(file, "Mesh/upper corner",
                               "expected every coordinate above the lower corner's");
          for (const auto n : m.subdivisions)
            if (n == 0)
              throw InputError(file, "Mesh/subdivisions", "expected at least 1 cell in each direction");
        }
      else if (source == "plate")
        {
          check_length(file, "Mesh/plate size", m.plate_size.size(), dim);
          for (const double s : m.plate_size)
            require_positive(file, "Mesh/plate size", s);
          require_positive(file, "Mesh/cell size", m.cell_size);
        }
      else if (source == "cylinder")
        {
          if (dim != 3)
            throw InputError(file, "Mesh/source", "the cylinder generator needs dimension = 3");
          require_positive(file, "Mesh/radius", m.radius);
          require_positive(file, "Mesh/length", m.length);
          require_positive(file, "Mesh/cell size", m.cell_size);
        }
      else if (source == "gmsh" && m.file.empty())
        throw InputError(file, "Mesh/file", "source = gmsh needs a mesh file name");
      if (mesh_used && (!m.refine_box_lower.empty() || !m.refine_box_upper.empty()))
        {
          check_length(file, "Mesh/refine box lower", m.refine_box_lower.size(), dim);
          check_length(file, "Mesh/refine box upper", m.refine_box_upper.size(), dim);
        }
      if (m.local_refinements > 0 && m.refine_material_ids.empty() && m.refine_box_lower.empty())
        throw InputError(file, "Mesh/local refinements",
                         "local refinement needs 'refine material ids' or 'refine box lower/upper'");

      prm.enter_subsection("Finite elements");
      const Keys fe{prm, file, "Finite elements"};
      in.fe_degree   = static_cast<unsigned int>(fe.integer("degree", 1, 2));
      in.fe_operator = fe.text("operator");
      if (in.fe_operator == "auto")
        in.fe_operator = in.fe_degree == 1 ? "assembled" : "matrix-free";
      prm.leave_subsection();

      prm.enter_subsection("Time");
      const Keys time{prm, file, "Time"};
      in.safety_factor = time.real("safety factor");
      in.time_step     = time.real("time step");
      in.max_steps     = static_cast<unsigned long>(time.integer("max steps", 0, int_max));
      prm.leave_subsection();
      require_positive(file, "Time/safety factor", in.safety_factor);

      prm.enter_subsection("Output");
      const Keys output{prm, file, "Output"};
      in.output_folder    = output.text("folder");
      in.output_interval  = output.real("interval");
      in.history_interval = output.real("history interval");
      in.write_vtu        = output.flag("write vtu");
      in.checkpoint_interval      = output.real("checkpoint interval");
      in.checkpoint_wall_interval = output.real("checkpoint wall interval");
      prm.leave_subsection();
      if (in.output_folder.empty())
        in.output_folder = "output/" + in.base_name;

      // The pd model has no mesh boundary and records no probes: such subsections would be
      // silently ignored (src/app/pd_model.cc).
      if (in.model == "pd" && !names.boundaries.empty())
        throw InputError(file, "Boundary " + names.boundaries.front(),
                         "model = pd has no mesh boundary, so this condition would be ignored; fix or move "
                         "particles with a 'Particle set <name>' subsection (type fixed, velocity or "
                         "initial-velocity)");
      if (in.model == "pd" && !names.probes.empty())
        throw InputError(file, "Probe " + names.probes.front(),
                         "model = pd records no probes (probes.csv comes from the mesh of fe and coupled runs); "
                         "bodies.csv has each body's centre of mass, mean velocity and force");

      for (const auto &n : names.materials)
        in.materials.push_back(read_material(prm, file, n, dim));
      require_distinct_ids(file, "Material", in.materials, names.materials);
      for (const auto &n : names.boundaries)
        in.boundaries.push_back(read_boundary(prm, file, n, dim));
      require_distinct_ids(file, "Boundary", in.boundaries, names.boundaries);
      for (const auto &n : names.probes)
        {
          ProbeInput p;
          p.name = n;
          prm.enter_subsection("Probe " + n);
          p.location = point(Keys{prm, file, "Probe " + n}, "location", dim);
          prm.leave_subsection();
          in.probes.push_back(p);
        }
      if (in.materials.empty())
        throw InputError(file, "", "no 'Material <id>' subsection: every material id of the "
                                   "mesh needs its elastic constants");
      if (in.model == "fe")
        for (const auto &mat : in.materials)
          if (mat.model != "elastic")
            throw InputError(file, "Material " + std::to_string(mat.id) + "/model",
                             "the FE far field is linear elastic: model = " + mat.model +
                               " needs Problem/model = pd or coupled (where the elements take the law's reference "
                               "elastic constants and the core the law)");
      read_peridynamics(prm, names, in);

      std::ostringstream echo;
      prm.print_parameters(echo, ParameterHandler::PRM);
      in.parameters_prm = echo.str();
      return in;
    }

    std::string
    folder_of(const std::string &file)
    {
      const auto slash = file.find_last_of('/');
      return slash == std::string::npos ? "." : slash == 0 ? "/" : file.substr(0, slash);
    }

    /// The statements of an input (.prm text, or JSON converted to it), checked (PrmScanner).
    PrmText
    checked_prm(const std::string &text, const std::string &file, const bool json)
    {
      if (text.size() > max_input_bytes)
        throw InputError(file, "", "more than " + std::to_string(max_input_bytes >> 20) +
                                     " MiB of input: not an input deck");
      return PrmScanner(file, json).run(json ? json_as_prm(text, file) : text, folder_of(file));
    }

    Input
    parse_text(const std::string &text, const std::string &file, const bool json)
    {
      const PrmText    checked = checked_prm(text, file, json);
      ParameterHandler prm;
      declare_all(prm, checked.names);
      try
        {
          std::istringstream in(checked.text);
          prm.parse_input(in, file, "", false);
        }
      catch (const dealii::ExceptionBase &e)
        {
          std::ostringstream info;
          e.print_info(info);
          std::string message = relocate(squeeze(info.str()), file, checked.origins, json);
          if (message.size() > 2000)
            message = message.substr(0, 2000) + "...";
          throw InputError(file, "", message);
        }
      catch (const std::exception &e)
        {
          throw InputError(file, "", squeeze(e.what()));
        }

      Input input;
      input.file                = file;
      input.folder              = folder_of(file);
      const auto slash          = file.find_last_of('/');
      const std::string name    = slash == std::string::npos ? file : file.substr(slash + 1);
      input.base_name           = name.substr(0, name.find_last_of('.'));
      return read_parsed(prm, checked.names, input);
    }

    bool
    ends_with(const std::string &s, const std::string &suffix)
    {
      return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
    }

    /// ParameterHandler writes mangled names in JSON (non-alphanumerics as _XX hex).
    std::string
    demangle(const std::string &s)
    {
      std::string out;
      for (std::size_t i = 0; i < s.size(); ++i)
        if (s[i] == '_' && i + 2 < s.size() + 0 && std::isxdigit(static_cast<unsigned char>(s[i + 1])) &&
            std::isxdigit(static_cast<unsigned char>(s[i + 2])))
          {
            out += static_cast<char>(std::stoi(s.substr(i + 1, 2), nullptr, 16));
            i += 2;
          }
        else
          out += s[i];
      return out;
    }

    void
    markdown_section(std::ostream &out, const boost::property_tree::ptree &tree,
                     const std::string &path)
    {
      bool header = false;
      for (const auto &child : tree)
        if (child.second.count("default_value") > 0)
          {
            if (!header)
              {
                out << "\n## `" << path << "`\n\n| key | default | allowed | description |\n"
                    << "|---|---|---|---|\n";
                header = true;
              }
            std::string help = child.second.get<std::string>("documentation", "");
            std::replace(help.begin(), help.end(), '|', '/');
            std::string allowed = child.second.get<std::string>("pattern_description", "");
            std::replace(allowed.begin(), allowed.end(), '|', '/');
            out << "| `" << demangle(child.first) << "` | `"
                << child.second.get<std::string>("default_value", "") << "` | " << allowed
                << " | " << help << " |\n";
          }
      for (const auto &child : tree)
        if (child.second.count("default_value") == 0 && !child.second.empty())
          markdown_section(out, child.second,
                           path.empty() ? demangle(child.first) : path + "/" + demangle(child.first));
    }
  } // namespace

  std::vector<std::string>
  split_expressions(const std::string &text)
  {
    return dealii::Utilities::split_string_list(text, ';');
  }

  Input
  read_input(const std::string &file)
  {
    const bool json = ends_with(file, ".json");
    if (!json && !ends_with(file, ".prm"))
      throw InputError(file, "", "expected an input file ending in .prm or .json");
    std::error_code ec;
    if (!std::filesystem::exists(file, ec))
      throw InputError(file, "", "the input file does not exist");
    if (!std::filesystem::is_regular_file(file, ec))
      throw InputError(file, "", "the input path is not a regular file");
    if (std::filesystem::file_size(file, ec) > max_input_bytes)
      throw InputError(file, "", "larger than " + std::to_string(max_input_bytes >> 20) +
                                   " MiB: not an input deck");
    std::ifstream in(file);
    if (!in)
      throw InputError(file, "", "cannot open the input file (unreadable)");
    std::stringstream text;
    text << in.rdbuf();
    if (in.bad())
      throw InputError(file, "", "cannot read the input file");
    return parse_text(text.str(), file, json);
  }

  Input
  read_input_from_string(const std::string &text, const std::string &name)
  {
    return parse_text(text, name, ends_with(name, ".json"));
  }

  std::string
  resolved_prm(const std::string &file)
  {
    std::ifstream in(file);
    if (!in)
      throw InputError(file, "", "cannot open the input file");
    std::stringstream text;
    text << in.rdbuf();
    return checked_prm(text.str(), file, false).text;
  }

  std::string
  parameter_reference(const std::string &format)
  {
    SectionNames examples;
    examples.materials  = {"<id>"};
    examples.boundaries = {"<id>"};
    examples.probes     = {"<name>"};
    examples.bodies        = {"<name>"};
    examples.rigid_bodies  = {"<name>"};
    examples.particle_sets = {"<name>"};
    examples.pre_cracks    = {"<name>"};
    ParameterHandler prm;
    declare_all(prm, examples);
    return describe_parameters(prm, format, "Input reference",
                               "Generated by `shard print-parameters --format markdown`; do not edit by hand.\n"
                               "An input file is a deal.II parameter file (`.prm`) or the same keys as JSON. "
                               "Units are SI. `Material <id>` and `Boundary <id>` may appear once per material "
                               "or boundary id of the mesh, `Probe <name>` once per probe; `Body <name>`, "
                               "`Rigid body <name>` and `Particle set <name>` (peridynamic runs, Problem/model = pd) "
                               "once per body, rigid body and particle condition, `Pre-crack <name>` once per notch (pd and coupled); "
                               "`Boundary` and `Probe` need the mesh "
                               "(model fe or coupled). Every key and every subsection is given at most once. A `.prm` "
                               "file may `include <file>` another (a relative name is resolved against the including "
                               "file's folder; at most 8 files deep, no cycles). In JSON a list is one string "
                               "(\"1, 0.1, 0.1\"), and names and values hold no '#' or line break.");
  }

  std::string
  describe_parameters(const ParameterHandler &prm, const std::string &format, const std::string &title,
                      const std::string &introduction)
  {
    std::ostringstream out;
    if (format == "prm")
      prm.print_parameters(out, ParameterHandler::PRM);
    else if (format == "json")
      prm.print_parameters(out, ParameterHandler::JSON);
    else if (format == "markdown")
      {
        std::ostringstream json;
        prm.print_parameters(json, ParameterHandler::JSON);
        boost::property_tree::ptree tree;
        std::istringstream          in(json.str());
        boost::property_tree::read_json(in, tree);
        out << "# " << title << "\n\n" << introduction << "\n";
        markdown_section(out, tree, "");
      }
    else
      throw InputError("", "--format", "expected prm, json or markdown, got '" + format + "'");
    return out.str();
  }
} // namespace shard::io
