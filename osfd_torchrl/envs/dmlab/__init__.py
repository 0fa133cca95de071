"""MiniWorld stand-ins for the paper's DeepMind Lab tasks (``levels``), rendered headless via EGL (``headless``).

Importing this package does not import MiniWorld (no OpenGL needed until a level is built).
"""

from .headless import GL_PACKAGES, HeadlessGLError, import_miniworld, missing_gl_libraries

# level name -> class in ``levels`` (the gymnasium ids are osfd/DMLab-<class>-v0)
LEVEL_CLASSES = {"nav_maze_static": "NavMazeStatic", "nav_maze_random_goal": "NavMazeRandomGoal",
                 "seekavoid_arena": "SeekAvoidArena", "stairway_to_melon": "StairwayToMelon"}
LEVEL_NAMES = tuple(LEVEL_CLASSES)

__all__ = ["GL_PACKAGES", "LEVEL_CLASSES", "LEVEL_NAMES", "HeadlessGLError", "import_miniworld", "missing_gl_libraries"]
