// Rigid bodies against the particles of the peridynamic system (spheres, flat-ended cylinders,
// planes; penalty contact, linear or quadratic): the geometry and the force pass.
#include <shard/pd/halo.h>
#include <shard/pd/system.h>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>

namespace shard::pd
{
  using Eigen::Vector3d;

  double
  RigidBody::penetration(const Vector3d &y, Vector3d &normal) const
  {
    normal = Vector3d::Zero();
    switch (kind)
      {
        case Kind::sphere:
          {
            const Vector3d d = y - position;
            const double   r = d.norm();
            if (r >= radius || r == 0)
              return 0;
            normal = d / r;
            return radius - r;
          }
        case Kind::plane:
          {
            const double pen = -(y - position).dot(axis);
            if (pen <= 0)
              return 0;
            normal = axis;
            return pen;
          }
        case Kind::cylinder:
          {
            const Vector3d d      = y - position;
            const double   along  = d.dot(axis);
            const Vector3d radial = d - along * axis;
            const double   rho_r  = radial.norm();
            if (along <= 0 || along >= length || rho_r >= radius)
              return 0;
            // The nearest face: the side, the base or the top.
            double pen = radius - rho_r;
            normal     = rho_r > 0 ? Vector3d(radial / rho_r) : Vector3d(axis.unitOrthogonal());
            if (along < pen)
              pen = along, normal = -axis;
            if (length - along < pen)
              pen = length - along, normal = axis;
            return pen;
          }
      }
    return 0;
  }

  // Penalty contact of rigid bodies with particles: force density k p (or k p^2) along the
  // outward surface normal of the body at the particle, p the penetration depth.
  void
  PeridynamicSystem::rigid_body_forces(const double t)
  {
    (void)t;
    // More than one rank: the contributions to each body's force and energy are kept in the
    // global order and summed through the ranks in order (bit-identical to one rank).
    std::vector<std::vector<double>> parts(halo ? rigid.size() : 0);
    for (std::size_t k = 0; k < rigid.size(); ++k)
      {
        auto    &body  = rigid[k];
        Vector3d total = Vector3d::Zero();
        double   energy = 0;
        for (std::size_t i = own_lo; i < own_hi; ++i)
          {
            const Vector3d y = p.position(i) + displacement(i);
            Vector3d     normal;
            const double pen = body.penetration(y, normal);
            if (!(pen > 0))
              continue;
            const double density = body.law == RigidBody::Law::linear ? body.stiffness * pen
                                                                      : body.stiffness * pen * pen;
            const double mag = density * p.volume[i];
            for (int q = 0; q < 3; ++q)
              f[q][i] += mag * normal[q];
            const double e_i = body.law == RigidBody::Law::linear ? 0.5 * mag * pen : mag * pen / 3.0;
            if (halo)
              {
                const Vector3d fi = mag * normal;
                parts[k].insert(parts[k].end(), {fi[0], fi[1], fi[2], e_i});
                continue;
              }
            total -= mag * normal;
            energy += e_i;
          }
        body.force          = total;
        body.contact_energy = energy;
      }
    if (halo && !rigid.empty())
      {
        std::vector<double> acc(4 * rigid.size(), 0.0);
        halo->ordered_sum(acc, [&](std::vector<double> &a) {
          for (std::size_t k = 0; k < rigid.size(); ++k)
            for (std::size_t m = 0; m < parts[k].size(); m += 4)
              {
                for (int q = 0; q < 3; ++q)
                  a[4 * k + q] -= parts[k][m + q];
                a[4 * k + 3] += parts[k][m + 3];
              }
        });
        for (std::size_t k = 0; k < rigid.size(); ++k)
          {
            rigid[k].force          = Vector3d(acc[4 * k], acc[4 * k + 1], acc[4 * k + 2]);
            rigid[k].contact_energy = acc[4 * k + 3];
          }
      }
  }
} // namespace shard::pd
