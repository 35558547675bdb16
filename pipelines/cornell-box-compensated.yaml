# cornell-box-compensated: cornell-box.yaml with the VPL singularities removed without losing
# their energy: the distance clamp widened to 0.1 x the scene diagonal (no VPL lights a point
# closer than that with more than its clamped share, so no blotches along the edges and
# corners), and the share the clamp takes path traced back (32 bias-compensation rays per pixel,
# a lightcut at each hit). Scene: the textured Cornell box with the rolling ball (self-contained).
# Against cornell-box-pathtraced.yaml (frame 0, 256x256, 4096 paths per pixel, both blurred by
# 1.5 px, bench/reference_error.py): p99 10.4 %, max 35 % of the relative luminance difference,
# mean -0.4 %, against p99 32 %, max 186 % for cornell-box.yaml (the irradiance cache with the
# same compensation: p99 15 %); it costs about 25 times the indirect light's CPU time.
pipeline: cornell-box-compensated
scene: ../scenes/cornell-box.yaml
frames: 60
fps: 30
resolution: [512, 512]
max_frames_in_flight: 2
nodes:
  scene:    {type: scene_source}
  accel:    {type: accel_update, update: refit}
  photons:  {type: photon_trace, anchors: 2000, photons: 300000, bounces: 4}
  tree:     {type: light_tree_update, build: greedy, swap_ratio: 0.7}
  eye:      {type: eye_rays, mode: packet}
  direct:   {type: direct_light, area_samples: 64}
  indirect:  {type: cached_indirect, strategy: per_pixel, max_cut: 1000, min_distance: 0.1, compensation: 32}
  reproject: {type: reproject}
  threshold: {type: dct_threshold, strategy: motion_compensated, gamma: 2.0, blend: 0.5}
  frame:    {type: tonemap, exposure: 1.0, gamma: 2.2}
  encode:   {type: mpeg_encode, standard: mpeg2, qscale: 16, gop: {n: 12, m: 3}}
  out:      {type: mux, path: video.mpg}
edges:
  - scene -> accel
  - accel -> eye, direct, photons, indirect
  - scene -> eye
  - photons.vpls -> tree.vpls
  - "tree.tree -> tree.previous {delay: 1}"
  - tree.tree -> indirect.tree
  - photons.dynamic_vpls -> indirect.dynamic_vpls
  - eye.gbuffer -> direct, indirect
  - direct -> frame.direct
  - indirect -> frame.indirect
  # The 2 % fallback (frame 0, disoccluded pixels) is of the whole pixel, direct light included.
  - direct -> indirect.direct
  - frame -> encode.frame
  - eye.motion -> encode.motion
  - encode.stream -> out
  # The coupling: the map computed after frame t, carried into frame t+1 along the exact
  # motion, stops the lightcuts of frame t+1 (ALGORITHMS.md 5).
  - frame -> threshold.frame
  - encode.luma_dct -> threshold.dct
  - eye.gbuffer -> reproject.gbuffer
  - "eye.gbuffer -> reproject.previous_gbuffer {delay: 1}"
  - "threshold.map -> reproject.previous_map {delay: 1}"
  - reproject.map -> threshold.previous, indirect.threshold
