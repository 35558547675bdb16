#include "nodes/camera/eye_ray_tracing.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "nodes/camera/specular_chain.h"

namespace r2m::camera {

namespace {

constexpr int kMacroblock = 16;

struct FrameSetup {
  const accel::AccelState* accel;
  scene::CameraState camera;
  int width;
  int height;
  float cone_spread;
  GBuffer* gbuffer;
  float tan_half;
  float aspect;
  bool follows_specular;  // some material has a specular lobe and the options allow bounces
  SpecularChainOptions chain;
};

// CameraState::ray_direction with the per-frame tangent hoisted out (same arithmetic, same bits).
glm::vec3 pixel_direction(const FrameSetup& setup, int x, int y) {
  const float px = static_cast<float>(x) + 0.5f, py = static_cast<float>(y) + 0.5f;
  const float sx = (2.0f * px / static_cast<float>(setup.width) - 1.0f) * setup.tan_half * setup.aspect;
  const float sy = (1.0f - 2.0f * py / static_cast<float>(setup.height)) * setup.tan_half;
  return setup.camera.forward + sx * setup.camera.right + sy * setup.camera.up;
}

// Moeller-Trumbore against one triangle: the exact (t, u, v) of a hit Embree reported, computed
// the same way whatever kernel found it. Returns false if the ray misses it (a grazing edge
// hit can, by rounding); the caller then keeps Embree's values.
bool reintersect(const glm::vec3& origin, const glm::vec3& direction, const glm::vec3& p0, const glm::vec3& p1,
                 const glm::vec3& p2, float& t, float& u, float& v) {
  const glm::vec3 edge1 = p1 - p0, edge2 = p2 - p0;
  const glm::vec3 p = glm::cross(direction, edge2);
  const float determinant = glm::dot(edge1, p);
  if (determinant == 0.0f || !std::isfinite(determinant)) return false;
  const float inverse = 1.0f / determinant;
  const glm::vec3 s = origin - p0;
  const float uu = glm::dot(s, p) * inverse;
  const glm::vec3 q = glm::cross(s, edge1);
  const float vv = glm::dot(direction, q) * inverse;
  const float tt = glm::dot(edge2, q) * inverse;
  if (!(tt > 0.0f) || !std::isfinite(tt)) return false;
  t = tt;
  u = std::clamp(uu, 0.0f, 1.0f);
  v = std::clamp(vv, 0.0f, 1.0f - u);
  return true;
}

// A pixel whose first surface is a mirror or glass: the shading's fields from the end of its
// specular path, the motion's from the mirror image point (see gbuffer.h).
void store_specular_path(const FrameSetup& setup, std::size_t i, const scene::Object& object,
                         const accel::SurfaceHit& first, const glm::vec3& direction, float t) {
  GBuffer& g = *setup.gbuffer;
  const float direction_length = glm::length(direction);
  const SpecularChainEnd end = follow_specular_chain(*setup.accel, first, direction / direction_length,
                                                     t * direction_length, setup.cone_spread, setup.chain);
  g.position[i] = end.surface.position;
  g.shading_normal[i] = end.surface.shading_normal;
  g.geometric_normal[i] = end.surface.geometric_normal;
  g.albedo[i] = end.albedo;
  g.emission[i] = end.emission;
  g.specular_bounces[i] = static_cast<std::uint8_t>(std::min(end.bounces, 255));
  if (end.bounces == 0 || object.deforms()) {
    g.object_position[i] = first.object_position;
    g.view_depth[i] = t;
    g.distance[i] = t * direction_length;
    return;
  }
  // The direction's forward component is 1, so a point s along it has view depth s.
  const float along = end.length / direction_length;
  const glm::vec3 image = setup.camera.position + along * direction;
  g.object_position[i] =
      object.dynamic ? glm::vec3(setup.accel->object_inverse_transform(first.object) * glm::vec4(image, 1.0f)) : image;
  g.view_depth[i] = along;
  g.distance[i] = end.length;
}

// Writes one pixel from a hit (or a miss when geom_id is invalid).
void store_pixel(const FrameSetup& setup, int x, int y, const glm::vec3& direction, unsigned geom_id,
                 unsigned inst_id, unsigned prim_id, float t, float u, float v) {
  GBuffer& g = *setup.gbuffer;
  const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(setup.width) + static_cast<std::size_t>(x);
  if (geom_id == RTC_INVALID_GEOMETRY_ID) {
    g.position[i] = g.object_position[i] = g.shading_normal[i] = g.geometric_normal[i] = g.albedo[i] = g.emission[i] =
        glm::vec3(0.0f);
    g.barycentric[i] = glm::vec2(0.0f);
    g.view_depth[i] = g.distance[i] = std::numeric_limits<float>::infinity();
    g.object_id[i] = g.primitive_id[i] = kNoHit;
    g.specular_bounces[i] = 0;
    return;
  }
  const accel::AccelState& accel = *setup.accel;
  RTCHit hit;
  hit.geomID = geom_id;
  hit.instID[0] = inst_id;
  hit.primID = prim_id;
  const std::uint32_t object_index = accel.object_of(hit);
  const scene::Object& object = accel.scene().objects[object_index];
  const glm::uvec3 corners = object.mesh.triangles[prim_id];
  glm::vec3 origin = setup.camera.position, object_direction = direction;
  if (object.dynamic) {
    const glm::mat4& inverse = accel.object_inverse_transform(object_index);
    origin = glm::vec3(inverse * glm::vec4(origin, 1.0f));
    object_direction = glm::mat3(inverse) * direction;
  }
  const std::vector<glm::vec3>& positions = accel.object_positions(object_index);
  reintersect(origin, object_direction, positions[corners.x], positions[corners.y], positions[corners.z], t, u, v);
  const accel::SurfaceHit s = accel.surface(object_index, prim_id, u, v, direction, t, setup.cone_spread);
  g.barycentric[i] = glm::vec2(u, v);
  g.object_id[i] = object_index;
  g.primitive_id[i] = prim_id;
  if (setup.follows_specular && accel.scene().materials[s.material].specular()) {
    store_specular_path(setup, i, object, s, direction, t);
    return;
  }
  g.specular_bounces[i] = 0;
  g.position[i] = s.position;
  g.object_position[i] = s.object_position;
  g.shading_normal[i] = s.shading_normal;
  g.geometric_normal[i] = s.geometric_normal;
  g.albedo[i] = s.albedo;
  g.emission[i] = s.emission;
  g.view_depth[i] = t;  // the direction's forward component is 1
  g.distance[i] = t * glm::length(direction);
}

void fill_ray(RTCRay& ray, const glm::vec3& origin, const glm::vec3& direction, unsigned id) {
  ray.org_x = origin.x;
  ray.org_y = origin.y;
  ray.org_z = origin.z;
  ray.dir_x = direction.x;
  ray.dir_y = direction.y;
  ray.dir_z = direction.z;
  ray.tnear = 0.0f;
  ray.tfar = std::numeric_limits<float>::infinity();
  ray.time = 0.0f;
  ray.mask = 0xffffffffu;
  ray.id = id;
  ray.flags = 0;
}

template <int Width, class RayHitN>
void trace_packet(const FrameSetup& setup, RTCIntersectContext& context, int x0, int y0, int tile_w, int tile_h) {
  static_assert(Width == 4 || Width == 8 || Width == 16);
  alignas(64) int valid[Width];
  alignas(64) RayHitN packet;
  glm::vec3 directions[Width];
  const glm::vec3 origin = setup.camera.position;
  for (int lane = 0; lane < Width; ++lane) {
    const int x = x0 + lane % tile_w, y = y0 + lane / tile_w;
    valid[lane] = (x < setup.width && y < setup.height) ? -1 : 0;
    const glm::vec3 d = valid[lane] ? pixel_direction(setup, x, y) : glm::vec3(0.0f, 0.0f, 1.0f);
    directions[lane] = d;
    packet.ray.org_x[lane] = origin.x;
    packet.ray.org_y[lane] = origin.y;
    packet.ray.org_z[lane] = origin.z;
    packet.ray.dir_x[lane] = d.x;
    packet.ray.dir_y[lane] = d.y;
    packet.ray.dir_z[lane] = d.z;
    packet.ray.tnear[lane] = 0.0f;
    packet.ray.tfar[lane] = std::numeric_limits<float>::infinity();
    packet.ray.time[lane] = 0.0f;
    packet.ray.mask[lane] = 0xffffffffu;
    packet.ray.id[lane] = static_cast<unsigned>(lane);
    packet.ray.flags[lane] = 0;
    packet.hit.geomID[lane] = RTC_INVALID_GEOMETRY_ID;
    packet.hit.instID[0][lane] = RTC_INVALID_GEOMETRY_ID;
  }
  if constexpr (Width == 16) rtcIntersect16(valid, setup.accel->handle(), &context, &packet);
  else if constexpr (Width == 8) rtcIntersect8(valid, setup.accel->handle(), &context, &packet);
  else rtcIntersect4(valid, setup.accel->handle(), &context, &packet);
  (void)tile_h;
  for (int lane = 0; lane < Width; ++lane) {
    if (!valid[lane]) continue;
    store_pixel(setup, x0 + lane % tile_w, y0 + lane / tile_w, directions[lane], packet.hit.geomID[lane],
                packet.hit.instID[0][lane], packet.hit.primID[lane], packet.ray.tfar[lane], packet.hit.u[lane],
                packet.hit.v[lane]);
  }
}

void trace_macroblock(const FrameSetup& setup, TraceMode mode, int packet_width, int block_x, int block_y) {
  const int x_begin = block_x * kMacroblock, y_begin = block_y * kMacroblock;
  const int x_end = std::min(x_begin + kMacroblock, setup.width), y_end = std::min(y_begin + kMacroblock, setup.height);
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  switch (mode) {
    case TraceMode::packet: {
      // Square-ish tiles keep a packet's rays coherent: 4x4, 4x2 or 2x2 pixels.
      const int tile_w = packet_width == 4 ? 2 : 4;
      const int tile_h = packet_width / tile_w;
      for (int y = y_begin; y < y_end; y += tile_h) {
        for (int x = x_begin; x < x_end; x += tile_w) {
          if (packet_width == 16) trace_packet<16, RTCRayHit16>(setup, context, x, y, tile_w, tile_h);
          else if (packet_width == 8) trace_packet<8, RTCRayHit8>(setup, context, x, y, tile_w, tile_h);
          else trace_packet<4, RTCRayHit4>(setup, context, x, y, tile_w, tile_h);
        }
      }
      break;
    }
    case TraceMode::stream: {
      RTCRayHit rays[kMacroblock * kMacroblock];
      glm::vec3 directions[kMacroblock * kMacroblock];
      unsigned count = 0;
      for (int y = y_begin; y < y_end; ++y) {
        for (int x = x_begin; x < x_end; ++x, ++count) {
          directions[count] = pixel_direction(setup, x, y);
          fill_ray(rays[count].ray, setup.camera.position, directions[count], count);
          rays[count].hit.geomID = RTC_INVALID_GEOMETRY_ID;
          rays[count].hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
        }
      }
      rtcIntersect1M(setup.accel->handle(), &context, rays, count, sizeof(RTCRayHit));
      count = 0;
      for (int y = y_begin; y < y_end; ++y)
        for (int x = x_begin; x < x_end; ++x, ++count)
          store_pixel(setup, x, y, directions[count], rays[count].hit.geomID, rays[count].hit.instID[0],
                      rays[count].hit.primID, rays[count].ray.tfar, rays[count].hit.u, rays[count].hit.v);
      break;
    }
    case TraceMode::single: {
      for (int y = y_begin; y < y_end; ++y) {
        for (int x = x_begin; x < x_end; ++x) {
          RTCRayHit ray;
          const glm::vec3 direction = pixel_direction(setup, x, y);
          fill_ray(ray.ray, setup.camera.position, direction, 0);
          ray.hit.geomID = RTC_INVALID_GEOMETRY_ID;
          ray.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
          rtcIntersect1(setup.accel->handle(), &context, &ray);
          store_pixel(setup, x, y, direction, ray.hit.geomID, ray.hit.instID[0], ray.hit.primID, ray.ray.tfar,
                      ray.hit.u, ray.hit.v);
        }
      }
      break;
    }
  }
}

}  // namespace

int resolve_packet_width(const accel::AccelState& accel, int requested) {
  if (requested == 16 || requested == 8 || requested == 4) return requested;
  return std::max(4, accel.native_packet_width());
}

EyeRayStatistics trace_eye_rays(const accel::AccelState& accel, const EyeRayOptions& options, int frame,
                                GBuffer& gbuffer) {
  return trace_eye_rays(accel, accel.state(), options, frame, gbuffer);
}

EyeRayStatistics trace_eye_rays(const accel::AccelState& accel, const scene::SceneState& state,
                                const EyeRayOptions& options, int frame, GBuffer& gbuffer) {
  if (state.geometry_version != accel.state().geometry_version)
    throw std::invalid_argument("trace_eye_rays: the acceleration structure is not at this state's geometry");
  if (gbuffer.width != options.width || gbuffer.height != options.height) gbuffer.resize(options.width, options.height);
  gbuffer.frame = frame;
  gbuffer.time = state.time;
  gbuffer.scene = accel.scene_ptr();
  gbuffer.camera = state.camera;
  gbuffer.scene_version = state.version;

  FrameSetup setup{&accel,
                   state.camera,
                   options.width,
                   options.height,
                   state.camera.pixel_spread(options.height),
                   &gbuffer,
                   std::tan(0.5f * state.camera.fov_y),
                   static_cast<float>(options.width) / static_cast<float>(options.height),
                   false,
                   {}};
  const scene::Scene& scene = accel.scene();
  setup.follows_specular = options.specular_bounces > 0 &&
                           std::any_of(scene.materials.begin(), scene.materials.end(),
                                       [](const scene::Material& m) { return m.specular(); });
  if (setup.follows_specular) {
    setup.chain.max_bounces = options.specular_bounces;
    // Relative to the scene's size, as the shading's shadow-ray offsets are.
    setup.chain.ray_offset = 1e-5f * std::max(scene.bounds(state).diagonal(), 1e-6f);
  }
  const int packet_width = resolve_packet_width(accel, options.packet_width);
  const graph::RowBand rows = options.rows.clamped(options.height);
  const int blocks_x = (options.width + kMacroblock - 1) / kMacroblock;
  const int first_block_row = rows.begin / kMacroblock;
  const int blocks_y = std::max(0, (rows.end + kMacroblock - 1) / kMacroblock - first_block_row);
  tbb::parallel_for(tbb::blocked_range<int>(0, blocks_x * blocks_y), [&](const tbb::blocked_range<int>& range) {
    for (int block = range.begin(); block != range.end(); ++block)
      trace_macroblock(setup, options.mode, packet_width, block % blocks_x, first_block_row + block / blocks_x);
  });

  EyeRayStatistics statistics;
  statistics.rays = static_cast<std::uint64_t>(options.width) * static_cast<std::uint64_t>(rows.rows());
  for (std::size_t i = static_cast<std::size_t>(rows.begin) * options.width;
       i < static_cast<std::size_t>(rows.end) * options.width; ++i) {
    statistics.hits += gbuffer.object_id[i] != kNoHit ? 1 : 0;
    statistics.specular_pixels += gbuffer.specular_bounces[i] > 0 ? 1 : 0;
  }
  statistics.packet_width = options.mode == TraceMode::packet ? packet_width : 0;
  return statistics;
}

}  // namespace r2m::camera
