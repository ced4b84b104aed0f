# State St / Ellsworth Rd roundabout, Ann Arbor (the paper's deployment).
# Paths are relative to this file; ../../../shared/real-site is the real footage beside the repo.
schema_version: 1
id: state-ellsworth
name: State St / Ellsworth Rd roundabout, Ann Arbor, MI
origin: {lat_deg: 42.2294100, lon_deg: -83.7389700, h_m: 0.0}  # centre of the central island (README of real-site)
evaluation_radius_m: 50.0
# Cameras are named by the corner of the pole they hang from, decided by their view (landmarks/):
# the December 2023 frames of NE are in frames/NW and those of NW in frames/NE (README quirk, confirmed
# by the landmark pickers with SIFT). Geometry (docs/geometry.md): calibration = the fitted camera
# (msight calibrate), landmarks = the hand-picked landmarks, standard_image = the alignment reference.
# ROI: the paper's split of the roundabout into quarters, one per camera, out to ~90 m, split at the
# centre of the central island (basemap px (531, 494) -> ENU (-3.6, -2.3) m; the site origin is ~4 m off it).
cameras:
  - id: NE
    source: {kind: folder, uri: ../../../shared/real-site/frames/NW, fps: 5.0}
    calibration: calibration/NE.json
    landmarks: landmarks/NE.yaml
    standard_image: ../../../shared/real-site/standard/ne_2022-06-23_10-00-25-310367.jpg
    roi_enu_m: [[-3.6, -2.3], [90, -2.3], [90, 90], [-3.6, 90]]
  - id: NW
    source: {kind: folder, uri: ../../../shared/real-site/frames/NE, fps: 5.0}
    calibration: calibration/NW.json
    landmarks: landmarks/NW.yaml
    standard_image: ../../../shared/real-site/standard/nw_2022-06-23_10-00-25-172987.jpg
    roi_enu_m: [[-3.6, -2.3], [-3.6, 90], [-90, 90], [-90, -2.3]]
  - id: SE
    source: {kind: folder, uri: ../../../shared/real-site/frames/SE, fps: 5.0}
    calibration: calibration/SE.json
    landmarks: landmarks/SE.yaml
    standard_image: ../../../shared/real-site/standard/se_2022-06-23_10-00-20-291065.jpg
    roi_enu_m: [[-3.6, -2.3], [-3.6, -90], [90, -90], [90, -2.3]]
  - id: SW
    source: {kind: folder, uri: ../../../shared/real-site/frames/SW, fps: 5.0}
    calibration: calibration/SW.json
    landmarks: landmarks/SW.yaml
    standard_image: ../../../shared/real-site/standard/sw_2022-06-23_10-00-17-910483.jpg
    roi_enu_m: [[-3.6, -2.3], [-90, -2.3], [-90, -90], [-3.6, -90]]
# Exclusion zones: ground no road user can be on, where a detection is a false alarm (the real footage
# has weak boxes on the central island's lawn, about 7 m from its centre). The central island of the
# lane map (map.geojson: radius 10.8 m around ENU (-3.56, -2.41) m) less 0.8 m, so a truck whose rear
# wheels use the truck apron (10.8-15.3 m) is never inside: a 24-gon of radius 10 m.
exclusion_zones:
  - name: central-island
    polygon_enu_m: [[-3.56, 7.59], [-0.97, 7.25], [1.44, 6.25], [3.51, 4.66], [5.1, 2.59], [6.1, 0.18], [6.44, -2.41], [6.1, -5.0], [5.1, -7.41], [3.51, -9.48], [1.44, -11.07], [-0.97, -12.07], [-3.56, -12.41], [-6.15, -12.07], [-8.56, -11.07], [-10.63, -9.48], [-12.22, -7.41], [-13.22, -5.0], [-13.56, -2.41], [-13.22, 0.18], [-12.22, 2.59], [-10.63, 4.66], [-8.56, 6.25], [-6.15, 7.25]]
rsus:
  - {name: rsu-1, host: 127.0.0.1, port: 1516}
