"""Numerics several methods share: small dense linear algebra in compiled kernels, the
damped spring step, and the spring-weighted rows of each priority level. They build on
:mod:`ikbench.methods.framework` and import no method."""
