"""The readable NumPy formulation of the compiled methods: the test oracle.

This is the code the methods ran before their iterations were compiled (numba), kept
here, and only here, so that tests can check that the compiled kernels give the same
iterates: the stack's e and J from Pinocchio's frame calls and ``pin.log3``, the Python
driver loop with its limit policy, the damped step with LAPACK ``dposv``, the zeta schedule,
the multiplier with its rotation composition, and the damped recursive null-space
projections with SciPy. :func:`oracle_solve` runs a method's default (or given) parameters.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.linalg import LinAlgError, cho_factor, cho_solve, lstsq, svd
from scipy.linalg.lapack import dposv

from ikbench.methods import parse_method_spec
from ikbench.problems import Problem, Result, Robot, Status

TWO_PI = 2.0 * math.pi
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
RANK_RCOND = 1e-10
PROJECTOR_COLUMN_ORDER = 1  # -1: reversed, a rounding-level change (the tests)


class OracleStack:
    """Preallocated e(q), J(q) and per-row springs for all targets of a problem.

    Rows are ordered target by target; a full-pose target has 6 rows (position, then the
    angle-axis orientation error), a position-only target 3. Positions are in the robot's
    length unit, orientations in rad; J maps joint velocities to the world-frame linear
    velocity of the frame origin and the world-frame angular velocity (Pinocchio's
    ``LOCAL_WORLD_ALIGNED``), as in Eq. 3.

    Attributes:
        e: Error vector e(q), shape (m,).
        J: Jacobian, shape (m, n).
        spring: Diagonal of K (Eq. 12 / A9), shape (m,).
        row_level: Priority level of each row, shape (m,).
        target_level: Priority level of each target.
    """

    def __init__(self, problem: Problem) -> None:
        robot = problem.robot
        self.model = robot.model
        self.data = self.model.createData()
        self.n_levels = problem.n_levels
        self.targets = problem.targets
        self.frame_ids = [robot.frame_id(t.frame) for t in problem.targets]
        self.row_start: list[int] = []
        springs: list[float] = []
        levels: list[int] = []
        start = 0
        for t in problem.targets:
            self.row_start.append(start)
            springs += [t.kf] * 3 + ([t.km] * 3 if t.has_orientation else [])
            levels += [t.level] * t.n_rows
            start += t.n_rows
        self.n_rows = start
        self.spring = np.array(springs)
        self.row_level = np.array(levels, dtype=np.intp)
        self.target_level = np.array([t.level for t in problem.targets], dtype=np.intp)
        self.e = np.zeros(self.n_rows)
        self.J = np.zeros((self.n_rows, self.model.nv))
        self._squared = np.zeros(self.n_rows)
        # 1/2 K per row and level, so that level energies are one matrix-vector product.
        self._half_spring_by_level = np.zeros((self.n_rows, self.n_levels))
        self._half_spring_by_level[np.arange(self.n_rows), self.row_level] = 0.5 * self.spring
        # 0/1 matrices summing the squared error rows of each target: position and rotation.
        self._position_rows = np.zeros((self.n_rows, len(problem.targets)))
        self._rotation_rows = np.zeros((self.n_rows, len(problem.targets)))
        for i, (s, t) in enumerate(zip(self.row_start, problem.targets, strict=True)):
            self._position_rows[s : s + 3, i] = 1.0
            self._rotation_rows[s + 3 : s + t.n_rows, i] = 1.0
        self.stopping = problem.stopping
        self._rule_targets = np.isin(self.target_level, problem.stopping.levels)
        self._plan = []
        for i, (fid, s, t) in enumerate(
            zip(self.frame_ids, self.row_start, problem.targets, strict=True)
        ):
            rows = t.n_rows
            rotation_rows = self.e[s + 3 : s + 6] if t.has_orientation else None
            self._plan.append(
                (
                    i,
                    fid,
                    self.e[s : s + 3],
                    rotation_rows,
                    self.J[s : s + rows],
                    rows,
                    t.position,
                    t.rotation,
                )
            )
        self.frame_rotations = [np.eye(3) for _ in problem.targets]

    def update(self, q: np.ndarray) -> None:
        """Recompute e and J at ``q`` (forward kinematics + joint Jacobians, once)."""
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        for i, fid, e_position, e_rotation, jacobian, rows, position, rotation in self._plan:
            placement = pin.updateFramePlacement(model, data, fid)
            np.subtract(position, placement.translation, out=e_position)
            frame_jacobian = pin.getFrameJacobian(model, data, fid, _LWA)
            if e_rotation is None:
                jacobian[...] = frame_jacobian[:rows]
            else:
                jacobian[...] = frame_jacobian
                frame_rotation = placement.rotation
                self.frame_rotations[i] = frame_rotation
                e_rotation[...] = pin.log3(np.dot(rotation, frame_rotation.T))

    def level_energy(self) -> np.ndarray:
        """Spring energy of each level, V_l = 1/2 sum K e^2 over the level's rows (Eq. 20).

        Unscaled springs. A method that scales level l's springs by s_l has energy
        ``sum_l s_l V_l`` (the scaling is per level, so it factors out).
        """
        np.multiply(self.e, self.e, out=self._squared)
        return np.dot(self._squared, self._half_spring_by_level)

    def target_errors(self) -> tuple[np.ndarray, np.ndarray]:
        """Position error norm (length unit) and orientation error angle (rad) per target."""
        np.multiply(self.e, self.e, out=self._squared)
        position = np.sqrt(np.dot(self._squared, self._position_rows))
        return position, np.sqrt(np.dot(self._squared, self._rotation_rows))

    def stopping_met(self, level_energy: np.ndarray) -> bool:
        """Whether the problem's stopping rule holds at the last update (level energies given)."""
        rule = self.stopping
        if not rule.needs_target_errors:
            return rule.is_met(level_energy)
        position, orientation = self.target_errors()
        targets = self._rule_targets
        return rule.is_met(level_energy, position[targets], orientation[targets])


class LimitPolicy:
    """Section 6.2 on the robot's bounded joints, after every update: a joint that passes its
    limit is set to the limit and its Jacobian column is zeroed on the next step; a joint
    whose policy is ``wrap`` (a range of at least 2 pi) wraps modulo 2 pi into its range
    instead, and keeps its column.

    On a vector space with only clamped joints this works on whole vectors (q and step
    indices coincide), as fast as a plain ``np.clip``.
    """

    def __init__(self, robot: Robot) -> None:
        b = robot.bounds
        self.whole = robot.is_vector_space and not b.wrap.any()
        if self.whole:
            self.lower, self.upper = robot.lower_limits, robot.upper_limits
            self.clamped = np.zeros(robot.nq, dtype=bool)
            return
        self.q_index, self.v_index, self.wrap = b.q_index, b.v_index, b.wrap
        self.lower, self.upper = b.lower, b.upper
        self.clamped = np.zeros(b.q_index.size, dtype=bool)

    def zero_clamped_columns(self, jacobian: np.ndarray) -> None:
        """Zero the columns of the joints clamped at the last update."""
        if self.clamped.any():
            jacobian[:, self.clamped if self.whole else self.v_index[self.clamped]] = 0.0

    def apply(self, q: np.ndarray) -> None:
        """Bring q back within the limits, in place."""
        if self.whole:
            np.logical_or(q < self.lower, q > self.upper, out=self.clamped)
            np.clip(q, self.lower, self.upper, out=q)
            return
        values = q[self.q_index]
        outside = (values < self.lower) | (values > self.upper)
        wrapping = outside & self.wrap
        values[wrapping] = self.lower[wrapping] + np.mod(
            values[wrapping] - self.lower[wrapping], TWO_PI
        )
        np.logical_and(outside, ~self.wrap, out=self.clamped)
        q[self.q_index] = np.clip(values, self.lower, self.upper)


def iterate(
    problem: Problem,
    step: Any,
    *,
    stack: OracleStack | None = None,
    clamp_to_limits: bool = True,
    info: dict[str, Any] | None = None,
    record_iterates: bool = False,
) -> Result:
    """Run the common iteration loop under the problem's stopping rule.

    At each k: one Pinocchio pass at q_k, unscaled level energies into the trace, then stop
    if the rule holds (``converged``), if k reached the cap (``max_iter``) or if the energy is
    not finite (``diverged``); otherwise ``q_{k+1} = q_k + step(q_k, stack, level_energy, k)``.

    The update is ``q + dq`` on a vector space and ``pin.integrate(model, q, dq)`` otherwise
    (continuous joints, a free flyer). Joint limits, when ``clamp_to_limits`` and the robot
    has them: :class:`LimitPolicy` (clamp and zero the column, or wrap).

    Returns:
        A :class:`Result` whose ``iterations`` is the number of updates applied; with
        ``record_iterates``, ``info["iterates"]`` holds q_0 ... q_K (rad), shape (K + 1, nq).
    """
    stack = stack or OracleStack(problem)
    iterates: list[np.ndarray] = []
    robot = problem.robot
    max_iter = problem.max_iter
    q = np.array(problem.q0, dtype=float)
    trace = np.empty((max_iter + 1, problem.n_levels))
    limits = LimitPolicy(robot) if clamp_to_limits and robot.has_limits else None
    model, vector_space = robot.model, robot.is_vector_space
    status = Status.MAX_ITER
    k = 0
    # A non-finite q after an update shows up as a non-finite energy at the next evaluation,
    # which every update is followed by, so q itself is not checked.
    for k in range(max_iter + 1):
        if record_iterates:
            iterates.append(q.copy())
        stack.update(q)
        energy = stack.level_energy()
        trace[k] = energy
        if not math.isfinite(sum(energy.tolist())):
            status = Status.DIVERGED
            break
        if stack.stopping_met(energy):
            status = Status.CONVERGED
            break
        if k == max_iter:
            break
        if limits is not None:
            limits.zero_clamped_columns(stack.J)
        if vector_space:
            q += step(q, stack, energy, k)
        else:
            q = pin.integrate(model, q, step(q, stack, energy, k))
        if limits is not None:
            limits.apply(q)
    info = info if info is not None else {}
    if record_iterates:
        info["iterates"] = np.array(iterates)
    return Result(
        q=q,
        status=status,
        iterations=k,
        level_energy_trace=trace[: k + 1].copy(),
        info=info,
    )


class DampedSpringStep:
    """One step of Eq. 26-27 for given row springs, with preallocated work arrays.

    ``delta_q = D^{-1} J^T K e`` with ``D = J^T K J + (V / 2 + delta) I``, where K is the
    diagonal ``spring`` and V the energy the caller passes (Eq. 20 with that K), solved with
    a Cholesky factorization (LAPACK ``dposv``).

    Args:
        stack: The problem's task stack (sets the sizes).
        delta: The damping constant delta, energy unit.
    """

    def __init__(self, stack: OracleStack, delta: float) -> None:
        n_rows, n_joints = stack.J.shape
        self.delta = delta
        self._kj = np.empty((n_rows, n_joints))
        self._d = np.empty((n_joints, n_joints))
        self._tau = np.empty(n_joints)
        self._diagonal = self._d.reshape(-1)[:: n_joints + 1]

    def __call__(
        self, J: np.ndarray, spring_column: np.ndarray, e: np.ndarray, energy: float
    ) -> np.ndarray:
        """Delta q for Jacobian J (m x n), springs as an (m, 1) column, error e, energy V."""
        kj = np.multiply(J, spring_column, out=self._kj)  # K J
        np.dot(J.T, kj, out=self._d)  # J^T K J
        self._diagonal += 0.5 * energy + self.delta
        np.dot(e, kj, out=self._tau)  # tau = J^T K e (Eq. 10)
        _, delta_q, info = dposv(self._d, self._tau, overwrite_a=1)
        if info != 0:
            raise ArithmeticError(f"Cholesky of D_k failed (LAPACK info={info})")
        return delta_q


def next_zeta(
    zeta: float,
    energy: float,
    previous_energy: float | None,
    zeta0: float,
    decrement: float,
    ratio: float,
) -> float:
    """Eq. 34: shrink zeta by ``decrement * zeta0`` when the energy fell by less than 1 - ratio."""
    if previous_energy is not None and energy >= ratio * previous_energy:
        return max(zeta - decrement * zeta0, 0.0)
    return zeta


def initial_zeta(zeta0: float, n_levels: int, scaling: str) -> float:
    """Start of the schedule variable: zeta_0, or (L - 1) zeta_0 for ``sequential``."""
    return zeta0 * max(1, n_levels - 1) if scaling == "sequential" else zeta0


def level_scales(
    zeta: float, n_levels: int, scaling: str, out: np.ndarray, zeta0: float = 1.0
) -> np.ndarray:
    """Spring scale of each level under ``scaling`` (see the module docstring); top = 1."""
    out[0] = 1.0
    for level in range(1, n_levels):
        if scaling == "uniform":
            out[level] = zeta
        elif scaling == "geometric":
            out[level] = zeta**level
        else:
            out[level] = min(max(zeta - (level - 1) * zeta0, 0.0), zeta0)
    return out


class ZetaStep:
    """The step of Eq. 26-27 with K_k of Eq. 33, and the state of Eq. 34.

    Attributes:
        zeta: The schedule variable zeta_k.
        previous_energy: The scaled energy V_{k-1} of the last step (None before the first).
        scales: Spring scale of each level at zeta_k.
        zeta_trace: zeta_k of every step taken.
    """

    def __init__(self, problem: Problem, stack: OracleStack, params: dict, delta: float) -> None:
        self.zeta0 = float(params["zeta0"])
        self.decrement = float(params["decrement"])
        self.ratio = float(params["ratio"])
        self.scaling = params["level_scaling"]
        self.n_levels = problem.n_levels
        self.damped_step = DampedSpringStep(stack, delta)
        self.zeta = initial_zeta(self.zeta0, self.n_levels, self.scaling)
        self.previous_energy: float | None = None
        self.scales = level_scales(
            self.zeta, self.n_levels, self.scaling, np.ones(self.n_levels), self.zeta0
        )
        self.scaled_spring = (stack.spring * self.scales[stack.row_level])[:, None]
        self.zeta_trace: list[float] = []

    def __call__(
        self, q: np.ndarray, stack: OracleStack, level_energy: np.ndarray, k: int
    ) -> np.ndarray:
        zeta = self.zeta
        self.zeta_trace.append(zeta)
        energy = float(np.dot(level_energy, self.scales))  # V_k with K_k (Eq. 20, 33)
        delta_q = self.damped_step(stack.J, self.scaled_spring, stack.e, energy)
        new_zeta = next_zeta(
            zeta, energy, self.previous_energy, self.zeta0, self.decrement, self.ratio
        )
        if new_zeta != zeta:
            level_scales(new_zeta, self.n_levels, self.scaling, self.scales, self.zeta0)
            np.multiply(stack.spring, self.scales[stack.row_level], out=self.scaled_spring[:, 0])
        self.zeta = new_zeta
        self.previous_energy = energy
        return delta_q


class MultiplierStep:
    """The step of Eq. 26-27 on e' (Eq. 31), and the multipliers of Eq. 41.

    Attributes:
        constrained: (target index, first row, desired rotation or None) of every target
            that carries a multiplier.
        lambda_pos: Position part of each multiplier, length unit.
        lambda_rot: Orientation part of each multiplier, a rotation Lambda_k.
    """

    def __init__(self, problem: Problem, stack: OracleStack, alpha: float, delta: float) -> None:
        self.alpha = alpha
        self.damped_step = DampedSpringStep(stack, delta)
        lowest = problem.n_levels - 1
        self.constrained = [
            (i, stack.row_start[i], t.rotation)
            for i, t in enumerate(problem.targets)
            if t.level < lowest or problem.n_levels == 1
        ]
        self.lambda_pos = [np.zeros(3) for _ in self.constrained]
        self.lambda_rot = [np.eye(3) for _ in self.constrained]
        self.e_prime = np.empty(stack.n_rows)
        self.spring_column = stack.spring[:, None]

    def __call__(
        self, q: np.ndarray, stack: OracleStack, level_energy: np.ndarray, k: int
    ) -> np.ndarray:
        e, e_prime, spring = stack.e, self.e_prime, stack.spring
        e_prime[:] = e
        for j, (i, s, desired) in enumerate(self.constrained):
            e_prime[s : s + 3] += self.lambda_pos[j]
            if desired is not None:
                frame_rotation = stack.frame_rotations[i]
                e_prime[s + 3 : s + 6] = pin.log3(self.lambda_rot[j] @ desired @ frame_rotation.T)
        energy = 0.5 * float(np.dot(spring * e_prime, e_prime))
        delta_q = self.damped_step(stack.J, self.spring_column, e_prime, energy)
        for j, (_, s, desired) in enumerate(self.constrained):
            self.lambda_pos[j] += self.alpha * e[s : s + 3]
            if desired is not None:
                self.lambda_rot[j] = pin.exp3(self.alpha * e[s + 3 : s + 6]) @ self.lambda_rot[j]
        return delta_q


class WeightedLevels:
    """Preallocated ``A_l = W_l J_l`` and ``b_l = W_l e_l`` for every level of a OracleStack.

    Attributes:
        rows: Indices into the stack's rows of each level's weighted rows.
        sqrt_spring: sqrt(K) of those rows.
        A: Per level, the weighted Jacobian, shape (m_l, n); filled by :meth:`update`.
        b: Per level, the weighted error, shape (m_l,); filled by :meth:`update`.
    """

    def __init__(self, stack: OracleStack) -> None:
        n = stack.J.shape[1]
        weighted = stack.spring > 0.0
        self.rows = [
            np.flatnonzero((stack.row_level == level) & weighted) for level in range(stack.n_levels)
        ]
        self.sqrt_spring = [np.sqrt(stack.spring[r]) for r in self.rows]
        self.A = [np.empty((r.size, n)) for r in self.rows]
        self.b = [np.empty(r.size) for r in self.rows]

    def update(self, stack: OracleStack) -> None:
        """Copy the stack's current J and e into the weighted per-level arrays."""
        for rows, w, A, b in zip(self.rows, self.sqrt_spring, self.A, self.b, strict=True):
            np.take(stack.J, rows, axis=0, out=A)
            A *= w[:, None]
            np.take(stack.e, rows, out=b)
            b *= w


def cap_step(delta_q: np.ndarray, max_step: float) -> np.ndarray:
    """Scale ``delta_q`` so that its largest joint step is at most ``max_step`` (0 = no cap).

    The direction is kept; ``max_step`` is in rad (or the length unit for prismatic joints).
    """
    if max_step > 0.0:
        largest = float(np.max(np.abs(delta_q), initial=0.0))
        if largest > max_step:
            delta_q *= max_step / largest
    return delta_q


def damped_solve(X: np.ndarray, y: np.ndarray, lambda_sq: float) -> np.ndarray:
    """``X^T (X X^T + lambda^2 I)^{-1} y`` by Cholesky; min-norm least squares if singular."""
    gram = X @ X.T
    gram.flat[:: gram.shape[0] + 1] += lambda_sq
    try:
        return X.T @ cho_solve(cho_factor(gram, check_finite=False), y, check_finite=False)
    except LinAlgError:
        return lstsq(X, y, check_finite=False)[0]


def singular_values(X: np.ndarray) -> np.ndarray:
    """All m singular values of an m x n matrix (zeros appended when m > n)."""
    s = svd(X, compute_uv=False, check_finite=False)
    return np.concatenate([s, np.zeros(max(0, X.shape[0] - s.size))])


def damping_sq(X: np.ndarray, rule: str, lambda_max_sq: float, eps: float) -> float:
    """lambda^2 for the matrix X under ``rule`` (see the module docstring)."""
    if rule in ("fixed", "energy"):
        return lambda_max_sq
    s = singular_values(X)
    if rule == "sigma_min":
        sigma_min = float(s.min(initial=np.inf))
        return (1.0 - (sigma_min / eps) ** 2) * lambda_max_sq if sigma_min < eps else 0.0
    # manipulability: compare w / w_0 = prod(s_i / eps) without overflow
    ratio = float(np.prod(s / eps))
    return lambda_max_sq * (1.0 - ratio) ** 4 if ratio < 1.0 else 0.0


def project_out(P: np.ndarray, X: np.ndarray) -> None:
    """``P <- P - X^+ X`` in place, X = A P (exact orthogonal projector update).

    The SVD is of X's columns that are not exactly zero (a clamped joint's zeroed column, a
    joint no row of the level moves), taken in ``PROJECTOR_COLUMN_ORDER``: such a column adds
    nothing to ``X^+ X``, and leaving it in lets LAPACK's rounding put ~1e-17 into that
    joint's row of P, whose sign then decides whether a joint at its limit is clamped again
    (the compiled path keeps these entries exactly zero)."""
    if X.shape[0] == 0:
        return
    live = np.flatnonzero(np.any(X != 0.0, axis=0))[::PROJECTOR_COLUMN_ORDER]
    if live.size == 0:
        return
    _, s, vt = svd(X[:, live], full_matrices=False, check_finite=False)
    if s[0] == 0.0:
        return
    v = vt[s > RANK_RCOND * s[0]]
    P[np.ix_(live, live)] -= v.T @ v


def dls_solve(problem: Problem, params: dict, record_iterates: bool = False) -> Result:
    NUMERIC_PARAMETERS = ("damping_factor", "threshold", "gain", "max_step")
    values = {k: float(params[k]) for k in NUMERIC_PARAMETERS}
    rule, chiaverini = params["damping_rule"], params["variant"] == "chiaverini"
    energy_rule = rule == "energy"
    lambda_max_sq = values["damping_factor"] * problem.damping
    eps = values["threshold"] * np.sqrt(lambda_max_sq)
    gain, max_step = values["gain"], values["max_step"]
    stack = OracleStack(problem)
    levels = WeightedLevels(stack)
    n = problem.robot.nv
    projector = np.empty((n, n))
    delta_q = np.empty(n)
    last_level = problem.n_levels - 1

    def step(q: np.ndarray, stack: OracleStack, level_energy: np.ndarray, k: int) -> np.ndarray:
        levels.update(stack)
        projector[:] = np.eye(n)
        delta_q[:] = 0.0
        for level, (A, b) in enumerate(zip(levels.A, levels.b, strict=True)):
            if A.shape[0] == 0:
                continue
            projected = A @ projector
            energy_term = 0.5 * level_energy[level] if energy_rule else 0.0
            if chiaverini:
                lambda_sq = damping_sq(A, rule, lambda_max_sq, eps) + energy_term
                delta_q[:] += projector @ damped_solve(A, b, lambda_sq)
            else:
                lambda_sq = damping_sq(projected, rule, lambda_max_sq, eps) + energy_term
                delta_q[:] += damped_solve(projected, b - A @ delta_q, lambda_sq)
            if level < last_level:
                project_out(projector, projected)
        return cap_step(gain * delta_q, max_step)

    info = {"damping": lambda_max_sq}
    return iterate(problem, step, stack=stack, info=info, record_iterates=record_iterates)


def oracle_solve(spec: str, problem: Problem, *, record_iterates: bool = False) -> Result:
    """Solve ``problem`` with the NumPy formulation of method ``spec`` (e.g. ``spring_zeta``,
    ``multiplier:alpha=0.5``), as the method did before it was compiled; with
    ``record_iterates``, ``info["iterates"]`` holds every q_k (rad)."""
    variant = parse_method_spec(spec)
    params = variant.create().params
    name = variant.name
    if name == "dls_nullspace":
        return dls_solve(problem, params, record_iterates)
    stack = OracleStack(problem)
    delta = float(problem.damping if params["delta"] in (None, "problem") else params["delta"])
    if name == "spring":
        damped_step = DampedSpringStep(stack, delta)
        spring_column = stack.spring[:, None]

        def step(q: np.ndarray, stack: OracleStack, level_energy: np.ndarray, k: int) -> Any:
            return damped_step(stack.J, spring_column, stack.e, sum(level_energy.tolist()))

        return iterate(problem, step, stack=stack, record_iterates=record_iterates)
    if name == "spring_zeta":
        zeta_step = ZetaStep(problem, stack, params, delta)
        result = iterate(problem, zeta_step, stack=stack, record_iterates=record_iterates)
        result.info["final_zeta"] = zeta_step.zeta
        result.info["zeta_trace"] = np.array(zeta_step.zeta_trace)
        return result
    if name == "multiplier":
        step = MultiplierStep(problem, stack, float(params["alpha"]), delta)
        return iterate(problem, step, stack=stack, record_iterates=record_iterates)
    raise ValueError(f"no oracle for {spec!r}")
