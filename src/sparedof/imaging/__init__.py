"""The camera-image path: rendered frames of the scene and a blob tracker (OpenCV).

- :class:`ImageSensor`: a feature sensor that renders each camera's frame (markers,
  the robot's links as occluders, blur, noise) and tracks the markers in it;
- :class:`BlobTracker`: the tracker alone, on any grey frame (a real camera's);
- :class:`FrameRenderer`, :class:`RobotOccluders`: the rendering parts.

Needs ``opencv-python-headless`` (the ``image`` extra); imported on use.
"""

from sparedof.imaging.blobs import BlobTracker, detect_blobs
from sparedof.imaging.occluders import Outline, RobotOccluders
from sparedof.imaging.render import FrameRenderer
from sparedof.imaging.sensor import ImageSensor

__all__ = [
    "BlobTracker",
    "FrameRenderer",
    "ImageSensor",
    "Outline",
    "RobotOccluders",
    "detect_blobs",
]
