# Run 5 with the whole-map summary observation (issue 15): `nearest_target`, the way (in the robot's
# frame) and the distance to the nearest tile the robot believes dirty or has never seen
# (swarm_clean/compass.py). Beside the reference run 5, to see whether it finds the last tiles sooner.
name: run5_compass
description: run 5 + compass observation
robots: 1
arena: {rows: 10, cols: 10, dirt: reference, obstacles: reference}
steps: 50000
episodes: 100
update: episode
checkpoint_every: 5
compass: true
seed: 5
