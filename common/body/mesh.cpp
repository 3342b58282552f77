#include "common/body/mesh.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <Eigen/Geometry>

namespace swimcap::body {

namespace {

constexpr double kPi = std::numbers::pi;

// A closed surface of revolution around `axis`: south pole, `ring_angles` latitude rings
// (each with its own centre on the axis), north pole. `map` turns a unit-sphere direction
// (in the (u, v, w) frame) and ring index into a point and normal.
template <typename Map>
void AddRevolution(Mesh& mesh, int label, int slices, int ring_count, const Map& map) {
  const int base = static_cast<int>(mesh.vertices.size());
  auto push = [&](const std::pair<Eigen::Vector3d, Eigen::Vector3d>& pn) {
    mesh.vertices.push_back(pn.first);
    mesh.normals.push_back(pn.second);
    mesh.segments.push_back(label);
  };
  push(map(-1, 0.0));  // south pole
  for (int ring = 0; ring < ring_count; ++ring) {
    for (int j = 0; j < slices; ++j) push(map(ring, 2 * kPi * j / slices));
  }
  push(map(ring_count, 0.0));  // north pole
  const int south = base;
  const int north = base + 1 + ring_count * slices;
  auto at = [&](int ring, int j) { return base + 1 + ring * slices + (j % slices); };
  for (int j = 0; j < slices; ++j) {
    mesh.triangles.emplace_back(south, at(0, j + 1), at(0, j));
    for (int ring = 0; ring + 1 < ring_count; ++ring) {
      mesh.triangles.emplace_back(at(ring, j), at(ring, j + 1), at(ring + 1, j + 1));
      mesh.triangles.emplace_back(at(ring, j), at(ring + 1, j + 1), at(ring + 1, j));
    }
    mesh.triangles.emplace_back(at(ring_count - 1, j), at(ring_count - 1, j + 1), north);
  }
}

void Orthonormal(const Eigen::Vector3d& w, Eigen::Vector3d& u, Eigen::Vector3d& v) {
  u = w.unitOrthogonal();
  v = w.cross(u);  // (u, v, w) right-handed: u x v = w
}

}  // namespace

Status Mesh::Check() const {
  const std::size_t n = vertices.size();
  if (!normals.empty() && normals.size() != n) {
    return MakeError(ErrorCode::kInvalidArgument, "mesh has {} normals for {} vertices",
                     normals.size(), n);
  }
  if (!segments.empty() && segments.size() != n) {
    return MakeError(ErrorCode::kInvalidArgument, "mesh has {} segment labels for {} vertices",
                     segments.size(), n);
  }
  for (std::size_t i = 0; i < triangles.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      if (triangles[i][k] < 0 || static_cast<std::size_t>(triangles[i][k]) >= n) {
        return MakeError(ErrorCode::kInvalidArgument,
                         "mesh triangle {} has vertex index {} out of range ({} vertices)", i,
                         triangles[i][k], n);
      }
    }
  }
  return OkStatus();
}

void Mesh::Append(const Mesh& other) {
  const int offset = static_cast<int>(vertices.size());
  const bool keep_normals =
      (normals.size() == vertices.size()) && (other.normals.size() == other.vertices.size());
  const bool keep_segments =
      (segments.size() == vertices.size()) && (other.segments.size() == other.vertices.size());
  vertices.insert(vertices.end(), other.vertices.begin(), other.vertices.end());
  if (keep_normals) {
    normals.insert(normals.end(), other.normals.begin(), other.normals.end());
  } else {
    normals.clear();
  }
  if (keep_segments) {
    segments.insert(segments.end(), other.segments.begin(), other.segments.end());
  } else {
    segments.clear();
  }
  for (const Eigen::Vector3i& t : other.triangles)
    triangles.push_back(t + Eigen::Vector3i::Constant(offset));
}

double Mesh::SignedVolume() const {
  double six_volume = 0;
  for (const Eigen::Vector3i& t : triangles) {
    six_volume += vertices[t[0]].dot(vertices[t[1]].cross(vertices[t[2]]));
  }
  return six_volume / 6.0;
}

double Mesh::SurfaceArea() const {
  double area = 0;
  for (const Eigen::Vector3i& t : triangles) {
    area += 0.5 * (vertices[t[1]] - vertices[t[0]]).cross(vertices[t[2]] - vertices[t[0]]).norm();
  }
  return area;
}

Mesh Tessellate(const PosedPrimitives& primitives, const TessellationOptions& options) {
  const int slices = std::max(3, options.slices);
  const int rings = std::max(1, options.rings);
  Mesh mesh;
  for (const Capsule& c : primitives.capsules) {
    const Eigen::Vector3d ab = c.b_in_world - c.a_in_world;
    const Eigen::Vector3d w =
        ab.norm() > 1e-12 ? Eigen::Vector3d(ab.normalized()) : Eigen::Vector3d::UnitZ();
    Eigen::Vector3d u, v;
    Orthonormal(w, u, v);
    // Rings 0..rings-1: hemisphere at a (latitude -90 < phi <= 0); rings..2*rings-1:
    // hemisphere at b (0 <= phi < 90). The two equator rings form the cylinder.
    AddRevolution(mesh, c.segment, slices, 2 * rings, [&](int ring, double theta) {
      double phi;
      const Eigen::Vector3d* centre;
      if (ring < 0) {
        phi = -kPi / 2, centre = &c.a_in_world;
      } else if (ring >= 2 * rings) {
        phi = kPi / 2, centre = &c.b_in_world;
      } else if (ring < rings) {
        phi = -kPi / 2 + kPi / 2 * (ring + 1) / rings, centre = &c.a_in_world;
      } else {
        phi = kPi / 2 * (ring - rings) / rings, centre = &c.b_in_world;
      }
      const Eigen::Vector3d n =
          std::cos(phi) * (std::cos(theta) * u + std::sin(theta) * v) + std::sin(phi) * w;
      return std::pair<Eigen::Vector3d, Eigen::Vector3d>(*centre + c.radius * n, n);
    });
  }
  for (const Ellipsoid& e : primitives.ellipsoids) {
    const int ring_count = 2 * rings - 1;
    AddRevolution(mesh, e.segment, slices, ring_count, [&](int ring, double theta) {
      const double phi = ring < 0             ? -kPi / 2
                         : ring >= ring_count ? kPi / 2
                                              : -kPi / 2 + kPi * (ring + 1) / (ring_count + 1);
      const Eigen::Vector3d s(std::cos(phi) * std::cos(theta), std::cos(phi) * std::sin(theta),
                              std::sin(phi));
      const Eigen::Vector3d p =
          e.centre_in_world + e.world_from_ellipsoid * e.radii.cwiseProduct(s);
      const Eigen::Vector3d n = (e.world_from_ellipsoid * s.cwiseQuotient(e.radii)).normalized();
      return std::pair<Eigen::Vector3d, Eigen::Vector3d>(p, n);
    });
  }
  for (const Box& b : primitives.boxes) {
    for (int axis = 0; axis < 3; ++axis) {
      for (double sign : {-1.0, 1.0}) {
        Eigen::Vector3d n_local = Eigen::Vector3d::Zero();
        n_local[axis] = sign;
        Eigen::Vector3d t1 = Eigen::Vector3d::Zero(), t2 = Eigen::Vector3d::Zero();
        t1[(axis + 1) % 3] = 1;
        t2[(axis + 2) % 3] = 1;
        if (sign < 0) std::swap(t1, t2);  // keep t1 x t2 = outward normal
        const int base = static_cast<int>(mesh.vertices.size());
        const Eigen::Vector3d h = b.half_extents;
        for (const auto& [s1, s2] : {std::pair(-1.0, -1.0), std::pair(1.0, -1.0),
                                     std::pair(1.0, 1.0), std::pair(-1.0, 1.0)}) {
          const Eigen::Vector3d local = (n_local + s1 * t1 + s2 * t2).cwiseProduct(h);
          mesh.vertices.push_back(b.centre_in_world + b.world_from_box * local);
          mesh.normals.push_back(b.world_from_box * n_local);
          mesh.segments.push_back(b.segment);
        }
        mesh.triangles.emplace_back(base, base + 1, base + 2);
        mesh.triangles.emplace_back(base, base + 2, base + 3);
      }
    }
  }
  return mesh;
}

Mesh BodyMesh(const BodyModel& model, const BodyPose& pose, const TessellationOptions& options) {
  return Tessellate(Pose(model, pose), options);
}

}  // namespace swimcap::body
