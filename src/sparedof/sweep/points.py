"""The points of a sweep: a grid of parameter values times a list of seeds.

A point is one ``sparedof run`` of the scenario: the fixed ``--param`` values, one
value of every ``--grid`` parameter and one seed, resolved against the scenario's
declared ``PARAMETERS`` (so ``0.10`` and ``0.1`` are the same point). Its id is a
hash of the scenario's name and the resolved parameters (and of the name of the
sweep's ``measure``, when it has one), so a re-run of the same sweep finds the
points it already has, whatever order the grid was given in.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from sparedof.errors import ScenarioError

__all__ = ["Point", "expand", "parse_grid", "parse_seeds"]


@dataclass(frozen=True)
class Point:
    """One run of a sweep.

    Attributes:
        id: stable name of the point (``r-<16 hex>``), the stem of its record file.
        index: position in the sweep (grid order, then seed), for the table's order.
        grid: the grid parameters' values of this point (typed, as resolved).
        seed: the seed, or None when the sweep has no ``--seeds``.
        parameters: every parameter of the scenario, resolved (typed).
    """

    id: str
    index: int
    grid: dict[str, Any]
    seed: int | None
    parameters: dict[str, Any]


def parse_grid(items: Sequence[str]) -> dict[str, list[str]]:
    """``["noise_px=0,0.1", "gap=0.1"]`` -> ``{"noise_px": ["0", "0.1"], "gap": ["0.1"]}``.

    Values are split at commas; a value that is itself a list (a JSON array such as
    ``q0=[0,1],[1,0]``) is not supported on the grid: give such a parameter with
    ``--param``.

    Raises:
        ScenarioError: an item is not ``name=v1,v2,...``, has no value, or a name
            is given twice.
    """
    grid: dict[str, list[str]] = {}
    for item in items:
        name, sep, values = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ScenarioError(f"--grid expects name=v1,v2,..., got {item!r}")
        if name in grid:
            raise ScenarioError(f"--grid {name!r} is given twice; give all its values at once")
        split = [v.strip() for v in values.split(",")]
        if not any(split):
            raise ScenarioError(f"--grid {name!r} has no values, got {item!r}")
        grid[name] = [v for v in split if v]
    return grid


def parse_seeds(text: str | None) -> list[int] | None:
    """``"0:20"`` -> 0..19, ``"3"`` -> [3], ``"1,5,9"`` -> [1, 5, 9]; None -> None.

    Raises:
        ScenarioError: not of these forms, negative, or an empty range.
    """
    if text is None or not str(text).strip():
        return None
    text = str(text).strip()
    try:
        if ":" in text:
            lo, hi = (int(p) for p in text.split(":", 1))
            seeds = list(range(lo, hi))
        else:
            seeds = [int(p) for p in text.split(",") if p.strip()]
    except ValueError:
        raise ScenarioError(
            f"--seeds expects START:STOP (STOP excluded), N or N,M,..., got {text!r}"
        ) from None
    if not seeds or min(seeds) < 0:
        raise ScenarioError(f"--seeds {text!r} gives no seeds >= 0")
    return list(dict.fromkeys(seeds))


def point_id(scenario: str, parameters: Mapping[str, Any], measure: str | None = None) -> str:
    """``r-`` and 16 hex digits of a SHA-256 of the scenario name and its parameters
    (and ``measure``, the name of what the runs measure beyond the summary, if any)."""
    key: dict[str, Any] = {"scenario": scenario, "parameters": dict(parameters)}
    if measure is not None:
        key["measure"] = measure
    blob = json.dumps(
        key,
        sort_keys=True,
        default=str,
        separators=(",", ":"),
    )
    return "r-" + hashlib.sha256(blob.encode()).hexdigest()[:16]


def expand(
    scenario_file: Any,
    grid: Mapping[str, Sequence[Any]],
    fixed: Mapping[str, Any] | None = None,
    seeds: Sequence[int] | None = None,
    measure: str | None = None,
) -> list[Point]:
    """Every point of the sweep, in grid order (first parameter slowest), seeds last.

    Args:
        scenario_file: a loaded ``sparedof.scenario.ScenarioFile``.
        grid: ``{name: values}`` (strings are parsed like ``--param``).
        fixed: ``{name: value}`` applied to every point.
        seeds: the ``seed`` parameter's values; None: the scenario's own.
        measure: the name of the sweep's measure (part of the ids), or None.

    Raises:
        ParameterNotFound: a name (or ``seed``, when seeds are given) is not declared.
        ScenarioError: a value does not parse, or a name is both fixed and on the grid.
    """
    fixed = dict(fixed or {})
    both = sorted(set(fixed) & set(grid))
    if both:
        raise ScenarioError(f"{both} given both with --param and --grid")
    if seeds is not None and ("seed" in grid or "seed" in fixed):
        raise ScenarioError("'seed' given both with --seeds and --param/--grid; use --seeds")
    names = list(grid)
    points: list[Point] = []
    seen: set[str] = set()
    seed_list: list[int | None] = list(seeds) if seeds is not None else [None]
    for values in itertools.product(*(grid[n] for n in names)):
        for seed in seed_list:
            overrides = {**fixed, **dict(zip(names, values, strict=True))}
            if seed is not None:
                overrides["seed"] = seed
            params = scenario_file.resolve(overrides)
            pid = point_id(scenario_file.name, params, measure)
            if pid in seen:  # e.g. --grid x=0.1,0.10
                continue
            seen.add(pid)
            point_grid = {n: params[n] for n in names}
            points.append(Point(pid, len(points), point_grid, seed, params))
    return points
