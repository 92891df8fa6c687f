"""The shared iteration driver: one Pinocchio pass per iterate, the common stopping rule,
the update on the configuration manifold, and the joint-limit policy of Section 6.2.

Two ways in, with the same semantics:

* :func:`iterate` runs a Python ``step(q, stack, level_energy, k) -> dq`` (plugins, the QP
  baselines); the form of plugin API 1.0, ``step(stack, level_energy, k)``, still runs in
  2.0, with a :class:`PluginDeprecationWarning` once per step function (:func:`step_caller`);
* :func:`iterate_compiled` runs a method whose whole iteration after Pinocchio's pass is one
  compiled kernel (the spring methods, the multiplier and ``dls_nullspace``): the kernel
  calls :func:`begin_iteration` (e, J, level energies into the trace, the stopping test,
  the columns of clamped joints zeroed), computes dq, and calls :func:`end_iteration`
  (``q += dq`` and the limit policy on vector spaces). On a manifold the update stays
  ``pin.integrate``, called from Python, followed by :func:`limit_step`.
"""

from __future__ import annotations

import inspect
import math
import warnings
from collections.abc import Callable, Iterable
from typing import Any, Protocol

import numpy as np
import pinocchio as pin

from ikbench.problems import Problem, Result, Robot, Status, TaskStack
from ikbench.problems.compiled import Packed, fseg, inline, iseg, jit
from ikbench.problems.exceptions import IkBenchError
from ikbench.problems.kinematics import DIMS, LEVEL_ENERGY, J, level_energies, stopping_met
from ikbench.problems.kinematics import update_stack as _update_stack

TWO_PI = 2.0 * math.pi


class DampingNotPositiveDefiniteError(IkBenchError, ArithmeticError):
    """The Cholesky factorization of D_k failed (D_k not positive definite)."""


# Kernel status codes.
CONTINUE, CONVERGED, MAX_ITER, DIVERGED, NOT_POSITIVE_DEFINITE = 0, 1, 2, 3, 4
STATUS = {CONVERGED: Status.CONVERGED, MAX_ITER: Status.MAX_ITER, DIVERGED: Status.DIVERGED}

# Slots of the driver's part of a method's packed buffers; a method's own slots follow.
Q, DQ, TRACE, LOWER, UPPER, LOOP, Q_INDEX, V_INDEX, WRAP, CLAMPED = range(10)
N_LOOP_SLOTS = 10
# LOOP: k, max_iter, whether the robot is a vector space, whether limits apply, whether the
# trace keeps every iteration (else its one row is overwritten: no memory per iteration).


@jit
def apply_limits(q, lower, upper, q_index, wrap, clamped):
    """Section 6.2 on the bounded joints, in place: a joint outside [lower, upper] is set to
    the limit and marked clamped, or, if it wraps, brought back modulo 2 pi (not marked)."""
    for b in range(q_index.size):
        x = q[q_index[b]]
        outside = x < lower[b] or x > upper[b]
        if outside and wrap[b]:
            x = lower[b] + np.mod(x - lower[b], TWO_PI)
        clamped[b] = outside and not wrap[b]
        if x < lower[b]:
            x = lower[b]
        elif x > upper[b]:
            x = upper[b]
        q[q_index[b]] = x


@jit
def zero_clamped_columns(jacobian, v_index, clamped):
    """Zero the Jacobian columns (m x nv) of the joints clamped at the last update."""
    for b in range(v_index.size):
        if clamped[b]:
            jacobian[:, v_index[b]] = 0.0


class LimitPolicy:
    """Section 6.2 on the robot's bounded joints, after every update: a joint that passes its
    limit is set to the limit and its Jacobian column is zeroed on the next step; a joint
    whose policy is ``wrap`` (a range of at least 2 pi) wraps modulo 2 pi into its range
    instead, and keeps its column. (The compiled kernels :func:`apply_limits` and
    :func:`zero_clamped_columns`, on these arrays.)"""

    def __init__(self, robot: Robot) -> None:
        b = robot.bounds
        self.q_index = b.q_index.astype(np.int64)
        self.v_index = b.v_index.astype(np.int64)
        self.lower, self.upper = b.lower.astype(float), b.upper.astype(float)
        self.wrap = b.wrap.astype(np.int64)
        self.clamped = np.zeros(b.q_index.size, dtype=np.int64)

    def zero_clamped_columns(self, jacobian: np.ndarray) -> None:
        """Zero the columns of the joints clamped at the last update."""
        zero_clamped_columns(jacobian, self.v_index, self.clamped)

    def apply(self, q: np.ndarray) -> None:
        """Bring q back within the limits, in place."""
        apply_limits(q, self.lower, self.upper, self.q_index, self.wrap, self.clamped)


class Step(Protocol):
    """One configuration update of an iterative method.

    Called with the current iterate q_k (rad; not to be modified), the stack holding e(q_k)
    and J(q_k) (the Jacobian columns of clamped joints zeroed), the unscaled energy of each
    level at q_k (Eq. 20) and k; returns delta q, so that ``q_{k+1} = q_k + delta q``.
    """

    def __call__(
        self, q: np.ndarray, stack: TaskStack, level_energy: np.ndarray, k: int
    ) -> np.ndarray: ...


class PluginDeprecationWarning(DeprecationWarning):
    """A plugin uses a form of the method interface that a later version will refuse."""


class StepSignatureError(IkBenchError, ValueError):
    """A step function cannot be called as ``step(q, stack, level_energy, k)``."""


NEW_STEP = "step(q, stack, level_energy, k) -> dq"
OLD_STEP = "step(stack, level_energy, k) -> dq"
_POSITIONAL = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
# The verdict on each step function's signature, by its code object: a plugin's solve makes
# a new closure per call, but they all share one code object, so the signature is read once.
_step_forms: dict[Any, str | StepSignatureError] = {}


def _code_of(step: Callable) -> Any:
    """The code object that identifies ``step`` across closures and instances (or None)."""
    function = getattr(step, "__func__", step)
    code = getattr(function, "__code__", None)
    if code is None:
        code = getattr(type(step).__call__, "__code__", None)
    return code


def _step_form(step: Callable) -> str | StepSignatureError:
    """``"new"`` (four positional arguments, or ``*args``), ``"old"`` (three: the 1.0 form),
    else the error that names the signature expected."""
    try:
        parameters = list(inspect.signature(step).parameters.values())
    except (TypeError, ValueError):  # no introspectable signature: call it the new way
        return "new"
    if any(p.kind is inspect.Parameter.VAR_POSITIONAL for p in parameters):
        return "new"
    positional = [p for p in parameters if p.kind in _POSITIONAL]
    required = [p for p in positional if p.default is inspect.Parameter.empty]
    if len(positional) >= 4 and len(required) <= 4:
        return "new"
    if len(positional) == 3:
        return "old"
    where = getattr(step, "__qualname__", type(step).__qualname__)
    return StepSignatureError(
        f"the step {where}{inspect.signature(step)} of iterate() cannot be called as "
        f"{NEW_STEP} (plugin API 2.0)"
    )


def step_caller(step: Callable) -> Step:
    """``step`` as :func:`iterate` calls it, ``step(q, stack, level_energy, k)``.

    A step of the plugin API 1.0 form, ``step(stack, level_energy, k)``, is wrapped, with a
    :class:`PluginDeprecationWarning` the first time its function is seen: it runs in 2.0
    and will be refused in 2.1. The signature is read once per step function.

    Raises:
        StepSignatureError: ``step`` takes neither form (before any iteration).
    """
    code = _code_of(step)
    form = _step_forms.get(code) if code is not None else None
    if form is None:
        form = _step_form(step)
        if code is not None:
            _step_forms[code] = form
        if form == "old":
            where = getattr(step, "__qualname__", type(step).__qualname__)
            warnings.warn(
                f"the step {where} of iterate() has the plugin API 1.0 signature {OLD_STEP}; "
                f"since 2.0 it is {NEW_STEP} (the 1.0 form is refused from 2.1; CHANGELOG.md)",
                PluginDeprecationWarning,
                stacklevel=3,
            )
    if isinstance(form, StepSignatureError):
        raise form
    if form == "old":
        return lambda q, stack, level_energy, k: step(stack, level_energy, k)
    return step


def iterate(
    problem: Problem,
    step: Step,
    *,
    stack: TaskStack | None = None,
    clamp_to_limits: bool = True,
    info: dict[str, Any] | None = None,
) -> Result:
    """Run the common iteration loop under the problem's stopping rule.

    At each k: one Pinocchio pass at q_k, unscaled level energies into the trace, then stop
    if the rule holds (``converged``), if k reached the cap (``max_iter``) or if the energy is
    not finite (``diverged``); otherwise ``q_{k+1} = q_k + step(q_k, stack, level_energy, k)``.

    The update is ``q + dq`` on a vector space and ``pin.integrate(model, q, dq)`` otherwise
    (continuous joints, a free flyer). Joint limits, when ``clamp_to_limits`` and the robot
    has them: :class:`LimitPolicy` (clamp and zero the column, or wrap).

    Returns:
        A :class:`Result` whose ``iterations`` is the number of updates applied.

    Raises:
        StepSignatureError: ``step`` takes neither ``(q, stack, level_energy, k)`` nor the
            deprecated ``(stack, level_energy, k)`` (:func:`step_caller`).
    """
    step = step_caller(step)
    stack = stack or TaskStack(problem)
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
    return Result(
        q=q,
        status=status,
        iterations=k,
        level_energy_trace=trace[: k + 1].copy(),
        info=info if info is not None else {},
    )


def trace_rows(problem: Problem, traces: bool) -> int:
    """Rows of the energy trace a compiled solve needs: one per evaluated iterate (q_0 ...
    q_max_iter) when ``traces``, else one (overwritten at every iteration)."""
    return problem.max_iter + 1 if traces else 1


def loop_segments(problem: Problem, traces: bool = True) -> list[tuple[int, np.ndarray]]:
    """The driver's segments of a compiled method's packed buffers (slots Q ... CLAMPED);
    with ``traces`` False the trace has one row (no memory proportional to the cap)."""
    robot = problem.robot
    b = robot.bounds
    limited = robot.has_limits
    loop = [0, problem.max_iter, robot.is_vector_space, limited, traces]
    return [
        (Q, np.array(problem.q0, dtype=float)),
        (DQ, np.zeros(robot.nv)),
        (TRACE, np.zeros((trace_rows(problem, traces), problem.n_levels))),
        (LOWER, b.lower.astype(float)),
        (UPPER, b.upper.astype(float)),
        (LOOP, np.array(loop, dtype=np.int64)),
        (Q_INDEX, b.q_index.astype(np.int64)),
        (V_INDEX, b.v_index.astype(np.int64)),
        (WRAP, b.wrap.astype(np.int64)),
        (CLAMPED, np.zeros(b.q_index.size, dtype=np.int64)),
    ]


def method_buffers(
    problem: Problem, segments: Iterable[tuple[int, np.ndarray]], traces: bool = True
) -> Packed:
    """A compiled method's packed buffers: the driver's segments, then the method's own
    (slots from :data:`N_LOOP_SLOTS`)."""
    parts = [*loop_segments(problem, traces), *segments]
    return Packed(1 + max(slot for slot, _ in parts), parts)


@inline
def begin_iteration(sf, si, mf, mi):
    """The start of iteration k after Pinocchio's pass at q_k, as in :func:`iterate`.

    e and J (:func:`ikbench.problems.kinematics.update_stack`), the unscaled level energies
    into the trace, then the status: ``DIVERGED`` if their sum is not finite, ``CONVERGED``
    if the stopping rule holds, ``MAX_ITER`` at the cap, else ``CONTINUE`` with the columns
    of the joints clamped at the last update zeroed.
    """
    _update_stack(sf, si)
    level_energies(sf, si)
    energy = fseg(sf, si, LEVEL_ENERGY)
    loop = iseg(mi, LOOP)
    k, n_levels = loop[0], energy.size
    trace = fseg(mf, mi, TRACE)
    row = k * loop[4]  # row 0 only, when the trace is not kept
    total = 0.0
    for level in range(n_levels):
        trace[row * n_levels + level] = energy[level]
        total += energy[level]
    if not np.isfinite(total):
        return DIVERGED
    if stopping_met(sf, si):
        return CONVERGED
    if k == loop[1]:
        return MAX_ITER
    if loop[3]:
        dims = iseg(si, DIMS)
        jacobian = fseg(sf, si, J).reshape((dims[0], dims[1]))
        zero_clamped_columns(jacobian, iseg(mi, V_INDEX), iseg(mi, CLAMPED))
    return CONTINUE


@inline
def end_iteration(sf, si, mf, mi):
    """After dq: on a vector space ``q += dq`` and the limit policy; k += 1."""
    loop = iseg(mi, LOOP)
    if loop[2]:
        q, dq = fseg(mf, mi, Q), fseg(mf, mi, DQ)
        for j in range(q.size):
            q[j] += dq[j]
        if loop[3]:
            limit_step(mf, mi)
    loop[0] += 1
    return CONTINUE


@jit
def limit_step(mf, mi):
    """The limit policy on the q of a compiled method's buffers."""
    apply_limits(
        fseg(mf, mi, Q),
        fseg(mf, mi, LOWER),
        fseg(mf, mi, UPPER),
        iseg(mi, Q_INDEX),
        iseg(mi, WRAP),
        iseg(mi, CLAMPED),
    )


Kernel = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], int]


def run_compiled(robot: Robot, stack: TaskStack, kernel: Kernel, buffers: Packed) -> int:
    """The compiled loop from the buffers' q and k = 0 until the kernel stops; its status code.

    Per iteration: Pinocchio's ``computeJointJacobians`` at q_k, then one call of
    ``kernel(stack.floats, stack.ints, buffers.floats, buffers.ints)``, which returns a
    status code; on a manifold, ``pin.integrate`` and :func:`limit_step` follow. The number
    of updates applied is ``buffers.view(LOOP)[0]`` afterwards.

    Raises:
        DampingNotPositiveDefiniteError: the kernel's Cholesky factorization failed.
    """
    return run_loop(robot, stack, kernel, buffers.floats, buffers.ints, buffers.view(Q))


def run_loop(
    robot: Robot, stack: TaskStack, kernel: Kernel, mf: np.ndarray, mi: np.ndarray, q: np.ndarray
) -> int:
    """:func:`run_compiled` on the method's two buffers and the view ``q`` of their Q slot
    (a prepared solver keeps that view)."""
    model, data = stack.model, stack.data
    sf, si = stack.floats, stack.ints
    compute = pin.computeJointJacobians
    status = CONTINUE
    if robot.is_vector_space:
        while status == CONTINUE:
            compute(model, data, q)
            status = kernel(sf, si, mf, mi)
    else:
        dq, limited = mf[mi[2 * DQ] : mi[2 * DQ] + mi[2 * DQ + 1]], robot.has_limits
        while True:
            compute(model, data, q)
            status = kernel(sf, si, mf, mi)
            if status != CONTINUE:
                break
            q[:] = pin.integrate(model, q, dq)
            if limited:
                limit_step(mf, mi)
    if status == NOT_POSITIVE_DEFINITE:
        raise DampingNotPositiveDefiniteError("Cholesky of D_k failed (not positive definite)")
    return status


def compiled_result(
    status: int,
    q: np.ndarray,
    k: int,
    trace: np.ndarray,
    keep_trace: bool,
    info: dict[str, Any] | None = None,
) -> Result:
    """The :class:`Result` of a finished compiled loop after k updates: a copy of q and, if
    ``keep_trace``, of the level energies at q_0 ... q_k from ``trace`` (the TRACE view),
    else ``trace`` itself (an empty array of 0 rows and ``n_levels`` columns)."""
    return Result(
        q=q.copy(),
        status=STATUS[status],
        iterations=k,
        level_energy_trace=trace[: k + 1].copy() if keep_trace else trace,
        info=info if info is not None else {},
    )


def iterate_compiled(
    problem: Problem,
    stack: TaskStack,
    kernel: Kernel,
    buffers: Packed,
    info: dict[str, Any] | None = None,
) -> Result:
    """Run a compiled method under the common loop (the semantics of :func:`iterate`):
    :func:`run_compiled`, then :func:`compiled_result` with the trace the buffers keep.

    Raises:
        DampingNotPositiveDefiniteError: the kernel's Cholesky factorization failed.
    """
    status = run_compiled(problem.robot, stack, kernel, buffers)
    loop, trace = buffers.view(LOOP), buffers.view(TRACE)
    keep = bool(loop[4])
    return compiled_result(
        status, buffers.view(Q), int(loop[0]), trace if keep else trace[:0], keep, info
    )
