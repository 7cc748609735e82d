# Reference run 7: 6 robots on 20 x 20 tiles (4 x 4 m), the reference rule's 131 dirty tiles and
# the 8 obstacles of the reference's commented list. The paper gives no episode length: 1000 steps.
name: run7_6robots_20x20
description: 6 robots, 20x20, 1000 steps x 150 episodes, episodic updates
robots: 6
arena: {rows: 20, cols: 20, dirt: reference, obstacles: reference}
steps: 1000
episodes: 150
update: episode
seed: 7
