# Landmarks of the camera on the SOUTH-EAST corner pole (standard image se_..., Dec-2023 frames in frames/SE).
# Corner decision: the view shows the central island to the top (north-west), the State St northbound
# entry with two YIELD legends and the long pink south-leg splitter on the left, the W Ellsworth eastbound
# exit with its pink/concrete median and a crosswalk ~33 m east on the right, and at the bottom the
# fuel-station canopy and red LED price signs; on the basemap that station (the "Sp..." canopy) is in the
# south-east quadrant and the pole stands on the grass island between the south entry and the east exit.
# A pose fit to these landmarks puts the camera at basemap px ~(651, 602), i.e. south-east of the
# roundabout centre (531, 494). frames/SE shows the same view: SIFT similarity June-2022 -> 2023-12-19
# frame 0 is rotation -0.06 deg, shift ~1 px (the view is unchanged), so later pixels differ by <1 px.
# The basemap (Google imagery) is blurred and some paint differs from 2022 (circulatory arrows moved,
# the south-leg crosswalk is missing), so arrows were not used; ids marked UNSURE in their description
# gave the largest residuals in a test fit (equidistant+k1 fisheye, pose, plus central-island circle).
# Picked by hand (helper session); scratch crops in /tmp only.
# Refinement session (helper, scratch in /tmp/lm_SE only): before 24 landmarks, rmse 0.51 m, leave-one-out 0.68 m, max 1.52 m
# (outlier SE05). Re-picked SE04 (ground centroid of the legend), SE05 (corner of the straight pink edges), SE07 (pixel at the
# corner on the fisheye resampled onto the basemap), SE08 (both images, corner instead of a point down the north edge); added
# SE25-SE26 (circulatory lane-line dashes, 15-27 m west-north-west: the central island side had only SE12) and SE27-SE28
# (3rd and 4th yield-line dashes). Nothing removed. Checked and NOT used: the outer-lane YIELD (a dark vehicle covers it in the
# basemap), circulatory arrows (moved), the south-leg crosswalk (not in the basemap), the east-leg lane line end at the crosswalk
# (2.7 px longer in the fisheye, radial blur at 35 m), the far side of the east splitter (grazing view), sidewalk corners east of
# the pole (rounded, only constructed corners possible), anything south-east of the pole (the pole itself covers that sector),
# the east-leg westbound lanes and the south-west exit (the basemap has 'W Ellsworth Rd' / 'State St' map labels burned in).
schema_version: 1
camera: SE
standard_image: standard/se_2022-06-23_10-00-20-291065.jpg
frames_folder: frames/SE
later_views:
  "2023-12": frames/SE/2023-12-19_11-00-00-129365.jpg
basemap: basemap/roundabout_large.jpg
landmarks:
  - id: SE01
    kind: other
    description: "UNSURE (basemap dash faint). Centroid of the 5th dash (counted from the splitter nose) of the dashed yield line across the two-lane State St northbound (south-leg) entry, next to the grass-island curb"
    pixel: [599.6, 359.2]
    basemap_px: [625.8, 607.8]
    lat: 42.2292028
    lon: -83.7388032
    later_pixels:
      "2023-12": [599.3, 360.1]
    how: "intensity-weighted centroid of the white dash (pixels brighter than the local median background by >40 grey levels in the fisheye image, >8 in the basemap) inside a window drawn around the whole dash; window and result checked by eye in 9x-10x crops"
  - id: SE02
    kind: other
    description: "UNSURE (basemap dash longer/older paint). Centroid of the lane-line dash on the circulatory roadway between the south entry and the east exit, about 9 m north-east of the pole"
    pixel: [897.5, 460.0]
    basemap_px: [667.0, 554.0]
    lat: 42.2292912
    lon: -83.7387121
    how: "intensity-weighted centroid of the white dash (pixels brighter than the local median background by >40 grey levels in the fisheye image, >8 in the basemap) inside a window drawn around the whole dash; window and result checked by eye in 9x-10x crops"
  - id: SE03
    kind: other
    description: "UNSURE (basemap dash faint). Centroid of the 2nd dash (counted from the splitter nose) of the dashed yield line across the State St northbound entry"
    pixel: [519.2, 276.6]
    basemap_px: [597.4, 618.4]
    lat: 42.2291854
    lon: -83.7388661
    later_pixels:
      "2023-12": [519.4, 277.1]
    how: "intensity-weighted centroid of the white dash (pixels brighter than the local median background by >40 grey levels in the fisheye image, >8 in the basemap) inside a window drawn around the whole dash; window and result checked by eye in 9x-10x crops"
  - id: SE04
    kind: other
    description: "Centroid of the whole YIELD legend in the inner (splitter-side) lane of the State St northbound entry; basemap legend is blurred"
    pixel: [442.3, 311.2]
    basemap_px: [591.4, 640.5]
    lat: 42.2291491
    lon: -83.7388793
    how: "re-picked (refinement session): ground centroid of the legend. Basemap: pixels brighter than the window median by >40% of the window's peak contrast, window x 584-603, y 629-653 (whole word, lane line to the east excluded). Fisheye: the same window on the fisheye resampled onto the basemap grid (0.25 px steps, through a provisional fit), same threshold, and the resulting ground centroid projected back into the fisheye. Why: the old pixel [444.5, 316.5] was a centroid in fisheye pixels over a window that cut off part of the word, and a fisheye-pixel centroid of a 2.5 m legend 12 m away is itself ~1.5 px off the image of the ground centroid; old basemap_px [592.5, 640.7]. Checked in 6x-8x crops"
  - id: SE05
    kind: curb_corner
    description: "UNSURE (still ~1 m after re-pick). West-end, south-side corner of the red/pink surface of the east-leg (W Ellsworth) splitter island, at the corner of the pink inside the white curb. The fisheye (resampled onto the basemap) shows the island's south curb as three bands (curb top, shadowed face, gutter) and its pink edge parallel to the road, the basemap one blurred white band with the pink edge slanting ~8 deg; the island's west and north edges agree within ~1-2 basemap px, the south edge not"
    pixel: [983.5, 419.2]
    basemap_px: [669.1, 521.3]
    lat: 42.2293448
    lon: -83.7387075
    how: "re-picked (refinement session) in 10x nearest-neighbour crops with 1-px ticks plus grey/pinkness pixel dumps: fisheye = intersection of the straight inner (pink-side) boundaries of the curb's white band, south edge x=983.5 and west edge through the band's ridge +1.5 px (slope -0.55); basemap = intersection of the half-maximum pink edges (x 669.1 along the west curb, y 521.3 along the south curb). Old pixel [988.5, 417.5] sat ~6 px up the rounded west nose; old basemap_px [670.5, 520.0]"
  - id: SE06
    kind: other
    description: "UNSURE (colour edge, JPEG chroma blocks). South edge of the east-leg splitter where the red/pink surface ends and the grey concrete median begins"
    pixel: [999.5, 544.0]
    basemap_px: [709.5, 518.5]
    lat: 42.2293495
    lon: -83.7386181
    how: "8x-12x nearest-neighbour crops with 1-px ticks of both images, viewed side by side; fisheye from the pinkness (R-(G+B)/2) profile along the island, basemap from the half-drop of pinkness across the joint"
  - id: SE07
    kind: island_nose
    description: "UNSURE (washed-out nose). North-east corner (entry-lane side, nearest the circulatory roadway) of the pink surface of the south-leg (State St) splitter island"
    pixel: [475.5, 244.6]
    basemap_px: [577.0, 629.5]
    lat: 42.2291671
    lon: -83.7389112
    how: "re-picked pixel (refinement session): the fisheye is overexposed at this nose, so the corner was read where the straight north and east edges of the pink meet on the fisheye resampled onto the basemap grid (4 samples/px, provisional fit), one basemap px inside like the basemap pick, and that point was projected back into the fisheye; checked in a 10x crop of the fisheye (it lies on the pink/white boundary). Old pixel [473.5, 254.5] projected ~2.5 basemap px east of the corner, onto the curb. Basemap pick unchanged (inner corner of the pink surface inside the curb)"
  - id: SE08
    kind: curb_corner
    description: "North-west corner of the pink surface of the south-leg (State St) splitter island, inside the white curb"
    pixel: [453.0, 167.0]
    basemap_px: [517.0, 635.0]
    lat: 42.2291579
    lon: -83.7390440
    how: "re-picked (refinement session) in 8x-16x crops with 1-px ticks and a grey-value dump: fisheye = pink corner one pixel inside where the curb's white band turns (north edge band at x~455.2, west band at y~165.5); basemap = rounded inner corner of the pink. The north curb's outer edge lies at y 630.2 in the basemap and at 630.1 in the fisheye resampled onto it (profiles), so that edge agrees; the old pixel [456, 170] was ~7 px down that edge (about 1.5 m east of the corner) and the old basemap_px [519.5, 636.0] ~2 px inside the rounding"
  - id: SE09
    kind: other
    description: "Centroid of the red detectable-warning pad of the curb ramp at the west end of the east-west footpath that crosses the SE corner grass, where it meets the State St northbound curb"
    pixel: [333.1, 537.0]
    basemap_px: [630.7, 703.7]
    lat: 42.2290456
    lon: -83.7387923
    later_pixels:
      "2023-12": [333.2, 537.0]
    how: "pinkness (R-(G+B)/2) weighted centroid in a window enclosing the pad in both images, checked in 7x-8x crops"
  - id: SE10
    kind: other
    description: "Corner of the big grass island (the one the pole stands on) at the footpath north edge, right next to the curb-ramp pad"
    pixel: [344.0, 527.0]
    basemap_px: [632.5, 695.0]
    lat: 42.2290599
    lon: -83.7387883
    later_pixels:
      "2023-12": [344.6, 527.8]
    how: "8x-12x nearest-neighbour crops with 1-px ticks of both images, viewed side by side"
  - id: SE11
    kind: other
    description: "North-west tip of the grass strip just south of the footpath, next to the curb-ramp pad"
    pixel: [327.5, 557.0]
    basemap_px: [634.5, 713.0]
    lat: 42.2290304
    lon: -83.7387839
    how: "8x-12x nearest-neighbour crops with 1-px ticks of both images, viewed side by side"
  - id: SE12
    kind: other
    description: "Small dark spot (utility cover or drain) on the red truck apron of the central island, south-south-west side near the apron outer edge; same physical spot as SW11"
    pixel: [615.7, 91.9]
    basemap_px: [506.6, 567.1]
    lat: 42.2292692
    lon: -83.7390670
    how: "dark-weighted centroid (pixels darker than the local median by >10-20) in a small window in both images, checked in 10x crops"
  - id: SE13
    kind: other
    description: "East end of the grass strip between the eastbound W Ellsworth curb and the sidewalk, curb-side (north) corner, at the west side of the south curb ramp of the east crosswalk"
    pixel: [913.0, 797.5]
    basemap_px: [824.0, 555.0]
    lat: 42.2292900
    lon: -83.7383647
    later_pixels:
      "2023-12": [913.7, 797.7]
    how: "8x-12x nearest-neighbour crops with 1-px ticks of both images, viewed side by side; grass/concrete boundary corner"
  - id: SE14
    kind: other
    description: "East end of the same grass strip, sidewalk-side (south) corner, at the west side of the crosswalk south curb ramp"
    pixel: [898.0, 806.0]
    basemap_px: [824.0, 564.0]
    lat: 42.2292753
    lon: -83.7383647
    later_pixels:
      "2023-12": [898.2, 806.4]
    how: "8x-12x nearest-neighbour crops with 1-px ticks of both images, viewed side by side; grass/concrete boundary corner"
  - id: SE15
    kind: crosswalk_stripe_corner
    description: "East-leg crosswalk across the eastbound W Ellsworth lanes (~33 m east of the roundabout): stripe 1 (next to the median), west end (roundabout side)"
    pixel: [978.3, 742.7]
    basemap_px: [820.7, 511.0]
    lat: 42.2293621
    lon: -83.7383721
    later_pixels:
      "2023-12": [978.9, 742.6]
    how: "stripe end found as the half-maximum crossing of a 0.25-px intensity profile along the stripe axis (fisheye) and along the stripe row (basemap); stripes counted 1..8 from the median; checked by eye in 12x crops"
  - id: SE16
    kind: crosswalk_stripe_corner
    description: "East-leg crosswalk: stripe 2 (counted from the median), west end"
    pixel: [971.3, 748.2]
    basemap_px: [821.2, 516.0]
    lat: 42.2293539
    lon: -83.7383710
    later_pixels:
      "2023-12": [971.6, 748.6]
    how: "stripe end found as the half-maximum crossing of a 0.25-px intensity profile along the stripe axis (fisheye) and along the stripe row (basemap); stripes counted 1..8 from the median; checked by eye in 12x crops"
  - id: SE17
    kind: crosswalk_stripe_corner
    description: "East-leg crosswalk: stripe 3, west end"
    pixel: [964.3, 754.4]
    basemap_px: [821.6, 521.0]
    lat: 42.2293457
    lon: -83.7383701
    later_pixels:
      "2023-12": [964.6, 754.8]
    how: "stripe end found as the half-maximum crossing of a 0.25-px intensity profile along the stripe axis (fisheye) and along the stripe row (basemap); stripes counted 1..8 from the median; checked by eye in 12x crops"
  - id: SE18
    kind: crosswalk_stripe_corner
    description: "East-leg crosswalk: stripe 4, west end (basemap end interpolated between neighbours, its own row is noisy)"
    pixel: [957.6, 761.1]
    basemap_px: [823.0, 526.5]
    lat: 42.2293367
    lon: -83.7383670
    later_pixels:
      "2023-12": [957.9, 761.5]
    how: "stripe end found as the half-maximum crossing of a 0.25-px intensity profile along the stripe axis (fisheye) and along the stripe row (basemap); stripes counted 1..8 from the median; checked by eye in 12x crops"
  - id: SE19
    kind: crosswalk_stripe_corner
    description: "East-leg crosswalk: stripe 5, west end"
    pixel: [949.2, 767.7]
    basemap_px: [823.9, 531.5]
    lat: 42.2293285
    lon: -83.7383650
    later_pixels:
      "2023-12": [949.8, 767.6]
    how: "stripe end found as the half-maximum crossing of a 0.25-px intensity profile along the stripe axis (fisheye) and along the stripe row (basemap); stripes counted 1..8 from the median; checked by eye in 12x crops"
  - id: SE20
    kind: crosswalk_stripe_corner
    description: "East-leg crosswalk: stripe 6, west end"
    pixel: [941.4, 774.6]
    basemap_px: [824.2, 536.5]
    lat: 42.2293203
    lon: -83.7383643
    later_pixels:
      "2023-12": [942.0, 774.5]
    how: "stripe end found as the half-maximum crossing of a 0.25-px intensity profile along the stripe axis (fisheye) and along the stripe row (basemap); stripes counted 1..8 from the median; checked by eye in 12x crops"
  - id: SE21
    kind: crosswalk_stripe_corner
    description: "East-leg crosswalk: stripe 8 (last one, next to the south curb), west end"
    pixel: [925.0, 787.2]
    basemap_px: [824.8, 546.5]
    lat: 42.2293040
    lon: -83.7383630
    later_pixels:
      "2023-12": [925.4, 787.1]
    how: "stripe end found as the half-maximum crossing of a 0.25-px intensity profile along the stripe axis (fisheye) and along the stripe row (basemap); stripes counted 1..8 from the median; checked by eye in 12x crops"
  - id: SE22
    kind: crosswalk_stripe_corner
    description: "East-leg crosswalk: stripe 1 (next to the median), east end"
    pixel: [977.8, 752.3]
    basemap_px: [834.5, 511.0]
    lat: 42.2293622
    lon: -83.7383416
    later_pixels:
      "2023-12": [978.4, 752.2]
    how: "stripe end found as the half-maximum crossing of a 0.25-px intensity profile along the stripe axis (fisheye) and along the stripe row (basemap); stripes counted 1..8 from the median; checked by eye in 12x crops"
  - id: SE23
    kind: crosswalk_stripe_corner
    description: "East-leg crosswalk: stripe 5, east end"
    pixel: [948.7, 779.1]
    basemap_px: [838.6, 531.5]
    lat: 42.2293286
    lon: -83.7383325
    later_pixels:
      "2023-12": [949.3, 779.0]
    how: "stripe end found as the half-maximum crossing of a 0.25-px intensity profile along the stripe axis (fisheye) and along the stripe row (basemap); stripes counted 1..8 from the median; checked by eye in 12x crops"
  - id: SE24
    kind: crosswalk_stripe_corner
    description: "East-leg crosswalk: stripe 8 (next to the south curb), east end"
    pixel: [925.0, 797.2]
    basemap_px: [840.3, 546.5]
    lat: 42.2293040
    lon: -83.7383287
    later_pixels:
      "2023-12": [925.4, 797.4]
    how: "stripe end found as the half-maximum crossing of a 0.25-px intensity profile along the stripe axis (fisheye) and along the stripe row (basemap); stripes counted 1..8 from the median; checked by eye in 12x crops"
  - id: SE25
    kind: other
    description: "Centroid of a dash of the dashed lane line of the two-lane circulatory roadway, south-south-west of the central island, ~27 m west-north-west of the pole (the westernmost dash of that line seen before the basemap's 'State St' label)"
    pixel: [534.1, 115.2]
    basemap_px: [505.8, 600.0]
    lat: 42.2292153
    lon: -83.7390688
    how: "intensity-weighted centroid of the white dash (pixels brighter than the window median by >40% of the window's peak contrast) inside a window drawn around the whole dash, fisheye window x 525-540, y 108-122, basemap window x 497-514, y 596-605; checked by eye in 8x crops and on the fisheye resampled onto the basemap grid (the projected centroid lands within 1.4 basemap px of the basemap centroid); not relocated in 2023-12: the dash is worn and faint there"
  - id: SE26
    kind: other
    description: "Centroid of a dash of the same circulatory-roadway lane line, two dashes east of SE25, ~15 m west-north-west of the pole (the dash between SE25 and SE26 was not used: faint in the basemap, and its fisheye centroid lands 1.1 m from the basemap one)"
    pixel: [566.8, 180.1]
    basemap_px: [568.2, 599.4]
    lat: 42.2292164
    lon: -83.7389307
    how: "intensity-weighted centroid of the white dash (pixels brighter than the window median by >40% of the window's peak contrast) inside a window drawn around the whole dash, fisheye window x 556-576, y 171-188, basemap window x 558-578, y 595-605; checked by eye in 8x crops and on the fisheye resampled onto the basemap grid (the projected centroid lands within 1.9 basemap px of the basemap centroid); not relocated in 2023-12: the dash is worn and faint there"
  - id: SE27
    kind: other
    description: "Centroid of the 3rd dash (counted from the splitter nose) of the dashed yield line across the State St northbound entry (between SE03 and SE28)"
    pixel: [542.1, 300.6]
    basemap_px: [608.1, 614.9]
    lat: 42.2291912
    lon: -83.7388424
    later_pixels:
      "2023-12": [542.3, 301.2]
    how: "intensity-weighted centroid of the white dash (pixels brighter than the window median by >50% of the window's peak contrast) inside a window drawn around the whole dash, fisheye window x 527-553, y 289-313, basemap window x 601-612, y 611-619; checked by eye in 8x crops and on the fisheye resampled onto the basemap grid (the projected centroid lands within 1.7 basemap px of the basemap centroid); 2023-12: same centroid and window in frame 11-00-00-129365 (repainted dash, clearly visible; the shift agrees with a local phase correlation within 0.2 px)"
  - id: SE28
    kind: other
    description: "Centroid of the 4th dash (counted from the splitter nose) of the dashed yield line across the State St northbound entry (between SE27 and SE01)"
    pixel: [567.4, 328.0]
    basemap_px: [616.8, 611.3]
    lat: 42.2291971
    lon: -83.7388231
    later_pixels:
      "2023-12": [567.8, 329.0]
    how: "intensity-weighted centroid of the white dash (pixels brighter than the window median by >50% of the window's peak contrast) inside a window drawn around the whole dash, fisheye window x 555-582, y 317-342, basemap window x 611-622, y 607-615; checked by eye in 8x crops and on the fisheye resampled onto the basemap grid (the projected centroid lands within 1.4 basemap px of the basemap centroid); 2023-12: same centroid and window in frame 11-00-00-129365 (repainted dash, crisp; the 2022 dash is saturated with a bright halo, so its centroid shift (+0.45, +1.07) differs from the local view shift by phase correlation (-0.3, +0.5) by ~0.9 px)"
