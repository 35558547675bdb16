#pragma once
// What a per-pixel shader keeps of the previous frame so that a pixel whose light cannot have
// changed is not shaded again: the same surface point (the G-buffer entry bit for bit: a still
// camera), the same light tree content and the same geometry (the versions the framework
// gives), and a ΔY the kept cut still meets the stopping rule for (TileCuts::meets: usually
// below the ΔY it was chosen for, so a map that wavers frame to frame keeps it). The kept
// result is then bit for bit the previous frame's. Everything else is shaded as usual.
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include <glm/glm.hpp>

#include "graph/band.h"
#include "nodes/camera/gbuffer.h"

namespace r2m::shade {

class PixelReuse {
 public:
  // The pixels of `gbuffer` that may take their kept result, given this frame's light and
  // geometry versions and per-pixel ΔY (negative: the relative rule, reusable only for the
  // relative rule), among the rows of `rows` kept last time; empty when none may.
  std::vector<std::uint8_t> reusable(const camera::GBuffer& gbuffer, std::uint64_t light_version,
                                     std::uint64_t geometry_version, std::span<const float> thresholds,
                                     graph::RowBand rows) const;
  // Adds the kept results of the reusable pixels to `radiance` and `cut_sizes`.
  void apply(std::span<const std::uint8_t> reusable, std::span<glm::vec3> radiance, std::span<float> cut_sizes) const;
  // Keeps this frame's results: `steering` the ΔY each pixel was shaded for (negative: the
  // relative rule), `added` what the shader added to each pixel's radiance, `meets` the
  // smallest ΔY each shaded pixel's cut is good for (a reused pixel keeps its old one). Only the
  // rows of `rows` are kept (those this shader computed: its band under mpirun).
  void keep(std::shared_ptr<const camera::GBuffer> gbuffer, std::uint64_t light_version,
            std::uint64_t geometry_version, std::span<const float> steering, std::span<const float> meets,
            std::span<const std::uint8_t> reused, std::vector<glm::vec3> added, std::span<const float> cut_sizes,
            graph::RowBand rows);

 private:
  std::shared_ptr<const camera::GBuffer> gbuffer_;
  std::uint64_t light_version_ = 0, geometry_version_ = 0;
  std::vector<float> thresholds_;            // per pixel, the smallest ΔY its kept cut meets
  std::vector<std::uint8_t> kept_relative_;  // per pixel, whether the relative rule chose it
  std::vector<glm::vec3> added_;
  std::vector<float> cut_sizes_;
  graph::RowBand rows_;
};

}  // namespace r2m::shade
