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
from sparedof.scenario import Param

__all__ = ["FAULT_PARAMETERS", "SENSOR_PARAMETERS", "make_sensor"]

SENSORS = ("sim", "image")
#: Declared scenario parameters of the sensor choice.
SENSOR_PARAMETERS: dict[str, Param] = {
    "sensor": Param("sim", "", "sim: features from the model; image: frames + blob tracker",
                    choices=SENSORS),
}  # fmt: skip
#: Declared scenario parameters of the fault injection.
FAULT_PARAMETERS: dict[str, Param] = {
    "outliers": Param(0.0, "", "fraction of points per frame made wrong", low=0.0, high=1.0),
    "outlier_px": Param(0.0, "px", "how far a wrong point lands (0: anywhere)", low=0.0),
    "missing": Param(0.0, "", "fraction of frames with a point missing", low=0.0, high=1.0),
    "occlude": Param("", "", "name@t0:t1 (s): a point hidden then; several: ';'"),
}  # fmt: skip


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
    faults = {k: params.get(k, v.default) for k, v in FAULT_PARAMETERS.items()}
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
