"""Example ikbench plugin: the Jacobian-transpose method."""

from ikbench_jacobian_transpose.jacobian_transpose import JacobianTranspose

__all__ = ("JacobianTranspose",)
