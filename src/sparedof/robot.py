"""Robots: a URDF (or an example-robot-data name) as an owned Pinocchio model.

:class:`Robot` hides Pinocchio's configuration layout. Its joint coordinates ``q``
are a plain vector of length ``nv``, one entry per 1-DoF joint (rad for revolute
and continuous joints, m for prismatic ones); continuous joints, which Pinocchio
stores as (cos, sin), are converted internally. Frames and Jacobians are
world-aligned (``pin.LOCAL_WORLD_ALIGNED``).

The models are always owned: a model passed in by the user is copied, never
mutated. Arrays handed out are fresh copies or read-only.

Robots by name (:meth:`Robot.load`) come from two places:

* the robot files of example-robot-data 6.x, found in
  ``<site-packages>/cmeel.prefix/share/example-robot-data/robots``
  (:func:`example_robot_data_dir`), without its Python loaders;
* sparedof's own robots in the repository's ``robots/`` folder
  (:func:`project_robots_dir`), e.g. ``"arm4dof"``.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sparedof.checks import as_vector, readonly
from sparedof.errors import (
    ConfigurationError,
    FrameNotFound,
    JointNotFound,
    ModelError,
    ModelFileNotFound,
    RobotNotFound,
    UnsupportedJointError,
)

if TYPE_CHECKING:  # pinocchio is imported lazily, inside the functions that need it
    import pinocchio as pin

__all__ = [
    "Robot",
    "example_robot_data_dir",
    "project_robots_dir",
]


@dataclass(frozen=True)
class _Entry:
    """A loadable robot: where its URDF lives and which joints to lock."""

    source: str  # "erd" (example-robot-data) or "project" (sparedof's robots/)
    folder: str  # package folder under the source's robots directory
    urdf: str  # path of the URDF inside that folder
    locked: tuple[tuple[str, float], ...] = ()


# name -> where to find it. Grippers are locked so that every robot is an arm.
_ROBOTS: dict[str, _Entry] = {
    "arm4dof": _Entry("project", "arm4dof", "arm4dof.urdf"),
    "panda": _Entry(
        "erd",
        "panda_description",
        "urdf/panda.urdf",
        (("panda_finger_joint1", 0.0), ("panda_finger_joint2", 0.0)),
    ),
    "ur3": _Entry("erd", "ur_description", "urdf/ur3_robot.urdf"),
    "ur5": _Entry("erd", "ur_description", "urdf/ur5_robot.urdf"),
    "ur10": _Entry("erd", "ur_description", "urdf/ur10_robot.urdf"),
    "xarm7": _Entry("erd", "xarm_description", "urdf/xarm7.urdf"),
    "z1": _Entry("erd", "z1_description", "urdf/z1.urdf", (("jointGripper", 0.0),)),
    "so101": _Entry("erd", "so_arm_description", "urdf/so101.urdf", (("gripper", 0.0),)),
    "kinova": _Entry("erd", "kinova_description", "robots/kinova.urdf"),
    "double_pendulum": _Entry(
        "erd", "double_pendulum_description", "urdf/double_pendulum_continuous.urdf"
    ),
}

_ERD_SUBPATH = Path("cmeel.prefix") / "share" / "example-robot-data" / "robots"


def example_robot_data_dir() -> Path:
    """The ``robots`` folder of the installed example-robot-data (6.x wheel).

    Returns:
        ``<site-packages>/cmeel.prefix/share/example-robot-data/robots``.

    Raises:
        ModelFileNotFound: example-robot-data is not installed in any ``sys.path`` entry.
    """
    searched = []
    for entry in sys.path:
        if not entry:
            continue
        candidate = Path(entry) / _ERD_SUBPATH
        searched.append(str(candidate))
        if candidate.is_dir():
            return candidate
    raise ModelFileNotFound(
        "example-robot-data's robot files not found; looked for "
        f"{_ERD_SUBPATH} in sys.path entries {searched[:6]}"
        " (install it: pip install 'example-robot-data>=6')"
    )


def project_robots_dir() -> Path:
    """sparedof's own ``robots/`` folder.

    Looked for, in order: ``$SPAREDOF_ROBOTS`` (a folder holding ``arm4dof/``), then
    walking up from this module (a source checkout, editable install), then walking
    up from the current directory. A wheel does not ship ``robots/``, so a
    non-editable install finds it only through the variable or the working directory.

    Raises:
        ModelFileNotFound: no ``robots/`` folder with arm4dof in any of those places.
    """
    import os

    def holds(folder: Path) -> bool:
        return (folder / "arm4dof" / "arm4dof.urdf").is_file()

    env = os.environ.get("SPAREDOF_ROBOTS")
    if env and holds(Path(env).expanduser()):
        return Path(env).expanduser().resolve()
    here = Path(__file__).resolve()
    cwd = Path.cwd().resolve()
    for start in (here, cwd / "_"):
        for parent in start.parents:
            if holds(parent / "robots"):
                return parent / "robots"
    raise ModelFileNotFound(
        f"sparedof's robots/ folder not found ($SPAREDOF_ROBOTS={env!r}, above {here}, "
        f"above {cwd}); project robots load by name from a source checkout"
    )


def _joint_kind(shortname: str, nq: int, nv: int) -> str | None:
    """'revolute', 'prismatic', 'continuous', or None for an unsupported joint."""
    if nv != 1:
        return None
    if nq == 2 and ("RevoluteUnbounded" in shortname or shortname.startswith("JointModelRUB")):
        return "continuous"
    if nq != 1:
        return None
    if "Prismatic" in shortname or shortname.startswith("JointModelP"):
        return "prismatic"
    if "Revolute" in shortname or shortname.startswith("JointModelR"):
        return "revolute"
    return None


def _joint_kinds(model: pin.Model) -> list[str]:
    """ "revolute" | "continuous" | "prismatic" per joint of ``model`` (universe excluded).

    Raises:
        UnsupportedJointError: a joint that is not 1-DoF (names every such joint).
    """
    kinds: list[str] = []
    bad: list[str] = []
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        kind = _joint_kind(joint.shortname(), joint.nq, joint.nv)
        if kind is None:
            bad.append(f"{model.names[jid]!r} ({joint.shortname()})")
        kinds.append(kind or "")
    if bad:
        raise UnsupportedJointError(
            f"sparedof supports 1-DoF joints only (revolute, continuous, prismatic); "
            f"unsupported: {', '.join(bad)}. Lock them with locked_joints=..."
        )
    return kinds


def _limits(
    model: pin.Model, kinds: list[str], idx_q: list[int], idx_v: list[int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q_min, q_max, v_max) per joint, rad | m and rad/s | m/s; ±inf where there is none.

    Continuous joints have no position limits; URDF parsers fill missing limits with
    huge numbers (beyond 1e10), which count as none.
    """
    n = len(kinds)
    q_min, q_max, v_max = np.full(n, -np.inf), np.full(n, np.inf), np.full(n, np.inf)
    lo, hi = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
    vel = np.asarray(model.velocityLimit)
    for i, kind in enumerate(kinds):
        iq, iv = idx_q[i], idx_v[i]
        if kind != "continuous":
            q_min[iv], q_max[iv] = lo[iq], hi[iq]
        if np.isfinite(vel[iv]) and vel[iv] > 0:
            v_max[iv] = vel[iv]
    q_min[q_min < -1e10] = -np.inf
    q_max[q_max > 1e10] = np.inf
    v_max[v_max > 1e10] = np.inf
    return q_min, q_max, v_max


_URDF_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")


def _check_urdf_text(urdf: Path) -> None:
    """Read and parse the URDF before Pinocchio does, for errors that say what is wrong.

    Raises:
        ModelError: unreadable (permissions ...), not XML, or no ``<robot>`` root.
        UnsupportedJointError: a joint type URDF does not define (``spherical`` ...).
    """
    import xml.etree.ElementTree as ET

    try:
        text = urdf.read_bytes()
    except OSError as exc:
        raise ModelError(f"cannot read URDF {str(urdf)!r}: {exc.strerror}") from None
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        line, col = exc.position
        raise ModelError(
            f"URDF {str(urdf)!r} is not valid XML (line {line}, column {col})"
        ) from None
    if root.tag != "robot":
        raise ModelError(f"URDF {str(urdf)!r} has no <robot> root element (found <{root.tag}>)")
    for joint in root.findall("joint"):  # direct children: <transmission> has <joint> too
        kind = joint.get("type")
        if kind is not None and kind not in _URDF_JOINT_TYPES:
            raise UnsupportedJointError(
                f"URDF {str(urdf)!r}: joint {joint.get('name')!r} has type {kind!r}; sparedof "
                "handles revolute, continuous and prismatic joints (fixed ones are merged); "
                "model a spherical joint as three revolute joints"
            )


class Robot:
    """A kinematic chain of 1-DoF joints, owned as Pinocchio model/data.

    Build one with :meth:`from_urdf`, :meth:`load` or :meth:`from_model`.

    Attributes:
        name: the robot's name (the URDF's, or the name it was loaded by).
        nv: number of joint coordinates (the length of ``q``).
        joint_names: the joints in ``q`` order.
        frame_names: every frame of the model (links, joints, fixed frames), unique.
        q_min, q_max: (nv,) position limits, rad | m (±inf for continuous joints).
        v_max: (nv,) velocity limits, rad/s | m/s (inf where the URDF gives none).
        q_neutral: (nv,) Pinocchio's neutral configuration, clipped into the limits.
        model, data: the owned Pinocchio ``Model`` and a ``Data`` for the user.
        visual_model, collision_model: owned ``GeometryModel`` s (or None).
    """

    def __init__(
        self,
        model: pin.Model,
        visual_model: pin.GeometryModel | None = None,
        collision_model: pin.GeometryModel | None = None,
        *,
        name: str | None = None,
        _description: dict[str, Any] | None = None,
    ) -> None:
        """Wrap a Pinocchio model (copied; the caller's objects are never touched).

        Raises:
            UnsupportedJointError: the model has a joint that is not 1-DoF
                (free-flyer, spherical, planar ...).
        """
        import pinocchio as pin

        kinds = _joint_kinds(model)
        self.model: pin.Model = pin.Model(model)
        self.data: pin.Data = self.model.createData()
        self.visual_model = None if visual_model is None else visual_model.copy()
        self.collision_model = None if collision_model is None else collision_model.copy()
        self.name: str = name or self.model.name or "robot"
        self._description = _description

        m = self.model
        self.nv: int = m.nv
        self.joint_names: list[str] = [m.names[j] for j in range(1, m.njoints)]
        self._kinds = kinds
        self._idx_q = [m.joints[j].idx_q for j in range(1, m.njoints)]
        self._idx_v = [m.joints[j].idx_v for j in range(1, m.njoints)]
        self._continuous = [i for i, k in enumerate(kinds) if k == "continuous"]
        self._simple = len(self._continuous) == 0 and m.nq == m.nv
        self._joint_index = {n: self._idx_v[i] for i, n in enumerate(self.joint_names)}

        self._frame_ids: dict[str, int] = {}
        for fid, frame in enumerate(m.frames):
            self._frame_ids.setdefault(frame.name, fid)
        self.frame_names: list[str] = list(self._frame_ids)

        q_min, q_max, v_max = _limits(m, kinds, self._idx_q, self._idx_v)
        self.q_min = readonly(q_min)
        self.q_max = readonly(q_max)
        self.v_max = readonly(v_max)
        neutral = self.from_pinocchio(pin.neutral(m))
        self.q_neutral = readonly(np.clip(neutral, q_min, q_max))

        # A private Data for the cached kinematics, so that a user working on
        # ``robot.data`` can never invalidate our cache behind our back.
        self._work = m.createData()
        self._q_pin = np.zeros(m.nq)
        # q.tobytes() of the last forward kinematics / joint Jacobians (a bytes compare
        # is ~30x cheaper than np.array_equal; -0.0 vs 0.0 merely recomputes)
        self._fk_key: bytes | None = None
        self._jac_key: bytes | None = None

    # ------------------------------------------------------------------ building

    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        package_dirs: str | Path | Sequence[str | Path] | None = None,
        locked_joints: Mapping[str, float | None] | Iterable[str] | None = None,
        *,
        name: str | None = None,
    ) -> Robot:
        """Load a robot from a URDF file.

        Args:
            path: the URDF file.
            package_dirs: folders that ``package://`` mesh URIs resolve against.
                Default: the URDF's folder and its five nearest ancestors.
            locked_joints: joints to remove from the model, held at a value
                (``{name: value}``, rad | m; None: neutral) or at neutral (a list of names).
            name: the robot's name (default: the URDF's ``<robot name>``).

        Raises:
            ModelFileNotFound: ``path`` does not exist.
            ModelError: the URDF cannot be read (the OS's reason) or parsed (not XML,
                no ``<robot>``), or a mesh cannot be resolved.
            JointNotFound: a locked joint is not in the model (lists the valid ones).
            UnsupportedJointError: a joint that is not 1-DoF remains after locking.
        """
        import pinocchio as pin

        if not isinstance(path, (str, os.PathLike)):
            raise ModelError(f"a URDF path must be a str or a Path, got {type(path).__name__}")
        urdf = Path(path).expanduser()
        if not urdf.is_file():
            raise ModelFileNotFound(f"URDF file not found: {str(urdf)!r}")
        urdf = urdf.resolve()
        _check_urdf_text(urdf)
        if package_dirs is None:
            # package://pkg/... resolves against a folder that holds pkg: try the
            # URDF's ancestors (example-robot-data's URIs need the 4th one, share/)
            dirs = [urdf.parent, *list(urdf.parent.parents)[:5]]
        elif isinstance(package_dirs, (str, Path)):
            dirs = [Path(package_dirs)]
        else:
            dirs = [Path(d) for d in package_dirs]
        dir_strs = [str(d) for d in dirs]
        try:
            model, collision, visual = pin.buildModelsFromUrdf(str(urdf), dir_strs)
        except Exception as exc:  # pinocchio raises ValueError/RuntimeError, untyped
            raise ModelError(f"cannot load URDF {str(urdf)!r}: {exc}") from exc

        locked = cls._normalise_locked(model, locked_joints)
        if locked:
            q_ref = pin.neutral(model)
            ids = []
            for joint_name, value in locked.items():
                jid = model.getJointId(joint_name)
                joint = model.joints[jid]
                kind = _joint_kind(joint.shortname(), joint.nq, joint.nv)
                if value is not None:
                    if kind is None:
                        raise UnsupportedJointError(
                            f"joint {joint_name!r} ({joint.shortname()}) can be locked only at "
                            "its neutral value; pass it in a list, not with a value"
                        )
                    if kind == "continuous":
                        q_ref[joint.idx_q] = math.cos(value)
                        q_ref[joint.idx_q + 1] = math.sin(value)
                    else:
                        q_ref[joint.idx_q] = value
                ids.append(jid)
            model, (visual, collision) = pin.buildReducedModel(
                model, [visual, collision], sorted(ids), q_ref
            )
        description = {
            "name": name or model.name,
            "load": None,
            "urdf": str(urdf),
            "package_dirs": dir_strs,
            "locked_joints": {k: float(v) for k, v in locked.items() if v is not None},
            "locked_at_neutral": [k for k, v in locked.items() if v is None],
        }
        return cls(model, visual, collision, name=name or model.name, _description=description)

    @staticmethod
    def _normalise_locked(
        model: pin.Model, locked_joints: Mapping[str, float | None] | Iterable[str] | None
    ) -> dict[str, float | None]:
        if locked_joints is None:
            return {}
        if isinstance(locked_joints, str):
            raise ConfigurationError(
                f"locked_joints must be a list of names or a {{name: value}} dict, "
                f"not the string {locked_joints!r}"
            )
        valid = [model.names[j] for j in range(1, model.njoints)]
        if isinstance(locked_joints, Mapping):
            items: list[tuple[str, float | None]] = [
                (k, None if v is None else float(v)) for k, v in locked_joints.items()
            ]
        else:
            items = [(k, None) for k in locked_joints]
        out: dict[str, float | None] = {}
        for joint_name, value in items:
            if joint_name not in valid:
                raise JointNotFound(joint_name, valid, context="locked_joints")
            if value is not None and not math.isfinite(value):
                raise ConfigurationError(
                    f"locked joint {joint_name!r}: value must be finite, got {value}"
                )
            out[joint_name] = value
        return out

    @classmethod
    def load(cls, name: str) -> Robot:
        """Load a robot by name: example-robot-data's, or sparedof's own (``robots/``).

        ``Robot.load("panda")`` is the Franka Panda with its fingers locked (7 DoF).
        See :meth:`available` for the names.

        Raises:
            RobotNotFound: unknown name (lists the valid ones).
            ModelFileNotFound: the robot's files are not installed.
        """
        entry = _ROBOTS.get(name)
        if entry is None:
            raise RobotNotFound(name, cls.available())
        if entry.source == "project":
            root = project_robots_dir()
            urdf = root / entry.folder / entry.urdf
            dirs: list[Path] = [root / entry.folder, root]
        else:
            root = example_robot_data_dir()
            urdf = root / entry.folder / entry.urdf
            # package://example-robot-data/robots/... resolves against .../share
            dirs = [root.parent.parent]
        robot = cls.from_urdf(urdf, dirs, dict(entry.locked) or None, name=name)
        if robot._description is not None:
            robot._description["load"] = name
        return robot

    @staticmethod
    def available() -> list[str]:
        """Names :meth:`load` accepts."""
        return sorted(_ROBOTS)

    @classmethod
    def from_model(
        cls,
        model: pin.Model,
        visual_model: pin.GeometryModel | None = None,
        collision_model: pin.GeometryModel | None = None,
        *,
        name: str | None = None,
    ) -> Robot:
        """Wrap an existing Pinocchio model. It is copied; the original is never mutated."""
        return cls(model, visual_model, collision_model, name=name)

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description from which :meth:`from_description` rebuilds it.

        Keys: ``name``, ``load`` (the :meth:`load` name or None), ``urdf`` (absolute
        path or None for a robot built from a model), ``package_dirs``,
        ``locked_joints`` ({name: value}), ``locked_at_neutral`` (names), ``joint_names``.
        """
        d = dict(self._description) if self._description else {
            "name": self.name, "load": None, "urdf": None, "package_dirs": [],
            "locked_joints": {}, "locked_at_neutral": [],
        }  # fmt: skip
        d["package_dirs"] = list(d["package_dirs"])
        d["locked_joints"] = dict(d["locked_joints"])
        d["locked_at_neutral"] = list(d["locked_at_neutral"])
        d["joint_names"] = list(self.joint_names)
        return d

    @classmethod
    def from_description(cls, description: Mapping[str, Any]) -> Robot:
        """Rebuild a robot from :meth:`describe`'s output (e.g. from a saved run).

        A robot loaded by name is loaded by name again (so a run saved on another
        machine still plays back); otherwise its URDF is loaded from the same path.

        Raises:
            ConfigurationError: the description has neither a ``load`` name nor a ``urdf``.
            ModelFileNotFound, ModelError, RobotNotFound: as :meth:`from_urdf`, :meth:`load`.
        """
        if not isinstance(description, Mapping):
            raise ConfigurationError(
                f"robot description must be a dict, got {type(description).__name__}"
            )
        load_name = description.get("load")
        if load_name:
            return cls.load(str(load_name))
        urdf = description.get("urdf")
        if not urdf:
            raise ConfigurationError(
                "robot description has neither 'load' nor 'urdf' (a robot built from an "
                f"in-memory model cannot be rebuilt): {dict(description)!r}"
            )
        locked: dict[str, float | None] = {
            k: float(v) for k, v in dict(description.get("locked_joints") or {}).items()
        }
        locked.update({k: None for k in description.get("locked_at_neutral") or []})
        return cls.from_urdf(
            urdf,
            description.get("package_dirs") or None,
            locked or None,
            name=description.get("name"),
        )

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, nv={self.nv}, joints={self.joint_names})"

    # ------------------------------------------------------------------- names

    def joint_index(self, name: str) -> int:
        """Index of joint ``name`` in ``q``.

        Raises:
            JointNotFound: unknown joint (lists the valid ones).
        """
        try:
            return self._joint_index[name]
        except (KeyError, TypeError):
            raise JointNotFound(str(name), self.joint_names, context=self.name) from None

    def frame_id(self, name: str | int) -> int:
        """Pinocchio id of frame ``name`` (an id is checked and returned as is).

        Raises:
            FrameNotFound: unknown frame (lists the valid ones).
        """
        if isinstance(name, (int, np.integer)) and not isinstance(name, bool):
            if 0 <= int(name) < len(self.model.frames):
                return int(name)
            raise FrameNotFound(str(name), self.frame_names, context=self.name)
        fid = self._frame_ids.get(name) if isinstance(name, str) else None
        if fid is None:
            raise FrameNotFound(str(name), self.frame_names, context=self.name)
        return fid

    # ------------------------------------------------------- configuration layout

    def check_q(self, q: Any) -> np.ndarray:
        """``q`` as a new finite float vector of length ``nv``.

        Raises:
            ShapeError: wrong length. NonFiniteError: NaN or inf.
        """
        return as_vector("q", q, self.nv)

    def to_pinocchio(self, q: Any) -> np.ndarray:
        """Pinocchio's configuration (length ``model.nq``) for joint coordinates ``q``."""
        qv = self.check_q(q)
        out = np.empty(self.model.nq)
        self._fill_pinocchio(qv, out)
        return out

    def _fill_pinocchio(self, q: np.ndarray, out: np.ndarray) -> None:
        if self._simple:
            out[:] = q
            return
        for i, kind in enumerate(self._kinds):
            iq, value = self._idx_q[i], q[self._idx_v[i]]
            if kind == "continuous":
                out[iq] = math.cos(value)
                out[iq + 1] = math.sin(value)
            else:
                out[iq] = value

    def from_pinocchio(self, q_pin: Any) -> np.ndarray:
        """Joint coordinates ``q`` (length ``nv``) of a Pinocchio configuration."""
        qp = as_vector("q_pin", q_pin, self.model.nq)
        if self._simple:
            return qp
        out = np.empty(self.nv)
        for i, kind in enumerate(self._kinds):
            iq, iv = self._idx_q[i], self._idx_v[i]
            out[iv] = math.atan2(qp[iq + 1], qp[iq]) if kind == "continuous" else qp[iq]
        return out

    # -------------------------------------------------------------- kinematics

    def _forward(self, q: np.ndarray, jacobians: bool) -> None:
        """Update the private data at ``q`` (checked), reusing the last result."""
        import pinocchio as pin

        key = q.tobytes()
        if jacobians:
            if key == self._jac_key:
                return
            self._fill_pinocchio(q, self._q_pin)
            pin.computeJointJacobians(self.model, self._work, self._q_pin)  # also FK
            self._jac_key = self._fk_key = key
            return
        if key == self._fk_key:
            return
        self._fill_pinocchio(q, self._q_pin)
        pin.forwardKinematics(self.model, self._work, self._q_pin)
        self._fk_key = key
        self._jac_key = None

    def _frame_rows(self, q: np.ndarray, fids: Sequence[int]) -> list[list[list[float]]]:
        """World placements of frames ``fids`` at a checked ``q``, as 4x4 nested lists.

        One forward kinematics for all of them (cached per q), then each distinct
        frame's placement once, or every frame's at once when there are many.
        """
        import pinocchio as pin

        self._forward(q, jacobians=False)
        model, work = self.model, self._work
        unique = dict.fromkeys(fids)
        if len(unique) > 2:
            pin.updateFramePlacements(model, work)
            oMf = work.oMf
            rows = {fid: oMf[fid].homogeneous.tolist() for fid in unique}
        else:
            rows = {
                fid: pin.updateFramePlacement(model, work, fid).homogeneous.tolist()
                for fid in unique
            }
        return [rows[fid] for fid in fids]

    def _placement(self, q: np.ndarray, fid: int) -> pin.SE3:
        import pinocchio as pin

        self._forward(q, jacobians=False)
        return pin.updateFramePlacement(self.model, self._work, fid)

    def _jacobian(self, q: np.ndarray, fid: int) -> np.ndarray:
        import pinocchio as pin

        self._forward(q, jacobians=True)
        return pin.getFrameJacobian(self.model, self._work, fid, pin.LOCAL_WORLD_ALIGNED)

    def _point(self, q: np.ndarray, fid: int, offset: np.ndarray | None) -> np.ndarray:
        oMf = self._placement(q, fid)
        if offset is None:
            return np.array(oMf.translation)
        return oMf.translation + oMf.rotation @ offset

    def _point_jacobian(self, q: np.ndarray, fid: int, offset: np.ndarray | None) -> np.ndarray:
        J = self._jacobian(q, fid)
        if offset is None:
            return np.array(J[:3])
        r = self._placement(q, fid).rotation @ offset  # FK is cached: no recomputation
        # v_point = v_origin + w x r = v_origin - [r]x w
        Jw = J[3:]
        out = np.array(J[:3])
        out[0] += r[2] * Jw[1] - r[1] * Jw[2]
        out[1] += r[0] * Jw[2] - r[2] * Jw[0]
        out[2] += r[1] * Jw[0] - r[0] * Jw[1]
        return out

    def forward_kinematics(self, q: Any) -> dict[str, pin.SE3]:
        """World placements of every frame at ``q`` (name -> ``pin.SE3``, copies)."""
        import pinocchio as pin

        qv = self.check_q(q)
        self._forward(qv, jacobians=False)
        pin.updateFramePlacements(self.model, self._work)
        return {n: pin.SE3(self._work.oMf[fid]) for n, fid in self._frame_ids.items()}

    def frame_placement(self, q: Any, frame: str | int) -> pin.SE3:
        """World placement ``world_T_frame`` of ``frame`` at ``q`` (a copy).

        Raises:
            FrameNotFound, ShapeError, NonFiniteError.
        """
        import pinocchio as pin

        fid = self.frame_id(frame)
        return pin.SE3(self._placement(self.check_q(q), fid))

    def frame_position(self, q: Any, frame: str | int, offset: Any = None) -> np.ndarray:
        """World position (3,) of a point fixed in ``frame``, m.

        Args:
            q: (nv,) joint coordinates, rad | m.
            frame: frame name (or id).
            offset: (3,) the point in the frame's coordinates, m (default: its origin).
        """
        fid = self.frame_id(frame)
        off = None if offset is None else as_vector("offset", offset, 3)
        return self._point(self.check_q(q), fid, off)

    def frame_jacobian(self, q: Any, frame: str | int) -> np.ndarray:
        """World-aligned Jacobian (6, nv) of ``frame`` at ``q``.

        Rows 0:3 are the linear velocity of the frame origin (m/rad | m/m), rows 3:6
        the angular velocity (rad/rad), both in world coordinates.
        """
        fid = self.frame_id(frame)
        return np.array(self._jacobian(self.check_q(q), fid))

    def point_jacobian(self, q: Any, frame: str | int, offset: Any = None) -> np.ndarray:
        """Jacobian (3, nv) of the world position of a point fixed in ``frame``, m/rad.

        Args:
            q: (nv,) joint coordinates.
            frame: frame name (or id).
            offset: (3,) the point in the frame's coordinates, m (default: its origin).
        """
        fid = self.frame_id(frame)
        off = None if offset is None else as_vector("offset", offset, 3)
        return self._point_jacobian(self.check_q(q), fid, off)

    def clip(self, q: Any) -> np.ndarray:
        """``q`` clipped into [q_min, q_max] (a new array)."""
        return np.clip(self.check_q(q), self.q_min, self.q_max)
