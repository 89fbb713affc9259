"""The long-running services' entry points (estimator, compositor) and their zenoh config;
the services themselves are :mod:`lightest.service`, which never imports this package."""
