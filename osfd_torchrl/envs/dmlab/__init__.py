"""MiniWorld stand-ins for the paper's DeepMind Lab tasks (``levels``), rendered headless via EGL (``headless``).

Importing this package does not import MiniWorld (no OpenGL needed until a level is built).
"""

from .headless import GL_PACKAGES, HeadlessGLError, import_miniworld, missing_gl_libraries

LEVEL_NAMES = ("nav_maze_static", "nav_maze_random_goal", "seekavoid_arena", "stairway_to_melon")

__all__ = ["GL_PACKAGES", "LEVEL_NAMES", "HeadlessGLError", "import_miniworld", "missing_gl_libraries"]
