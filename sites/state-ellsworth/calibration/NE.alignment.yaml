# ECC alignment settings for camera NE (standard image standard/ne_2022-06-23_10-00-25-310367.jpg).
# clutter_polygons_px: things fixed to the camera (pole, mast arm, signal head), picked by eye on a
# 50 px grid of the standard image; dilated by clutter_dilate_px before use.
clutter_polygons_px:
  - [[690, 395], [725, 380], [975, 85], [945, 65]]      # pole
  - [[700, 378], [718, 405], [405, 518], [392, 488]]    # mast arm
  - [[598, 442], [658, 442], [658, 502], [598, 502]]    # signal head
clutter_dilate_px: 25
