"""What methods are built on: the method interface and parameters (``interface``),
capabilities, the shared iteration driver, the registry (one discovery for built-in methods
and plugins) and plugin loading, the compiled-method base and its warm-up, and the one pose a
single-frame solver is given. Library adapters are in :mod:`ikbench.methods.adapters`, shared
numerics in :mod:`ikbench.methods.numerics`."""
