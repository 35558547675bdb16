#pragma once
// What the indirect shaders (cached_indirect, lightcut_constant, brute_force) publish besides
// their radiance, in one place so their counters and dumps have the same names and meaning.
#include <span>
#include <vector>

#include <glm/glm.hpp>

#include "graph/node.h"
#include "nodes/camera/gbuffer.h"
#include "nodes/image/image_payloads.h"
#include "nodes/light/light_payloads.h"
#include "nodes/perceptual/perceptual_payloads.h"
#include "nodes/shade/indirect_lighting.h"

namespace r2m::shade {

// Per pixel: the map's ΔY where it holds, light::kRelativeThreshold elsewhere; empty when
// there is no map (or it is empty), which means the relative rule everywhere.
std::vector<float> pixel_thresholds_from(const perceptual::ThresholdMap* map, const camera::GBuffer& gbuffer);

// The ΔY that steered each pixel, for `--dump aux`: the given absolute value, or where the
// relative rule applied, relative_threshold × Y of the pixel (its indirect radiance plus the
// direct radiance, when given).
std::vector<float> steering_thresholds(std::span<const float> pixel_thresholds, std::span<const glm::vec3> radiance,
                                       std::span<const glm::vec3> direct_radiance, float relative_threshold);

// The pixels of an optional `direct` input, empty when it is unconnected; a frame of another
// size is a wiring error and throws.
std::span<const glm::vec3> direct_radiance_of(const image::RadianceImage* direct, const camera::GBuffer& gbuffer);

// Counters mean_cut_size, max_cut_size, shadow_rays (plus `extra_shadow_rays`, e.g. dynamic
// VPLs), the frame statistic mean_cut_size, and the dumps: aux `cutsize` and `threshold`
// PFMs, maps `cutsize` false-colour PNG (logarithmic, 1 .. cut_scale).
void publish_cut_statistics(graph::Context& context, const ShadingStatistics& statistics,
                            std::uint64_t extra_shadow_rays, const camera::GBuffer& gbuffer,
                            std::span<const float> cut_sizes, std::span<const float> thresholds, float cut_scale);
// The dumps publish_cut_statistics writes, for the descriptors of the nodes that call it.
std::vector<graph::DumpSpec> cut_dumps();

// VPLs on dynamic objects, summed per pixel of `rows` (plain instant radiosity, a shadow ray
// each) and added to `radiance`; null or empty adds nothing. Returns the shadow rays cast.
std::uint64_t add_dynamic_vpls(const accel::AccelState& accel, const camera::GBuffer& gbuffer,
                               const light::DynamicVpls* dynamic, float min_distance, float ray_offset,
                               std::span<glm::vec3> radiance, graph::RowBand rows = {});

// The `stopping` parameter of the lightcut shaders (light::StoppingRule), one spec for all.
graph::ParamSpec stopping_rule_parameter();
light::StoppingRule stopping_rule_named(const std::string& name);
// The `tile` parameter: the pixels whose lightcuts are refined together (PixelLightcutInputs::Tile).
graph::ParamSpec tile_parameter();
PixelLightcutInputs::Tile tile_named(const std::string& name);
// The `error_scale` and `looseness` parameters (light::LightcutOptions), one spec each for all.
graph::ParamSpec error_scale_parameter();
graph::ParamSpec looseness_parameter();

// The scene diagonal the distance clamp and ray offsets are fractions of.
float scene_diagonal(const accel::AccelState& accel);

}  // namespace r2m::shade
