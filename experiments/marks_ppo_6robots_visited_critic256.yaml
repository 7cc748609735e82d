# The critic-size ablation of the indirect-communication paper on marks_ppo_6robots_visited.yaml:
# the actor keeps the 2 x 128 default, the critic gets 2 x 256.
name: marks_ppo_6robots_visited_critic256
description: 6 robots, 20x20, 1000 steps x 150 episodes, visited marks decay 0.01, critic 2x256
robots: 6
arena: {rows: 20, cols: 20, dirt: reference, obstacles: reference}
steps: 1000
episodes: 150
update: episode
marks: {kind: visited, decay: 0.01, strength: 1.0}
ppo: {net_arch: [128, 128], critic_arch: [256, 256]}
seed: 7
