"""MSight digital twin of the State St / Ellsworth Rd roundabout.

Map (GeoJSON in the site config) -> SUMO traffic recorded at 10 Hz (shipped compact recording) ->
probe trips with 50 Hz truth -> fisheye rendering of the four cameras with exact per-frame ground
truth (COCO + JSON lines). Everything is seeded and byte-for-byte repeatable.
"""

__all__ = ["__version__"]
__version__ = "0.1.0"
