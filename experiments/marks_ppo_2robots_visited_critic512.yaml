# The critic-size ablation of the indirect-communication paper on marks_ppo_2robots_visited.yaml:
# the actor keeps the 2 x 128 default, the critic gets 2 x 512.
name: marks_ppo_2robots_visited_critic512
description: 2 robots, 10x10, 1000 steps x 600 episodes, visited marks decay 0.01, critic 2x512
robots: 2
arena: {rows: 10, cols: 10, dirt: reference, obstacles: reference}
steps: 1000
episodes: 600
update: episode
marks: {kind: visited, decay: 0.01, strength: 1.0}
ppo: {net_arch: [128, 128], critic_arch: [512, 512]}
seed: 6
