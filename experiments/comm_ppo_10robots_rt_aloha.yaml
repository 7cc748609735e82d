# experiments/team10_20x20.yaml (run 7 with 10 robots, its no-radio twin) with the communication
# paper's radio: p-persistent rt-ALOHA, p = 0.3, range 2 tiles, private maps exchanged.
name: comm_ppo_10robots_rt_aloha
description: 10 robots, 20x20, 1000 steps x 150 episodes, episodic updates, rt-ALOHA p=0.3 r=2
robots: 10
arena: {rows: 20, cols: 20, dirt: reference, obstacles: reference}
steps: 1000
episodes: 150
update: episode
comm: {mode: rt_aloha, range: 2.0, p: 0.3}
seed: 7
