"""Import the package first so that it picks the headless OpenGL backend before mujoco loads."""
import hexatip_gym  # noqa: F401
from hypothesis import settings

# Property tests draw the same examples on every run (CI must not depend on a lucky draw); run
# `pytest --hypothesis-profile=explore` to search afresh.
settings.register_profile("ci", derandomize=True, deadline=None)
settings.register_profile("explore", deadline=None)
settings.load_profile("ci")
