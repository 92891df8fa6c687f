"""What methods are built on: the method protocol and parameters, the shared iteration
driver, the registry and plugin loading, and building blocks several methods share."""
