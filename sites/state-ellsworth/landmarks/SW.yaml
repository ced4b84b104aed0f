# Landmarks of the camera on the SOUTH-WEST corner pole (standard image sw_..., Dec-2023 frames in frames/SW).
# Corner decision: the view shows the central island to the top (north-east), the W Ellsworth eastbound
# entry with its pink splitter and YIELD legend on the left, the State St southbound exit with the long pink
# south-leg splitter on the right, and below the pole the wide east-west sidewalk, the blue "Pittsfield
# Charter Township" sign in the lawn and the brown-roof (red-brick) building; on the basemap that sign and
# the brown-roof building (px ~(275-365, 660-760)) are in the south-west quadrant. A pose fit to these
# landmarks puts the camera at basemap px ~(410, 573), south-west of the roundabout centre (531, 494).
# frames/SW shows the same view as the June standard image, but rotated: SIFT similarity June-2022 ->
# 2023-12-19 frame 0 is rotation -5.0 deg (scale 0.987), June -> Oct-2022 (sw_2022-10-22) is +6.3 deg,
# i.e. up to ~40 px displacement near the rim; later pixels were re-found, not copied.
# Picked by hand (helper sessions); scratch crops in /tmp only.
# Second pass (SW17-SW29 added; SW02, SW06, SW12, SW13, SW14 re-picked; SW07 removed, reason at its place):
# - Small basemap: basemap/roundabout.jpg is the same imagery as roundabout_large.jpg (SIFT affine: pure
#   scale 1.357, rotation 0.0 deg, 0.5 px rms) but WITHOUT the street-name labels, so paint under the
#   labels of the large one (yield-line dashes, YIELD legend) was located there. Its corner file disagrees
#   with the large one's (it implies 0.244 x 0.237 m/px, anisotropic, and 0.7 deg rotation, i.e. 1-2.5 m
#   off around this camera), so small-basemap pixels were converted to large-basemap pixels through the
#   image registration, NOT through roundabout.json; all basemap_px / lat / lon are in the large basemap.
# - Ground-space picking: for paint blobs/dashes/pads the centroid was computed on the same ground box in
#   the basemap and in a bird's-eye view (the fisheye resampled 4x onto the basemap grid through a
#   preliminary fit) and mapped back to the fisheye pixel; the preliminary fit only sets the local
#   fisheye <-> ground Jacobian, its error is what the basemap-vs-bird's-eye offset measures.
# - Not used: circulatory lane-line dashes east of the pole (repainted: a June-2022 dash at basemap
#   ~(478, 585) is absent in the basemap, and the dash spacing differs near (540-570, 600)); the marks at
#   basemap (545-565, 583-618) (shapes/places differ from June); the inner-lane YIELD and the south-west
#   corner of the west splitter (hidden by a car in June); the ladder-crosswalk bars across the west-leg
#   entry (alternately bright/faint in June, one-to-one match of the ~1 m spaced bars not certain); the end
#   of the solid exit lane line at basemap (360, 431) (too faint in June); dark spots on the south-leg
#   splitter and on the State St sidewalk at basemap (474, 709) (1.1-2.5 m from the nearest fisheye spot).
# - Coverage: the lawn/building quadrant south-west of the pole has no flat paint or hard corner besides
#   the manhole SW21 (the sign and the building are raised); the north-east (circulatory roadway, apron)
#   has only SW11 and SW20; the far south-east only SW16 and SW27.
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
    description: "Centroid of the 7th dash (counted from the splitter nose) of the dashed yield line across the W Ellsworth eastbound (west-leg) entry, ~4 m from the pole (the 4th dash from the south-west curb; SW19 is the 2nd from the curb)"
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
    description: "Centroid of the whole YIELD legend in the outer (curb-side) lane of the west-leg entry"
    pixel: [459.0, 422.7]
    basemap_px: [391.2, 544.5]
    lat: 42.2293059
    lon: -83.7393224
    later_pixels:
      "2022-10": [465.1, 402.8]
      "2023-12": [460.2, 436.7]
    how: "RE-PICKED (was 0.7 m off in the basemap: the large basemap has the 'W Ellsworth Rd' label over the legend): bright-pixel weighted centroid of the whole word on the same ground box, with the curb masked, in the label-free small basemap registered to the large one and in the bird's-eye view (fisheye 4x through a preliminary fit, mapped back to the fisheye pixel); stable within 0.3 px over box sizes and thresholds; later views: predicted with a SIFT+MAGSAC homography standard -> later view (ground only, pole masked; it reproduces the earlier helper's later pixels within 1-2 px), refined by NCC of the standard-image patch (and for paint by the same centroid in the later image), checked in 6x crops"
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
    pixel: [383.2, 658.1]
    basemap_px: [319.6, 560.2]
    lat: 42.2292800
    lon: -83.7394808
    later_pixels:
      "2022-10": [365.0, 627.7]
      "2023-12": [409.6, 666.7]
    how: "RE-PICKED (fisheye pick was ~0.55 m inside the grass): virtual corner = intersection of the plot's east edge and south edge, each a line fitted to sub-pixel grass/concrete edge points (rms 0.1-0.2 px) on the same ground boxes in the large and small basemap and in the bird's-eye view, mapped back to the fisheye pixel; the same footpath edges agree between basemap and bird's-eye within 0.5 px; later views: predicted with a SIFT+MAGSAC homography standard -> later view (ground only, pole masked; it reproduces the earlier helper's later pixels within 1-2 px), refined by NCC of the standard-image patch (and for paint by the same centroid in the later image), checked in 6x crops"
  # removed SW07 (north-east corner of the grass plot west of the footpath, at the curb): in the fisheye the small dark
  # post stands on the corner and the grass tip, the pink pad edge and the curb blur together; two careful picks 5 px
  # (~0.6 m) apart both looked plausible, and the bird's-eye view of the fit puts the plot's east edge 0.55 m east of
  # the old pick. The spot stays covered by SW08 (pad, 1.5 m away) and SW04.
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
    description: "UNSURE (raised splitter; residual ~0.6 m). North-west corner of the pink surface of the west-leg (W Ellsworth) splitter island, where the north curb meets the concrete median joint"
    pixel: [273.0, 385.5]
    basemap_px: [342.5, 459.5]
    lat: 42.2294452
    lon: -83.7394301
    later_pixels:
      "2022-10": [284.1, 346.7]
      "2023-12": [281.7, 416.8]
    how: "RE-PICKED by 2 px (fisheye) / 1.4 px (basemap) onto the corner of the 50 % pinkness contour in 9x-12x crops of both images (the old picks were just outside the pink in the fisheye and inside it in the basemap); later views: predicted with a SIFT+MAGSAC homography standard -> later view (ground only, pole masked; it reproduces the earlier helper's later pixels within 1-2 px), refined by NCC of the standard-image patch (and for paint by the same centroid in the later image), checked in 6x crops"
  - id: SW13
    kind: island_nose
    description: "UNSURE (raised splitter, rounded nose; residual ~0.7 m). North-east corner (roundabout end, north side) of the pink surface of the west-leg splitter island, inside the curb"
    pixel: [351.0, 250.5]
    basemap_px: [392.5, 456.5]
    lat: 42.2294503
    lon: -83.7393195
    later_pixels:
      "2022-10": [375.6, 218.8]
      "2023-12": [340.9, 278.2]
    how: "RE-PICKED (fisheye 5 px, basemap 3 px) onto the apex of the rounded pink corner on the 50 % pinkness contour in 9x-12x crops of both images (the old basemap pick was 3 px inside the pink); later views: predicted with a SIFT+MAGSAC homography standard -> later view (ground only, pole masked; it reproduces the earlier helper's later pixels within 1-2 px), refined by NCC of the standard-image patch (and for paint by the same centroid in the later image), checked in 6x crops"
  - id: SW14
    kind: other
    description: "Corner of the grass north-east of the diagonal footpath, where the footpath's north-east edge meets the north edge of the east-west sidewalk along W Ellsworth, ~30 m west of the pole"
    pixel: [356.5, 732.0]
    basemap_px: [249.0, 565.6]
    lat: 42.2292709
    lon: -83.7396370
    later_pixels:
      "2023-12": [390.4, 739.3]
    how: "RE-PICKED in the basemap (the old basemap pick was 0.9 m away, inside the concrete of the junction): intersection of the two grass/concrete edge lines fitted in the large and small basemap (rms 0.02-0.12 px); fisheye: the same obtuse grass corner in a 7x crop (moved 0.7 px); far point, ~0.3 m per fisheye pixel radially; 2023-12 re-located by NCC of the standard-image patch, checked in a 6x crop"
  - id: SW15
    kind: other
    description: "Tip of the grass wedge south-west of the same diagonal footpath at the same junction, ~31 m west of the pole (acute, blurred tip: its position is uncertain by ~0.5-1 m in both images)"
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
  - id: SW17
    kind: other
    description: "Centroid of the 4th dash (counted from the splitter nose, SW03 = 2nd) of the dashed yield line across the west-leg entry (under the 'Rd' of the basemap label; located in the label-free small basemap)"
    pixel: [446.6, 328.5]
    basemap_px: [400.4, 525.5]
    lat: 42.2293371
    lon: -83.7393020
    later_pixels:
      "2022-10": [463.9, 307.8]
      "2023-12": [440.2, 345.4]
    how: "dash centroid in ground space: bright-pixel weighted centroid of the bird's-eye view (fisheye resampled 4x through a preliminary fit) mapped back to the fisheye pixel; basemap centroid on the same ground box in the label-free small basemap registered to the large one (and in the large where the label leaves it free); checked in 6x-9x crops; later views: predicted with a SIFT+MAGSAC homography standard -> later view (ground only, pole masked; it reproduces the earlier helper's later pixels within 1-2 px), refined by NCC of the standard-image patch (and for paint by the same centroid in the later image), checked in 6x crops"
  - id: SW18
    kind: other
    description: "Centroid of the 6th dash of the dashed yield line across the west-leg entry"
    pixel: [522.6, 351.4]
    basemap_px: [408.6, 543.9]
    lat: 42.2293070
    lon: -83.7392839
    later_pixels:
      "2022-10": [536.2, 337.9]
      "2023-12": [515.0, 360.3]
    how: "dash centroid in ground space: bright-pixel weighted centroid of the bird's-eye view (fisheye resampled 4x through a preliminary fit) mapped back to the fisheye pixel; basemap centroid on the same ground box in the label-free small basemap registered to the large one (and in the large where the label leaves it free); checked in 6x-9x crops; later views: predicted with a SIFT+MAGSAC homography standard -> later view (ground only, pole masked; it reproduces the earlier helper's later pixels within 1-2 px), refined by NCC of the standard-image patch (and for paint by the same centroid in the later image), checked in 6x crops"
  - id: SW19
    kind: other
    description: "Centroid of the 9th dash of the dashed yield line across the west-leg entry (the 2nd dash from the south-west curb)"
    pixel: [671.4, 396.1]
    basemap_px: [421.8, 571.5]
    lat: 42.2292617
    lon: -83.7392547
    later_pixels:
      "2022-10": [679.9, 399.2]
      "2023-12": [663.8, 391.0]
    how: "dash centroid in ground space: bright-pixel weighted centroid of the bird's-eye view (fisheye resampled 4x through a preliminary fit) mapped back to the fisheye pixel; basemap centroid on the same ground box in the label-free small basemap registered to the large one (and in the large where the label leaves it free); checked in 6x-9x crops; later views: predicted with a SIFT+MAGSAC homography standard -> later view (ground only, pole masked; it reproduces the earlier helper's later pixels within 1-2 px), refined by NCC of the standard-image patch (and for paint by the same centroid in the later image), checked in 6x crops"
  - id: SW20
    kind: arrow_tip
    description: "Centroid of the straight-ahead arrow in the outer circulatory lane just north-east of the west-leg splitter nose (pointing south)"
    pixel: [408.3, 245.1]
    basemap_px: [408.6, 491.6]
    lat: 42.2293927
    lon: -83.7392839
    later_pixels:
      "2022-10": [433.5, 219.4]
      "2023-12": [394.9, 266.1]
    how: "whole-arrow centroid in ground space (bird's-eye 4x through a preliminary fit, mapped back to the fisheye pixel) and in the large basemap; same arrow shape and place in both, checked in 6x-8x crops; later views: predicted with a SIFT+MAGSAC homography standard -> later view (ground only, pole masked; it reproduces the earlier helper's later pixels within 1-2 px), refined by NCC of the standard-image patch (and for paint by the same centroid in the later image), checked in 6x crops"
  - id: SW21
    kind: other
    description: "Centre of the round manhole cover (concrete collar ring) in the lawn south of the east-west sidewalk, ~10 m south-south-west of the pole"
    pixel: [756.3, 684.0]
    basemap_px: [392.4, 629.0]
    lat: 42.2291673
    lon: -83.7393197
    later_pixels:
      "2022-10": [731.7, 693.8]
      "2023-12": [772.3, 672.7]
    how: "fisheye: geometric centre of the dark cover and of its light collar ring (ellipses) in a 9x crop; basemap: the cover is faint, located by a ring-template search (bright annulus 1.8-3.2 px around a darker centre) that peaks at the same place in the large and the small (registered) basemap, within 0.5 px of where the bird's-eye view puts the fisheye's ring; later views: predicted with a SIFT+MAGSAC homography standard -> later view (ground only, pole masked; it reproduces the earlier helper's later pixels within 1-2 px), refined by NCC of the standard-image patch (and for paint by the same centroid in the later image), checked in 6x crops"
  - id: SW22
    kind: other
    description: "Pinkness-weighted centroid of the red detectable-warning pad at the north end of the crosswalk across the west-leg entry, on the concrete west end of the W Ellsworth splitter island (the north counterpart of SW08)"
    pixel: [278.0, 431.5]
    basemap_px: [333.5, 479.8]
    lat: 42.2294119
    lon: -83.7394500
    later_pixels:
      "2022-10": [283.9, 391.6]
    how: "pinkness (R-(G+B)/2) weighted centroid on the same ground box (around the whole pad, which is separated from the splitter's pink by a light gap) in the large and small basemap and in the bird's-eye view (fisheye 4x through a preliminary fit, mapped back to the fisheye pixel); faint pink in June 2022, checked in 8x-12x crops; later views: predicted with a SIFT+MAGSAC homography standard -> later view (ground only, pole masked; it reproduces the earlier helper's later pixels within 1-2 px), refined by NCC of the standard-image patch (and for paint by the same centroid in the later image), checked in 6x crops"
  - id: SW23
    kind: other
    description: "Centroid of the 3rd dash (counted from the splitter nose, SW03 = 2nd) of the dashed yield line across the west-leg entry"
    pixel: [417.3, 319.5]
    basemap_px: [397.0, 515.7]
    lat: 42.2293532
    lon: -83.7393095
    later_pixels:
      "2022-10": [436.7, 297.4]
      "2023-12": [413.3, 340.7]
    how: "fisheye: bright-pixel weighted centroid of the whole dash (background = median of a ring around the box) in the image, checked in a 6x crop (the dash is faint in June 2022); basemap: centroid of the same dash in the label-free small basemap registered to the large one (the large one has the 'Rd' label over it); later views: predicted with a SIFT+MAGSAC homography standard -> later view (ground only, pole masked; it reproduces the earlier helper's later pixels within 1-2 px), refined by NCC of the standard-image patch (and for paint by the same centroid in the later image), checked in 6x crops"
  - id: SW24
    kind: other
    description: "Centroid of the 5th dash of the dashed yield line across the west-leg entry"
    pixel: [482.7, 339.1]
    basemap_px: [404.3, 535.0]
    lat: 42.2293216
    lon: -83.7392934
    later_pixels:
      "2022-10": [497.7, 321.5]
      "2023-12": [475.5, 352.2]
    how: "fisheye: bright-pixel weighted centroid of the whole dash (background = median of a ring around the box) in the image, checked in a 6x crop (the dash is faint in June 2022); basemap: centroid of the same dash in the label-free small basemap registered to the large one (the large one has the 'Rd' label over it); later views: predicted with a SIFT+MAGSAC homography standard -> later view (ground only, pole masked; it reproduces the earlier helper's later pixels within 1-2 px), refined by NCC of the standard-image patch (and for paint by the same centroid in the later image), checked in 6x crops"
  - id: SW25
    kind: other
    description: "Centroid of the 3rd dash (counted from its west end) of the dashed line along the north curb of the W Ellsworth westbound exit lane, ~32 m north-north-west of the pole"
    pixel: [279.8, 279.6]
    basemap_px: [359.1, 403.7]
    lat: 42.2295368
    lon: -83.7393934
    later_pixels:
      "2022-10": [301.6, 240.0]
    how: "the dashes of this line were matched by a brightness profile sampled along the line in the basemap and in the bird's-eye view (fisheye resampled through a preliminary fit): same dash pattern and line start, best shift 1 px; then the dash centroid (bright-pixel weighted, ground box 8 x 5 basemap px) in the large and small basemap (agree within 0.2 px) and in the bird's-eye view, mapped back to the fisheye pixel; checked in 6x crops; later views: predicted with a SIFT+MAGSAC homography standard -> later view (ground only, pole masked; it reproduces the earlier helper's later pixels within 1-2 px), refined by NCC of the standard-image patch (and for paint by the same centroid in the later image), checked in 6x crops"
  - id: SW26
    kind: other
    description: "Centroid of the 5th dash (counted from its west end) of the same dashed line along the north curb of the westbound exit, ~32 m north-north-west of the pole"
    pixel: [302.4, 240.4]
    basemap_px: [378.8, 399.5]
    lat: 42.2295437
    lon: -83.7393498
    later_pixels:
      "2022-10": [327.1, 203.1]
      "2023-12": [293.7, 271.9]
    how: "the dashes of this line were matched by a brightness profile sampled along the line in the basemap and in the bird's-eye view (fisheye resampled through a preliminary fit): same dash pattern and line start, best shift 1 px; then the dash centroid (bright-pixel weighted, ground box 8 x 5 basemap px) in the large and small basemap (agree within 0.2 px) and in the bird's-eye view, mapped back to the fisheye pixel; checked in 6x crops; later views: predicted with a SIFT+MAGSAC homography standard -> later view (ground only, pole masked; it reproduces the earlier helper's later pixels within 1-2 px), refined by NCC of the standard-image patch (and for paint by the same centroid in the later image), checked in 6x crops"
  - id: SW27
    kind: curb_corner
    description: "UNSURE (raised splitter, rounded corner). North-west corner (apex of the rounded corner) of the pink surface of the long south-leg (State St) splitter island, at the circulatory roadway, ~24 m south-east of the pole"
    pixel: [994.9, 365.0]
    basemap_px: [516.4, 636.4]
    lat: 42.2291556
    lon: -83.7390453
    later_pixels:
      "2022-10": [1004.4, 405.9]
    how: "apex of the rounded pink corner: point of the largest pink region (50 % pinkness level) farthest along the corner's outward bisector, on the same ground box in the large and small basemap and in the bird's-eye view (fisheye 4x through a preliminary fit, mapped back to the fisheye pixel); the splitter top is ~0.15 m above the road, which moves it ~0.3 m outward in the ground-plane model; later views: predicted with a SIFT+MAGSAC homography standard -> later view (ground only, pole masked; it reproduces the earlier helper's later pixels within 1-2 px), refined by NCC of the standard-image patch (and for paint by the same centroid in the later image), checked in 6x crops"
  - id: SW28
    kind: other
    description: "Centroid of the 2nd dash (counted from its west end; the 1st is faint) of the dashed line along the north curb of the W Ellsworth westbound exit lane (see SW25), ~32 m north-north-west of the pole"
    pixel: [268.6, 301.0]
    basemap_px: [348.9, 405.1]
    lat: 42.2295344
    lon: -83.7394159
    later_pixels:
      "2023-12": [267.9, 333.0]
    how: "the dashes of this line were matched by a brightness profile sampled along the line in the basemap and in the bird's-eye view (fisheye resampled through a preliminary fit): same dash pattern and line start, best shift 1 px; then the dash centroid (bright-pixel weighted, ground box 8 x 5 basemap px) in the large and small basemap (agree within 0.2 px) and in the bird's-eye view, mapped back to the fisheye pixel; checked in 6x crops; later views: predicted with a SIFT+MAGSAC homography standard -> later view (ground only, pole masked; it reproduces the earlier helper's later pixels within 1-2 px), refined by NCC of the standard-image patch (and for paint by the same centroid in the later image), checked in 6x crops"
  - id: SW29
    kind: other
    description: "Centroid of the 4th dash (counted from its west end) of the dashed line along the north curb of the W Ellsworth westbound exit lane (between SW25 and SW26)"
    pixel: [290.3, 259.9]
    basemap_px: [369.1, 401.5]
    lat: 42.2295404
    lon: -83.7393713
    later_pixels:
      "2022-10": [314.1, 221.6]
      "2023-12": [284.5, 289.8]
    how: "the dashes of this line were matched by a brightness profile sampled along the line in the basemap and in the bird's-eye view (fisheye resampled through a preliminary fit): same dash pattern and line start, best shift 1 px; then the dash centroid (bright-pixel weighted, ground box 8 x 5 basemap px) in the large and small basemap (agree within 0.2 px) and in the bird's-eye view, mapped back to the fisheye pixel; checked in 6x crops; later views: predicted with a SIFT+MAGSAC homography standard -> later view (ground only, pole masked; it reproduces the earlier helper's later pixels within 1-2 px), refined by NCC of the standard-image patch (and for paint by the same centroid in the later image), checked in 6x crops"
