"""The full IMU kinematic solve (paper Eq. 9, after Malleson et al. 2017), batched in torch.

E = E_R + E_A + E_PP + E_PD per frame t:

- E_R: chordal orientation term, sum over valid sensors of ||R_bone(theta) - R_meas||_F^2
  (R_meas from Eq. 10).
- E_A: acceleration term over the window (t-2, t-1, t): the central second difference of
  the solved sensor-site positions, (p(t) - 2 p(t-1) + p(t-2)) / dt^2, against the measured
  acceleration at t-1 rotated to the world with gravity removed, R_iw R_m f + g (m/s^2).
  Site positions are root-relative plus a free root acceleration per frame (the root
  position, free in the paper's per-frame solve, only enters through that acceleration).
- E_PP: squared distance of the pose vector (:mod:`pose_prior`) to the PCA subspace.
- E_PD: squared excess of each PCA coefficient beyond the training range, in std units.

Unknowns per frame (66): the root's orientation (a rotation-vector increment on its current
estimate), the rotation vectors of the 20 other TC21 joints (radians) and the root
acceleration (m/s^2). Without a prior, the joints without a sensor stay at the rest pose.

Solver: Levenberg-Marquardt with analytic Jacobians (or autograd ``torch.func.vmap(jacfwd)``,
the reference), frames solved a window at a time in parallel. A first pass solves E_R +
priors for every frame from the orientation-only pose (the prior-driven joints warm-started
from the previous window's last frame); each acceleration sweep then solves the full energy
with frames t-1 and t-2 held at their latest solution: this sweep's for frames before the
window, the previous pass's inside it. ``window=1`` is the paper's causal frame-by-frame
solve; it feeds each frame's error into the next frame's prediction like a double
integrator and is unstable at useful acceleration weights (see the ablation script).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import torch
from torch.func import jacfwd, vmap

from synthcap import rotations
from synthcap.errors import ConfigError
from synthcap.imu.ideal import GRAVITY
from synthcap.imu.config import PlacementConfig
from synthcap.imu.placement import place_sensors
from synthcap.imu.readings import ImuCalibration, ImuReadings
from synthcap.motion.skeleton import Skeleton
from synthcap.solve.kinematics_torch import Tc21Body, ancestor_mask, exp_map, forward_kinematics, right_jacobian, skew
from synthcap.solve.pose_prior import POSE_DIM, PosePrior
from synthcap.solve.solved_imu import (
    IDENTITY, SENSOR_JOINTS, BoneStream, SolvedPose, orientation_local_rotations, solved_pose, usable_calibration,
    valid_orientations,
)

NUM_PARAMS = 3 + POSE_DIM + 3
ROOT_ROT, POSE, ROOT_ACC = slice(0, 3), slice(3, 3 + POSE_DIM), slice(3 + POSE_DIM, NUM_PARAMS)


@dataclass(frozen=True)
class EnergyWeights:
    """Weights of the four terms (each multiplies a sum of squares).

    ``orientation`` is per unit chordal distance squared, ``acceleration`` per (m/s^2)^2,
    ``projection`` per rad^2, ``deviation`` per std^2. Zero switches a term off.
    """

    orientation: float = 1.0
    acceleration: float = 2e-4
    projection: float = 0.3
    deviation: float = 0.1


@dataclass(frozen=True)
class SolverConfig:
    """Levenberg-Marquardt settings. ``window``: frames solved in parallel (1: the paper's
    causal per-frame solve, slow and unstable with the acceleration term on);
    ``iterations``: LM steps per frame and sweep; ``acceleration_sweeps``: passes with the
    acceleration term after the first (prior and orientation only) pass, each holding the
    previous two frames at the preceding pass's solution; ``damping``: initial LM lambda
    (scaled by the Hessian diagonal); ``jacobian``: ``analytic`` (closed form, fast) or
    ``autograd`` (``torch.func.vmap(jacfwd)``, the reference the tests compare against)."""

    weights: EnergyWeights = field(default_factory=EnergyWeights)
    window: int = 256
    iterations: int = 3
    acceleration_sweeps: int = 1
    damping: float = 1e-3
    jacobian: str = "analytic"


@dataclass(frozen=True)
class SolveProblem:
    """Everything the per-frame residual needs besides the unknowns, as float64 tensors."""

    offsets: torch.Tensor       # (21, 3) metres
    site_offsets: torch.Tensor  # (13, 3) metres, segment frame
    prior: PosePrior | None
    weights: EnergyWeights
    dt: float
    free: torch.Tensor          # (66,) 1 for unknowns that move

    def prior_tensors(self) -> tuple[torch.Tensor, ...]:
        """The prior's ``mean``, ``components``, ``std`` and ``bound`` as float64 tensors (``prior`` must be set)."""
        p = self.prior
        return tuple(torch.as_tensor(a, dtype=torch.float64) for a in (p.mean, p.components, p.std, p.bound))


def site_offsets(skeleton: Skeleton, placement: PlacementConfig | None = None) -> np.ndarray:
    """The nominal sensor sites of a skeleton: the placement without its position and orientation jitter.

    Args:
        skeleton: the performer's rig (rest pose).
        placement: the take's placement (only ``radius_m`` is used); None: the default.

    Returns:
        ``(13, 3)`` site offsets, metres, in their segment (bone) frames, ``IMU_NAMES`` order.
    """
    cfg = placement or PlacementConfig()
    nominal = PlacementConfig(radius_m=cfg.radius_m, position_jitter_m=0.0, orientation_jitter_deg=0.0)
    return place_sensors(skeleton, nominal, np.random.default_rng(0)).offsets


def _pose(x: torch.Tensor, root_ref: torch.Tensor) -> torch.Tensor:
    """Unknowns ``(..., 66)`` and the root's current orientation ``(..., 3, 3)`` -> local
    rotations ``(..., 21, 3, 3)``."""
    turns = exp_map(x[..., :63].reshape(x.shape[:-1] + (-1, 3)))  # root increment and the 20 joints
    return torch.cat([(root_ref @ turns[..., 0, :, :])[..., None, :, :], turns[..., 1:, :, :]], dim=-3)


def _kinematics(problem: SolveProblem, local: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """Root-relative joint positions ``(..., 21, 3)`` and orientations ``(..., 21, 3, 3)``,
    site positions ``(..., 13, 3)`` and bone orientations ``(..., 13, 3, 3)`` (one FK)."""
    pos, glob = forward_kinematics(problem.offsets, torch.zeros(local.shape[:-3] + (3,), dtype=local.dtype), local)
    bones = glob[..., SENSOR_JOINTS, :, :]
    return pos, glob, pos[..., SENSOR_JOINTS, :] + (bones @ problem.site_offsets[..., None])[..., 0], bones


def _sites(problem: SolveProblem, local: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Root-relative site positions ``(..., 13, 3)`` and bone orientations ``(..., 13, 3, 3)``."""
    return _kinematics(problem, local)[2:]


def _residual(problem: SolveProblem, prior: tuple[torch.Tensor, ...] | None, x: torch.Tensor, root_ref: torch.Tensor,
              meas: torch.Tensor, w_r: torch.Tensor, acc_const: torch.Tensor, w_a: torch.Tensor) -> torch.Tensor:
    """Stacked weighted residuals ``(..., R)`` of frames ``x (..., 66)`` (``w_*`` are square
    roots of the weights; works per frame under vmap and batched)."""
    return _residual_at(problem, prior, x, *_sites(problem, _pose(x, root_ref)), meas, w_r, acc_const, w_a)


def _residual_at(problem: SolveProblem, prior: tuple[torch.Tensor, ...] | None, x: torch.Tensor, sites: torch.Tensor,
                 bones: torch.Tensor, meas: torch.Tensor, w_r: torch.Tensor, acc_const: torch.Tensor,
                 w_a: torch.Tensor) -> torch.Tensor:
    """:func:`_residual` given the frames' sites and bones."""
    lead = x.shape[:-1]
    parts = [(w_r[..., None] * (bones - meas).reshape(lead + (-1, 9))).reshape(lead + (-1,))]
    acc = sites / problem.dt**2 + x[..., None, ROOT_ACC] + acc_const
    parts.append((w_a[..., None] * acc).reshape(lead + (-1,)))
    if prior is not None:
        mean, comps, std, bound = prior
        d = x[..., POSE] - mean
        coeff = d @ comps.T
        w = problem.weights
        parts.append(w.projection**0.5 * (d - coeff @ comps))
        parts.append(w.deviation**0.5 * torch.relu(coeff.abs() - bound) / std)
    return torch.cat(parts, dim=-1)


def _analytic_jacobian(problem: SolveProblem, prior: tuple[torch.Tensor, ...] | None, x: torch.Tensor,
                       root_ref: torch.Tensor, meas: torch.Tensor, w_r: torch.Tensor, acc_const: torch.Tensor,
                       w_a: torch.Tensor) -> torch.Tensor:
    """``(B, R, 66)`` Jacobian of :func:`_residual` for frames ``x (B, 66)``.

    Joint j's parameters turn its subtree about its position p_j with world angular
    increment A_j dθ, A_j = G_j J_r(θ_j) (the root's increment likewise); so dG_k = [A_j e_i]_x G_k and
    dp = (A_j e_i) x (p - p_j) for the bones and sites below j."""
    return _jacobian_at(problem, prior, x, *_kinematics(problem, _pose(x, root_ref)), w_r, w_a)


_SENSOR_ANCESTORS = ancestor_mask()[SENSOR_JOINTS]  # (13, 21)


def _jacobian_at(problem: SolveProblem, prior: tuple[torch.Tensor, ...] | None, x: torch.Tensor, pos: torch.Tensor,
                 glob: torch.Tensor, sites: torch.Tensor, bones: torch.Tensor, w_r: torch.Tensor,
                 w_a: torch.Tensor) -> torch.Tensor:
    """:func:`_analytic_jacobian` given the frames' kinematics (:func:`_kinematics`)."""
    b = x.shape[0]
    jr = right_jacobian(x[:, :63].reshape(b, 21, 3))
    axes = glob @ jr                                                  # (B, 21, 3, 3): columns A_j e_i
    anc = torch.as_tensor(_SENSOR_ANCESTORS, dtype=x.dtype)           # (13, 21)
    w_axes = skew(axes.transpose(-1, -2))                              # (B, 21, 3(i), 3, 3)
    d_rot = w_axes[:, None] @ bones[:, :, None, None]                  # (B, 13, 21, 3, 3, 3)
    d_rot = d_rot * (anc[None, :, :, None, None, None] * w_r[:, :, None, None, None, None])
    d_rot = d_rot.reshape(b, 13, 21 * 3, 9).transpose(2, 3).reshape(b, 13 * 9, 63)
    lever = sites[:, :, None, :] - pos[:, None, :, :]                  # (B, 13, 21, 3)
    d_site = torch.linalg.cross(axes.transpose(-1, -2)[:, None], lever[:, :, :, None, :].expand(-1, -1, -1, 3, -1))
    scale = anc[None, :, :, None, None] * (w_a[:, :, None, None, None] / problem.dt**2)
    d_acc = (d_site * scale).reshape(b, 13, 63, 3).transpose(2, 3).reshape(b, 39, 63)
    d_acc_root = (w_a[:, :, None, None] * torch.eye(3, dtype=x.dtype)).reshape(b, 39, 3)
    rows = [torch.cat([d_rot, torch.zeros((b, 117, 3), dtype=x.dtype)], dim=2),
            torch.cat([d_acc, d_acc_root], dim=2)]
    if prior is not None:
        mean, comps, std, bound = prior
        w = problem.weights
        zeros3 = torch.zeros((b, POSE_DIM, 3), dtype=x.dtype)
        proj = (w.projection**0.5 * (torch.eye(POSE_DIM, dtype=x.dtype) - comps.T @ comps)).expand(b, -1, -1)
        rows.append(torch.cat([zeros3, proj, zeros3], dim=2))
        coeff = (x[:, POSE] - mean) @ comps.T
        gate = (coeff.abs() > bound) * torch.sign(coeff) * w.deviation**0.5 / std
        dev = gate[:, :, None] * comps
        zk = torch.zeros((b, comps.shape[0], 3), dtype=x.dtype)
        rows.append(torch.cat([zk, dev, zk], dim=2))
    return torch.cat(rows, dim=1)


class ImuSolver:
    """Batched LM solve of Eq. 9 for one performer (a :class:`Tc21Body` and its sensor sites).

    Args:
        body: the performer's TC21 tree (offsets in metres).
        sites: ``(13, 3)`` sensor sites, metres, in their segment frames (:func:`site_offsets`).
        prior: the PCA pose prior (used when ``projection`` or ``deviation`` weigh > 0); None:
            the joints without a sensor keep the rest pose.
        config: the LM settings; None: the default :class:`SolverConfig`.

    Raises:
        ConfigError: a negative weight, no data term, an unknown Jacobian, bad window /
            iterations / sweeps / damping, or ``sites`` not a finite ``(13, 3)`` array.
    """

    def __init__(self, body: Tc21Body, sites: np.ndarray, prior: PosePrior | None = None,
                 config: SolverConfig | None = None):
        self.body = body
        self.config = config or SolverConfig()
        _check(self.config, sites)
        w = self.config.weights
        use_prior = prior is not None and (w.projection > 0 or w.deviation > 0)
        free = torch.ones(NUM_PARAMS, dtype=torch.float64)
        if not use_prior:  # unmeasured joints keep the rest pose (paper: "kept fixed")
            measured = np.zeros((len(body.offsets) - 1, 3))
            measured[SENSOR_JOINTS[SENSOR_JOINTS > 0] - 1] = 1.0
            free[POSE] = torch.as_tensor(measured.reshape(-1))
        if w.acceleration <= 0:
            free[ROOT_ACC] = 0.0
        self.problem = SolveProblem(
            torch.as_tensor(body.offsets, dtype=torch.float64), torch.as_tensor(sites, dtype=torch.float64),
            prior if use_prior else None, w, 1.0, free)
        self._prior = self.problem.prior_tensors() if use_prior else None
        self._prior_free = (free[POSE] > 0) & torch.as_tensor(np.repeat(~np.isin(np.arange(1, 21), SENSOR_JOINTS), 3))

    def _batched(self, dt: float):
        """The problem at sample period ``dt`` (s), its batched residual and Jacobian functions."""
        problem = dataclasses.replace(self.problem, dt=dt)

        def res(x, root_ref, meas, w_r, acc_const, w_a):
            return _residual(problem, self._prior, x, root_ref, meas, w_r, acc_const, w_a)

        def jac(x, root_ref, meas, w_r, acc_const, w_a):
            return _analytic_jacobian(problem, self._prior, x, root_ref, meas, w_r, acc_const, w_a)

        return problem, res, (jac if self.config.jacobian == "analytic" else vmap(jacfwd(res)))

    def _linearization(self, problem: SolveProblem, jac_fn):
        """``lin(x, root_ref, args, jacobian) -> (residual, Jacobian or None, sites)`` of
        frames ``x``: one FK for the three (the analytic Jacobian) instead of one each."""
        analytic = self.config.jacobian == "analytic"

        def lin(x, root_ref, args, jacobian: bool):
            meas, w_r, acc_const, w_a = args
            kin = _kinematics(problem, _pose(x, root_ref))
            r = _residual_at(problem, self._prior, x, *kin[2:], meas, w_r, acc_const, w_a)
            if not jacobian:
                return r, None, kin[2]
            jac = _jacobian_at(problem, self._prior, x, *kin, w_r, w_a) if analytic else jac_fn(x, root_ref, *args)
            return r, jac, kin[2]

        return lin

    def solve(self, readings: ImuReadings, calibration: ImuCalibration | None = None) -> SolvedPose:
        """Solve every IMU frame; causal, the same numbers as :meth:`stream` fed frame by frame.

        Args:
            readings: the 13 sensors' readings, ``K`` samples at ``readings.fps`` Hz.
            calibration: overrides ``readings.calibration``.

        Returns:
            The :class:`SolvedPose`, ``K`` frames, root at the rest root position (compare root-relative).

        Raises:
            SynthcapError: no calibration, or not the 13 TotalCapture sensors.
        """
        stream = self.stream(usable_calibration(readings, calibration), readings.fps)
        return solved_pose(self.body, stream.push(readings.orientation, readings.acceleration, readings.valid))

    def stream(self, calibration: ImuCalibration, fps: float) -> "SolveStream":
        """A causal solve of readings pushed to it in order (one frame or many at a time).

        Args:
            calibration: the T-pose calibration, ``(13, 4)`` ``ref`` and ``bone``.
            fps: the IMU sample rate, Hz (the acceleration term's frame period is 1 / fps).

        Returns:
            A fresh :class:`SolveStream`.
        """
        return SolveStream(self, calibration, fps)

    def _solve_window(self, x, root_ref, args, lin):
        """``iterations`` LM steps on the frames of one window (frames independent); the
        solution, its root orientation and its sites ``(B, 13, 3)``."""
        lam = torch.full((x.shape[0], 1), self.config.damping, dtype=torch.float64)
        free = self.problem.free
        r, jac, sites = lin(x, root_ref, args, True)
        for k in range(self.config.iterations):
            jac = jac * free
            hess = jac.transpose(1, 2) @ jac
            grad = (jac.transpose(1, 2) @ r[..., None])[..., 0]
            diag = torch.diagonal(hess, dim1=1, dim2=2)
            trial = x - torch.linalg.solve(hess + torch.diag_embed(lam * (diag + 1e-6)), grad)
            # The root increment folded into the trial's root orientation (exp(0) = I): the
            # trial's residual bit for bit, and the frame the next Jacobian is taken in.
            trial_ref = root_ref @ exp_map(trial[:, ROOT_ROT])
            trial = torch.cat([torch.zeros_like(trial[:, ROOT_ROT]), trial[:, 3:]], dim=1)
            last = k == self.config.iterations - 1
            r_trial, jac_trial, sites_trial = lin(trial, trial_ref, args, not last)
            better = (r_trial**2).sum(1) < (r**2).sum(1)
            x = torch.where(better[:, None], trial, x)
            root_ref = torch.where(better[:, None, None], trial_ref, root_ref)
            r = torch.where(better[:, None], r_trial, r)
            sites = torch.where(better[:, None, None], sites_trial, sites)
            if not last:
                jac = torch.where(better[:, None, None], jac_trial, jac)
            lam = torch.where(better[:, None], lam * 0.3, lam * 10.0)
        return x, root_ref, sites


class SolveStream:
    """The state of :meth:`ImuSolver.solve` between frames, so that frames pushed one at a
    time give the numbers of the whole take pushed at once (made by :meth:`ImuSolver.stream`).

    Per window of ``config.window`` frames (starting at a multiple of it), frame t is solved
    by the first pass (E_R + priors, prior-driven joints warm-started from the first pass of
    the frame before the window) and then each acceleration sweep k with frames t-1, t-2
    at their sweep k-1 solution inside the window and their sweep k solution before it. A
    frame depends on earlier frames only, so pushing any chunk within a window is exact.

    Args:
        solver: the solver.
        calibration: the T-pose calibration, ``(13, 4)`` wxyz ``ref`` and ``bone``.
        fps: the IMU sample rate, Hz.
    """

    def __init__(self, solver: ImuSolver, calibration: ImuCalibration, fps: float):
        self.solver = solver
        self.bones = BoneStream(calibration)
        self.problem, _, jac = solver._batched(1.0 / fps)
        self._lin = solver._linearization(self.problem, jac)
        w = solver.config.weights
        self.sweeps = 1 + (solver.config.acceleration_sweeps if w.acceleration > 0 else 0)
        self.frame = 0
        self._warm: torch.Tensor | None = None     # first-pass POSE of the frame before this window
        self._last_first: torch.Tensor | None = None
        self._sites = [torch.zeros((0, 13, 3), dtype=torch.float64) for _ in range(self.sweeps)]
        self._acc = np.zeros((1, 13, 3))           # measured world acceleration of the last frame
        self._acc_ok = np.zeros((1, 13), bool)
        self._ref = np.where(np.isfinite(calibration.ref), calibration.ref, IDENTITY)

    def push(self, orientation: np.ndarray, acceleration: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """Solve the next ``K`` frames.

        Args:
            orientation: ``(K, 13, 4)`` wxyz sensor -> IMU world (as :class:`ImuReadings`).
            acceleration: ``(K, 13, 3)`` specific force, m/s^2, sensor frame, gravity included.
            valid: ``(K, 13)`` bool valid flags.

        Returns:
            ``(K, 21, 4)`` wxyz local rotations of the solved TC21 pose (joint -> TC21 parent; the
            root's: root -> world), canonical (w >= 0).
        """
        window, out, i = self.solver.config.window, [], 0
        while i < len(orientation):
            j = min(len(orientation), i + window - self.frame % window)
            out.append(self._chunk(orientation[i:j], acceleration[i:j], valid[i:j]))
            i = j
        return np.concatenate(out) if out else np.zeros((0, 21, 4))

    def _measurements(self, orientation, acceleration, valid):
        """Tensors of one chunk: measured bone matrices, E_R weights, measured accelerations
        of frame t-1 (world, gravity removed) and their E_A weights; the initial pose."""
        bones, usable = self.bones.push(np.asarray(orientation, np.float64), np.asarray(valid, bool))
        ok = usable & np.all(np.isfinite(acceleration), axis=-1)
        q = np.where(ok[..., None], orientation, IDENTITY)
        f = np.where(ok[..., None], acceleration, 0.0)
        acc = np.where(ok[..., None], rotations.rotate(rotations.multiply(self._ref, q), f) + GRAVITY, 0.0)
        prev = np.concatenate([self._acc, acc])[:-1]
        frames = self.frame + np.arange(len(acc))
        prev_ok = np.concatenate([self._acc_ok, ok])[:-1] & (frames >= 2)[:, None]
        self._acc, self._acc_ok = acc[-1:], ok[-1:]
        w = self.solver.config.weights
        data = (torch.as_tensor(rotations.to_matrix(bones)),
                torch.as_tensor(usable * w.orientation**0.5, dtype=torch.float64),
                torch.as_tensor(prev), torch.as_tensor(prev_ok * w.acceleration**0.5, dtype=torch.float64))
        return data, orientation_local_rotations(bones)

    def _before(self, sweep: int, start: int) -> torch.Tensor:
        """``(2, 13, 3)`` sites of frames t0-2, t0-1 (t0 = this chunk's first frame) for
        acceleration sweep ``sweep``: the previous sweep's inside the window, this sweep's
        before it (zeros before the take, where E_A is masked)."""
        rows = []
        for back in (2, 1):
            j = self.frame - back
            hist = self._sites[sweep - 1] if j >= start else self._sites[sweep]
            rows.append(hist[len(hist) - back] if j >= 0 else torch.zeros((13, 3), dtype=torch.float64))
        return torch.stack(rows)

    def _chunk(self, orientation, acceleration, valid) -> np.ndarray:
        (meas, w_r, a_meas, w_a), init = self._measurements(orientation, acceleration, valid)
        n, solver, problem = len(init), self.solver, self.problem
        start = self.frame - self.frame % solver.config.window
        if self.frame == start and start > 0:
            self._warm = self._last_first
        x = torch.zeros((n, NUM_PARAMS), dtype=torch.float64)
        x[:, POSE] = torch.as_tensor(rotations.to_axis_angle(init[:, 1:]).reshape(n, -1))
        root_ref = torch.as_tensor(rotations.to_matrix(init[:, 0]))
        if start > 0:
            x[:, POSE] = torch.where(solver._prior_free, self._warm, x[:, POSE])
        zero = torch.zeros_like(a_meas)
        x, root_ref, first = solver._solve_window(x, root_ref, (meas, w_r, zero - a_meas, 0.0 * w_a), self._lin)
        self._last_first = x[-1, POSE].clone()
        sites = [first]
        for sweep in range(1, self.sweeps):
            seq = torch.cat([self._before(sweep, start), sites[-1]])
            acc_const = (-2.0 * seq[1:-1] + seq[:-2]) / problem.dt**2
            x, root_ref, solved = solver._solve_window(x, root_ref, (meas, w_r, acc_const - a_meas, w_a), self._lin)
            sites.append(solved)
        self._sites = [torch.cat([h, s])[-2:] for h, s in zip(self._sites, sites)]
        self.frame += n
        local = np.concatenate([rotations.from_matrix(root_ref.numpy())[:, None],
                                rotations.from_axis_angle(x[:, POSE].reshape(n, -1, 3).numpy())], axis=1)
        return rotations.canonical(local)


def _check(config: SolverConfig, sites: np.ndarray) -> None:
    """ConfigError naming the bad setting."""
    w = config.weights
    if min(w.orientation, w.acceleration, w.projection, w.deviation) < 0 or w.orientation == 0 and w.acceleration == 0:
        raise ConfigError(f"solver weights must be >= 0 with a data term on, got {w}")
    if config.jacobian not in ("analytic", "autograd"):
        raise ConfigError(f"solver jacobian must be 'analytic' or 'autograd', got {config.jacobian!r}")
    if config.window < 1 or config.iterations < 1 or config.acceleration_sweeps < 0 or config.damping <= 0:
        raise ConfigError(f"solver needs window >= 1, iterations >= 1, acceleration_sweeps >= 0, damping > 0: {config}")
    if np.shape(sites) != (13, 3) or not np.all(np.isfinite(sites)):
        raise ConfigError(f"sensor sites must be a finite (13, 3) array in metres, got shape {np.shape(sites)}")


def world_accelerations(readings: ImuReadings, calibration: ImuCalibration | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Measured site accelerations in the world with gravity removed (R_iw R_m f + g).

    Args:
        readings: the 13 sensors' readings, ``K`` samples.
        calibration: overrides ``readings.calibration``.

    Returns:
        ``(acc, ok)``: ``(K, 13, 3)`` m/s^2, world frame (Z-up), zero where not usable, and the
        ``(K, 13)`` bool mask (usable orientation and finite acceleration).

    Raises:
        SynthcapError: no calibration, or not the 13 TotalCapture sensors.
    """
    calib = usable_calibration(readings, calibration)
    ok = valid_orientations(readings, calib) & np.all(np.isfinite(readings.acceleration), axis=-1)
    q = np.where(ok[..., None], readings.orientation, np.array([1.0, 0.0, 0.0, 0.0]))
    f = np.where(ok[..., None], readings.acceleration, 0.0)
    ref = np.where(np.isfinite(calib.ref), calib.ref, np.array([1.0, 0.0, 0.0, 0.0]))
    acc = rotations.rotate(rotations.multiply(ref, q), f) + GRAVITY
    return np.where(ok[..., None], acc, 0.0), ok
