# Landmarks of the camera on the NE corner pole (standard image ne_2022-06-23..., Dec 2023 frames in frames/NW).
#
# Corner decision (by view, checked against basemap/roundabout_large.jpg, north up):
#  - the view is roughly north-up (about 5 deg rotation): the roundabout lies to the lower left (south-west of the
#    camera), the north leg with its two long red splitter islands runs up-left, the east leg (W Ellsworth Rd) with its
#    short red splitter island runs to the lower right;
#  - the ground right of / above the camera is the NE quadrant: the large grass area between the circulating-road curb
#    and the sidewalk, the narrow grass strip between the two sidewalk branches north of the east-leg crosswalk
#    (basemap ~(720-740, 405-440)), the big trees and the Choice Quick Lube parking lot (cars, flag) at the top right;
#  - a pose fit to these landmarks puts the camera at basemap px ~(642, 392), i.e. the NE corner of the roundabout,
#    about 1 m from the dotted lane line of the circulating roadway.
#  => camera NE.  README quirk confirmed: its December 2023 frames are in frames/NW (SIFT: Oct 2022 view -> frames/NW
#     frame 0 differ by < 1 px; June 2022 differs from both by a rotation, see below).
# Note: between June and October 2022 this camera was re-aimed: the landmarks moved 20-90 px (about 12-13 deg of
# rotation about the unchanged mount; the image-circle centre also moved ~15 px in x, so a principal-point change is
# likely too). October 2022 and December 2023 views agree within ~1 px.
# Pixel convention: OpenCV, pixel (col i, row j) centre = (i, j).  lat/lon = BasemapGeoref.pixel_to_wgs84(basemap_px).
# confidence (extra key, ignored by the loader): good ~<=1 px image / <=1 px basemap; fair ~2-3 px; poor: far (>30 m)
# or soft feature, may be off by >0.5 m on the ground.  pick_name: the picker's working name (also ignored).
# later_pixels: "2022-10" re-located by eye in 6-8x crops of the October image (dashes by blob centroid, order counted
#   from the splitter island), guided by a rotated-pose fit; "2023-12" = frames/NW frame 120 (no cars on these points),
#   each point found by normalised cross-correlation of a 25x25 patch of the October image, checked in 6x crops.
#   These points are in the centre/east of the view (dashed line, NE-corner grass strip, east splitter island), where
#   the paint is distinct in all three seasons; the far north-west points could not be re-located unambiguously.
schema_version: 1
camera: NE
standard_image: standard/ne_2022-06-23_10-00-25-310367.jpg
frames_folder: frames/NW
later_views:
  "2022-10": standard/ne_2022-10-20_11-00-22-315941.jpg
  "2023-12": frames/NW/2023-12-19_11-00-24-012896.jpg
basemap: basemap/roundabout_large.jpg
landmarks:
  - id: NE01
    kind: island_nose
    description: "east-leg splitter island (red stamped area just east of the circulating lane): north-west corner of the red paint, at the apex of its small rounding (the island's west curb faces the roundabout)"
    pixel: [749.5, 770.5]
    basemap_px: [670.5, 481.0]
    lat: 42.2294109
    lon: -83.7387045
    later_pixels:
      "2022-10": [678.5, 798.0]
      "2023-12": [678.5, 798.5]
    how: "10x crops of fisheye (raw + R-G enhanced) and 12x basemap; corner of the red fill just inside the white curb band / dark curb-shadow line"
    confidence: good
    pick_name: isl_NW
  - id: NE02
    kind: island_nose
    description: "east-leg splitter island: north-east corner of the red paint, where the red meets the plain-concrete refuge/median that continues east (north edge of island)"
    pixel: [846.5, 751.0]
    basemap_px: [708.5, 489.0]
    lat: 42.2293979
    lon: -83.7386204
    later_pixels:
      "2022-10": [791.0, 799.0]
    how: "12x crop of fisheye (CLAHE luminance, chroma is JPEG-block quantised there) and 12x basemap; red top edge meets the red/concrete boundary"
    confidence: fair
    pick_name: isl_NE
  - id: NE03
    kind: island_nose
    description: "east-leg splitter island: south-west corner of the red paint (island corner facing the roundabout exit lane)"
    pixel: [742.5, 823.5]
    basemap_px: [669.3, 519.8]
    lat: 42.2293473
    lon: -83.7387071
    later_pixels:
      "2022-10": [652.0, 848.5]
      "2023-12": [652.0, 848.5]
    how: "9x crops (raw, R-G enhanced, CLAHE) and 12x basemap; red fill corner inside the curb band"
    confidence: fair
    pick_name: isl_SW
  - id: NE04
    kind: curb_corner
    description: "narrow grass strip in the NE corner (between the two sidewalk branches north of the east-leg crosswalk): north-west corner of the grass"
    pixel: [912.0, 511.0]
    basemap_px: [723.5, 408.5]
    lat: 42.2295299
    lon: -83.7385873
    later_pixels:
      "2022-10": [898.0, 568.0]
      "2023-12": [896.5, 566.5]
    how: "4x and 8x crops of both images; corner of grass against concrete"
    confidence: good
    pick_name: strip_TL
  - id: NE05
    kind: curb_corner
    description: "same narrow grass strip: north-east corner of the grass (where its flat north edge meets the bulging east edge)"
    pixel: [925.0, 510.5]
    basemap_px: [731.0, 408.8]
    lat: 42.2295294
    lon: -83.7385707
    later_pixels:
      "2022-10": [913.0, 568.5]
      "2023-12": [912.5, 567.0]
    how: "4x and 8x crops of both images; corner of grass against concrete"
    confidence: good
    pick_name: strip_TR
  - id: NE06
    kind: curb_corner
    description: "same narrow grass strip: south-west corner (grass meets the curb of the east-leg north carriageway, east side of the curb ramp)"
    pixel: [912.5, 611.0]
    basemap_px: [725.0, 443.0]
    lat: 42.2294733
    lon: -83.7385840
    how: "6x and 10x crops, raw and enhanced; grass end is soft, +-2 px"
    confidence: fair
    pick_name: strip_BL
  - id: NE07
    kind: curb_corner
    description: "large grass area of the NE corner (between circulating-road curb and sidewalk): north-east corner, against the sidewalk"
    pixel: [877.0, 517.0]
    basemap_px: [708.0, 407.5]
    lat: 42.2295315
    lon: -83.7386216
    how: "4x and 8x crops of both images; grass/concrete corner"
    confidence: good
    pick_name: grass_TR
  - id: NE08
    kind: curb_corner
    description: "same large NE-corner grass area: south-east corner, where its east edge meets the road curb at the west side of the curb ramp (just west of the red warning pad)"
    pixel: [878.5, 620.5]
    basemap_px: [707.0, 436.5]
    lat: 42.2294839
    lon: -83.7386238
    how: "7x CLAHE crop of fisheye, 10x basemap; grass corner against curb, soft edge"
    confidence: fair
    pick_name: grass_BR
  - id: NE09
    kind: other
    description: "red detectable-warning pad of the curb ramp of the east-leg crosswalk (NE corner): north-west corner of the pad"
    pixel: [881.5, 606.5]
    basemap_px: [709.0, 435.0]
    lat: 42.2294864
    lon: -83.7386194
    how: "9x raw/enhanced crops; faded pink pad in 2022 image, +-2 px"
    confidence: fair
    pick_name: pad_NW
  - id: NE10
    kind: island_nose
    description: "north-leg splitter island (eastern red island, between the south-bound entry and north-bound exit lanes): south-west corner of the red paint at its roundabout end"
    pixel: [273.0, 403.0]
    basemap_px: [512.5, 352.0]
    lat: 42.2296220
    lon: -83.7390541
    how: "3x-4x CLAHE and R-G enhanced fisheye crops, 10x basemap; far and hazy, +-3 px"
    confidence: fair
    pick_name: B_SW
  - id: NE11
    kind: island_nose
    description: "north-leg eastern red splitter island: south-east corner of the red paint at its roundabout end"
    pixel: [338.0, 364.0]
    basemap_px: [552.5, 351.0]
    lat: 42.2296237
    lon: -83.7389656
    how: "3x-4x CLAHE and R-G enhanced fisheye crops, 10x basemap; +-3 px"
    confidence: fair
    pick_name: B_SE
  - id: NE12
    kind: lane_marking_end
    description: "dotted lane line across the circulating roadway at the NE corner (short white dashes running from below the pole to the east-leg splitter island): 1st dash from the north-west (almost under the camera); point = dash centre"
    pixel: [593.1, 507.4]
    basemap_px: [636.5, 396.0]
    lat: 42.2295501
    lon: -83.7387798
    later_pixels:
      "2022-10": [574.4, 499.6]
      "2023-12": [574.3, 499.4]
    how: "intensity-weighted centroid of the dash after local background subtraction, in both images; checked in 6x/12x crops; dash order checked against the whole row"
    confidence: good
    pick_name: dash0
  - id: NE13
    kind: lane_marking_end
    description: "same dotted line: 2nd dash from the north-west; dash centre"
    pixel: [619.1, 551.6]
    basemap_px: [639.3, 406.3]
    lat: 42.2295333
    lon: -83.7387736
    later_pixels:
      "2022-10": [592.9, 548.6]
      "2023-12": [592.6, 548.8]
    how: "intensity-weighted centroid of the dash after local background subtraction, computed in both the fisheye image and the basemap; dash identity fixed by counting along the whole dash row, checked in 6x-12x crops"
    confidence: good
    pick_name: dash1
  - id: NE14
    kind: lane_marking_end
    description: "same dotted line: 3rd dash; dash centre"
    pixel: [646.8, 593.7]
    basemap_px: [643.7, 414.4]
    lat: 42.2295200
    lon: -83.7387638
    later_pixels:
      "2022-10": [610.3, 595.0]
      "2023-12": [610.3, 595.0]
    how: "intensity-weighted centroid of the dash after local background subtraction, computed in both the fisheye image and the basemap; dash identity fixed by counting along the whole dash row, checked in 6x-12x crops"
    confidence: good
    pick_name: dash2
  - id: NE15
    kind: lane_marking_end
    description: "same dotted line: 6th dash (4th and 5th are under a truck in the 2022 image); dash centre"
    pixel: [703.3, 686.1]
    basemap_px: [655.6, 442.7]
    lat: 42.2294736
    lon: -83.7387375
    later_pixels:
      "2022-10": [649.0, 706.4]
      "2023-12": [648.7, 706.5]
    how: "intensity-weighted centroid of the dash after local background subtraction, computed in both the fisheye image and the basemap; dash identity fixed by counting along the whole dash row, checked in 6x-12x crops"
    confidence: good
    pick_name: dash5
  - id: NE16
    kind: lane_marking_end
    description: "same dotted line: 7th dash; dash centre"
    pixel: [716.9, 714.9]
    basemap_px: [659.7, 452.7]
    lat: 42.2294573
    lon: -83.7387284
    later_pixels:
      "2022-10": [656.7, 734.4]
      "2023-12": [655.3, 734.3]
    how: "intensity-weighted centroid of the dash after local background subtraction, computed in both the fisheye image and the basemap; dash identity fixed by counting along the whole dash row, checked in 6x-12x crops"
    confidence: good
    pick_name: dash6
  - id: NE17
    kind: lane_marking_end
    description: "same dotted line: 8th dash; dash centre"
    pixel: [729.8, 738.0]
    basemap_px: [662.9, 461.8]
    lat: 42.2294423
    lon: -83.7387213
    later_pixels:
      "2022-10": [663.0, 757.9]
      "2023-12": [662.7, 757.9]
    how: "intensity-weighted centroid of the dash after local background subtraction, computed in both the fisheye image and the basemap; dash identity fixed by counting along the whole dash row, checked in 6x-12x crops"
    confidence: good
    pick_name: dash7
  - id: NE18
    kind: lane_marking_end
    description: "same dotted line: 9th (last) dash, just north-west of the east-leg splitter island; dash centre"
    pixel: [738.3, 753.3]
    basemap_px: [665.9, 472.0]
    lat: 42.2294256
    lon: -83.7387147
    later_pixels:
      "2022-10": [668.7, 778.8]
      "2023-12": [668.5, 778.2]
    how: "intensity-weighted centroid of the dash after local background subtraction, computed in both the fisheye image and the basemap; dash identity fixed by counting along the whole dash row, checked in 6x-12x crops"
    confidence: fair
    pick_name: dash8
  - id: NE19
    kind: lane_marking_end
    description: "north end of the solid white lane line that separates the two east-leg entry lanes at the roundabout (curved line between the two lane-use arrows)"
    pixel: [632.0, 770.5]
    basemap_px: [636.5, 471.8]
    lat: 42.2294259
    lon: -83.7387797
    later_pixels:
      "2022-10": [558.5, 771.0]
      "2023-12": [558.8, 773.0]
    how: "7x/10x crops; first bright pixel of the line in the basemap"
    confidence: fair
    pick_name: lane_top
  - id: NE20
    kind: island_nose
    description: "north-leg western red splitter island: its south tip (pointed nose at the circulating roadway, a small sign stands on it)"
    pixel: [209.5, 499.0]
    basemap_px: [432.5, 390.0]
    lat: 42.2295594
    lon: -83.7392310
    how: "7x CLAHE and R-G enhanced fisheye crops, 10x basemap; far (38 m), +-3 px radially"
    confidence: poor
    pick_name: A_tip
  - id: NE21
    kind: stop_bar_end
    description: "yield line (row of 4 wide dashes) across the north-leg south-bound entry: 1st (eastmost) dash, centre"
    pixel: [233.2, 454.8]
    basemap_px: [471.6, 371.3]
    lat: 42.2295902
    lon: -83.7391445
    how: "centroid of the dash in both images; order of the 4 dashes checked also in the NW camera view; far (31 m)"
    confidence: fair
    pick_name: yield1
  - id: NE22
    kind: stop_bar_end
    description: "same north-leg yield line: 2nd dash from the east, centre"
    pixel: [229.4, 468.7]
    basemap_px: [461.4, 376.2]
    lat: 42.2295821
    lon: -83.7391671
    how: "intensity-weighted centroid of the dash after local background subtraction, computed in both the fisheye image and the basemap; dash identity fixed by counting along the whole dash row, checked in 6x-12x crops; far, radial error larger"
    confidence: poor
    pick_name: yield2
  - id: NE23
    kind: stop_bar_end
    description: "same north-leg yield line: 3rd dash from the east, centre"
    pixel: [223.9, 479.7]
    basemap_px: [452.6, 380.0]
    lat: 42.2295759
    lon: -83.7391866
    how: "intensity-weighted centroid of the dash after local background subtraction, computed in both the fisheye image and the basemap; dash identity fixed by counting along the whole dash row, checked in 6x-12x crops; far, radial error larger"
    confidence: poor
    pick_name: yield3
  - id: NE24
    kind: stop_bar_end
    description: "same north-leg yield line: 4th (westmost) dash, next to the western island tip, centre"
    pixel: [215.7, 492.3]
    basemap_px: [441.9, 384.7]
    lat: 42.2295682
    lon: -83.7392102
    how: "intensity-weighted centroid of the dash after local background subtraction, computed in both the fisheye image and the basemap; dash identity fixed by counting along the whole dash row, checked in 6x-12x crops; far, radial error larger"
    confidence: poor
    pick_name: yield4
