"""Camera geometry on a real site: landmark calibration, overlay, ECC alignment, localization, fusion.

Pure geometry lives in ``msight_shared.camera``; this package holds what needs OpenCV, scipy or files:
fitting calibrations from landmark files, checking them by picture, aligning live frames to the
standard image, turning detection pixels into site ENU with covariances, and fusing cameras.
"""
