#include "nodes/accel/accel.h"

#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <mutex>
#include <stdexcept>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

namespace r2m::accel {

namespace {

void embree_error(void*, RTCError code, const char* message) {
  spdlog::error("Embree error {}: {}", static_cast<int>(code), message ? message : "");
}

constexpr std::uint32_t kNoObject = std::numeric_limits<std::uint32_t>::max();

RTCGeometry make_triangle_geometry(RTCDevice device, const scene::TriangleMesh& mesh, RTCBuildQuality quality,
                                   const std::vector<glm::vec3>* positions = nullptr) {
  if (!positions) positions = &mesh.positions;
  RTCGeometry geometry = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  // Copied rather than shared: Embree reads vertices with 16-byte loads and wants padding
  // after the last one, which the scene's tightly packed arrays do not promise.
  auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                               3 * sizeof(float), positions->size()));
  std::memcpy(vertices, positions->data(), positions->size() * sizeof(glm::vec3));
  auto* indices = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                                 3 * sizeof(unsigned), mesh.triangles.size()));
  std::memcpy(indices, mesh.triangles.data(), mesh.triangles.size() * sizeof(glm::uvec3));
  rtcSetGeometryBuildQuality(geometry, quality);
  rtcCommitGeometry(geometry);
  return geometry;
}

}  // namespace

// Device and bottom-level scenes, shared by the SceneAccel and every state it handed out, so
// a state stays traceable even after its SceneAccel is gone.
struct AccelState::Shared {
  RTCDevice device = nullptr;
  RTCScene static_scene = nullptr;                 // null when every object is dynamic
  std::vector<std::uint32_t> static_geometry_object;  // static scene geomID -> object
  std::vector<std::uint32_t> dynamic_objects;      // rigid objects with their own bottom-level scene
  std::vector<RTCScene> dynamic_scenes;            // parallel to dynamic_objects
  // Deforming objects: their bottom levels change every frame, so each top level owns its own
  // (a frame in flight must not see another frame's pose).
  std::vector<std::uint32_t> deforming_objects;
  std::vector<std::uint32_t> instance_object;      // top-level geomID -> object (kNoObject: static instance)
  int packet_width = 1;

  ~Shared() {
    for (RTCScene s : dynamic_scenes) rtcReleaseScene(s);
    if (static_scene) rtcReleaseScene(static_scene);
    if (device) rtcReleaseDevice(device);
  }
};

struct AccelState::TopLevel {
  RTCScene scene = nullptr;
  std::vector<RTCGeometry> instances;  // by top-level geomID
  std::vector<RTCScene> deforming_scenes;        // parallel to Shared::deforming_objects
  std::vector<RTCGeometry> deforming_geometries;  // their one triangle geometry each
  std::uint64_t geometry_version = 0;
  bool built = false;
  ~TopLevel() {
    for (RTCGeometry g : instances) rtcReleaseGeometry(g);
    for (RTCGeometry g : deforming_geometries) rtcReleaseGeometry(g);
    for (RTCScene s : deforming_scenes) rtcReleaseScene(s);
    if (scene) rtcReleaseScene(scene);
  }
};

AccelState::~AccelState() = default;

int AccelState::native_packet_width() const { return shared_->packet_width; }

std::uint32_t AccelState::object_of(const RTCHit& hit) const {
  const unsigned instance = hit.instID[0];
  if (instance == RTC_INVALID_GEOMETRY_ID) return shared_->static_geometry_object[hit.geomID];
  const std::uint32_t object = shared_->instance_object[instance];
  return object == kNoObject ? shared_->static_geometry_object[hit.geomID] : object;
}

SurfaceHit AccelState::surface(const RTCHit& hit, const glm::vec3& ray_direction, float ray_t,
                               float cone_spread) const {
  return surface(object_of(hit), hit.primID, hit.u, hit.v, ray_direction, ray_t, cone_spread);
}

SurfaceHit AccelState::surface(std::uint32_t object_index, std::uint32_t triangle, float u, float v,
                               const glm::vec3& ray_direction, float ray_t, float cone_spread) const {
  const scene::Object& object = scene_->objects[object_index];
  const scene::TriangleMesh& mesh = object.mesh;
  const glm::uvec3 corners = mesh.triangles[triangle];
  const float w = 1.0f - u - v;
  SurfaceHit s;
  s.object = object_index;
  s.triangle = triangle;
  s.material = mesh.triangle_materials[triangle];
  const std::vector<glm::vec3>& positions = state_.positions(object, object_index);
  const std::vector<glm::vec3>& normals = state_.normals(object, object_index);
  const glm::vec3 p0 = positions[corners.x], p1 = positions[corners.y], p2 = positions[corners.z];
  s.object_position = w * p0 + u * p1 + v * p2;
  const glm::mat4& m = state_.object_transforms[object_index];
  const glm::mat3& normal_matrix = normal_matrices_[object_index];
  s.position = object.dynamic ? glm::vec3(m * glm::vec4(s.object_position, 1.0f)) : s.object_position;
  const glm::vec3 edge1 = p1 - p0, edge2 = p2 - p0;
  const glm::vec3 world_edge1 = object.dynamic ? glm::mat3(m) * edge1 : edge1;
  const glm::vec3 world_edge2 = object.dynamic ? glm::mat3(m) * edge2 : edge2;
  const glm::vec3 world_cross = glm::cross(world_edge1, world_edge2);
  const float world_double_area = glm::length(world_cross);
  glm::vec3 geometric = world_double_area > 0.0f ? world_cross / world_double_area : glm::vec3(0.0f, 1.0f, 0.0f);
  glm::vec3 shading = w * normals[corners.x] + u * normals[corners.y] + v * normals[corners.z];
  if (object.dynamic) shading = normal_matrix * shading;
  const float shading_length = glm::length(shading);
  shading = shading_length > 0.0f ? shading / shading_length : geometric;
  s.front_face = glm::dot(geometric, ray_direction) < 0.0f;
  if (!s.front_face) geometric = -geometric;
  if (glm::dot(shading, geometric) < 0.0f) shading = -shading;
  s.geometric_normal = geometric;
  s.shading_normal = shading;
  s.uv = w * mesh.uvs[corners.x] + u * mesh.uvs[corners.y] + v * mesh.uvs[corners.z];

  // Ray-cone footprint: the cone's width at the hit, widened by the slant, converted to UV units
  // by the triangle's UV-to-world area ratio.
  const float direction_length = glm::length(ray_direction);
  const float width = ray_t * direction_length * cone_spread;
  const glm::vec2 uv_edge1 = mesh.uvs[corners.y] - mesh.uvs[corners.x];
  const glm::vec2 uv_edge2 = mesh.uvs[corners.z] - mesh.uvs[corners.x];
  const float uv_double_area = std::abs(uv_edge1.x * uv_edge2.y - uv_edge1.y * uv_edge2.x);
  const float cosine = std::max(std::abs(glm::dot(geometric, ray_direction)) / direction_length, 0.05f);
  const float footprint =
      world_double_area > 0.0f ? width * std::sqrt(uv_double_area / world_double_area) / std::sqrt(cosine) : 0.0f;
  const scene::Material& material = scene_->materials[s.material];
  s.albedo = material.albedo_at(s.uv, footprint, scene_->textures);
  if (!mesh.colors.empty())
    s.albedo *= w * mesh.colors[corners.x] + u * mesh.colors[corners.y] + v * mesh.colors[corners.z];
  s.emission = s.front_face ? material.emission : glm::vec3(0.0f);
  return s;
}

bool AccelState::intersect(const glm::vec3& origin, const glm::vec3& direction, float t_near, float t_far, RTCHit* hit,
                           float* ray_t) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rayhit;
  rayhit.ray.org_x = origin.x;
  rayhit.ray.org_y = origin.y;
  rayhit.ray.org_z = origin.z;
  rayhit.ray.dir_x = direction.x;
  rayhit.ray.dir_y = direction.y;
  rayhit.ray.dir_z = direction.z;
  rayhit.ray.tnear = t_near;
  rayhit.ray.tfar = t_far;
  rayhit.ray.time = 0.0f;
  rayhit.ray.mask = 0xffffffffu;
  rayhit.ray.id = 0;
  rayhit.ray.flags = 0;
  rayhit.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rayhit.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(top_, &context, &rayhit);
  if (rayhit.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
  if (hit) *hit = rayhit.hit;
  if (ray_t) *ray_t = rayhit.ray.tfar;
  return true;
}

namespace {

// rtcIntersect16/rtcOccluded16 run natively only where Embree has 16-wide kernels (AVX-512).
// Elsewhere Embree emulates them as a ray stream, which takes a ray's activity from
// tnear <= tfar and ignores the valid mask: the lanes a caller left unset would be traced
// (with whatever they hold; Embree's own checks abort on non-finite ones). So on narrower
// machines a 16-wide packet goes to the native width instead, one part per group of lanes
// with a valid ray, each part copied in and its results copied back.
template <class Small, class Large>
void copy_ray_lanes(Small& to, const Large& from, int first, int width) {
  for (int i = 0; i < width; ++i) {
    const int j = first + i;
    to.org_x[i] = from.org_x[j], to.org_y[i] = from.org_y[j], to.org_z[i] = from.org_z[j];
    to.tnear[i] = from.tnear[j];
    to.dir_x[i] = from.dir_x[j], to.dir_y[i] = from.dir_y[j], to.dir_z[i] = from.dir_z[j];
    to.time[i] = from.time[j];
    to.tfar[i] = from.tfar[j];
    to.mask[i] = from.mask[j], to.id[i] = from.id[j], to.flags[i] = from.flags[j];
  }
}

bool any_valid(const int* valid, int count) {
  for (int i = 0; i < count; ++i)
    if (valid[i]) return true;
  return false;
}

template <int Width, class Packet, class Large, class Call>
void occluded_by_parts(const int* valid, Large& rays, Call&& call) {
  constexpr int size = sizeof(rays.tfar) / sizeof(rays.tfar[0]);
  for (int first = 0; first < size; first += Width) {
    if (!any_valid(valid + first, Width)) continue;
    alignas(64) Packet part;
    copy_ray_lanes(part, rays, first, Width);
    call(valid + first, part);
    for (int i = 0; i < Width; ++i) rays.tfar[first + i] = part.tfar[i];
  }
}

template <int Width, class Packet, class Call>
void intersect_by_parts(const int* valid, RTCRayHit16& rays, Call&& call) {
  for (int first = 0; first < 16; first += Width) {
    if (!any_valid(valid + first, Width)) continue;
    alignas(64) Packet part;
    copy_ray_lanes(part.ray, rays.ray, first, Width);
    for (int i = 0; i < Width; ++i) {
      part.hit.geomID[i] = rays.hit.geomID[first + i];
      part.hit.instID[0][i] = rays.hit.instID[0][first + i];
    }
    call(valid + first, part);
    for (int i = 0; i < Width; ++i) {
      const int j = first + i;
      rays.ray.tfar[j] = part.ray.tfar[i];
      rays.hit.Ng_x[j] = part.hit.Ng_x[i], rays.hit.Ng_y[j] = part.hit.Ng_y[i], rays.hit.Ng_z[j] = part.hit.Ng_z[i];
      rays.hit.u[j] = part.hit.u[i], rays.hit.v[j] = part.hit.v[i];
      rays.hit.primID[j] = part.hit.primID[i], rays.hit.geomID[j] = part.hit.geomID[i];
      rays.hit.instID[0][j] = part.hit.instID[0][i];
    }
  }
}

}  // namespace

void AccelState::intersect16(const int* valid, RTCRayHit16& rays, bool coherent) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  if (coherent) context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  switch (shared_->packet_width) {
    case 16:
      rtcIntersect16(valid, top_, &context, &rays);
      return;
    case 8:
      intersect_by_parts<8, RTCRayHit8>(valid, rays, [&](const int* v, RTCRayHit8& part) {
        rtcIntersect8(v, top_, &context, &part);
      });
      return;
    default:
      intersect_by_parts<4, RTCRayHit4>(valid, rays, [&](const int* v, RTCRayHit4& part) {
        rtcIntersect4(v, top_, &context, &part);
      });
  }
}

void AccelState::intersect_stream(RTCRayHit* rays, unsigned count, bool coherent) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  if (coherent) context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  rtcIntersect1M(top_, &context, rays, count, sizeof(RTCRayHit));
}

bool AccelState::occluded(const glm::vec3& origin, const glm::vec3& direction, float t_near, float t_far) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRay ray;
  ray.org_x = origin.x;
  ray.org_y = origin.y;
  ray.org_z = origin.z;
  ray.dir_x = direction.x;
  ray.dir_y = direction.y;
  ray.dir_z = direction.z;
  ray.tnear = t_near;
  ray.tfar = t_far;
  ray.time = 0.0f;
  ray.mask = 0xffffffffu;
  ray.id = 0;
  ray.flags = 0;
  rtcOccluded1(top_, &context, &ray);
  return ray.tfar < 0.0f;
}

void AccelState::occluded16(const int* valid, RTCRay16& rays, bool coherent) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  if (coherent) context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  switch (shared_->packet_width) {
    case 16:
      rtcOccluded16(valid, top_, &context, &rays);
      return;
    case 8:
      occluded_by_parts<8, RTCRay8>(valid, rays, [&](const int* v, RTCRay8& part) {
        rtcOccluded8(v, top_, &context, &part);
      });
      return;
    default:
      occluded_by_parts<4, RTCRay4>(valid, rays, [&](const int* v, RTCRay4& part) {
        rtcOccluded4(v, top_, &context, &part);
      });
  }
}

void AccelState::occluded8(const int* valid, RTCRay8& rays, bool coherent) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  if (coherent) context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  if (shared_->packet_width >= 8) {
    rtcOccluded8(valid, top_, &context, &rays);
    return;
  }
  occluded_by_parts<4, RTCRay4>(valid, rays, [&](const int* v, RTCRay4& part) { rtcOccluded4(v, top_, &context, &part); });
}

void AccelState::occluded_stream(RTCRay* rays, unsigned count) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  rtcOccluded1M(top_, &context, rays, count, sizeof(RTCRay));
}

// ---------------------------------------------------------------------------------------------

// The bottom levels of one scene: Embree device, static BVH and one BVH per dynamic object.
std::shared_ptr<AccelState::Shared> SceneAccel::build_bottom_levels(const scene::Scene& scene) {
  auto shared_pointer = std::make_shared<AccelState::Shared>();
  AccelState::Shared& shared = *shared_pointer;
  shared.device = rtcNewDevice(nullptr);
  if (!shared.device) throw std::runtime_error(fmt::format("cannot create an Embree device (error {})",
                                                           static_cast<int>(rtcGetDeviceError(nullptr))));
  rtcSetDeviceErrorFunction(shared.device, embree_error, nullptr);
  if (rtcGetDeviceProperty(shared.device, RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED)) shared.packet_width = 16;
  else if (rtcGetDeviceProperty(shared.device, RTC_DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED)) shared.packet_width = 8;
  else if (rtcGetDeviceProperty(shared.device, RTC_DEVICE_PROPERTY_NATIVE_RAY4_SUPPORTED)) shared.packet_width = 4;

  for (std::uint32_t o = 0; o < scene.objects.size(); ++o) {
    const scene::Object& object = scene.objects[o];
    if (object.mesh.triangles.empty()) continue;
    if (object.deforms()) {
      shared.deforming_objects.push_back(o);
    } else if (object.dynamic) {
      RTCScene blas = rtcNewScene(shared.device);
      rtcSetSceneBuildQuality(blas, RTC_BUILD_QUALITY_HIGH);
      RTCGeometry geometry = make_triangle_geometry(shared.device, object.mesh, RTC_BUILD_QUALITY_HIGH);
      rtcAttachGeometryByID(blas, geometry, 0);
      rtcReleaseGeometry(geometry);
      rtcCommitScene(blas);
      shared.dynamic_objects.push_back(o);
      shared.dynamic_scenes.push_back(blas);
    } else {
      if (!shared.static_scene) {
        shared.static_scene = rtcNewScene(shared.device);
        rtcSetSceneBuildQuality(shared.static_scene, RTC_BUILD_QUALITY_HIGH);
      }
      RTCGeometry geometry = make_triangle_geometry(shared.device, object.mesh, RTC_BUILD_QUALITY_HIGH);
      rtcAttachGeometryByID(shared.static_scene, geometry, static_cast<unsigned>(shared.static_geometry_object.size()));
      rtcReleaseGeometry(geometry);
      shared.static_geometry_object.push_back(o);
    }
  }
  if (shared.static_scene) rtcCommitScene(shared.static_scene);
  if (shared.static_scene) shared.instance_object.push_back(kNoObject);
  for (std::uint32_t o : shared.dynamic_objects) shared.instance_object.push_back(o);
  for (std::uint32_t o : shared.deforming_objects) shared.instance_object.push_back(o);
  return shared_pointer;
}

// Bottom levels are read-only once committed (only top levels are re-committed per state), so
// every SceneAccel over the same Scene (the sessions of `r2m serve`, each with its own pipeline)
// traces the same ones. A live Shared implies a live Scene (every holder of one holds the
// other), so a scene's address cannot be reused while its entry is alive.
std::shared_ptr<AccelState::Shared> SceneAccel::bottom_levels_of(const scene::Scene& scene, bool& built) {
  static std::mutex mutex;
  static std::map<const scene::Scene*, std::weak_ptr<AccelState::Shared>> cache;
  std::lock_guard lock(mutex);
  std::erase_if(cache, [](const auto& entry) { return entry.second.expired(); });
  if (auto found = cache.find(&scene); found != cache.end())
    if (auto shared = found->second.lock()) {
      built = false;
      return shared;
    }
  auto shared = build_bottom_levels(scene);
  cache[&scene] = shared;
  built = true;
  return shared;
}

SceneAccel::SceneAccel(std::shared_ptr<const scene::Scene> scene, AccelOptions options)
    : scene_(std::move(scene)), options_(options) {
  const auto start = std::chrono::steady_clock::now();
  bool built = false;
  shared_ = bottom_levels_of(*scene_, built);
  const AccelState::Shared& shared = *shared_;
  static_build_ms_ = built ? std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count()
                           : 0.0;
  if (built)
    spdlog::info("accel: {} static objects in one BVH, {} dynamic instances, {} deforming, built in {:.1f} ms, "
                 "native packets {}",
                 shared.static_geometry_object.size(), shared.dynamic_objects.size(), shared.deforming_objects.size(),
                 static_build_ms_, shared.packet_width);
}

bool SceneAccel::shares_bottom_levels_with(const SceneAccel& other) const { return shared_ == other.shared_; }

SceneAccel::~SceneAccel() = default;

std::size_t SceneAccel::top_level_count() const {
  std::lock_guard lock(mutex_);
  return pool_.size();
}

std::shared_ptr<const AccelState> SceneAccel::update(const scene::SceneState& state) {
  if (state.object_transforms.size() != scene_->objects.size())
    throw std::invalid_argument("accel: scene state does not belong to this scene");
  std::shared_ptr<AccelState> result(new AccelState());
  result->scene_ = scene_;
  result->state_ = state;
  result->shared_ = shared_;
  result->normal_matrices_.reserve(state.object_transforms.size());
  result->inverse_transforms_.reserve(state.object_transforms.size());
  for (const glm::mat4& m : state.object_transforms) {
    result->normal_matrices_.push_back(glm::transpose(glm::inverse(glm::mat3(m))));
    result->inverse_transforms_.push_back(glm::inverse(m));
  }

  AccelState::Shared& shared = *shared_;
  if (shared.dynamic_objects.empty() && shared.deforming_objects.empty()) {
    // Nothing moves: trace the static scene itself; committed once, never touched again.
    result->top_ = shared.static_scene;
    return result;
  }

  std::lock_guard lock(mutex_);
  // A pool entry is free when only the pool still holds it: no state in flight traces it.
  std::shared_ptr<AccelState::TopLevel> top;
  for (const auto& entry : pool_) {
    if (entry.use_count() == 1 && entry->geometry_version == state.geometry_version && entry->built) {
      top = entry;  // already at this state: reuse without committing anything
      break;
    }
  }
  if (!top) {
    for (const auto& entry : pool_)
      if (entry.use_count() == 1) {
        top = entry;
        break;
      }
  }
  if (!top) {
    top = std::make_shared<AccelState::TopLevel>();
    top->scene = rtcNewScene(shared.device);
    const bool refit = options_.update == UpdateMode::refit;
    rtcSetSceneFlags(top->scene, refit ? RTC_SCENE_FLAG_DYNAMIC : RTC_SCENE_FLAG_NONE);
    rtcSetSceneBuildQuality(top->scene, refit ? RTC_BUILD_QUALITY_LOW : RTC_BUILD_QUALITY_MEDIUM);
    // A deforming mesh keeps its triangles and moves its vertices: refitting its BVH to each
    // pose keeps it valid (if looser as the pose departs from the first one) at a fraction of a
    // rebuild; `rebuild` builds it anew per pose, as it does the top level.
    for (std::uint32_t object : shared.deforming_objects) {
      RTCScene blas = rtcNewScene(shared.device);
      rtcSetSceneFlags(blas, refit ? RTC_SCENE_FLAG_DYNAMIC : RTC_SCENE_FLAG_NONE);
      rtcSetSceneBuildQuality(blas, refit ? RTC_BUILD_QUALITY_LOW : RTC_BUILD_QUALITY_MEDIUM);
      RTCGeometry geometry = make_triangle_geometry(shared.device, scene_->objects[object].mesh,
                                                    refit ? RTC_BUILD_QUALITY_REFIT : RTC_BUILD_QUALITY_MEDIUM,
                                                    &state.positions(scene_->objects[object], object));
      rtcAttachGeometryByID(blas, geometry, 0);
      rtcCommitScene(blas);
      top->deforming_scenes.push_back(blas);
      top->deforming_geometries.push_back(geometry);
    }
    const std::size_t first_deforming = shared.instance_object.size() - shared.deforming_objects.size();
    for (std::size_t i = 0; i < shared.instance_object.size(); ++i) {
      RTCGeometry instance = rtcNewGeometry(shared.device, RTC_GEOMETRY_TYPE_INSTANCE);
      const bool is_static = shared.instance_object[i] == kNoObject;
      const std::size_t dynamic_index = is_static ? 0 : i - (shared.static_scene ? 1 : 0);
      rtcSetGeometryInstancedScene(instance, is_static            ? shared.static_scene
                                             : i >= first_deforming ? top->deforming_scenes[i - first_deforming]
                                                                    : shared.dynamic_scenes[dynamic_index]);
      rtcSetGeometryTimeStepCount(instance, 1);
      const glm::mat4 identity(1.0f);
      rtcSetGeometryTransform(instance, 0, RTC_FORMAT_FLOAT4X4_COLUMN_MAJOR, &identity[0][0]);
      if (refit) rtcSetGeometryBuildQuality(instance, RTC_BUILD_QUALITY_REFIT);
      rtcCommitGeometry(instance);
      rtcAttachGeometryByID(top->scene, instance, static_cast<unsigned>(i));
      top->instances.push_back(instance);
    }
    pool_.push_back(top);
  }
  if (!top->built || top->geometry_version != state.geometry_version) {
    for (std::size_t d = 0; d < shared.deforming_objects.size(); ++d) {
      const std::uint32_t object = shared.deforming_objects[d];
      const std::vector<glm::vec3>& pose = state.positions(scene_->objects[object], object);
      RTCGeometry geometry = top->deforming_geometries[d];
      std::memcpy(rtcGetGeometryBufferData(geometry, RTC_BUFFER_TYPE_VERTEX, 0), pose.data(),
                  pose.size() * sizeof(glm::vec3));
      rtcUpdateGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0);
      rtcCommitGeometry(geometry);
      rtcCommitScene(top->deforming_scenes[d]);
    }
    for (std::size_t i = 0; i < shared.instance_object.size(); ++i) {
      const std::uint32_t object = shared.instance_object[i];
      if (object == kNoObject) continue;
      const glm::mat4& m = state.object_transforms[object];
      rtcSetGeometryTransform(top->instances[i], 0, RTC_FORMAT_FLOAT4X4_COLUMN_MAJOR, &m[0][0]);
      rtcCommitGeometry(top->instances[i]);
    }
    rtcCommitScene(top->scene);
    top->geometry_version = state.geometry_version;
    top->built = true;
  }
  result->top_level_ = top;
  result->top_ = top->scene;
  return result;
}

}  // namespace r2m::accel
