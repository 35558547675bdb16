#include "nodes/camera/gbuffer_motion.h"

#include <cmath>
#include <stdexcept>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <immintrin.h>

#include "nodes/scene/camera_projection.h"

namespace r2m::camera {

GBufferMotion::GBufferMotion(std::shared_ptr<const GBuffer> gbuffer, FrameClock clock, float depth_tolerance)
    : gbuffer_(std::move(gbuffer)), clock_(clock), depth_tolerance_(depth_tolerance) {
  if (!gbuffer_ || !gbuffer_->scene) throw std::invalid_argument("GBufferMotion needs a traced G-buffer");
}

glm::vec3 surface_point_at(const GBuffer& g, std::size_t pixel, const scene::SceneState& state) {
  const std::uint32_t index = g.object_id[pixel];
  const scene::Object& object = g.scene->objects[index];
  if (!object.dynamic) return g.object_position[pixel];
  glm::vec3 point = g.object_position[pixel];
  if (const scene::DeformedVertices* pose = state.pose(index)) {
    const glm::uvec3 corners = object.mesh.triangles[g.primitive_id[pixel]];
    const glm::vec2 b = g.barycentric[pixel];
    point = (1.0f - b.x - b.y) * pose->positions[corners.x] + b.x * pose->positions[corners.y] +
            b.y * pose->positions[corners.z];
  }
  return glm::vec3(state.object_transforms[index] * glm::vec4(point, 1.0f));
}

MotionField GBufferMotion::toward(int reference_frame, const MotionSource* reference) const {
  MotionField field;
  toward(reference_frame, reference, field);
  return field;
}

void GBufferMotion::toward(int reference_frame, const MotionSource* reference, MotionField& field) const {
  const GBuffer& g = *gbuffer_;
  if (field.width != g.width || field.height != g.height) field = MotionField(g.width, g.height);
  field.frame = g.frame;
  field.reference_frame = reference_frame;
  fill_rows(reference_frame, reference, 1, field.dx.data(), field.dy.data(), field.valid.data());
}

void GBufferMotion::toward_rows(int reference_frame, int row_step, const MotionSource* reference,
                                SampledMotionField& field) const {
  const GBuffer& g = *gbuffer_;
  field.resize(g.width, g.height, row_step);
  field.frame = g.frame;
  field.reference_frame = reference_frame;
  fill_rows(reference_frame, reference, row_step, field.dx.data(), field.dy.data(), field.valid.data());
}

void GBufferMotion::fill_rows(int reference_frame, const MotionSource* reference, int row_step, float* out_dx,
                              float* out_dy, std::uint8_t* out_valid) const {
  const GBuffer& g = *gbuffer_;
  const int width = g.width, height = g.height;
  const int rows = (height + row_step - 1) / row_step;
  const std::vector<float>* reference_depth = reference ? &reference->view_depth() : nullptr;
  if (reference_depth && reference_depth->size() != g.pixel_count())
    throw std::invalid_argument("reference MotionSource has a different resolution");

  const scene::SceneState state = g.scene->state_at(clock_.time_of(reference_frame));
  // A steered camera is not in the scene: the reference frame's camera is the one its own
  // scene_source recorded. A frame not recorded (not started yet, or past the feed's history)
  // has no camera to project with; this frame's own camera then gives zero camera motion.
  const scene::CameraProjection camera(
      g.camera_feed ? g.camera_feed->recorded(reference_frame).value_or(g.camera) : state.camera, width, height);
  const scene::CameraProjection own_camera(g.camera, width, height);
  const glm::vec3 reference_position = camera.camera().position;
  const float tolerance = depth_tolerance_;
  // Where pixel i's visible point is in the reference frame's world. A static object's mesh
  // space is world space; a moving or deforming one's point goes through surface_point_at.
  auto world_point = [&](std::size_t i, int x, int y) {
    if (!g.hit(i)) {
      // A point at infinity along this pixel's ray: only the camera's rotation moves it.
      return reference_position + own_camera.ray_direction(static_cast<float>(x) + 0.5f, static_cast<float>(y) + 0.5f);
    }
    return surface_point_at(g, i, state);
  };

  // Pixel (x, y)'s motion from where its point projects in the reference frame: valid where
  // that is on screen, in front of the camera and, when the reference frame's depths are
  // given, seen there: if the pixel it lands in saw a surface at (nearly) this depth. Only
  // that pixel: accepting any of its neighbours would pass the one-pixel rim of a disoccluded
  // strip as visible.
  auto finish = [&](std::size_t i, std::size_t out, int x, int y, glm::vec2 there, float depth) {
    const glm::vec2 here(static_cast<float>(x) + 0.5f, static_cast<float>(y) + 0.5f);
    bool valid = depth > 0.0f;
    if (!g.hit(i)) depth = std::numeric_limits<float>::infinity();
    valid = valid && there.x >= 0.0f && there.x < static_cast<float>(width) && there.y >= 0.0f &&
            there.y < static_cast<float>(height);
    if (valid && reference_depth) {
      if (std::isinf(depth)) {
        const int rx = static_cast<int>(there.x), ry = static_cast<int>(there.y);
        valid = std::isinf((*reference_depth)[static_cast<std::size_t>(ry) * width + rx]);
      } else {
        const int rx = std::clamp(static_cast<int>(there.x), 0, width - 1);
        const int ry = std::clamp(static_cast<int>(there.y), 0, height - 1);
        const float seen = (*reference_depth)[static_cast<std::size_t>(ry) * width + rx];
        valid = std::abs(seen - depth) <= tolerance * depth;
      }
    }
    if (valid) {
      out_dx[out] = there.x - here.x;
      out_dy[out] = there.y - here.y;
    } else {
      // Off-screen or hidden: the displacement is still exact where it exists (behind the
      // camera it does not), so keep it when finite for the encoder's candidate search.
      const bool finite = depth > 0.0f && std::isfinite(there.x) && std::isfinite(there.y);
      out_dx[out] = finite ? there.x - here.x : 0.0f;
      out_dy[out] = finite ? there.y - here.y : 0.0f;
    }
    out_valid[out] = valid ? 1 : 0;
  };

#if defined(__AVX2__) && defined(__FMA__)
  // Which lanes hit a moving object: compared with each of a few, looked up among many.
  std::vector<std::int32_t> dynamic_of(g.scene->objects.size()), moving;
  for (std::size_t object = 0; object < dynamic_of.size(); ++object) {
    const bool dynamic = g.scene->objects[object].dynamic;
    dynamic_of[object] = dynamic ? -1 : 0;
    if (dynamic) moving.push_back(static_cast<std::int32_t>(object));
  }
  auto moving_lanes = [&](__m256i ids, __m256i hit) {
    if (moving.size() > 4) return _mm256_mask_i32gather_epi32(_mm256_setzero_si256(), dynamic_of.data(), ids, hit, 4);
    __m256i any = _mm256_setzero_si256();
    for (std::int32_t object : moving) any = _mm256_or_si256(any, _mm256_cmpeq_epi32(ids, _mm256_set1_epi32(object)));
    return any;
  };
  // Eight consecutive vec3 (24 floats) as their x, y and z lanes.
  auto transpose = [](const float* xyz, __m256& x, __m256& y, __m256& z) {
    const __m256 a = _mm256_loadu_ps(xyz), b = _mm256_loadu_ps(xyz + 8), c = _mm256_loadu_ps(xyz + 16);
    auto pick = [](__m256 v, int i0, int i1, int i2, int i3, int i4, int i5, int i6, int i7) {
      return _mm256_permutevar8x32_ps(v, _mm256_setr_epi32(i0, i1, i2, i3, i4, i5, i6, i7));
    };
    x = _mm256_blend_ps(_mm256_blend_ps(pick(a, 0, 3, 6, 0, 0, 0, 0, 0), pick(b, 0, 0, 0, 1, 4, 7, 0, 0), 0b00111000),
                        pick(c, 0, 0, 0, 0, 0, 0, 2, 5), 0b11000000);
    y = _mm256_blend_ps(_mm256_blend_ps(pick(a, 1, 4, 7, 0, 0, 0, 0, 0), pick(b, 0, 0, 0, 2, 5, 0, 0, 0), 0b00011000),
                        pick(c, 0, 0, 0, 0, 0, 0, 3, 6), 0b11100000);
    z = _mm256_blend_ps(_mm256_blend_ps(pick(a, 2, 5, 0, 0, 0, 0, 0, 0), pick(b, 0, 0, 0, 3, 6, 0, 0, 0), 0b00011100),
                        pick(c, 0, 0, 0, 0, 0, 1, 4, 7), 0b11100000);
  };
#endif

  tbb::parallel_for(tbb::blocked_range<int>(0, rows), [&](const tbb::blocked_range<int>& sampled) {
    // One row's points first, then all of them projected at once, then each checked, every
    // step in vector lanes where the CPU has them: the same operations as world_point and
    // finish lane by lane, so the same bits.
    std::vector<float> world_x(width), world_y(width), world_z(width), there_x(width), there_y(width), depths(width);
    for (int row = sampled.begin(); row != sampled.end(); ++row) {
      const int y = row * row_step;
      const std::size_t first = static_cast<std::size_t>(y) * width;
      const std::size_t out_first = static_cast<std::size_t>(row) * width;
      int x = 0;
#if defined(__AVX2__) && defined(__FMA__)
      const __m256i no_hit = _mm256_set1_epi32(-1);
      for (; x + 8 <= width; x += 8) {
        const std::size_t i = first + x;
        const __m256i ids = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(g.object_id.data() + i));
        const __m256i hit = _mm256_xor_si256(_mm256_cmpeq_epi32(ids, no_hit), no_hit);
        const __m256i dynamic = moving_lanes(ids, hit);
        __m256 px, py, pz;
        transpose(&g.object_position[i].x, px, py, pz);
        _mm256_storeu_ps(world_x.data() + x, px);
        _mm256_storeu_ps(world_y.data() + x, py);
        _mm256_storeu_ps(world_z.data() + x, pz);
        // Background and moving objects, rare in most rows, one by one.
        unsigned special = static_cast<unsigned>(
            _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_or_si256(_mm256_xor_si256(hit, no_hit), dynamic))));
        for (; special != 0; special &= special - 1) {
          const int lane = __builtin_ctz(special);
          const glm::vec3 world = world_point(i + lane, x + lane, y);
          world_x[x + lane] = world.x;
          world_y[x + lane] = world.y;
          world_z[x + lane] = world.z;
        }
      }
#endif
      for (; x < width; ++x) {
        const glm::vec3 world = world_point(first + x, x, y);
        world_x[x] = world.x;
        world_y[x] = world.y;
        world_z[x] = world.z;
      }
      camera.project(static_cast<std::size_t>(width), world_x.data(), world_y.data(), world_z.data(), there_x.data(),
                     there_y.data(), depths.data());
      x = 0;
#if defined(__AVX2__) && defined(__FMA__)
      const __m256 zero = _mm256_setzero_ps(), infinity = _mm256_set1_ps(std::numeric_limits<float>::infinity());
      const __m256 magnitude = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fffffff));
      const __m256 image_width = _mm256_set1_ps(static_cast<float>(width));
      const __m256 image_height = _mm256_set1_ps(static_cast<float>(height));
      const __m256 here_y = _mm256_set1_ps(static_cast<float>(y) + 0.5f);
      const __m256 tolerances = _mm256_set1_ps(tolerance);
      const __m256i width_lanes = _mm256_set1_epi32(width);
      for (; x + 8 <= width; x += 8) {
        const std::size_t i = first + x;
        const __m256i ids = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(g.object_id.data() + i));
        const __m256 hit = _mm256_castsi256_ps(_mm256_xor_si256(_mm256_cmpeq_epi32(ids, no_hit), no_hit));
        const __m256 there_x_lanes = _mm256_loadu_ps(there_x.data() + x);
        const __m256 there_y_lanes = _mm256_loadu_ps(there_y.data() + x);
        const __m256 projected_depth = _mm256_loadu_ps(depths.data() + x);
        const __m256 here_x = _mm256_add_ps(
            _mm256_cvtepi32_ps(_mm256_add_epi32(_mm256_set1_epi32(x), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7))),
            _mm256_set1_ps(0.5f));
        __m256 valid = _mm256_cmp_ps(projected_depth, zero, _CMP_GT_OQ);
        const __m256 depth = _mm256_blendv_ps(infinity, projected_depth, hit);
        valid = _mm256_and_ps(valid, _mm256_cmp_ps(there_x_lanes, zero, _CMP_GE_OQ));
        valid = _mm256_and_ps(valid, _mm256_cmp_ps(there_x_lanes, image_width, _CMP_LT_OQ));
        valid = _mm256_and_ps(valid, _mm256_cmp_ps(there_y_lanes, zero, _CMP_GE_OQ));
        valid = _mm256_and_ps(valid, _mm256_cmp_ps(there_y_lanes, image_height, _CMP_LT_OQ));
        if (reference_depth) {
          // Valid lanes land on screen, where truncation needs no clamp; the others read nothing.
          const __m256i landing = _mm256_add_epi32(
              _mm256_mullo_epi32(_mm256_cvttps_epi32(there_y_lanes), width_lanes), _mm256_cvttps_epi32(there_x_lanes));
          const __m256 seen = _mm256_mask_i32gather_ps(zero, reference_depth->data(), landing, valid, 4);
          const __m256 at_infinity = _mm256_cmp_ps(_mm256_and_ps(depth, magnitude), infinity, _CMP_EQ_OQ);
          const __m256 seen_at_infinity = _mm256_cmp_ps(_mm256_and_ps(seen, magnitude), infinity, _CMP_EQ_OQ);
          const __m256 same_surface = _mm256_cmp_ps(_mm256_and_ps(_mm256_sub_ps(seen, depth), magnitude),
                                                    _mm256_mul_ps(tolerances, depth), _CMP_LE_OQ);
          valid = _mm256_and_ps(valid, _mm256_blendv_ps(same_surface, seen_at_infinity, at_infinity));
        }
        __m256 finite = _mm256_cmp_ps(depth, zero, _CMP_GT_OQ);
        finite = _mm256_and_ps(finite, _mm256_cmp_ps(_mm256_and_ps(there_x_lanes, magnitude), infinity, _CMP_LT_OQ));
        finite = _mm256_and_ps(finite, _mm256_cmp_ps(_mm256_and_ps(there_y_lanes, magnitude), infinity, _CMP_LT_OQ));
        const __m256 keep = _mm256_or_ps(valid, finite);
        _mm256_storeu_ps(out_dx + out_first + x, _mm256_and_ps(keep, _mm256_sub_ps(there_x_lanes, here_x)));
        _mm256_storeu_ps(out_dy + out_first + x, _mm256_and_ps(keep, _mm256_sub_ps(there_y_lanes, here_y)));
        const __m128i words = _mm_packs_epi32(_mm256_castsi256_si128(_mm256_castps_si256(valid)),
                                              _mm256_extracti128_si256(_mm256_castps_si256(valid), 1));
        const __m128i bytes = _mm_and_si128(_mm_packs_epi16(words, words), _mm_set1_epi8(1));
        _mm_storel_epi64(reinterpret_cast<__m128i*>(out_valid + out_first + x), bytes);
      }
#endif
      for (; x < width; ++x) finish(first + x, out_first + x, x, y, glm::vec2(there_x[x], there_y[x]), depths[x]);
    }
  });
}

}  // namespace r2m::camera
