# Reference run 6 (experiments/run6_2robots_1000x600.yaml, its no-communication twin) with marks
# on the floor instead of a radio: "dirt_seen" marks, fading over 100 steps. Each robot's
# observation gains the 5 x 5 marks patch (strengths on the tiles it perceives).
name: marks_ppo_2robots_dirt_seen
description: 2 robots, 10x10, 1000 steps x 600 episodes, episodic updates, dirt_seen marks decay 0.01
robots: 2
arena: {rows: 10, cols: 10, dirt: reference, obstacles: reference}
steps: 1000
episodes: 600
update: episode
marks: {kind: dirt_seen, decay: 0.01, strength: 1.0}
seed: 6
