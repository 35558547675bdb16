#pragma once
// Eye paths through ideal mirrors and glass (scene::Material's specular lobes) to the surface the
// diffuse shading takes. One path per pixel, so the G-buffer stays one surface per pixel: at each
// hit the path follows the strongest of the diffuse, reflected and transmitted lobes (Fresnel
// weighted, nodes/scene/specular.h), and the lobes it leaves are lost. It stops at a surface
// whose diffuse lobe is the strongest, after `max_bounces` specular events (that surface is then
// shaded as its diffuse part), or when it leaves the scene (nothing is seen: black).
#include "nodes/accel/accel.h"

namespace r2m::camera {

struct SpecularChainOptions {
  int max_bounces = 8;
  float ray_offset = 1e-4f;  // how far a continuing ray starts off its surface (world units)
};

struct SpecularChainEnd {
  accel::SurfaceHit surface;  // what the diffuse shading sees: the last surface of the path
  glm::vec3 albedo{0.0f};     // its albedo times the path's throughput (0 when the path escaped)
  glm::vec3 emission{0.0f};   // emission seen along the path, each surface's times the throughput to it
  float length = 0.0f;        // the path's length from the eye, unfolded
  int bounces = 0;            // specular events followed
  bool escaped = false;       // the last ray met nothing
};

// `first` is the eye ray's hit at `first_distance` along the unit `direction`. `cone_spread` is
// the ray cone's growth per unit length (texture footprints grow with the unfolded length, as
// they do past a plane mirror).
SpecularChainEnd follow_specular_chain(const accel::AccelState& accel, const accel::SurfaceHit& first,
                                       const glm::vec3& direction, float first_distance, float cone_spread,
                                       const SpecularChainOptions& options);

}  // namespace r2m::camera
