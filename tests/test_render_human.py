"""render_mode="human": MuJoCo's own viewer (mujoco.viewer.launch_passive), shown under Xvfb and grabbed
with xwd; without a usable display it is one clear error."""
import os
import shutil
import subprocess
import sys
import textwrap
import time

import gymnasium as gym
import numpy as np
import pytest

import hexatip_gym  # noqa: F401

VIEWER_SCRIPT = textwrap.dedent("""
    import os, sys, time
    import gymnasium as gym
    import hexatip_gym
    from hexatip_gym.commands import NOOP
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario="climb-135", render_mode="human")
    env.reset(seed=0)                       # human mode draws on reset and every step
    t0 = time.monotonic()
    while not os.path.exists(sys.argv[1]) and time.monotonic() - t0 < 60:
        env.step(NOOP)                      # about real time, until the test has its screenshot
        time.sleep(0.02)
    env.close()
    print("closed")
""")
LEG_MIN_PIXELS = 300    # the six orange legs cover ~800 px of the 1024x768 screen's viewer window


def read_xwd(path) -> np.ndarray:
    """An X window dump (xwd, 24/32-bit TrueColor) as an (H, W, 3) uint8 RGB array."""
    raw = open(path, "rb").read()
    h = np.frombuffer(raw[:100], ">u4")
    header_size, width, height, byte_order, bpp, bpl, ncolors = h[0], h[4], h[5], h[7], h[11], h[12], h[19]
    n = int(bpp) // 8                      # 24 bits: packed 3-byte pixels, each line padded to bytes_per_line
    assert n in (3, 4), f"xwd: {bpp} bits per pixel"
    start = int(header_size) + 12 * int(ncolors)
    px = np.frombuffer(raw[start:start + int(bpl) * int(height)], np.uint8).reshape(int(height), int(bpl))
    px = px[:, :n * int(width)].reshape(int(height), int(width), n)
    return px[..., [2, 1, 0]] if byte_order == 0 else px[..., [n - 3, n - 2, n - 1]]   # LSB first: B, G, R(, pad)


@pytest.fixture
def xvfb():
    if not (shutil.which("Xvfb") and shutil.which("xwd")):
        pytest.skip("Xvfb/xwd not installed (apt-get install xvfb x11-apps)")
    proc = subprocess.Popen(["Xvfb", "-displayfd", "1", "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    line = proc.stdout.readline().strip()
    if not line:
        proc.kill()
        pytest.skip("Xvfb did not start")
    yield f":{int(line)}"
    proc.terminate()
    proc.wait(timeout=10)


def leg_pixels(img: np.ndarray) -> int:
    r, g, b = (img[..., i].astype(int) for i in range(3))
    return int(((r > 170) & (g > 90) & (g < 190) & (b < 90)).sum())     # the legs' orange; no floor/sky is


def test_human_mode_shows_the_robot_in_mujocos_viewer(xvfb, tmp_path):
    # the viewer is a GLFW window: no headless backend (mujoco sets PYOPENGL_PLATFORM beside MUJOCO_GL)
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    env["DISPLAY"] = xvfb
    stop, shot = tmp_path / "stop", tmp_path / "viewer.xwd"
    child = subprocess.Popen([sys.executable, "-c", VIEWER_SCRIPT, str(stop)], env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    legs, img = 0, None
    try:
        # software GL's first frames can take seconds on a busy machine: look until the robot is drawn
        deadline = time.monotonic() + 45
        while time.monotonic() < deadline and child.poll() is None:
            time.sleep(0.5)
            subprocess.run(["xwd", "-display", xvfb, "-root", "-silent", "-out", str(shot)], check=True, timeout=30)
            img = read_xwd(shot)
            legs = leg_pixels(img)
            if legs > LEG_MIN_PIXELS:
                break
    finally:
        stop.touch()
        out, err = child.communicate(timeout=60)
    assert child.returncode == 0 and "closed" in out, err[-2000:]
    assert img is not None and img.std() > 20                            # not a blank screen
    assert legs > LEG_MIN_PIXELS, f"{legs} leg-coloured pixels: the viewer does not show the robot"


def test_human_mode_without_a_usable_display_is_one_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario="climb-135", render_mode="human")
    with pytest.raises(RuntimeError, match="render_mode='human'.*(MUJOCO_GL|display)"):
        env.reset(seed=0)
    env.close()
