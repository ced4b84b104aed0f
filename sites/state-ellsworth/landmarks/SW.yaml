# Landmarks of the camera on the SOUTH-WEST corner pole (standard image sw_..., Dec-2023 frames in frames/SW).
# Corner decision: the view shows the central island to the top (north-east), the W Ellsworth eastbound
# entry with its pink splitter and YIELD legend on the left, the State St southbound exit with the long pink
# south-leg splitter on the right, and below the pole the wide east-west sidewalk, the blue "Pittsfield
# Charter Township" sign in the lawn and the brown-roof (red-brick) building; on the basemap that sign and
# the brown-roof building (px ~(275-365, 660-760)) are in the south-west quadrant. A pose fit to these
# landmarks puts the camera at basemap px ~(411, 573), south-west of the roundabout centre (531, 494).
# frames/SW shows the same view as the June standard image, but rotated: SIFT similarity June-2022 ->
# 2023-12-19 frame 0 is rotation -5.0 deg (scale 0.987), June -> Oct-2022 (sw_2022-10-22) is +6.3 deg,
# i.e. up to ~40 px displacement near the rim; later pixels were re-found, not copied.
# ONLY 16 LANDMARKS: the ground near this pole is mostly smooth curbs/sidewalk curves, the basemap is
# blurred, the west-entry paint is under the basemap street label, the south-leg splitter nose was hidden
# by a car and the far legs are at the blurry rim. Arrows were not used (they moved since the basemap).
# Picked by hand (helper session); scratch crops in /tmp only.
schema_version: 1
camera: SW
standard_image: standard/sw_2022-06-23_10-00-17-910483.jpg
frames_folder: frames/SW
later_views:
  "2022-10": standard/sw_2022-10-22_10-00-13-681633.jpg
  "2023-12": frames/SW/2023-12-19_11-00-00-080428.jpg
basemap: basemap/roundabout_large.jpg
landmarks:
  - id: SW01
    kind: other
    description: "Centroid of the 7th dash (counted from the splitter nose) of the dashed yield line across the W Ellsworth eastbound (west-leg) entry, the dash nearest the SW curb, ~4 m from the pole"
    pixel: [568.2, 364.2]
    basemap_px: [414.0, 553.3]
    lat: 42.2292916
    lon: -83.7392719
    later_pixels:
      "2022-10": [580.7, 356.6]
      "2023-12": [559.6, 369.3]
    how: "intensity-weighted centroid of the white dash (pixels brighter than the local median background by >40 grey levels in the fisheye image, >8 in the basemap) in a window around the whole dash, checked by eye in 8x-9x crops"
  - id: SW02
    kind: other
    description: "UNSURE (basemap legend partly under the \"W Ellsworth Rd\" map label). Centroid of the whole YIELD legend in the outer (curb-side) lane of the west-leg entry"
    pixel: [459.0, 425.0]
    basemap_px: [388.0, 546.5]
    lat: 42.2293026
    lon: -83.7393295
    later_pixels:
      "2022-10": [465.0, 405.1]
      "2023-12": [460.7, 438.7]
    how: "weighted centroid of the bright legend pixels in a window enclosing the whole word (fisheye >25-40 above local background, basemap >8-14, basemap window kept below the map label), checked in 4x-6x crops"
  - id: SW03
    kind: other
    description: "Centroid of the 2nd dash (counted from the splitter nose) of the dashed yield line across the west-leg entry"
    pixel: [394.4, 314.1]
    basemap_px: [394.8, 507.0]
    lat: 42.2293674
    lon: -83.7393144
    later_pixels:
      "2022-10": [412.4, 287.1]
      "2023-12": [389.3, 336.0]
    how: "intensity-weighted centroid of the white dash (pixels brighter than the local median background by >40 grey levels in the fisheye image, >8 in the basemap) in a window around the whole dash, checked by eye in 8x-9x crops"
  - id: SW04
    kind: other
    description: "North-west corner of the grass plot east of the short north-south footpath that runs from the W Ellsworth curb ramp to the east-west sidewalk (SW corner), next to the ramp pad"
    pixel: [349.0, 563.0]
    basemap_px: [337.0, 537.5]
    lat: 42.2293172
    lon: -83.7394423
    later_pixels:
      "2022-10": [339.4, 530.7]
    how: "8x-10x nearest-neighbour crops with 1-px ticks of both images, viewed side by side; grass/concrete corner"
  - id: SW05
    kind: other
    description: "South-west corner (wedge tip) of the same grass plot, where the footpath meets the east-west sidewalk"
    pixel: [395.5, 629.5]
    basemap_px: [336.5, 559.5]
    lat: 42.2292812
    lon: -83.7394434
    later_pixels:
      "2022-10": [380.1, 601.1]
      "2023-12": [419.4, 639.6]
    how: "8x-10x nearest-neighbour crops with 1-px ticks of both images, viewed side by side; grass/concrete corner, checked against a local bird's-eye-vs-basemap NCC match"
  - id: SW06
    kind: other
    description: "South-east corner of the grass plot west of the footpath, where the footpath meets the east-west sidewalk"
    pixel: [381.5, 663.5]
    basemap_px: [320.5, 560.5]
    lat: 42.2292795
    lon: -83.7394788
    later_pixels:
      "2022-10": [363.0, 632.4]
      "2023-12": [408.5, 672.0]
    how: "8x-10x nearest-neighbour crops with 1-px ticks of both images, viewed side by side; grass/concrete corner"
  - id: SW07
    kind: other
    description: "North-east corner of the grass plot west of the footpath, at the W Ellsworth curb next to the ramp pad (a small dark post stands just north of it; the corner, not the post, was taken)"
    pixel: [318.5, 586.0]
    basemap_px: [319.5, 530.5]
    lat: 42.2293287
    lon: -83.7394810
    later_pixels:
      "2022-10": [308.1, 549.5]
    how: "8x-10x nearest-neighbour crops with 1-px ticks of both images, viewed side by side; grass/concrete corner at ground level"
  - id: SW08
    kind: other
    description: "Centroid of the red detectable-warning pad at the north end of the footpath, on the W Ellsworth curb"
    pixel: [337.2, 570.1]
    basemap_px: [327.7, 534.2]
    lat: 42.2293226
    lon: -83.7394629
    later_pixels:
      "2022-10": [328.1, 536.7]
    how: "pinkness (R-(G+B)/2) weighted centroid in a window enclosing the pad in both images, checked in 6x-8x crops"
  - id: SW09
    kind: other
    description: "Dark utility cover / valve box on the sidewalk along State St (west side, southbound exit), ~16 m south-east of the pole"
    pixel: [940.3, 570.8]
    basemap_px: [445.6, 655.9]
    lat: 42.2291234
    lon: -83.7392020
    later_pixels:
      "2022-10": [927.1, 601.0]
    how: "dark-weighted centroid (pixels darker than the local median by >10-25) in a window around the spot in both images, checked in 9x crops"
  - id: SW10
    kind: other
    description: "UNSURE (circulatory lane-line dashes partly repainted). Centroid of a lane-line dash on the circulatory roadway south of the central island, ~18 m east-north-east of the pole"
    pixel: [928.1, 290.2]
    basemap_px: [505.3, 599.9]
    lat: 42.2292154
    lon: -83.7390699
    later_pixels:
      "2022-10": [947.1, 322.1]
      "2023-12": [926.0, 257.9]
    how: "intensity-weighted centroid of the white dash (pixels brighter than the local median background by >40 grey levels in the fisheye image, >8 in the basemap) in a window around the whole dash, checked by eye in 8x-9x crops"
  - id: SW11
    kind: other
    description: "Small spot on the red truck apron of the central island, south-south-west side near the apron outer edge (dark in the basemap, Oct 2022 and Dec 2023, bright/specular in June 2022); same physical spot as SE12"
    pixel: [856.4, 202.3]
    basemap_px: [506.6, 567.1]
    lat: 42.2292692
    lon: -83.7390670
    later_pixels:
      "2022-10": [886.6, 226.5]
      "2023-12": [844.7, 173.6]
    how: "weighted centroid of the blob (bright in June: >40 above local background; dark in the basemap: >10-20 below) in small windows, checked in 9x crops"
  - id: SW12
    kind: curb_corner
    description: "UNSURE (fit residual ~0.9 m). North-west corner of the pink surface of the west-leg (W Ellsworth) splitter island, where the north curb meets the concrete median joint"
    pixel: [271.0, 386.0]
    basemap_px: [343.5, 460.5]
    lat: 42.2294436
    lon: -83.7394279
    later_pixels:
      "2023-12": [279.9, 417.6]
    how: "8x-10x nearest-neighbour crops with 1-px ticks of both images, viewed side by side; fisheye checked on a 6x crop of the pink/curb/concrete junction"
  - id: SW13
    kind: island_nose
    description: "UNSURE (fit residual ~1.5 m). North-east corner (roundabout end, north side) of the pink surface of the west-leg splitter island, inside the curb"
    pixel: [347.0, 254.0]
    basemap_px: [389.5, 457.0]
    lat: 42.2294494
    lon: -83.7393261
    later_pixels:
      "2022-10": [371.1, 221.4]
      "2023-12": [337.5, 282.3]
    how: "8x-10x nearest-neighbour crops with 1-px ticks of both images, viewed side by side"
  - id: SW14
    kind: other
    description: "Tip of the grass wedge north-east of the diagonal footpath, where the footpath joins the east-west sidewalk along W Ellsworth, ~30 m west of the pole"
    pixel: [356.0, 732.5]
    basemap_px: [246.0, 569.5]
    lat: 42.2292645
    lon: -83.7396437
    later_pixels:
      "2023-12": [390.1, 739.7]
    how: "8x-10x nearest-neighbour crops with 1-px ticks of both images, viewed side by side; far point, 10x crop"
  - id: SW15
    kind: other
    description: "Tip of the grass wedge south-west of the same diagonal footpath at the same junction (1.4 m from SW14), ~31 m west of the pole"
    pixel: [357.0, 740.5]
    basemap_px: [238.5, 571.0]
    lat: 42.2292620
    lon: -83.7396603
    later_pixels:
      "2023-12": [391.3, 746.9]
    how: "8x-10x nearest-neighbour crops with 1-px ticks of both images, viewed side by side; far point, 10x crop"
  - id: SW16
    kind: other
    description: "UNSURE (far, ~34 m). Corner of the grass plot beside the State St west sidewalk south-east of the brown-roof building, where the grass meets the sidewalk and the driveway apron"
    pixel: [1022.5, 603.5]
    basemap_px: [486.0, 748.0]
    lat: 42.2289725
    lon: -83.7391125
    later_pixels:
      "2022-10": [1004.8, 643.7]
      "2023-12": [1044.4, 575.8]
    how: "8x-10x nearest-neighbour crops with 1-px ticks of both images, viewed side by side; proposed by a local bird's-eye-vs-basemap NCC match (0.97) and checked by eye"
