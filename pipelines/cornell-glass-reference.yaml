# cornell-glass-reference: the constant-threshold reference: original lightcuts per pixel (2 % of the running estimate, no cache).
# Scene: the Cornell box with a mirror sphere and a rolling glass ball (self-contained).
# Direct light as in the default pipeline; indirect light from the photon-splatted anchor VPLs
# (light tree updated per frame), the same VPLs and distance clamp as cached_indirect, so the
# videos compare strategy against strategy.
pipeline: cornell-glass-reference
scene: ../scenes/cornell-glass.yaml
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
  indirect: {type: lightcut_constant, relative_threshold: 0.02, max_cut: 1000}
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
  # Weber's law on the whole pixel: the 2 % are of direct + indirect luminance, as in the paper.
  - direct -> indirect.direct
  - indirect -> frame.indirect
  - frame -> encode.frame
  - eye.motion -> encode.motion
  - encode -> out
