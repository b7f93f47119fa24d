"""The sensor a scenario asks for: simulated features or rendered frames, with faults.

Scenario files share these parameters (``tasks/paper_4dof.py``, ``tasks/urdf_swap.py``):

- ``sensor``: ``"sim"`` (``sparedof.sim.FeatureSensor``: the features from Pinocchio,
  fast) or ``"image"`` (``sparedof.imaging.ImageSensor``: rendered frames and a blob
  tracker, needs OpenCV);
- ``outliers``, ``outlier_px``, ``missing``, ``occlude``: the faults of
  :class:`sparedof.faults.FaultySensor` (none by default).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from sparedof.errors import ConfigurationError

__all__ = ["FAULT_PARAMETERS", "SENSOR_PARAMETERS", "make_sensor"]

#: Declared scenario parameters (defaults) of the sensor choice.
SENSOR_PARAMETERS: dict[str, Any] = {
    "sensor": "sim",  # "sim" (features from the model) or "image" (rendered frames + blob tracker)
}
#: Declared scenario parameters (defaults) of the fault injection.
FAULT_PARAMETERS: dict[str, Any] = {
    "outliers": 0.0,  # fraction of feature points per frame replaced by a wrong position
    "outlier_px": 0.0,  # px, how far a wrong position is (0: anywhere in the image)
    "missing": 0.0,  # fraction of frames in which one random point is missing
    "occlude": "",  # "name@t0:t1" (s): a point hidden in that window; several: ";"
}
SENSORS = ("sim", "image")


def make_sensor(features: Any, params: Mapping[str, Any], seed: int = 0) -> Any:
    """The sensor of ``features`` the parameters ask for.

    Args:
        features: the ``ImageFeatures`` to measure.
        params: the scenario's parameters: ``sensor``, the fault parameters, and
            ``noise_px`` / ``quantize_px`` (px) for the simulated sensor.
        seed: seed of the noise and of the faults (the faults use seed + 1000).

    Raises:
        ConfigurationError: an unknown sensor, or bad fault parameters.
    """
    kind = str(params.get("sensor", "sim"))
    if kind not in SENSORS:
        raise ConfigurationError(f"sensor must be one of {list(SENSORS)}, got {kind!r}")
    if kind == "image":
        from sparedof.imaging import ImageSensor

        sensor: Any = ImageSensor(features, seed=seed)
    else:
        from sparedof.sim import FeatureSensor

        sensor = FeatureSensor(
            features,
            noise_px=float(params.get("noise_px", 0.0)),
            quantize_px=float(params.get("quantize_px", 0.0)) or None,
            seed=seed,
        )
    faults = {k: params.get(k, v) for k, v in FAULT_PARAMETERS.items()}
    if not any(faults.values()):
        return sensor
    from sparedof.faults import FaultySensor

    return FaultySensor(
        sensor,
        outliers=float(faults["outliers"]),
        outlier_px=float(faults["outlier_px"]),
        missing=float(faults["missing"]),
        occlude=str(faults["occlude"]),
        seed=seed + 1000,
    )
