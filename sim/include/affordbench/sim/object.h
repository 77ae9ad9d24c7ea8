// Objects as immutable assets: a render/surface mesh and convex collision parts, all in the
// object frame O, with mass properties. Built once, shared read-only across trial threads.
//
// Frame O: the mesh file's own frame after the optional uniform scale (no re-centring), so
// that poses X_OG and point clouds given in the file's frame stay valid. Node transforms of
// the file (glTF/OBJ hierarchies) are applied, so O is the file's root/scene frame. Procedural
// objects are generated in a canonical O: z up, centred on the bounding box.
// Details (decomposition, mass-property fallbacks): sim/src/objects/README.md.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

namespace affordbench {

// A triangle mesh in O (metres).
struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;   // (n_vertices), O frame
  std::vector<Eigen::Vector3i> triangles;  // (n_triangles) vertex indices, counter-clockwise
                                           // seen from outside (outward normals)
};

// One convex collision part: the vertices of its hull, in O.
struct ConvexPart {
  std::vector<Eigen::Vector3d> hull_vertices;  // (n <= max_hull_vertices), O frame
  int source_part = 0;  // index of the file part / ObjectFromParts input it came from
};

struct ObjectAsset {
  std::string name;                     // file path or generated id, for messages
  TriangleMesh mesh;                    // surface (for clouds, rendering, pre-checks), O frame;
                                        // cleaned: welded, no degenerate or duplicate triangles
  std::vector<int> triangle_part;       // (n_triangles) source part index of each mesh triangle
  std::vector<std::string> part_names;  // (n_source_parts) node/`o` names or "part<i>"
  std::vector<ConvexPart> parts;        // collision: one hull per part (or per decomposed piece)
  double scale = 1.0;                   // applied to the file's coordinates
  double density_kg_m3 = 150.0;
  double volume_m3 = 0.0;  // enclosed volume (from the surface; see objects README)
  double mass_kg = 0.0;    // density * volume
  Eigen::Vector3d p_OCm = Eigen::Vector3d::Zero();       // centre of mass, in O
  Eigen::Matrix3d I_Cm_O = Eigen::Matrix3d::Identity();  // inertia about Cm, O axes (kg m^2)
  Eigen::AlignedBox3d bounds_O;                          // axis-aligned bounds of the mesh, O
  double collision_margin_m = 0.001;  // for the physics; the hulls are the geometric
                                      // surface (Bullet adds its margin outside them)

  // Diagnostics (how the numbers above were obtained).
  double hull_volume_m3 = 0.0;       // volume of the convex hull of the whole surface
  double collision_volume_m3 = 0.0;  // sum of the collision hulls' volumes
  int boundary_edges = 0;            // edges with one triangle (openings of the surface)
  int nonmanifold_edges = 0;         // edges with more than two triangles
  // "surface": every part's volume from its closed surface (divergence theorem);
  // "hulls": every part from its collision hulls; "mixed": some of each (see README).
  std::string volume_method;
};

struct ObjectLoadOptions {
  double scale = 1.0;            // uniform, > 0 and finite
  double density_kg_m3 = 150.0;  // > 0 and finite
  // "auto": one hull per part (mesh node / `o` / `g` block) when the file has several, else
  //         convex decomposition if the single closed mesh is concave (volume / hull volume
  //         < 0.9; recursive axis-aligned bisection, see objects README),
  //         else its hull.
  // "hull": always one hull around everything.
  // "decompose": decompose every part (concave or not).
  std::string decomposition = "auto";
  int max_hulls = 32;          // cap on collision hulls (merged greedily above it)
  int max_hull_vertices = 64;  // cap on vertices per hull (farthest-point subset)
  double collision_margin_m = 0.001;
};

// A length unit or factor for `scale`: "m" (1), "cm" (0.01), "mm" (0.001), "in" (0.0254), or a
// positive finite number ("0.001", "2.5"). Throws InputError(where, "scale", ...) otherwise.
double ParseScale(const std::string& text, const std::string& where);

// Loads OBJ, STL (ascii/binary), PLY (own reader), GLB/GLTF and the rest of assimp's
// formats. No unit conversion: a file in millimetres needs scale 0.001. Throws InputError
// naming the file for a missing/unreadable/corrupt file, an empty or zero-area or zero-volume
// mesh, non-finite coordinates, a header promising more data than the file holds, or bad
// options (scale or density not positive and finite, unknown decomposition).
ObjectAsset LoadObjectMesh(const std::string& path, const ObjectLoadOptions& options = {});

// Builds an asset from surface parts given in O (procedural objects): each part becomes one
// convex hull (or is decomposed if concave and `decompose_concave`), the surface mesh is
// the concatenation of the parts in order (triangle_part says which). Mass properties are the
// sum over parts: overlapping parts count their overlap twice (keep overlaps small).
ObjectAsset ObjectFromParts(const std::string& name, const std::vector<TriangleMesh>& parts,
                            double density_kg_m3 = 150.0, bool decompose_concave = false);

// Same with full options (options.scale is applied to the parts' coordinates;
// options.decomposition is not used: the rule above applies).
ObjectAsset ObjectFromParts(const std::string& name, const std::vector<TriangleMesh>& parts,
                            const ObjectLoadOptions& options, bool decompose_concave);

// The closed triangle mesh (outward triangles) of a collision part's hull, in O: the collision
// geometry as a surface, e.g. to sample grasps on exactly what the physics collides with.
TriangleMesh ConvexPartMesh(const ConvexPart& part);

}  // namespace affordbench
