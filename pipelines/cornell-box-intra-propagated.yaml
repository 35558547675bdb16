# cornell-box-intra-propagated: the coupled pipeline with the intra_propagated strategy (the
# paper's future work): Eq. 1-4 run only on I-pictures; P- and B-pictures get the
# last map carried along the exact motion by reproject, relaxed by `relaxation` for B-pictures.
# Scene: the textured Cornell box with the rolling ball (self-contained).
# The encoder takes the renderer's exact motion; after each frame dct_threshold turns the
# encoder's DCT and qscale into per-pixel tolerable errors, which reproject carries along the
# motion into the next frame, where they stop the irradiance-cache lightcuts.
pipeline: cornell-box-intra-propagated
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
  indirect:  {type: cached_indirect, strategy: irradiance_cache, max_cut: 1000}
  reproject: {type: reproject}
  threshold: {type: dct_threshold, strategy: intra_propagated, relaxation: 1.5, gamma: 2.0, blend: 0.5}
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
