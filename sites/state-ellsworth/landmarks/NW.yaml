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
# confidence (extra key, ignored by the loader): good ~<=1 px image / <=1 px basemap; fair ~2-3 px; poor: far or soft
# feature, may be off by >0.5 m on the ground.  pick_name: the picker's working name (also ignored).
# later_pixels "2023-12" = frames/NE frame 0 (no cars on these points): each point found by normalised
#   cross-correlation of a 25x25 patch of the June image around the point (sub-pixel peak), checked in 6x-10x crops;
#   the view moved only ~1-2 px.  Not re-located: the two red pads of the west leg / far points (faded or too blurred).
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
    pixel: [333.5, 610.0]
    basemap_px: [425.5, 275.0]
    lat: 42.2297480
    lon: -83.7392465
    later_pixels:
      "2023-12": [334.3, 608.5]
    how: "8x fisheye crop, 10x/16x basemap; image shows 6 stripes, basemap 5 resolved: outermost ones used"
    confidence: fair
    pick_name: xb_Wn
  - id: NW02
    kind: crosswalk_stripe_corner
    description: "same bypass-lane crosswalk: westmost stripe, its south end"
    pixel: [341.0, 570.5]
    basemap_px: [425.5, 289.0]
    lat: 42.2297251
    lon: -83.7392465
    later_pixels:
      "2023-12": [341.4, 569.9]
    how: "8x fisheye crop, 10x/16x basemap crops; end of the outermost stripe (image resolves 6 stripes, basemap 5): stripe-end centre"
    confidence: fair
    pick_name: xb_Ws
  - id: NW03
    kind: crosswalk_stripe_corner
    description: "same bypass-lane crosswalk: eastmost stripe (next to the red island / refuge), its north end"
    pixel: [289.5, 573.0]
    basemap_px: [445.5, 275.0]
    lat: 42.2297481
    lon: -83.7392023
    later_pixels:
      "2023-12": [289.8, 573.2]
    how: "8x fisheye crop, 10x/16x basemap crops; end of the outermost stripe (image resolves 6 stripes, basemap 5): stripe-end centre"
    confidence: fair
    pick_name: xb_En
  - id: NW04
    kind: crosswalk_stripe_corner
    description: "same bypass-lane crosswalk: eastmost stripe, its south end"
    pixel: [295.5, 537.5]
    basemap_px: [445.5, 289.0]
    lat: 42.2297251
    lon: -83.7392023
    later_pixels:
      "2023-12": [295.5, 537.3]
    how: "8x fisheye crop, 10x/16x basemap crops; end of the outermost stripe (image resolves 6 stripes, basemap 5): stripe-end centre"
    confidence: good
    pick_name: xb_Es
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
    description: "same western red island: north end of its west curb, where the red island meets the crosswalk refuge (east end of the bypass-lane crosswalk)"
    pixel: [292.0, 533.5]
    basemap_px: [450.0, 285.5]
    lat: 42.2297309
    lon: -83.7391923
    how: "9x fisheye crop (end of the dark curb line), 12x basemap"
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
  - id: NW18
    kind: stop_bar_end
    description: "yield line (row of 4 wide dashes) across the north-leg south-bound entry lanes: eastmost dash, centre"
    pixel: [343.2, 273.2]
    basemap_px: [471.6, 371.3]
    lat: 42.2295902
    lon: -83.7391445
    later_pixels:
      "2023-12": [342.3, 271.5]
    how: "centroid in both images"
    confidence: good
    pick_name: Y1
  - id: NW19
    kind: stop_bar_end
    description: "same yield line: 2nd dash from the east, centre"
    pixel: [374.3, 259.9]
    basemap_px: [461.4, 376.2]
    lat: 42.2295821
    lon: -83.7391671
    how: "intensity-weighted centroid of the dash after local background subtraction, computed in both the fisheye image and the basemap; dash identity fixed by counting along the whole dash row, checked in 6x-12x crops"
    confidence: fair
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
