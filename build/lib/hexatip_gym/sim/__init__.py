"""The simulated world: the MJCF model and the one owner of MjModel/MjData (``simulator``), the robot's
sensors, the 6-UPS Stewart platform (inverse kinematics and motion profiles), fixed terrains and
headless rendering.  Import the submodules directly; this package imports nothing eagerly so that the
pure-numpy pieces (``stewart``, ``terrain``) load without MuJoCo."""
