# Reference run 7 (experiments/run7_6robots_20x20.yaml, its no-radio twin) with the
# communication paper's radio: p-persistent rt-ALOHA, p = 0.3, range 2 tiles.
name: comm_ppo_6robots_rt_aloha
description: 6 robots, 20x20, 1000 steps x 150 episodes, episodic updates, rt-ALOHA p=0.3 r=2
robots: 6
arena: {rows: 20, cols: 20, dirt: reference, obstacles: reference}
steps: 1000
episodes: 150
update: episode
comm: {mode: rt_aloha, range: 2.0, p: 0.3}
seed: 7
