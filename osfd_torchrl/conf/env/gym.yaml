# any gymnasium id: env=gym env.id=Acrobot-v1
kind: gym
id: CartPole-v1
label: gym-${env.id}
options: {}
