// photon_trace: anchor-VPL intensities of frame t by photon splatting (ALGORITHMS.md §2,
// paper §4 "temporally coherent instant radiosity").
//
// Anchors. On the first frame the node places `anchors` points uniformly by area over the
// STATIC triangles (stratified over the triangle area CDF, scrambled Halton inside each
// triangle; see photon_tracing.h). Each keeps, for the whole animation, its position, the
// triangle's geometric (winding) normal as an oriented cosine emitter, and the albedo there
// filtered over the anchor's share of the surface. Output `vpls` lists them in that fixed
// order on every frame; anchors no photon reached stay in the list with zero intensity.
//
// Photons. Every frame the same `photons` paths are traced from the lights, chosen by power
// (emissive triangles of Scene::emitters(state), point, spot and directional lights; a
// directional light shoots from a disk covering the scene of the first frame), with fixed
// scrambled Halton indices: photon i uses point i+1 in every frame. Area lights emit with a
// cosine distribution from their front face. After each surface interaction a path survives
// Russian roulette with probability max-channel albedo (from its own Halton dimension) and
// leaves cosine-distributed about the geometric normal, up to `bounces` interactions.
//
// Splatting. A photon arriving at a static surface (its 1st, 2nd, ... hit) makes that surface
// glow: its flux is split over the anchors around the hit whose normal is within
// acos(normal_similarity) of the hit's, with normalised weights 1 - d²/h² (`splat: knn`: the
// k nearest, h the distance to the (k+1)-th, at most `knn_max_distance`; `splat: radius`:
// all within h = `radius`). A hit with no such anchor loses its flux (counter unsplatted_hits).
//
// Intensity. Anchor i collects the flux F_i that arrived on the patch of area A_i it stands
// for. Its irradiance estimate is E_i = F_i / A_i; a diffuse patch of albedo ρ_i reflects the
// radiance L_i = ρ_i E_i / π, and seen from afar it is a point emitter of radiant intensity
// L_i A_i cos θ = (ρ_i F_i / π) cos θ. So
//     intensity_i = F_i · ρ_i / π   (W/sr along the normal; its power π·intensity_i = ρ_i F_i),
// and the anchor's area cancels: the kernel's normalised weights only decide which anchor
// a photon's flux belongs to. In a closed box of albedo a around an emitter of power Φ the
// anchors' powers sum to Φ(a + a² + ... + a^bounces) — photon_trace_test checks it.
//
// Split with the shaders. Anchors carry indirect light only (light reflected at least once).
// Direct light, i.e. the direct-light anchors on the emitters, is direct_light's: it samples
// the emitters itself. Photon hits on DYNAMIC objects become plain instant-radiosity VPLs on
// output `dynamic_vpls` (intensity = photon flux · albedo / π at the hit); only the first
// `dynamic_photons` photons make them, their flux scaled by photons / dynamic_photons, so
// that their number stays small enough to evaluate at every pixel.
//
// Bias control. The anchors lie on the surfaces, so a shading point next to one sees an
// unbounded 1/d²: the shaders clamp the distance (min_distance, a fraction of the scene
// diagonal, as in lightcuts) — that is where the bias is introduced and must be documented.
// Kernel sizes are fractions of the static geometry's bounding-box diagonal.
//
// Determinism. Deposits are summed in 64-bit fixed point (2^30 units per mean photon flux),
// so their sum does not depend on the order threads add them; dynamic VPLs are gathered per
// fixed chunk of photons and concatenated in photon order. Same bits for any thread count,
// and for a static scene on every frame (the framework also skips the node while the accel's
// version, i.e. geometry and lights, is unchanged).
//
// Path reuse (`reuse_paths`). The node keeps every photon path of its previous frame
// (PhotonPathCache, about 40 bytes per hit: 20 MB for the default Cornell box) and, while the
// parameters and the lights' powers stay the same, traces again only the paths that left a
// light that moved or changed, or met a dynamic object's bounds then or meet them now; the
// others left the same light the same way through static geometry only and are unchanged hit
// for hit (a moving lantern makes its own photons stale, not the sun's). The fixed-point sums lose the stale paths' old deposits and gain
// their new ones exactly, so the output has the same bits as tracing every path (tested).
// Counter retraced_paths says how many were traced.
//
// | parameter         | type    | default | range       | doc                                                |
// |-------------------|---------|---------|-------------|----------------------------------------------------|
// | anchors           | integer | 2000    | 0..10^7     | anchor VPLs on the static surfaces                 |
// | photons           | integer | 300000  | 0..10^9     | photon paths per frame                             |
// | bounces           | integer | 4       | 1..16       | surface interactions per path that deposit flux    |
// | splat             | choice  | knn     | knn, radius | kernel over the k nearest anchors or a radius      |
// | k                 | integer | 8       | 1..64       | anchors per hit (knn)                              |
// | radius            | real    | 0.05    | 0..1        | kernel radius, fraction of the diagonal (radius)   |
// | knn_max_distance  | real    | 0.1     | 0..1        | farthest knn anchor, fraction of the diagonal      |
// | normal_similarity | real    | 0.8     | -1..1       | least cos between hit and anchor normals           |
// | dynamic_photons   | integer | 2048    | 0..10^9     | photons that make VPLs on dynamic objects          |
// | ray_offset        | real    | 1e-4    | 0..0.1      | ray origin offset, fraction of the diagonal        |
// | seed              | integer | 0       | 0..2^53     | Halton scrambling (anchor placement and photons)   |
// | reuse_paths       | boolean | true    |             | retrace only paths a dynamic object may change     |
//
// Inputs: accel (accel). Outputs: vpls (anchor_vpls), dynamic_vpls (dynamic_vpls).
// Counters: photons, photon_hits, anchors, dynamic_vpls, unsplatted_hits, dynamic_hits,
// back_face_hits (static hits behind a triangle's winding normal), emitted_power (luminance, W),
// retraced_paths.
//
// Example:
//   photons: {type: photon_trace, anchors: 2000, photons: 300000, bounces: 4, splat: knn, k: 8}
//   edges: [accel -> photons, photons.vpls -> tree.vpls, photons.dynamic_vpls -> direct.dynamic_vpls]
#include "nodes/light/photon_trace.h"

#include <algorithm>
#include <bit>
#include <memory>
#include <optional>

#include "graph/node.h"
#include "nodes/accel/accel_payloads.h"
#include "nodes/light/light_payloads.h"
#include "nodes/light/photon_tracing.h"

namespace r2m::light {
namespace {

std::uint64_t mix(std::uint64_t hash, std::uint64_t value) {
  std::uint64_t z = hash * 0x9e3779b97f4a7c15ull + value + 0x632be59bd9b4e019ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

// A content key over every bit of the lights: equal lights, equal version, so the light tree
// and the shaders skip a frame whose lighting did not change even when the accel did.
std::uint64_t content_key(const std::vector<Vpl>& lights, std::uint64_t salt) {
  std::uint64_t hash = mix(salt, lights.size());
  for (const Vpl& vpl : lights)
    for (const glm::vec3* v : {&vpl.position, &vpl.normal, &vpl.intensity})
      for (int c = 0; c < 3; ++c) hash = mix(hash, std::bit_cast<std::uint32_t>((*v)[c]));
  return hash;
}

class PhotonTrace : public graph::Node {
 public:
  explicit PhotonTrace(const graph::NodeSetup& setup)
      : anchor_count_(static_cast<std::size_t>(setup.parameters.integer("anchors"))),
        seed_(static_cast<std::uint64_t>(setup.parameters.integer("seed"))),
        halton_(seed_),
        radius_fraction_(static_cast<float>(setup.parameters.real("radius"))),
        max_distance_fraction_(static_cast<float>(setup.parameters.real("knn_max_distance"))),
        offset_fraction_(static_cast<float>(setup.parameters.real("ray_offset"))),
        reuse_paths_(setup.parameters.boolean("reuse_paths")) {
    options_.photons = static_cast<std::uint64_t>(setup.parameters.integer("photons"));
    options_.bounces = static_cast<int>(setup.parameters.integer("bounces"));
    options_.splat = setup.parameters.string("splat") == "radius" ? SplatKernel::radius : SplatKernel::nearest;
    options_.k = static_cast<int>(setup.parameters.integer("k"));
    options_.normal_similarity = static_cast<float>(setup.parameters.real("normal_similarity"));
    options_.dynamic_photons = static_cast<std::uint64_t>(setup.parameters.integer("dynamic_photons"));
  }

  void process(graph::Context& context) override {
    const auto accel = context.input<accel::AccelState>("accel");
    if (!accel) throw graph::NodeError("no acceleration structure on input 'accel'");
    // Anchors belong to the animation, not to the frame: placed once per scene.
    if (!anchors_ || accel->scene_ptr() != scene_) {
      anchors_ = std::make_unique<AnchorSet>(sample_anchors(*accel, anchor_count_, seed_));
      scene_ = accel->scene_ptr();
      path_cache_.reset();
    }
    const scene::Bounds& bounds = anchors_->static_bounds.empty() ? anchors_->photon_bounds : anchors_->static_bounds;
    const float diagonal = std::max(bounds.diagonal(), 1e-6f);
    PhotonOptions options = options_;
    options.radius = radius_fraction_ * diagonal;
    options.max_distance = max_distance_fraction_ * diagonal;
    options.ray_offset = offset_fraction_ * diagonal;

    const PhotonResult result =
        trace_photons(*accel, *anchors_, halton_, options, reuse_paths_ ? &path_cache_ : nullptr);

    auto vpls = std::make_shared<AnchorVpls>();
    vpls->lights = anchor_lights(*anchors_, result.anchor_flux);
    auto dynamic = std::make_shared<DynamicVpls>();
    dynamic->lights = result.dynamic_vpls;

    context.counter("photons", static_cast<double>(result.photons));
    context.counter("photon_hits", static_cast<double>(result.hits));
    context.counter("anchors", static_cast<double>(vpls->lights.size()));
    context.counter("dynamic_vpls", static_cast<double>(dynamic->lights.size()));
    context.counter("unsplatted_hits", static_cast<double>(result.unsplatted_hits));
    context.counter("dynamic_hits", static_cast<double>(result.dynamic_hits));
    context.counter("back_face_hits", static_cast<double>(result.back_face_hits));
    context.counter("emitted_power", static_cast<double>(luminance(result.emitted_power)));
    context.counter("retraced_paths", static_cast<double>(result.retraced_paths));
    const std::uint64_t vpls_key = content_key(vpls->lights, 1);
    const std::uint64_t dynamic_key = content_key(dynamic->lights, 2);
    context.output<AnchorVpls>("vpls", std::shared_ptr<const AnchorVpls>(std::move(vpls)), vpls_key);
    context.output<DynamicVpls>("dynamic_vpls", std::shared_ptr<const DynamicVpls>(std::move(dynamic)), dynamic_key);
  }

 private:
  std::size_t anchor_count_;
  std::uint64_t seed_;
  HaltonSequence halton_;
  float radius_fraction_;
  float max_distance_fraction_;
  float offset_fraction_;
  bool reuse_paths_;
  PhotonOptions options_;
  std::shared_ptr<const scene::Scene> scene_;
  std::unique_ptr<AnchorSet> anchors_;
  PhotonPathCache path_cache_;
};

}  // namespace

const graph::NodeDescriptor& photon_trace_descriptor() {
  static const graph::NodeDescriptor descriptor{
      .type_name = "photon_trace",
      .doc = "anchor-VPL intensities by photon splatting with a fixed Halton sequence, and VPLs on dynamic objects",
      .inputs = {graph::port<accel::AccelState>("accel", "the scene's acceleration structure at this frame")},
      .outputs = {graph::port<AnchorVpls>("vpls", "the fixed anchor VPLs (static surfaces) with this frame's intensities"),
                  graph::port<DynamicVpls>("dynamic_vpls", "VPLs at photon hits on dynamic objects, for direct evaluation")},
      .parameters =
          {{.name = "anchors", .kind = graph::ParamKind::integer, .default_value = "2000", .min = 0, .max = 1e7,
            .doc = "anchor VPLs on the static surfaces, fixed for the animation"},
           {.name = "photons", .kind = graph::ParamKind::integer, .default_value = "300000", .min = 0, .max = 1e9,
            .doc = "photon paths traced per frame (the same Halton indices every frame)"},
           {.name = "bounces", .kind = graph::ParamKind::integer, .default_value = "4", .min = 1,
            .max = kMaxBounces, .doc = "surface interactions per photon path that deposit flux"},
           {.name = "splat", .kind = graph::ParamKind::choice, .default_value = "knn", .choices = {"knn", "radius"},
            .doc = "splat kernel: the k nearest similar anchors, or all within a radius"},
           {.name = "k", .kind = graph::ParamKind::integer, .default_value = "8", .min = 1, .max = 64,
            .doc = "anchors that share a photon's flux (knn)"},
           {.name = "radius", .kind = graph::ParamKind::real, .default_value = "0.05", .min = 0, .max = 1,
            .doc = "kernel radius as a fraction of the static scene's diagonal (radius)"},
           {.name = "knn_max_distance", .kind = graph::ParamKind::real, .default_value = "0.1", .min = 0, .max = 1,
            .doc = "farthest anchor a knn splat may reach, fraction of the diagonal"},
           {.name = "normal_similarity", .kind = graph::ParamKind::real, .default_value = "0.8", .min = -1, .max = 1,
            .doc = "least cosine between the hit's and an anchor's normal"},
           {.name = "dynamic_photons", .kind = graph::ParamKind::integer, .default_value = "2048", .min = 0,
            .max = 1e9, .doc = "the first photons, which alone make VPLs on dynamic objects"},
           {.name = "ray_offset", .kind = graph::ParamKind::real, .default_value = "1e-4", .min = 0, .max = 0.1,
            .doc = "ray origin offset off a surface, fraction of the diagonal"},
           {.name = "seed", .kind = graph::ParamKind::integer, .default_value = "0", .min = 0,
            .max = 9007199254740992.0, .doc = "Halton digit scrambling of anchor placement and photon paths"},
           {.name = "reuse_paths", .kind = graph::ParamKind::boolean, .default_value = "true",
            .doc = "keep the previous frame's photon paths and retrace only those a dynamic object may change"}},
      .create = &graph::create_node<PhotonTrace>};
  return descriptor;
}

}  // namespace r2m::light
