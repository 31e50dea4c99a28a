"""Import the package first so that it picks the headless OpenGL backend before mujoco loads."""
import hexatip_gym  # noqa: F401
