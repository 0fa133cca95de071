"""Headless OpenGL for MiniWorld: EGL on Mesa, set up before pyglet opens anything.

MiniWorld renders through pyglet. Without a display, pyglet must run headless (EGL) *before* its
``gl`` module is imported, and MiniWorld's own switch (``PYOPENGL_PLATFORM=egl``) comes too late
because ``import miniworld`` already imports ``pyglet.gl``. So every import of MiniWorld in this
project goes through ``import_miniworld()``.
"""

from __future__ import annotations

import ctypes.util
import os
import sys

# Debian packages that provide what EGL rendering needs (the Makefile installs them when missing).
GL_PACKAGES = ("libegl1", "libegl-mesa0", "libgl1-mesa-dri", "libglu1-mesa")


class HeadlessGLError(RuntimeError):
    """No usable OpenGL: names the missing library and how to install it."""


def missing_gl_libraries() -> list[str]:
    """The shared libraries EGL rendering needs that the loader cannot find (``[]`` when all are there)."""
    return [name for name in ("EGL", "GL", "GLU") if ctypes.util.find_library(name) is None]


def import_miniworld():
    """Import ``miniworld`` with headless EGL rendering unless a display is set; returns the module."""
    if "miniworld" in sys.modules:
        return sys.modules["miniworld"]
    headless = not os.environ.get("DISPLAY") or os.environ.get("PYOPENGL_PLATFORM") == "egl"
    if headless:
        missing = missing_gl_libraries()
        if missing:
            libs = ", ".join(f"lib{n}" for n in missing)
            raise HeadlessGLError(f"MiniWorld needs OpenGL through EGL, but {libs} cannot be found; install the "
                                  f"Debian packages {' '.join(GL_PACKAGES)} (apt-get install -y ...; `make install` "
                                  "does this when it runs as root)")
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
        import pyglet

        pyglet.options["headless"] = True
    try:
        import miniworld
    except ImportError as err:
        if err.name == "miniworld":
            raise ImportError("the MiniWorld levels need the `miniworld` package: pip install "
                              "'osfd_torchrl[dmlab]'") from err
        raise
    except Exception as err:  # pyglet raises its own types when no context can be made
        raise HeadlessGLError(f"MiniWorld could not create an OpenGL context ({type(err).__name__}: {err}); "
                              f"headless rendering needs EGL on Mesa (Debian: {' '.join(GL_PACKAGES)})") from err
    return miniworld
