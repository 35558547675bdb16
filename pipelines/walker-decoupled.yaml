# walker-decoupled: the renderer and the encoder apart, the baseline for the coupled pipeline
# (walker.yaml): the walker-reference.yaml renderer (lightcuts per pixel at 2 % of the pixel's
# running estimate, no threshold map, no cache), then FFmpeg's mpeg2video, which searches for its
# own motion vectors (EPZS), at the default pipeline's qscale and GOP.
# Scene: a skinned figure walking past a sliding crate (self-contained; the figure is
# tests/walker_figure.h's glTF).
# bench/coupled_decoupled_bench runs it against walker.yaml: frame time, and the coded video's
# PSNR against the uncoded ground truth (walker-groundtruth.yaml).
pipeline: walker-decoupled
scene: ../scenes/walker.yaml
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
  encode:   {type: ffmpeg_encode, standard: mpeg2, qscale: 16, gop: {n: 12, m: 3}, motion_est: epzs}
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
  - frame -> encode
  - encode -> out
