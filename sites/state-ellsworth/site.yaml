# State St / Ellsworth Rd roundabout, Ann Arbor (the paper's deployment).
# Paths are relative to this file; ../../../shared/real-site is the real footage beside the repo.
schema_version: 1
id: state-ellsworth
name: State St / Ellsworth Rd roundabout, Ann Arbor, MI
origin: {lat_deg: 42.2294100, lon_deg: -83.7389700, h_m: 0.0}  # centre of the central island (README of real-site)
evaluation_radius_m: 50.0
# Cameras are named by the corner of the pole they hang from (decided by their view; see landmarks/).
# ROI: the paper's split of the roundabout into quarters, one per camera, out to 90 m.
cameras:
  - id: NE
    source: {kind: folder, uri: ../../../shared/real-site/frames/NW, fps: 5.0}
    roi_enu_m: [[0, 0], [90, 0], [90, 90], [0, 90]]
  - id: NW
    source: {kind: folder, uri: ../../../shared/real-site/frames/NE, fps: 5.0}
    roi_enu_m: [[0, 0], [0, 90], [-90, 90], [-90, 0]]
  - id: SE
    source: {kind: folder, uri: ../../../shared/real-site/frames/SE, fps: 5.0}
    roi_enu_m: [[0, 0], [0, -90], [90, -90], [90, 0]]
  - id: SW
    source: {kind: folder, uri: ../../../shared/real-site/frames/SW, fps: 5.0}
    roi_enu_m: [[0, 0], [-90, 0], [-90, -90], [0, -90]]
rsus:
  - {name: rsu-1, host: 127.0.0.1, port: 1516}
