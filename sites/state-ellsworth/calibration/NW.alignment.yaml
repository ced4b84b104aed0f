# ECC alignment settings for camera NW (standard image standard/nw_2022-06-23_10-00-25-172987.jpg).
# clutter_polygons_px: things fixed to the camera (lamp head, pole, sensor box), picked by eye on a
# 50 px grid of the standard image; dilated by clutter_dilate_px before use.
clutter_polygons_px:
  - [[508, 138], [605, 132], [625, 212], [545, 240], [512, 200]]   # lamp head
  - [[562, 228], [602, 222], [800, 960], [752, 960]]               # pole
  - [[642, 498], [692, 498], [692, 592], [648, 592]]               # sensor box
clutter_dilate_px: 25
