"""Scenario files: ready experiments in ``tasks/*.py``, run with ``sparedof run FILE``.

A scenario file is a plain Python module that defines

- ``DESCRIPTION``: one paragraph saying what the experiment shows (str);
- ``PARAMETERS``: ``{name: Param(default, unit, help, choices=, low=, high=), ...}``
  (a plain ``name: default`` works too: no unit, meaning or bounds). ``sparedof run
  FILE --help`` lists them; ``--param`` values are checked against them (type,
  ``choices``, ``low`` ≤ value ≤ ``high``). Each default also fixes the type that
  ``--param name=value`` is parsed to: ``bool`` (true/false, yes/no, on/off, 1/0),
  ``int``, ``float``, ``str``, a ``list``/``tuple`` (comma-separated or a JSON
  array; elements typed like the default's first element, float if it is empty)
  or ``None`` (any: null/none, a number, else the text);
- optionally ``CHOICES``: ``{name: (allowed values, ...)}`` for a closed set (the
  older spelling of ``Param(..., choices=...)``);
- ``build(params: dict) -> Scenario``: the simulations to run, built from the
  resolved parameters (every declared name present, typed);
- optionally ``figures(logs: dict[str, Log], out: Path) -> list[Path]``: extra
  figures, written when the runner is given an output folder (with a ``formats``
  keyword, it is given ``--format``'s list);
- optionally ``report(log: Log) -> dict``: scenario-specific summary fields of one run
  (JSON-serialisable), stored as ``summary[run]["report"]``, and
  ``format_report(run_name, report) -> str``, printed after the table.

A :class:`Scenario` is a list of :class:`Run`: a named ``Simulation``, how long to
run it, and what its report should look at (the primary task, joint goals). The
paper's file builds two runs, ``case1`` and ``case2``::

    sparedof run tasks/paper_4dof.py --param dt=0.01 --param detector=pivot --param case=2

From Python::

    sf = load_scenario("tasks/paper_4dof.py")
    params = sf.resolve({"dt": "0.01"})          # strings are parsed, values type-checked
    for run in sf.build(params).runs:
        log = run.execute()

Unknown names raise ``ParameterNotFound`` (listing the declared ones); values that do
not parse, or fall outside their choices or bounds, raise ``ScenarioError`` with a
one-line message naming the parameter, the value and what is allowed.
"""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import ModuleType
from typing import Any

from sparedof.errors import ParameterNotFound, ScenarioError, SparedofError

__all__ = [
    "JointGoal",
    "Param",
    "Run",
    "Scenario",
    "ScenarioFile",
    "coerce",
    "find_task_file",
    "load_scenario",
    "parse_assignments",
]


@dataclass(frozen=True)
class Param:
    """A declared scenario parameter: its default, unit, meaning and allowed values.

    Attributes:
        default: the value used when none is given; also fixes the type ``--param``
            parses to (see the module docstring).
        unit: the unit of the value (``"s"``, ``"px"``, ``"rad"``, ``"1/s"``; ``""``: none).
        help: one line saying what it does.
        choices: the allowed values (None: any value of the type).
        low, high: inclusive bounds of a number (each element of a list), in ``unit``.
    """

    default: Any
    unit: str = ""
    help: str = ""
    choices: tuple[Any, ...] | None = None
    low: float | None = None
    high: float | None = None

    def check(self, name: str, value: Any) -> None:
        """Raise ``ScenarioError`` (one line) if ``value`` is outside the choices or bounds."""
        if self.choices is not None and value not in self.choices:
            raise ScenarioError(
                f"parameter {name!r}: {value!r} is not one of {list(self.choices)}{self._meaning()}"
            )
        items = value if isinstance(value, (list, tuple)) else [value]
        unit = f" {self.unit}" if self.unit else ""
        for v in items:
            if not isinstance(v, (int, float)) or isinstance(v, bool):
                continue
            if self.low is not None and v < self.low:
                raise ScenarioError(
                    f"parameter {name!r}: {v!r} is below {self.low:g}{unit}{self._meaning()}"
                )
            if self.high is not None and v > self.high:
                raise ScenarioError(
                    f"parameter {name!r}: {v!r} is above {self.high:g}{unit}{self._meaning()}"
                )

    def _meaning(self) -> str:
        return f" ({self.help})" if self.help else ""

    def allowed(self) -> str:
        """The allowed values in words: ``one of [...]``, ``>= 0``, ``0 to 1`` or ``""``."""
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.low is not None and self.high is not None:
            return f"{self.low:g} to {self.high:g}"
        if self.low is not None:
            return f">= {self.low:g}"
        if self.high is not None:
            return f"<= {self.high:g}"
        return ""


@dataclass(frozen=True)
class JointGoal:
    """A joint the report follows: its final value and when it settles near a target.

    Attributes:
        joint: joint name or index into q.
        target: the value it should reach, rad | m.
        tol: settled means within ``tol`` of ``target`` from then to the end, rad | m.
        key: prefix of the summary fields (``<key>_final``, ``<key>_settle_time_s``).
    """

    joint: str | int
    target: float
    tol: float = 0.01
    key: str = ""


@dataclass
class Run:
    """One simulation of a scenario and how to report it.

    Attributes:
        name: the run's name (``case1``); also the stem of its saved log.
        simulation: the ``sparedof.sim.Simulation`` to run.
        duration: simulated time, s.
        description: one line for the table's header.
        primary: the task whose error and redundancy are hoisted to the top of the
            run's summary (``rms_image_error_px``, ``redundancy``); None: the first.
        joint_goals: joints the report follows.
        after_s: the RMS errors are taken over t >= after_s (the transient excluded), s.
        label: short label of the run for tables (default: ``name``).
    """

    name: str
    simulation: Any
    duration: float
    description: str = ""
    primary: str | None = None
    joint_goals: Sequence[JointGoal] = ()
    after_s: float = 1.0
    label: str = ""

    def report_spec(self) -> dict[str, Any]:
        """What the report needs to know, stored in the log's meta."""
        return {
            "primary": self.primary,
            "after_s": self.after_s,
            "description": self.description,
            "label": self.label or self.name,
            "joint_goals": [
                {"joint": g.joint, "target": g.target, "tol": g.tol, "key": g.key}
                for g in self.joint_goals
            ],
        }

    def execute(self, progress: bool | None = None) -> Any:
        """Run the simulation for ``duration`` and return its ``Log``."""
        self.simulation.meta.setdefault("name", self.name)
        self.simulation.meta["report"] = self.report_spec()
        return self.simulation.run(self.duration, progress=progress)


@dataclass
class Scenario:
    """What a scenario file's ``build(params)`` returns.

    Attributes:
        runs: the simulations, in order.
        name: the scenario's name (default: the file's stem).
        parameters: the resolved parameters (filled in by the loader).
    """

    runs: list[Run]
    name: str = ""
    parameters: dict[str, Any] = field(default_factory=dict)


# --------------------------------------------------------------------------- parsing
_TRUE = {"true", "yes", "on", "1"}
_FALSE = {"false", "no", "off", "0"}


def parse_assignments(items: Sequence[str]) -> dict[str, str]:
    """Split ``["key=value", ...]`` into a dict. Raises ``ScenarioError`` on a bad item."""
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ScenarioError(f"--param expects key=value, got {item!r}")
        out[key] = value.strip()
    return out


def _scalar(name: str, text: str, kind: type) -> Any:
    low = text.strip().lower()
    if kind is bool:
        if low in _TRUE:
            return True
        if low in _FALSE:
            return False
        raise ScenarioError(
            f"parameter {name!r}: expected a bool (true/false, yes/no, on/off, 1/0), got {text!r}"
        )
    if kind is int:
        try:
            return int(text)
        except ValueError:
            raise ScenarioError(f"parameter {name!r}: expected an int, got {text!r}") from None
    if kind is float:
        try:
            value = float(text)
        except ValueError:
            raise ScenarioError(f"parameter {name!r}: expected a float, got {text!r}") from None
        if math.isnan(value):
            raise ScenarioError(f"parameter {name!r}: expected a number, got {text!r}")
        return value
    return text


def coerce(name: str, value: Any, default: Any) -> Any:
    """Parse or check ``value`` against the type of ``default``.

    Strings are parsed (see the module docstring); other values are type-checked
    (an int is accepted for a float).

    Raises:
        ScenarioError: the value does not parse or has the wrong type.
    """
    if default is None:
        if not isinstance(value, str):
            return value
        low = value.strip().lower()
        if low in ("none", "null", ""):
            return None
        for kind in (int, float):
            try:
                return kind(value)
            except ValueError:
                pass
        return value
    if isinstance(default, (list, tuple)):
        elem = type(default[0]) if default else float
        if isinstance(value, str):
            text = value.strip()
            if text.startswith("["):
                try:
                    items = json.loads(text)
                except json.JSONDecodeError as exc:
                    raise ScenarioError(
                        f"parameter {name!r}: expected a list, got {value!r} ({exc})"
                    ) from None
                if not isinstance(items, list):
                    raise ScenarioError(f"parameter {name!r}: expected a list, got {value!r}")
                items = [str(i) if not isinstance(i, str) else i for i in items]
            else:
                items = [s for s in (p.strip() for p in text.split(",")) if s]
            try:
                parsed = [_scalar(name, s, elem) for s in items]
            except ScenarioError as exc:
                raise ScenarioError(
                    f"parameter {name!r}: expected a list of {elem.__name__}, got {value!r} "
                    f"({str(exc).split(': ', 1)[-1]})"
                ) from None
        elif isinstance(value, (list, tuple)):
            parsed = [coerce(name, v, default[0] if default else 0.0) for v in value]
        else:
            raise ScenarioError(
                f"parameter {name!r}: expected a list, got {type(value).__name__} {value!r}"
            )
        return type(default)(parsed)
    kind = type(default)
    if isinstance(value, str):
        return _scalar(name, value, kind)
    if kind is float and isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if isinstance(value, kind) and not (kind is int and isinstance(value, bool)):
        return value
    raise ScenarioError(
        f"parameter {name!r}: expected {kind.__name__}, got {type(value).__name__} {value!r}"
    )


# --------------------------------------------------------------------------- files
class ScenarioFile:
    """A loaded scenario file.

    Attributes:
        path: the file.
        name: its stem (``paper_4dof``).
        description: its ``DESCRIPTION``.
        parameters: its declared ``PARAMETERS`` (defaults).
        choices: its ``CHOICES``.
        module: the executed module.
    """

    def __init__(self, path: Path, module: ModuleType) -> None:
        self.path = path
        self.name = path.stem
        self.module = module
        params = getattr(module, "PARAMETERS", None)
        if not isinstance(params, dict) or not all(isinstance(k, str) for k in params):
            raise ScenarioError(
                f"{str(path)!r}: a scenario file must define PARAMETERS = {{name: default, ...}}"
            )
        build = getattr(module, "build", None)
        if not callable(build):
            raise ScenarioError(f"{str(path)!r}: a scenario file must define build(params)")
        choices = getattr(module, "CHOICES", {}) or {}
        if not isinstance(choices, dict) or any(k not in params for k in choices):
            raise ScenarioError(
                f"{str(path)!r}: CHOICES must map declared parameter names to allowed values"
            )
        self.specs: dict[str, Param] = {}
        for key, spec in params.items():
            spec = spec if isinstance(spec, Param) else Param(spec)
            if key in choices:
                spec = replace(spec, choices=tuple(choices[key]))
            elif spec.choices is not None:
                spec = replace(spec, choices=tuple(spec.choices))
            self.specs[key] = spec
        self.parameters: dict[str, Any] = {k: p.default for k, p in self.specs.items()}
        self.choices: dict[str, tuple[Any, ...]] = {
            k: p.choices for k, p in self.specs.items() if p.choices is not None
        }
        self.description: str = str(getattr(module, "DESCRIPTION", "") or "").strip()
        self._build: Callable[[dict[str, Any]], Scenario] = build
        fig = getattr(module, "figures", None)
        self.figures: Callable[..., Any] | None = fig if callable(fig) else None
        rep = getattr(module, "report", None)
        self.report: Callable[[Any], dict[str, Any]] | None = rep if callable(rep) else None
        fmt = getattr(module, "format_report", None)
        self.format_report: Callable[[str, dict[str, Any]], str] | None = (
            fmt if callable(fmt) else None
        )

    def resolve(self, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """The declared defaults with ``overrides`` applied, parsed and checked.

        Raises:
            ParameterNotFound: a name is not declared (the error lists the declared ones).
            ScenarioError: a value does not parse, or is not one of its ``CHOICES``.
        """
        params = dict(self.parameters)
        for key, value in (overrides or {}).items():
            if key not in self.parameters:
                exc = ParameterNotFound(key, list(self.parameters), context=self.path.name)
                hint = f"`sparedof run {self.path} --help` gives their defaults, units, meaning"
                exc.args = (f"{exc.args[0]}; {hint}",)
                raise exc
            params[key] = coerce(key, value, self.parameters[key])
        for key, spec in self.specs.items():
            spec.check(key, params[key])
        return params

    def build(self, params: Mapping[str, Any] | None = None) -> Scenario:
        """Build the scenario's runs from (already resolved, or raw) parameters."""
        resolved = self.resolve(params)
        scenario = self._build(dict(resolved))
        if not isinstance(scenario, Scenario):
            raise ScenarioError(
                f"{self.path.name}: build() must return a sparedof.scenario.Scenario, "
                f"got {type(scenario).__name__}"
            )
        scenario.name = scenario.name or self.name
        scenario.parameters = resolved
        for run in scenario.runs:
            run.simulation.meta.setdefault("scenario", scenario.name)
            run.simulation.meta.setdefault("parameters", dict(resolved))
        return scenario

    def help(self) -> str:
        """The description and the declared parameters (default, unit, allowed, meaning)."""
        import textwrap

        lines = textwrap.wrap(f"{self.name}: {self.description}", 88)
        lines += ["", "parameters (--param NAME=VALUE):"]
        width = max((len(k) for k in self.specs), default=4)
        for key, spec in self.specs.items():
            value = spec.default
            shown = f"{value:.6g}" if isinstance(value, float) else repr(value)
            default = shown + (f" {spec.unit}" if spec.unit else "")
            allowed = spec.allowed()
            meaning = spec.help + (f" [{allowed}]" if allowed else "")
            lines.append(f"  {key:<{width}}  {default:<14}  {meaning}".rstrip())
        return "\n".join(lines)


def load_scenario(path: str | Path) -> ScenarioFile:
    """Execute a scenario file and check its protocol.

    Raises:
        ScenarioError: the file is missing, fails to import, or lacks PARAMETERS/build.
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"no scenario file {str(path)!r}")
    mod_name = f"sparedof_scenario_{path.stem}"
    spec = importlib.util.spec_from_file_location(mod_name, path)
    if spec is None or spec.loader is None:
        raise ScenarioError(f"{str(path)!r} is not a Python file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module  # dataclasses in the file need their module registered
    try:
        spec.loader.exec_module(module)
    except SparedofError:
        raise
    except Exception as exc:
        sys.modules.pop(mod_name, None)
        raise ScenarioError(f"{str(path)!r} failed to load: {type(exc).__name__}: {exc}") from exc
    return ScenarioFile(path, module)


def find_task_file(name: str) -> Path:
    """Find ``tasks/<name>`` in the checkout this package runs from, else in the CWD.

    Raises:
        ScenarioError: neither has it (names both places looked at).
    """
    here = Path(__file__).resolve()
    candidates = [p / "tasks" / name for p in here.parents[:4]]
    candidates.append(Path.cwd() / "tasks" / name)
    for c in candidates:
        if c.is_file():
            return c
    looked = ", ".join(str(c) for c in dict.fromkeys(candidates))
    raise ScenarioError(
        f"cannot find the scenario file tasks/{name}: looked at {looked}. Run from a "
        "sparedof checkout (it ships tasks/), or give the file: sparedof run PATH"
    )
