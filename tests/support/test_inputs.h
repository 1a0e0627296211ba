// Input decks for tests, built as .prm text so every test goes through the same parser as a user.
#pragma once

#include <shard/io/input.h>

#include <sstream>
#include <string>

namespace shard::testing
{
  /// A steel material block (E = 200 GPa, nu = 0.3, rho = 7850).
  inline std::string
  steel(const unsigned int id = 1, const std::string &initial_velocity = "")
  {
    std::ostringstream s;
    s << "subsection Material " << id << "\n  set density = 7850\n  set Young's modulus = 200e9\n"
      << "  set Poisson ratio = 0.3\n";
    if (!initial_velocity.empty())
      s << "  set initial velocity = " << initial_velocity << "\n";
    s << "end\n";
    return s.str();
  }

  inline std::string
  boundary(const unsigned int id, const std::string &type, const std::string &components = "",
           const std::string &value = "")
  {
    std::ostringstream s;
    s << "subsection Boundary " << id << "\n  set type = " << type << "\n";
    if (!components.empty())
      s << "  set components = " << components << "\n";
    if (!value.empty())
      s << "  set value = " << value << "\n";
    s << "end\n";
    return s.str();
  }

  /// Problem, mesh (box) and numerics sections.
  inline std::string
  box(const unsigned int dim, const std::string &upper, const std::string &subdivisions, const double end_time,
      const unsigned int degree = 1, const std::string &op = "matrix-free", const double safety = 0.5,
      const std::string &extra_mesh = "")
  {
    std::ostringstream s;
    s << "subsection Problem\n  set dimension = " << dim << "\n  set end time = " << end_time << "\nend\n"
      << "subsection Mesh\n  set source = box\n  set lower corner = " << (dim == 2 ? "0, 0" : "0, 0, 0")
      << "\n  set upper corner = " << upper << "\n  set subdivisions = " << subdivisions << "\n"
      << extra_mesh << "end\n"
      << "subsection Finite elements\n  set degree = " << degree << "\n  set operator = " << op << "\nend\n"
      << "subsection Time\n  set safety factor = " << safety << "\nend\n"
      << "subsection Output\n  set write vtu = false\nend\n";
    return s.str();
  }

  inline io::Input
  parse(const std::string &text)
  {
    return io::read_input_from_string(text, "test.prm");
  }
} // namespace shard::testing
