"""VTK's unstructured-grid volume mappers on the same scene: the peers.

Same mesh, camera (parallel, or perspective: ``ParallelProjectionOff`` with
the view's angle, eye, focal point, view-up and near plane), transfer function
(every LUT node as a colour and an opacity point, ``ScalarOpacityUnitDistance =
unit_distance``), image size and background, rendered offscreen (EGL) by
``zsweep``, ``raycast`` (Bunyk, with its pre-integration, ``raycast-linear`` and
``raycast-partial`` integrators) and ``projected-tetrahedra``. Each runs in a
subprocess with a timeout: a crash or a timeout is a result
(:attr:`PeerResult.status`). Set-up and findings: ``docs/quality.md`` (VTK peers).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field as dc_field

import numpy as np

from ..constants import DEFAULT_BACKGROUND, DEFAULT_IMAGE_SIZE, LUT_SIZE, PEER_TIMEOUT
from ..errors import RenderError

__all__ = ["PEERS", "PeerResult", "render_peer", "render_peers"]

#: The peers, in the order reports list them.
PEERS = ("zsweep", "raycast", "raycast-linear", "raycast-partial", "projected-tetrahedra")


@dataclass(frozen=True)
class PeerResult:
    """One VTK mapper's image of a scene, or why there is none.

    Attributes
    ----------
    name : str
        One of :data:`PEERS`.
    status : str
        ``"ok"``, ``"crashed"`` (killed by a signal, e.g. SIGSEGV), ``"timeout"``
        or ``"error"``.
    image : (h, w, 3) float64 or None
        sRGB-encoded values in [0, 1] over the background (VTK's 8-bit read-back).
    seconds : dict
        ``first`` (first frame, includes VTK's set-up), ``median`` (of the
        repeated frames), ``frames`` (all repeated frames).
    message : str
        Signal name, error text or the tail of the peer's stderr.
    returncode : int or None
    """

    name: str
    status: str
    image: np.ndarray | None = None
    seconds: dict = dc_field(default_factory=dict)
    message: str = ""
    returncode: int | None = None

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def to_dict(self) -> dict:
        return {"name": self.name, "status": self.status, "seconds": self.seconds,
                "message": self.message, "returncode": self.returncode}


def _job_arrays(mesh, view, tf, size, field, background, lut_size, repeat, peer):
    name = mesh.field_name(field) if mesh.fields else None
    scalar = np.asarray(mesh.fields[name] if name else np.zeros(mesh.n_points), np.float64)
    if tf.range is None:
        tf = tf.with_range(float(scalar.min()), float(scalar.max()))
    lut = np.asarray(tf.lut(lut_size), np.float64)
    lo, hi = tf.range
    nodes = np.linspace(lo, hi, len(lut)) if hi > lo else np.full(len(lut), lo)
    amax = float(lut[:, 3].max())
    scale = amax if amax > 1.0 else 1.0
    distance = 4.0 * float(np.linalg.norm(mesh.bounds[:, 1] - mesh.bounds[:, 0])) + 1.0
    if view.perspective:  # the eye itself, the view's angle and near plane
        distance = view.distance
    return dict(points=np.asarray(mesh.points, np.float64),
                tets=np.asarray(mesh.tets, np.int64), scalar=scalar, nodes=nodes,
                rgb=lut[:, :3], opacity=lut[:, 3] / scale,
                unit_distance=np.float64(tf.unit_distance / scale),
                focal=view.focal_point, position=view.camera_position(distance),
                view_up=view.view_up, parallel_scale=np.float64(view.parallel_scale),
                perspective=np.bool_(view.perspective), view_angle=np.float64(view.view_angle),
                near=np.float64(view.near_distance),
                size=np.asarray(size, np.int64), background=np.asarray(background, np.float64),
                repeat=np.int64(repeat), peer=np.array(peer))


def render_peer(mesh, view, tf, peer, size=DEFAULT_IMAGE_SIZE, *, field=None,
                background=DEFAULT_BACKGROUND, timeout=PEER_TIMEOUT, repeat=1,
                lut_size=LUT_SIZE) -> PeerResult:
    """Render the scene with one VTK mapper in a subprocess.

    Parameters
    ----------
    mesh, view, tf, size, field, background, lut_size
        As :func:`slicer.renderers.reference.render_reference`'s.
    peer : str
        One of :data:`PEERS`.
    timeout : float
        Seconds before the subprocess is killed (status ``"timeout"``).
    repeat : int
        Frames timed after the first.

    Returns
    -------
    PeerResult
    """
    if peer not in PEERS:
        raise RenderError(f"unknown peer {peer!r}; choose from {', '.join(PEERS)}")
    w, h = (int(x) for x in size)
    job = _job_arrays(mesh, view, tf, (w, h), field, background, lut_size, repeat, peer)
    with tempfile.TemporaryDirectory(prefix="slicer-peer-") as tmp:
        job_path = os.path.join(tmp, "job.npz")
        out_path = os.path.join(tmp, "out.npz")
        np.savez(job_path, **job)
        env = dict(os.environ, VTK_DEFAULT_OPENGL_WINDOW="vtkEGLRenderWindow")
        t0 = time.perf_counter()
        try:
            proc = subprocess.run([sys.executable, "-m", "slicer.renderers.peers", job_path, out_path],
                                  capture_output=True, text=True, timeout=timeout, env=env)
        except subprocess.TimeoutExpired:
            return PeerResult(peer, "timeout", message=f"no image after {timeout:.0f} s",
                              seconds={"wall": time.perf_counter() - t0})
        tail = (proc.stderr or "").strip().splitlines()[-3:]
        if proc.returncode < 0:
            try:
                sig = signal.Signals(-proc.returncode).name
            except ValueError:
                sig = f"signal {-proc.returncode}"
            return PeerResult(peer, "crashed", message=sig, returncode=proc.returncode,
                              seconds={"wall": time.perf_counter() - t0})
        if proc.returncode != 0 or not os.path.exists(out_path):
            return PeerResult(peer, "error", message=" | ".join(tail),
                              returncode=proc.returncode)
        with np.load(out_path) as out:
            image = out["image"].astype(np.float64) / 255.0
            frames = [float(x) for x in out["frames"]]
            first = float(out["first"])
    sec = {"first": first, "median": float(np.median(frames)) if frames else first,
           "frames": frames}
    return PeerResult(peer, "ok", image, sec, " | ".join(tail), 0)


def render_peers(mesh, view, tf, size=DEFAULT_IMAGE_SIZE, *, peers=PEERS, **kwargs) -> dict:
    """:func:`render_peer` for each of ``peers``; returns ``{name: PeerResult}``."""
    return {p: render_peer(mesh, view, tf, p, size, **kwargs) for p in peers}


# --------------------------------------------------------------- the worker
def _mapper(vtk, peer):
    if peer == "zsweep":
        return vtk.vtkUnstructuredGridVolumeZSweepMapper()
    if peer == "projected-tetrahedra":
        return vtk.vtkProjectedTetrahedraMapper()
    m = vtk.vtkUnstructuredGridVolumeRayCastMapper()
    if peer == "raycast-linear":
        m.SetRayIntegrator(vtk.vtkUnstructuredGridLinearRayIntegrator())
    elif peer == "raycast-partial":
        m.SetRayIntegrator(vtk.vtkUnstructuredGridPartialPreIntegration())
    return m


def _worker(job_path, out_path):  # pragma: no cover - runs in the subprocess
    import vtk
    from vtk.util import numpy_support as ns

    job = np.load(job_path)
    peer = str(job["peer"])
    pts = vtk.vtkPoints()
    pts.SetData(ns.numpy_to_vtk(np.ascontiguousarray(job["points"]), deep=True))
    tets = job["tets"]
    cells = vtk.vtkCellArray()
    offsets = np.arange(0, 4 * len(tets) + 1, 4, dtype=np.int64)
    cells.SetData(ns.numpy_to_vtkIdTypeArray(offsets, deep=True),
                  ns.numpy_to_vtkIdTypeArray(np.ascontiguousarray(tets.ravel()), deep=True))
    grid = vtk.vtkUnstructuredGrid()
    grid.SetPoints(pts)
    grid.SetCells(vtk.VTK_TETRA, cells)
    sc = ns.numpy_to_vtk(np.ascontiguousarray(job["scalar"]), deep=True)
    sc.SetName("scalar")
    grid.GetPointData().SetScalars(sc)

    ctf = vtk.vtkColorTransferFunction()
    ctf.SetColorSpaceToRGB()
    otf = vtk.vtkPiecewiseFunction()
    nodes, rgb, op = job["nodes"], job["rgb"], job["opacity"]
    if nodes[-1] > nodes[0]:
        for x, c, a in zip(nodes, rgb, op):
            ctf.AddRGBPoint(float(x), *map(float, c))
            otf.AddPoint(float(x), float(a))
    else:
        mid = len(nodes) // 2
        ctf.AddRGBPoint(float(nodes[0]), *map(float, rgb[mid]))
        otf.AddPoint(float(nodes[0]), float(op[mid]))
    prop = vtk.vtkVolumeProperty()
    prop.SetColor(ctf)
    prop.SetScalarOpacity(otf)
    prop.SetScalarOpacityUnitDistance(float(job["unit_distance"]))
    prop.SetInterpolationTypeToLinear()
    prop.ShadeOff()

    mapper = _mapper(vtk, peer)
    mapper.SetInputData(grid)
    volume = vtk.vtkVolume()
    volume.SetMapper(mapper)
    volume.SetProperty(prop)
    ren = vtk.vtkRenderer()
    ren.SetBackground(*map(float, job["background"]))
    ren.AddVolume(volume)
    cam = ren.GetActiveCamera()
    perspective = bool(job["perspective"]) if "perspective" in job else False
    if perspective:
        cam.ParallelProjectionOff()
        cam.SetViewAngle(float(job["view_angle"]))
    else:
        cam.ParallelProjectionOn()
    cam.SetFocalPoint(*map(float, job["focal"]))
    cam.SetPosition(*map(float, job["position"]))
    cam.SetViewUp(*map(float, job["view_up"]))
    cam.SetParallelScale(float(job["parallel_scale"]))
    ren.ResetCameraClippingRange()
    if perspective:  # the view's near plane (the far one as VTK found it)
        cam.SetClippingRange(float(job["near"]), cam.GetClippingRange()[1])
    w, h = (int(x) for x in job["size"])
    win = vtk.vtkRenderWindow()
    win.SetOffScreenRendering(1)
    win.SetSize(w, h)
    win.AddRenderer(ren)
    t = time.perf_counter()
    win.Render()
    first = time.perf_counter() - t
    frames = []
    for _ in range(int(job["repeat"])):
        volume.Modified()
        t = time.perf_counter()
        win.Render()
        frames.append(time.perf_counter() - t)
    grab = vtk.vtkWindowToImageFilter()
    grab.SetInput(win)
    grab.SetInputBufferTypeToRGB()
    grab.ReadFrontBufferOff()
    grab.Update()
    img = ns.vtk_to_numpy(grab.GetOutput().GetPointData().GetScalars()).reshape(h, w, 3)
    np.savez(out_path, image=np.ascontiguousarray(img[::-1]), first=first,
             frames=np.asarray(frames))


if __name__ == "__main__":  # pragma: no cover
    _worker(sys.argv[1], sys.argv[2])
