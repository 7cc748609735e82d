# Reference run 6 (experiments/run6_2robots_1000x600.yaml, its no-radio twin) with the
# communication paper's radio: p-persistent rt-ALOHA, p = 0.3, range 2 tiles. Each robot's
# observation patch (local_map) comes from its private map, which now also holds what it heard.
name: comm_ppo_2robots_rt_aloha
description: 2 robots, 10x10, 1000 steps x 600 episodes, episodic updates, rt-ALOHA p=0.3 r=2
robots: 2
arena: {rows: 10, cols: 10, dirt: reference, obstacles: reference}
steps: 1000
episodes: 600
update: episode
comm: {mode: rt_aloha, range: 2.0, p: 0.3}
seed: 6
