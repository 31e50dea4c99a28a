"""Package data: robot, method, scenario-suite and training YAML (installed as ``hexatip_gym.configs``).

Read with :func:`hexatip_gym.params.config_path` / ``importlib.resources``, never by a path relative to
the source tree, so that a wheel works from any directory."""
