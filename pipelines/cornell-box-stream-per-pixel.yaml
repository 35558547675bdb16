# cornell-box-stream-per-pixel: cornell-box-stream with a lightcut per pixel instead of the
# irradiance cache: slower (at 128x128 about 3x), but the lightcuts are the frame's cost, so
# the qscale -> threshold -> cut coupling shows in the server's time per frame (at 128x128,
# qscale 2 -> 15: mean cut 72 -> 38 clusters, node time about -27 %). tests/serve uses it for
# the throttled-client check.
#
# From cornell-box-stream: the coupled Cornell box for `r2m serve`, one session per browser.
# The camera is the client's (the server's camera feed, one per session). mpeg_encode codes
# MPEG-1 I/P pictures (closed GOPs of 15, so a decoder whose IDCT differs from ours drifts for
# at most 14 P-pictures; JSMpeg's drift is measured in tests/serve) at the CBR target that the
# client's measured bandwidth sets (stream_bitrate, live). Its DCT and the qscale its rate
# control picks become the perceptual thresholds (dct_threshold), carried along the exact
# motion into the next frame, where they stop the irradiance-cache lightcuts: a slow client
# gets a coarser qscale, larger thresholds and smaller cuts. The light budget is a streaming
# one (fewer photons, few dynamic VPLs, sparser cache records and a smaller cut limit than
# cornell-box.yaml) so that several sessions share two cores. With the irradiance cache the
# smaller cuts save little time (at 128x128, qscale 2 -> 11: shadow rays -33 %, node time
# about -5 %; record placement and interpolation dominate); cornell-box-stream-per-pixel
# shows the saving where lightcuts are the cost. stream_sink paces frames by the client's
# acknowledgements.
# `frames` is ignored: a session runs until its client leaves.
pipeline: cornell-box-stream-per-pixel
scene: ../scenes/cornell-box.yaml
frames: 60
fps: 30
resolution: [512, 512]
max_frames_in_flight: 2
nodes:
  scene:     {type: scene_source}
  accel:     {type: accel_update, update: refit}
  photons:   {type: photon_trace, anchors: 1000, photons: 60000, bounces: 3, dynamic_photons: 256}
  tree:      {type: light_tree_update, build: greedy, swap_ratio: 0.7}
  eye:       {type: eye_rays, mode: packet}
  direct:    {type: direct_light, area_samples: 16}
  indirect:  {type: cached_indirect, strategy: per_pixel, max_cut: 300}
  reproject: {type: reproject}
  threshold: {type: dct_threshold, strategy: motion_compensated, gamma: 2.2, blend: 0.5}
  frame:     {type: tonemap, exposure: 1.0, gamma: 2.2}
  rate:      {type: stream_bitrate, bitrate: 2e6, min_bitrate: 5e4}
  encode:    {type: mpeg_encode, standard: mpeg1, bitrate: 2e6, vbv_buffer: 1e6, qscale_step: 2, gop: {n: 15, m: 1, closed: true}}
  out:       {type: stream_sink, max_in_flight: 6}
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
  - rate -> encode.bitrate, out.bitrate
  - encode.stream -> out.stream
  # The coupling (ALGORITHMS.md 5): the map of frame t, carried into frame t+1 along the exact
  # motion, stops the lightcuts of frame t+1.
  - frame -> threshold.frame
  - encode.luma_dct -> threshold.dct
  - eye.gbuffer -> reproject.gbuffer
  - "eye.gbuffer -> reproject.previous_gbuffer {delay: 1}"
  - "threshold.map -> reproject.previous_map {delay: 1}"
  - reproject.map -> threshold.previous, indirect.threshold
