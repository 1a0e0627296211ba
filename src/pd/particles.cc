#include <shard/pd/particles.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

namespace shard::pd
{
  std::size_t
  Particles::add(const Eigen::Vector3d &r, const double V, const int b, const int m)
  {
    x.push_back(r[0]);
    y.push_back(r[1]);
    z.push_back(r[2]);
    volume.push_back(V);
    body.push_back(b);
    material.push_back(m);
    return x.size() - 1;
  }

  void
  Particles::permute(const std::vector<std::size_t> &order)
  {
    if (order.size() != size())
      throw std::invalid_argument("Particles::permute: the order must name every particle once");
    auto apply = [&order](auto &field) {
      auto copy = field;
      for (std::size_t k = 0; k < order.size(); ++k)
        field[k] = copy[order[k]];
    };
    apply(x), apply(y), apply(z), apply(volume), apply(body), apply(material);
  }

  namespace
  {
    void
    require_spacing(const double dx)
    {
      if (!(dx > 0 && std::isfinite(dx)))
        throw std::invalid_argument("the lattice spacing dx must be positive");
    }

    /// Lattice points of spacing dx in the bounding box [lower, upper] that pass `inside`,
    /// with their volumes scaled so that they sum to `exact_volume`.
    template <typename Inside>
    std::size_t
    fill_shape(Particles &p, const Eigen::Vector3d &lower, const Eigen::Vector3d &upper, const double dx,
               const double exact_volume, const int body, const int material, const Inside &inside)
    {
      require_spacing(dx);
      const std::size_t first = p.size();
      Eigen::Vector3i   n;
      for (int d = 0; d < 3; ++d)
        n[d] = static_cast<int>(std::ceil((upper[d] - lower[d]) / dx - 1e-9));
      for (int k = 0; k < n[2]; ++k)
        for (int j = 0; j < n[1]; ++j)
          for (int i = 0; i < n[0]; ++i)
            {
              const Eigen::Vector3d r = lower + dx * Eigen::Vector3d(i + 0.5, j + 0.5, k + 0.5);
              if (inside(r))
                p.add(r, 0.0, body, material);
            }
      const std::size_t added = p.size() - first;
      for (std::size_t q = first; q < p.size(); ++q)
        p.volume[q] = exact_volume / static_cast<double>(added);
      return added;
    }
  } // namespace

  std::size_t
  fill_box(Particles &p, const Eigen::Vector3d &lower, const Eigen::Vector3d &upper, const double dx, const int body,
           const int material)
  {
    require_spacing(dx);
    Eigen::Vector3i n;
    Eigen::Vector3d h;
    for (int d = 0; d < 3; ++d)
      {
        if (!(upper[d] > lower[d]))
          throw std::invalid_argument("fill_box: the upper corner must lie above the lower one");
        n[d] = std::max(1, static_cast<int>(std::lround((upper[d] - lower[d]) / dx)));
        h[d] = (upper[d] - lower[d]) / n[d];
      }
    for (int k = 0; k < n[2]; ++k)
      for (int j = 0; j < n[1]; ++j)
        for (int i = 0; i < n[0]; ++i)
          p.add(lower + Eigen::Vector3d((i + 0.5) * h[0], (j + 0.5) * h[1], (k + 0.5) * h[2]), h.prod(), body,
                material);
    return static_cast<std::size_t>(n.prod());
  }

  std::size_t
  fill_cylinder(Particles &p, const Eigen::Vector3d &base, const double radius, const double length, const double dx,
                const int body, const int material)
  {
    if (!(radius > 0 && length > 0))
      throw std::invalid_argument("fill_cylinder: radius and length must be positive");
    const Eigen::Vector3d lower = base - Eigen::Vector3d(radius, radius, 0);
    const Eigen::Vector3d upper = base + Eigen::Vector3d(radius, radius, length);
    return fill_shape(p, lower, upper, dx, M_PI * radius * radius * length, body, material,
                      [&](const Eigen::Vector3d &r) {
                        const double u = r[0] - base[0], v = r[1] - base[1];
                        return u * u + v * v <= radius * radius && r[2] >= base[2] && r[2] <= base[2] + length;
                      });
  }

  std::size_t
  fill_sphere(Particles &p, const Eigen::Vector3d &centre, const double radius, const double dx, const int body,
              const int material)
  {
    if (!(radius > 0))
      throw std::invalid_argument("fill_sphere: the radius must be positive");
    const Eigen::Vector3d extent(radius, radius, radius);
    return fill_shape(p, centre - extent, centre + extent, dx, 4.0 / 3.0 * M_PI * radius * radius * radius, body,
                      material, [&](const Eigen::Vector3d &r) { return (r - centre).squaredNorm() <= radius * radius; });
  }

  bool
  Shape::contains(const Eigen::Vector3d &r, const double tol) const
  {
    switch (kind)
      {
        case Kind::box:
          return (r.array() >= lower.array() - tol).all() && (r.array() <= upper.array() + tol).all();
        case Kind::sphere:
          return (r - centre).norm() <= radius + tol;
        case Kind::cylinder:
          {
            const Eigen::Vector3d d = r - centre;
            const double          a = d.dot(axis);
            return a >= -tol && a <= length + tol && (d - a * axis).norm() <= radius + tol;
          }
      }
    return false;
  }

  double
  Shape::volume() const
  {
    switch (kind)
      {
        case Kind::box:
          return (upper - lower).prod();
        case Kind::sphere:
          return 4.0 / 3.0 * M_PI * radius * radius * radius;
        case Kind::cylinder:
          return M_PI * radius * radius * length;
      }
    return 0;
  }

  void
  Shape::bounding_box(Eigen::Vector3d &lo, Eigen::Vector3d &hi) const
  {
    switch (kind)
      {
        case Kind::box:
          lo = lower, hi = upper;
          return;
        case Kind::sphere:
          lo = centre.array() - radius, hi = centre.array() + radius;
          return;
        case Kind::cylinder:
          {
            const Eigen::Vector3d top = centre + length * axis;
            lo                        = centre.cwiseMin(top).array() - radius;
            hi                        = centre.cwiseMax(top).array() + radius;
            return;
          }
      }
  }

  void
  Shape::validate() const
  {
    switch (kind)
      {
        case Kind::box:
          if (!((upper - lower).minCoeff() > 0))
            throw std::invalid_argument("a box needs its upper corner above its lower corner in every direction");
          return;
        case Kind::sphere:
          if (!(radius > 0))
            throw std::invalid_argument("a sphere needs a positive radius");
          return;
        case Kind::cylinder:
          if (!(radius > 0 && length > 0))
            throw std::invalid_argument("a cylinder needs a positive radius and length");
          if (!(std::abs(axis.norm() - 1.0) < 1e-12))
            throw std::invalid_argument("a cylinder axis must be a unit vector");
          return;
      }
  }

  std::size_t
  fill_shape(Particles &p, const Shape &shape_in, const double dx, const LatticeAlignment alignment, const int body,
             const int material, const unsigned int dimension, const double thickness, Sieve *sieve)
  {
    // Every lattice point of the shape is counted; the sieve (if any) decides which are kept.
    std::size_t generated = 0;
    auto        add       = [&](const Eigen::Vector3d &r, const double V) {
      ++generated;
      if (!sieve || sieve->take())
        p.add(r, V, body, material);
    };
    require_spacing(dx);
    // In 2D a box is a rectangle of the plane z = 0: its z extent (none, from 2-value corners) is
    // not part of it.
    Shape shape = shape_in;
    if (dimension == 2 && shape.kind == Shape::Kind::box)
      shape.lower[2] = -0.5 * dx, shape.upper[2] = 0.5 * dx;
    shape.validate();
    if (dimension != 2 && dimension != 3)
      throw std::invalid_argument("fill_shape: the dimension must be 2 or 3");
    Eigen::Vector3d lo, hi;
    shape.bounding_box(lo, hi);
    const unsigned int dims = dimension;
    const std::size_t  first = p.size();
    if (alignment == LatticeAlignment::origin)
      {
        // Integer lattice indices covering the bounding box; a point counts if it lies in the
        // shape up to round-off (LAMMPS includes surface points).
        const double    tol = 1e-9 * dx;
        Eigen::Vector3i a = Eigen::Vector3i::Zero(), b = Eigen::Vector3i::Zero();
        for (unsigned int d = 0; d < dims; ++d)
          {
            a[d] = static_cast<int>(std::floor(lo[d] / dx - 1e-9));
            b[d] = static_cast<int>(std::ceil(hi[d] / dx + 1e-9));
          }
        const double V = dims == 3 ? dx * dx * dx : dx * dx * thickness;
        for (int k = a[2]; k <= b[2]; ++k)
          for (int j = a[1]; j <= b[1]; ++j)
            for (int i = a[0]; i <= b[0]; ++i)
              {
                Eigen::Vector3d r(i * dx, j * dx, k * dx);
                if (dims == 2)
                  r[2] = 0;
                if (shape.contains(r, tol))
                  add(r, V);
              }
        return generated;
      }
    Eigen::Vector3i n = Eigen::Vector3i::Ones();
    Eigen::Vector3d h = Eigen::Vector3d::Constant(dx);
    for (unsigned int d = 0; d < dims; ++d)
      {
        const double L = hi[d] - lo[d];
        if (shape.kind == Shape::Kind::box)
          {
            n[d] = std::max(1, static_cast<int>(std::lround(L / dx)));
            h[d] = L / n[d];
          }
        else
          n[d] = std::max(1, static_cast<int>(std::ceil(L / dx - 1e-9)));
      }
    for (int k = 0; k < n[2]; ++k)
      for (int j = 0; j < n[1]; ++j)
        for (int i = 0; i < n[0]; ++i)
          {
            Eigen::Vector3d r = lo + Eigen::Vector3d((i + 0.5) * h[0], (j + 0.5) * h[1], (k + 0.5) * h[2]);
            if (dims == 2)
              r[2] = 0;
            if (shape.kind == Shape::Kind::box || shape.contains(r))
              add(r, 0.0);
          }
    const std::size_t added = generated;
    // Exact total: the shape's volume (3D) or its cross-section area in the plane times the thickness.
    double exact = shape.volume();
    if (dims == 2)
      {
        if (shape.kind == Shape::Kind::box)
          exact = (shape.upper[0] - shape.lower[0]) * (shape.upper[1] - shape.lower[1]) * thickness;
        else if (shape.kind == Shape::Kind::sphere)
          exact = M_PI * shape.radius * shape.radius * thickness; // a disc
        else
          exact = static_cast<double>(added) * h[0] * h[1] * thickness; // cylinder cut by the plane: lattice area
      }
    for (std::size_t q = first; q < p.size(); ++q)
      p.volume[q] = added > 0 ? exact / static_cast<double>(added) : 0.0;
    return generated;
  }

  namespace
  {
    /// Interleave the low 21 bits of three integers (Morton code).
    std::uint64_t
    spread(std::uint64_t v)
    {
      v &= 0x1fffff;
      v = (v | v << 32) & 0x1f00000000ffffULL;
      v = (v | v << 16) & 0x1f0000ff0000ffULL;
      v = (v | v << 8) & 0x100f00f00f00f00fULL;
      v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
      v = (v | v << 2) & 0x1249249249249249ULL;
      return v;
    }
  } // namespace

  std::uint64_t
  morton_code(const Eigen::Vector3d &r, const Eigen::Vector3d &origin, const double cell)
  {
    return spread(static_cast<std::uint64_t>((r[0] - origin[0]) / cell)) |
           spread(static_cast<std::uint64_t>((r[1] - origin[1]) / cell)) << 1 |
           spread(static_cast<std::uint64_t>((r[2] - origin[2]) / cell)) << 2;
  }

  std::vector<std::size_t>
  morton_order(const Particles &p, const double cell)
  {
    require_spacing(cell);
    std::vector<std::size_t> order(p.size());
    std::iota(order.begin(), order.end(), 0);
    if (p.size() == 0)
      return order;
    const Eigen::Vector3d origin(*std::min_element(p.x.begin(), p.x.end()), *std::min_element(p.y.begin(), p.y.end()),
                                 *std::min_element(p.z.begin(), p.z.end()));
    std::vector<std::uint64_t> code(p.size());
    for (std::size_t i = 0; i < p.size(); ++i)
      code[i] = morton_code(p.position(i), origin, cell);
    std::stable_sort(order.begin(), order.end(), [&code](std::size_t a, std::size_t b) { return code[a] < code[b]; });
    return order;
  }
} // namespace shard::pd
