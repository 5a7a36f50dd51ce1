# The emulated tag board's frozen modules: the tag firmware's (firmware/manifest.py: usloc and
# device/) and _boot.py, which mounts the RAM filesystem at every reset.
# ruff: noqa: F821
include("../../manifest.py")
freeze(".", "_boot.py")
