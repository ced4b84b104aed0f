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
    pixel: [444.5, 316.5]
    basemap_px: [592.5, 640.7]
    lat: 42.2291488
    lon: -83.7388769
    how: "weighted centroid of the bright legend pixels in a window enclosing the whole word in both images (fisheye >20-35 above local background, basemap >6-15, window chosen to exclude the adjacent lane line), checked in 10x crops"
  - id: SE05
    kind: curb_corner
    description: "UNSURE (fit residual ~1 m). West-end, south-side corner of the red/pink surface of the east-leg (W Ellsworth) splitter island, taken at the inside of the white curb"
    pixel: [988.5, 417.5]
    basemap_px: [670.5, 520.0]
    lat: 42.2293469
    lon: -83.7387044
    how: "8x-12x nearest-neighbour crops with 1-px ticks of both images, viewed side by side; fisheye corner checked with a pixel dump (pink starts where R>G inside the white curb); basemap corner = inner corner of the pink area"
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
    pixel: [473.5, 254.5]
    basemap_px: [577.0, 629.5]
    lat: 42.2291671
    lon: -83.7389112
    how: "8x-12x nearest-neighbour crops with 1-px ticks of both images, viewed side by side; inner corner of the pink surface inside the curb in both images"
  - id: SE08
    kind: curb_corner
    description: "UNSURE (fit residual ~1 m). North-west corner of the pink surface of the south-leg (State St) splitter island, inside the white curb"
    pixel: [456.0, 170.0]
    basemap_px: [519.5, 636.0]
    lat: 42.2291563
    lon: -83.7390385
    how: "8x-12x nearest-neighbour crops with 1-px ticks of both images, viewed side by side; inner corner of the pink surface inside the curb L in both images"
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
