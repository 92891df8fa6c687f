"""What methods are built on: the method protocol and parameters, capabilities, the shared
iteration driver, the registry and plugin loading, the compiled-method base and warm-up, and
the one pose a single-frame solver is given. Library adapters are in
:mod:`ikbench.methods.adapters`, shared numerics in :mod:`ikbench.methods.numerics`."""
