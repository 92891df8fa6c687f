"""What methods are built on: the method interface and parameters (``interface``), the
shared iteration driver, the registry (one discovery for built-in methods and plugins) and
plugin loading, the compiled-method base and its warm-up, and building blocks several
methods share."""
