# MiniWorld stand-ins for the paper's DeepMind Lab tasks (headless EGL); env=dmlab is nav_maze_static
# unless env.level=... Image observations: the model's backbone=auto picks the paper's image net.
kind: dmlab
level: nav_maze_static
label: dmlab-${env.level}
obs_size: 64                 # 64 or 84 (the paper's image net takes 84x84)
frame_stack: 1               # >1: the last k frames stacked along channels (CatFrames)
max_steps: null              # decisions per episode (null: the level's own budget)
backbone: image              # what model.backbone=auto resolves to for this env
options: {}
