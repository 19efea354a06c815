#pragma once
// Contact manifolds between convex polytopes, spheres and the ground plane: separating-axis
// test plus face clipping, so that a resting face gets its exact contact polygon. Pure Eigen,
// no Simbody (part of the core library); the stability check turns the points into forces.

#include <vector>

#include <Eigen/Core>

#include "core/geometry/convex_polytope.h"

namespace dismantle {

/// An edge with its two adjacent faces (for Gauss-map pruning of edge-edge axes).
struct PolytopeEdge {
  int v0 = 0, v1 = 0;
  int f0 = 0, f1 = 0;
};

/// Edges of a polytope with their adjacent faces; edges of only one face are skipped.
std::vector<PolytopeEdge> EdgeAdjacency(const ConvexPolytope& polytope);

/// A convex polytope posed in the world, with the data the manifold code needs.
struct WorldPolytope {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3d> normals;              ///< per face, world
  std::vector<double> offsets;                       ///< per face, world plane offsets
  const std::vector<PolytopeEdge>* edges = nullptr;  ///< edge/face adjacency
  const ConvexPolytope* local = nullptr;             ///< topology (loops, edges)
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double radius = 0.0;
  Eigen::Vector3d lo = Eigen::Vector3d::Zero();  ///< world bounding box
  Eigen::Vector3d hi = Eigen::Vector3d::Zero();
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  ///< the rotation it was posed at
};

/// The axis that separated a pair last time, tried first next time (temporal coherence).
struct SatHint {
  enum class Kind { kNone, kFaceA, kFaceB, kEdge } kind = Kind::kNone;
  int index = 0;
  Eigen::Vector3d axis = Eigen::Vector3d::Zero();  ///< for edge axes, A to B
  /// Overlapping pairs: a lower bound on the penetration depth (every axis separates them by
  /// at most -depth) at the poses below (rotations, piece centres), from the last full test. A
  /// rigid move of a piece displaces its points by at most |dR|_F radius + |d centre|, and
  /// lowers the depth by at most that: while what is left certifies that no edge axis can
  /// separate the pair or beat the best face axis, the edge-edge loop is skipped (the manifold
  /// is then the one the full test gives).
  bool depth_valid = false;
  double depth = 0.0;
  Eigen::Matrix3d Ra = Eigen::Matrix3d::Identity(), Rb = Eigen::Matrix3d::Identity();
  Eigen::Vector3d ca = Eigen::Vector3d::Zero(), cb = Eigen::Vector3d::Zero();
};

/// Poses `local` at rotation R and translation p into `out` (reusing its storage).
void PoseWorldPolytope(const ConvexPolytope& local, const std::vector<PolytopeEdge>& edges,
                       const Eigen::Matrix3d& R, const Eigen::Vector3d& p, WorldPolytope* out);

/// One contact point. The normal points from body A to body B; `depth` > 0 is penetration;
/// `weight` is the point's share of the polygon's boundary (half of each adjacent edge) times
/// the polygon's total weight, its perimeter over the reference length (at least 0.5), so that
/// the force stays continuous when clip vertices appear, vanish or split.
struct ContactPoint {
  Eigen::Vector3d point;
  Eigen::Vector3d normal;
  double depth = 0.0;
  double weight = 1.0;  ///< the point's share of its contact polygon's boundary
  /// What the normal force is proportional to (k load, before damping), m: weight x depth
  /// beyond the tolerance for a single point; for a face contact, the point's consistent share
  /// of a pressure varying linearly over the polygon's boundary (see FaceContact), so that a
  /// vertex appearing on an edge (a clip plane flush with it) moves neither force nor moment.
  double load = 0.0;
};

/// Appends the contact points between polytopes A and B (if they overlap by more than
/// `-margin`, i.e. are closer than margin; points with depth below `tolerance` are dropped).
/// `reference_length` normalises the weights. `edge_slop` is the absolute separation an edge
/// axis must beat the best face axis by to be preferred.
void CollidePolytopes(const WorldPolytope& a, const WorldPolytope& b, double tolerance,
                      double reference_length, double edge_slop, std::vector<ContactPoint>* out,
                      SatHint* hint = nullptr);

/// Appends the contact point between polytope A and the sphere (center, radius) as body B.
void CollidePolytopeSphere(const WorldPolytope& a, const Eigen::Vector3d& center, double radius,
                           double tolerance, std::vector<ContactPoint>* out);

/// Appends the contact point between two spheres, A then B.
void CollideSpheres(const Eigen::Vector3d& ca, double ra, const Eigen::Vector3d& cb, double rb,
                    double tolerance, std::vector<ContactPoint>* out);

/// Appends the contact points of polytope B against the ground plane z = height (A = ground):
/// every vertex below the plane, weight 1.
void CollideGroundPolytope(double height, const WorldPolytope& b, double tolerance,
                           std::vector<ContactPoint>* out);

/// Appends the contact point of sphere B against the ground plane.
void CollideGroundSphere(double height, const Eigen::Vector3d& center, double radius,
                         double tolerance, std::vector<ContactPoint>* out);

}  // namespace dismantle
