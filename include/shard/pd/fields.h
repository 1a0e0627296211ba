// The registry of per-particle fields (docs/architecture.md, "Adding a particle field"). Every
// per-particle array of the peridynamic system is declared here once, with its name, its
// number of components and its role; resizing, permuting, packing one particle's record (for
// a checkpoint, later for migration) and the memory report follow from the declarations
// instead of from a field list written at each site. Modelled on LAMMPS's AtomVec tables
// (field names resolved to arrays, one generic grow / pack_exchange / pack_restart loop).
//
// The registry does not own the arrays: they stay plain std::vector members of their system
// (structure of arrays, so the hot loops are unchanged); the registry holds references to
// them, so a registered vector must outlive the registry and never be replaced by another
// object (assign, resize and swap of its contents are fine).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace shard::pd
{
  enum class FieldRole : std::uint8_t
  {
    state,     ///< history: saved by a checkpoint and carried by migration
    reference, ///< set-up data (positions, volumes, ids): rebuilt from the input, migrates
    derived,   ///< recomputed from state and reference fields by a named set-up step
    scratch    ///< valid within a step only
  };
  const char *role_name(FieldRole role);

  /// The halo's exchange groups: the fields the ghosts need at one point of the step.
  enum class HaloGroup : std::uint8_t
  {
    motion,     ///< after the drift: u, v
    kinematics, ///< after the correspondence kinematics: F, A, the law's damage, fragment flags
    bonds       ///< after a bond-based force pass: its fields (PMB: s0)
  };

  /// One array of a field as the halo exchanges it: `stride` doubles or bytes per particle.
  struct FieldView
  {
    double       *values = nullptr;
    std::uint8_t *bytes  = nullptr;
    unsigned int  stride = 1;
  };

  class ParticleFields
  {
  public:
    ParticleFields();
    ~ParticleFields();
    ParticleFields(const ParticleFields &)            = delete;
    ParticleFields &operator=(const ParticleFields &) = delete;

    /// Declare `data` as field `name`: `components` values per particle, interleaved (particle i
    /// holds data[i * components + c]), `initial` the value of a new particle. Throws
    /// std::logic_error on a repeated name or zero components.
    template <typename T>
    void add(const std::string &name, std::vector<T> &data, unsigned int components, FieldRole role,
             double initial = 0);
    /// A field stored as one array per component (u, v, a of the system: data[c][i]).
    template <typename T>
    void add(const std::string &name, std::array<std::vector<T>, 3> &data, FieldRole role, double initial = 0);

    /// The field `name` travels with the halo exchange `group` (a field of doubles or bytes;
    /// std::logic_error otherwise or for an unknown name).
    void carry(const std::string &name, HaloGroup group);
    /// Views of the arrays of the fields of `group`, in declaration order (valid until the next
    /// resize or reset).
    std::vector<FieldView> group(HaloGroup group) const;

    std::size_t  n_fields() const;
    std::string  name(std::size_t k) const;
    FieldRole    role(std::size_t k) const;
    unsigned int components(std::size_t k) const;
    std::size_t  value_bytes(std::size_t k) const; ///< bytes of one component
    bool         has(const std::string &name) const;

    /// Every field to n particles: the values of particles below min(n, old size) are kept, new
    /// ones get their field's initial value.
    void resize(std::size_t n);
    /// n particles with every field but the reference ones at its initial value (a new layout:
    /// the reference fields, set by the caller, are only sized to n).
    void reset(std::size_t n);
    /// Particles reordered: particle k of the result is particle order[k] before.
    void permute(const std::vector<std::size_t> &order);

    /// Bytes of one particle's record of the fields of `role` (in declaration order).
    std::size_t record_bytes(FieldRole role) const;
    /// Append particle i's values of the fields of `role` to `out` / read them from `in`
    /// (record_bytes(role) bytes; returns the position after them).
    void        pack(FieldRole role, std::size_t i, std::vector<char> &out) const;
    const char *unpack(FieldRole role, std::size_t i, const char *in);

    /// "name:components:bytes" of the fields of `role`, comma separated: a checkpoint stores it
    /// and refuses a file whose layout differs.
    std::string layout(FieldRole role) const;
    /// Bytes per particle of all registered fields (the memory report).
    std::size_t bytes_per_particle() const;

  private:
    struct Column;
    template <typename T>
    struct TypedColumn;
    std::vector<std::unique_ptr<Column>> columns;
    void                                 insert(std::unique_ptr<Column> column);
  };
} // namespace shard::pd
