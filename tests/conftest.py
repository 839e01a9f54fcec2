import os
import signal

# Headless rendering before any test imports mujoco (psvs_sim does the same on import).
os.environ.setdefault("MUJOCO_GL", "egl")

# Several tests interrupt the commands they start with SIGINT, as Ctrl-C would. A shell
# without job control starts a background job (`pytest &` in a script) with SIGINT ignored,
# and every process it starts inherits that: those commands would never see the signal.
# A handled signal is reset to the default in a child, so the commands start as from a terminal.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
