"""MSight edge perception: camera sources -> (alignment, detection, localization, fusion, tracking,
prediction) -> vehicle lists on the roadside zenoh, camera status and presence."""

__version__ = "0.1.0"
