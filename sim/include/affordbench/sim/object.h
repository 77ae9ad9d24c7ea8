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
  std::string up = "z";                 // the file's axis that was rotated to +z (R_OF)
  Eigen::Matrix3d R_OF = Eigen::Matrix3d::Identity();  // file frame F -> object frame O
  double volume_m3 = 0.0;  // enclosed volume (from the surface; see objects README)
  // Mass model (objects README, "Mass"): "areal" (default: areal_density x surface area, the
  // mass spread over the surface), "density" (density x enclosed volume, a solid), either one
  // scaled to a given mass ("areal, mass_kg" / "density, mass_kg").
  std::string mass_model;
  double mass_kg = 0.0;
  double density_kg_m3 = 0.0;  // mass / volume_m3 (effective; the given one for "density")
  Eigen::Vector3d p_OCm = Eigen::Vector3d::Zero();       // centre of mass, in O
  Eigen::Matrix3d I_Cm_O = Eigen::Matrix3d::Identity();  // inertia about Cm, O axes (kg m^2)
  Eigen::AlignedBox3d bounds_O;                          // axis-aligned bounds of the mesh, O
  double collision_margin_m = 0.001;  // for the physics; the hulls are the geometric
                                      // surface (Bullet adds its margin outside them)

  // Diagnostics (how the numbers above were obtained).
  double hull_volume_m3 = 0.0;       // volume of the convex hull of the whole surface
  double collision_volume_m3 = 0.0;  // sum of the collision hulls' volumes
  double surface_area_m2 = 0.0;      // of the cleaned surface mesh
  double shell_thickness_m = 0.0;    // open parts' hulls reach this far behind their surface
  int boundary_edges = 0;            // edges with one triangle (openings of the surface)
  int nonmanifold_edges = 0;         // edges with more than two triangles
  // "surface": every part's volume from its closed surface (divergence theorem);
  // "hulls": every part from its collision hulls; "mixed": some of each (see README).
  std::string volume_method;
};

// Mass defaults (objects README, "Mass", has the measurements behind them): household objects
// weigh about 3 kg per m^2 of their surface, hollow or solid, far more consistently than per
// m^3 of what their scan encloses.
inline constexpr double kDefaultArealDensity_kg_m2 = 3.0;
// Procedural objects and the dataset keep ACRONYM's solid density.
inline constexpr double kProceduralDensity_kg_m3 = 150.0;

struct ObjectLoadOptions {
  double scale = 1.0;  // uniform, > 0 and finite (ParseScale reads unit names)
  // Which axis of the file is up: "z" (default), "y", "x", "-x", "-y", "-z". The mesh is
  // rotated by UpAxisRotation(up) (O = that rotation of the scaled file frame).
  std::string up = "z";
  // Mass: `mass_kg` > 0 sets it (the distribution of the model below, scaled); else
  // `density_kg_m3` > 0 makes the object a solid of that density (its enclosed volume; an open
  // surface: its collision hulls); else areal_density_kg_m2 x surface area, over the surface.
  double mass_kg = 0.0;
  double density_kg_m3 = 0.0;
  double areal_density_kg_m2 = kDefaultArealDensity_kg_m2;
  // "auto" (or "decompose"): every part (mesh node / `o` / `g` block) is decomposed until its
  //         convex hulls fit its surface (see objects README; a convex part keeps one hull).
  // "hull": always one hull around everything.
  // "parts": one hull per part (for files whose parts are convex already).
  std::string decomposition = "auto";
  int max_hulls = 1024;        // cap on collision hulls (merged greedily above it)
  int max_hull_vertices = 64;  // cap on vertices per hull (an inner approximation above it)
  double collision_margin_m = 0.001;
};

// The smallest rotation taking the file's `up` axis to +z (R_OF: file frame F to object frame
// O): identity for "z"; 90 degrees about x for "y" (y -> z, z -> -y), about -x for "-y", about
// -y for "x", about +y for "-x"; 180 degrees about x for "-z" (the smallest rotation is not
// unique there: x stays, y -> -y). Throws InputError(where, "up", ...) for other values.
Eigen::Matrix3d UpAxisRotation(const std::string& up, const std::string& where);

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
                            double density_kg_m3 = kProceduralDensity_kg_m3,
                            bool decompose_concave = false);

// Same with full options (options.scale is applied to the parts' coordinates;
// options.decomposition is not used: the rule above applies).
ObjectAsset ObjectFromParts(const std::string& name, const std::vector<TriangleMesh>& parts,
                            const ObjectLoadOptions& options, bool decompose_concave);

// The closed triangle mesh (outward triangles) of a collision part's hull, in O: the collision
// geometry as a surface, e.g. to sample grasps on exactly what the physics collides with.
TriangleMesh ConvexPartMesh(const ConvexPart& part);

}  // namespace affordbench
