# Landmarks of the camera on the NW corner pole (standard image nw_2022-06-23..., Dec 2023 frames in frames/NE).
#
# Corner decision (by view, checked against basemap/roundabout_large.jpg, north up):
#  - the view is rotated by about 154 deg (north points to the lower left of the image): the roundabout is at the top
#    of the image (south-east of the camera);
#  - around/below the camera: the wide curved sidewalk wrapping the landscaped grounds of the Level One Bank (bank
#    roof and drive at the bottom rim) = the NW quadrant of the basemap (curved sidewalk ~(250-420, 100-400));
#  - upper left: the north leg's right-turn bypass lane (lane-use word and curved arrow, crosswalk with red pads) and
#    the western red splitter island of the north leg; right: the west leg (W Ellsworth Rd) crosswalk on the NW-corner
#    sidewalk ramp and the west leg's large red splitter island at the top right;
#  - a pose fit to these landmarks puts the camera at basemap px ~(362, 355), inside the NW corner.
#  => camera NW.  README quirk confirmed: its December 2023 frames are in frames/NE (SIFT: June 2022 -> frames/NE frame 0
#     shift ~(0.6, -1.4) px, no rotation; image-circle centre unchanged within ~1 px).
# Pixel convention: OpenCV, pixel (col i, row j) centre = (i, j).  lat/lon = BasemapGeoref.pixel_to_wgs84(basemap_px).
# confidence (read by the fit for its "confidence" weighting variant): good ~<=1 px image / <=1 px basemap; fair ~2-3 px; poor: far or soft
# feature, may be off by >0.5 m on the ground.  pick_name: the picker's working name (also ignored).
# later_pixels "2023-12" = frames/NE frame 0 (no cars on these points): each point found by normalised
#   cross-correlation of a 25x25 patch of the June image around the point (sub-pixel peak), checked in 6x-10x crops;
#   the view moved only ~1-2 px.  Not re-located: the two red pads of the west leg / far points (faded or too blurred).
# Revision 2 (landmark refinement; fit measured with `msight calibrate --camera NW --no-write --report`):
#  - bypass-lane crosswalk (NW01/02/25/26/31/32): the image resolves 6 stripes and so does the basemap once its
#    profile is read column by column: stripes at basemap x ~425, 430, 435, 440, 445 (5 px = 0.9 m pitch) and a 6th at
#    x ~450-451 that merges with the light curb line of the refuge (its ends cannot be located there).  Mapped through a
#    fit without any crosswalk point, the image's 6 stripes span 25.7 basemap px (= 425..451, not 425..445).  Image stripe
#    k from the west (k = 1..5) = basemap stripe k; old NW03/NW04 had matched the image's eastmost stripe (the merged 6th)
#    to basemap stripe 5.  Stripe ends in both images = half-level crossing of the stripe's ridge intensity along its axis
#    (ridge traced with sub-pixel perpendicular profiles); the basemap ends line up on two straight crosswalk edges.
#  - west-leg crosswalk on the NW-corner ramp (NW28-30): 9 stripes in the image (June 2022 and Dec 2023 alike, ~11.8 px
#    pitch, none missing), 8 in the basemap at y 421.5 ... 461.5 (5 px pitch) with the 6th from the north (y ~446.5)
#    absent (worn or repainted); identity by counting from both ends (north: next to the red pad NW23, south: next to the
#    splitter-island concrete), checked against the fit (offsets 0-6 px for stripe k = k, vs ~6-7 px for k = k+1).
#    The 6th stripe is not used.  Points are stripe centroids (connected component above a 15 px median background in
#    the image, thresholded component in the basemap).
#  - later_pixels of new / re-picked points: the same measurement (trace, centroid) repeated in frames/NE frame 0,
#    cross-checked with the 25x25 NCC relocation (agree within ~1 px).
#  Candidates looked at and NOT used (no removal, never in the file):
#   * west-leg entry lane line, west end: the image line stops ~0.5 m short of the crosswalk, the basemap line 1.6 m
#     short (image end maps to basemap (262, 441.7), basemap end (268, 441)): paint differs.  Its east end (basemap
#     (360, 432)) is under a parked car's shadow in June 2022 (Dec 2023 shows the line continuing).
#   * grass/sidewalk corners at the west ramp path (basemap (240.6, 397.4), (257.7, 396.0)): sidewalk level, ~0.15 m above
#     the road; tried, the fit put them 0.35-0.5 m farther out than the pad and the crosswalk beside them; not paint.
#   * yield-line dashes west of NW19 (image (362, 267), (343, 273), (330, 280)): in the basemap under / against the
#     'State St' label.  West-leg exit crosswalk: under the 'W Ellsworth Rd' label and blurred in the image.
#   * north-leg main crosswalk (basemap x 482-517, y 262-280, ~29 m): blurred near the rim and half hidden by cars; the
#     nearest stripe comes out 43 px long in the image where the fit expects 36: not trusted.
#   * circulating-roadway dashes and the arrows of the west-leg exit (25-35 m): faint in both images, ambiguous.
#   * north of the camera (bank grounds: grass, trees, the bank building) there is no ground paint at all.
schema_version: 1
camera: NW
standard_image: standard/nw_2022-06-23_10-00-25-172987.jpg
frames_folder: frames/NE
later_views:
  "2023-12": frames/NE/2023-12-19_11-00-00-034395.jpg
basemap: basemap/roundabout_large.jpg
landmarks:
  - id: NW01
    kind: crosswalk_stripe_corner
    description: "crosswalk across the north-leg right-turn bypass lane (lane that runs from State St north leg into W Ellsworth west leg, west of the western red island): westmost stripe (next to the sidewalk), its north end (centre of the stripe end)"
    pixel: [332.0, 609.8]
    basemap_px: [425.1, 274.1]
    lat: 42.2297495
    lon: -83.7392474
    later_pixels:
      "2023-12": [332.1, 607.9]
    how: "re-picked (revision 2): stripe ridge traced in both images, end = half-level crossing of the ridge intensity (image: 10x crop check; basemap: column profiles); 2023-12 by the same trace (NCC agrees within 0.7 px)"
    confidence: fair
    pick_name: xb_Wn
  - id: NW02
    kind: crosswalk_stripe_corner
    description: "same bypass-lane crosswalk: westmost stripe, its south end"
    pixel: [340.9, 569.1]
    basemap_px: [422.9, 292.3]
    lat: 42.2297196
    lon: -83.7392523
    later_pixels:
      "2023-12": [340.9, 567.7]
    how: "re-picked (revision 2): stripe ridge traced in both images, end = half-level crossing; the old basemap pick (425.5, 289) was 2.6 px east / 3.3 px north of the basemap stripe's south end (the stripe slants 3 px west over its 18 px length); 2023-12 by the same trace"
    confidence: fair
    pick_name: xb_Ws
  - id: NW05
    kind: lane_marking_end
    description: "dotted lane line of the west-leg entry / circulating roadway south of the NW corner (row of short dashes parallel to the curb): dash straight south of the pole, centre"
    pixel: [751.7, 286.5]
    basemap_px: [359.0, 403.5]
    lat: 42.2295371
    lon: -83.7393936
    later_pixels:
      "2023-12": [752.2, 284.3]
    how: "intensity-weighted centroid after local background subtraction in both images; order of the dash row checked"
    confidence: good
    pick_name: dash_b0
  - id: NW06
    kind: lane_marking_end
    description: "same dotted line: next dash to the east, centre"
    pixel: [709.3, 272.2]
    basemap_px: [369.3, 401.5]
    lat: 42.2295404
    lon: -83.7393708
    how: "intensity-weighted centroid of the dash after local background subtraction, computed in both the fisheye image and the basemap; dash identity fixed by counting along the whole dash row, checked in 6x-12x crops"
    confidence: good
    pick_name: dash_b1
  - id: NW07
    kind: lane_marking_end
    description: "same dotted line: 2nd dash east of dash_b0, centre"
    pixel: [663.4, 259.2]
    basemap_px: [378.8, 399.4]
    lat: 42.2295439
    lon: -83.7393498
    later_pixels:
      "2023-12": [664.2, 257.0]
    how: "intensity-weighted centroid of the dash after local background subtraction, computed in both the fisheye image and the basemap; dash identity fixed by counting along the whole dash row, checked in 6x-12x crops"
    confidence: good
    pick_name: dash_b2
  - id: NW08
    kind: lane_marking_end
    description: "same dotted line: 3rd dash east of dash_b0 (next one east is hidden by the pole), centre"
    pixel: [619.7, 249.6]
    basemap_px: [388.3, 397.4]
    lat: 42.2295472
    lon: -83.7393288
    how: "intensity-weighted centroid of the dash after local background subtraction, computed in both the fisheye image and the basemap; dash identity fixed by counting along the whole dash row, checked in 6x-12x crops"
    confidence: good
    pick_name: dash_b3
  - id: NW09
    kind: lane_marking_end
    description: "same dotted line: westmost dash (one west of dash_b0), centre"
    pixel: [793.6, 302.4]
    basemap_px: [349.0, 405.8]
    lat: 42.2295333
    lon: -83.7394157
    later_pixels:
      "2023-12": [793.8, 300.2]
    how: "intensity-weighted centroid of the dash in both images (basemap blob touches the curb highlight); checked in 8x crops"
    confidence: fair
    pick_name: dash_b8
  - id: NW10
    kind: other
    description: "white word marking (lane-use legend) on the bypass lane just north of the roundabout: centre of the word block"
    pixel: [477.8, 299.2]
    basemap_px: [411.4, 373.4]
    lat: 42.2295866
    lon: -83.7392777
    later_pixels:
      "2023-12": [477.6, 297.0]
    how: "intensity-weighted centroid of the whole legend in both images, checked in 4x/16x crops"
    confidence: good
    pick_name: only_c
  - id: NW11
    kind: other
    description: "same bypass-lane word marking: north-west corner of the legend block"
    pixel: [484.0, 333.0]
    basemap_px: [405.5, 366.5]
    lat: 42.2295979
    lon: -83.7392907
    how: "8x crops; block corner soft, +-2 px"
    confidence: fair
    pick_name: only_N
  - id: NW12
    kind: other
    description: "same bypass-lane word marking: south-east corner of the legend block"
    pixel: [481.0, 268.0]
    basemap_px: [419.0, 380.5]
    lat: 42.2295750
    lon: -83.7392609
    how: "8x crops; block corner soft, +-2 px"
    confidence: fair
    pick_name: only_S
  - id: NW13
    kind: arrow_tip
    description: "curved lane-use arrow on the bypass lane (north of the word marking): centre of the arrow"
    pixel: [361.0, 443.4]
    basemap_px: [425.2, 331.9]
    lat: 42.2296547
    lon: -83.7392472
    later_pixels:
      "2023-12": [360.9, 441.8]
    how: "intensity-weighted centroid in both images (basemap arrow is only ~10 px)"
    confidence: fair
    pick_name: arrow_c
  - id: NW14
    kind: island_nose
    description: "north-leg western red splitter island (between bypass lane and south-bound entry lanes): its south tip at the circulating roadway"
    pixel: [460.0, 238.0]
    basemap_px: [432.5, 390.0]
    lat: 42.2295594
    lon: -83.7392310
    later_pixels:
      "2023-12": [458.5, 236.7]
    how: "5x/8x crops of both images"
    confidence: good
    pick_name: A_tip
  - id: NW15
    kind: curb_corner
    description: "same western red island: north end of the dark line along its west curb (curb shadow on the gutter), where the curb stops at the crosswalk refuge (just south of the eastmost crosswalk stripe)"
    pixel: [292.0, 533.5]
    basemap_px: [453.7, 286.8]
    lat: 42.2297287
    lon: -83.7391841
    how: "basemap re-picked (revision 2): the image pick is the end of the dark curb line; the old basemap pick (450, 285.5) was on the light stripe / gutter 3.5 px west of the basemap's dark curb line (x ~453.8, ends at y ~286.8 by its intensity profile); image pixel kept (9x crop)"
    confidence: fair
    pick_name: A_s_curb
  - id: NW16
    kind: curb_corner
    description: "north tip of the narrow grass strip between the wide curved sidewalk and the bypass lane, at the bypass-lane crosswalk"
    pixel: [364.0, 607.0]
    basemap_px: [410.0, 291.5]
    lat: 42.2297209
    lon: -83.7392808
    later_pixels:
      "2023-12": [364.7, 605.9]
    how: "6x raw and enhanced fisheye crops, 12x basemap"
    confidence: fair
    pick_name: grass_tip
  - id: NW17
    kind: other
    description: "red detectable-warning pad at the west end of the bypass-lane crosswalk: pad centre"
    pixel: [351.5, 605.0]
    basemap_px: [416.5, 284.0]
    lat: 42.2297332
    lon: -83.7392664
    later_pixels:
      "2023-12": [352.4, 603.9]
    how: "6x R-G enhanced crop, 12x basemap; centre of the pink patch"
    confidence: fair
    pick_name: pad_c
  - id: NW19
    kind: stop_bar_end
    description: "same yield line: 2nd dash from the east, centre"
    pixel: [377.7, 258.8]
    basemap_px: [461.4, 376.2]
    lat: 42.2295821
    lon: -83.7391671
    later_pixels:
      "2023-12": [377.1, 256.0]
    how: "image re-picked (revision 2): background-subtracted centroid of the bright dash (373-384 px); the old pick (374.3, 259.9) included the lamp-head shadow patch left of the dash (Dec 2023 shows the dash ends at ~373 too); basemap centroid unchanged (recomputed 461.4, 376.2); 2023-12 by the same centroid"
    confidence: good
    pick_name: Y2
  - id: NW20
    kind: stop_bar_end
    description: "same yield line: 3rd dash from the east, centre"
    pixel: [401.1, 250.7]
    basemap_px: [452.6, 380.0]
    lat: 42.2295759
    lon: -83.7391866
    how: "intensity-weighted centroid of the dash after local background subtraction, computed in both the fisheye image and the basemap; dash identity fixed by counting along the whole dash row, checked in 6x-12x crops"
    confidence: fair
    pick_name: Y3
  - id: NW21
    kind: stop_bar_end
    description: "same yield line: westmost dash, next to the western island tip, centre"
    pixel: [425.7, 244.0]
    basemap_px: [441.9, 384.7]
    lat: 42.2295682
    lon: -83.7392102
    later_pixels:
      "2023-12": [425.2, 242.1]
    how: "intensity-weighted centroid of the dash after local background subtraction, computed in both the fisheye image and the basemap; dash identity fixed by counting along the whole dash row, checked in 6x-12x crops"
    confidence: good
    pick_name: Y4
  - id: NW22
    kind: island_nose
    description: "west-leg red splitter island (large red island between the W Ellsworth entry and exit): its north-east corner (nose facing the roundabout)"
    pixel: [705.0, 131.0]
    basemap_px: [393.0, 455.0]
    lat: 42.2294527
    lon: -83.7393184
    how: "7x fisheye crop, 12x basemap; rounded nose, far (25 m), +-3 px"
    confidence: poor
    pick_name: WI_NE
  - id: NW23
    kind: other
    description: "red detectable-warning pad at the north end of the west-leg crosswalk (curb ramp on the NW corner sidewalk): pad centre"
    pixel: [1003.0, 476.0]
    basemap_px: [248.5, 415.0]
    lat: 42.2295179
    lon: -83.7396380
    how: "5x CLAHE fisheye crop, 9x basemap; washed-out area near the rim, +-3 px"
    confidence: poor
    pick_name: pad_W
  - id: NW24
    kind: island_nose
    description: "west-leg red splitter island: its south-east corner (end of its roundabout-facing east curb, at the exit lane)"
    pixel: [747.0, 101.0]
    basemap_px: [392.0, 499.5]
    lat: 42.2293797
    lon: -83.7393206
    how: "7x raw and R-G enhanced fisheye crops (end of the white curb line), 12x basemap; far (25 m), +-4 px"
    confidence: poor
    pick_name: WI_SE
  - id: NW25
    kind: crosswalk_stripe_corner
    description: "bypass-lane crosswalk: 2nd stripe from the east (basemap stripe 5 of 6 from the west, x ~445), its north end (centre of the stripe end)"
    pixel: [297.9, 579.2]
    basemap_px: [446.8, 270.2]
    lat: 42.2297559
    lon: -83.7391994
    later_pixels:
      "2023-12": [297.9, 578.8]
    how: "stripe ridge traced in both images (sub-pixel perpendicular profiles), end = half-level crossing of the ridge intensity; checked in 10x (image) and 12x (basemap) crops; 2023-12 by the same trace"
    confidence: good
  - id: NW26
    kind: crosswalk_stripe_corner
    description: "bypass-lane crosswalk: 2nd stripe from the east (basemap x ~445), its south end"
    pixel: [303.0, 544.2]
    basemap_px: [444.0, 287.6]
    lat: 42.2297274
    lon: -83.7392056
    later_pixels:
      "2023-12": [303.0, 542.6]
    how: "stripe ridge traced in both images, end = half-level crossing; 10x / 12x crops; 2023-12 by the same trace"
    confidence: good
  - id: NW27
    kind: lane_marking_end
    description: "dotted line of NW05-NW09, east of the lamp pole: 3rd dash east of NW08 (the 1st is hidden by the pole, the 2nd half under the lamp head), just west of the western island tip; dash centre"
    pixel: [502.9, 235.4]
    basemap_px: [415.5, 392.2]
    lat: 42.2295558
    lon: -83.7392686
    later_pixels:
      "2023-12": [502.2, 233.0]
    how: "background-subtracted intensity centroid in both images (image dash 494-514 px, fully clear of the lamp head; basemap dash only ~4 px long); dash order from the basemap row 388.3 / 398 / 408 / 415.5 / 423.5 and the image row 620 / hidden / 537 / 503; 2023-12 by the same centroid (NCC agrees)"
    confidence: fair
  - id: NW28
    kind: other
    description: "west-leg crosswalk (across the W Ellsworth entry lanes at the NW-corner ramp): 2nd stripe from the north (from the red pad NW23), stripe centroid"
    pixel: [1008.5, 448.6]
    basemap_px: [250.4, 426.6]
    lat: 42.2294989
    lon: -83.7396338
    later_pixels:
      "2023-12": [1008.1, 446.7]
    how: "stripe centroid: image = connected component above a 15 px median background (+12), intensity-weighted; basemap = component above the local median (+30..45); identity by counting (see header); 8x crops; 2023-12 by the same component centroid"
    confidence: fair
  - id: NW29
    kind: other
    description: "west-leg crosswalk: 5th stripe from the north (last one before the stripe that is missing in the basemap), stripe centroid"
    pixel: [1012.0, 412.7]
    basemap_px: [250.2, 441.9]
    lat: 42.2294738
    lon: -83.7396343
    later_pixels:
      "2023-12": [1011.0, 409.9]
    how: "stripe centroid as NW28; 8x crops; 2023-12 by the same component centroid"
    confidence: fair
  - id: NW30
    kind: other
    description: "west-leg crosswalk: 8th stripe from the north = 2nd from the south (splitter-island) end, stripe centroid"
    pixel: [1011.7, 378.1]
    basemap_px: [251.2, 456.8]
    lat: 42.2294494
    lon: -83.7396321
    later_pixels:
      "2023-12": [1012.0, 377.1]
    how: "stripe centroid as NW28; 8x crops; 2023-12 by the same component centroid"
    confidence: fair
  - id: NW31
    kind: crosswalk_stripe_corner
    description: "bypass-lane crosswalk: 3rd stripe from the west (basemap x ~435), its north end"
    pixel: [314.0, 594.8]
    basemap_px: [436.6, 272.3]
    lat: 42.2297525
    lon: -83.7392220
    later_pixels:
      "2023-12": [313.9, 594.2]
    how: "stripe ridge traced in both images, end = half-level crossing; 10x / 12x crops; 2023-12 by the same trace"
    confidence: good
  - id: NW32
    kind: crosswalk_stripe_corner
    description: "bypass-lane crosswalk: 3rd stripe from the west (basemap x ~435), its south end"
    pixel: [321.5, 558.4]
    basemap_px: [433.9, 290.0]
    lat: 42.2297234
    lon: -83.7392279
    later_pixels:
      "2023-12": [322.2, 557.5]
    how: "stripe ridge traced in both images, end = half-level crossing; 10x / 12x crops; 2023-12 by the same trace"
    confidence: good
# Removed landmarks (ids not reused):
#  - removed NW03: bypass-lane crosswalk, eastmost image stripe (north end): it is the 6th stripe, which in the basemap merges with the refuge's curb line at x ~450 (the pick used basemap stripe 5 at x 445.5, 0.9 m off); its ends cannot be located in the basemap. Replaced by NW25 (2nd stripe from the east).
#  - removed NW04: same stripe as NW03 (south end), same mismatch; replaced by NW26.
#  - removed NW18: eastmost yield-line dash: its basemap blob (471.6, 371.3) sits against the white outline of the 'State St' map label, and the image shows two dashes 1 m either side of it (image (362, 267) and (343, 273) map to basemap (466, 372) and (476.5, 368) through a fit without NW18); the dashes under the label cannot be checked, so there is no reliable match (LOO 0.89 m in revision 1).
