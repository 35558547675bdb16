#pragma once
// The scene data model every stage reads (DESIGN.md "Scenes"). A Scene is immutable after
// loading and shared as std::shared_ptr<const Scene>; everything that varies with time is
// evaluated into a SceneState (object transforms, lights, camera) for one time t, so frames
// in flight never share mutable state.
//
// Conventions
// - Time in seconds; the pipeline maps frame f to time f / fps.
// - Right-handed world space, units as the model has them (the Cornell box uses metres).
// - Emission is radiance of a Lambertian emitter (W / (sr m^2) per RGB channel); point and
//   spot intensities are W / sr; directional irradiance is W / m^2 at normal incidence.
//   Photometric inputs (glTF lights: candela, lux) are divided by 683 lm/W.
// - UVs follow the OBJ convention: v grows upwards in the image (glTF UVs are flipped on load).
// - Albedo textures are decoded from sRGB to linear RGB on load.
// - Camera image plane: pixel (x, y) has its centre at (x + 0.5, y + 0.5), +x right, +y down;
//   fov is the vertical field of view.
#include <cstdint>
#include <filesystem>
#include <limits>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

namespace r2m::scene {

// A bad scene input: names the file and, where the format has lines, the line and column
// (1-based; 0 when unknown). The command line maps it to exit code 2.
class SceneError : public std::runtime_error {
 public:
  SceneError(std::string file, int line, int column, const std::string& message);
  const std::string& file() const { return file_; }
  int line() const { return line_; }
  int column() const { return column_; }
  // The bare message without the "file:line:column: " prefix that what() carries.
  const std::string& message() const { return message_; }

 private:
  std::string file_;
  int line_;
  int column_;
  std::string message_;
};

struct Bounds {
  glm::vec3 min{std::numeric_limits<float>::infinity()};
  glm::vec3 max{-std::numeric_limits<float>::infinity()};
  void extend(const glm::vec3& p) {
    min = glm::min(min, p);
    max = glm::max(max, p);
  }
  void extend(const Bounds& b) {
    min = glm::min(min, b.min);
    max = glm::max(max, b.max);
  }
  bool empty() const { return min.x > max.x; }
  glm::vec3 centre() const { return 0.5f * (min + max); }
  glm::vec3 extent() const { return max - min; }
  float diagonal() const { return empty() ? 0.0f : glm::length(max - min); }
  Bounds transformed(const glm::mat4& m) const;
};

// ---------------------------------------------------------------------------------------------
// Textures and materials

// An RGB image in linear colour with its mip chain (level 0 first), sampled bilinearly with
// wrap-around addressing; the footprint picks and blends two mip levels (trilinear).
class Texture {
 public:
  Texture() = default;
  // `linear_rgb` is width*height RGB triples, row 0 at the top of the image.
  Texture(std::string name, int width, int height, std::vector<glm::vec3> linear_rgb);
  // A 2x2 magenta/black checker standing in for a texture file that could not be read.
  static Texture missing(std::string name);

  // `footprint` is the size of the pixel's footprint in UV units (0 = level 0 only).
  glm::vec3 sample(glm::vec2 uv, float footprint = 0.0f) const;
  int width() const { return levels_.empty() ? 0 : levels_[0].width; }
  int height() const { return levels_.empty() ? 0 : levels_[0].height; }
  int level_count() const { return static_cast<int>(levels_.size()); }
  const std::string& name() const { return name_; }
  bool is_missing() const { return missing_; }
  glm::vec3 average() const;

 private:
  struct Level {
    int width = 0;
    int height = 0;
    std::vector<glm::vec3> texels;
  };
  glm::vec3 bilinear(const Level& level, glm::vec2 uv) const;

  std::string name_;
  std::vector<Level> levels_;
  bool missing_ = false;
};

enum class AlbedoPattern {
  constant,  // albedo only
  image,     // albedo * texture(uv)
  checker,   // alternates pattern_colors[0] and [1] on a grid of pattern_scale cells per UV unit
  noise,     // value noise blending pattern_colors[0] .. [1]
};

// How the shares of a material's ideal specular lobes vary with the angle of incidence.
enum class Fresnel {
  none,        // `mirror` and `transmission` as given, at every angle
  schlick,     // `mirror` is the reflectance at normal incidence, rising to 1 at grazing (metals)
  dielectric,  // an interface of index `ior`: reflection F * mirror, transmission (1 - F) * transmission
};

// Where a material was defined: its file and line (the YAML key, the MTL's newmtl; 0 for a glTF
// material, whose JSON has no lines), for the messages that name it.
struct MaterialSource {
  std::string file;
  int line = 0;
  std::string where() const;  // "file:line" or "file"
};

struct Material {
  std::string name;
  MaterialSource source;
  glm::vec3 albedo{0.8f};
  AlbedoPattern pattern = AlbedoPattern::constant;
  int texture = -1;  // index into Scene::textures when pattern == image
  glm::vec2 pattern_scale{8.0f};  // checker cells / noise lattice cells per UV unit
  glm::vec3 pattern_colors[2] = {glm::vec3(0.8f), glm::vec3(0.2f)};
  int noise_octaves = 4;
  std::uint32_t noise_seed = 0;
  glm::vec3 emission{0.0f};

  // Ideal (delta) specular lobes. The eye rays follow them before the diffuse shading
  // (nodes/camera/specular_chain.h); photons and shadow rays see the diffuse part only.
  glm::vec3 mirror{0.0f};        // ideal reflection: its reflectance (see Fresnel)
  glm::vec3 transmission{0.0f};  // ideal transmission: its transmittance (see Fresnel)
  float ior = 1.5f;              // index of refraction of the inside (the outside is 1)
  bool thin = false;             // transmission passes straight on (a sheet, a dissolve): no bending
  Fresnel fresnel = Fresnel::none;

  // A glossy lobe, read from the file but shaded as diffuse (the loader says so): Blinn-Phong
  // from MTL Ks/Ns, GGX from glTF metallic-roughness. Kept so a glossy shader can take it up.
  glm::vec3 glossy{0.0f};    // Blinn-Phong specular colour (MTL Ks)
  float shininess = 0.0f;    // Blinn-Phong exponent (MTL Ns)
  float metallic = 0.0f;     // glTF metallicFactor
  float roughness = 1.0f;    // glTF roughnessFactor (perceptual, as glTF defines it)

  bool emits() const { return emission.x > 0.0f || emission.y > 0.0f || emission.z > 0.0f; }
  bool reflects_specularly() const { return mirror.x > 0.0f || mirror.y > 0.0f || mirror.z > 0.0f; }
  bool transmits() const { return transmission.x > 0.0f || transmission.y > 0.0f || transmission.z > 0.0f; }
  // Whether the eye rays continue past this surface (a mirror, glass, a dissolve).
  bool specular() const { return reflects_specularly() || transmits(); }
  // Filtered albedo at `uv` for a footprint of `footprint` UV units (checker is box filtered,
  // noise drops octaves finer than the footprint, images use mip-mapping).
  glm::vec3 albedo_at(glm::vec2 uv, float footprint, const std::vector<Texture>& textures) const;
};

// ---------------------------------------------------------------------------------------------
// Geometry

// A triangle mesh with welded vertices: positions, shading normals and UVs are indexed by the
// same vertex index. A mesh never changes after loading; a deforming object's mesh is its rest
// pose, and its pose at a time is in SceneState::deformed.
struct TriangleMesh {
  std::vector<glm::vec3> positions;
  std::vector<glm::vec3> normals;  // unit shading normals, one per vertex
  std::vector<glm::vec2> uvs;      // one per vertex (zeros when the source has none)
  std::vector<glm::vec3> colors;   // linear RGB per vertex multiplying the albedo; empty: white
  std::vector<glm::uvec3> triangles;
  std::vector<std::uint32_t> triangle_materials;  // index into Scene::materials, per triangle
  // A deforming mesh's box around every pose it takes (in object space): what code that knows
  // only the mesh and the object's transform (photon path reuse) must test against.
  std::optional<Bounds> pose_bounds;

  std::size_t triangle_count() const { return triangles.size(); }
  // The vertices' box, or pose_bounds where the mesh deforms.
  Bounds bounds() const;
  float triangle_area(std::size_t triangle) const;
  glm::vec3 geometric_normal(std::size_t triangle) const;  // unit, counter-clockwise winding
};

enum class Interpolation { linear, catmull_rom };
enum class TimeWrap { clamp, loop, ping_pong };  // what happens outside the keyframe range
// How a channel's keys are joined (glTF's sampler modes): linear (slerp for rotations), held
// until the next key, or a cubic Hermite curve through the keys with their tangents.
enum class KeyInterpolation { linear, step, cubic_spline };

// The time range a wrap mode clamps to or repeats. A glTF file's channels share one so that a
// loop keeps them in step; without one a track wraps over its own keys.
struct TimeRange {
  double first = 0.0;
  double last = 0.0;
};

// One transform track: keyframed translation, rotation and scale, interpolated per channel as
// its KeyInterpolation says; M(t) = T(t) * R(t) * S(t). A track without keys of a kind uses the
// constant (translation, rotation, scale) fields for it.
struct TransformTrack {
  template <class Value>
  struct Key {
    double time = 0.0;
    Value value{};
    Value in_tangent{};   // cubic_spline only: glTF's a_k and b_k, per second of the segment
    Value out_tangent{};
  };
  std::vector<Key<glm::vec3>> translation_keys;
  std::vector<Key<glm::quat>> rotation_keys;
  std::vector<Key<glm::vec3>> scale_keys;
  KeyInterpolation translation_interpolation = KeyInterpolation::linear;
  KeyInterpolation rotation_interpolation = KeyInterpolation::linear;
  KeyInterpolation scale_interpolation = KeyInterpolation::linear;
  glm::vec3 translation{0.0f};
  glm::quat rotation{1.0f, 0.0f, 0.0f, 0.0f};
  glm::vec3 scale{1.0f};
  TimeWrap wrap = TimeWrap::clamp;
  std::optional<TimeRange> range;

  bool animated() const;
  glm::mat4 at(double time) const;
  double first_key_time() const;
  double last_key_time() const;
};

// A chain of tracks, applied outermost first: M(t) = tracks[0](t) * tracks[1](t) * ...
// (a glTF node hierarchy becomes one track per ancestor; YAML objects have one).
struct Motion {
  std::vector<TransformTrack> tracks;
  bool animated() const;
  glm::mat4 at(double time) const;
};

// Keyed morph-target weights (a glTF "weights" channel): `count` weights per key.
struct WeightTrack {
  std::vector<double> times;
  std::vector<float> values;  // times.size() * count; cubic_spline: (in-tangent, value, out-tangent) per key
  std::size_t count = 0;
  KeyInterpolation interpolation = KeyInterpolation::linear;
  TimeWrap wrap = TimeWrap::clamp;
  std::optional<TimeRange> range;
  bool animated() const;
  void at(double time, std::vector<float>& weights) const;
};

// Morph targets: per target, displacements of every vertex of the mesh, blended by weights.
struct MorphTargets {
  std::vector<std::vector<glm::vec3>> position_deltas;  // [target][vertex]
  std::vector<std::vector<glm::vec3>> normal_deltas;    // [target][vertex], or empty per target
  std::vector<float> default_weights;                   // one per target
  std::optional<WeightTrack> weights;                   // animated weights; else the defaults
};

// Linear-blend skinning: each vertex follows up to four joints, whose matrices are
// joint_motion(t) * inverse_bind; the result is in the object's space.
struct Skin {
  std::vector<Motion> joints;                 // each joint's transform in the object's space
  std::vector<glm::mat4> inverse_bind;        // per joint
  std::vector<glm::uvec4> vertex_joints;      // per vertex, indices into joints
  std::vector<glm::vec4> vertex_weights;      // per vertex, summing to 1
};

// A deforming object's vertices at one time, in the object's own space.
struct DeformedVertices {
  std::vector<glm::vec3> positions;
  std::vector<glm::vec3> normals;  // unit
};

// How an object's mesh deforms over time: morph targets first, then the skin (glTF's order).
struct Deformation {
  std::optional<MorphTargets> morph;
  std::optional<Skin> skin;
  bool animated() const;
  // The pose at `time`; returns a hash of what decided it (joint matrices and weights), so
  // equal poses give equal geometry versions without hashing every vertex.
  std::uint64_t evaluate(const TriangleMesh& rest, double time, DeformedVertices& pose) const;
  // The box around the poses over [first, last], sampled densely and padded.
  Bounds pose_bounds(const TriangleMesh& rest, double first, double last) const;
};

struct Object {
  std::string name;
  TriangleMesh mesh;
  // Static objects have their placement baked into the mesh (world space, motion empty);
  // dynamic ones keep an object-space mesh and world(t) = motion.at(t).
  bool dynamic = false;
  Motion motion;
  bool emissive = false;  // some triangle's material emits
  // Set for meshes that deform (skins, animated morph targets); such objects are dynamic.
  std::shared_ptr<const Deformation> deformation;
  bool deforms() const { return deformation != nullptr; }
};

// ---------------------------------------------------------------------------------------------
// Lights

enum class LightType { point, spot, directional };

struct Light {
  std::string name;
  LightType type = LightType::point;
  glm::vec3 position{0.0f};                 // point, spot (before motion)
  glm::vec3 direction{0.0f, -1.0f, 0.0f};   // spot axis, directional travel direction (unit)
  glm::vec3 intensity{1.0f};                // W/sr (point, spot), W/m^2 (directional)
  float inner_cone = 0.0f;                  // spot: half-angle of full intensity, radians
  float outer_cone = 0.0f;                  // spot: half-angle beyond which it is dark, radians
  Motion motion;                            // moves position and direction; empty = static
};

// A light at one time: positions and directions in world space.
struct LightState {
  LightType type = LightType::point;
  glm::vec3 position{0.0f};
  glm::vec3 direction{0.0f, -1.0f, 0.0f};
  glm::vec3 intensity{1.0f};
  float cos_inner = 1.0f;
  float cos_outer = 1.0f;
  // Spot falloff: 1 inside the inner cone, 0 outside the outer, smooth in between.
  float spot_factor(const glm::vec3& direction_from_light) const;
};

// An emissive triangle (an area light): object and triangle in Scene::objects, its
// object-space area, and its emitted radiance.
struct EmissiveTriangle {
  std::uint32_t object = 0;
  std::uint32_t triangle = 0;
  float area = 0.0f;
  glm::vec3 radiance{0.0f};
};

// Emitters at one time, with world-space areas and powers (pi * radiance * area) and a CDF
// over power so lights can be sampled proportionally to it.
struct EmitterTable {
  std::vector<EmissiveTriangle> triangles;  // area in world space at this time
  std::vector<glm::vec3> power;             // per triangle, W per channel
  std::vector<float> power_cdf;             // inclusive prefix sums of luminance power, last = total
  float total_area = 0.0f;
  float total_power = 0.0f;                 // luminance of the summed power
  // Index of the triangle whose CDF interval holds u in [0, 1).
  std::size_t sample(float u) const;
};

// ---------------------------------------------------------------------------------------------
// Camera

struct CameraKey {
  double time = 0.0;
  glm::vec3 position{0.0f};
  glm::vec3 target{0.0f, 0.0f, -1.0f};
  glm::vec3 up{0.0f, 1.0f, 0.0f};
  float fov_degrees = 45.0f;  // vertical
};

// A pinhole camera at one time: an orthonormal frame (forward into the scene, right, up as
// seen on screen) and the vertical field of view.
struct CameraState {
  glm::vec3 position{0.0f};
  glm::vec3 forward{0.0f, 0.0f, -1.0f};
  glm::vec3 right{1.0f, 0.0f, 0.0f};
  glm::vec3 up{0.0f, 1.0f, 0.0f};
  float fov_y = glm::radians(45.0f);  // radians

  static CameraState look_at(const glm::vec3& position, const glm::vec3& target,
                             const glm::vec3& up, float fov_y_radians);
  // Unnormalised direction through image point (px, py) in pixels (pixel centres at +0.5);
  // its component along `forward` is 1, so a hit at parameter s has view depth s.
  glm::vec3 ray_direction(float px, float py, int width, int height) const;
  // Image point of a world point, and its view depth (distance along `forward`); depth <= 0
  // means behind the camera.
  glm::vec2 project(const glm::vec3& world, int width, int height, float* view_depth) const;
  float view_depth(const glm::vec3& world) const { return glm::dot(world - position, forward); }
  // Half the angle a pixel subtends vertically (the ray cone spread for texture footprints).
  float pixel_spread(int height) const;
};

struct CameraPath {
  std::vector<CameraKey> keys;  // sorted by time, at least one
  Interpolation interpolation = Interpolation::catmull_rom;
  TimeWrap wrap = TimeWrap::clamp;
  bool animated() const;
  CameraState at(double time) const;
};

// ---------------------------------------------------------------------------------------------
// Scene and its state at a time

// Everything that varies with time, evaluated once for time t. Versions are content hashes:
// equal state, equal version (a clamped animation after its last key gives the same version as
// at that key), so version-based caching skips what did not change.
struct SceneState {
  double time = 0.0;
  std::vector<glm::mat4> object_transforms;  // per object (identity for static objects)
  // Per object, the pose of a deforming one (null for rigid objects); empty when nothing deforms.
  std::vector<std::shared_ptr<const DeformedVertices>> deformed;
  std::vector<LightState> lights;            // per Scene::lights entry
  CameraState camera;
  std::uint64_t geometry_version = 0;  // transforms of dynamic objects and the poses of deforming ones
  std::uint64_t lights_version = 0;    // point/spot/directional lights and emitter transforms
  std::uint64_t camera_version = 0;
  std::uint64_t version = 0;           // all of the above

  const DeformedVertices* pose(std::uint32_t object) const {
    return object < deformed.size() ? deformed[object].get() : nullptr;
  }
  // The object-space vertex positions of `object` at this state (its pose or its mesh's).
  const std::vector<glm::vec3>& positions(const Object& object, std::uint32_t index) const {
    const DeformedVertices* p = pose(index);
    return p ? p->positions : object.mesh.positions;
  }
  const std::vector<glm::vec3>& normals(const Object& object, std::uint32_t index) const {
    const DeformedVertices* p = pose(index);
    return p ? p->normals : object.mesh.normals;
  }
};

struct MeshFileStatistics {
  std::string file;
  std::size_t triangles_read = 0;
  std::size_t degenerate_dropped = 0;
};

// Totals over all objects (procedural ones included), and per mesh file.
struct LoadStatistics {
  std::vector<MeshFileStatistics> mesh_files;
  std::size_t triangles_read = 0;        // as found in the files, after triangulation
  std::size_t degenerate_dropped = 0;    // zero-area (or non-finite-normal) triangles removed
  std::size_t triangles_loaded = 0;      // triangles_read - degenerate_dropped
  std::vector<std::string> warnings;     // also logged through spdlog
};

class Scene {
 public:
  std::string name;
  std::filesystem::path source_file;  // the scene YAML (empty when built in code)
  double start_time = 0.0;  // the animation range the scene was authored for
  double end_time = 2.0;

  std::vector<Texture> textures;
  std::vector<Material> materials;
  std::vector<Object> objects;
  std::vector<Light> lights;
  std::vector<EmissiveTriangle> emissive_triangles;  // object-space areas
  CameraPath camera;
  LoadStatistics statistics;

  bool geometry_changes_over_time() const;  // some object is dynamic with an animated motion or deforms
  bool lights_change_over_time() const;     // a light moves or an emissive object is dynamic
  bool camera_changes_over_time() const;

  SceneState state_at(double time) const;
  // The content hash of state_at(time) (SceneState::version).
  std::uint64_t content_hash(double time) const { return state_at(time).version; }
  EmitterTable emitters(const SceneState& state) const;

  std::size_t triangle_count() const;
  Bounds bounds(const SceneState& state) const;  // world bounds at that state

  // Fills emissive_triangles and the objects' emissive flags from the materials; the loader
  // calls it, code that builds a Scene by hand must too.
  void index_emitters();
};

// ---------------------------------------------------------------------------------------------
// Loading (loader.cpp; the YAML format is documented in nodes/scene/README.md)

enum class MissingTexturePolicy {
  error,    // SceneError naming the file that referenced it (the default)
  magenta,  // Texture::missing() stand-in, flagged, with a warning in LoadStatistics
};

struct LoadOptions {
  MissingTexturePolicy missing_textures = MissingTexturePolicy::error;
  // Folders searched after the scene file's own folder; empty = read R2M_ASSETS
  // (colon-separated) from the environment.
  std::vector<std::filesystem::path> asset_path;
  // A scene that nothing lights renders black: an error unless a caller wants such a scene
  // (a test of how the stages cope with darkness).
  bool require_light_source = true;
};

std::shared_ptr<const Scene> load_scene(const std::filesystem::path& scene_file,
                                        const LoadOptions& options = {});
// For tests and generated scenes: `yaml_text` as if read from `pretend_file` (which names the
// base folder for relative paths and the file in error messages).
std::shared_ptr<const Scene> load_scene_from_string(const std::string& yaml_text,
                                                    const std::filesystem::path& pretend_file,
                                                    const LoadOptions& options = {});

// The folders of R2M_ASSETS, in order (empty when unset).
std::vector<std::filesystem::path> asset_search_path();

}  // namespace r2m::scene
