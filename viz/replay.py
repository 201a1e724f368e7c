"""Meshcat replay of a finished run: a live viewer or one self-contained HTML file.

The replay reads a :class:`scara_pin.SimResult` and the :class:`scara_pin.RobotModel` it
was computed with; it never simulates.  What is drawn:

* the robot, from the URDF's visual geometry as Pinocchio reads it
  (``pinocchio.buildGeomFromUrdfString``): boxes, cylinders and spheres as meshcat
  primitives, mesh files (``.dae``, ``.obj``, ``.stl``; other formats through the
  triangles Pinocchio loaded) resolved from ``package://`` paths against
  ``model.package_dirs`` or relative to ``model.base_dir``;
* for every unilateral contact ``{"joint": ..., "d0": ..., "k": ...}`` the constraint
  surface, a thin translucent plate through the position of the contact joint's child
  frame when that joint is at ``d0`` (other joints as in the first sample), normal along
  the joint axis -- for the SCARA a horizontal plate 0.5 m below the tool tip at d1 = 0;
* the contact force on the robot as an arrow at the tool tip, along minus the joint axis
  (the surface pushes the tool back), its length proportional to the force
  (``arrow_length`` metres for the largest force of the run);
* the desired tool path (forward kinematics of the log ``q_des``; NaN entries mean "no
  desired value" and take the actual ``q``) as a green line, and the actual tool path as
  a thin orange line.

The *tool frame* is by default the last ``BODY`` frame of the Pinocchio model: Pinocchio
lists frames in the URDF's depth-first order, so for a serial chain this is the link at
the end of the chain (``link3`` of the SCARA, ``tool0`` of the UR5, ``panda_hand_tcp``
of the Panda).  Give ``tool_frame=`` for anything else.

The run is resampled to a fixed frame rate ``fps`` of playback, at real time divided by
``speed``, and sent as one ``meshcat.animation.Animation``.

meshcat 0.3.2 (the newest release) notes, each guarded by a test in
``tests/test_replay.py``:

* The server of 0.3.2 binds its ZeroMQ socket to 127.0.0.1 but its web server to every
  interface; :class:`MeshcatServer` therefore starts meshcat's own server module in a
  subprocess with the web server bound to 127.0.0.1, and terminates it on exit.
* ``Visualizer.close()`` raises ``AttributeError`` (``ViewerWindow`` has no ``close``);
  image capture needs a connected browser; the camera *target* cannot be set (it stays at
  the world origin).  None of them is used: the camera is placed through the scene-tree
  property ``/Cameras/default/rotated/<object>`` ``position`` (three.js y-up axes).
* ``ObjMeshGeometry(...)``/``DaeMeshGeometry(...)`` constructors are broken;
  ``meshcat.geometry.MeshGeometry(contents, format)`` is used instead.
* The animation track of a transform holds position and quaternion only (no scale):
  mesh scales and the cylinders' axis change sit on a static child node.
"""

from __future__ import annotations

import atexit
import contextlib
import io
import math
import os
import selectors
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from scara_pin.errors import ScaraPinError
from scara_pin.io import atomic_write_text
from scara_pin.model import RobotModel
from scara_pin.results import RunMetadata, SimResult

__all__ = [
    "MeshcatServer",
    "MeshcatServerError",
    "ReplayError",
    "ReplayInfo",
    "replay",
    "replay_main",
]

#: Vertical field of view of meshcat 0.3.2's default camera [deg].
CAMERA_FOV_DEG = 75.0
#: Direction (world, z up) from the world origin towards the default camera.
CAMERA_DIRECTION = (0.9, -1.1, 1.3)
#: Path of the default camera object in meshcat's scene tree.
CAMERA_PATH = "/Cameras/default/rotated/<object>"
#: Root of everything the replay draws.
ROOT = "/meshcat/replay"

_DESIRED_COLOR = 0x22CC44
_ACTUAL_COLOR = 0xFF8800
_SURFACE_COLOR = (0.30, 0.75, 0.85, 0.45)
_ARROW_COLOR = (0.90, 0.10, 0.10, 1.0)
_MAX_PATH_POINTS = 4000
_MAX_FRAMES = 200_000
_TINY = 1e-6


class ReplayError(ScaraPinError, ValueError):
    """A result, model or option that cannot be replayed (the message names it)."""


class MeshcatServerError(ScaraPinError, RuntimeError):
    """The meshcat server could not start, or stopped answering."""


@dataclass(frozen=True)
class ReplayInfo:
    """What :func:`replay` produced.

    Attributes
    ----------
    html : pathlib.Path or None
        The HTML file written, if any.
    url : str or None
        The URL the live viewer was served at (``serve=True``), else None.
    n_frames : int
        Number of animation frames.
    fps : float
        Playback frame rate [1/s].
    speed : float
        Playback speed (1 = real time).
    duration : float
        Playback duration [s]: ``(n_frames - 1) / fps``, the simulated duration divided
        by ``speed`` rounded up to a whole frame.
    tool_frame : str
        Name of the Pinocchio frame used as the tool.
    contacts : tuple of dict
        The contacts drawn, each ``{"joint", "d0", "k", "column"}``.
    camera_position : tuple of float
        Camera position in world coordinates (z up).
    camera_target : tuple of float
        The point the HTML viewer's camera orbits (world coordinates); the live viewer
        of meshcat 0.3.2 always orbits the world origin.
    server_pid : int or None
        Process id of the meshcat server used (already terminated on return).
    """

    html: Path | None
    url: str | None
    n_frames: int
    fps: float
    speed: float
    duration: float
    tool_frame: str
    contacts: tuple[dict[str, Any], ...] = ()
    camera_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    camera_target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    server_pid: int | None = None


# ---------------------------------------------------------------------------- server
# Runs meshcat 0.3.2's own server module, with tornado's web server bound to 127.0.0.1
# (meshcat binds ZeroMQ to 127.0.0.1 already, but calls ``Application.listen(port)``,
# which would listen on every interface).
_SERVER_CODE = """\
import sys
import tornado.web

_listen = tornado.web.Application.listen


def _listen_localhost(self, port, address=None, **kwargs):
    return _listen(self, port, address or "127.0.0.1", **kwargs)


tornado.web.Application.listen = _listen_localhost
from meshcat.servers.zmqserver import main

sys.argv = ["scara-pin-meshcat-server"]
main()
"""


class MeshcatServer:
    """A meshcat 0.3.2 server in a subprocess, bound to 127.0.0.1.

    Use as a context manager; the process is terminated (then killed if it lingers) on
    exit, and at interpreter exit as a last resort.

    Parameters
    ----------
    timeout : float, optional
        Seconds to wait for the server to start, and for each of its answers.

    Examples
    --------
    >>> with MeshcatServer() as server:          # doctest: +SKIP
    ...     vis = server.visualizer()
    ...     html = vis.static_html()
    """

    def __init__(self, timeout: float = 30.0) -> None:
        self.timeout = float(timeout)
        self.proc: subprocess.Popen[bytes] | None = None
        self.zmq_url: str | None = None
        self.web_url: str | None = None
        self._vis: Any = None
        self._stderr: Any = None

    # -------------------------------------------------------------- lifecycle
    def start(self) -> MeshcatServer:
        """Start the server process and read its ZeroMQ and web URLs.

        Returns
        -------
        MeshcatServer
            ``self``.

        Raises
        ------
        MeshcatServerError
            The process could not be started, exited, or did not report its URLs in time.
        """
        if self.proc is not None:
            if self.running:
                return self
            raise MeshcatServerError("this meshcat server was closed; start a new one")
        self._stderr = tempfile.TemporaryFile()
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-u", "-c", _SERVER_CODE],
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=self._stderr,
                start_new_session=True,  # a Ctrl-C in the terminal reaches us, not it
            )
        except OSError as exc:
            self._stderr.close()
            self._stderr = None
            raise MeshcatServerError(f"the meshcat server could not be started: {exc}") from None
        atexit.register(self.close)
        try:
            lines = self._read_lines(2, time.monotonic() + self.timeout)
            urls = dict(line.split("=", 1) for line in lines if "=" in line)
            self.zmq_url, self.web_url = urls["zmq_url"], urls["web_url"]
        except MeshcatServerError:
            self.close()
            raise
        except KeyError:
            self.close()
            raise MeshcatServerError(
                f"the meshcat server printed {lines!r}; expected 'zmq_url=...' and "
                "'web_url=...' (is meshcat 0.3.2 installed?)"
            ) from None
        return self

    def _read_lines(self, count: int, deadline: float) -> list[str]:
        assert self.proc is not None and self.proc.stdout is not None
        fd = self.proc.stdout.fileno()
        buf = b""
        with selectors.DefaultSelector() as sel:
            sel.register(fd, selectors.EVENT_READ)
            while buf.count(b"\n") < count:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise MeshcatServerError(
                        f"the meshcat server did not start within {self.timeout:g} s"
                        + self._stderr_tail()
                    )
                if not sel.select(remaining):
                    continue
                chunk = os.read(fd, 4096)
                if not chunk:
                    code = self.proc.wait(timeout=self.timeout)
                    raise MeshcatServerError(
                        f"the meshcat server exited with code {code} before it started"
                        + self._stderr_tail()
                    )
                buf += chunk
        return [ln.strip() for ln in buf.decode("utf-8", "replace").splitlines()[:count]]

    def _stderr_tail(self) -> str:
        if self._stderr is None:
            return ""
        try:
            self._stderr.seek(0)
            text = self._stderr.read().decode("utf-8", "replace").strip()
        except (OSError, ValueError):
            return ""
        return f"; its error output ends: {text[-800:]}" if text else ""

    @property
    def running(self) -> bool:
        """True while the server process is alive."""
        return self.proc is not None and self.proc.poll() is None

    @property
    def pid(self) -> int | None:
        """Process id of the server (None before :meth:`start`; kept after :meth:`close`)."""
        return None if self.proc is None else self.proc.pid

    def visualizer(self) -> Any:
        """A ``meshcat.Visualizer`` connected to this server (one per server).

        Returns
        -------
        meshcat.Visualizer
        """
        if self._vis is not None:
            return self._vis
        if not self.running:
            raise MeshcatServerError("the meshcat server is not running; call start() first")
        import meshcat
        import zmq
        from meshcat.visualizer import ViewerWindow

        with contextlib.redirect_stdout(io.StringIO()):  # it prints the URL
            window = ViewerWindow(zmq_url=self.zmq_url, start_server=False, server_args=[])
        ms = max(1, int(self.timeout * 1000))
        for opt, value in ((zmq.RCVTIMEO, ms), (zmq.SNDTIMEO, ms), (zmq.LINGER, 0)):
            window.zmq_socket.setsockopt(opt, value)
        self._vis = meshcat.Visualizer(window=window)
        return self._vis

    def close(self) -> None:
        """Close the connection and terminate the server process (idempotent)."""
        atexit.unregister(self.close)
        if self._vis is not None:
            with contextlib.suppress(Exception):
                self._vis.window.zmq_socket.close(linger=0)
            self._vis = None
        proc = self.proc
        if proc is not None and proc.returncode is None:
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(timeout=5.0)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait(timeout=5.0)
        if proc is not None and proc.stdout is not None and not proc.stdout.closed:
            proc.stdout.close()
        if self._stderr is not None:
            self._stderr.close()
            self._stderr = None

    def __enter__(self) -> MeshcatServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()


# ---------------------------------------------------------------------------- the plan
@dataclass
class _Visual:
    name: str
    geometry: Any  # a meshcat.geometry.Geometry
    rgba: np.ndarray
    intrinsic: np.ndarray  # (4, 4) static: mesh scale, cylinder axis
    poses: np.ndarray  # (n_frames, 4, 4) world placements


@dataclass
class _Contact:
    joint: str
    d0: float
    k: float | None
    column: int
    surface_pose: np.ndarray  # (4, 4), z along the joint axis, centre of the plate
    surface_size: tuple[float, float]
    force: np.ndarray  # (n_frames,) resampled
    arrow_poses: np.ndarray  # (n_frames, 4, 4) at the tool, z along the force


@dataclass
class _Plan:
    frame_times: np.ndarray  # simulated times of the frames
    fps: float
    speed: float
    tool_frame: str
    visuals: list[_Visual]
    contacts: list[_Contact]
    tool_positions: np.ndarray  # (n_frames, 3)
    desired_path: np.ndarray | None  # (M, 3)
    actual_path: np.ndarray  # (M, 3)
    camera_position: np.ndarray  # world (3,)
    camera_target: np.ndarray  # world (3,), the orbit centre of the HTML viewer
    arrow_scale: float  # metres per newton (or per unit of contact force)
    arrow_radius: float

    @property
    def n_frames(self) -> int:
        return int(self.frame_times.shape[0])

    @property
    def duration(self) -> float:
        return (self.n_frames - 1) / self.fps  # what the browser plays


def _field(result: Any, name: str) -> Any:
    value = getattr(result, name, None)
    if value is None:
        raise ReplayError(
            f"the result has no field '{name}'; expected a scara_pin.SimResult with t, q, "
            "joint_names (and contact_force when contacts are drawn)"
        )
    return value


def _positive(value: Any, name: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ReplayError(f"{name} is {value!r}; expected a positive number") from None
    if not math.isfinite(x) or x <= 0.0:
        raise ReplayError(f"{name} is {value!r}; expected a positive finite number")
    return x


def _check_result(result: Any, model: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(_field(result, "t"), dtype=float)
    q = np.asarray(_field(result, "q"), dtype=float)
    names = tuple(_field(result, "joint_names"))
    if names != tuple(model.joint_names):
        raise ReplayError(
            f"result.joint_names {list(names)} do not match the joints of model "
            f"'{model.name}' {list(model.joint_names)}; replay a result with the model it "
            "was computed with"
        )
    if t.ndim != 1 or t.shape[0] == 0:
        raise ReplayError(f"result.t has shape {t.shape}; expected (N,) with N >= 1")
    n = t.shape[0]
    if q.shape != (n, model.nq):
        raise ReplayError(f"result.q has shape {q.shape}; expected ({n}, {model.nq})")
    if not np.all(np.isfinite(t)):
        raise ReplayError(f"result.t[{int(np.flatnonzero(~np.isfinite(t))[0])}] is not finite")
    if np.any(np.diff(t) < 0.0):
        k = int(np.flatnonzero(np.diff(t) < 0.0)[0])
        raise ReplayError(
            f"result.t decreases at sample {k + 1} ({t[k]} -> {t[k + 1]}); expected "
            "non-decreasing times"
        )
    if not np.all(np.isfinite(q)):
        row, col = (int(i[0]) for i in np.nonzero(~np.isfinite(q)))
        raise ReplayError(
            f"result.q[{row}, {col}] is {q[row, col]} (t = {t[row]:g}); expected finite "
            "configurations"
        )
    return t, q


def _frame_times(t: np.ndarray, fps: float, speed: float) -> np.ndarray:
    span = float(t[-1] - t[0])
    # enough frames to reach the end of the run (the last one is clipped to t[-1])
    n = math.ceil(span / speed * fps - 1e-9) + 1
    if n > _MAX_FRAMES:
        raise ReplayError(
            f"{n} frames for {span:g} s at fps={fps:g} and speed={speed:g}; expected at most "
            f"{_MAX_FRAMES} (lower fps or raise speed)"
        )
    times = t[0] + np.arange(n) * (speed / fps)
    return np.minimum(times, t[-1])


def _resample_q(model: RobotModel, t: np.ndarray, q: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Configurations at ``times``, by ``pinocchio.interpolate`` between neighbours."""
    if t.shape[0] == 1:
        return np.repeat(q[:1], times.shape[0], axis=0)
    idx = np.clip(np.searchsorted(t, times, side="right") - 1, 0, t.shape[0] - 2)
    out = np.empty((times.shape[0], q.shape[1]))
    for k, (i, ts) in enumerate(zip(idx, times, strict=True)):
        dt = t[i + 1] - t[i]
        alpha = 0.0 if dt <= 0.0 else min(1.0, max(0.0, (ts - t[i]) / dt))
        out[k] = pin.interpolate(model.pin_model, q[i], q[i + 1], alpha)
    return out


def _resample_columns(t: np.ndarray, x: np.ndarray, times: np.ndarray) -> np.ndarray:
    if t.shape[0] == 1 or x.shape[1] == 0:
        return np.repeat(x[:1], times.shape[0], axis=0) if x.shape[1] else np.zeros(
            (times.shape[0], 0)
        )
    return np.column_stack([np.interp(times, t, x[:, j]) for j in range(x.shape[1])])


def _default_tool_frame(model: pin.Model) -> str:
    for frame in reversed(list(model.frames)):
        if frame.type == pin.FrameType.BODY:
            return str(frame.name)
    return str(model.frames[len(model.frames) - 1].name)


def _frame_id(model: pin.Model, name: str) -> int:
    names = [str(f.name) for f in model.frames]
    if name not in names:
        raise ReplayError(
            f"tool_frame {name!r} is not a frame of the model; frames are {names}"
        )
    # a link and its joint may share a name: prefer the BODY frame
    for i, f in enumerate(model.frames):
        if f.name == name and f.type == pin.FrameType.BODY:
            return i
    return names.index(name)


def _contact_specs(
    result: Any, model: RobotModel, contacts: Sequence[Mapping[str, Any]] | None
) -> list[dict[str, Any]]:
    if contacts is None:
        meta = getattr(result, "metadata", None)
        contacts = list(meta.contacts) if isinstance(meta, RunMetadata) else []
        source = "result.metadata.contacts"
    else:
        source = "contacts"
    if isinstance(contacts, Mapping):
        contacts = [contacts]
    specs = []
    for i, c in enumerate(contacts):
        where = f"{source}[{i}]"
        if not isinstance(c, Mapping):
            raise ReplayError(
                f"{where} is {c!r}; expected a mapping like {{'joint': 'd1', 'd0': 0.5}}"
            )
        if "joint" not in c or "d0" not in c:
            missing = [k for k in ("joint", "d0") if k not in c]
            raise ReplayError(f"{where} lacks {missing}; expected keys 'joint' and 'd0'")
        joint = c["joint"]
        if joint not in model.joint_names:
            raise ReplayError(
                f"{where}: joint {joint!r} is not a joint of '{model.name}'; joints are "
                f"{list(model.joint_names)}"
            )
        jid = model.pin_model.getJointId(joint)
        if model.pin_model.joints[jid].nq != 1 or model.pin_model.joints[jid].nv != 1:
            raise ReplayError(
                f"{where}: joint {joint!r} is not a single-DOF joint; expected a prismatic "
                "or revolute contact joint"
            )
        d0 = c["d0"]
        if isinstance(d0, bool) or not isinstance(d0, int | float | np.integer | np.floating):
            raise ReplayError(f"{where}: d0 is {d0!r}; expected a number")
        if not math.isfinite(float(d0)):
            raise ReplayError(f"{where}: d0 is {d0!r}; expected a finite number")
        k = c.get("k")
        specs.append(
            {"joint": str(joint), "d0": float(d0), "k": None if k is None else float(k),
             "column": i}
        )
    return specs


def _contact_forces(result: Any, n: int, n_contacts: int) -> np.ndarray:
    if n_contacts == 0:
        return np.zeros((n, 0))
    f = np.asarray(_field(result, "contact_force"), dtype=float)
    if f.ndim == 1:
        f = f[:, None]
    if f.ndim != 2 or f.shape[0] != n or f.shape[1] < n_contacts:
        raise ReplayError(
            f"result.contact_force has shape {f.shape}; expected ({n}, nc) with nc >= "
            f"{n_contacts}, one column per contact"
        )
    return np.nan_to_num(f[:, :n_contacts], nan=0.0)


def _desired_q(result: Any, model: RobotModel, q: np.ndarray) -> np.ndarray | None:
    logs = getattr(result, "logs", None) or {}
    if "q_des" not in logs:
        return None
    q_des = np.asarray(logs["q_des"], dtype=float)
    if q_des.shape != q.shape:
        raise ReplayError(
            f"result.logs['q_des'] has shape {q_des.shape}; expected {q.shape} (one desired "
            "value per joint and sample, NaN for 'none')"
        )
    return np.where(np.isnan(q_des), q, q_des)


def _joint_axis_local(model: pin.Model, jid: int) -> np.ndarray:
    """Unit axis of a single-DOF joint in its own frame (translation axis if prismatic)."""
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    J = pin.getJointJacobian(model, data, jid, pin.ReferenceFrame.LOCAL)
    s = np.array(J[:, model.joints[jid].idx_v])
    lin, ang = s[:3], s[3:]
    axis = ang if np.linalg.norm(ang) > 1e-12 else lin
    return axis / np.linalg.norm(axis)


def _frame_with_z(origin: np.ndarray, z: np.ndarray) -> np.ndarray:
    """A homogeneous transform at ``origin`` whose z axis is the unit vector ``z``."""
    z = z / np.linalg.norm(z)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, origin
    return T


def _rot_x90() -> np.ndarray:
    """Rotation taking three.js's cylinder axis (y) onto the URDF cylinder axis (z)."""
    T = np.eye(4)
    T[1:3, 1:3] = [[0.0, -1.0], [1.0, 0.0]]
    return T


def _translate(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def _visual_geometry(obj: pin.GeometryObject) -> tuple[Any, np.ndarray]:
    """meshcat geometry and static intrinsic transform of one Pinocchio visual."""
    import coal
    import meshcat.geometry as mg

    geom = obj.geometry
    scale = np.diag([*np.asarray(obj.meshScale, dtype=float), 1.0])
    if isinstance(geom, coal.Box):
        return mg.Box((2.0 * np.asarray(geom.halfSide)).tolist()), scale
    if isinstance(geom, coal.Sphere):
        return mg.Sphere(float(geom.radius)), scale
    if isinstance(geom, coal.Cylinder | coal.Capsule):
        return mg.Cylinder(2.0 * float(geom.halfLength), float(geom.radius)), scale @ _rot_x90()
    if isinstance(geom, coal.Cone):
        cone = mg.Cylinder(2.0 * float(geom.halfLength), radiusTop=0.0,
                           radiusBottom=float(geom.radius))
        return cone, scale @ _rot_x90()
    mesh_path = str(obj.meshPath)
    suffix = Path(mesh_path).suffix.lower()
    if suffix in (".dae", ".obj") and Path(mesh_path).is_file():
        text = Path(mesh_path).read_text(encoding="utf-8", errors="replace")
        return mg.MeshGeometry(text, suffix[1:]), scale
    if suffix == ".stl" and Path(mesh_path).is_file():
        return mg.StlMeshGeometry.from_file(mesh_path), scale
    if isinstance(geom, coal.BVHModelBase) and geom.num_tris > 0:
        vertices = np.asarray(geom.vertices(), dtype=np.float32)
        faces = np.array(
            [[geom.tri_indices(i)[j] for j in range(3)] for i in range(geom.num_tris)],
            dtype=np.uint32,
        )
        # Pinocchio has already applied meshScale to the vertices it loaded
        return mg.TriangularMeshGeometry(vertices, faces), np.eye(4)
    raise ReplayError(
        f"visual '{obj.name}': geometry {type(geom).__name__} ({mesh_path!r}) cannot be "
        "drawn; expected a box, cylinder, sphere or a .dae/.obj/.stl mesh"
    )


def _geometry_model(model: RobotModel) -> pin.GeometryModel:
    dirs = [str(d) for d in model.package_dirs]
    if model.base_dir is not None:
        dirs.append(str(model.base_dir))
    try:
        return pin.buildGeomFromUrdfString(
            model.pin_model, model.to_urdf(), pin.GeometryType.VISUAL, package_dirs=dirs
        )
    except (ValueError, RuntimeError) as exc:
        raise ReplayError(
            f"the visual geometry of '{model.name}' could not be loaded: {exc} (searched "
            f"package_dirs {dirs}; package:// paths are resolved against the folder that "
            "contains the package, relative paths against model.base_dir)"
        ) from None


def _safe(name: str) -> str:
    return name.replace("/", "_") or "_"


def _framing(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre of the points' bounding box, and a camera distance that shows them all."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre = (lo + hi) / 2.0
    radius = max(float(np.max(np.linalg.norm(points - centre, axis=1))), 0.15)
    return centre, radius / math.sin(math.radians(CAMERA_FOV_DEG) / 2.0)


def _plan_replay(
    result: Any,
    model: RobotModel,
    *,
    speed: float,
    fps: float,
    contacts: Sequence[Mapping[str, Any]] | None,
    tool_frame: str | None,
    arrow_length: float,
) -> _Plan:
    """Everything to draw, computed with Pinocchio on a Data of our own."""
    speed = _positive(speed, "speed")
    fps = _positive(fps, "fps")
    arrow_length = _positive(arrow_length, "arrow_length")
    t, q = _check_result(result, model)
    specs = _contact_specs(result, model, contacts)
    forces = _contact_forces(result, t.shape[0], len(specs))
    q_des = _desired_q(result, model, q)
    pm = model.pin_model
    data = pm.createData()
    tool = tool_frame if tool_frame is not None else _default_tool_frame(pm)
    fid = _frame_id(pm, tool)

    times = _frame_times(t, fps, speed)
    q_frames = _resample_q(model, t, q, times)
    f_frames = _resample_columns(t, forces, times)

    gmodel = _geometry_model(model)
    gdata = pin.GeometryData(gmodel)
    n = times.shape[0]
    poses = np.empty((gmodel.ngeoms, n, 4, 4))
    tool_pos = np.empty((n, 3))
    joint_rot = {s["joint"]: np.empty((n, 3, 3)) for s in specs}
    joint_origins = np.empty((n, pm.njoints, 3))
    for k in range(n):
        pin.forwardKinematics(pm, data, q_frames[k])
        pin.updateFramePlacements(pm, data)
        pin.updateGeometryPlacements(pm, data, gmodel, gdata)
        for g in range(gmodel.ngeoms):
            poses[g, k] = gdata.oMg[g].homogeneous
        tool_pos[k] = data.oMf[fid].translation
        for name, rots in joint_rot.items():
            rots[k] = data.oMi[pm.getJointId(name)].rotation
        for j in range(pm.njoints):
            joint_origins[k, j] = data.oMi[j].translation

    visuals = []
    for g, obj in enumerate(gmodel.geometryObjects):
        geometry, intrinsic = _visual_geometry(obj)
        rgba = np.clip(np.asarray(obj.meshColor, dtype=float), 0.0, 1.0)
        visuals.append(_Visual(f"{g:02d}_{_safe(obj.name)}", geometry, rgba, intrinsic, poses[g]))

    # paths: forward kinematics on the samples of the result (thinned)
    stride = max(1, math.ceil(t.shape[0] / _MAX_PATH_POINTS))
    rows = np.arange(0, t.shape[0], stride)
    if rows[-1] != t.shape[0] - 1:
        rows = np.append(rows, t.shape[0] - 1)

    def tool_path(configs: np.ndarray) -> np.ndarray:
        out = np.empty((rows.shape[0], 3))
        for j, r in enumerate(rows):
            pin.forwardKinematics(pm, data, configs[r])
            out[j] = pin.updateFramePlacement(pm, data, fid).translation
        return out

    actual_path = tool_path(q)
    desired_path = None if q_des is None else tool_path(q_des)

    fmax = float(np.max(np.abs(f_frames))) if f_frames.size else 0.0
    arrow_scale = arrow_length / fmax if fmax > 0.0 else 0.0
    contact_plans = []
    for s in specs:
        jid = pm.getJointId(s["joint"])
        axis_local = _joint_axis_local(pm, jid)
        q_ref = q_frames[0].copy()
        q_ref[pm.joints[jid].idx_q] = s["d0"]
        pin.forwardKinematics(pm, data, q_ref)
        oMi = data.oMi[jid]
        normal = oMi.rotation @ axis_local
        origin = np.array(oMi.translation)
        surface_pose = _frame_with_z(origin, normal)
        # a rectangle around the tool path, in the plane's own axes
        rel = (tool_pos - origin) @ surface_pose[:3, :2]
        lo, hi = rel.min(axis=0) - 0.12, rel.max(axis=0) + 0.12
        surface_pose[:3, 3] = origin + surface_pose[:3, :2] @ ((lo + hi) / 2.0)
        size = np.maximum(hi - lo, 0.3)
        # the force on the robot opposes the joint's motion into the surface
        directions = -np.einsum("kij,j->ki", joint_rot[s["joint"]], axis_local)
        arrows = np.stack([_frame_with_z(p, d) for p, d in zip(tool_pos, directions,
                                                                 strict=True)])
        contact_plans.append(
            _Contact(
                joint=s["joint"], d0=s["d0"], k=s["k"], column=s["column"],
                surface_pose=surface_pose, surface_size=(float(size[0]), float(size[1])),
                force=f_frames[:, s["column"]], arrow_poses=arrows,
            )
        )

    points = [joint_origins.reshape(-1, 3), tool_pos, actual_path]
    if desired_path is not None:
        points.append(desired_path)
    for c in contact_plans:  # the plates' corners
        half = np.array(c.surface_size) / 2.0
        corners = np.array([[sx * half[0], sy * half[1]] for sx in (-1, 1) for sy in (-1, 1)])
        points.append(c.surface_pose[:3, 3] + corners @ c.surface_pose[:3, :2].T)
    target, distance = _framing(np.concatenate(points))
    direction = np.asarray(CAMERA_DIRECTION) / np.linalg.norm(CAMERA_DIRECTION)
    reach = float(np.max(np.linalg.norm(np.concatenate(points), axis=1)))
    return _Plan(
        frame_times=times, fps=fps, speed=speed, tool_frame=str(pm.frames[fid].name),
        visuals=visuals, contacts=contact_plans, tool_positions=tool_pos,
        desired_path=desired_path, actual_path=actual_path,
        camera_position=target + direction * distance, camera_target=target,
        arrow_scale=arrow_scale, arrow_radius=max(0.004, 0.015 * max(reach, 0.3)),
    )


# ---------------------------------------------------------------------------- drawing
def _material(rgba: Sequence[float]) -> Any:
    import meshcat.geometry as mg

    r, g, b = (round(255 * float(c)) for c in rgba[:3])
    alpha = float(rgba[3]) if len(rgba) > 3 else 1.0
    return mg.MeshPhongMaterial(color=(r << 16) | (g << 8) | b, opacity=alpha,
                                transparent=alpha < 1.0)


def _camera_local(position_world: np.ndarray) -> list[float]:
    """World (z up) to the frame of ``/Cameras/default/rotated`` (three.js, y up)."""
    x, y, z = (float(c) for c in position_world)
    return [x, z, -y]


def _arrow_parts(length: float, head: float) -> tuple[list[float], list[float], list[float]]:
    """Shaft scale, head position and head scale for an arrow of ``length``."""
    s = min(1.0, length / head) if head > 0 else 0.0
    shaft = max(length - s * head, _TINY)
    return [1.0, 1.0, shaft], [0.0, 0.0, max(length - s * head, 0.0)], [max(s, _TINY)] * 3


def _draw(vis: Any, plan: _Plan) -> None:
    """Send the scene and its animation to a ``meshcat.Visualizer``."""
    import meshcat.geometry as mg
    from meshcat.animation import Animation

    root = vis[ROOT]
    vis[CAMERA_PATH].set_property("position", _camera_local(plan.camera_position))

    for v in plan.visuals:
        node = root["robot"][v.name]
        node["shape"].set_object(v.geometry, _material(v.rgba))
        node["shape"].set_transform(v.intrinsic)
        node.set_transform(v.poses[0])

    head = 4.0 * plan.arrow_radius
    for i, c in enumerate(plan.contacts):
        node = root["contacts"][f"{i}_{_safe(c.joint)}"]
        plate = node["surface"]
        thickness = 0.005
        plate.set_object(mg.Box([*c.surface_size, thickness]),
                         _material(_SURFACE_COLOR))
        # the plate lies beyond the surface (on the side the joint moves into)
        plate.set_transform(c.surface_pose @ _translate(0.0, 0.0, thickness / 2.0))
        arrow = node["force"]
        arrow["shaft"]["body"].set_object(mg.Cylinder(1.0, plan.arrow_radius),
                                          _material(_ARROW_COLOR))
        arrow["shaft"]["body"].set_transform(_translate(0.0, 0.0, 0.5) @ _rot_x90())
        arrow["head"]["cone"].set_object(
            mg.Cylinder(head, radiusTop=0.0, radiusBottom=2.0 * plan.arrow_radius),
            _material(_ARROW_COLOR),
        )
        arrow["head"]["cone"].set_transform(_translate(0.0, 0.0, head / 2.0) @ _rot_x90())
        arrow.set_transform(c.arrow_poses[0])
        shaft, head_pos, head_scale = _arrow_parts(abs(c.force[0]) * plan.arrow_scale, head)
        arrow["shaft"].set_property("scale", shaft)
        arrow["head"].set_property("position", head_pos)
        arrow["head"].set_property("scale", head_scale)

    paths = root["tool_path"]
    if plan.desired_path is not None:
        paths["desired"].set_object(mg.Line(
            mg.PointsGeometry(plan.desired_path.T.astype(np.float32)),
            mg.LineBasicMaterial(color=_DESIRED_COLOR, linewidth=2.0),
        ))
    paths["actual"].set_object(mg.Line(
        mg.PointsGeometry(plan.actual_path.T.astype(np.float32)),
        mg.LineBasicMaterial(color=_ACTUAL_COLOR, linewidth=1.0),
    ))

    if plan.n_frames < 2:
        return
    anim = Animation(default_framerate=plan.fps)
    for k in range(plan.n_frames):
        with anim.at_frame(root, k) as frame:
            for v in plan.visuals:
                frame["robot"][v.name].set_transform(v.poses[k])
            for i, c in enumerate(plan.contacts):
                arrow = frame["contacts"][f"{i}_{_safe(c.joint)}"]["force"]
                arrow.set_transform(c.arrow_poses[k])
                shaft, head_pos, head_scale = _arrow_parts(
                    abs(c.force[k]) * plan.arrow_scale, head
                )
                arrow["shaft"].set_property("scale", "vector3", shaft)
                arrow["head"].set_property("position", "vector3", head_pos)
                arrow["head"].set_property("scale", "vector3", head_scale)
    vis.set_animation(anim, play=True, repetitions=1)


_TARGET_MARKER = "scara-pin: orbit target"


def _with_orbit_target(html: str, target: np.ndarray) -> str:
    """Add one inline script that centres the HTML viewer's orbit on ``target``.

    meshcat 0.3.2 has no command for the camera target (its orbit controls look at the
    world origin); the static page exposes the viewer as the global ``viewer``, whose
    ``controls.target`` is in three.js axes (y up) -- the frame of the default camera.
    """
    x, y, z = (float(c) for c in target)
    script = (
        f"<script>/* {_TARGET_MARKER} (meshcat 0.3.2 has no command for it) */\n"
        f"viewer.controls.target.set({x!r}, {z!r}, {-y!r}); viewer.controls.update(); "
        "viewer.set_dirty();</script>\n"
    )
    at = html.rfind("</body>")
    if at < 0:
        return html
    return html[:at] + script + html[at:]


def _write_html(path: str | os.PathLike[str], text: str) -> Path:
    return atomic_write_text(path, text)  # with the umask's permissions, ready to share


# ---------------------------------------------------------------------------- public API
def _wait_for_interrupt(server: MeshcatServer) -> None:
    """Block until Ctrl-C; raise if the server dies first."""
    try:
        while server.running:
            time.sleep(0.25)
    except KeyboardInterrupt:
        return
    code = None if server.proc is None else server.proc.returncode
    raise MeshcatServerError(f"the meshcat server exited unexpectedly (exit code {code})")


def replay(
    result: SimResult,
    model: RobotModel,
    *,
    html: str | os.PathLike[str] | None = None,
    serve: bool = False,
    speed: float = 1.0,
    fps: float = 30.0,
    contacts: Iterable[Mapping[str, Any]] | None = None,
    tool_frame: str | None = None,
    arrow_length: float = 0.3,
) -> ReplayInfo:
    """Replay a finished run in meshcat: write one HTML file and/or serve it live.

    Parameters
    ----------
    result : SimResult
        The run; ``result.joint_names`` must equal ``model.joint_names``.  Used:
        ``t``, ``q``, ``contact_force`` (one column per contact), ``logs["q_des"]`` if
        present, ``metadata["contacts"]`` if ``contacts`` is not given.
    model : RobotModel
        The robot the run was computed with (its URDF gives the visuals).
    html : path, optional
        Write a self-contained HTML file (meshcat's static export; plays in a browser
        with no server and no network), atomically.
    serve : bool, optional
        Serve the replay live on 127.0.0.1, print the URL and block until Ctrl-C.
    speed : float, optional
        Playback speed; 1 is real time, 0.5 half speed.
    fps : float, optional
        Frames per second of playback; the run is resampled to it.
    contacts : iterable of mapping, optional
        Unilateral contacts ``{"joint": "d1", "d0": 0.5, "k": 500.0}``, one per column of
        ``result.contact_force``; default ``result.metadata.get("contacts", [])``.
    tool_frame : str, optional
        Pinocchio frame of the tool (arrow origin, tool paths); default the last
        ``BODY`` frame of the model (the end of a serial chain).
    arrow_length : float, optional
        Length [m] of the force arrow at the largest contact force of the run.

    Returns
    -------
    ReplayInfo
        The HTML path, the URL, frame count, duration, tool frame, contacts, camera.

    Raises
    ------
    ReplayError
        A missing or malformed result field, a joint-name mismatch, an unknown tool
        frame or contact joint, a mesh that cannot be found, nothing to do.
    MeshcatServerError
        The meshcat server could not start or stopped answering.
    """
    if html is None and not serve:
        raise ReplayError("replay has nothing to do: give html=PATH and/or serve=True")
    plan = _plan_replay(
        result, model, speed=speed, fps=fps,
        contacts=(None if contacts is None or isinstance(contacts, Mapping)
                  else list(contacts)),
        tool_frame=tool_frame, arrow_length=arrow_length,
    )
    import zmq

    html_path: Path | None = None
    with MeshcatServer() as server:
        try:
            vis = server.visualizer()
            _draw(vis, plan)
            if html is not None:
                text = _with_orbit_target(vis.static_html(), plan.camera_target)
                html_path = _write_html(html, text)
        except zmq.ZMQError as exc:
            raise MeshcatServerError(
                f"the meshcat server stopped answering: {exc}" + server._stderr_tail()
            ) from None
        info = ReplayInfo(
            html=html_path,
            url=server.web_url if serve else None,
            n_frames=plan.n_frames,
            fps=plan.fps,
            speed=plan.speed,
            duration=plan.duration,
            tool_frame=plan.tool_frame,
            contacts=tuple(
                {"joint": c.joint, "d0": c.d0, "k": c.k, "column": c.column}
                for c in plan.contacts
            ),
            camera_position=tuple(float(x) for x in plan.camera_position),
            camera_target=tuple(float(x) for x in plan.camera_target),
            server_pid=server.pid,
        )
        if serve:
            print(f"meshcat replay at {server.web_url} (Ctrl-C to stop)", flush=True)
            _wait_for_interrupt(server)
    return info


def _robot_from_metadata(result: SimResult, source: Path) -> RobotModel:
    if result.metadata.robot is None:
        raise ReplayError(
            f"'{source}' has no metadata['robot']; expected a mapping with the URDF text "
            "('urdf'), 'name', 'package_dirs' and 'gravity'"
        )
    return result.metadata.robot.to_model()


def replay_main(
    run_dir: str | os.PathLike[str],
    *,
    html: str | os.PathLike[str] | None = None,
    serve: bool = False,
) -> Path | None:
    """Replay a run folder: load ``result.npz``, rebuild the robot, replay it.

    The robot is rebuilt from ``metadata["robot"]`` of the result: ``{"urdf": <URDF text
    actually used>, "name": ..., "package_dirs": [...], "gravity": ...}``.

    Parameters
    ----------
    run_dir : path
        A run folder containing ``result.npz``.
    html : path, optional
        HTML file to write; default ``run_dir/replay.html`` unless ``serve`` is set.
    serve : bool, optional
        Serve the replay live on 127.0.0.1 until Ctrl-C.

    Returns
    -------
    pathlib.Path or None
        The HTML file written, or None when only serving.

    Raises
    ------
    ReplayError
        No ``result.npz`` in the folder, missing robot metadata, or any error of
        :func:`replay`.
    """
    run = Path(run_dir)
    path = run / "result.npz"
    if not run.is_dir():
        raise ReplayError(f"run folder '{run}' does not exist")
    if not path.is_file():
        raise ReplayError(f"run folder '{run}' has no result.npz; expected a scara-pin run")
    result = SimResult.load(path)
    model = _robot_from_metadata(result, path)
    if html is None and not serve:
        html = run / "replay.html"
    info = replay(result, model, html=html, serve=serve)
    return info.html
