# ECC alignment settings for camera SW (standard image standard/sw_2022-06-23_10-00-17-910483.jpg).
# clutter_polygons_px: things fixed to the camera (lamp head, pole, sensor box), picked by eye on a
# 50 px grid of the standard image; dilated by clutter_dilate_px before use.
clutter_polygons_px:
  - [[518, 98], [632, 92], [638, 205], [612, 232], [555, 228], [518, 150]]   # lamp head
  - [[572, 212], [618, 212], [760, 960], [698, 960]]                         # pole
  - [[638, 498], [698, 498], [698, 588], [638, 588]]                         # sensor box
clutter_dilate_px: 25
