"""What a method can take. A problem outside a method's capabilities gets a
``not_applicable`` row (no solve, no timing), counted apart from failures."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal, Self

from ikbench.methods.framework.single_pose import single_pose_refusal
from ikbench.problems import Problem

Priorities = Literal["strict", "weighted", "none"]
LimitHandling = Literal["clamp", "wrap", "constraint", "reject", "ignore"]


@dataclass(frozen=True)
class Capabilities:
    """The problems a method can express, and how it goes about them.

    Attributes:
        max_targets: Most targets it takes (None: any number).
        max_levels: Most priority levels it takes (None: any number).
        max_frames: Most distinct target frames it takes (None: any number). A method that
            takes one frame takes several targets on it only if they agree (one pose:
            :mod:`ikbench.methods.framework.single_pose`).
        priorities: ``strict`` (lexicographic: a lower level never costs a higher one),
            ``weighted`` (levels traded by weights or a schedule) or ``none``.
        position_only: Whether it takes position-only targets.
        manifold: Whether it takes continuous joints (configurations on a manifold).
        floating_base: Whether it takes a free-flyer root joint.
        joint_limits: How it treats joint limits: ``clamp`` (Section 6.2, the shared
            driver's policy: clamp, or wrap modulo 2 pi the joints the robot's limit policy
            wraps, :attr:`ikbench.problems.Robot.wrap_joints`), ``wrap``, ``constraint``
            (inside its optimisation), ``reject`` (refuses an out-of-range result) or
            ``ignore``.
        own_loop: Whether it iterates in compiled code with its own stopping test (its
            iterations are its own; no per-iteration trace).
        environment: The environment of its own it runs in
            (:mod:`ikbench.methods.framework.foreign_env`), None for ours; where that
            environment is not created, every problem is outside its capabilities (the
            message names the command that creates it).
    """

    max_targets: int | None = None
    max_levels: int | None = None
    max_frames: int | None = None
    priorities: Priorities = "strict"
    position_only: bool = True
    manifold: bool = True
    floating_base: bool = True
    joint_limits: LimitHandling = "clamp"
    own_loop: bool = False
    environment: str | None = None

    @classmethod
    def single_pose(
        cls, *, position_only: bool, joint_limits: LimitHandling, continuous: bool = False
    ) -> Self:
        """A one-pose library's capabilities: one frame, one level, fixed base, its own
        compiled loop (the Toolbox, TRAC-IK, SimpleIk, optik, pybullet); continuous joints
        only if ``continuous`` (it loads a serial chain's, whose angle
        :class:`~ikbench.methods.adapters.serial_chain.SerialChain` maps)."""
        return cls(
            max_frames=1,
            priorities="none",
            position_only=position_only,
            manifold=continuous,
            floating_base=False,
            joint_limits=joint_limits,
            own_loop=True,
        )

    def refusal(self, problem: Problem) -> str:
        """Why ``problem`` is outside these capabilities ("" if it is not)."""
        robot, targets = problem.robot, problem.targets
        if self.max_targets is not None and len(targets) > self.max_targets:
            return f"takes at most {self.max_targets} target(s); the problem has {len(targets)}"
        if self.max_levels is not None and problem.n_levels > self.max_levels:
            return f"takes at most {self.max_levels} level(s); the problem has {problem.n_levels}"
        if self.max_frames == 1 and (refusal := single_pose_refusal(problem)):
            return refusal
        if self.max_frames is not None and len({t.frame for t in targets}) > self.max_frames:
            return f"takes targets on at most {self.max_frames} frame(s)"
        # one frame: a position-only target merges into a full pose on the same frame
        merged = self.max_frames == 1 and any(t.rotation is not None for t in targets)
        if not self.position_only and not merged and any(t.rotation is None for t in targets):
            return "takes full-pose targets only; the problem has a position-only target"
        if not self.floating_base and robot.has_floating_base:
            return f"takes no floating base; robot {robot.name!r} has one"
        if not self.manifold and not robot.is_vector_space and not robot.has_floating_base:
            return f"takes no continuous joints; robot {robot.name!r} has some"
        if self.environment is not None:
            from ikbench.methods.framework.foreign_env import ForeignEnvironment

            foreign = ForeignEnvironment(self.environment)
            if not foreign.exists():
                return foreign.missing_message()
        return ""

    def refusal_is_structural(self, problem: Problem) -> bool:
        """Whether :meth:`refusal` says the same of every problem of ``problem``'s structure
        (:attr:`~ikbench.problems.Problem.structure`: robot, target frames, levels, which
        targets are position-only), so that a run of one method on one structure may ask it
        once: so for these declared capabilities, unless several targets on one frame must
        agree (their values); not known (False) for a subclass that redefines it."""
        if type(self).refusal is not Capabilities.refusal:
            return False
        return self.declared_refusal_is_structural(problem)

    def declared_refusal_is_structural(self, problem: Problem) -> bool:
        """Whether the declared capabilities' part of :meth:`refusal` is structural for
        ``problem`` (true unless several targets on one frame must agree): for a subclass
        whose own :meth:`refusal` adds checks of the structure alone (the robot, its
        frames), to return from its :meth:`refusal_is_structural`."""
        return not (self.max_frames == 1 and len(problem.targets) > 1)

    def summary(self) -> str:
        """One line for ``ikbench list``."""
        targets = "any" if self.max_targets is None else str(self.max_targets)
        if self.max_frames == 1:
            targets += " on one frame (several only if they agree: one pose)"
        elif self.max_frames is not None:
            targets += f" on at most {self.max_frames} frames"
        levels = "any" if self.max_levels is None else str(self.max_levels)
        kinds = "full pose and position" if self.position_only else "full pose"
        extras = [
            label
            for label, taken in (
                ("continuous joints", self.manifold),
                ("floating base", self.floating_base),
            )
            if taken
        ]
        loop = "own compiled loop" if self.own_loop else "shared driver"
        limits: str = self.joint_limits
        if limits == "clamp":
            limits = "clamp (wrap where the robot's limit policy wraps)"
        own_env = f"; own environment {self.environment!r}" if self.environment else ""
        return (
            f"targets: {targets} ({kinds}); levels: {levels}, {self.priorities} priority; "
            f"joint limits: {limits}; {', '.join(extras) or 'plain joints only'}; {loop}"
            f"{own_env}"
        )


DEFAULT_CAPABILITIES = Capabilities()


def capabilities_of(method_cls: Any) -> Capabilities:
    """A method class's declared capabilities (a plugin without any: the defaults)."""
    declared = getattr(method_cls, "capabilities", None)
    return declared if isinstance(declared, Capabilities) else DEFAULT_CAPABILITIES
