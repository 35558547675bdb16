// The indirect shaders on the real Cornell box (direct-lit anchor VPLs, see shading_fixture.h):
// lightcut accuracy against brute force, temporal coherence, threshold steering, the cache
// against per-pixel cuts, and degenerate VPLs.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>

#include <cstring>

#include <gtest/gtest.h>
#include <oneapi/tbb/global_control.h>

#include "graph/harness.h"
#include "nodes/accel/accel_payloads.h"
#include "nodes/camera/camera_payloads.h"
#include "nodes/image/image_payloads.h"
#include "nodes/light/light_payloads.h"
#include "nodes/perceptual/perceptual_payloads.h"
#include "nodes/shade/brute_force.h"
#include "nodes/shade/cached_indirect.h"
#include "nodes/shade/direct_light.h"
#include "nodes/shade/indirect_lighting.h"
#include "nodes/shade/lightcut_constant.h"
#include "nodes/shade/shading_fixture.h"
#include "nodes/shade/shading_outputs.h"
#include "nodes/shade/tile_lightcut.h"
#include "tests/test_support.h"

namespace r2m::shade {
namespace {

std::filesystem::path source_dir() {
  const char* dir = std::getenv("R2M_SOURCE_DIR");
  return dir ? std::filesystem::path(dir) : std::filesystem::path(__FILE__).parent_path().parent_path().parent_path();
}

std::string read_text(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// A scene, its accel, one traced frame, and the tree over direct-lit anchors.
struct LitScene {
  std::shared_ptr<const scene::Scene> scene;
  std::unique_ptr<accel::SceneAccel> scene_accel;
  fixture::Frame frame;
  std::shared_ptr<const light::LightTree> tree;

  LitScene(std::shared_ptr<const scene::Scene> loaded, int size, int anchors, double time = 0.0)
      : scene(std::move(loaded)), scene_accel(std::make_unique<accel::SceneAccel>(scene)) {
    frame = fixture::trace_frame(*scene, *scene_accel, time, size, size);
    tree = std::make_shared<light::LightTree>(
        light::LightTree::build(fixture::direct_lit_anchors(*frame.accel, anchors), {.seed = 0}));
  }
};

std::shared_ptr<const scene::Scene> cornell_box_static() {
  return scene::load_scene(source_dir() / "scenes/cornell-box-static.yaml");
}

// The moving-ball Cornell box seen from a fixed camera: only the ball moves.
std::shared_ptr<const scene::Scene> cornell_box_fixed_camera() {
  std::string text = read_text(source_dir() / "scenes/cornell-box.yaml");
  text = text.substr(0, text.find("\ncamera:")) + R"(
camera:
  keys:
    - {time: 0, position: [0.50, 0.52, -1.42], target: [0.50, 0.48, 0], fov: 39.3}
)";
  return scene::load_scene_from_string(text, source_dir() / "scenes/cornell-box-fixed-camera.yaml");
}

std::shared_ptr<const image::RadianceImage> run_shader(const graph::NodeDescriptor& descriptor, const LitScene& lit,
                                                       const std::map<std::string, std::string>& parameters = {},
                                                       std::shared_ptr<const perceptual::ThresholdMap> map = nullptr,
                                                       double* mean_cut = nullptr) {
  graph::NodeHarness harness(descriptor, parameters);
  harness.set_input<accel::AccelState>("accel", lit.frame.accel);
  harness.set_input<camera::GBuffer>("gbuffer", lit.frame.gbuffer);
  harness.set_input<light::LightTree>("tree", lit.tree);
  if (descriptor.find_input("threshold")) {
    if (map) harness.set_input<perceptual::ThresholdMap>("threshold", map);
    else harness.set_empty_input("threshold");
  }
  harness.run(0);
  if (mean_cut) *mean_cut = harness.counter("mean_cut_size");
  return harness.output<image::RadianceImage>("radiance");
}

struct ErrorSummary {
  std::size_t pixels = 0;
  double within_fraction = 0.0;  // |estimate - truth| <= bound · Y(truth)
  double median = 0.0, p98 = 0.0, max = 0.0;
};

// Relative luminance errors over the pixels whose true indirect luminance is positive.
ErrorSummary relative_errors(const image::RadianceImage& estimate, const image::RadianceImage& truth, double bound) {
  std::vector<double> errors;
  for (std::size_t i = 0; i < truth.pixels.size(); ++i) {
    const double reference = image::luminance(truth.pixels[i]);
    if (!(reference > 0.0)) continue;
    errors.push_back(std::abs(image::luminance(estimate.pixels[i]) - reference) / reference);
  }
  ErrorSummary summary;
  summary.pixels = errors.size();
  if (errors.empty()) return summary;
  std::sort(errors.begin(), errors.end());
  summary.within_fraction =
      static_cast<double>(std::upper_bound(errors.begin(), errors.end(), bound) - errors.begin()) / errors.size();
  summary.median = errors[errors.size() / 2];
  summary.p98 = errors[errors.size() * 98 / 100];
  summary.max = errors.back();
  return summary;
}

// The whole pixel, direct + indirect: what the viewer sees and what the 2 % rule is taken of.
std::shared_ptr<const image::RadianceImage> with_direct(const image::RadianceImage& indirect,
                                                        const image::RadianceImage& direct) {
  auto sum = std::make_shared<image::RadianceImage>(indirect.width, indirect.height);
  for (std::size_t i = 0; i < sum->pixels.size(); ++i) sum->pixels[i] = direct.pixels[i] + indirect.pixels[i];
  return sum;
}

std::shared_ptr<const image::RadianceImage> direct_radiance(const LitScene& lit) {
  graph::NodeHarness harness(direct_light_descriptor(), {{"area_samples", "64"}});
  harness.set_input<accel::AccelState>("accel", lit.frame.accel);
  harness.set_input<camera::GBuffer>("gbuffer", lit.frame.gbuffer);
  harness.run(0);
  return harness.output<image::RadianceImage>("radiance");
}

struct ReferenceAccuracy {
  ErrorSummary summary;
  double mean_cut = 0.0;
};

// lightcut_constant at 2 % of the whole pixel (direct light on its `direct` port) against brute
// force over the same VPLs, the error taken on the whole pixel too.
ReferenceAccuracy reference_accuracy(const LitScene& lit, const image::RadianceImage& direct,
                                     const image::RadianceImage& truth_indirect, const char* stopping) {
  graph::NodeHarness harness(lightcut_constant_descriptor(), {{"relative_threshold", "0.02"}, {"stopping", stopping}});
  harness.set_input<accel::AccelState>("accel", lit.frame.accel);
  harness.set_input<camera::GBuffer>("gbuffer", lit.frame.gbuffer);
  harness.set_input<light::LightTree>("tree", lit.tree);
  harness.set_input<image::RadianceImage>("direct", std::make_shared<image::RadianceImage>(direct));
  harness.run(0);
  const auto cut_indirect = harness.output<image::RadianceImage>("radiance");
  return {relative_errors(*with_direct(*cut_indirect, direct), *with_direct(truth_indirect, direct), 0.02),
          harness.counter("mean_cut_size")};
}

// The shading stage's accuracy promise: against brute force over the same VPLs, the pixel's error stays
// within the 2 % the rule is taken of for at least 98 % of the pixels. As in Walter et al. and
// the paper's reference, the 2 % are of the pixel's luminance, direct light included, and the
// error is that of the pixel. Walter's own stopping rule (each cluster's bound below 2 %)
// leaves 9.5 % of Cornell-box pixels and 15 % of Sponza's beyond 2 % (measured, printed
// below): the clusters' errors add up. The default rule bounds the cut's error instead
// (light::StoppingRule::cut_error) and is what the assertion is about.
void expect_reference_within_two_percent(const LitScene& lit, const char* name) {
  const auto direct = direct_radiance(lit);
  const auto truth_indirect = run_shader(brute_force_descriptor(), lit);
  const ReferenceAccuracy bounded = reference_accuracy(lit, *direct, *truth_indirect, "cut_error");
  const ReferenceAccuracy walter = reference_accuracy(lit, *direct, *truth_indirect, "worst_cluster");
  for (const auto& [rule, accuracy] : {std::pair{"cut_error", bounded}, std::pair{"worst_cluster", walter}}) {
    const ErrorSummary& summary = accuracy.summary;
    std::printf("lightcut_constant (2 %% of the pixel, stopping %s) vs brute_force, %s, %u lights: %zu pixels, "
                "%.2f %% within 2 %% (outliers %.2f %%), median %.4f, p98 %.4f, max %.4f, mean cut %.1f\n",
                rule, name, lit.tree->light_count(), summary.pixels, 100.0 * summary.within_fraction,
                100.0 * (1.0 - summary.within_fraction), summary.median, summary.p98, summary.max, accuracy.mean_cut);
  }
  EXPECT_GT(bounded.summary.pixels, lit.frame.gbuffer->pixel_count() / 2);
  EXPECT_GE(bounded.summary.within_fraction, 0.98);
  // The price of the guarantee: larger cuts than Walter's rule, which is less accurate.
  EXPECT_GT(bounded.mean_cut, walter.mean_cut);
  EXPECT_LT(walter.summary.within_fraction, bounded.summary.within_fraction);
}

TEST(LightcutConstant, AgainstBruteForceOnTheCornellBox) {
  expect_reference_within_two_percent(LitScene(cornell_box_static(), 64, 2000), "Cornell box 64x64");
}

TEST(LightcutConstant, AgainstBruteForceOnSponza) {
  if (!testing::assets_available("sponza")) GTEST_SKIP() << "R2M_ASSETS has no sponza";
  expect_reference_within_two_percent(LitScene(scene::load_scene(source_dir() / "scenes/sponza.yaml"), 48, 8900),
                                      "Sponza 48x48");
}

std::shared_ptr<const perceptual::ThresholdMap> constant_map(const camera::GBuffer& gbuffer, float threshold) {
  auto map = std::make_shared<perceptual::ThresholdMap>();
  map->width = gbuffer.width;
  map->height = gbuffer.height;
  map->threshold.assign(gbuffer.pixel_count(), threshold);
  return map;
}

double mean_luminance(const image::RadianceImage& image) {
  double sum = 0.0;
  for (const glm::vec3& p : image.pixels) sum += image::luminance(p);
  return sum / static_cast<double>(image.pixels.size());
}

bool all_finite(const image::RadianceImage& image) {
  for (const glm::vec3& p : image.pixels)
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z) || glm::any(glm::lessThan(p, glm::vec3(0.0f))))
      return false;
  return true;
}

TEST(IndirectLighting, PacketBruteForceEqualsTheLibrarySum) {
  const LitScene lit(cornell_box_static(), 24, 300);
  const camera::GBuffer& gbuffer = *lit.frame.gbuffer;
  const float diagonal = scene_diagonal(*lit.frame.accel);
  const LightArrays lights = light_arrays_of(*lit.tree);
  int compared = 0;
  for (std::size_t i = 0; i < gbuffer.pixel_count(); ++i) {
    if (!gbuffer.hit(i)) continue;
    const SurfaceVisibility visible(*lit.frame.accel, gbuffer.geometric_normal[i], 1e-4f * diagonal);
    const light::LightcutResult single =
        light::evaluate_brute_force(*lit.tree, shading_point(gbuffer, i), 0.01f * diagonal, visible);
    glm::dvec3 total(0.0);
    sum_lights(*lit.frame.accel, lights, gbuffer.position[i], gbuffer.shading_normal[i], gbuffer.geometric_normal[i],
               1e-4f * diagonal * diagonal, 1e-4f * diagonal, total);
    const glm::vec3 packets = gbuffer.albedo[i] * std::numbers::inv_pi_v<float> * glm::vec3(total);
    // Packet and single-ray kernels may disagree on a ray grazing an edge: allow one VPL's worth.
    EXPECT_NEAR(image::luminance(packets), image::luminance(single.radiance),
                1e-4f + 1e-3f * image::luminance(single.radiance));
    ++compared;
  }
  EXPECT_GT(compared, 300);
}

TEST(CachedIndirect, StaticCameraAndSceneGiveBitIdenticalFrames) {
  const LitScene lit(cornell_box_static(), 64, 1000);
  for (const char* strategy : {"irradiance_cache", "per_pixel"}) {
    graph::NodeHarness harness(cached_indirect_descriptor(), {{"strategy", strategy}});
    harness.set_input<accel::AccelState>("accel", lit.frame.accel, 11);
    harness.set_input<camera::GBuffer>("gbuffer", lit.frame.gbuffer, 12);
    harness.set_input<light::LightTree>("tree", lit.tree, 13);
    harness.set_empty_input("threshold");
    harness.run(0);
    const auto first = harness.output<image::RadianceImage>("radiance");
    // The next frame: a new G-buffer message with the same content, the same tree version.
    harness.set_input<camera::GBuffer>("gbuffer", std::make_shared<const camera::GBuffer>(*lit.frame.gbuffer), 14);
    harness.run(1);
    const auto second = harness.output<image::RadianceImage>("radiance");
    ASSERT_EQ(first->pixels.size(), second->pixels.size());
    EXPECT_EQ(0, std::memcmp(first->pixels.data(), second->pixels.data(), first->pixels.size() * sizeof(glm::vec3)))
        << strategy;
    if (std::string(strategy) == "irradiance_cache") {
      EXPECT_EQ(harness.counter("records_new"), 0.0) << "every record is reused";
      EXPECT_GT(harness.counter("records_reused"), 0.0);
    } else {
      EXPECT_GT(harness.counter("pixels_reused"), 1000.0) << "every lit pixel is reused";
    }
    EXPECT_EQ(harness.counter("shadow_rays"), 0.0) << strategy;
    EXPECT_GT(mean_luminance(*first), 0.0);
  }
}

// With a map: a pixel keeps its cut while the new ΔY is one the kept cut still meets, and is cut
// again, exactly as if never kept, where ΔY fell below it.
TEST(CachedIndirect, PerPixelCutsAreKeptWhileTheirDeltaYAllowsIt) {
  const LitScene lit(cornell_box_static(), 48, 1000);
  const double level = mean_luminance(*run_shader(brute_force_descriptor(), lit));
  const auto first_map = constant_map(*lit.frame.gbuffer, static_cast<float>(0.02 * level));
  auto second_map = std::make_shared<perceptual::ThresholdMap>(*first_map);
  for (std::size_t i = 0; i < second_map->threshold.size(); ++i)
    second_map->threshold[i] *= i % 2 ? 4.0f : 0.25f;  // looser at odd pixels, tighter at even
  graph::NodeHarness harness(cached_indirect_descriptor(), {{"strategy", "per_pixel"}});
  harness.set_input<accel::AccelState>("accel", lit.frame.accel, 11);
  harness.set_input<camera::GBuffer>("gbuffer", lit.frame.gbuffer, 12);
  harness.set_input<light::LightTree>("tree", lit.tree, 13);
  harness.set_input<perceptual::ThresholdMap>("threshold", first_map, 14);
  harness.run(0);
  const auto first = harness.output<image::RadianceImage>("radiance");
  harness.set_input<perceptual::ThresholdMap>("threshold", second_map, 15);
  harness.run(1);
  const auto second = harness.output<image::RadianceImage>("radiance");
  // The same second frame shaded from scratch.
  const auto fresh = run_shader(cached_indirect_descriptor(), lit, {{"strategy", "per_pixel"}}, second_map);
  const camera::GBuffer& g = *lit.frame.gbuffer;
  std::size_t kept = 0, recut = 0, lit_pixels = 0;
  for (std::size_t i = 0; i < g.pixel_count(); ++i) {
    if (!g.hit(i)) continue;
    ++lit_pixels;
    if (i % 2) {
      kept += std::memcmp(&second->pixels[i], &first->pixels[i], sizeof(glm::vec3)) == 0;
    } else {
      recut += std::memcmp(&second->pixels[i], &fresh->pixels[i], sizeof(glm::vec3)) == 0;
    }
  }
  EXPECT_EQ(kept, lit_pixels / 2) << "every pixel whose ΔY grew keeps its result";
  EXPECT_GE(recut + 1, lit_pixels - lit_pixels / 2) << "every pixel whose ΔY fell is cut as from scratch";
  EXPECT_NEAR(harness.counter("pixels_reused"), static_cast<double>(kept), 1.0);
}

// The first frame has no map (the relative rule); the cuts it chose serve a later frame's map
// wherever that map's ΔY is one they meet, so a still scene is not shaded again when the map
// arrives. A map far tighter than the relative rule's cuts has every pixel cut afresh.
TEST(CachedIndirect, RelativeRuleCutsServeAMapTheyMeet) {
  const LitScene lit(cornell_box_static(), 48, 1000);
  const double level = mean_luminance(*run_shader(brute_force_descriptor(), lit));
  for (const double fraction : {1.0, 1e-4}) {
    graph::NodeHarness harness(cached_indirect_descriptor(), {{"strategy", "per_pixel"}});
    harness.set_input<accel::AccelState>("accel", lit.frame.accel, 11);
    harness.set_input<camera::GBuffer>("gbuffer", lit.frame.gbuffer, 12);
    harness.set_input<light::LightTree>("tree", lit.tree, 13);
    harness.run(0);
    const auto first = harness.output<image::RadianceImage>("radiance");
    harness.set_input<perceptual::ThresholdMap>("threshold",
                                                constant_map(*lit.frame.gbuffer, static_cast<float>(fraction * level)),
                                                14);
    harness.run(1);
    const auto second = harness.output<image::RadianceImage>("radiance");
    const camera::GBuffer& g = *lit.frame.gbuffer;
    std::size_t lit_pixels = 0, same = 0;
    for (std::size_t i = 0; i < g.pixel_count(); ++i) {
      if (!g.hit(i)) continue;
      ++lit_pixels;
      same += std::memcmp(&second->pixels[i], &first->pixels[i], sizeof(glm::vec3)) == 0;
    }
    if (fraction >= 1.0) {
      EXPECT_EQ(harness.counter("pixels_reused"), static_cast<double>(lit_pixels)) << "a loose map keeps every cut";
      EXPECT_EQ(same, lit_pixels);
      EXPECT_EQ(harness.counter("shadow_rays"), 0.0);
    } else {
      // Only cuts refined to single lights everywhere (no error left) meet a map this tight.
      EXPECT_LT(harness.counter("pixels_reused"), 0.05 * static_cast<double>(lit_pixels));
      EXPECT_GT(harness.counter("shadow_rays"), 0.0);
    }
  }
}

// VPLs on a moving object under a map are cut from a tree of their own with at most
// dynamic_share of ΔY, the anchors' cut taking what is left: fewer shadow rays than one per
// dynamic VPL at every pixel, and the whole pixel still within ΔY of the brute-force sum of both.
TEST(CachedIndirect, DynamicVplsAreCutWithinTheirShareOfTheBudget) {
  const LitScene lit(cornell_box_static(), 48, 1000);
  const camera::GBuffer& g = *lit.frame.gbuffer;
  auto dynamic = std::make_shared<light::DynamicVpls>();
  for (std::size_t i = 0; i < g.pixel_count(); i += 61)
    if (g.hit(i)) dynamic->lights.push_back({g.position[i] + 0.05f * g.shading_normal[i], g.shading_normal[i], glm::vec3(0.002f)});
  ASSERT_GT(dynamic->lights.size(), 20u);
  const auto shade = [&](const graph::NodeDescriptor& descriptor, const std::map<std::string, std::string>& parameters,
                         std::shared_ptr<const perceptual::ThresholdMap> map, double* rays) {
    graph::NodeHarness harness(descriptor, parameters);
    harness.set_input<accel::AccelState>("accel", lit.frame.accel);
    harness.set_input<camera::GBuffer>("gbuffer", lit.frame.gbuffer);
    harness.set_input<light::LightTree>("tree", lit.tree);
    harness.set_input<light::DynamicVpls>("dynamic_vpls", dynamic);
    if (map) harness.set_input<perceptual::ThresholdMap>("threshold", map);
    harness.run(0);
    if (rays) *rays = harness.counter("shadow_rays");
    return harness.output<image::RadianceImage>("radiance");
  };
  const auto truth = shade(brute_force_descriptor(), {}, nullptr, nullptr);
  const auto map = constant_map(g, static_cast<float>(0.02 * mean_luminance(*truth)));
  double cut_rays = 0.0, summed_rays = 0.0;
  const auto cut = shade(cached_indirect_descriptor(), {{"strategy", "per_pixel"}}, map, &cut_rays);
  shade(cached_indirect_descriptor(), {{"strategy", "per_pixel"}, {"dynamic_share", "0"}}, map, &summed_rays);
  EXPECT_LT(cut_rays, summed_rays);
  std::size_t lit_pixels = 0, over = 0;
  for (std::size_t i = 0; i < g.pixel_count(); ++i) {
    if (!g.hit(i)) continue;
    ++lit_pixels;
    over += std::abs(image::luminance(cut->pixels[i]) - image::luminance(truth->pixels[i])) > map->threshold[i];
  }
  EXPECT_LE(over, lit_pixels / 100) << over << " of " << lit_pixels << " pixels beyond ΔY";
}

TEST(CachedIndirect, ResultsDoNotDependOnTheThreadCount) {
  const LitScene lit(cornell_box_static(), 48, 800);
  const auto all_threads = run_shader(cached_indirect_descriptor(), lit);
  std::shared_ptr<const image::RadianceImage> one_thread;
  {
    oneapi::tbb::global_control single(oneapi::tbb::global_control::max_allowed_parallelism, 1);
    one_thread = run_shader(cached_indirect_descriptor(), lit);
  }
  EXPECT_EQ(0, std::memcmp(all_threads->pixels.data(), one_thread->pixels.data(),
                           all_threads->pixels.size() * sizeof(glm::vec3)));
}

// Only the ball moves: frame-to-frame change away from it comes from the smooth change of
// the anchors' light (the ball's shadow moves), not from the cache's record placement.
TEST(CachedIndirect, MovingObjectChangesLittleAwayFromIt) {
  const auto scene = cornell_box_fixed_camera();
  accel::SceneAccel scene_accel(scene);
  const int size = 64;
  std::uint32_t ball = 0;
  for (std::uint32_t o = 0; o < scene->objects.size(); ++o)
    if (scene->objects[o].dynamic) ball = o;
  graph::NodeHarness harness(cached_indirect_descriptor());
  harness.set_empty_input("threshold");
  std::shared_ptr<light::LightTree> tree;
  std::shared_ptr<const image::RadianceImage> previous;
  std::shared_ptr<const camera::GBuffer> previous_gbuffer;
  glm::vec3 previous_centre(0.0f);
  for (int frame = 10; frame <= 13; ++frame) {
    const double time = frame / 30.0;
    const fixture::Frame traced = fixture::trace_frame(*scene, scene_accel, time, size, size, frame);
    const std::vector<light::Vpl> anchors = fixture::direct_lit_anchors(*traced.accel, 1000);
    if (!tree) {
      tree = std::make_shared<light::LightTree>(light::LightTree::build(anchors, {.seed = 0}));
    } else {
      // The pipeline's light_tree_update: same topology, new sums.
      tree = std::make_shared<light::LightTree>(*tree);
      std::vector<glm::vec3> intensities;
      for (const light::Vpl& a : anchors) intensities.push_back(a.intensity);
      tree->update_intensities(intensities);
    }
    harness.set_input<accel::AccelState>("accel", traced.accel);
    harness.set_input<camera::GBuffer>("gbuffer", traced.gbuffer);
    harness.set_input<light::LightTree>("tree", std::shared_ptr<const light::LightTree>(tree));
    harness.run(frame);
    const auto radiance = harness.output<image::RadianceImage>("radiance");
    const glm::vec3 centre = glm::vec3(traced.accel->object_transform(ball) * glm::vec4(0, 0, 0, 1));
    // The first update after the build swaps many representatives at once (the build picked
    // them at random, the update by the 0.7 ratio), which changes every cut a little; measure
    // the steady state after it.
    if (previous && frame >= 12) {
      double change = 0.0, level = 0.0;
      std::size_t counted = 0;
      for (std::size_t i = 0; i < radiance->pixels.size(); ++i) {
        const camera::GBuffer& g = *traced.gbuffer;
        if (!g.hit(i) || !previous_gbuffer->hit(i)) continue;
        // Outside the neighbourhood: far from the ball at both frames (3 radii, 0.27 units).
        if (glm::length(g.position[i] - centre) < 0.27f || glm::length(g.position[i] - previous_centre) < 0.27f)
          continue;
        change += std::abs(image::luminance(radiance->pixels[i]) - image::luminance(previous->pixels[i]));
        level += image::luminance(radiance->pixels[i]);
        ++counted;
      }
      const double relative_change = change / level;
      std::printf("frame %d: mean |change| outside the ball's neighbourhood %.4f %% of the mean (%zu pixels)\n", frame,
                  100.0 * relative_change, counted);
      EXPECT_GT(counted, 2000u);
      EXPECT_LT(relative_change, 0.01);
    }
    previous = radiance;
    previous_gbuffer = traced.gbuffer;
    previous_centre = centre;
  }
}

TEST(CachedIndirect, LargerThresholdsGiveSmallerCuts) {
  const LitScene lit(cornell_box_static(), 48, 1500);
  const double level = mean_luminance(*run_shader(brute_force_descriptor(), lit));
  for (const char* strategy : {"irradiance_cache", "per_pixel"}) {
    double previous_cut = 1e30;
    for (double fraction : {0.002, 0.02, 0.2}) {
      double mean_cut = 0.0;
      const auto image = run_shader(cached_indirect_descriptor(), lit, {{"strategy", strategy}},
                                    constant_map(*lit.frame.gbuffer, static_cast<float>(fraction * level)), &mean_cut);
      std::printf("%s: threshold %.3f of the mean: mean cut %.1f\n", strategy, fraction, mean_cut);
      EXPECT_LT(mean_cut, previous_cut) << strategy << " at " << fraction;
      EXPECT_TRUE(all_finite(*image));
      previous_cut = mean_cut;
    }
  }
}

// VPL irradiance varies faster than Ward's harmonic distance predicts (every VPL near a
// surface leaves its splotch), so the cache smooths some of it away; the difference falls with
// the accuracy parameter (measured at 64x64: a = 0.2: 6.8 %, 0.1: 3.4 %, 0.05: 2.3 % mean
// |difference|), which is what is checked, with the default 0.1 within 5 %.
TEST(CachedIndirect, CacheAgreesWithPerPixelCuts) {
  const LitScene lit(cornell_box_static(), 64, 2000);
  const auto per_pixel = run_shader(cached_indirect_descriptor(), lit, {{"strategy", "per_pixel"}});
  const auto mean_difference = [&](const image::RadianceImage& cached) {
    double difference = 0.0;
    for (std::size_t i = 0; i < cached.pixels.size(); ++i)
      difference += std::abs(image::luminance(cached.pixels[i]) - image::luminance(per_pixel->pixels[i]));
    return difference / static_cast<double>(cached.pixels.size()) / mean_luminance(*per_pixel);
  };
  const double coarse = mean_difference(*run_shader(cached_indirect_descriptor(), lit, {{"accuracy", "0.2"}}));
  const double fine = mean_difference(*run_shader(cached_indirect_descriptor(), lit, {{"accuracy", "0.05"}}));
  EXPECT_LT(fine, coarse);
  const auto cached = run_shader(cached_indirect_descriptor(), lit);
  const ErrorSummary summary = relative_errors(*cached, *per_pixel, 0.05);
  const double mean_relative = mean_difference(*cached);
  std::printf("cache vs per-pixel: mean |difference| %.2f %% of the mean, %.1f %% of pixels within 5 %%, median %.4f, "
              "p98 %.4f\n", 100.0 * mean_relative, 100.0 * summary.within_fraction, summary.median, summary.p98);
  EXPECT_LT(mean_relative, 0.05);
  EXPECT_GT(summary.within_fraction, 0.6);
}

// A point's cut is chosen from its own bounds and threshold (tile_lightcut.h), so the image
// is the same bit for bit whatever pixels share its tile and whatever thread ran it; the
// search guesses only change how much walking the tiles do.
TEST(TileLightcut, ImagesDoNotDependOnTheTileShapeOrTheThreads) {
  const LitScene lit(cornell_box_static(), 48, 2000);
  const camera::GBuffer& gbuffer = *lit.frame.gbuffer;
  const float diagonal = scene_diagonal(*lit.frame.accel);
  const auto direct = direct_radiance(lit);
  const double level = mean_luminance(*with_direct(*run_shader(brute_force_descriptor(), lit), *direct));
  // A map that varies across the tiles, with holes where the relative rule applies.
  std::vector<float> thresholds(gbuffer.pixel_count());
  for (std::size_t i = 0; i < thresholds.size(); ++i)
    thresholds[i] = i % 13 == 0 ? light::kRelativeThreshold
                                : static_cast<float>(level * (0.005 + 0.05 * static_cast<double>(i % 7) / 7.0));
  for (const auto& rule_and_name : {std::pair{light::StoppingRule::cut_error, "cut_error"},
                                    std::pair{light::StoppingRule::worst_cluster, "worst_cluster"}}) {
    // Named copies: clang before 16 cannot capture structured bindings in the lambda below.
    const light::StoppingRule rule = rule_and_name.first;
    const char* const name = rule_and_name.second;
    const auto render = [&](PixelLightcutInputs::Tile tile, std::span<const float> guesses) {
      PixelLightcutInputs inputs{.accel = lit.frame.accel.get(),
                                 .gbuffer = &gbuffer,
                                 .tree = lit.tree.get(),
                                 .options = {.min_distance = 0.01f * diagonal, .max_cut = 1000, .stopping = rule,
                                             .error_scale = 2.0f},
                                 .ray_offset = 1e-4f * diagonal,
                                 .pixel_thresholds = thresholds,
                                 .direct_radiance = direct->pixels};
      inputs.tile = tile;
      inputs.guesses = guesses;
      std::vector<glm::vec3> radiance(gbuffer.pixel_count(), glm::vec3(0.0f));
      std::vector<float> cut_sizes(gbuffer.pixel_count(), 0.0f);
      const ShadingStatistics statistics = lightcut_pixels(inputs, radiance, cut_sizes);
      return std::pair{radiance, statistics};
    };
    const auto [square, square_statistics] = render({4, 4}, {});
    EXPECT_GT(square_statistics.mean_cut_size(), 5.0) << name;
    std::vector<float> wrong_guesses(gbuffer.pixel_count());
    for (std::size_t i = 0; i < wrong_guesses.size(); ++i) wrong_guesses[i] = i % 2 ? 1e-4f : 10.0f;
    for (const auto& [shape, guesses] :
         {std::pair{PixelLightcutInputs::Tile{16, 1}, std::span<const float>{}},
          std::pair{PixelLightcutInputs::Tile{1, 1}, std::span<const float>{}},
          std::pair{PixelLightcutInputs::Tile{8, 2}, std::span<const float>(wrong_guesses)}}) {
      const auto [other, statistics] = render(shape, guesses);
      EXPECT_EQ(0, std::memcmp(square.data(), other.data(), square.size() * sizeof(glm::vec3)))
          << name << " tile " << shape.width << "x" << shape.height;
      EXPECT_EQ(statistics.cut_size_sum, square_statistics.cut_size_sum) << name;
      EXPECT_EQ(statistics.shadow_rays, square_statistics.shadow_rays) << name;
    }
    oneapi::tbb::global_control single(oneapi::tbb::global_control::max_allowed_parallelism, 1);
    const auto [one_thread, statistics] = render({4, 4}, {});
    EXPECT_EQ(0, std::memcmp(square.data(), one_thread.data(), square.size() * sizeof(glm::vec3))) << name;
  }
}

// The frontier search finds the cut the heap walk of light::select_cut finds for the same rule,
// up to one step of the threshold grid: never coarser than the heap's, never much larger.
TEST(TileLightcut, CutsAreTheHeapWalksUpToOneGridStep) {
  const LitScene lit(cornell_box_static(), 32, 2000);
  const camera::GBuffer& gbuffer = *lit.frame.gbuffer;
  const float diagonal = scene_diagonal(*lit.frame.accel);
  const double level = mean_luminance(*run_shader(brute_force_descriptor(), lit));
  const light::LightcutOptions options{.min_distance = 0.01f * diagonal, .max_cut = 1000,
                                       .stopping = light::StoppingRule::cut_error, .error_scale = 1.5f};
  TileLightcut cutter;
  light::LightcutScratch scratch;
  std::uint64_t tile_sum = 0, heap_sum = 0;
  int points_compared = 0, coarser = 0;
  for (std::size_t start = 0; start + kTileLanes <= gbuffer.pixel_count(); start += kTileLanes) {
    TilePoints points;
    std::size_t pixel_of[kTileLanes];
    for (std::size_t i = start; i < start + kTileLanes; ++i) {
      if (!gbuffer.hit(i)) continue;
      const int lane = points.count++;
      points.position[lane] = gbuffer.position[i];
      points.shading_normal[lane] = gbuffer.shading_normal[i];
      points.geometric_normal[lane] = gbuffer.geometric_normal[i];
      points.albedo[lane] = gbuffer.albedo[i];
      points.threshold[lane] = static_cast<float>(level * 0.002 * static_cast<double>(1 + i % 50));
      pixel_of[lane] = i;
    }
    if (points.count == 0) continue;
    TileCuts cuts;
    cutter.evaluate(*lit.frame.accel, *lit.tree, options, 1e-4f * diagonal, points, cuts);
    for (int lane = 0; lane < points.count; ++lane) {
      const std::uint32_t heap_cut = light::select_cut(*lit.tree, shading_point(gbuffer, pixel_of[lane]), options,
                                                       points.threshold[lane], scratch);
      // Σ b² is summed in another order (and in double) by the heap walk: a cut whose sum
      // sits on the threshold may fall either side.
      if (cuts.cut_size[lane] < heap_cut) ++coarser;
      tile_sum += cuts.cut_size[lane];
      heap_sum += heap_cut;
      ++points_compared;
    }
  }
  std::printf("mean cut: frontier search %.2f, heap walk %.2f over %d points\n",
              static_cast<double>(tile_sum) / points_compared, static_cast<double>(heap_sum) / points_compared,
              points_compared);
  EXPECT_GT(points_compared, 500);
  EXPECT_LE(coarser, points_compared / 100);
  EXPECT_LT(static_cast<double>(tile_sum), 1.3 * static_cast<double>(heap_sum));
}

TEST(IndirectShaders, DegenerateVplsStayFinite) {
  const LitScene lit(cornell_box_static(), 24, 200);
  const camera::GBuffer& gbuffer = *lit.frame.gbuffer;
  std::vector<std::vector<light::Vpl>> cases;
  // Coincident VPLs on the floor, zero-energy VPLs, and VPLs exactly on shading points.
  cases.push_back(std::vector<light::Vpl>(300, light::Vpl{{0.5f, 0.0f, 0.5f}, {0, 1, 0}, {1, 1, 1}}));
  cases.push_back(std::vector<light::Vpl>(300, light::Vpl{{0.5f, 0.3f, 0.5f}, {0, 1, 0}, {0, 0, 0}}));
  std::vector<light::Vpl> on_points;
  for (std::size_t i = 0; i < gbuffer.pixel_count(); i += 7)
    if (gbuffer.hit(i)) on_points.push_back({gbuffer.position[i], gbuffer.shading_normal[i], glm::vec3(0.1f)});
  cases.push_back(on_points);
  std::vector<light::Vpl> bad_normals = on_points;
  for (std::size_t i = 0; i < bad_normals.size(); i += 2) bad_normals[i].normal = glm::vec3(0.0f);
  cases.push_back(bad_normals);
  for (std::size_t c = 0; c < cases.size(); ++c) {
    LitScene degenerate(cornell_box_static(), 24, 1);
    degenerate.tree = std::make_shared<light::LightTree>(light::LightTree::build(cases[c], {.seed = 1}));
    auto dynamic = std::make_shared<light::DynamicVpls>();
    dynamic->lights = cases[c];
    for (const graph::NodeDescriptor* descriptor :
         {&cached_indirect_descriptor(), &lightcut_constant_descriptor(), &brute_force_descriptor()}) {
      graph::NodeHarness harness(*descriptor);
      harness.set_input<accel::AccelState>("accel", degenerate.frame.accel);
      harness.set_input<camera::GBuffer>("gbuffer", degenerate.frame.gbuffer);
      harness.set_input<light::LightTree>("tree", degenerate.tree);
      harness.set_input<light::DynamicVpls>("dynamic_vpls", dynamic);
      if (descriptor->find_input("threshold")) harness.set_empty_input("threshold");
      harness.run(0);
      EXPECT_TRUE(all_finite(*harness.output<image::RadianceImage>("radiance")))
          << descriptor->type_name << " case " << c;
      EXPECT_TRUE(std::isfinite(harness.counter("mean_cut_size")));
    }
  }
}

}  // namespace
}  // namespace r2m::shade
