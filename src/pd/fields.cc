#include <shard/pd/fields.h>

#include <cstring>
#include <type_traits>
#include <sstream>
#include <stdexcept>

namespace shard::pd
{
  const char *
  role_name(const FieldRole role)
  {
    switch (role)
      {
        case FieldRole::state:
          return "state";
        case FieldRole::reference:
          return "reference";
        case FieldRole::derived:
          return "derived";
        case FieldRole::scratch:
          return "scratch";
      }
    return "?";
  }

  // A registered field: planes of `per_plane` interleaved components each (one plane for an
  // interleaved field, three for a per-component one).
  struct ParticleFields::Column
  {
    std::string   name;
    FieldRole     role       = FieldRole::state;
    unsigned int  components = 1;
    std::uint32_t groups     = 0; ///< bit g: carried by HaloGroup g
    virtual bool  viewable() const                                       = 0;
    virtual void  views(std::vector<FieldView> &out) const               = 0;
    virtual ~Column()                                                   = default;
    virtual std::size_t value_bytes() const                             = 0;
    virtual void        resize(std::size_t n)                           = 0;
    virtual void        clear()                                         = 0;
    virtual void        permute(const std::vector<std::size_t> &order) = 0;
    virtual void        pack(std::size_t i, std::vector<char> &out) const = 0;
    virtual const char *unpack(std::size_t i, const char *in)           = 0;
  };

  template <typename T>
  struct ParticleFields::TypedColumn : ParticleFields::Column
  {
    std::vector<std::vector<T> *> planes;
    unsigned int                  per_plane = 1;
    T                             initial{};

    std::size_t value_bytes() const override { return sizeof(T); }
    bool viewable() const override { return std::is_same_v<T, double> || std::is_same_v<T, std::uint8_t>; }
    void
    views(std::vector<FieldView> &out) const override
    {
      for (auto *plane : planes)
        {
          FieldView v;
          v.stride = per_plane;
          if constexpr (std::is_same_v<T, double>)
            v.values = plane->data();
          else if constexpr (std::is_same_v<T, std::uint8_t>)
            v.bytes = plane->data();
          out.push_back(v);
        }
    }
    void
    resize(const std::size_t n) override
    {
      for (auto *plane : planes)
        plane->resize(n * per_plane, initial);
    }
    void
    clear() override
    {
      for (auto *plane : planes)
        plane->clear();
    }
    void
    permute(const std::vector<std::size_t> &order) override
    {
      std::vector<T> out;
      for (auto *plane : planes)
        {
          out.resize(order.size() * per_plane);
          for (std::size_t k = 0; k < order.size(); ++k)
            for (unsigned int c = 0; c < per_plane; ++c)
              out[k * per_plane + c] = (*plane)[order[k] * per_plane + c];
          plane->swap(out);
        }
    }
    void
    pack(const std::size_t i, std::vector<char> &out) const override
    {
      for (const auto *plane : planes)
        {
          const auto *first = reinterpret_cast<const char *>(plane->data() + i * per_plane);
          out.insert(out.end(), first, first + per_plane * sizeof(T));
        }
    }
    const char *
    unpack(const std::size_t i, const char *in) override
    {
      for (auto *plane : planes)
        {
          std::memcpy(plane->data() + i * per_plane, in, per_plane * sizeof(T));
          in += per_plane * sizeof(T);
        }
      return in;
    }
  };

  ParticleFields::ParticleFields()  = default;
  ParticleFields::~ParticleFields() = default;

  void
  ParticleFields::insert(std::unique_ptr<Column> column)
  {
    if (has(column->name))
      throw std::logic_error("particle field '" + column->name + "' declared twice");
    if (column->components == 0)
      throw std::logic_error("particle field '" + column->name + "' has no component");
    columns.push_back(std::move(column));
  }

  template <typename T>
  void
  ParticleFields::add(const std::string &name, std::vector<T> &data, const unsigned int components, const FieldRole role,
                      const double initial)
  {
    auto column        = std::make_unique<TypedColumn<T>>();
    column->name       = name;
    column->role       = role;
    column->components = components;
    column->per_plane  = components;
    column->planes     = {&data};
    column->initial    = static_cast<T>(initial);
    insert(std::move(column));
  }

  template <typename T>
  void
  ParticleFields::add(const std::string &name, std::array<std::vector<T>, 3> &data, const FieldRole role,
                      const double initial)
  {
    auto column        = std::make_unique<TypedColumn<T>>();
    column->name       = name;
    column->role       = role;
    column->components = 3;
    column->per_plane  = 1;
    column->planes     = {&data[0], &data[1], &data[2]};
    column->initial    = static_cast<T>(initial);
    insert(std::move(column));
  }

  std::size_t
  ParticleFields::n_fields() const
  {
    return columns.size();
  }
  std::string
  ParticleFields::name(const std::size_t k) const
  {
    return columns.at(k)->name;
  }
  FieldRole
  ParticleFields::role(const std::size_t k) const
  {
    return columns.at(k)->role;
  }
  unsigned int
  ParticleFields::components(const std::size_t k) const
  {
    return columns.at(k)->components;
  }
  std::size_t
  ParticleFields::value_bytes(const std::size_t k) const
  {
    return columns.at(k)->value_bytes();
  }
  bool
  ParticleFields::has(const std::string &name) const
  {
    for (const auto &c : columns)
      if (c->name == name)
        return true;
    return false;
  }

  void
  ParticleFields::resize(const std::size_t n)
  {
    for (auto &c : columns)
      c->resize(n);
  }

  void
  ParticleFields::carry(const std::string &name, const HaloGroup group)
  {
    for (auto &c : columns)
      if (c->name == name)
        {
          if (!c->viewable())
            throw std::logic_error("particle field '" + name + "': the halo carries doubles and bytes only");
          c->groups |= 1u << static_cast<unsigned>(group);
          return;
        }
    throw std::logic_error("particle field '" + name + "' is not declared, so the halo cannot carry it");
  }

  std::vector<FieldView>
  ParticleFields::group(const HaloGroup group) const
  {
    std::vector<FieldView> out;
    for (const auto &c : columns)
      if (c->groups & (1u << static_cast<unsigned>(group)))
        c->views(out);
    return out;
  }

  void
  ParticleFields::reset(const std::size_t n)
  {
    for (auto &c : columns)
      {
        if (c->role != FieldRole::reference)
          c->clear();
        c->resize(n);
      }
  }

  void
  ParticleFields::permute(const std::vector<std::size_t> &order)
  {
    for (auto &c : columns)
      c->permute(order);
  }

  std::size_t
  ParticleFields::record_bytes(const FieldRole role) const
  {
    std::size_t bytes = 0;
    for (const auto &c : columns)
      if (c->role == role)
        bytes += c->components * c->value_bytes();
    return bytes;
  }

  void
  ParticleFields::pack(const FieldRole role, const std::size_t i, std::vector<char> &out) const
  {
    for (const auto &c : columns)
      if (c->role == role)
        c->pack(i, out);
  }

  const char *
  ParticleFields::unpack(const FieldRole role, const std::size_t i, const char *in)
  {
    for (auto &c : columns)
      if (c->role == role)
        in = c->unpack(i, in);
    return in;
  }

  std::string
  ParticleFields::layout(const FieldRole role) const
  {
    std::ostringstream out;
    bool               first = true;
    for (const auto &c : columns)
      if (c->role == role)
        {
          out << (first ? "" : ",") << c->name << ':' << c->components << ':' << c->value_bytes();
          first = false;
        }
    return out.str();
  }

  std::size_t
  ParticleFields::bytes_per_particle() const
  {
    std::size_t bytes = 0;
    for (const auto &c : columns)
      bytes += c->components * c->value_bytes();
    return bytes;
  }

#define SHARD_FIELD_TYPE(T)                                                                                       \
  template void ParticleFields::add<T>(const std::string &, std::vector<T> &, unsigned int, FieldRole, double);    \
  template void ParticleFields::add<T>(const std::string &, std::array<std::vector<T>, 3> &, FieldRole, double);
  SHARD_FIELD_TYPE(double)
  SHARD_FIELD_TYPE(int)
  SHARD_FIELD_TYPE(std::int64_t)
  SHARD_FIELD_TYPE(std::uint8_t)
  SHARD_FIELD_TYPE(std::uint16_t)
#undef SHARD_FIELD_TYPE
} // namespace shard::pd
