# ECC alignment settings for camera SE (standard image standard/se_2022-06-23_10-00-20-291065.jpg).
# clutter_polygons_px: things fixed to the camera (lamp head, pole, sensor box), picked by eye on a
# 50 px grid of the standard image; dilated by clutter_dilate_px before use.
clutter_polygons_px:
  - [[678, 132], [795, 138], [795, 238], [760, 245], [678, 218]]   # lamp head
  - [[702, 222], [745, 234], [540, 960], [492, 960]]               # pole
  - [[612, 518], [678, 518], [672, 602], [612, 602]]               # sensor box
clutter_dilate_px: 25
